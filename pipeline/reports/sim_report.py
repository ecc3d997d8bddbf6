"""The simulated half of the report: its figures (a registry, in the paper's order) with captions written from
the measured numbers, and its tables (DESIGN §5.5). :func:`sim_section` is what the ``report`` stage runs."""
from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from pipeline.control.context import MotionContext
from pipeline.control.decision import Decision, LevelRecord
from pipeline.control.simulator import DELTA_TOL, ref_point
from pipeline.evaluation.simulated import mission_seed, new_target_for
from pipeline.evaluation.summary import Headline, upper_bound
from pipeline.geometry import clearance
from pipeline.reports.ablation_report import ablation_section, level_sentence
from pipeline.reports.build import SimSection
from pipeline.reports.common import PLANNER_LABELS
from pipeline.reports.figures import WORLDMODEL_FIGURES
from pipeline.reports.findings import demo_counts
from pipeline.reports.planner import Flown, decision_figure
from pipeline.reports.report import Figure, Table, by_n_rows, fmt, planner_rows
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
from pipeline.scenarios import MissionInstance

__all__ = ["SimReportInputs", "sim_section", "sim_part", "closest_approach_decision", "LOGGED_FIGURES", "BY_N_FIGURES"]


@dataclass(frozen=True, eq=False)
class SimReportInputs:
    """What the simulated half of the report reads (the ``report`` stage loads it from its dvc.yaml deps)."""

    params: object                           # Params with the evaluate_sim and planner sections
    missions: dict[int, MissionInstance]
    flights: pl.DataFrame                    # sim_flights
    logs: pl.DataFrame                       # sim_log
    headline: Headline                       # reports/eval/headline.json
    summary: dict                            # reports/eval/summary.json
    compare: dict                            # reports/eval/compare.json
    demo_plans: pl.DataFrame
    demo_costs: pl.DataFrame
    trajectories: Callable[[int], pl.DataFrame]   # the expert's trajectories of one mission
    metric_rows: dict[str, dict]             # planner label -> its reports/metrics/sim*.json row
    planner: Callable[[], object]            # builds the proposed planner (only when a mission was logged)
    fig_dir: Path


@dataclass(frozen=True, eq=False)
class LoggedMission:
    """The logged mission with the most targets, the proposed planner's decision on it and its flight."""

    planner: object
    mission: MissionInstance
    decision: Decision
    logged: list[int]                        # every logged mission, most targets first


def _log(logs: pl.DataFrame, mid: int, planner: str) -> pl.DataFrame:
    return logs.filter((pl.col("mission_id") == mid) & (pl.col("planner") == planner))


def closest_approach_decision(planner, d, m, log: pl.DataFrame):
    """The motion decision of the flown UAV at its closest approach to an obstacle, rebuilt from the log
    (the estimate, the true velocity, the other UAVs at that tick) with its candidates recorded."""
    obs = np.vstack([m.static_obstacles[:, :3], m.dynamic_obstacles[:, :3]]) if (
        len(m.static_obstacles) + len(m.dynamic_obstacles)) else None
    if obs is None or log.height == 0:
        return None, ""
    xy = log.select("x", "y").to_numpy()
    clear = clearance(xy[:, None, 0], xy[:, None, 1], obs[None, :, 0], obs[None, :, 1], obs[None, :, 2]).min(axis=1)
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
    ctx = MotionContext(x=x, P=planner.motion.P0, t=t, goal=goal,
                        ref=ref_point(prev, goal, x[:3], m.cruise_speed * planner.config.motion.horizon_s),
                        par=planner.field_params(m), static=np.ascontiguousarray(m.static_obstacles),
                        dynamic=np.ascontiguousarray(m.dynamic_obstacles), others=others, depot=m.depot,
                        model=planner.model, route_id=int(d.route_ids[q]), uav=q, record=True)
    c = planner.motion_step(ctx)
    if c is None:
        return None, ""
    table = LevelRecord("motion", c.table, c.delta, c.surprise).candidates     # lazy columns built here
    return table, f"motion level, UAV {q} at t = {t:.0f} s, {float(clear[k]):.0f} m from an obstacle"


# ------------------------------------------------------------------------------------------- figures
def fig02_solution(inp: SimReportInputs) -> Figure:
    """A GA–RF solution of the largest test mission the expert solved."""
    ms = inp.missions
    solved = set(inp.demo_costs["mission_id"].to_list())
    big = max((m for m in ms.values() if m.mission_id in solved), key=lambda m: (m.n_targets, -m.mission_id))
    c = inp.demo_costs.filter(pl.col("mission_id") == big.mission_id).row(0, named=True)
    solution_figure(big, inp.demo_plans.filter(pl.col("mission_id") == big.mission_id),
                    inp.trajectories(big.mission_id), c, inp.fig_dir / "fig02_ga_rf_solution.png")
    return Figure(
        "figures/fig02_ga_rf_solution.png",
        "Fig. 2 — a GA–RF expert solution",
        f"Mission {big.mission_id}, N = {big.n_targets}: {c['n_uavs_used']} UAVs, "
        f"{c['j_dist'] / 1000:.2f} km, minimum separation {c['min_sep']:.1f} m. Paper: the GA–RF "
        "expert produces collision-free multi-UAV tours.",
    )


def fig03_world_model(inp: SimReportInputs) -> list[Figure]:
    """The world model's transition matrices (drawn by the worldmodel stage)."""
    return [Figure(f"figures/{name}", f"Fig. 3{key} — world model {title}",
                   "Smoothed transition matrix learned from the demonstrations (stage `worldmodel`). "
                   "Paper: sparse and concentrated rows.")
            for key, (name, *_, title, _x, _y) in WORLDMODEL_FIGURES.items()]


def fig04_abnormality(inp: SimReportInputs, lm: LoggedMission) -> Figure:
    p, ev = inp.params, inp.params.evaluate_sim
    planner, m, d = lm.planner, lm.mission, lm.decision
    flown = _log(inp.logs, m.mission_id, f"proposed/{ev.filters[0]}")
    motion, mtitle = closest_approach_decision(planner, d, m, flown)
    abnormality_figure(d, inp.fig_dir / "fig04_abnormality.png", motion, mtitle, p.planner.rule)
    facts = "; ".join(level_sentence(lvl, t, DELTA_TOL) for lvl, t in fig4_tables(d, motion).items())
    flat = inp.compare.get("planners", {}).get(f"proposed/{ev.filters[0]}", {}).get("motion_flat_share", {})
    arg = inp.compare.get("planners", {}).get(f"proposed/{ev.filters[0]}", {}).get("motion_argmin_share", {})
    return Figure(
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


def fig05_06_execution(inp: SimReportInputs, lm: LoggedMission) -> Figure:
    p, ev = inp.params, inp.params.evaluate_sim
    m, d = lm.mission, lm.decision
    row = inp.flights.filter(
        (pl.col("mission_id") == m.mission_id) & (pl.col("planner") == "proposed") & (pl.col("filter") == ev.filters[0])
    ).row(0, named=True)
    sim = Flown(log=_log(inp.logs, m.mission_id, f"proposed/{ev.filters[0]}"), makespan=row["makespan"],
                min_sep=row["min_sep"], min_obs_clear=row["min_obs_clear"])
    decision_figure(d, inp.fig_dir / "fig05_06_execution.png", sim=sim, gains=lm.planner.motion.gain)
    return Figure(
        "figures/fig05_06_execution.png",
        "Figs. 5–6 — mission/route output and motion-level execution",
        f"Left: allocation and orders; right: the closed-loop flight, coloured by the repulsion gain of "
        f"the executed letter; the proposed planner under {p.planner.rule_text()}. Measured: makespan "
        f"{row['makespan']:.0f} s, minimum separation "
        f"{row['min_sep']:.1f} m, clearance {row['min_obs_clear']:.1f} m. Paper: smooth, collision-free "
        "execution of the inferred plan.",
    )


def fig07_08_new_target(inp: SimReportInputs, lm: LoggedMission) -> Figure:
    ev = inp.params.evaluate_sim
    m, d = lm.mission, lm.decision
    xyz = new_target_for(m, np.random.default_rng(mission_seed(ev.seed, m.mission_id)))
    after = lm.planner.on_new_target(d, m, xyz)
    new_target_figure(d, after, inp.fig_dir / "fig07_08_new_target.png")
    nt = inp.compare.get("new_target", {})
    rise, settle = nt.get("decision_rise", {}), nt.get("flight_settled", {})
    return Figure(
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


def fig09_10_filters(inp: SimReportInputs, lm: LoggedMission) -> Figure:
    """Per obstacle kind, the logged mission whose first-filter flight came closest to such an obstacle."""
    ev, ms, logs = inp.params.evaluate_sim, inp.missions, inp.logs
    panels, measured = {}, []
    for kind in ("static", "moving"):
        cands = []
        for i in lm.logged:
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
    filters_figure(panels, inp.fig_dir / "fig09_10_filters.png")
    return Figure(
        "figures/fig09_10_filters.png",
        "Figs. 9–10 — EKF- and PF-assisted avoidance",
        "True and estimated tracks at the closest approach to a static (top) and a moving obstacle "
        f"(bottom), per filter, in the logged flights that came closest: {'; '.join(measured)}. Over "
        "all closed-loop flights, see the minimum clearance in the headline table. Paper: "
        "filter-assisted motion keeps clear of static and moving obstacles.",
    )


def fig11_rmse(inp: SimReportInputs, lm: LoggedMission) -> Figure:
    ev, head = inp.params.evaluate_sim, inp.headline
    fl = {f: _log(inp.logs, lm.mission.mission_id, f"proposed/{f}") for f in ev.filters}
    raw = float(inp.flights.filter(pl.col("planner") == "proposed")["rmse_raw"].mean())
    rmse_figure(fl, raw, inp.fig_dir / "fig11_rmse.png")
    return Figure(
        "figures/fig11_rmse.png",
        "Fig. 11 — position RMSE over time",
        f"Measured over all closed-loop missions: EKF {head.rmse_ekf_m} m, PF "
        f"{head.rmse_pf_m} m, raw sensor {head.rmse_raw_m} m. Paper: the PF is the "
        "more accurate filter.",
    )


def fig12_trajectories(inp: SimReportInputs, lm: LoggedMission) -> Figure:
    p, ev = inp.params, inp.params.evaluate_sim
    panels = [(inp.missions[i], {"proposed": _log(inp.logs, i, f"proposed/{ev.filters[0]}"),
                                 "qlearning": _log(inp.logs, i, f"qlearning/{ev.filters[0]}")})
              for i in lm.logged[:2]]
    trajectories_figure(panels, inp.fig_dir / "fig12_proposed_vs_qlearning.png")
    return Figure(
        "figures/fig12_proposed_vs_qlearning.png",
        "Fig. 12 — proposed vs Q-learning trajectories",
        f"The same missions flown by both planners (the proposed under {p.planner.rule_text()}); the "
        "smoothness of every flight is compared in the claims (heading rate, jerk). Paper: Q-learning's "
        "paths are longer and oscillatory.",
    )


# the figures of the logged mission, in the paper's order (each draws its file and returns its Figure)
LOGGED_FIGURES = (fig04_abnormality, fig05_06_execution, fig07_08_new_target, fig09_10_filters, fig11_rmse,
                  fig12_trajectories)

# (file, summary.json metrics, title, caption) of the by-N figures
BY_N_FIGURES = (
    ("fig13_completion_distance.png", ("makespan", "distance"), "Fig. 13 — completion time and distance vs N",
     "Closed-loop completion time and plan distance, mean and 95 % interval by N bucket. Paper: the proposed "
     "planner beats Q-learning."),
    ("fig14_similarity.png", ("division_similarity", "order_similarity"), "Fig. 14 — similarity to the expert",
     "Division (ARI) and visiting order (Kendall τ, directed) against the GA–RF demonstrations."),
    ("fig15_swarm_size.png", ("swarm_size",), "Fig. 15 — swarm size vs N",
     "UAVs flown by each planner (the proposed infers it from P(Q_used | N bucket))."),
)

BY_N_METRICS = ("completion_time", "distance", "division_similarity", "order_similarity", "min_separation",
                "separation_violation", "makespan")
BY_N_HEADER = ["N", "planner", "completion [s]", "distance [m]", "division ARI", "order τ", "min sep [m]",
               "violation [s]", "closed-loop makespan [s]"]


SAFETY_HEADER = ["flights of", "flights", "separation violations (95 % UB)", "obstacle entries (95 % UB)",
                 "min separation [m]", "min clearance [m]"]


def _pct(x) -> str:
    return "–" if x is None else f"{100 * x:.2f} %"


def safety_rows(safety: dict, costs: pl.DataFrame, missions: dict[int, MissionInstance]) -> list[list[str]]:
    """The safety table: every closed-loop flight per planner and filter (reports/eval/compare.json ``safety``),
    then the expert's RF demonstrations that were kept after repair-or-reject (the ``costs`` table; each mission's
    d_min and d_min_obs)."""
    rows = []
    for key, r in safety.items():
        name, filt = key.split("/")
        label = PLANNER_LABELS.get(name, name) + (f" ({filt.upper()})" if name == "proposed" else "")
        rows.append([label, str(r["flights"]), f"{r['separation_violations']} ({_pct(r['separation_violation_ub95'])})",
                     f"{r['obstacle_entries']} ({_pct(r['obstacle_entry_ub95'])})", fmt(r["min_separation_m"], 1),
                     fmt(r["min_clearance_m"], 1)])
    if costs.height:
        kept = costs.filter(pl.col("safety") != "rejected")
        ids = kept["mission_id"].to_list()
        d_min = np.array([missions[i].d_min for i in ids])
        d_obs = np.array([missions[i].d_min_obs for i in ids])
        sep = int((kept["min_sep"].to_numpy() < d_min).sum())
        obs = int((kept["min_obs_clear"].to_numpy() < d_obs).sum())
        n = kept.height
        label = (f"GA–RF demonstrations ({int((costs['safety'] == 'repaired').sum())} repaired, "
                 f"{int((costs['safety'] == 'rejected').sum())} rejected)")
        rows.append([label, str(n), f"{sep} ({_pct(upper_bound(sep, n))})", f"{obs} ({_pct(upper_bound(obs, n))})",
                     fmt(float(kept["min_sep"].min()) if n else None, 1),
                     fmt(float(kept["min_obs_clear"].min()) if n else None, 1)])
    return rows


def _label(key: str) -> str:
    name, filt = key.split("/")
    return PLANNER_LABELS.get(name, name) + (f" ({filt.upper()})" if name == "proposed" else "")


def efficiency_tables(eff: dict, filters) -> list[Table]:
    """Issue 24 §3: closed-loop makespan / nominal by N per planner (with the proposed planner's margin over the
    expert's ratio) and where a UAV's flight time goes, from reports/eval/compare.json ``efficiency``."""
    if not eff or not eff.get("by_n"):
        return []
    keys = list(eff["planners"])
    rows = []
    for n, d in eff["by_n"].items():
        r = [n] + [fmt(d.get(k, {}).get("ratio"), 3) for k in keys]
        exp = d.get("ga_rf/" + filters[0], {}).get("ratio")
        for f in filters:
            mine = d.get(f"proposed/{f}", {}).get("ratio")
            ok = "yes" if mine is not None and exp is not None and mine <= exp + 0.03 else "no"
            r.append("–" if mine is None or exp is None else f"{mine - exp:+.3f} ({ok})")
        rows.append(r)
    header = ["N"] + [_label(k) for k in keys] + [f"proposed ({f.upper()}) − GA–RF (≤ +0.03?)" for f in filters]
    phase = [[_label(k), fmt(v["ratio"], 3), fmt(v["hover_s_per_uav"], 1), fmt(v["depart_s_per_uav"], 1),
              fmt(v["cruise_s_per_uav"], 1), fmt(v["approach_s_per_uav"], 1), fmt(v["cruise_speed"], 2)]
             for k, v in eff["planners"].items()]
    return [Table("Motion efficiency: closed-loop makespan / nominal completion time, by N", header, rows,
                  note="Over the shared closed-loop missions; nominal: the routes flown (with a new target) at cruise "
                       "speed plus the hovers. The proposed planner's target: at most the expert's ratio + 0.03 at "
                       "every N."),
            Table("Where a UAV's flight time goes (closed loop, per UAV)",
                  ["planner", "makespan / nominal", "hover [s]", "departure [s]", "cruise [s]", "approach [s]",
                   "cruise speed [m/s]"], phase,
                  note="Departure: within 40 m of the waypoint left; approach: within 40 m of the next one; hover: "
                       "holding a target for the service time; cruise: the rest (its mean true speed in the last "
                       "column). Means per UAV over the flights.")]


def sim_section(inp: SimReportInputs) -> tuple[list[Table], list[Figure]]:
    """(tables, figures) of the simulated evaluation (the ablations and the real flights are their own sections)."""
    p, ev, ms = inp.params, inp.params.evaluate_sim, inp.missions
    figs = [fig02_solution(inp), *fig03_world_model(inp)]
    logged = sorted(set(inp.logs["mission_id"].to_list()), key=lambda i: -ms[i].n_targets)
    if logged:
        planner = inp.planner()
        m = ms[logged[0]]
        lm = LoggedMission(planner, m, planner.plan(m), logged)
        figs += [draw(inp, lm) for draw in LOGGED_FIGURES]
    for name, keys, title, cap in BY_N_FIGURES:
        by_n_figure({k: (inp.summary[k]["label"], inp.summary[k]["by_n"]) for k in keys}, ev.planners,
                    inp.fig_dir / name, title)
        figs.append(Figure(f"figures/{name}", title, f"{cap} The proposed planner: {p.planner.rule_text()}."))
    tables = [
        Table("Headline numbers by planner", *planner_rows(inp.metric_rows),
              note="The rows of `dvc metrics show` (reports/metrics/sim*.json): plan level over every test mission "
                   "(cost / expert's, km, ARI, Kendall τ, UAVs); closed "
                   "loop over the flown subset (makespan, minimum separation, share of flights without a "
                   "separation violation, minimum obstacle clearance, position RMSE of the estimate)."),
        Table("The proposed planner against each baseline", ["metric", "value"],
              [[k, fmt(v)] for k, v in inp.headline.to_json().items()],
              note="reports/eval/headline.json. The planners fly different swarm sizes (the `uavs` column above: "
                   "each chooses its own; insertion, PyVRP and OR-Tools get the demonstrations' most frequent size per "
                   "N bucket), so part of a completion-time gap is fleet size: the claims compare with Q-learning also "
                   "at equal swarm size (stage `ablations`)."),
        Table("By number of targets", BY_N_HEADER, by_n_rows(inp.summary, list(BY_N_METRICS), ev.planners),
              note="Means per N bucket (min sep: mean of each flight's minimum); 95 % intervals in "
                   "reports/eval/summary.json and the figures."),
        Table("Safety: every closed-loop flight and every demonstration", SAFETY_HEADER,
              safety_rows(inp.compare.get("safety", {}), inp.demo_costs, ms),
              note=f"Closed loop: the proposed planner flies {ev.closed_loop_proposed} missions with each filter, the "
                   f"baselines the {ev.closed_loop} shared ones. A separation violation is a pair of airborne UAVs "
                   "outside the depot pad closer than d_min, an obstacle entry a UAV closer than d_min_obs to an "
                   "obstacle boundary, both over the whole step, not only at the samples. UB: one-sided 95 % "
                   "Clopper–Pearson bound on the rate per flight. Demonstrations: the expert's RF flights after "
                   "repair-or-reject (a rejected plan is no demonstration)."),
        *efficiency_tables(inp.compare.get("efficiency", {}), tuple(ev.filters)),
    ]
    return tables, figs


def metric_rows(planners, filters, read: Callable[[str], str]) -> dict[str, dict]:
    """Planner label -> its `dvc metrics` row (``read``: the text of a declared metrics file)."""
    from pipeline.evaluation.summary import metric_files

    rows = {}
    for name, path, filt in metric_files(planners, filters):
        label = PLANNER_LABELS.get(name, name) + (f" ({filt.upper()})" if name == "proposed" else "")
        rows[label] = json.loads(read(path))
    return rows


def sim_part(sim: SimReportInputs, ablations: dict, inputs: dict) -> SimSection:
    """What stage ``report_sim`` writes (reports/sections/sim.json): every simulated and ablation figure drawn (into
    ``sim.fig_dir``), their tables, the sha256 of the inputs and the demonstrations' counts."""
    sim_tables, sim_figs = sim_section(sim)
    ab_tables, ab_figs = ablation_section(ablations)
    return SimSection(sim_tables, ab_tables, sim_figs + ab_figs, inputs, demo_counts(sim.demo_costs))
