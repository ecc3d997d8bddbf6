"""Per-file incremental ingest: with the cache, only new or changed logs are read, and the outputs are always those
of an ingest from scratch, byte for byte."""
from __future__ import annotations

import os
import shutil

import yaml

from pipeline.flightlogs import ingest_cache
from pipeline.flightlogs.config import IngestConfig
from pipeline.flightlogs.ingest import output_paths, run_ingest
from tests.flightlogs import writers as W
from tests.flightlogs.tables import output_bytes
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
    res = run_ingest([(root, "")], output_paths(out), out / "ingest.json", cfg, base=root.parent)
    return res, output_bytes(out)


def _rewrite_same_stat(f):
    """New bytes of the same size, and the old mtime put back."""
    st = f.stat()
    b = bytearray(f.read_bytes())
    i = b.rindex(b"P-GPS")
    b[i:i + 5] = b"ATTI_"
    f.write_bytes(bytes(b))
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))


def _check(tmp_path, root, cache, tag):
    """A cached run equals a from-scratch run of the same folder, byte for byte; returns the cached run's result."""
    res, got = _ingest(root, tmp_path / f"cached_{tag}", cache)
    _, ref = _ingest(root, tmp_path / f"scratch_{tag}")
    assert got.keys() == ref.keys(), tag
    for name in ref:
        assert got[name] == ref[name], (tag, name)
    return res


def test_incremental_ingest_reads_only_what_changed_and_equals_a_full_ingest(tmp_path, monkeypatch):
    monkeypatch.setattr(ingest_cache, "RACY_NS", 0)   # files written just now count as settled (see the racy test)
    root = _tree(tmp_path / "flights")
    cache = tmp_path / "cache"
    n_files = 2 + 3 + 3                      # exp1: 2, exp2: 2 + a bad file, plain: 3
    n_exp = 2 + 3                            # exp1, exp2 and one per plain log
    res = _check(tmp_path, root, cache, "cold")
    assert (res.n_cached, res.n_read, res.n_experiments_cached) == (0, n_files, 0)
    res = _check(tmp_path, root, cache, "warm")
    assert (res.n_cached, res.n_read, res.n_experiments_cached) == (n_files, 0, n_exp)  # rejections remembered too

    W.write_airdata(root / "plain" / "f9.csv", *tour(TARGETS[3:]), n_nofix=2)       # add one log
    res = _check(tmp_path, root, cache, "added")
    assert (res.n_cached, res.n_read, res.n_experiments_cached) == (n_files, 1, n_exp)

    (root / "plain" / "f0.csv").unlink()                                            # remove one
    res = _check(tmp_path, root, cache, "removed")
    assert (res.n_cached, res.n_read, res.n_experiments_cached) == (n_files, 0, n_exp)

    man = yaml.safe_load((root / "exp1" / "manifest.yaml").read_text())             # edit one manifest's origin
    man["origin"]["lat"] += 1e-4
    (root / "exp1" / "manifest.yaml").write_text(yaml.safe_dump(man, sort_keys=False))
    res = _check(tmp_path, root, cache, "manifest")
    assert (res.n_cached, res.n_read) == (n_files - 2, 2)                           # only exp1's two flights
    assert res.n_experiments_cached == n_exp - 1

    man = yaml.safe_load((root / "exp2" / "manifest.yaml").read_text())             # a manifest edit that keeps
    man["depot"]["x"] += 0.5                                                        # the flights: exp2 redone,
    (root / "exp2" / "manifest.yaml").write_text(yaml.safe_dump(man, sort_keys=False))   # its flights not re-read
    res = _check(tmp_path, root, cache, "manifest_text")
    assert (res.n_cached, res.n_read) == (n_files, 0) and res.n_experiments_cached == n_exp - 1

    _rewrite_same_stat(root / "plain" / "f1.csv")                                   # same size and mtime, new bytes
    res = _check(tmp_path, root, cache, "same_stat")
    assert res.n_read == 1                                       # the write changed ctime, which cannot be set back

    part = next((tmp_path / "cached_same_stat" / "samples").glob("part-*.parquet"))   # an output part (a hard
    with open(part, "r+b") as fh:                                # link to the cache's copy) edited in place
        fh.seek(8)
        fh.write(b"\xff")
    os.utime(part, ns=(1, 1))
    res = _check(tmp_path, root, cache, "edited_part")
    assert res.n_read == 1 and res.n_experiments_cached == n_exp - 1


def test_a_file_changed_in_the_second_it_was_hashed_is_hashed_again(tmp_path):
    """Timestamps are coarse: a same-size rewrite in the tick the file was recorded in looks unchanged to stat.
    As in git ("racily clean" entries), such a file is not trusted and hashed again."""
    root = _tree(tmp_path / "flights")
    cache = tmp_path / "cache"
    _check(tmp_path, root, cache, "cold")
    _rewrite_same_stat(root / "plain" / "f1.csv")
    res = _check(tmp_path, root, cache, "racy")
    assert res.n_read == 1 and res.n_experiments_cached == 0   # everything was written within RACY_NS


def test_a_changed_canon_parameter_or_a_lost_cache_reads_everything_again(tmp_path):
    root = _tree(tmp_path / "flights")
    cache = tmp_path / "cache"
    _ingest(root, tmp_path / "a", cache)
    cfg = IngestConfig(cache_dir=str(cache), canon=IngestConfig().canon.__class__(gap_s=2.0))
    res = run_ingest([(root, "")], output_paths(tmp_path / "b"), tmp_path / "b" / "i.json", cfg, base=root.parent)
    assert res.n_cached == 0
    shutil.rmtree(cache)
    res, _ = _ingest(root, tmp_path / "c", cache)
    assert res.n_cached == 0
    (cache / "entries.json").write_text("{ not json")                               # a damaged cache is ignored
    res, _ = _ingest(root, tmp_path / "d", cache)
    assert res.n_cached == 0 and res.n_read == 8


def test_write_report_is_write_json_byte_for_byte(tmp_path):
    import numpy as np

    from pipeline.flightlogs.ingest import FileReport, write_report
    from pipeline.io import write_json

    entries = [FileReport(file="a/ü \"x\".csv", experiment_id="a", flight_id="a/x.csv", format="airdata",
                          n_raw_rows=np.int64(7), n_rows_kept=5, n_invalid_rows=2, warnings=["w1", "<b>w2</b>"]),
               FileReport(file="a/manifest.yaml", experiment_id="a", status="rejected", format="manifest",
                          reason="bad\nline"),
               FileReport(file="b.csv", experiment_id="b", flight_id="b/b.csv", status="rejected", reason="x")]
    for rep in (entries, entries[:1], []):
        head = dict(n_files=len(rep), n_ok=1, n_rejected=np.int64(2), n_experiments=3)
        write_json({**head, "files": [r.as_dict() for r in rep]}, tmp_path / "ref.json")
        write_report(rep, tmp_path / "got.json", **head)
        assert (tmp_path / "got.json").read_bytes() == (tmp_path / "ref.json").read_bytes()
