"""Stage `report`: one PNG per paper figure, `reports/REPORT.md` and `reports/index.html`, from the
evaluation tables and metrics (paper figure numbers, in their order of appearance).

Reads  the deps dvc.yaml declares for it: data/eval/{sim_runs,sim_flights,sim_logs}.parquet,
       reports/eval/{headline,summary}.json, data/scenarios/*, data/demos/{plans,trajectories,costs}/,
       models/worldmodel (Figs. 4, 5–8 are decisions of the planner on a logged mission),
       reports/eval/{belief,real}.json and their figures (Figs. 19-25, drawn by the real-flight stages)
Writes its declared outs reports/figures/fig*.png, reports/REPORT.md, reports/index.html (byte-reproducible),
       and, untracked, reports/timings/latency.md: the measured latencies and the commit of this run
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import polars as pl

from pipeline.control.simulator import DELTA_TOL
from pipeline.evaluation.simulated import mission_seed, new_target_for
from pipeline.evaluation.summary import metric_files
from pipeline.inference import Planner
from pipeline.io import read_table, scan_table
from pipeline.reports.ablation_report import ablation_section, level_sentence
from pipeline.reports.claims import ClaimInputs, claims
from pipeline.reports.common import PLANNER_LABELS
from pipeline.reports.figures import WORLDMODEL_FIGURES
from pipeline.reports.planner import decision_figure
from pipeline.reports.real_report import real_section
from pipeline.reports.report import (
    Figure,
    Table,
    by_n_rows,
    fmt,
    planner_rows,
    run_info,
    write_latency_page,
    write_page,
    write_report,
)
from pipeline.reports.sim_figures import (
    abnormality_figure,
    by_n_figure,
    closest_approach,
    fig4_tables,
    filters_figure,
    new_target_figure,
    rmse_figure,
    solution_figure,
    trajectories_figure,
)
from pipeline.scenarios import missions_from_tables
from pipeline.stages.common import TIMINGS, setup, stage_io
from pipeline.worldmodel import WorldModel


def _log(logs: pl.DataFrame, mid: int, planner: str) -> pl.DataFrame:
    return logs.filter((pl.col("mission_id") == mid) & (pl.col("planner") == planner))


def _closest_approach_decision(planner, d, m, log: pl.DataFrame):
    """The motion decision of the flown UAV at its closest approach to an obstacle, rebuilt from the log
    (the estimate, the true velocity, the other UAVs at that tick) with its candidates recorded."""
    from pipeline.control.context import MotionContext
    from pipeline.control.simulator import ref_point

    obs = np.vstack([m.static_obstacles[:, :3], m.dynamic_obstacles[:, :3]]) if (
        len(m.static_obstacles) + len(m.dynamic_obstacles)) else None
    if obs is None or log.height == 0:
        return None, ""
    xy = log.select("x", "y").to_numpy()
    clear = (np.hypot(xy[:, None, 0] - obs[None, :, 0], xy[:, None, 1] - obs[None, :, 1]) - obs[None, :, 2]).min(axis=1)
    k = int(np.argmin(clear))
    row = log.row(k, named=True)
    q, t = int(row["uav_id"]), float(row["t"])
    route = d.routes[q] + [0] if q < len(d.routes) else [0]
    leg = min(int(row["leg"]), len(route) - 1)
    goal = m.nodes[route[leg]]
    prev = m.depot if leg == 0 else m.nodes[route[leg - 1]]
    x = np.array([row["x_est"], row["y_est"], row["z_est"], row["vx"], row["vy"], row["vz"]])
    at = log.filter((pl.col("t") == t) & (pl.col("uav_id") != q))
    others = at.select("x", "y", "z", "vx", "vy", "vz").to_numpy().reshape(-1, 6)
    fc = planner.config.filter
    ctx = MotionContext(x=x, P=np.diag([fc.init_pos_sigma ** 2] * 3 + [fc.init_vel_sigma ** 2] * 3), t=t, goal=goal,
                        ref=ref_point(prev, goal, x[:3], m.cruise_speed * planner.config.motion.horizon_s),
                        par=planner.field_params(m), static=np.ascontiguousarray(m.static_obstacles),
                        dynamic=np.ascontiguousarray(m.dynamic_obstacles), others=others, depot=m.depot,
                        model=planner.model, route_id=int(d.route_ids[q]), uav=q, record=True)
    c = planner.motion_step(ctx)
    if c is None:
        return None, ""
    return pl.DataFrame(c.table), f"motion level, UAV {q} at t = {t:.0f} s, {float(clear[k]):.0f} m from an obstacle"


def main() -> None:
    p = setup("report", ("evaluate_sim", "planner", "expert"))
    ev = p.evaluate_sim
    io = stage_io("report")
    FIG = io.out("fig02_ga_rf_solution.png").parent
    tabs = {n: read_table(io.dep(f"{n}.parquet"), n) for n in ("missions", "targets", "obstacles")}
    ms = {m.mission_id: m for m in missions_from_tables(tabs["missions"], tabs["targets"], tabs["obstacles"])}
    flights = read_table(io.dep("sim_flights.parquet"), "sim_flights")
    logs = read_table(io.dep("sim_logs.parquet"), "sim_log")
    head = json.loads(io.dep("eval/headline.json").read_text())
    summary = json.loads(io.dep("eval/summary.json").read_text())
    compare = json.loads(io.dep("eval/compare.json").read_text())
    ablations = json.loads(io.dep("eval/ablations.json").read_text())
    ab_latency = TIMINGS / "ablations.json"   # measured by the ablations stage here (untracked; absent = not measured)
    ab_latency = json.loads(ab_latency.read_text()) if ab_latency.exists() else {}
    lat_file = TIMINGS / "latency.json"  # measured by evaluate_sim on this machine (untracked; absent = not measured)
    latency = json.loads(lat_file.read_text()) if lat_file.exists() else {}
    demo = {n: read_table(io.dep(f"demos/{n}"), n) for n in ("plans", "costs")}   # small; trajectories: scanned
    figs: list[Figure] = []

    # Fig. 2: a GA–RF solution of the largest test mission the expert solved
    solved = set(demo["costs"]["mission_id"].to_list())
    big = max((m for m in ms.values() if m.mission_id in solved), key=lambda m: (m.n_targets, -m.mission_id))
    c = demo["costs"].filter(pl.col("mission_id") == big.mission_id).row(0, named=True)
    solution_figure(
        big,
        demo["plans"].filter(pl.col("mission_id") == big.mission_id),
        scan_table(io.dep("demos/trajectories"), "trajectories").filter(pl.col("mission_id") == big.mission_id)
        .collect(),
        c,
        FIG / "fig02_ga_rf_solution.png",
    )
    figs.append(
        Figure(
            "figures/fig02_ga_rf_solution.png",
            "Fig. 2 — a GA–RF expert solution",
            f"Mission {big.mission_id}, N = {big.n_targets}: {c['n_uavs_used']} UAVs, "
            f"{c['j_dist'] / 1000:.2f} km, minimum separation {c['min_sep']:.1f} m. Paper: the GA–RF "
            "expert produces collision-free multi-UAV tours.",
        )
    )
    for key, (name, *_, title, _x, _y) in WORLDMODEL_FIGURES.items():
        figs.append(
            Figure(
                f"figures/{name}",
                f"Fig. 3{key} — world model {title}",
                "Smoothed transition matrix learned from the demonstrations (stage `worldmodel`). "
                "Paper: sparse and concentrated rows.",
            )
        )
    logged = sorted(set(logs["mission_id"].to_list()), key=lambda i: -ms[i].n_targets)
    if logged:
        planner = Planner(WorldModel.load("models/worldmodel"), p.planner, p.expert.planner)
        m = ms[logged[0]]
        d = planner.plan(m)
        flown = _log(logs, m.mission_id, f"proposed/{ev.filters[0]}")
        motion, mtitle = _closest_approach_decision(planner, d, m, flown)
        abnormality_figure(d, FIG / "fig04_abnormality.png", motion, mtitle, p.planner.rule)
        facts = "; ".join(level_sentence(lvl, t, DELTA_TOL) for lvl, t in fig4_tables(d, motion).items())
        flat = compare.get("planners", {}).get(f"proposed/{ev.filters[0]}", {}).get("motion_flat_share", {})
        arg = compare.get("planners", {}).get(f"proposed/{ev.filters[0]}", {}).get("motion_argmin_share", {})
        figs.append(
            Figure(
                "figures/fig04_abnormality.png",
                "Fig. 4 — abnormality per candidate",
                f"Mission {m.mission_id}: Δ of every candidate at the mission, route and motion level (the motion "
                f"panel: {mtitle or 'the first take-off decision'}); the selected one in red. Applied: "
                f"{p.planner.rule_text()}. In this decision: {facts}. Chosen: {d.n_used} UAVs, Δ mission "
                f"{d.delta['mission']:.2f}, route {d.delta['route']:.2f}. Over every closed-loop motion decision "
                f"({ev.filters[0].upper()}): Δ flat in "
                f"{fmt(100 * flat['mean'], 1) if flat.get('mean') is not None else '–'} "
                f"% of the decisions per flight (mean), the least Δ executed in "
                f"{fmt(100 * arg['mean'], 1) if arg.get('mean') is not None else '–'} %. Paper: the least abnormal "
                "candidate is executed.",
            )
        )
        row = flights.filter(
            (pl.col("mission_id") == m.mission_id)
            & (pl.col("planner") == "proposed")
            & (pl.col("filter") == ev.filters[0])
        ).row(0, named=True)
        sim = SimpleNamespace(
            log=_log(logs, m.mission_id, f"proposed/{ev.filters[0]}"),
            makespan=row["makespan"],
            min_sep=row["min_sep"],
            min_obs_clear=row["min_obs_clear"],
        )
        decision_figure(d, FIG / "fig05_06_execution.png", sim=sim, gains=planner.motion.gain)
        figs.append(
            Figure(
                "figures/fig05_06_execution.png",
                "Figs. 5–6 — mission/route output and motion-level execution",
                f"Left: allocation and orders; right: the closed-loop flight, coloured by the repulsion gain of "
                f"the executed letter; the proposed planner under {p.planner.rule_text()}. Measured: makespan "
                f"{row['makespan']:.0f} s, minimum separation "
                f"{row['min_sep']:.1f} m, clearance {row['min_obs_clear']:.1f} m. Paper: smooth, collision-free "
                "execution of the inferred plan.",
            )
        )
        xyz = new_target_for(m, np.random.default_rng(mission_seed(ev.seed, m.mission_id)))
        after = planner.on_new_target(d, m, xyz)
        new_target_figure(d, after, FIG / "fig07_08_new_target.png")
        nt = compare.get("new_target", {})
        rise, settle = nt.get("decision_rise", {}), nt.get("flight_settled", {})
        figs.append(
            Figure(
                "figures/fig07_08_new_target.png",
                "Figs. 7–8 — a new target",
                f"The plan before/after and the mission Δ of adding the target to each UAV: the target joins one "
                f"UAV's route, nothing else moves. Here: mission Δ {d.delta['mission']:.2f} → "
                f"{after.delta['mission']:.2f}, route Δ {d.delta['route']:.2f} → {after.delta['route']:.2f}. Over "
                f"the {rise.get('n', 0)} test missions with a new target, the plan's Δ_total changes by "
                f"{fmt(rise.get('mean'), 2)} [{fmt(rise.get('ci_lo'), 2)}, {fmt(rise.get('ci_hi'), 2)}]; in flight, "
                f"the motion Δ 30–90 s after the event differs from before it by {fmt(settle.get('mean'), 2)} "
                f"[{fmt(settle.get('ci_lo'), 2)}, {fmt(settle.get('ci_hi'), 2)}] ({settle.get('n', 0)} flights). "
                "Paper: insertion without re-running the optimiser, abnormality rises then settles.",
            )
        )
        # per obstacle kind, the logged mission whose first-filter flight came closest to such an obstacle
        panels, measured = {}, []
        for kind in ("static", "moving"):
            cands = []
            for i in logged:
                fl_i = {f: _log(logs, i, f"proposed/{f}") for f in ev.filters}
                hit = closest_approach(fl_i[ev.filters[0]], ms[i], kind == "moving")
                if hit is not None:
                    cands.append((hit[2], i, fl_i))
            if cands:
                _, i, fl_i = min(cands, key=lambda c: c[0])
                panels[kind] = (ms[i], fl_i)
                measured.append(", ".join(
                    f"{f.upper()} {closest_approach(lg, ms[i], kind == 'moving')[2]:.1f} m" for f, lg in fl_i.items()
                ) + f" ({kind}, mission {i})")
        filters_figure(panels, FIG / "fig09_10_filters.png")
        figs.append(
            Figure(
                "figures/fig09_10_filters.png",
                "Figs. 9–10 — EKF- and PF-assisted avoidance",
                "True and estimated tracks at the closest approach to a static (top) and a moving obstacle "
                f"(bottom), per filter, in the logged flights that came closest: {'; '.join(measured)}. Over "
                "all closed-loop flights, see the minimum clearance in the headline table. Paper: "
                "filter-assisted motion keeps clear of static and moving obstacles.",
            )
        )
        fl = {f: _log(logs, m.mission_id, f"proposed/{f}") for f in ev.filters}
        raw = float(flights.filter(pl.col("planner") == "proposed")["rmse_raw"].mean())
        rmse_figure(fl, raw, FIG / "fig11_rmse.png")
        figs.append(
            Figure(
                "figures/fig11_rmse.png",
                "Fig. 11 — position RMSE over time",
                f"Measured over all closed-loop missions: EKF {head.get('rmse_ekf_m')} m, PF "
                f"{head.get('rmse_pf_m')} m, raw sensor {head.get('rmse_raw_m')} m. Paper: the PF is the "
                "more accurate filter.",
            )
        )
        panels = [
            (
                ms[i],
                {
                    "proposed": _log(logs, i, f"proposed/{ev.filters[0]}"),
                    "qlearning": _log(logs, i, f"qlearning/{ev.filters[0]}"),
                },
            )
            for i in logged[:2]
        ]
        trajectories_figure(panels, FIG / "fig12_proposed_vs_qlearning.png")
        figs.append(
            Figure(
                "figures/fig12_proposed_vs_qlearning.png",
                "Fig. 12 — proposed vs Q-learning trajectories",
                f"The same missions flown by both planners (the proposed under {p.planner.rule_text()}); the "
                "smoothness of every flight is compared in the claims (heading rate, jerk). Paper: Q-learning's "
                "paths are longer and oscillatory.",
            )
        )
    for name, keys, title, cap in (
        (
            "fig13_completion_distance.png",
            ("makespan", "distance"),
            "Fig. 13 — completion time and distance vs N",
            "Closed-loop completion time and plan distance, mean and 95 % interval by N bucket. Paper: the proposed "
            "planner beats Q-learning.",
        ),
        (
            "fig14_similarity.png",
            ("division_similarity", "order_similarity"),
            "Fig. 14 — similarity to the expert",
            "Division (ARI) and visiting order (Kendall τ, directed) against the GA–RF demonstrations.",
        ),
        (
            "fig15_swarm_size.png",
            ("swarm_size",),
            "Fig. 15 — swarm size vs N",
            "UAVs flown by each planner (the proposed infers it from P(Q_used | N bucket)).",
        ),
    ):
        by_n_figure({k: (summary[k]["label"], summary[k]["by_n"]) for k in keys}, ev.planners, FIG / name, title)
        figs.append(Figure(f"figures/{name}", title, f"{cap} The proposed planner: {p.planner.rule_text()}."))
    metrics = [
        "completion_time",
        "distance",
        "division_similarity",
        "order_similarity",
        "min_separation",
        "separation_violation",
        "makespan",
    ]
    header = ["N", "planner", "completion [s]", "distance [m]", "division ARI", "order τ", "min sep [m]",
              "violation [s]", "closed-loop makespan [s]"]
    rows = {}
    for name, path, filt in metric_files(ev.planners, ev.filters):
        label = PLANNER_LABELS.get(name, name) + (f" ({filt.upper()})" if name == "proposed" else "")
        rows[label] = json.loads(io.dep(path).read_text())
    tables = [
        Table("Headline numbers by planner", *planner_rows(rows),
              note="The rows of `dvc metrics show` (reports/metrics/sim*.json): plan level over every test mission "
                   "(cost / expert's, km, ARI, Kendall τ, UAVs); closed "
                   "loop over the flown subset (makespan, minimum separation, share of flights without a "
                   "separation violation, minimum obstacle clearance, position RMSE of the estimate)."),
        Table("The proposed planner against each baseline", ["metric", "value"],
              [[k, fmt(v)] for k, v in head.items()],
              note="reports/eval/headline.json. The planners fly different swarm sizes (the `uavs` column above: "
                   "each chooses its own; insertion, PyVRP and OR-Tools get the demonstrations' most frequent size per "
                   "N bucket), so part of a completion-time gap is fleet size: the claims compare with Q-learning also "
                   "at equal swarm size (stage `ablations`)."),
        Table("By number of targets", header, by_n_rows(summary, metrics, ev.planners),
              note="Means per N bucket (min sep: mean of each flight's minimum); 95 % intervals in "
                   "reports/eval/summary.json and the figures."),
    ]
    ab_tables, ab_figs = ablation_section(ablations)
    tables[1:1] = ab_tables
    figs += ab_figs
    belief, real = (json.loads(io.dep(f).read_text()) for f in ("eval/belief.json", "eval/real.json"))
    real_tables, real_figs = real_section(belief, real)
    tables += real_tables
    figs += real_figs
    checks = claims(ClaimInputs(compare=compare, summary=summary, headline=head, ablations=ablations, belief=belief,
                                real=real, latency=latency, filters=tuple(ev.filters)))
    info = run_info(Path.cwd(), [d for d in io.deps if not d.startswith("pipeline/")])
    write_report(io.out("REPORT.md"), info, tables, figs, checks)
    write_page(io.out("index.html"), tables, figs, checks)
    write_latency_page(TIMINGS / "latency.md", info, latency, ab_latency)
    logging.info(
        "report: %d figures, %d claims (%d did not hold)",
        len(figs),
        len(checks),
        sum(1 for c in checks if c.held is False),
    )


if __name__ == "__main__":
    main()
