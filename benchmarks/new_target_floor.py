"""How much of a new target's time is kernels and how much the glue between them.

    python benchmarks/new_target_floor.py [--missions 200]

Needs the default pipeline outputs (`make repro`). On the test missions with N >= 40 among the first --missions,
right after a `plan` (as `bench_online.py` measures), it times every numba kernel `Planner.on_new_target` calls,
run alone on prepared inputs — the new node's obstacle row, `fleet_insertions`, the context scoring
(`_mission_rows`), the swarm-size scoring, `insertions`, `route_costs`, `route_symbols`, `_route_beliefs` — against
the whole `on_new_target` on the same mission (the anchor). The difference is Python and numpy glue: what fusing the
levels into their kernels could save.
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
from pipeline.geometry import _inside_lengths  # noqa: E402
from pipeline.inference import Planner, PlannerConfig  # noqa: E402
from pipeline.inference.belief import _score_rows  # noqa: E402
from pipeline.inference.mission import MissionScorer, _mission_rows, fleet_insertions  # noqa: E402
from pipeline.inference.route import RouteScorer, _route_beliefs  # noqa: E402
from pipeline.inference.tours import insertions, pad, route_costs, route_symbols  # noqa: E402
from pipeline.io import read_table  # noqa: E402
from pipeline.scenarios import missions_from_tables  # noqa: E402
from pipeline.worldmodel import WorldModel  # noqa: E402


def kernel_calls(P: Planner, d, m, xyz):
    """A closure calling every kernel of ``P.on_new_target(d, m, xyz)`` on prepared inputs (first UAV's route)."""
    inst2 = m.add_target(xyz)
    scene = d.scene.with_target(inst2, P.lex.grid)
    routes = [np.asarray(r, dtype=np.int64) for r in d.routes]
    R, lens = pad(routes)
    ms = MissionScorer(P.lex, scene, P.config.mission, P._contexts)
    vis, bit = np.zeros(len(routes), np.int64), P._letter_bit(scene)
    _, _, fly, la, ia, ca, ma = fleet_insertions(scene.D, scene.O, R, lens, vis, scene.n, 1.0, d.masks, bit)
    cost_g = np.where(fly, ms.group_cost(la, ia, ca), 0.0)
    qs = fly.sum(1)
    ctxs = []
    for qv in sorted(set(qs.tolist())):
        sel = fly & (qs == qv)[:, None]
        sup, wmasks, c_hat = ms._context_arrays(ms.context(qv))
        ctxs.append((np.ascontiguousarray(ma[sel]), np.ascontiguousarray(cost_g[sel]), wmasks, c_hat, sup.log_p))
    u = int(np.flatnonzero(lens)[0])
    rsc = RouteScorer(P.lex, scene, P.config.route, P._route_supports)
    rsup, rchat = rsc.support(int(d.mission_ids[u]), int(d.masks[u]))
    keep = np.arange(len(routes)) != u
    nodes = inst2.nodes[:, :2]
    circles = np.array(m.static_obstacles[:, :3], dtype=np.float64).reshape(-1, 3)
    circles[:, 2] += m.d_min_obs
    p_rep = np.ascontiguousarray(np.broadcast_to(nodes[-1], (len(nodes) - 1, 2)))
    Jq, zq = np.zeros((len(qs), 5)), np.zeros(5)
    lex = P.lex

    def run():
        _inside_lengths(np.ascontiguousarray(nodes[:-1]), p_rep, circles)
        fleet_insertions(scene.D, scene.O, R, lens, vis, scene.n, 1.0, d.masks, bit)
        for a in ctxs:
            _mission_rows(*a, 0.5, 1.0, 12.0)
        _score_rows(Jq, zq, 12.0)
        o = insertions(routes[u], scene.n, 0)
        n = np.full(len(o), o.shape[1], np.int64)
        c = route_costs(rsc.C, scene.xy, o, n, R[keep], lens[keep], 1.0, 1.0, 1.0)
        s = route_symbols(scene.letters, scene.xy, o, n, 1e-3)
        _route_beliefs(*s, lex.route_seq[rsup.ids], lex.route_len[rsup.ids], lex.route_sense[rsup.ids], c, rchat,
                       rsup.log_p, 1.0, 20.0, 3.0, True)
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
