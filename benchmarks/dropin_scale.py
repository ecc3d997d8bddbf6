"""The drop-in at scale as the user runs it (issue 25 §4): with N logs (default 1,000 of 1,000 rows, pieces of the
shared DJI Air 2S export) in data/raw/flights/, `dvc repro ingest` from scratch (no ingest cache) against the same
command after adding one log; each split into DVC before the stage (graph, status, hashing the deps), the stage's
process (Python start-up, imports, the work) and DVC after it (hashing and caching the outputs, the lock).

    python benchmarks/dropin_scale.py --repo .smoke [--logs 1000] [--rows 1000]

Works on a finished smoke run (`make smoke`); leaves the logs in data/raw/flights/scale_<time>/. Target: adding one
<= 10 % of from-scratch. "add one" runs right after the from-scratch run, so the warm server that run started
(`pipeline.stages.warm`) serves it; "add one, cold" adds another log with that server stopped first (a log added
later). Also times `dvc repro ingest` with nothing to do: DVC's own floor at this size."""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_ingest_incremental import make_logs  # noqa: E402
from dropin import stop_warm_servers  # noqa: E402

TARGET = 0.10


def timed_repro(repo: Path, env: dict) -> dict[str, float]:
    """`dvc repro ingest` split at the "Running stage" line and the stage's last log line."""
    dvc = str(Path(sys.executable).parent / "dvc")
    t0 = time.perf_counter()
    marks = {}
    with subprocess.Popen([dvc, "repro", "ingest"], cwd=repo, env=env, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True) as proc:
        for line in proc.stdout:
            now = time.perf_counter() - t0
            if line.startswith("Running stage 'ingest'"):
                marks["start"] = now
            elif " ingest INFO " in line and "files ingested" in line:
                marks["end"] = now
    total = time.perf_counter() - t0
    if proc.returncode:
        raise SystemExit(f"dvc repro ingest failed ({proc.returncode})")
    s, e = marks.get("start", 0.0), marks.get("end", total)
    return {"dvc before the stage": s, "the stage's process": e - s, "dvc after (outputs, lock)": total - e,
            "total": total}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repo", type=Path, required=True, help="a finished smoke run")
    ap.add_argument("--logs", type=int, default=1000)
    ap.add_argument("--rows", type=int, default=1000)
    a = ap.parse_args()
    repo = a.repo.resolve()
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}", CI="true")
    pool = repo / ".cache" / "scale_pool"
    shutil.rmtree(pool, ignore_errors=True)
    how = make_logs(pool, a.logs, a.rows)              # logs + 2 spare
    folder = repo / "data/raw/flights" / f"scale_{time.strftime('%Y%m%d_%H%M%S')}"
    folder.mkdir(parents=True)
    logs = sorted(pool.iterdir())
    for f in logs[:a.logs]:
        shutil.move(str(f), folder / f.name)
    shutil.rmtree(repo / ".cache/ingest", ignore_errors=True)     # from scratch: no per-file cache
    scratch = timed_repro(repo, env)
    shutil.move(str(logs[a.logs]), folder / logs[a.logs].name)
    added = timed_repro(repo, env)
    noop = timed_repro(repo, env)["total"]
    stop_warm_servers(repo)
    shutil.move(str(logs[a.logs + 1]), folder / logs[a.logs + 1].name)
    cold = timed_repro(repo, env)
    print(f"{a.logs:,} logs ({how}) in {folder.relative_to(repo)}")
    print(f"{'':<28}{'from scratch':>14}{'add one':>10}{'add one, cold':>15}")
    for k in scratch:
        print(f"{k:<28}{scratch[k]:>14.2f}{added[k]:>10.2f}{cold[k]:>15.2f}")
    print(f"dvc repro ingest with nothing to do: {noop:.2f} s ({noop / scratch['total']:.1%} of from scratch)")
    r, rc = added["total"] / scratch["total"], cold["total"] / scratch["total"]
    print(f"add one / from scratch: {r:.1%} (cold: {rc:.1%})   target <= {TARGET:.0%}: "
          f"{'met' if max(r, rc) <= TARGET else 'MISSED'}")
    return 0 if max(r, rc) <= TARGET else 1


if __name__ == "__main__":
    sys.exit(main())
