"""Per-file incremental ingest: with the cache, only new or changed logs are read, and the outputs are always those
of an ingest from scratch, byte for byte."""
from __future__ import annotations

import os
import shutil

import yaml

from pipeline.flightlogs.config import IngestConfig
from pipeline.flightlogs.ingest import TABLES, run_ingest
from tests.flightlogs import writers as W
from tests.flightlogs.test_manifest_ingest import TARGETS, _experiment, tour


def _tree(root):
    _experiment(root / "exp1")
    _experiment(root / "exp2", with_targets=False)
    (root / "exp2" / "zz_bad.csv").write_bytes(b"\x00\x01 not a log\n")
    man = yaml.safe_load((root / "exp2" / "manifest.yaml").read_text())
    man["flights"].append({"file": "zz_bad.csv", "uav": 3})
    (root / "exp2" / "manifest.yaml").write_text(yaml.safe_dump(man, sort_keys=False))
    e = root / "plain"                       # no manifest: every log of the folder, dwell-clustered targets
    e.mkdir()
    for k in range(3):
        W.write_airdata(e / f"f{k}.csv", *tour(TARGETS[k:k + 2]), n_nofix=2)
    return root


def _ingest(root, out, cache=None):
    cfg = IngestConfig(cache_dir=None if cache is None else str(cache))
    res = run_ingest([(root, "")], {n: out / f"{n}.parquet" for n in TABLES}, out / "ingest.json", cfg,
                     base=root.parent)
    return res, {n: (out / f"{n}.parquet").read_bytes() for n in TABLES} | {"report": (out / "ingest.json").read_bytes()}


def _check(tmp_path, root, cache, tag):
    """A cached run equals a from-scratch run of the same folder, byte for byte; returns the cached run's result."""
    res, got = _ingest(root, tmp_path / f"cached_{tag}", cache)
    _, ref = _ingest(root, tmp_path / f"scratch_{tag}")
    for name in ref:
        assert got[name] == ref[name], (tag, name)
    return res


def test_incremental_ingest_reads_only_what_changed_and_equals_a_full_ingest(tmp_path):
    root = _tree(tmp_path / "flights")
    cache = tmp_path / "cache"
    n_files = 2 + 3 + 3                      # exp1: 2, exp2: 2 + a bad file, plain: 3
    res = _check(tmp_path, root, cache, "cold")
    assert (res.n_cached, res.n_read) == (0, n_files)
    res = _check(tmp_path, root, cache, "warm")
    assert (res.n_cached, res.n_read) == (n_files, 0)    # the rejected file is remembered too

    W.write_airdata(root / "plain" / "f9.csv", *tour(TARGETS[3:]), n_nofix=2)       # add one log
    res = _check(tmp_path, root, cache, "added")
    assert (res.n_cached, res.n_read) == (n_files, 1)

    (root / "plain" / "f0.csv").unlink()                                            # remove one
    res = _check(tmp_path, root, cache, "removed")
    assert (res.n_cached, res.n_read) == (n_files, 0)

    man = yaml.safe_load((root / "exp1" / "manifest.yaml").read_text())             # edit one manifest's origin
    man["origin"]["lat"] += 1e-4
    (root / "exp1" / "manifest.yaml").write_text(yaml.safe_dump(man, sort_keys=False))
    res = _check(tmp_path, root, cache, "manifest")
    assert (res.n_cached, res.n_read) == (n_files - 2, 2)                           # only exp1's two flights

    f = root / "plain" / "f1.csv"                                                   # same size and mtime, new bytes
    st = f.stat()
    b = bytearray(f.read_bytes())
    i = b.rindex(b"P-GPS")
    b[i:i + 5] = b"ATTI_"
    f.write_bytes(bytes(b))
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
    res = _check(tmp_path, root, cache, "same_stat")
    assert res.n_read == 1                                                          # the hash decides, not the stat


def test_a_changed_canon_parameter_or_a_lost_cache_reads_everything_again(tmp_path):
    root = _tree(tmp_path / "flights")
    cache = tmp_path / "cache"
    _ingest(root, tmp_path / "a", cache)
    cfg = IngestConfig(cache_dir=str(cache), canon=IngestConfig().canon.__class__(gap_s=2.0))
    res = run_ingest([(root, "")], {n: tmp_path / "b" / f"{n}.parquet" for n in TABLES}, tmp_path / "b" / "i.json",
                     cfg, base=root.parent)
    assert res.n_cached == 0
    shutil.rmtree(cache)
    res, _ = _ingest(root, tmp_path / "c", cache)
    assert res.n_cached == 0
    (cache / "entries.json").write_text("{ not json")                               # a damaged cache is ignored
    res, _ = _ingest(root, tmp_path / "d", cache)
    assert res.n_cached == 0 and res.n_read == 8
