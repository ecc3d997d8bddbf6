"""The attribution figure: plan cost against the number of demonstrations the world model learned from (the
learning curve), with the no-learning floor and the expert at 1.0 (not in the paper)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.reports.common import PLANNER_COLOURS, new_figure, save_figure

__all__ = ["learning_curve_figure"]


def learning_curve_figure(curves: dict[str, list[dict]], floors: dict[str, dict], path: str | Path, rule: str) -> Path:
    """``curves``: label -> summary rows (``demonstrations``, ``cost_vs_expert``, ``ci_lo``, ``ci_hi``) ordered by
    the number of demonstrations; ``floors``: label -> a summary row drawn as a horizontal band (its 95 %
    interval)."""
    fig = new_figure(6.6, 4.2)
    ax = fig.add_subplot(111)
    for (label, curve), (colour, marker) in zip(curves.items(), [(PLANNER_COLOURS["proposed"], "o"),
                                                                   ("tab:purple", "s")]):
        if not curve:
            continue
        x = np.array([r["demonstrations"] for r in curve], dtype=float)
        m = np.array([r["cost_vs_expert"] for r in curve], dtype=float)
        lo = np.array([r["ci_lo"] for r in curve], dtype=float)
        hi = np.array([r["ci_hi"] for r in curve], dtype=float)
        ax.errorbar(x, m, yerr=[m - lo, hi - m], marker=marker, ms=4, lw=1.3, capsize=3, color=colour, label=label)
        for (xi, mi) in zip(x, m):
            ax.annotate(f"{mi:.3f}", (xi, mi), textcoords="offset points", xytext=(4, 5), fontsize=6, color=colour)
    styles = iter([("tab:red", "--"), ("tab:gray", ":"), ("tab:green", "-.")])
    for label, r in floors.items():
        c, ls = next(styles)
        ax.axhline(r["cost_vs_expert"], color=c, ls=ls, lw=1.1, label=f"{label}: {r['cost_vs_expert']:.3f}")
        ax.axhspan(r["ci_lo"], r["ci_hi"], color=c, alpha=0.12, lw=0)
    ax.axhline(1.0, color="k", lw=1.0, label="GA–RF expert (= 1)")
    ax.set_xscale("log")
    ax.set_xlabel("training demonstrations the world model learned from (log scale)", fontsize=8)
    ax.set_ylabel("plan cost / expert's (mean, 95 % interval)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6.5, loc="upper right", framealpha=0.9)
    lo_x, hi_x = ax.get_xlim()
    ax.set_xlim(lo_x, hi_x * 1.6)
    ax.set_title(f"Learning curve on the test missions — rule: {rule.split(',')[0]}", fontsize=9)
    return save_figure(fig, path)
