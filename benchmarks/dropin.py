"""The drop-in loop as a user runs it (issue 25 §4): one real log (the shared DJI Air 2S AirData export, 11.6 k
rows) dropped into a finished smoke run, then `dvc repro`; prints the loop's time by stage and checks that no file of
the simulated side was rewritten (their bytes and mtimes). Target: ≤ 20 s in all.

    python benchmarks/dropin.py                 # builds a finished smoke run in .smoke/ first (make smoke, ≈ 5 min)
    python benchmarks/dropin.py --repo .smoke   # reuses one (each call drops the log as a new experiment)

A stage's time is from its "Running stage" line to the next one, split at the stage's last own output line into
"process" (its Python start-up, imports and work, up to its last log line) and "dvc after" (the process's exit, DVC's
hashing and caching of its outputs and the rewrite of dvc.lock); "dvc: graph and status" is the time before the first
stage runs."""
from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
LOG = ROOT.parent / "shared/data/real/dji_air2s_airdata.csv"
TARGET_S = 20.0
FLIGHT_SIDE = {"ingest", "features_real", "gng_real", "belief_correction", "success_rate", "report"}


def sim_side(repo: Path) -> dict[str, tuple[str, int]]:
    """md5 and mtime of every output of every stage outside the flight side."""
    spec = yaml.safe_load((repo / "dvc.yaml").read_text())
    out = {}
    for name, st in spec["stages"].items():
        if name in FLIGHT_SIDE:
            continue
        for key in ("outs", "metrics", "plots"):
            for item in st.get(key, []) or []:
                p = repo / (next(iter(item)) if isinstance(item, dict) else item)
                for f in ([p] if p.is_file() else sorted(x for x in p.rglob("*") if x.is_file()) if p.is_dir() else []):
                    out[str(f.relative_to(repo))] = (hashlib.md5(f.read_bytes()).hexdigest(), f.stat().st_mtime_ns)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repo", type=Path, default=None, help="a finished smoke run (default: build one in .smoke/)")
    ap.add_argument("--log", type=Path, default=LOG)
    a = ap.parse_args()
    if not a.log.is_file():
        print(f"{a.log}: not here (../shared/data is absent); nothing measured")
        return 0
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    repo = a.repo
    if repo is None:
        subprocess.run(["make", "smoke"], cwd=ROOT, check=True, env=env)
        repo = ROOT / ".smoke"
    repo = repo.resolve()
    dvc = str(Path(sys.executable).parent / "dvc")
    subprocess.run([dvc, "repro", "-q"], cwd=repo, check=True, env=env)        # finished: nothing left to run
    before = sim_side(repo)
    exp = repo / "data/raw/flights" / f"dropin_{time.strftime('%Y%m%d_%H%M%S')}"
    exp.mkdir(parents=True)
    shutil.copy(a.log, exp / a.log.name)
    rows = sum(1 for _ in open(a.log, "rb")) - 1
    t0 = time.perf_counter()
    marks = [("dvc: graph and status", t0)]
    last_own: dict[str, float] = {}       # the time of each stage's last own output line (its process is ending)
    with subprocess.Popen([dvc, "repro"], cwd=repo, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True) as proc:
        for line in proc.stdout:
            now = time.perf_counter()
            if line.startswith("Running stage '"):
                marks.append((line.split("'")[1], now))
            elif len(marks) > 1 and line.strip() and not line.startswith(("> ", "Updating lock file", "Use `dvc")):
                last_own[marks[-1][0]] = now
    total = time.perf_counter() - t0
    if proc.returncode:
        print(f"dvc repro failed ({proc.returncode})")
        return 1
    marks.append(("end", t0 + total))
    after = sim_side(repo)
    rewritten = sorted(k for k in before if after.get(k) != before[k])
    print(f"drop-in loop: {a.log.name} ({rows:,} rows) into {repo}")
    print(f"{'stage':<28}{'s':>8}{'process':>10}{'dvc after':>11}")
    for (name, t), (_, t_next) in zip(marks, marks[1:]):
        own = last_own.get(name)
        split = f"{own - t:>10.2f}{t_next - own:>11.2f}" if own is not None else ""
        print(f"{name:<28}{t_next - t:>8.2f}{split}")
    verdict = "met" if total <= TARGET_S else "MISSED"
    print(f"{'total (dvc repro)':<28}{total:>8.2f}   target <= {TARGET_S:.0f} s: {verdict}")
    print(f"simulated-side files rewritten: {len(rewritten)} of {len(before)}"
          + (f" {rewritten[:5]}" if rewritten else ""))
    ran = {n for n, _ in marks[1:-1]}
    if ran != FLIGHT_SIDE:
        print(f"stages run: {sorted(ran)} (expected {sorted(FLIGHT_SIDE)})")
    return 0 if total <= TARGET_S and not rewritten else 1


if __name__ == "__main__":
    sys.exit(main())
