"""Shared pieces of the report figures: one PNG writer (atomic, no timestamp: byte-identical re-runs),
the planner colours and labels, and the mission scene (obstacles, targets, depot)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.io import atomic_path

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["new_figure", "save_figure", "draw_scene", "draw_route", "draw_flight", "UAV_COLOURS", "PLANNER_COLOURS",
           "PLANNER_LABELS"]

UAV_COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive"]
PLANNER_COLOURS = {
    "proposed": "tab:blue",
    "ga_rf": "k",
    "qlearning": "tab:red",
    "insertion": "tab:green",
    "pyvrp": "tab:purple",
    "ortools": "tab:orange",
}
PLANNER_LABELS = {
    "proposed": "proposed (active inference)",
    "ga_rf": "GA–RF expert",
    "qlearning": "Q-learning",
    "insertion": "cheapest insertion + 2-opt",
    "pyvrp": "PyVRP",
    "ortools": "OR-Tools",
}


def new_figure(w: float, h: float) -> Figure:
    # matplotlib is imported here, not with the module: the page's stage reads the labels above and draws nothing
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h))
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | Path, dpi: int = 110, crop: bool = False,
                rect: tuple[float, float, float, float] = (0, 0, 1, 1)) -> Path:
    """Write ``fig`` atomically as PNG (no timestamp: the same bytes every run); ``crop`` grows/crops the canvas to
    every artist (legends placed outside the axes); ``rect``: the part of the canvas the axes are laid out in."""
    fig.tight_layout(rect=rect)
    with atomic_path(path, ".png") as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, metadata={"Software": None},
                    **({"bbox_inches": "tight", "pad_inches": 0.1} if crop else {}))
    return Path(path)


def draw_scene(ax, inst, n_original: int | None = None, t: float = 0.0) -> None:
    """Static obstacles (grey; dotted: inflated by d_min_obs), moving obstacles at time t (circles with
    velocity arrows), targets (black; inserted ones as gold stars) and the depot (red square)."""
    from matplotlib.patches import Circle

    n0 = inst.n_targets if n_original is None else n_original
    for cx, cy, r in inst.static_obstacles:
        ax.add_patch(Circle((cx, cy), r, color="0.6", alpha=0.8, lw=0))
        ax.add_patch(Circle((cx, cy), r + inst.d_min_obs, fill=False, ls=":", color="0.5", lw=0.8))
    for cx, cy, r, vx, vy in inst.dynamic_obstacles:
        cx, cy = cx + vx * t, cy + vy * t
        ax.add_patch(Circle((cx, cy), r, fill=False, color="k", lw=0.8))
        ax.annotate("", xy=(cx + 20 * vx, cy + 20 * vy), xytext=(cx, cy), arrowprops={"arrowstyle": "->", "lw": 0.8})
    tg = inst.targets
    ax.scatter(tg[:n0, 0], tg[:n0, 1], s=10, c="k", zorder=3)
    if len(tg) > n0:
        ax.scatter(tg[n0:, 0], tg[n0:, 1], s=90, marker="*", c="gold", edgecolors="k", zorder=5, label="new target")
    ax.scatter([inst.depot[0]], [inst.depot[1]], marker="s", s=40, c="crimson", zorder=4)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=6)


def draw_route(ax, depot, targets, route, uav: int, words: str = "", label: bool = True, **style) -> None:
    """One UAV's route depot → targets → depot (target ids 1..N index ``targets``) in the UAV's colour, labelled
    "UAV {uav}" (the tables' ids, from 0) and ``words`` after a colon; ``style``: matplotlib line keywords."""
    import numpy as np

    pts = np.vstack([depot[:2], targets[np.asarray(route) - 1, :2], depot[:2]])
    text = (f"UAV {uav}: {words}" if words else f"UAV {uav}") if label else None
    ax.plot(pts[:, 0], pts[:, 1], color=UAV_COLOURS[uav % len(UAV_COLOURS)], label=text, **style)


def draw_flight(ax, inst, plans, traj) -> None:
    """Each UAV's planned route (dashed, depot -> targets -> depot) and its flown trajectory (solid), one colour
    per UAV; ``plans``/``traj`` are one mission's rows of the `plans` / `trajectories` tables."""
    import polars as pl

    for q in sorted(set(plans["uav_id"].to_list())):
        col = UAV_COLOURS[q % len(UAV_COLOURS)]
        seq = plans.filter(pl.col("uav_id") == q).sort("seq")["target_id"].to_numpy()
        draw_route(ax, inst.depot, inst.targets, seq, q, label=False, ls="--", lw=0.6, alpha=0.6)
        tq = traj.filter(pl.col("uav_id") == q).sort("t")
        ax.plot(tq["x"], tq["y"], lw=1.4, color=col, label=f"UAV {q}: {len(seq)} targets")
