"""Figures of the simulated evaluation (paper Figs. 4, 7–15), drawn from the evaluation tables and from
decisions of the online planner. Each function takes its data as arguments and writes one PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import polars as pl
from matplotlib.patches import Circle

from pipeline.geometry import clearance
from pipeline.reports.common import (
    PLANNER_COLOURS,
    PLANNER_LABELS,
    draw_flight,
    draw_route,
    draw_scene,
    new_figure,
    save_figure,
)

__all__ = [
    "fig4_tables",
    "solution_figure",
    "abnormality_figure",
    "new_target_figure",
    "filters_figure",
    "closest_approach",
    "rmse_figure",
    "trajectories_figure",
    "by_n_figure",
]


def solution_figure(inst, plans: pl.DataFrame, traj: pl.DataFrame, costs: dict, path: str | Path) -> Path:
    """Fig. 2: one GA–RF solution: planned routes (dashed) and the repulsive-force flight (solid)."""
    fig = new_figure(6.0, 6.0)
    ax = fig.add_subplot(1, 1, 1)
    draw_scene(ax, inst)
    draw_flight(ax, inst, plans, traj)
    ax.set_xlim(0, inst.area[0])
    ax.set_ylim(0, inst.area[1])
    ax.legend(fontsize=6, loc="upper right")
    ax.set_title(
        f"GA–RF expert, mission {inst.mission_id}: N = {inst.n_targets}, {costs['n_uavs_used']} UAVs, "
        f"{costs['j_dist'] / 1000:.2f} km, makespan {costs['makespan']:.0f} s\n(dashed: planned route, "
        "solid: flown with repulsive forces)",
        fontsize=8,
    )
    return save_figure(fig, path)


def _bars(ax, t: pl.DataFrame, title: str, label_col: str = "word", top: int = 12, score_label: str | None = None
          ) -> None:
    """The ``top`` candidates of lowest score, the selected one always among them (red); the score drawn as a tick
    when the rule's score is not Δ itself (``score_label``)."""
    t = t.sort("score")
    shown = t.head(top)
    if not shown["selected"].any() and t["selected"].any():
        shown = pl.concat([t.head(top - 1), t.filter(pl.col("selected"))])
    t = shown
    y = np.arange(t.height)
    colours = ["tab:red" if s else "tab:gray" for s in t["selected"].to_list()]
    ax.barh(y, t["delta"].to_numpy(), color=colours, alpha=0.85, label="Δ = KL(q ‖ p_ref)")
    if score_label:
        ax.plot(t["score"].to_numpy(), y, "k|", ms=8, label=score_label)
    labels = [str(w)[:28] for w in t[label_col].to_list()]
    ax.set_yticks(y, labels, fontsize=5)
    ax.invert_yaxis()
    ax.set_title(title, fontsize=8)
    ax.tick_params(axis="x", labelsize=6)
    ax.set_xlabel("nats", fontsize=7)


def fig4_tables(decision, motion: pl.DataFrame | None = None) -> dict[str, pl.DataFrame]:
    """The three candidate tables Fig. 4 draws: the mission decision, the route decision of the first UAV and a
    motion decision (``motion``: a mid-flight one, else the first UAV's take-off)."""
    rec = decision.records
    r = rec["route"].candidates
    u0 = int(r.filter(pl.col("selected"))["uav_id"][0])
    mo = motion if motion is not None else rec["motion"].candidates
    if mo.height:
        mo = mo.filter(pl.col("uav_id") == int(mo["uav_id"][0]))
    return {"mission": rec["mission"].candidates, "route": r.filter(pl.col("uav_id") == u0), "motion": mo}


def abnormality_figure(decision, path: str | Path, motion: pl.DataFrame | None = None, motion_title: str = "",
                       rule: str = "delta") -> Path:
    """Fig. 4: Δ of every candidate at each level (the selected one in red; under the free-energy rule its score as
    a tick); the motion panel shows ``motion`` (a mid-flight decision's candidates) when given, else the take-off
    decision."""
    fig = new_figure(12.0, 4.2)
    t = fig4_tables(decision, motion)
    axes = [fig.add_subplot(1, 3, i + 1) for i in range(3)]
    score = None if rule == "delta" else "score Δ + surprise"
    order = "least Δ" if rule == "delta" else "best by score"
    _bars(axes[0], t["mission"], f"mission level: {t['mission'].height} allocations ({order})", "source",
          score_label=score)
    u0 = int(t["route"]["uav_id"][0])
    _bars(axes[1], t["route"], f"route level, UAV {u0}", score_label=score)
    if t["motion"].height:
        _bars(axes[2], t["motion"], motion_title or "motion level, first decision (letters)", score_label=score)
    axes[0].legend(fontsize=6, loc="lower right")
    fig.suptitle("Abnormality of the candidates (red: selected)", fontsize=9)
    return save_figure(fig, path)


def new_target_figure(before, after, path: str | Path) -> Path:
    """Figs. 7–8: the plan before and after a new target, and the abnormality before/after per level and
    per candidate UAV of the insertion."""
    inst = after.instance
    n0 = before.instance.n_targets
    fig = new_figure(12.0, 4.4)
    ax1, ax2, ax3 = (fig.add_subplot(1, 3, i + 1) for i in range(3))
    for ax, d, title in ((ax1, before, "before"), (ax2, after, "after: only one route changes")):
        draw_scene(ax, inst if d is after else before.instance, n0)
        for q, r in enumerate(d.routes):
            if r:
                changed = d is after and r != before.routes[q]
                draw_route(ax, inst.depot, d.instance.targets, r, q, label=False, lw=2.2 if changed else 1.0)
        ax.set_title(title, fontsize=8)
    if ax2.get_legend_handles_labels()[0]:
        ax2.legend(fontsize=6, loc="lower left")
    t = after.records["mission"].candidates.sort("uav_id")
    x = t["uav_id"].to_numpy()
    colours = ["tab:red" if s else "tab:gray" for s in t["selected"].to_list()]
    ax3.bar(x, t["delta"].to_numpy(), color=colours, alpha=0.85)
    ax3.axhline(
        before.delta["mission"], color="k", ls="--", lw=0.8, label=f"mission Δ before {before.delta['mission']:.2f}"
    )
    ax3.set_xlabel("add the new target to UAV", fontsize=7)
    ax3.set_ylabel("mission Δ after", fontsize=7)
    m0, m1 = before.delta["mission"], after.delta["mission"]
    r0, r1 = before.delta["route"], after.delta["route"]
    verb = lambda a, b: "rises" if b > a else ("falls" if b < a else "unchanged")  # noqa: E731
    ax3.set_title(f"mission Δ {m0:.2f} → {m1:.2f} ({verb(m0, m1)}); route Δ {r0:.2f} → {r1:.2f} ({verb(r0, r1)})",
                  fontsize=8)
    ax3.legend(fontsize=6)
    ax3.tick_params(labelsize=6)
    return save_figure(fig, path)


def _error(log: pl.DataFrame) -> np.ndarray:
    return np.sqrt(
        (log["x_est"] - log["x"]) ** 2 + (log["y_est"] - log["y"]) ** 2 + (log["z_est"] - log["z"]) ** 2
    ).to_numpy()


def closest_approach(log: pl.DataFrame, inst, moving: bool) -> tuple[int, int, float] | None:
    """(row of the log, obstacle index, clearance) of the closest approach of any UAV to an obstacle
    boundary (static ones, or moving ones placed at the log's time); None without such obstacles."""
    obs = _obstacles(inst, moving)
    if not len(obs) or not log.height:
        return None
    xy = log.select("x", "y").to_numpy()
    t = log["t"].to_numpy()[:, None] if moving else 0.0
    cx = obs[None, :, 0] + (obs[None, :, 3] * t if moving else 0.0)
    cy = obs[None, :, 1] + (obs[None, :, 4] * t if moving else 0.0)
    d = clearance(xy[:, None, 0], xy[:, None, 1], cx, cy, obs[None, :, 2])
    k, j = np.unravel_index(np.argmin(d), d.shape)
    return int(k), int(j), float(d[k, j])


def _obstacles(inst, moving: bool) -> np.ndarray:
    if moving:
        return np.asarray(inst.dynamic_obstacles, dtype=float).reshape(-1, 5)
    return np.asarray(inst.static_obstacles, dtype=float).reshape(-1, 3)


def filters_figure(
    panels: dict[str, tuple[object, dict[str, pl.DataFrame]]], path: str | Path, window_s: float = 40.0
) -> Path:
    """Figs. 9–10: EKF- and PF-assisted flight past obstacles, one column per filter. ``panels`` maps
    ``"static"`` and ``"moving"`` (the rows) to (mission, {filter: log}); each panel shows the closest
    approach of any UAV to an obstacle of that kind (a moving one drawn where it was at that moment, its
    track dotted): the true track solid, the filter's estimate dashed, ±``window_s`` around the approach."""
    rows = [(k, panels[k]) for k in ("static", "moving") if k in panels]
    n = max(len(logs) for _, (_, logs) in rows)
    fig = new_figure(4.6 * n, 4.5 * len(rows))
    for row, (what, (inst, logs)) in enumerate(rows):
        is_moving = what == "moving"
        obs = _obstacles(inst, is_moving)
        for i, (name, log) in enumerate(logs.items()):
            ax = fig.add_subplot(len(rows), n, row * n + i + 1)
            hit = closest_approach(log, inst, is_moving)
            if hit is None:
                ax.text(0.5, 0.5, f"no {what} obstacle in mission {inst.mission_id}", ha="center", va="center",
                        transform=ax.transAxes, fontsize=8)
                ax.set_axis_off()
                continue
            k, j, clear = hit
            tk = float(log["t"][k])
            draw_scene(ax, inst, t=tk)
            if is_moving:
                ts = np.linspace(max(0.0, tk - window_s), tk + window_s, 50)
                ax.plot(obs[j, 0] + obs[j, 3] * ts, obs[j, 1] + obs[j, 4] * ts, ls=":", color="k", lw=0.8)
                ax.add_patch(Circle((obs[j, 0] + obs[j, 3] * tk, obs[j, 1] + obs[j, 4] * tk), obs[j, 2],
                                    color="0.3", alpha=0.35, lw=0))
            uav = int(log["uav_id"][k])
            u = log.filter((pl.col("uav_id") == uav) & ((pl.col("t") - tk).abs() <= window_s))
            ax.plot(u["x"], u["y"], lw=1.5, color="tab:blue", label=f"UAV {uav} true")
            ax.plot(u["x_est"], u["y_est"], lw=0.9, ls="--", color="tab:orange", label=f"{name.upper()} estimate")
            cx, cy = float(log["x"][k]), float(log["y"][k])
            ax.scatter([cx], [cy], s=18, c="crimson", zorder=6, label=f"closest, t = {tk:.0f} s")
            ax.set_xlim(cx - 110, cx + 110)
            ax.set_ylim(cy - 110, cy + 110)
            ax.set_title(f"{name.upper()}, mission {inst.mission_id}, {what} obstacle: closest {clear:.1f} m",
                         fontsize=8)
            ax.legend(fontsize=6, loc="lower left")
    return save_figure(fig, path)


def rmse_figure(logs: dict[str, pl.DataFrame], raw_rmse: float, path: str | Path) -> Path:
    """Fig. 11: position error of the estimates over time (mean over the airborne UAVs, 5 s windows) for each
    filter, with the raw sensor's RMSE."""
    fig = new_figure(6.5, 3.6)
    ax = fig.add_subplot(1, 1, 1)
    for name, log in logs.items():
        t = log["t"].to_numpy()
        e2 = _error(log) ** 2
        edges = np.arange(0, t.max() + 5, 5.0)
        idx = np.digitize(t, edges)
        tt = [edges[i - 1] + 2.5 for i in np.unique(idx)]
        rm = [float(np.sqrt(e2[idx == i].mean())) for i in np.unique(idx)]
        ax.plot(tt, rm, lw=1.2, label=f"{name.upper()} (RMSE {np.sqrt(e2.mean()):.2f} m)")
    ax.axhline(raw_rmse, color="k", ls=":", lw=1, label=f"raw measurements ({raw_rmse:.2f} m)")
    ax.set_xlabel("mission time [s]", fontsize=7)
    ax.set_ylabel("position RMSE [m]", fontsize=7)
    ax.legend(fontsize=6)
    ax.tick_params(labelsize=6)
    return save_figure(fig, path)


def trajectories_figure(panels: list[tuple[object, dict[str, pl.DataFrame]]], path: str | Path) -> Path:
    """Fig. 12: flown trajectories of the proposed planner and Q-learning on the same missions."""
    n = len(panels)
    fig = new_figure(4.8 * n, 4.6)
    for i, (inst, logs) in enumerate(panels):
        ax = fig.add_subplot(1, n, i + 1)
        draw_scene(ax, inst)
        for name, log in logs.items():
            for q in log["uav_id"].unique().sort().to_list():
                u = log.filter(pl.col("uav_id") == q)
                ax.plot(
                    u["x"],
                    u["y"],
                    lw=1.0,
                    color=PLANNER_COLOURS.get(name, "tab:gray"),
                    alpha=0.8,
                    label=PLANNER_LABELS.get(name, name) if q == log["uav_id"].min() else None,
                )
        ax.set_title(f"mission {inst.mission_id}, N = {inst.n_targets}", fontsize=8)
        ax.legend(fontsize=6, loc="lower left")
    return save_figure(fig, path)


def by_n_figure(tables: dict[str, tuple[str, list[dict]]], planners, path: str | Path, title: str) -> Path:
    """Figs. 13–15: a metric by N bucket for every planner, mean with its 95 % interval."""
    fig = new_figure(5.2 * len(tables), 3.8)
    for i, (label, rows) in enumerate(tables.values()):
        ax = fig.add_subplot(1, len(tables), i + 1)
        N = np.array([r["N"] for r in rows], dtype=float)
        for j, p in enumerate(planners):
            m = np.array([np.nan if r.get(p) is None else r[p] for r in rows], dtype=float)
            lo = np.array([np.nan if r.get(f"{p}_lo") is None else r[f"{p}_lo"] for r in rows], dtype=float)
            hi = np.array([np.nan if r.get(f"{p}_hi") is None else r[f"{p}_hi"] for r in rows], dtype=float)
            if not np.isfinite(m).any():
                continue
            x = N + (j - len(planners) / 2) * 0.35
            ax.errorbar(
                x,
                m,
                yerr=[np.nan_to_num(m - lo), np.nan_to_num(hi - m)],
                marker="o",
                ms=3,
                lw=1,
                capsize=2,
                color=PLANNER_COLOURS.get(p, "tab:gray"),
                label=PLANNER_LABELS.get(p, p),
            )
        ax.set_xlabel("targets N (bucket)", fontsize=7)
        ax.set_ylabel(label, fontsize=7)
        ax.tick_params(labelsize=6)
        if i == 0:
            ax.legend(fontsize=6)
    fig.suptitle(title, fontsize=9)
    return save_figure(fig, path)
