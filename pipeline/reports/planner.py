"""Figure of one online-planner decision: the planned routes (mission and route levels) and, when the
decision was flown in closed loop, the true trajectories coloured by the motion letter's repulsion gain
(paper Figs. 5–6 in one picture)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl
from matplotlib.collections import LineCollection

from pipeline.reports.common import UAV_COLOURS, draw_route, draw_scene, new_figure, save_figure

__all__ = ["decision_figure", "Flown"]


@dataclass(frozen=True, eq=False)
class Flown:
    """What the right panel draws of a closed-loop flight: its per-tick log (table ``sim_log``) and three numbers
    (a :class:`~pipeline.control.simulator.SimResult` has the same attributes; the report reads them from
    ``sim_flights``)."""

    log: pl.DataFrame
    makespan: float
    min_sep: float
    min_obs_clear: float


def decision_figure(decision, path: str | Path, n_original: int | None = None, sim: Flown | None = None,
                    gains=None) -> Path:
    """Left: planned routes with each UAV's mission and route word. Right (``sim``: a :class:`Flown`, or a
    :class:`~pipeline.control.simulator.SimResult`): the flown true trajectories, line colour = repulsion
    gain of the letter executed (``gains``: per world-model letter id, e.g. ``planner.motion.gain``)."""
    inst = decision.instance
    n0 = inst.n_targets if n_original is None else n_original
    panels = 2 if sim is not None else 1
    fig = new_figure(5.0 * panels, 5.0)
    ax = fig.add_subplot(1, panels, 1)
    draw_scene(ax, inst, n0)
    for q, r in enumerate(decision.routes):
        if not r:
            continue
        draw_route(ax, inst.depot, inst.targets, r, q, decision.route_words[q], lw=1.3)
    d = decision.delta
    ax.set_title(f"decision: {decision.n_used} UAVs, Δ mission {d['mission']:.2f}, route {d['route']:.2f}", fontsize=8)
    ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.05), ncol=2, frameon=False)
    if sim is not None:
        ax2 = fig.add_subplot(1, panels, 2, sharex=ax, sharey=ax)
        draw_scene(ax2, inst, n0)
        log = sim.log
        g = np.asarray(gains) if gains is not None else None
        lc = None
        for q in sorted(set(log["uav_id"].to_list())):
            lq = log.filter(log["uav_id"] == q).sort("t")
            xy = lq.select("x", "y").to_numpy()
            if len(xy) < 2:
                continue
            segs = np.stack([xy[:-1], xy[1:]], axis=1)
            if g is not None:
                lc = LineCollection(segs, array=g[lq["letter"].to_numpy()[1:]], cmap="viridis", lw=1.4)
                lc.set_clim(0, max(float(g.max()), 1e-9))
            else:
                lc = LineCollection(segs, colors=UAV_COLOURS[q % len(UAV_COLOURS)], lw=1.4)
            ax2.add_collection(lc)
        if g is not None and lc is not None:
            cb = fig.colorbar(lc, ax=ax2, fraction=0.046, pad=0.02)
            cb.set_label("repulsion gain of the executed motion letter", fontsize=6)
            cb.ax.tick_params(labelsize=6)
        ax2.set_title(f"closed loop: makespan {sim.makespan:.0f} s, min separation {sim.min_sep:.0f} m, "
                      f"min clearance {sim.min_obs_clear:.0f} m", fontsize=8)
    return save_figure(fig, path, crop=True)
