"""Building the numeric kernels: the compiler, the on-disk cache and its keys (:func:`load_kernel`, :func:`load_extension`).

A kernel is derived (sympy), generated (C and Python, one CSE pass) and
compiled once per robot *structure* (arms x links) and code version: the
physical parameters are run-time arguments, so the nominal robot and the
+20 % true plant share one kernel.

Cache layout (folder: ``$UDESMC_CACHE_DIR``, else ``$XDG_CACHE_HOME/udesmc``,
else ``~/.cache/udesmc``)::

    <key>.json               manifest, written last: file names and SHA-256 of each file
    <key>-<sha12>.py         generated numpy module
    <key>-<sha12>.c          generated C source of the model kernel (the base of extensions)
    <key>-<sha12>.so         compiled C kernel (absent without a working C compiler)
    x<...>.json, x<...>.so   extensions: the kernel's C source with extra source appended
                             (:func:`load_extension`, e.g. the closed loops of ``udesmc.sim.compiled``)

Every file is written atomically and named by its own hash. A load checks the
manifest and every hash; a missing, truncated, corrupted or half-written entry
(or one from a concurrent writer) is re-derived, never trusted and never a
crash.

The key covers the structure, the code that generates the kernel, the compiler's
path and version (``--version``, first line), the machine architecture and the
Python version. ``UDESMC_BACKEND`` chooses the backend: unset or ``auto`` (the C
kernel when a compiler builds it, else numpy with ONE warning), ``c`` (the C kernel
or a :class:`~udesmc.errors.ConfigError`), ``numpy`` (no compiler used). The exported
C functions are described once, in :data:`~udesmc.model.abi.MODEL_FUNCTIONS` (see :mod:`udesmc.model.cabi`).
The kernel a load returns is :class:`udesmc.model.runtime.Kernel`.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import logging
import os
import platform
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import threading
import warnings
from functools import lru_cache
from importlib import metadata, resources
from pathlib import Path

from ..errors import ConfigError
from ..util import atomic_write_bytes
from .runtime import Kernel

__all__ = ["CompilerWarning", "load_kernel", "load_extension", "backend", "cache_dir", "cache_key", "code_version",
           "compiler_identity", "find_compiler", "clear_memory", "BACKENDS"]

log = logging.getLogger(__name__)
FORMAT = 2
_CODE_FILES = (("udesmc.model", "symbolic.py"), ("udesmc.model", "codegen.py"), ("udesmc.model", "kernel.c"),
               ("udesmc.model", "build.py"), ("udesmc.model", "runtime.py"), ("udesmc.model", "cabi.py"),
               ("udesmc.model", "abi.py"))
_MEMO: dict = {}
#: held while a kernel or an extension is loaded or built (threads of one process share them)
_BUILD_LOCK = threading.RLock()
_WARNED: set = set()
#: the values of UDESMC_BACKEND ("" = unset = "auto")
BACKENDS = ("auto", "c", "numpy")


class CompilerWarning(UserWarning):
    """The C compiler is missing or failed: the numpy backend is used instead."""


def code_version() -> str:
    """Hash of the code that derives and generates the kernel (any change re-derives).

    Returns
    -------
    str
        16 hex digits of the SHA-256 of the deriving and generating source files and the sympy version.
    """
    h = hashlib.sha256()
    for package, name in _CODE_FILES:
        h.update((resources.files(package) / name).read_bytes())
    h.update(metadata.version("sympy").encode())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """The cache folder (``UDESMC_CACHE_DIR`` overrides).

    Returns
    -------
    Path
        ``$UDESMC_CACHE_DIR``, else ``$XDG_CACHE_HOME/udesmc``, else ``~/.cache/udesmc`` (not created here).
    """
    env = os.environ.get("UDESMC_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "udesmc"


def find_compiler() -> str | None:
    """The C compiler to use: $CC, Python's configured compiler, cc, gcc or clang; None if there is none.

    Returns
    -------
    str or None
        The compiler's full path.
    """
    candidates = [os.environ.get("CC"), (sysconfig.get_config_var("CC") or "").split(" ")[0], "cc", "gcc", "clang"]
    for c in candidates:
        if c and shutil.which(c):
            return shutil.which(c)
    return None


@lru_cache(maxsize=None)
def _compiler_identity(path: str) -> str:
    try:
        proc = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError) as exc:
        return f"unknown ({type(exc).__name__})"
    lines = (proc.stdout or proc.stderr).strip().splitlines()
    return (lines[0].strip() if lines else "") + ("" if proc.returncode == 0 else f" (exit {proc.returncode})")


def compiler_identity(compiler: str | None) -> str | None:
    """The first line of ``<compiler> --version`` (cached per process), None without a compiler.

    Parameters
    ----------
    compiler : str or None
        Path of the compiler.

    Returns
    -------
    str or None
    """
    return None if compiler is None else _compiler_identity(str(compiler))


def backend() -> str:
    """The backend asked for by ``UDESMC_BACKEND``: "auto" (unset), "c" or "numpy".

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        If the variable holds another value (naming UDESMC_BACKEND and the allowed values).
    """
    value = os.environ.get("UDESMC_BACKEND", "").strip().lower() or "auto"
    if value not in BACKENDS:
        raise ConfigError("<environment>", "UDESMC_BACKEND", os.environ.get("UDESMC_BACKEND"),
                          f"must be one of {', '.join(BACKENDS)} (or unset)")
    return value


def _want_c() -> bool:
    return backend() != "numpy"


def cache_key(structure: tuple[int, ...], compiler: str | None) -> str:
    """Cache key of a kernel (not the parameter values).

    Covers the structure, the code version, the compiler's path and identity
    (:func:`compiler_identity`), the machine architecture and the Python version.

    Parameters
    ----------
    structure : tuple of int
        Links per arm.
    compiler : str or None
        Path of the C compiler (None: the numpy backend).

    Returns
    -------
    str
    """
    blob = json.dumps({"format": FORMAT, "structure": list(structure), "code": code_version(),
                       "compiler": compiler, "compiler_version": compiler_identity(compiler),
                       "machine": platform.machine(), "python": list(sys.version_info[:2])}, sort_keys=True)
    return "k" + hashlib.sha256(blob.encode()).hexdigest()[:20]


def _no_c(message: str) -> None:
    """The C kernel cannot be had: a ConfigError if UDESMC_BACKEND=c, else ONE warning per message and process."""
    if backend() == "c":
        raise ConfigError("<environment>", "UDESMC_BACKEND", "c", f"the C kernel cannot be built: {message}")
    if message not in _WARNED:
        _WARNED.add(message)
        warnings.warn(f"udesmc: {message}; using the numpy backend (set UDESMC_BACKEND=numpy to choose it)",
                      CompilerWarning, stacklevel=3)


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _import_py(path: Path, name: str, data: bytes):
    """The generated module of the verified bytes `data` (read once: what was checked is what runs)."""
    import types

    mod = types.ModuleType(name)
    mod.__file__ = str(path)
    exec(compile(data, str(path), "exec"), mod.__dict__)
    return mod


def _verified(folder: Path, entry: dict) -> tuple[Path, bytes]:
    """The file of a manifest entry ({"file", "sha256"}) and its content, after checking its hash."""
    from ..config import check_private_folder

    path = folder / entry["file"]
    try:
        check_private_folder(path, "it")          # a file another user could write is not run (re-derived)
    except ConfigError as exc:
        raise ValueError(f"{path.name}: {exc.reason}") from None
    data = path.read_bytes()
    if _sha(data) != entry["sha256"]:
        raise ValueError(f"hash mismatch: {path.name}")
    return path, data


#: file descriptors of the libraries loaded from memory, kept open for the life of the process (a descriptor
#: closed and reused would make the dynamic loader see the same path again and return the first library)
_LIBRARY_FDS: list = []


def _load_library(path: Path, data: bytes):
    """ctypes.CDLL of the checked bytes `data` themselves, never of the file again (which could have changed
    since it was checked): an anonymous memory file where the system has one, else a private temporary copy."""
    if hasattr(os, "memfd_create"):
        fd = os.memfd_create(f"udesmc-{path.name}", os.MFD_CLOEXEC)
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        _LIBRARY_FDS.append(fd)
        return ctypes.CDLL(f"/proc/self/fd/{fd}")
    folder = Path(tempfile.mkdtemp(prefix="udesmc-lib-"))          # 0700: no other user can replace the copy
    copy = folder / path.name
    copy.write_bytes(data)
    try:
        return ctypes.CDLL(str(copy))
    finally:
        shutil.rmtree(folder, ignore_errors=True)                    # loaded: the mapping outlives the file


def _store(folder: Path, key: str, suffix: str, data: bytes) -> dict:
    """Write `data` as ``<key>-<sha12><suffix>`` atomically; its manifest entry."""
    sha = _sha(data)
    name = f"{key}-{sha[:12]}{suffix}"
    atomic_write_bytes(folder / name, data, mode=0o644)       # only its owner may write it, whatever the umask
    return {"file": name, "sha256": sha}


def _compile_entry(folder: Path, key: str, source: str, compiler: str) -> dict:
    """Compile `source` into a stored shared library: {"c": entry} or {"c": None, "c_error": message}."""
    from .codegen import compile_c

    with tempfile.TemporaryDirectory(prefix="udesmc-cc-") as tmp:
        so_tmp = Path(tmp) / "kernel.so"
        try:
            compile_c(source, so_tmp, compiler)
        except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
            return {"c": None, "c_error": str(exc)[:2000]}
        return {"c": _store(folder, key, ".so", so_tmp.read_bytes())}


def _open_library(folder: Path, man: dict, compiler: str | None):
    """The manifest's verified shared library (None for the numpy backend); a recorded build failure
    gives the one warning (or the ConfigError of UDESMC_BACKEND=c)."""
    if not _want_c() or compiler is None:
        return None, None
    if man.get("c"):
        path, data = _verified(folder, man["c"])
        return _load_library(path, data), path
    _no_c(f"the C compiler {compiler} failed: {man.get('c_error', 'no library recorded')}")
    return None, None


def _load_entry(folder: Path, key: str, structure, compiler: str | None = None) -> Kernel:
    """Load and verify a cache entry; raises on anything missing, malformed or corrupted."""
    man = json.loads((folder / f"{key}.json").read_text())
    if man.get("format") != FORMAT or man.get("key") != key or tuple(man.get("structure", ())) != tuple(structure):
        raise ValueError("manifest does not match")
    py_path, py_data = _verified(folder, man["python"])
    files = [py_path]
    py = _import_py(py_path, f"udesmc_generated_{key}_{man['python']['sha256'][:12]}", py_data)
    if tuple(py.STRUCTURE) != tuple(structure):
        raise ValueError("generated module structure does not match")
    c_src = _verified(folder, man["source"])[0]
    lib, so_path = _open_library(folder, man, compiler)
    if so_path is not None:
        files.append(so_path)
    return Kernel(structure, py, lib, files, key=key, folder=folder, compiler=compiler, c_source=c_src)


def _build_entry(folder: Path, key: str, structure, compiler: str | None) -> None:
    """Derive, generate, compile and write a cache entry (manifest last)."""
    from .codegen import c_source, eliminate, python_source
    from .symbolic import derive

    model = derive(structure)
    elim = eliminate(model)
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)     # private whatever the umask (a 0777 one is refused)
    source = c_source(model, elim)
    manifest = {"format": FORMAT, "key": key, "structure": list(structure), "code": code_version(),
                "python": _store(folder, key, ".py", python_source(model, elim).encode()),
                "source": _store(folder, key, ".c", source.encode()), "c": None}
    if compiler is not None:
        manifest.update(_compile_entry(folder, key, source, compiler))
    atomic_write_bytes(folder / f"{key}.json", json.dumps(manifest, indent=1).encode(), mode=0o644)


_TEMPORARY: list = []


def _temporary_cache() -> Path:
    """The private temporary cache folder of this process (one, created on first use, removed at its exit)."""
    if not _TEMPORARY:
        import atexit

        folder = Path(tempfile.mkdtemp(prefix="udesmc-cache-"))
        _TEMPORARY.append(folder)
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return _TEMPORARY[0]


def clear_memory() -> None:
    """Forget the kernels and extensions loaded in this process (the next load reads the disk cache again)."""
    _MEMO.clear()
    _WARNED.clear()


def load_kernel(structure: tuple[int, ...], folder: str | Path | None = None) -> Kernel:
    """The kernel of a robot structure: from memory, else from the cache, else derived and cached.

    A cache folder that cannot be written falls back to a private temporary one.
    Without a C compiler, or with one that fails, the kernel is the numpy one and ONE
    :class:`CompilerWarning` says why.

    Parameters
    ----------
    structure : tuple of int
        Links per arm.
    folder : str or Path, optional
        Cache folder (default :func:`cache_dir`).

    Returns
    -------
    Kernel

    Raises
    ------
    ConfigError
        If ``UDESMC_BACKEND`` has an unknown value, or is "c" and the C kernel cannot be built.
    """
    from ..config import check_private_folder
    from ..config.robot import check_structure

    structure = tuple(int(n) for n in structure)
    check_structure(structure)
    folder = Path(folder) if folder is not None else cache_dir()
    check_private_folder(folder, "the cache folder")
    compiler = find_compiler() if _want_c() else None
    if compiler is None and _want_c():
        _no_c("no C compiler found ($CC, cc, gcc, clang)")
    key = cache_key(structure, compiler)
    memo_key = (str(folder), key)
    if memo_key in _MEMO:
        return _MEMO[memo_key]
    with _BUILD_LOCK:             # one thread loads or builds; the others then find it in memory
        if memo_key in _MEMO:
            return _MEMO[memo_key]
        try:
            kernel = _load_entry(folder, key, structure, compiler)
        except ConfigError:
            raise
        except Exception as exc:  # missing, partial, corrupted or foreign entry: re-derive
            if not isinstance(exc, FileNotFoundError):
                log.info("udesmc: cache entry %s unusable (%s); re-deriving", key, exc)
            try:
                _build_entry(folder, key, structure, compiler)
            except OSError as exc2:
                log.warning("udesmc: cache folder %s not writable (%s); using a temporary one", folder, exc2)
                folder = _temporary_cache()
                _build_entry(folder, key, structure, compiler)
            kernel = _load_entry(folder, key, structure, compiler)
        _MEMO[memo_key] = kernel
    return kernel


def load_extension(kernel: Kernel, name: str, code: str, source, functions):
    """A shared library of the kernel's generated C source followed by `source()`, cached like the kernel.

    The model knows nothing of what an extension computes: the caller gives the extra
    C source (built lazily, on a cache miss only), a hash `code` of everything that
    determines it, and the table of the functions it exports.

    Parameters
    ----------
    kernel : Kernel
        A kernel from :func:`load_kernel`.
    name : str
        A name for the extension (part of its key).
    code : str
        Hash of the code that generates `source` (part of its key: a change rebuilds).
    source : callable
        ``source() -> str``, the C source appended to the kernel's.
    functions : sequence of udesmc.model.cabi.CFunction
        The exported functions (their prototypes are part of the key; the caller binds them).

    Returns
    -------
    ctypes.CDLL or None
        None for a numpy kernel, or if the compiler failed (ONE :class:`CompilerWarning`).

    Raises
    ------
    ConfigError
        If ``UDESMC_BACKEND=c`` and the extension cannot be built.
    """
    if kernel.lib is None or kernel.c_source is None:
        return None
    protos = "\n".join(f.prototype() for f in functions)
    key = "x" + hashlib.sha256(json.dumps([kernel.key, name, code, protos]).encode()).hexdigest()[:20]
    memo_key = (str(kernel.folder), key)
    if memo_key in _MEMO:
        return _MEMO[memo_key]
    folder = Path(kernel.folder)

    def load(folder):
        man = json.loads((folder / f"{key}.json").read_text())
        if man.get("format") != FORMAT or man.get("key") != key or man.get("base") != kernel.key:
            raise ValueError("manifest does not match")
        return _open_library(folder, man, kernel.compiler)[0]

    def build(folder):
        full = kernel.c_source.read_text() + "\n" + source()
        manifest = {"format": FORMAT, "key": key, "base": kernel.key, "name": name,
                    "source": _store(folder, key, ".c", full.encode())}
        manifest.update(_compile_entry(folder, key, full, kernel.compiler))
        atomic_write_bytes(folder / f"{key}.json", json.dumps(manifest, indent=1).encode(), mode=0o644)

    with _BUILD_LOCK:              # one thread loads or builds; the others then find it in memory
        if memo_key in _MEMO:
            return _MEMO[memo_key]
        try:
            lib = load(folder)
        except ConfigError:
            raise
        except Exception as exc:   # missing or damaged: rebuild
            if not isinstance(exc, FileNotFoundError):
                log.info("udesmc: extension %s unusable (%s); rebuilding", key, exc)
            try:
                build(folder)
            except OSError as exc2:  # a full disk or a folder no longer writable: the job goes on from a temporary one
                log.warning("udesmc: cache folder %s not writable (%s); using a temporary one", folder, exc2)
                folder = _temporary_cache()
                build(folder)
            lib = load(folder)
        _MEMO[memo_key] = lib
    return lib
