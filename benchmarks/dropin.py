"""The drop-in loop as a user runs it (issue 25 §4): one real log (the shared DJI Air 2S AirData export, 11.6 k
rows) dropped into a finished smoke run, then `dvc repro`; prints the loop's time by stage and checks that no file of
the simulated side was rewritten (their bytes and mtimes). Target: ≤ 20 s in all.

    python benchmarks/dropin.py                 # builds a finished smoke run in .smoke/ first (make smoke, ≈ 5 min)
    python benchmarks/dropin.py --repo .smoke   # reuses one (each call drops the log as a new experiment)
    python benchmarks/dropin.py --repo .smoke --split   # and each stage split into its process and DVC's work

The loop starts cold, as a user dropping a log in later would: any warm server of that checkout
(`pipeline.stages.warm`) is stopped first, so the first stage imports the libraries itself and starts a new one; with
`--warm` a server left from the previous run is kept (the loop right after a run).

A stage's time is from its "Running stage" line to the next one, split into "process" (the stage's Python process
from its first to its last sighting in /proc: start-up, imports and work) and "dvc" (the rest: DVC checking the
stage, hashing and caching its outputs, the run cache and the rewrite of dvc.lock); "dvc: graph and status" is the
time before the first stage runs."""
from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import threading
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


def watch_stages(seen: dict[str, list[float]], stop: threading.Event, period: float = 0.02) -> None:
    """Record when each stage's Python process (``python -m pipeline.stages.<module> [source]``) is first and last
    seen in /proc (every ``period`` s): its lifetime, Python start-up and imports included. Linux only (no /proc:
    nothing recorded)."""
    if not os.path.isdir("/proc"):
        return
    known: dict[str, tuple[str | None, float]] = {}   # pid -> (stage name or None, first seen)
    while not stop.is_set():
        now = time.perf_counter()
        for pid in os.listdir("/proc"):
            if not pid.isdigit():
                continue
            name, first = known.get(pid, (None, now))
            if name is None and now - first < 2.0:     # a new process: read again until it has exec'd python
                try:
                    with open(f"/proc/{pid}/cmdline", "rb") as f:
                        name = _stage_name(f.read().split(b"\0"))
                except OSError:
                    continue
            known[pid] = (name, first)
            if name is not None:
                seen.setdefault(name, [now, now])[1] = now
        time.sleep(period)


def _stage_name(argv: list[bytes]) -> str | None:
    """``gng_real`` for ``python -m pipeline.stages.gng real``; None for any other process."""
    i = next((k for k, a in enumerate(argv) if a.startswith(b"pipeline.stages.")), None)
    if i is None or b"-m" not in argv:
        return None
    mod = argv[i].decode().rsplit(".", 1)[1]
    src = argv[i + 1].decode() if i + 1 < len(argv) and argv[i + 1] in (b"sim", b"real") else ""
    return f"{mod}_{src}" if src else mod


def stop_warm_servers(repo: Path) -> int:
    """SIGTERM every warm server whose working directory is ``repo`` (Linux /proc), also one left from an earlier copy
    at the same path (its directory deleted); how many."""
    n = 0
    for pid in filter(str.isdigit, os.listdir("/proc") if os.path.isdir("/proc") else []):
        try:
            cmd = open(f"/proc/{pid}/cmdline", "rb").read()
            cwd = os.readlink(f"/proc/{pid}/cwd")
        except OSError:
            continue
        if b"from pipeline.stages.warm import serve" in cmd and Path(cwd.removesuffix(" (deleted)")) == repo:
            os.kill(int(pid), 15)
            n += 1
    if n:
        time.sleep(0.5)
    return n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repo", type=Path, default=None, help="a finished smoke run (default: build one in .smoke/)")
    ap.add_argument("--log", type=Path, default=LOG)
    ap.add_argument("--warm", action="store_true", help="keep a warm server left from the previous run (default: "
                    "stop it, a cold start)")
    ap.add_argument("--split", action="store_true", help="also split each stage into its process and DVC's work "
                    "(watches /proc from a thread, which itself costs a few seconds on 2 cores)")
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
    if not a.warm:
        stop_warm_servers(repo)
    exp = repo / "data/raw/flights" / f"dropin_{time.strftime('%Y%m%d_%H%M%S')}"
    exp.mkdir(parents=True)
    shutil.copy(a.log, exp / a.log.name)
    rows = sum(1 for _ in open(a.log, "rb")) - 1
    t0 = time.perf_counter()
    marks = [("dvc: graph and status", t0)]
    seen: dict[str, list[float]] = {}     # each stage process's first and last sighting in /proc
    stop = threading.Event()
    watcher = threading.Thread(target=watch_stages, args=(seen, stop), daemon=True)
    if a.split:
        watcher.start()
    with subprocess.Popen([dvc, "repro"], cwd=repo, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True) as proc:
        for line in proc.stdout:
            if line.startswith("Running stage '"):
                marks.append((line.split("'")[1], time.perf_counter()))
    stop.set()
    if a.split:
        watcher.join()
    total = time.perf_counter() - t0
    if proc.returncode:
        print(f"dvc repro failed ({proc.returncode})")
        return 1
    marks.append(("end", t0 + total))
    after = sim_side(repo)
    rewritten = sorted(k for k in before if after.get(k) != before[k])
    print(f"drop-in loop: {a.log.name} ({rows:,} rows) into {repo}")
    print(f"{'stage':<28}{'s':>8}{'process':>10}{'dvc':>11}")
    for (name, t), (_, t_next) in zip(marks, marks[1:]):
        life = seen.get(name)
        split = f"{life[1] - life[0]:>10.2f}{(t_next - t) - (life[1] - life[0]):>11.2f}" if life else ""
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
