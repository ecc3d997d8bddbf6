"""numba kernel caches are dropped when any source of the package changes (numba itself only notices its own file)."""
from __future__ import annotations

import os

from pipeline.kernel_cache import drop_stale_kernel_caches, sources_digest


def _package(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub" / "__pycache__").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "b.py").write_text("y = 2\n")
    caches = [pkg / "sub" / "__pycache__" / "b.k-3.py311.nbi", pkg / "sub" / "__pycache__" / "b.k-3.py311.1.nbc"]
    return pkg, caches


def _write(caches):
    for f in caches:
        f.write_bytes(b"compiled")


def test_caches_survive_unchanged_sources_and_go_when_another_module_changes(tmp_path):
    pkg, caches = _package(tmp_path)
    stamp = pkg / "__pycache__" / "kernels.stamp"
    _write(caches)
    assert drop_stale_kernel_caches(pkg, stamp)                  # no stamp yet: caches of unknown age are dropped
    assert not any(f.exists() for f in caches) and stamp.read_text() == sources_digest(pkg)
    _write(caches)
    assert not drop_stale_kernel_caches(pkg, stamp)              # nothing changed: kept
    assert all(f.exists() for f in caches)
    (pkg / "a.py").write_text("x = 10\n")                        # a module the cached kernel's file imports from
    assert drop_stale_kernel_caches(pkg, stamp)
    assert not any(f.exists() for f in caches)
    _write(caches)
    st = (pkg / "sub" / "b.py").stat()
    os.utime(pkg / "sub" / "b.py", ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))   # same size, newer
    assert drop_stale_kernel_caches(pkg, stamp)
    assert not any(f.exists() for f in caches)


def test_a_read_only_cache_directory_is_left_alone(tmp_path):
    pkg, caches = _package(tmp_path)
    _write(caches)
    stamp = tmp_path / "missing-dir" / "file-not-dir" / "kernels.stamp"
    (tmp_path / "missing-dir").mkdir()
    (tmp_path / "missing-dir" / "file-not-dir").write_text("")        # the stamp cannot be written
    assert not drop_stale_kernel_caches(pkg, stamp)
