"""How much of a new target's time is kernels and how much the glue between them.

    python benchmarks/new_target_floor.py [--missions 200]

Needs the default pipeline outputs (`make repro`). On the test missions with N >= 40 among the first --missions,
right after a `plan` (as `bench_online.py` measures), it times the numba kernels `Planner.on_new_target` calls —
the scene's extension (`scene._extend`), the mission level (`mission._insertion_beliefs`) and the route level
(`route._insertion_beliefs`) — run alone on the arguments a real call passed them, against the whole
`on_new_target` on the same mission (the anchor). The difference is the Python between them.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.expert import ExpertConfig  # noqa: E402
from pipeline.inference import Planner, PlannerConfig  # noqa: E402
from pipeline.inference import mission as mission_mod  # noqa: E402
from pipeline.inference import route as route_mod  # noqa: E402
from pipeline.inference import scene as scene_mod  # noqa: E402
from pipeline.io import read_table  # noqa: E402
from pipeline.scenarios import missions_from_tables  # noqa: E402
from pipeline.worldmodel import WorldModel  # noqa: E402

KERNELS = ((scene_mod, "_extend"), (mission_mod, "_insertion_beliefs"), (route_mod, "_insertion_beliefs"))


def kernel_calls(P: Planner, d, m, xyz):
    """A closure calling the kernels of ``P.on_new_target(d, m, xyz)`` — the scene's extension, the mission level
    and the route level — on the very arguments that call passed them (captured once, by wrapping them)."""
    calls, saved = [], [getattr(mod, name) for mod, name in KERNELS]

    def spy(f):
        def g(*args):
            calls.append((f, args))
            return f(*args)
        return g

    try:
        for (mod, name), f in zip(KERNELS, saved):
            setattr(mod, name, spy(f))
        P.on_new_target(d, m, xyz)
    finally:
        for (mod, name), f in zip(KERNELS, saved):
            setattr(mod, name, f)

    def run():
        for f, args in calls:
            f(*args)
    return run


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", type=int, default=200)
    a = ap.parse_args()
    try:
        tabs = {k: read_table(ROOT / f"data/scenarios/{k}.parquet", k) for k in ("missions", "targets", "obstacles")}
        wm = WorldModel.load(ROOT / "models/worldmodel")
    except Exception as e:  # noqa: BLE001
        print(f"inputs missing ({e}); run `make repro` first", file=sys.stderr)
        return 2
    ms = [m for m in missions_from_tables(tabs["missions"], tabs["targets"], tabs["obstacles"], split="test")
          [: a.missions] if m.n_targets >= 40]
    P = Planner(wm, PlannerConfig(), ExpertConfig())
    rng = np.random.default_rng(2026)
    cold, warm, full = [], [], []
    for m in ms:
        d = P.plan(m)
        xyz = np.r_[rng.uniform(60, 200, 2), m.altitude]
        run = kernel_calls(P, d, m, xyz)
        run()                                              # compile outside the timings
        P.on_new_target(d, m, xyz)
        d = P.plan(m)                                      # caches as after a plan
        t0 = time.perf_counter()
        run()
        cold.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        run()
        warm.append(time.perf_counter() - t0)
        d = P.plan(m)
        t0 = time.perf_counter()
        P.on_new_target(d, m, xyz)
        full.append(time.perf_counter() - t0)
    k, f = np.median(cold), np.median(full)
    print(f"{len(ms)} test missions with N >= 40, each right after a plan (medians):")
    print(f"  the kernels alone      {k * 1e3:.3f} ms  (warm, run twice: {np.median(warm) * 1e3:.3f} ms)")
    print(f"  on_new_target (anchor) {f * 1e3:.3f} ms  -> kernels {k / f:.0%}, glue between them "
          f"{(f - k) * 1e3:.3f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
