"""Generated numeric kernels and their on-disk cache: the build (:mod:`udesmc.model.build`: compiler, cache, keys)
and the kernel at run time (:mod:`udesmc.model.runtime`; its in-place stepper :class:`udesmc.model.rk4.Stepper`),
re-exported here so that their old paths keep working.
"""

from __future__ import annotations

from .abi import MODEL_FUNCTIONS
from .build import (BACKENDS, CompilerWarning, backend, cache_dir, cache_key, clear_memory, code_version,
                    compiler_identity, find_compiler, load_extension, load_kernel)
from .build import (_BUILD_LOCK, _MEMO, _TEMPORARY, _compiler_identity, _load_entry, _sha,  # noqa: F401
                    atomic_write_bytes, platform)
from .cabi import Arg, CFunction
from .rk4 import Stepper
from .runtime import Kernel
from ..errors import ConfigError  # noqa: F401  (its old path)

__all__ = ["Kernel", "Stepper", "MODEL_FUNCTIONS", "Arg", "CFunction", "CompilerWarning", "load_kernel", "load_extension",
           "backend", "cache_dir", "cache_key", "code_version", "compiler_identity", "clear_memory", "BACKENDS"]
