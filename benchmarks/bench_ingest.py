"""Benchmark: a real AirData export, replicated to N rows, through the paths users run, against pandas.

The input is ``../shared/data/real/dji_air2s_airdata.csv`` (a DJI Air 2S AirData export: 46 columns, every column
of the real file, ~340 bytes a row) repeated until it has N rows (default 10 million, ~3.4 GB), each copy shifted
in time so the stamps keep increasing. Each pipeline runs in a fresh process:
  * read_log: ``read_log`` (the one canonicaliser, the file read in blocks; the library call, which returns the
    whole flight in memory) and the samples written with ``SamplesWriter``;
  * ingest stage: ``run_ingest``, the function ``dvc repro ingest`` runs, on a folder holding the file as a
    single-UAV experiment (reads, canonicalises, hashes the file, detects dwells, writes the five tables); its
    per-flight path (``write_flight``: ``read_log_into`` straight into ``SamplesWriter``) is also what ``flyinf ingest``
    runs;
  * pandas: ``pandas.read_csv(usecols=...)`` of the same columns + unit conversion + the same pymap3d ENU
    conversion + ``DataFrame.to_parquet`` (no resampling, no validity, no dwells: strictly less work).
  * polars scan: polars' lazy CSV scan of those columns alone -- the parse ceiling of this machine and file.
Prints raw rows/s, the ratio to pandas and peak RSS (ru_maxrss of the measuring process).
Targets: >= 2 M rows/s, >= 1.4x pandas, <= 1.5 GB peak RSS at 10 M rows.

    nice .venv/bin/python benchmarks/bench_ingest.py [--rows 10000000] [--no-baseline] [--keep DIR]
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
REAL = ROOT.parent / "shared" / "data" / "real" / "dji_air2s_airdata.csv"


def generate(path: Path, n: int, src: Path = REAL) -> None:
    """``src`` repeated until ``n`` data rows; copy k is shifted by k times the flight's duration + 100 ms."""
    lines = src.read_bytes().splitlines(keepends=True)
    header, rows = lines[0], lines[1:]
    if not rows[-1].endswith(b"\n"):
        rows[-1] += b"\n"
    t = np.array([int(r.split(b",", 1)[0]) for r in rows], np.int64)
    rest = [r.split(b",", 1)[1] for r in rows]
    period = int(t[-1] - t[0]) + 100
    with open(path, "wb") as fh:
        fh.write(header)
        k, left = 0, n
        while left > 0:
            m = min(left, len(rows))
            stamps = (t[:m] - t[0] + k * period).tolist()
            fh.write(b"".join(b"%d,%s" % (s, r) for s, r in zip(stamps, rest[:m])))
            left -= m
            k += 1


def run_read_log(src: str, out: str) -> dict:
    from pipeline.flightlogs import read_log
    from pipeline.flightlogs.writer import SamplesWriter

    t0 = time.perf_counter()
    fl = read_log(src)
    with SamplesWriter(out) as w:
        w.write(fl.samples)
    t2 = time.perf_counter()
    return {"rows": fl.meta.n_raw_rows, "samples": fl.meta.n_samples, "total_s": t2 - t0}


def run_stage(src: str, out: str) -> dict:
    from pipeline.flightlogs.config import IngestConfig
    from pipeline.flightlogs.ingest import output_paths, run_ingest

    raw = Path(out) / "raw"
    raw.mkdir(parents=True, exist_ok=True)
    link = raw / Path(src).name
    if not link.exists():
        link.symlink_to(src)
    t0 = time.perf_counter()
    res = run_ingest([(raw, "")], output_paths(out), Path(out) / "ingest.json", IngestConfig(strict=True))
    t2 = time.perf_counter()
    return {"rows": res.report[0].n_raw_rows, "samples": res.n_samples, "total_s": t2 - t0}


def run_pandas(src: str, out: str) -> dict:
    import pandas as pd
    import pymap3d

    t0 = time.perf_counter()
    cols = ["time(millisecond)", "latitude", "longitude", "height_above_takeoff(feet)",
            "altitude_above_seaLevel(feet)", " xSpeed(mph)", " ySpeed(mph)", " zSpeed(mph)",
            " compass_heading(degrees)"]
    df = pd.read_csv(src, usecols=cols)
    t1 = time.perf_counter()
    n_rows = len(df)
    df = df[~((df["latitude"] == 0) & (df["longitude"] == 0))]
    res = pd.DataFrame({"t": df["time(millisecond)"] / 1000.0})
    h = df["height_above_takeoff(feet)"] * 0.3048
    e, n, u = pymap3d.geodetic2enu(df["latitude"].to_numpy(), df["longitude"].to_numpy(), h.to_numpy(),
                                   df["latitude"].iloc[0], df["longitude"].iloc[0], 0.0)
    res["x"], res["y"], res["z"] = e, n, u
    res["vx"] = df[" ySpeed(mph)"] * 0.44704
    res["vy"] = df[" xSpeed(mph)"] * 0.44704
    res["vz"] = -df[" zSpeed(mph)"] * 0.44704
    res["yaw"] = np.radians(90 - df[" compass_heading(degrees)"])
    res["lat"], res["lon"], res["alt"] = df["latitude"], df["longitude"], h
    res.to_parquet(out, compression="zstd")
    t2 = time.perf_counter()
    return {"rows": n_rows, "read_s": t1 - t0, "total_s": t2 - t0}


def run_scan(src: str, out: str) -> dict:
    """The ceiling: polars' lazy CSV scan of the same columns alone (no conversion, nothing written)."""
    import polars as pl

    from pipeline.flightlogs.csvlogs import airdata_plan

    plan = airdata_plan(Path(src))
    t0 = time.perf_counter()
    df = pl.scan_csv(src, schema_overrides=plan.numeric, infer_schema=False).select(list(plan.numeric)).collect()
    return {"rows": df.height, "total_s": time.perf_counter() - t0}


RUNS = {"read_log": run_read_log, "ingest stage": run_stage, "pandas": run_pandas, "polars scan": run_scan}


def _child(which: str, src: str, out: str) -> None:
    r = RUNS[which](src, out)
    ru = resource.getrusage(resource.RUSAGE_SELF)
    r["peak_rss_mb"] = ru.ru_maxrss / 1024
    r["cpu_s"] = ru.ru_utime + ru.ru_stime  # whole process, imports included
    print(json.dumps(r))


def _measure(which: str, src: Path, out: Path) -> dict:
    proc = subprocess.run([sys.executable, __file__, "--child", which, str(src), str(out)], capture_output=True,
                          text=True, cwd=ROOT)
    if proc.returncode:
        raise SystemExit(f"{which} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", type=int, default=10_000_000)
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--keep", default=None, help="keep the generated CSV in this folder")
    ap.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        _child(*a.child)
        return
    if not REAL.is_file():
        raise SystemExit(f"{REAL} is missing: this benchmark replicates that real export (no synthetic stand-in)")
    work = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="bench_ingest_"))
    work.mkdir(parents=True, exist_ok=True)
    src = work / f"air2s_x{a.rows}.csv"
    try:
        if not src.exists():
            t = time.perf_counter()
            generate(src, a.rows)
            print(f"generated {src.name}: {a.rows:,} rows, {src.stat().st_size / 1e6:,.0f} MB in "
                  f"{time.perf_counter() - t:.1f} s")
        size_mb = src.stat().st_size / 1e6
        with open(src) as fh:
            n_cols = len(fh.readline().split(","))
        print(f"machine: {os.cpu_count()} cpus; input {size_mb:,.0f} MB, {n_cols} columns (from {REAL.name})")
        # flush the freshly written CSV first: otherwise the kernel's writeback of GBs of dirty pages runs during
        # the first measured process and not during the others; then read it once so every run finds it cached
        os.sync()
        with open(src, "rb") as fh:
            while fh.read(1 << 26):
                pass
        load0 = os.getloadavg()[0]
        results = {}
        for k in ("read_log", "ingest stage") + (() if a.no_baseline else ("pandas", "polars scan")):
            out = work / k.replace(" ", "_")
            out.mkdir(exist_ok=True)
            results[k] = _measure(k, src, out / "samples.parquet" if k != "ingest stage" else out)
        print(f"load average before the runs: {load0:.2f}, after: {os.getloadavg()[0]:.2f} (2 cores shared: wall "
              "times depend on it)")
        print(f"{'pipeline':<14}{'rows':>12}{'wall s':>9}{'cpu s':>8}{'M rows/s':>10}{'M rows/cpu-s':>14}"
              f"{'MB/s':>8}{'peak RSS MB':>13}")
        for k, r in results.items():
            rate = r["rows"] / r["total_s"]
            print(f"{k:<14}{r['rows']:>12,}{r['total_s']:>9.2f}{r['cpu_s']:>8.2f}{rate / 1e6:>10.2f}"
                  f"{r['rows'] / r['cpu_s'] / 1e6:>14.2f}{size_mb / r['total_s']:>8.0f}{r['peak_rss_mb']:>13.0f}")
        for k in ("read_log", "ingest stage"):
            f = results[k]
            rate = f["rows"] / f["total_s"]
            line = (f"{k}: {rate / 1e6:.2f} M rows/s (target >= 2.00: {'PASS' if rate >= 2e6 else 'FAIL'}), peak RSS "
                    f"{f['peak_rss_mb']:.0f} MB (target <= 1536: {'PASS' if f['peak_rss_mb'] <= 1536 else 'FAIL'})")
            if "pandas" in results:
                ratio = results["pandas"]["total_s"] / f["total_s"]
                line += f", {ratio:.2f}x pandas (target >= 1.40: {'PASS' if ratio >= 1.4 else 'FAIL'})"
            print(line)
    finally:
        if not a.keep:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
