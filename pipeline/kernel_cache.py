"""numba's on-disk kernel caches, kept consistent with the sources.

numba (``cache=True``) invalidates a cached kernel when its own file changes, not when a kernel it calls from another
module does: after a ``git pull`` that edits, say, ``reduce.np_sum``, a kernel in ``inference/mission.py`` would load
the machine code it was compiled with — stale results or a crash. Importing :mod:`pipeline` therefore compares a
digest of every source file's stamp (modification time and size, numba's test for one file) with the one stored
beside the caches and, when they differ, drops every cached kernel of the package (they recompile on first use)."""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["sources_digest", "drop_stale_kernel_caches"]

ROOT = Path(__file__).resolve().parent
STAMP = ROOT / "__pycache__" / "kernels.stamp"


def sources_digest(root: Path = ROOT) -> str:
    """SHA-1 over the relative path, modification time and size of every ``*.py`` file under ``root`` (numba's own
    staleness test for one file, applied to all of them), in sorted order."""
    h = hashlib.sha1()
    for f in sorted(root.rglob("*.py")):
        st = f.stat()
        h.update(f"{f.relative_to(root).as_posix()}\0{st.st_mtime_ns}\0{st.st_size}\n".encode())
    return h.hexdigest()


def drop_stale_kernel_caches(root: Path = ROOT, stamp: Path = STAMP) -> bool:
    """Delete the package's numba caches (``__pycache__/*.nbi``, ``*.nbc``) unless ``stamp`` holds the current
    sources' digest, then store it. Returns whether caches were dropped. A read-only install is left as it is."""
    digest = sources_digest(root)
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        for f in root.rglob("__pycache__/*.nb[ic]"):
            f.unlink(missing_ok=True)
        stamp.parent.mkdir(parents=True, exist_ok=True)
        tmp = stamp.with_name(f"{stamp.name}.{os.getpid()}")
        tmp.write_text(digest)
        os.replace(tmp, stamp)
    except OSError:
        return False
    return True
