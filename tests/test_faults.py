"""Faults and hostile input: nothing read back is trusted, every failure is one line, a report folder is the old one
or the new one, limits are refused before work starts."""

from __future__ import annotations

import dataclasses
import errno
import io
import json
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from udesmc.config import check_private_folder, load_robot
from udesmc.config.robot import MAX_JOINTS, check_structure, parse_robot
from udesmc.errors import ConfigError, DesignError
from udesmc.report.cache import CacheWarning, cached
from udesmc.util import UntrustedData, dump_data, load_data

ROOT = Path(__file__).resolve().parents[1]


def _env(**extra):
    env = dict(os.environ, MPLBACKEND="Agg")
    env.update(extra)
    return env


def _cli(*args, env=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "udesmc", *args], capture_output=True, text=True, timeout=timeout,
                          env=env or _env())


def _one_error_line(stderr: str) -> str:
    """The one error line of a failed command (warnings above it are allowed, a traceback is not)."""
    assert "Traceback" not in stderr, stderr
    errors = [line for line in stderr.splitlines() if line.startswith("udesmc: error:")]
    assert len(errors) == 1, stderr
    return errors[0]


# --- the data format read back: arrays and JSON, checksummed ------------------------------------------------------

def test_data_round_trip_keeps_types_and_values():
    from udesmc.sim.metrics import TrackingMetrics

    fields = {f.name: np.arange(3.0) + i for i, f in enumerate(dataclasses.fields(TrackingMetrics))}
    m = TrackingMetrics(**fields)
    value = {"m": m, (1, "a"): [1.5, float("inf"), float("nan"), None, True, 2 + 3j, np.float64(0.1)],
             "ints": np.arange(4, dtype=np.int32), "t": ("x",)}
    back = load_data(dump_data(value))
    assert type(back["m"]) is TrackingMetrics
    for f in dataclasses.fields(TrackingMetrics):
        np.testing.assert_array_equal(getattr(back["m"], f.name), getattr(m, f.name))
    seq = back[(1, "a")]
    assert seq[0] == 1.5 and seq[1] == float("inf") and np.isnan(seq[2]) and seq[3:6] == [None, True, 2 + 3j]
    assert type(seq[6]) is np.float64 and seq[6] == 0.1
    assert back["ints"].dtype == np.int32 and back["t"] == ("x",)


def _rewrite(data: bytes, change) -> bytes:
    """The npz `data` with its members changed by change(dict of arrays) (checksum kept as it was)."""
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        members = {k: z[k] for k in z.files}
    change(members)
    buf = io.BytesIO()
    np.savez(buf, **members)
    return buf.getvalue()


def test_a_flipped_bit_fails_the_checksum():
    data = dump_data({"x": np.array([11.58, 2.0])})

    def flip(m):
        a = m["a0"].copy()
        a.view(np.uint8)[3] ^= 0x10               # one bit of 11.58
        m["a0"] = a
    with pytest.raises(UntrustedData, match="checksum"):
        load_data(_rewrite(data, flip))
    raw = bytearray(data)                          # a bit flipped in the file itself: zip's CRC or the checksum
    raw[len(raw) // 2] ^= 0x01
    with pytest.raises(UntrustedData):
        load_data(bytes(raw))


def test_a_foreign_class_or_a_pickle_is_never_run(tmp_path):
    marker = tmp_path / "ran"

    def forged(value):
        meta = json.dumps({"format": "udesmc-data-1", "value": value}).encode()
        from udesmc.util import _checksum
        buf = io.BytesIO()
        np.savez(buf, meta=np.frombuffer(meta, np.uint8),
                 checksum=np.frombuffer(_checksum(meta, []).encode(), np.uint8))
        return buf.getvalue()
    with pytest.raises(UntrustedData, match="not one of udesmc's"):
        load_data(forged({"dataclass": "subprocess:Popen", "fields": {"args": ["touch", str(marker)]}}))
    with pytest.raises(UntrustedData, match="not a data class"):
        load_data(forged({"dataclass": "udesmc.util:PlotResult", "fields": {}}))

    class Payload:
        def __reduce__(self):
            return (os.mkdir, (str(marker),))
    with pytest.raises(UntrustedData):
        load_data(pickle.dumps(Payload()))
    objects = io.BytesIO()
    np.savez(objects, meta=np.array([Payload()], dtype=object), checksum=np.zeros(1))
    with pytest.raises(UntrustedData):
        load_data(objects.getvalue())
    assert not marker.exists()


# --- the report cache -------------------------------------------------------------------------------------------

def _counting(value):
    calls = []

    def compute():
        calls.append(1)
        return value
    return compute, calls


def test_cache_reads_back_and_a_damaged_entry_is_recomputed_with_one_warning(tmp_path):
    value = {"table5": np.array([11.58, 3.2]), "name": "tuned"}
    compute, calls = _counting(value)
    first, hit1 = cached("kind", "key", compute, folder=tmp_path)
    second, hit2 = cached("kind", "key", compute, folder=tmp_path)
    assert (hit1, hit2, len(calls)) == (False, True, 1)
    np.testing.assert_array_equal(second["table5"], value["table5"])
    (entry,) = (tmp_path / "kind").iterdir()

    def double(m):                                 # what the issue saw: 11.58 read back as 23.16
        m["a0"] = m["a0"] * 2
    entry.write_bytes(_rewrite(entry.read_bytes(), double))
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        third, hit3 = cached("kind", "key", compute, folder=tmp_path)
    assert not hit3 and len(calls) == 2
    np.testing.assert_array_equal(third["table5"], [11.58, 3.2])
    msgs = [str(w.message) for w in seen if issubclass(w.category, CacheWarning)]
    assert len(msgs) == 1 and str(entry) in msgs[0] and "checksum" in msgs[0]
    assert cached("kind", "key", compute, folder=tmp_path)[1] and len(calls) == 2   # rewritten good
    entry.write_bytes(pickle.dumps(value))                                           # the old format
    with pytest.warns(CacheWarning, match="not used"):
        assert not cached("kind", "key", compute, folder=tmp_path)[1]


def test_a_failing_cache_write_only_warns(tmp_path, monkeypatch):
    import udesmc.report.cache as cache_module

    def full(path, data, mode=None):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
    monkeypatch.setattr(cache_module, "atomic_write_bytes", full)
    compute, calls = _counting([1.0])
    with pytest.warns(CacheWarning, match="No space left on device"):
        value, hit = cached("kind", "key", compute, folder=tmp_path)
    assert value == [1.0] and not hit and not list((tmp_path / "kind").iterdir())


def test_a_result_that_is_not_data_is_returned_uncached(tmp_path):
    compute, calls = _counting(object())
    with pytest.warns(CacheWarning, match="not kept"):
        assert not cached("kind", "key", compute, folder=tmp_path)[1]
    with pytest.warns(CacheWarning, match="not kept"):
        assert not cached("kind", "key", compute, folder=tmp_path)[1]
    assert len(calls) == 2


def test_context_objects_are_references_not_data(tmp_path):
    from udesmc.config import load_scenario
    from udesmc.model import load
    from udesmc.sim.scenario import prepare

    setup = prepare(dataclasses.replace(load_scenario(), duration=0.01), load())
    other = dataclasses.replace(setup, saturation=setup.saturation / 2)
    value = {"same": setup, "variant": other}
    with pytest.raises(TypeError):
        dump_data(value)                           # a robot is not data
    back = load_data(dump_data(value, {"setup": setup}), {"setup": setup})
    assert back["same"] is setup and back["variant"].robot is setup.robot
    assert back["variant"].saturation == setup.saturation / 2
    with pytest.raises(UntrustedData, match="not given"):
        load_data(dump_data(value, {"setup": setup}))


# --- folders another user can write ---------------------------------------------------------------------------

@pytest.mark.parametrize("mode", [0o777, 0o1777, 0o757])
def test_a_folder_others_can_write_is_refused(tmp_path, mode):
    folder = tmp_path / "cache"
    folder.mkdir(mode=0o700)
    check_private_folder(folder, "the cache folder")
    os.chmod(folder, mode)
    with pytest.raises(ConfigError) as info:
        check_private_folder(folder, "the cache folder")
    msg = str(info.value)
    assert str(folder) in msg and f"mode {mode:04o}" in msg and "writable by" in msg and "\n" not in msg
    assert ("a folder of your own" if mode & 0o1000 else f"chmod go-w {folder}") in msg
    compute, calls = _counting([1.0])
    cached("kind", "key", compute, folder=tmp_path / "own")       # a private one works
    os.chmod(tmp_path / "own", mode)
    with pytest.raises(ConfigError, match="writable by (every user|its group)"):
        cached("kind", "key", compute, folder=tmp_path / "own")
    assert len(calls) == 1


def test_the_cache_folder_is_refused_by_the_command_line_and_the_kernel(tmp_path):
    from udesmc.model.numeric import load_kernel

    folder = tmp_path / "shared"
    folder.mkdir()
    os.chmod(folder, 0o777)
    with pytest.raises(ConfigError, match="writable by every user"):
        load_kernel((1,), folder)
    r = _cli("model", env=_env(UDESMC_CACHE_DIR=str(folder)))
    assert r.returncode == 2 and f"{folder}: the cache folder is writable by every user" in _one_error_line(r.stderr)


def test_a_created_cache_folder_is_private_whatever_the_umask(tmp_path):
    """The report cache's and the kernel's: under umask 000 the kernel made its folder 0777 and the next command
    refused it ("the cache folder is writable by every user")."""
    from udesmc.model import numeric

    old = os.umask(0o000)
    try:
        cached("kind", "key", lambda: [1], folder=tmp_path / "new")
        numeric.clear_memory()
        numeric.load_kernel((1,), tmp_path / "kernels")
        numeric.clear_memory()
        numeric.load_kernel((1,), tmp_path / "kernels")               # the next process: its folder is not refused
    finally:
        os.umask(old)
        numeric.clear_memory()
    for p in (tmp_path / "new", tmp_path / "new" / "kind", tmp_path / "kernels"):
        assert p.stat().st_mode & 0o077 == 0


def test_an_entry_others_can_write_is_not_read_and_entries_are_written_private(tmp_path):
    old = os.umask(0o000)
    try:
        compute, calls = _counting([2.0])
        cached("kind", "key", compute, folder=tmp_path)
        (entry,) = (tmp_path / "kind").iterdir()
        assert entry.stat().st_mode & 0o777 == 0o600
        os.chmod(entry, 0o666)
        with pytest.warns(CacheWarning, match="writable by"):
            assert not cached("kind", "key", compute, folder=tmp_path)[1]
        assert len(calls) == 2 and entry.stat().st_mode & 0o777 == 0o600
    finally:
        os.umask(old)


# --- the kernel's compiled library ------------------------------------------------------------------------------

def test_the_library_loaded_is_the_checked_bytes(tmp_path):
    from udesmc.model import numeric

    numeric.clear_memory()
    k = numeric.load_kernel((1,), tmp_path)
    if k.lib is None:
        pytest.skip("no C compiler: the numpy backend")
    assert k.lib._name.startswith("/proc/self/fd/") or "udesmc-lib-" in k.lib._name
    so = next(tmp_path.glob("*.so"))
    data = bytearray(so.read_bytes())
    data[len(data) // 2] ^= 0xFF
    so.write_bytes(bytes(data))
    numeric.clear_memory()
    with pytest.raises(ValueError, match="hash mismatch"):
        numeric._load_entry(tmp_path, k.key, (1,), k.compiler)
    again = numeric.load_kernel((1,), tmp_path)                   # re-derived, not loaded
    assert again.lib is not None and numeric._sha(next(tmp_path.glob("*.so")).read_bytes()) != numeric._sha(data)
    so = next(tmp_path.glob("*.so"))
    assert so.stat().st_mode & 0o022 == 0
    os.chmod(so, 0o666)                                            # the right bytes, but anyone could change them
    numeric.clear_memory()
    with pytest.raises(ValueError, match="writable by"):
        numeric._load_entry(tmp_path, k.key, (1,), k.compiler)
    numeric.clear_memory()


def test_an_extension_built_on_a_full_disk_comes_from_a_temporary_folder(tmp_path, monkeypatch):
    from udesmc.model import build, numeric

    numeric.clear_memory()
    k = numeric.load_kernel((1,), tmp_path)
    if k.lib is None:
        pytest.skip("no C compiler: the numpy backend")
    real = numeric.atomic_write_bytes

    def full(path, data, mode=None):
        if Path(path).is_relative_to(tmp_path):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, data, mode)
    monkeypatch.setattr(build, "atomic_write_bytes", full)
    fn = numeric.CFunction("udesmc_seven", "long", (numeric.Arg("out", "double *", (1,)),))
    source = (fn.prototype() + "\nlong udesmc_seven(double *out) { out[0] = 7.0; return 0; }\n")
    lib = numeric.load_extension(k, "full-disk", "v1", lambda: source, (fn,))
    out = np.zeros(1)
    fn.bind(lib)(*fn.arguments(k.dims, out=out))
    assert out[0] == 7.0 and not list(tmp_path.glob("x*"))
    assert list(numeric._TEMPORARY[0].glob("x*.json"))
    numeric.clear_memory()


def test_the_fallback_temporary_cache_folder_is_removed_at_exit(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code = ("from udesmc.model import numeric; k = numeric.load_kernel((1,)); print(numeric._TEMPORARY[0]); "
            "assert k.folder == numeric._TEMPORARY[0]")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       env=_env(UDESMC_CACHE_DIR=str(blocker / "sub")))
    assert r.returncode == 0, r.stderr
    folder = Path(r.stdout.strip())
    assert folder.name.startswith("udesmc-cache-") and not folder.exists()


# --- one line for every failure ---------------------------------------------------------------------------------

def test_a_full_disk_is_one_line_and_the_old_report_stays(tmp_path, monkeypatch, capsys):
    import udesmc.report.writer as writer
    from udesmc.cli import main

    out = tmp_path / "r"
    assert main(["report", "--section", "model", "--out", str(out), "--quiet"]) == 0
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    capsys.readouterr()
    real = writer.atomic_write_bytes
    written = []

    def full(path, data, mode=None):
        if len(written) == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        written.append(path)
        real(path, data, mode)
    monkeypatch.setattr(writer, "atomic_write_bytes", full)
    assert main(["report", "--section", "model", "--out", str(out), "--quiet"]) == 1
    line = _one_error_line(capsys.readouterr().err)
    assert "No space left on device" in line and "free some space" in line
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]                 # no staging folder left


def test_memory_and_debug(monkeypatch, capsys):
    import udesmc.cli.model as model_cli
    from udesmc.cli import main

    def huge(args):
        raise MemoryError("Unable to allocate 119. GiB for an array with shape (16000000001, 1000)")
    monkeypatch.setattr(model_cli, "run", huge)          # the parser is built per call: it takes this one
    monkeypatch.delenv("UDESMC_DEBUG", raising=False)
    assert main(["model"]) == 1
    err = capsys.readouterr().err
    assert _one_error_line(err).startswith("udesmc: error: out of memory (Unable to allocate 119. GiB")
    assert main(["--debug", "model"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "MemoryError" in err
    monkeypatch.setenv("UDESMC_DEBUG", "1")
    assert main(["model"]) == 1 and "Traceback" in capsys.readouterr().err


def _singular_design(tmp_path) -> Path:
    text = (ROOT / "udesmc" / "data" / "paper_designs.toml").read_text()
    body = text[text.index("[designs.paper-smc-ude]"):].replace("paper-smc-ude", "singular")
    assert "tf = 0.05" in body
    path = tmp_path / "singular.toml"
    path.write_text(body.replace("tf = 0.05", "tf = 1e-300"))
    return path


def test_a_numerically_singular_design_diverges_the_same_on_both_backends(tmp_path):
    design = _singular_design(tmp_path)
    lines = {}
    for backend in ("c", "numpy"):
        r = _cli("simulate", "--design", str(design), env=_env(UDESMC_BACKEND=backend))
        assert r.returncode == 4, (backend, r.stderr)
        lines[backend] = _one_error_line(r.stderr)
        assert r.stderr.count("\n") == 1, r.stderr        # that line alone (the matrix exponential warned three times)
    assert lines["c"] == lines["numpy"] and "non-finite" in lines["c"]


def test_a_singular_run_in_a_batch_is_a_diverged_row_the_others_run_on(tmp_path):
    from udesmc.config.design import load_designs
    from udesmc.model import load
    from udesmc.config import load_scenario
    from udesmc.sim.design import build_controller
    from udesmc.sim.engine import run
    from udesmc.sim.scenario import prepare

    setup = prepare(dataclasses.replace(load_scenario(), duration=0.2), load())
    bad = load_designs(_singular_design(tmp_path), 6)[0]
    good = load_designs(None, 6)[-1]
    study = run(setup, [build_controller(bad, setup), build_controller(good, setup)], keep_going=True)
    rows = list(study.results.values())
    assert rows[0].diverged is not None and "non-finite" in rows[0].diverged
    assert rows[1].diverged is None and rows[1].t[-1] == pytest.approx(0.2)
    alone = run(setup, [build_controller(good, setup)])
    np.testing.assert_array_equal(rows[1].x, next(iter(alone.results.values())).x)


def test_observer_poles_beyond_floating_point_are_a_design_error():
    from udesmc.control.observer import observer_gain

    with pytest.raises(DesignError, match="beyond floating point"):
        observer_gain([[-20.0, -55.0], [-1e300, -2e300]])


# --- limits stated and enforced before work starts --------------------------------------------------------------

def _links(n):
    return [{"mass": 1.0, "length": 0.5, "com": 0.25, "inertia": 0.1}] * n


def test_a_robot_of_100000_links_is_refused_before_it_is_derived(monkeypatch, tmp_path):
    import udesmc.model.symbolic as symbolic

    def never(*a, **k):
        raise AssertionError("derivation started")
    monkeypatch.setattr(symbolic, "derive", never)
    doc = {"base": {"mass": 100.0, "inertia": 10.0},
           "arms": [{"mount": [0.5, 0.0], "mount_angle": 0.0, "links": _links(100_000)}]}
    with pytest.raises(ConfigError, match=f"at most {MAX_JOINTS} joints") as info:
        parse_robot(doc, "huge.toml")
    assert len(str(info.value)) < 300
    from udesmc.model.numeric import load_kernel
    with pytest.raises(ConfigError, match="at most"):
        load_kernel((100_000,), tmp_path)
    with pytest.raises(ConfigError, match="at most 8"):
        parse_robot({"base": {"mass": 1.0, "inertia": 1.0},
                     "arms": [{"mount": [0, 0], "mount_angle": 0, "links": _links(1)}] * 9}, "arms.toml")
    check_structure((MAX_JOINTS // 2, MAX_JOINTS - MAX_JOINTS // 2))           # the largest passes
    with pytest.raises(ConfigError):
        check_structure((MAX_JOINTS // 2, MAX_JOINTS - MAX_JOINTS // 2 + 1))
    body = "links = [" + ", ".join(["{mass=1,length=1,com=0,inertia=1}"] * 100_000) + "]"
    path = tmp_path / "huge.toml"
    path.write_text('[base]\nmass = 1.0\ninertia = 1.0\n[[arms]]\nmount = [0.5, 0.0]\nmount_angle = 0.0\n' + body)
    with pytest.raises(ConfigError, match="larger than the 1 MiB an input file may hold"):
        load_robot(path)
    import time

    t0 = time.perf_counter()                       # refused in well under a second (here ~0.1 s, 2 cores loaded)
    for refuse in (lambda: parse_robot(doc, "huge.toml"), lambda: load_robot(path)):
        with pytest.raises(ConfigError):
            refuse()
    assert time.perf_counter() - t0 < 1.0


def test_dev_zero_and_huge_sample_counts_are_one_line(tmp_path):
    r = _cli("model", "--params", "/dev/zero")
    assert r.returncode == 2 and "/dev/zero: larger than the 1 MiB" in _one_error_line(r.stderr)
    text = (ROOT / "udesmc" / "data" / "paper_scenario.toml").read_text()
    for old, new in (("sample_time = 0.001", "sample_time = 1e-9"), ("duration = 16.0", "duration = 1e12")):
        assert old in text
        sc = tmp_path / "s.toml"
        sc.write_text(text.replace(old, new))
        r = _cli("simulate", "--scenario", str(sc))
        assert r.returncode == 2 and "at most 1,000,000 are allowed" in _one_error_line(r.stderr)


def test_a_file_nested_too_deeply_is_one_line(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("name = " + "[" * 100_000 + "]" * 100_000)
    with pytest.raises(ConfigError, match="nested too deeply"):
        load_robot(path)


def test_a_long_value_is_cut_in_the_message():
    err = ConfigError("f.toml", "gains.lam", [25.0] * 1_000_000, "expected 6 numbers")
    assert len(str(err)) < 400 and "(6000000 characters)" in str(err) and str(err).endswith("expected 6 numbers")


def test_messages_are_one_line():
    from udesmc.sim.engine import _describe

    x = np.full((1, 2 * 30), np.nan)
    _, msg = _describe(x, np.ones(60), 0.5, ["c"], 30, 27)
    assert "\n" not in msg


# --- the report folder: old or new, signals, children -----------------------------------------------------------

_INTERRUPTED_WRITER = textwrap.dedent("""
    import os, signal, sys
    import udesmc.report.writer as writer
    from udesmc.cli import main

    real, count = writer.atomic_write_bytes, [0]
    def write(path, data, mode=None):
        count[0] += 1
        if count[0] == int(sys.argv[2]):
            os.kill(os.getpid(), getattr(signal, sys.argv[3]))
        real(path, data, mode)
    writer.atomic_write_bytes = write
    sys.exit(main(["report", "--section", "model", "--section", "blocks", "--out", sys.argv[1], "--quiet"]))
""")


@pytest.mark.parametrize("sig, code, word", [("SIGINT", 130, "interrupted"), ("SIGTERM", 143, "terminated")])
def test_a_signal_while_the_report_is_written_leaves_the_old_report(tmp_path, sig, code, word):
    from udesmc.report import ReportContext, write_report

    out = tmp_path / "r"
    write_report(ReportContext(sections=("model",)), out)
    (out / "blocks.md").write_text("# Blocks of an earlier run\n")
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    script = tmp_path / "w.py"
    script.write_text(_INTERRUPTED_WRITER)
    r = subprocess.run([sys.executable, str(script), str(out), "3", sig], capture_output=True, text=True,
                       timeout=600, env=_env())
    assert r.returncode == code and r.stderr.strip().splitlines()[-1] == f"udesmc: {word}", r.stderr
    assert "Traceback" not in r.stderr
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before                                          # the old report, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r", "w.py"] and not list(out.rglob("*.tmp"))
    r = subprocess.run([sys.executable, str(script), str(out), "0", sig], capture_output=True, text=True,
                       timeout=600, env=_env())
    assert r.returncode == 0, r.stderr
    assert (out / "blocks.md").read_text() != "# Blocks of an earlier run\n"   # the new report, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r", "w.py"]


def test_a_folder_with_other_files_is_not_replaced(tmp_path, capsys):
    from udesmc.cli import main

    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("keep")
    assert main(["report", "--section", "model", "--out", str(out), "--quiet"]) == 2
    assert "'thesis.tex', which no report writes" in _one_error_line(capsys.readouterr().err)
    assert [p.name for p in out.iterdir()] == ["thesis.tex"]


def test_a_link_to_a_report_folder_stays_a_link(tmp_path):
    from udesmc.report.writer import replace_folder

    replace_folder(tmp_path / "real", {"a.md": b"old"})
    (tmp_path / "real" / ".gitignore").write_text("*.png\n")                  # a hidden file is kept
    (tmp_path / "link").symlink_to(tmp_path / "real")
    replace_folder(tmp_path / "link", {"a.md": b"new"})
    assert (tmp_path / "link").is_symlink() and (tmp_path / "real" / "a.md").read_bytes() == b"new"
    assert (tmp_path / "real" / ".gitignore").read_text() == "*.png\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]


def test_a_stale_staging_folder_of_a_killed_run_is_removed(tmp_path):
    from udesmc.report.writer import replace_folder

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".r.udesmc-stage-{dead.stdout.strip()}-abc"
    stale.mkdir()
    (stale / "x.md.tmp").write_text("half")
    replace_folder(tmp_path / "r", {"a.md": b"1"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_a_forked_child_ends_with_its_parent(tmp_path):
    from udesmc.report.writer import ForkedCall

    c = ForkedCall(lambda: __import__("time").sleep(120))
    pid = c._pid
    c.cancel()
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)                                # gone and reaped
    code = textwrap.dedent("""
        import os, sys, time
        from udesmc.report.writer import ForkedCall
        c = ForkedCall(lambda: time.sleep(120))
        print(c._pid, flush=True)
        os.kill(os.getpid(), 9)                                   # the parent killed outright
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    child = int(r.stdout.split()[0])
    for _ in range(200):                                           # the kernel delivers SIGKILL to the orphan
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            break
        if Path(f"/proc/{child}/stat").exists() and Path(f"/proc/{child}/stat").read_text().split()[2] == "Z":
            break                                                 # dead, waiting for init to reap it
        __import__("time").sleep(0.05)
    else:
        pytest.fail(f"the forked child {child} outlived its parent")


# --- the tune's checkpoint and options --------------------------------------------------------------------------

def test_a_checkpoint_is_data_checked_before_it_is_resumed(tmp_path):
    from udesmc.studies.tune import _read_checkpoint

    ck = tmp_path / "tune.ckpt"
    marker = tmp_path / "ran"

    class Payload:
        def __reduce__(self):
            return (os.mkdir, (str(marker),))
    for content, why in ((pickle.dumps({"fingerprint": "x", "es": Payload()}), "not a udesmc tune checkpoint"),
                         (dump_data([1, 2, 3]), "does not hold what a tune checkpoint holds"),
                         (dump_data({"fingerprint": "fp"}), "does not hold what a tune checkpoint holds"),
                         (b"", "not a udesmc tune checkpoint")):
        ck.write_bytes(content)
        with pytest.raises(ConfigError, match=why) as info:
            _read_checkpoint(ck, "fp")
        assert str(ck) in str(info.value) and "\n" not in str(info.value)
    assert not marker.exists()
    with pytest.raises(ConfigError, match="/dev/zero: larger than the 256 MiB"):
        _read_checkpoint(Path("/dev/zero"), "fp")


def _checkpoint_state(best_size: int, size: int = 24) -> dict:
    from udesmc.studies.tune import Candidate

    return {"fingerprint": "fp", "tells": [(np.zeros((6, size)), np.zeros(6))], "evaluations": 6, "generations": 1,
            "best": Candidate(np.zeros(best_size), 1.0, 1.0, None), "history": [(6, 1.0)], "refused": 0,
            "diverged": 0, "wall_s": 0.0, "start_value": 1.0, "start": Candidate(np.zeros(size), 1.0, 1.0, None),
            "evaluated": [np.zeros((6, 0))]}


def test_a_checkpoint_of_the_wrong_shape_is_refused(tmp_path):
    """A checkpoint whose checksum holds but whose best candidate has 3 coordinates where the search has 24 ended
    in 'cannot reshape array of size 3 into shape (6,4)' (a traceback) when the tune finished."""
    from udesmc.studies.tune import _read_checkpoint

    ck = tmp_path / "tune.ckpt"
    ck.write_bytes(dump_data(_checkpoint_state(24)))
    assert _read_checkpoint(ck, "fp", 24)["generations"] == 1
    ck.write_bytes(dump_data(_checkpoint_state(3)))
    with pytest.raises(ConfigError, match="holds vectors of another size than this search's 24 coordinates"):
        _read_checkpoint(ck, "fp", 24)
    with pytest.raises(ConfigError, match="another size"):
        _read_checkpoint(ck, "fp", 12)


def test_tune_sizes_beyond_the_limits_are_refused_before_the_search(tmp_path, capsys):
    """--popsize 10^6 (with the budget at 12), --robust 10^6 and --validate 10^9 each ran on with no output."""
    from udesmc.cli import main
    from udesmc.studies.tune import TuneOptions
    from udesmc.studies.tune.options import MAX_ROBUST, MAX_VALIDATE

    with pytest.raises(ConfigError, match="popsize = 1000000: is more than the budget of 12 evaluations"):
        TuneOptions(budget=12, popsize=10**6)
    TuneOptions(budget=12, popsize=12)
    with pytest.raises(ConfigError, match=f"robust = 1000000: at most {MAX_ROBUST} plants"):
        TuneOptions(robust=10**6)
    code = main(["tune", "--out", str(tmp_path / "never.toml"), "--validate", "1000000000", "--quiet"])
    assert code == 2 and f"must be in [0, {MAX_VALIDATE:,}]" in _one_error_line(capsys.readouterr().err)
    assert not list(tmp_path.iterdir())


def test_a_design_and_its_record_are_written_both_or_neither(tmp_path, monkeypatch):
    """A full disk wrote a tuned design without its record (the .toml fitted, the .json did not)."""
    import udesmc.util as util

    a, b = tmp_path / "t.toml", tmp_path / "t.json"
    util.atomic_write_files({a: b"old design", b: b"old record"})
    real = util.atomic_write_bytes

    def full(path, data, mode=None):
        if Path(path).name.startswith(".t.json"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(path, data, mode)
    monkeypatch.setattr(util, "atomic_write_bytes", full)
    with pytest.raises(OSError, match="No space left on device") as info:
        util.atomic_write_files({a: b"new design", b: b"new record"})
    assert info.value.filename == str(b)
    assert (a.read_bytes(), b.read_bytes()) == (b"old design", b"old record")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.json", "t.toml"]      # nothing staged left
    from udesmc.studies.tune import record
    assert "atomic_write_files" in Path(record.__file__).read_text()                 # write_tuned writes through it


def test_tune_options_name_themselves(tmp_path):
    r = _cli("tune", "--out", str(tmp_path / "t.toml"), "--checkpoint", str(tmp_path))
    assert r.returncode == 2 and "--checkpoint" in _one_error_line(r.stderr) and "--out" not in r.stderr
    from udesmc.cli import build_parser

    tune = build_parser()._subparsers._group_actions[0].choices["tune"]
    (budget,) = [a for a in tune._actions if a.dest == "budget"]
    assert "at most" not in budget.help and "past it" in budget.help


def test_benchmark_limits_quick_prints_one_json_line():
    r = subprocess.run([sys.executable, str(ROOT / "analysis" / "benchmark_limits.py"), "--quick"],
                       capture_output=True, text=True, timeout=600, env=_env())
    assert r.returncode == 0, r.stderr
    (line,) = r.stdout.strip().splitlines()
    doc = json.loads(line)
    for case in ("robot_100000_links", "robot_29000_links_under_1MiB", "params_dev_zero", "sample_time_1e-9"):
        assert doc[case]["exit"] == 2 and not doc[case]["traceback"] and doc[case]["error_chars"] < 400
    assert doc["robot_29000_links_under_1MiB"]["file_bytes"] <= 1 << 20 < doc["robot_100000_links"]["file_bytes"]
