"""The online planner on unseen test missions, every figure next to an anchor measured in this run.

    python benchmarks/bench_online.py [--missions 200] [--pyvrp-s 1.0]

Needs the default pipeline outputs (`make repro`): data/scenarios, data/demos (the expert solved the test
split) and models/worldmodel. Measures on the first --missions test missions (N 10..50):

(a) latency of ``Planner.plan`` (median, p95; and at N >= 45) and of ``on_new_target`` (a random new target
    per mission), each against re-running the GA–RF expert and PyVRP (--pyvrp-s budget) on the instance plus
    the new target — targets: plan <= 20 ms at N = 50, on_new_target <= 1 ms;
(b) plan cost under the expert's own objective (``paper`` mode), as a ratio to the expert's demonstration
    (target mean <= 1.05) and to cheapest insertion + 2-opt with the planner's swarm size (target mean < 1),
    for the default planner (the paper's argmin Δ) and the ablations (no 2-opt polish candidate, Δ + surprise);
(c) ``motion_step`` latency per UAV — filter predict + update + motion decision — with the EKF and with a
    500-particle PF (targets <= 0.2 ms, <= 2 ms), against one UAV-step of the expert's RF simulator, and the
    closed-loop simulation of whole missions against the expert's RF simulation of the same routes.
Exit status 1 if a target is missed, 2 if the inputs are missing.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
import polars as pl

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.baselines.insertion import cheapest_insertion  # noqa: E402
from pipeline.baselines.solvers import solve_pyvrp  # noqa: E402
from pipeline.control.simulator import SimConfig, simulate  # noqa: E402
from pipeline.expert import ExpertConfig, ExpertPlanner, simulate_rf  # noqa: E402
from pipeline.expert.objective import plan_objective  # noqa: E402
from pipeline.inference import Planner, PlannerConfig  # noqa: E402
from pipeline.io import read_table  # noqa: E402
from pipeline.scenarios import missions_from_tables  # noqa: E402
from pipeline.worldmodel import WorldModel  # noqa: E402

R = dataclasses.replace


def q(a, p):
    return float(np.quantile(np.asarray(a), p))


def new_target(m, rng):
    so = m.static_obstacles
    while True:
        p = rng.uniform([50, 50], [m.area[0] - 50, m.area[1] - 50])
        if not len(so) or np.all(np.hypot(p[0] - so[:, 0], p[1] - so[:, 1]) > so[:, 2] + m.d_min_obs + 5):
            return np.r_[p, m.altitude]


class Recorder:
    """Wraps a planner; keeps every motion context the simulator asks about (for the latency replay)."""

    def __init__(self, planner, keep):
        self.p, self.keep, self.motion = planner, keep, planner.motion

    def plan(self, inst, rng=None):
        return self.p.plan(inst, rng)

    def on_new_target(self, *a, **k):
        return self.p.on_new_target(*a, **k)

    def field_params(self, instance):
        return self.p.field_params(instance)

    def motion_step(self, ctx):
        self.keep.append(dataclasses.replace(ctx, x=ctx.x.copy(), P=ctx.P.copy(), others=ctx.others.copy()))
        return self.p.motion_step(ctx)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", type=int, default=200)
    ap.add_argument("--pyvrp-s", type=float, default=1.0, help="PyVRP time budget per re-solve [s]")
    ap.add_argument("--sim-missions", type=int, default=6, help="missions flown in closed loop for (c)")
    a = ap.parse_args()
    try:
        tabs = {k: read_table(ROOT / f"data/scenarios/{k}.parquet", k) for k in ("missions", "targets", "obstacles")}
        plans = read_table(ROOT / "data/demos/plans", "plans")
        wm = WorldModel.load(ROOT / "models/worldmodel")
    except Exception as e:  # noqa: BLE001
        print(f"inputs missing ({e}); run `make repro` first", file=sys.stderr)
        return 2
    ms = missions_from_tables(tabs["missions"], tabs["targets"], tabs["obstacles"], split="test")[: a.missions]
    ecfg = ExpertConfig()
    ids = [m.mission_id for m in ms]
    exp_routes = {mid: [g["target_id"].to_list()
                        for _, g in grp.sort("uav_id", "seq").group_by("uav_id", maintain_order=True)]
                  for (mid,), grp in plans.filter(pl.col("mission_id").is_in(ids)).group_by("mission_id")}
    base = PlannerConfig()
    variants = {"default (route 2-opt polish on)": base,
                "ablation: no 2-opt polish": R(base, route=R(base.route, polish=False)),
                "ablation: Δ + surprise (rule=free_energy)": R(base, rule="free_energy")}
    planners = {k: Planner(wm, v, ecfg) for k, v in variants.items()}
    P = planners["default (route 2-opt polish on)"]
    for p in planners.values():
        p.plan(ms[0])
    expert = ExpertPlanner(ecfg)
    expert.solve(ms[0], np.random.default_rng(0))                  # compile outside the timings
    solve_pyvrp(ms[0], 2, None, 0.05)
    rng = np.random.default_rng(2026)
    rows = []
    for m in ms:
        e_cost = plan_objective(m, exp_routes[m.mission_id], ecfg)
        row = {"mission_id": m.mission_id, "N": m.n_targets, "expert_q": len(exp_routes[m.mission_id])}
        for name, p in planners.items():
            t0 = time.perf_counter()
            d = p.plan(m)
            dt = time.perf_counter() - t0
            routes = [r for r in d.routes if r]
            c = plan_objective(m, routes, ecfg)
            ci = plan_objective(m, cheapest_insertion(m, len(routes), ecfg), ecfg)
            row[name] = (c / e_cost, c / ci, dt, len(routes))
            if p is P:
                dec = d
        xyz = new_target(m, rng)
        t0 = time.perf_counter()
        P.on_new_target(dec, m, xyz)
        row["insert_s"] = time.perf_counter() - t0
        m2 = m.replace(targets=np.vstack([m.targets, xyz[None, :]]))
        t0 = time.perf_counter()
        expert.solve(m2, np.random.default_rng(m.mission_id))
        row["expert_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        solve_pyvrp(m2, max(1, dec.n_used), None, a.pyvrp_s, seed=0)
        row["pyvrp_s"] = time.perf_counter() - t0
        rows.append(row)
    N = np.array([r["N"] for r in rows])
    lat = np.array([r[next(iter(variants))][2] for r in rows])
    ins = np.array([r["insert_s"] for r in rows])
    exp_s = np.array([r["expert_s"] for r in rows])
    vrp_s = np.array([r["pyvrp_s"] for r in rows])
    big, b40 = N >= 45, N >= 40
    ok = True
    print(f"== (a) latency on {len(rows)} unseen test missions (N {N.min()}..{N.max()}; {b40.sum()} with N >= 40, "
          f"{big.sum()} with N >= 45); one call each, as a user's first decision on a mission")
    print(f"plan           median {np.median(lat) * 1e3:7.2f} ms  p95 {q(lat, .95) * 1e3:7.2f} ms   N>=45: median "
          f"{np.median(lat[big]) * 1e3:.2f} ms, p95 {q(lat[big], .95) * 1e3:.2f} ms   (target <= 20 ms at N = 50)")
    print(f"               N>=40: median {np.median(lat[b40]) * 1e3:.2f} ms   (headroom target <= 10 ms)")
    print(f"on_new_target  median {np.median(ins) * 1e3:7.3f} ms  p95 {q(ins, .95) * 1e3:7.3f} ms   N>=40: median "
          f"{np.median(ins[b40]) * 1e3:.3f} ms   (target <= 1 ms; headroom target <= 0.5 ms)")
    print(f"GA-RF re-run   median {np.median(exp_s) * 1e3:7.1f} ms  p95 {q(exp_s, .95) * 1e3:7.1f} ms   "
          f"-> on_new_target is {np.median(exp_s) / np.median(ins):,.0f}x faster, "
          f"plan {np.median(exp_s) / np.median(lat):.1f}x")
    print(f"PyVRP ({a.pyvrp_s:g} s)  median {np.median(vrp_s) * 1e3:7.1f} ms  p95 {q(vrp_s, .95) * 1e3:7.1f} ms   "
          f"-> on_new_target is {np.median(vrp_s) / np.median(ins):,.0f}x faster, "
          f"plan {np.median(vrp_s) / np.median(lat):.1f}x")
    ok &= np.median(lat[big]) <= 0.020 and np.median(ins) <= 0.001
    print(f"\n== (b) plan cost under the expert's objective (paper mode), {len(rows)} missions")
    print(f"{'planner':40s} {'/expert mean':>12s} {'median':>7s} {'p90':>6s} {'/CI+2opt mean':>14s} {'<1 share':>8s} "
          f"{'Q=expert Q':>10s}")
    for name in variants:
        re = np.array([r[name][0] for r in rows])
        rc = np.array([r[name][1] for r in rows])
        qm = np.mean([r[name][3] == r["expert_q"] for r in rows])
        print(f"{name:40s} {re.mean():12.4f} {np.median(re):7.4f} {q(re, .9):6.3f} {rc.mean():14.4f} "
              f"{np.mean(rc < 1):8.2f} {qm:10.2f}")
        if name.startswith("default"):
            ok &= re.mean() <= 1.05 and rc.mean() < 1.0
    for lo, hi in ((10, 20), (21, 35), (36, 50)):
        sel = (N >= lo) & (N <= hi)
        re = np.array([r[next(iter(variants))][0] for r in rows])[sel]
        print(f"   default, N {lo}-{hi}: /expert mean {re.mean():.4f} over {sel.sum()} missions")
    # (c) motion-step latency, closed-loop simulation
    sim_ms = sorted(ms, key=lambda m: -m.n_targets)[: a.sim_missions]
    sim_cfg = SimConfig()
    contexts: list = []
    res_t, rf_t, rf_steps = [], [], []
    for m in sim_ms:
        rec = Recorder(P, contexts)
        t0 = time.perf_counter()
        res = simulate(m, rec, sim_cfg, base.filter, np.random.default_rng(m.mission_id))
        res_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        rf = simulate_rf(m, res.routes, ecfg)
        rf_t.append(time.perf_counter() - t0)
        rf_steps.append(sum(len(tr["t"]) for tr in rf.trajectories if tr is not None))
    rf_step_us = 1e6 * sum(rf_t) / sum(rf_steps)
    print(f"\n== (c) motion level: {len(contexts)} decisions recorded in closed loop on {len(sim_ms)} missions (N "
          f"{min(m.n_targets for m in sim_ms)}..{max(m.n_targets for m in sim_ms)})")
    for kind, target in (("ekf", 0.2e-3), ("pf", 2e-3)):
        fc = R(base.filter, kind=kind, n_particles=500)
        from pipeline.control.filters import make_filter

        f = make_filter(kind, fc, contexts[0].x, rng=np.random.default_rng(0))
        zr = np.random.default_rng(1)
        n = min(len(contexts), 3000)
        t0 = time.perf_counter()
        for ctx in contexts[:n]:
            f.predict(ctx.x[3:] * 0.9, 0.25)
            f.update(ctx.x[:3] + zr.normal(0, 2.0, 3))
            P.motion_step(dataclasses.replace(ctx, x=f.x, P=f.P))
        per = (time.perf_counter() - t0) / n
        print(f"motion_step + {kind.upper():3s} predict/update: {per * 1e6:7.1f} us per UAV-step (target "
              f"<= {target * 1e3:g} ms) = {per * 1e6 / rf_step_us:5.1f}x one RF-simulator UAV-step "
              f"({rf_step_us:.2f} us)")
        ok &= per <= target
    print(f"closed-loop simulation (EKF, motion level every {base.motion.period_s:g} s): median "
          f"{np.median(res_t):.3f} s per mission, max {max(res_t):.3f} s; the expert's RF simulation of the same "
          "routes "
          f"{np.median(rf_t):.3f} s ({np.median(res_t) / np.median(rf_t):.0f}x)")
    print("\nall targets met" if ok else "\nTARGET MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
