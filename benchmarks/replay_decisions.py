"""Replay the online planner's decisions and compare them bit for bit with a saved snapshot.

    python benchmarks/replay_decisions.py save SNAPSHOT.pkl [--missions 400]
    python benchmarks/replay_decisions.py compare SNAPSHOT.pkl [--missions 400]

Needs the default pipeline outputs (`make repro`). On the first --missions test missions and three planner configs
(default, rule=free_energy, no polish) it records each plan, a new target inserted into it (a seeded random point,
a few targets visited) and the first motion decision: routes, Δ, words, ids and every candidate table. `save` on
the code before a change, `compare` after it: a speed change must report 0 differences. Exit status 1 when some
differ (the first few are printed, with the keys that differ).
"""
from __future__ import annotations

import argparse
import dataclasses
import pickle
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.expert import ExpertConfig  # noqa: E402
from pipeline.inference import Planner, PlannerConfig  # noqa: E402
from pipeline.io import read_table  # noqa: E402
from pipeline.scenarios import missions_from_tables  # noqa: E402
from pipeline.worldmodel import WorldModel  # noqa: E402

R = dataclasses.replace


def _record(d) -> dict:
    out = {"routes": d.routes, "delta": tuple(d.delta.values()), "masks": d.masks.tolist(),
           "mission_ids": d.mission_ids.tolist(), "route_ids": d.route_ids.tolist(), "mission_words": d.mission_words,
           "route_words": d.route_words}
    for k, r in d.records.items():
        out[k] = (r.delta, r.surprise, r.candidates.to_dict(as_series=False))
    return out


def replay(n_missions: int) -> list:
    tabs = {k: read_table(ROOT / f"data/scenarios/{k}.parquet", k) for k in ("missions", "targets", "obstacles")}
    wm = WorldModel.load(ROOT / "models/worldmodel")
    ms = missions_from_tables(tabs["missions"], tabs["targets"], tabs["obstacles"], split="test")[:n_missions]
    base = PlannerConfig()
    res = []
    rng = np.random.default_rng(7)
    for cfg in (base, R(base, rule="free_energy"), R(base, route=R(base.route, polish=False))):
        planner = Planner(wm, cfg, ExpertConfig())
        for m in ms:
            d = planner.plan(m)
            res.append(_record(d))
            xyz = np.r_[rng.uniform(40, m.area[0] - 40), rng.uniform(40, m.area[1] - 40), m.altitude]
            visited = [min(len(r), int(rng.integers(0, 3))) for r in d.routes]
            res.append(_record(planner.on_new_target(d, m, xyz, visited=visited)))
            rec = planner.motion.initial_record(d)
            res.append((rec.delta, rec.surprise, rec.candidates.to_dict(as_series=False)))
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("save", "compare"))
    ap.add_argument("snapshot")
    ap.add_argument("--missions", type=int, default=400)
    a = ap.parse_args()
    res = replay(a.missions)
    if a.mode == "save":
        Path(a.snapshot).write_bytes(pickle.dumps(res))
        print(f"saved {len(res)} decisions to {a.snapshot}")
        return 0
    ref = pickle.loads(Path(a.snapshot).read_bytes())
    if len(ref) != len(res):
        print(f"snapshot has {len(ref)} decisions, this replay {len(res)}: different --missions?")
        return 1
    bad = [i for i, (x, y) in enumerate(zip(ref, res)) if pickle.dumps(x) != pickle.dumps(y)]
    for i in bad[:5]:
        x, y = ref[i], res[i]
        keys = [k for k in x if pickle.dumps(x[k]) != pickle.dumps(y[k])] if isinstance(x, dict) else ["motion record"]
        print(f"decision {i} ({('plan', 'new target', 'first motion')[i % 3]}) differs in {keys}")
    print(f"compared {len(res)} decisions: {len(bad)} differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
