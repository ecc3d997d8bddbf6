"""Benchmark of the GA–RF expert against anchors measured in the same run.

(a) minsum with capacity ceil(N/3)+2, N = 50, 3 UAVs, 20 random instances: GA vs PyVRP (2 s each).
(b) minmax on the mTSPLib instances (2 and 5 UAVs): GA vs the published values and vs OR-Tools
    routing + guided local search, both with the same 10 s.
(c) demonstrations per second on the default distribution (paper objective, RF included), n_jobs=2.

    python benchmarks/bench_expert.py [--part a|b|c] [--n-demos 300] [--full]
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.baselines.solvers import solve_ortools, solve_pyvrp  # noqa: E402
from pipeline.evaluation.metrics import route_lengths  # noqa: E402
from pipeline.expert import ExpertConfig, ExpertPlanner  # noqa: E402
from pipeline.expert.demonstrations import solve_missions  # noqa: E402
from pipeline.scenarios import MissionInstance, generate_missions, read_tsplib  # noqa: E402

SHARED = ROOT.parent / "shared" / "data" / "benchmarks"


def warm_up():
    inst = MissionInstance(depot=[0, 0, 0], targets=np.random.default_rng(0).uniform(0, 100, (12, 3)), n_uavs=3)
    for obj in ("minsum", "minmax", "paper"):
        ExpertPlanner(ExpertConfig(objective=obj, generations=3)).solve(inst, np.random.default_rng(0))


def part_a(n_inst: int = 20) -> None:
    print("(a) minsum, N=50, 3 UAVs, capacity ceil(N/3)+2 = 19; PyVRP 2 s per instance")
    rng = np.random.default_rng(2026)
    cap = math.ceil(50 / 3) + 2
    gaps, t_ga, t_vrp = [], [], []
    for k in range(n_inst):
        xy = rng.uniform(0, 1000, (51, 2))
        inst = MissionInstance(depot=xy[0], targets=xy[1:], n_uavs=3, altitude=0.0)
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = solve_pyvrp(inst, 3, cap, 2.0, seed=k)
        t_vrp.append(time.perf_counter() - t0)
        ref = route_lengths(inst, r).sum()
        cfg = ExpertConfig(objective="minsum", capacity=cap, rf=False, mu_obs=0.0, generations=2000, patience=40,
                           time_budget_s=0.5)
        plan = ExpertPlanner(cfg).solve(inst, np.random.default_rng(k))
        t_ga.append(plan.solve_s)
        assert max(len(x) for x in plan.routes) <= cap
        gaps.append(100 * (plan.costs.j_dist / ref - 1))
        print(f"  instance {k:2d}: PyVRP {ref:9.1f}  GA {plan.costs.j_dist:9.1f}  gap {gaps[-1]:+6.2f} %  "
              f"GA {plan.solve_s:.3f} s")
    g = np.array(gaps)
    print(f"  => mean gap {g.mean():+.2f} %, max gap {g.max():+.2f} %; GA mean {np.mean(t_ga):.3f} s "
          f"(max {np.max(t_ga):.3f} s) vs PyVRP {np.mean(t_vrp):.2f} s per instance "
          f"(time ratio GA/PyVRP {np.mean(t_ga) / np.mean(t_vrp):.3f}); target mean gap <= 2 % at <= 0.5 s")


def part_b(budget: float = 10.0) -> None:
    print(f"(b) minmax on mTSPLib: GA vs published value and OR-Tools GLS, {budget:.0f} s each")
    ref_file = SHARED / "mtsplib_minmax_reference.csv"
    if not ref_file.exists():
        print(f"  skipped: {ref_file} not found")
        return
    rows = list(csv.DictReader(ref_file.open()))
    gaps, wins, feasible = [], [], []
    for row in rows:
        name, m, pub = row["instance"], int(row["uavs"]), float(row["best_known_minmax"])
        inst = read_tsplib(SHARED / "tsplib" / f"{name}.tsp", m)
        lb = 2 * inst.distance_matrix()[0].max()   # the farthest target must be visited and left
        cfg = ExpertConfig(objective="minmax", rf=False, mu_obs=0.0, generations=100000, patience=400,
                           time_budget_s=budget)
        plan = ExpertPlanner(cfg).solve(inst, np.random.default_rng(0))
        ga = route_lengths(inst, plan.routes).max()
        t0 = time.perf_counter()
        ort = route_lengths(inst, solve_ortools(inst, m, budget, "minmax")).max()
        t_ort = time.perf_counter() - t0
        gap = 100 * (ga / pub - 1)
        gaps.append(gap)
        feasible.append(pub >= lb)
        wins.append(ga < ort - 1e-6 * ort)
        note = (" (published value is BELOW the trivial lower bound 2*max d(depot,i): not comparable)"
                if pub < lb else "")
        print(f"  {name} m={m}: published {pub:8.2f}  lower bound {lb:8.2f}  GA {ga:8.2f} ({plan.solve_s:.1f} s)  "
              f"OR-Tools {ort:8.2f} ({t_ort:.1f} s)  gap to published {gap:+6.2f} %  gap to LB "
              f"{100 * (ga / lb - 1):+6.2f} %  GA better than OR-Tools: {wins[-1]} "
              f"(GA/OR-Tools {ga / ort:.4f}){note}")
    ok = np.array(feasible)
    comparable = f"{np.mean(np.array(gaps)[ok]):+.2f} % over the {ok.sum()} feasible ones" if ok.any() else "n/a"
    print(f"  => mean gap to published {np.mean(gaps):+.2f} % over all {len(gaps)} values, {comparable}; "
          f"GA better than OR-Tools on {sum(wins)}/{len(wins)}; target mean gap <= 3 % and better than OR-Tools "
          "on every case")


def part_c(n_demos: int, n_jobs: int = 2) -> None:
    print(f"(c) demonstrations per second, default distribution, paper objective + RF, n_jobs={n_jobs}")
    from pipeline.config import load_params

    params = load_params(ROOT / "params.yaml", sections=("scenarios", "expert"))
    sc = params.scenarios
    missions = generate_missions(sc, np.random.default_rng(sc.seed_train), n_demos)
    cfg = params.expert.planner
    solve_missions(missions[:4], cfg, 1, n_jobs=1)  # compile in this process (workers load the cache)
    t0 = time.perf_counter()
    out = solve_missions(missions, cfg, params.expert.seed, rate_hz=params.expert.traj_rate_hz, n_jobs=n_jobs,
                         chunk_size=params.expert.chunk_size)
    el = time.perf_counter() - t0
    rate = n_demos / el
    # anchor measured in the same run: the same planner on one core (first 200 missions)
    sub = missions[:200]
    t0 = time.perf_counter()
    solve_missions(sub, cfg, params.expert.seed, rate_hz=params.expert.traj_rate_hz, n_jobs=1)
    rate1 = len(sub) / (time.perf_counter() - t0)
    c = out["costs"]
    print(f"  {n_demos} demonstrations in {el:.1f} s wall = {rate:.1f} demos/s -> {sc.n_train} demos in "
          f"{sc.n_train / rate:.0f} s (target <= 300 s); flagged UAVs {int(c['n_flagged'].sum())}, "
          f"min separation {c['min_sep'].min():.1f} m")
    print(f"  anchor: one process {rate1:.1f} demos/s on the first {len(sub)} missions; parallel/serial ratio "
          f"{rate / rate1:.2f} on {n_jobs} workers")
    ns = np.array([m.n_targets for m in missions])
    used = c.sort("mission_id")["n_uavs_used"].to_numpy()
    buckets = np.array([10, 20, 30, 40, 50])[np.abs(ns[:, None] - np.array([10, 20, 30, 40, 50])).argmin(1)]
    print("  mean UAVs used per N bucket: " + ", ".join(
        f"N~{b}: {used[buckets == b].mean():.2f} (n={int((buckets == b).sum())})" for b in (10, 20, 30, 40, 50)))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--part", choices=["a", "b", "c"], action="append")
    ap.add_argument("--n-demos", type=int, default=400)
    ap.add_argument("--full", action="store_true", help="(c): solve all n_train demonstrations")
    args = ap.parse_args()
    parts = args.part or ["a", "b", "c"]
    warm_up()
    if "a" in parts:
        part_a()
    if "b" in parts:
        part_b()
    if "c" in parts:
        n = args.n_demos
        if args.full:
            from pipeline.config import load_params

            n = load_params(ROOT / "params.yaml", sections=("scenarios",)).scenarios.n_train
        part_c(n)


if __name__ == "__main__":
    main()
