"""Scale run (issue 11 §4): wall time and peak memory of each demonstration-side stage at a given number of
demonstrations, so the growth from the default 5,000 can be tabulated.

A clean copy of this commit is made in --workdir (`git clone`), its params.yaml gets
``scenarios.n_train = N``, ``scenarios.n_test = N / 5`` and the expert on the Dask backend (a
``distributed.LocalCluster`` of ``expert.n_jobs`` workers, or ``--scheduler ADDRESS``), and each stage's
``cmd`` from dvc.yaml runs in pipeline order (without DVC: its hashing is not measured). Memory is the peak of the
summed RSS of the stage's whole process tree (the stage and its Dask / loky workers), sampled every 0.2 s with
psutil; wall time is the process's. Prints a table and writes ``--json``.

    .venv/bin/python benchmarks/scale_stages.py --n-train 5000 --workdir /tmp/scale5k
    .venv/bin/python benchmarks/scale_stages.py --n-train 100000 --workdir /tmp/scale100k --json scale_100k.json
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("scenarios", "expert", "features_sim", "gng_sim", "worldmodel", "qlearning")


def _set(text: str, section: str, key: str, value: str) -> str:
    """``section.key: value`` in params.yaml text (the line under ``section:``), comments kept."""
    pat = re.compile(rf"(^{section}:\n(?:[ #].*\n|\n)*?  {key}: )([^#\n]*?)(\s*(#.*)?)$", re.M)
    new, n = pat.subn(lambda m: m.group(1) + value + m.group(3), text, count=1)
    if n != 1:
        raise SystemExit(f"params.yaml: no {section}.{key}")
    return new


def _peak_tree_rss(proc: subprocess.Popen) -> tuple[float, int]:
    import psutil

    p = psutil.Process(proc.pid)
    peak = 0
    t0 = time.perf_counter()
    while proc.poll() is None:
        try:
            rss = p.memory_info().rss + sum(c.memory_info().rss for c in p.children(recursive=True))
        except psutil.Error:
            rss = 0
        peak = max(peak, rss)
        time.sleep(0.2)
    return time.perf_counter() - t0, peak


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-train", type=int, required=True)
    ap.add_argument("--workdir", type=Path, required=True)
    ap.add_argument("--stages", nargs="+", default=list(STAGES))
    ap.add_argument("--scheduler", default=None, help="address of a running Dask scheduler (default: LocalCluster)")
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    import yaml

    if not (a.workdir / "dvc.yaml").exists():
        subprocess.run(["git", "clone", "-q", str(ROOT), str(a.workdir)], check=True)
        text = (a.workdir / "params.yaml").read_text()
        text = _set(text, "scenarios", "n_train", str(a.n_train))
        text = _set(text, "scenarios", "n_test", str(max(1, a.n_train // 5)))
        text = _set(text, "expert", "backend", "dask")
        if a.scheduler:
            text = _set(text, "expert", "dask_scheduler", a.scheduler)
        (a.workdir / "params.yaml").write_text(text)
    cmds = {k: v["cmd"] for k, v in yaml.safe_load((a.workdir / "dvc.yaml").read_text())["stages"].items()}
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}", CI="true")
    rows = []
    for stage in a.stages:
        proc = subprocess.Popen(cmds[stage], shell=True, cwd=a.workdir, env=env, stdout=subprocess.DEVNULL,
                                stderr=open(a.workdir / f"{stage}.log", "w"))
        wall, peak = _peak_tree_rss(proc)
        if proc.returncode:
            print(f"{stage}: FAILED (exit {proc.returncode}; see {a.workdir / (stage + '.log')})")
            rows.append({"stage": stage, "wall_s": round(wall, 1), "peak_rss_mb": round(peak / 2**20), "ok": False})
            break
        rows.append({"stage": stage, "wall_s": round(wall, 1), "peak_rss_mb": round(peak / 2**20), "ok": True})
        print(f"{stage:<14}{wall:>9.1f} s{peak / 2**20:>9.0f} MiB", flush=True)
    sizes = {p.name: sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) // 2**20
             for p in (a.workdir / "data" / "demos").glob("*") if p.is_dir()}
    res = {"n_train": a.n_train, "n_test": max(1, a.n_train // 5), "stages": rows, "demos_mib": sizes}
    print(json.dumps(res))
    if a.json:
        a.json.write_text(json.dumps(res, indent=2) + "\n")
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
