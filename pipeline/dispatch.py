"""The same bytes on every x86-64 machine: numpy's and OpenBLAS's CPU dispatch pinned below AVX-512.

numpy picks its transcendental loops (``exp``, ``log``, ``sin``, ``cos``, ``arctan2`` …) by CPU at import time, and
on a CPU with AVX-512 they are different code whose results differ in the last bit from the AVX2 ones; OpenBLAS
likewise picks its matrix kernels by CPU. Measured (issue 24): a fresh clone's `make repro` on an AVX-512 EPYC left
43 of 78 outputs different from a lock made without AVX-512, from the first stage that calls ``np.arctan2`` on; with
numpy's AVX-512 paths disabled the stage reproduced the committed bytes. Importing :mod:`pipeline` therefore sets,
unless the environment already sets them, ``NPY_DISABLE_CPU_FEATURES`` to the AVX-512 groups and
``OPENBLAS_CORETYPE`` to Haswell (the kernels a Zen 2/3 or an Intel AVX2 machine gets by itself) — before numpy is
imported, which is the case in every stage (``python -m pipeline.stages.…``), the CLI and their worker processes
(which inherit the environment). numba needs nothing: without ``fastmath`` it neither reorders nor fuses floating
point operations on any target, and its ``exp``/``sin``/… are the C library's scalar functions (the e2e test runs
the smoke graph a second time with the kernels compiled for another CPU and compares the lock).

Promised: byte-identical outputs on x86-64 CPUs with AVX2 and FMA (Haswell or later, Zen or later), with or without
AVX-512, on the same package versions (the lock file's numpy, numba, OpenBLAS) and glibc. Not promised: other
architectures (arm64 has other numpy loops and OpenBLAS kernels), other library versions, or processes that import
numpy before :mod:`pipeline` (a notebook: set the two variables before starting it)."""
from __future__ import annotations

import os
import sys

__all__ = ["PINNED", "pin_cpu_dispatch", "numpy_uses_avx512"]

PINNED = {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR", "OPENBLAS_CORETYPE": "Haswell"}


def pin_cpu_dispatch(environ=os.environ) -> bool:
    """Set :data:`PINNED` in ``environ`` where unset; returns False when numpy is already imported (too late for
    this process; its children still get the setting). numpy's dispatch groups got these names in 2.4; an older
    numpy (outside the promise) is left as it is rather than handed names it may refuse."""
    if not _numpy_has_x86_levels():
        return False
    for k, v in PINNED.items():
        environ.setdefault(k, v)
    return "numpy" not in sys.modules


def _numpy_has_x86_levels() -> bool:
    from importlib.metadata import PackageNotFoundError, version

    try:
        major, minor = (int(p) for p in version("numpy").split(".")[:2])
    except (PackageNotFoundError, ValueError):
        return False
    return (major, minor) >= (2, 4)


def numpy_uses_avx512() -> bool:
    """Whether this process's numpy dispatches any loop to AVX-512 (False on a machine without it, or when pinned)."""
    from numpy._core._multiarray_umath import __cpu_features__

    return any(v for k, v in __cpu_features__.items() if k.startswith("AVX512") or k == "X86_V4")
