"""Benchmark: per-file incremental ingest. A folder of N small logs (default 1,000; one experiment, no manifest, as
users drop them into data/raw/flights/<folder>/), ingested by ``run_ingest`` (the function ``dvc repro ingest``
runs) from scratch, then again after adding one log, with the ingest cache (``ingest.cache_dir``).

The logs are pieces of the real DJI Air 2S AirData export (../shared/data/real/dji_air2s_airdata.csv, all 46
columns; ROWS rows each, cut at successive offsets and written with the export's own header), or, without the
shared data, synthetic AirData fixtures (said so in the output).

Prints the wall time of: the from-scratch ingest without a cache, the from-scratch ingest filling the cache
(cold), the unchanged re-run (warm) and the re-run after adding one log, each in-process (imports excluded), and the
ratio added / from-scratch. Target: adding one <= 2 % of from-scratch (issue 11). Also checks that the outputs
after adding one equal a from-scratch ingest of the new folder byte for byte. For context (no target), the same
two cases as whole processes (`python -c` running run_ingest: interpreter start and imports included, as `dvc
repro ingest` pays them; DVC's own hashing of the folder is not included).

    .venv/bin/python benchmarks/bench_ingest_incremental.py [--logs 1000] [--rows 600]
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

REAL = ROOT.parent / "shared" / "data" / "real" / "dji_air2s_airdata.csv"


def make_logs(folder: Path, n: int, rows: int) -> str:
    folder.mkdir(parents=True)
    if REAL.is_file():
        lines = REAL.read_bytes().splitlines(keepends=True)
        head, body = lines[0], lines[1:]
        for k in range(n + 2):
            a = (k * 97) % max(1, len(body) - rows)
            (folder / f"log{k:05d}.csv").write_bytes(head + b"".join(body[a:a + rows]))
        how = f"pieces of {rows} rows of the real DJI Air 2S export ({REAL.name}, {len(head.split(b','))} columns)"
    else:
        from tests.flightlogs import writers as W

        for k in range(n + 2):
            W.write_airdata(folder / f"log{k:05d}.csv", *W.circle(duration=rows / 10.0, radius=5.0 + k % 7))
        how = f"SYNTHETIC AirData fixtures of {rows} rows (../shared/data/real not available)"
    return how


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--logs", type=int, default=1000)
    ap.add_argument("--rows", type=int, default=600)
    a = ap.parse_args(argv)

    from pipeline.flightlogs.config import IngestConfig
    from pipeline.flightlogs.ingest import output_paths, run_ingest

    with tempfile.TemporaryDirectory(prefix="incr-") as tmp:
        tmp = Path(tmp)
        spare = tmp / "spare"
        how = make_logs(spare, a.logs, a.rows)
        flights = tmp / "flights" / "drop"
        flights.mkdir(parents=True)
        logs = sorted(spare.iterdir())
        for p in logs[:-2]:
            shutil.move(str(p), flights / p.name)
        cache = tmp / "cache"

        def run(tag, cache_dir):
            out = tmp / tag
            cfg = IngestConfig(cache_dir=None if cache_dir is None else str(cache_dir))
            t = time.perf_counter()
            res = run_ingest([(tmp / "flights", "")], output_paths(out), out / "ingest.json", cfg, base=tmp)
            dt = time.perf_counter() - t
            return dt, res, {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}

        run("warmup", None)   # numba kernels compiled / loaded, page cache warm: all runs see the same machine
        t_plain, res, _ = run("plain", None)
        t_cold, _, _ = run("cold", cache)
        t_warm, resw, _ = run("warm", cache)
        shutil.move(str(logs[-2]), flights / logs[-2].name)
        t_add, resa, got = run("added", cache)
        _, _, ref = run("scratch_after", None)
        same = got == ref

        def process(tag, cache_dir):
            code = ("import sys; sys.path.insert(0, sys.argv[1]); from pathlib import Path; "
                    "from pipeline.flightlogs.config import IngestConfig; "
                    "from pipeline.flightlogs.ingest import output_paths, run_ingest; t = Path(sys.argv[2]); "
                    "run_ingest([(t / 'flights', '')], output_paths(t / sys.argv[3]), t / sys.argv[3] / 'i.json', "
                    "IngestConfig(cache_dir=None if sys.argv[4] == '-' else sys.argv[4]), base=t)")
            t = time.perf_counter()
            subprocess.run([sys.executable, "-c", code, str(ROOT), str(tmp), tag, str(cache_dir or "-")], check=True)
            return time.perf_counter() - t

        p_plain = process("p_plain", None)
        shutil.move(str(logs[-1]), flights / logs[-1].name)
        p_add = process("p_added", cache)
    print(f"== bench_ingest_incremental: {a.logs} logs ({how}); {res.n_samples} samples")
    print(f"   from scratch, no cache : {t_plain:7.2f} s")
    print(f"   from scratch, cold     : {t_cold:7.2f} s  (fills the cache)")
    print(f"   unchanged re-run       : {t_warm:7.3f} s  ({resw.n_cached} cached, {resw.n_read} read, "
          f"{resw.n_experiments_cached} experiments replayed)")
    print(f"   after adding one log   : {t_add:7.3f} s  ({resa.n_cached} cached, {resa.n_read} read, "
          f"{resa.n_experiments_cached} experiments replayed)")
    ratio = t_add / t_plain
    print(f"   added / from scratch   : {100 * ratio:.2f} %  (target <= 2 %)  {'PASS' if ratio <= 0.02 else 'FAIL'}")
    print(f"   outputs after adding one == a from-scratch ingest of the new folder: {same}")
    print(f"   as whole processes (imports included; context, no target): from scratch {p_plain:.2f} s, "
          f"adding one {p_add:.2f} s ({100 * p_add / p_plain:.0f} %)")
    return 0 if ratio <= 0.02 and same else 1


if __name__ == "__main__":
    sys.exit(main())
