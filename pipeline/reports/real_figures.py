"""Figures of the real-flight validation (paper Figs. 19-25): the velocity-letter transition matrix, belief
correction on letter sequences, the trajectory with its corrections, local path prediction, unseen layouts
and the success rates. Each function draws from tables and writes one PNG. Flight and experiment ids come
from file and folder names nobody here wrote: every text that shows one is drawn with ``parse_math=False``
(a ``$`` in a name is a dollar sign, never mathtext that could fail to parse or render something else)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import polars as pl
from matplotlib.collections import LineCollection
from matplotlib.colors import ListedColormap

from pipeline.reports.common import draw_route, new_figure, save_figure

__all__ = ["has_truth", "transitions_figure", "label_errors_figure", "labels_figure", "trajectory_figure",
           "path_figure", "layout_figure", "success_figure", "note_figure", "belief_figures", "success_figures"]


def note_figure(path: str | Path, text: str) -> Path:
    """A small figure that only says why there is nothing to draw (keeps a declared output present)."""
    fig = new_figure(4.0, 1.2)
    fig.text(0.5, 0.5, text, ha="center", va="center", fontsize=9)
    return save_figure(fig, path)


def _letter_names(protos: np.ndarray) -> list[str]:
    return [f"{i}: {v:.2f} m/s, {vz:+.2f}, {np.degrees(w):+.0f}°/s" for i, (v, vz, w) in enumerate(protos)]


def transitions_figure(T: np.ndarray, protos: np.ndarray, n_windows: int, path: str | Path) -> Path:
    """Fig. 19: the combined velocity-letter transition matrix of every flight (row = letter at t)."""
    k = len(T)
    fig = new_figure(7.2, 6.0)
    ax = fig.add_subplot(111)
    im = ax.imshow(T, cmap="viridis", vmin=0, vmax=max(float(T.max()), 1e-9))
    names = _letter_names(protos)
    ax.set_xticks(range(k), [str(i) for i in range(k)], fontsize=7)
    ax.set_yticks(range(k), names, fontsize=6)
    ax.set_xlabel("letter at t+1")
    ax.set_ylabel("letter at t  (prototype: v_h, v_z, turn rate)")
    ax.set_title(f"Real-flight velocity-letter transitions ({n_windows} windows)", fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="P(next letter | letter)")
    return save_figure(fig, path, crop=True)


def _flight(table: pl.DataFrame, flight_id: str) -> pl.DataFrame:
    return table.filter(pl.col("flight_id") == flight_id).sort("window")


def has_truth(f: pl.DataFrame) -> bool:
    """Whether a belief table (or one flight of it) has ground-truth letters (synthetic pilots only)."""
    return "truth" in f.columns and f["truth"].is_not_null().any()


def label_errors_figure(table: pl.DataFrame, flight_id: str, path: str | Path, first: int = 40) -> Path:
    """Fig. 20: the first windows of one flight (before the belief has converged), each letter against what it
    is scored with (DESIGN §5.6). With a ground truth: the observed letter, the prior prediction and the
    corrected belief (forecast as dots), every one against the truth. Without one (a real log): the prior and the
    forecast against the observed letter — the corrected belief has seen the window and is not scored."""
    f = _flight(table, flight_id).head(first)
    w = f["window"].to_numpy()
    get = {c: f[c].to_numpy() for c in ("observed", "prior", "corrected", "forecast")}
    ok = get["prior"] >= 0                                  # windows with a prediction (the ones scored)
    if has_truth(f):
        ref = f["truth"].fill_null(-1).to_numpy()
        ok &= ref >= 0
        ref_name = "truth (noise-free flight)"
        panels = [("observed", "observed letter (GNG of the noisy window)"), ("prior", "prior argmax T[ℓ_t-1]"),
                  ("corrected", "corrected belief α_t")]
    else:
        ref, ref_name = get["observed"], "observed letter"
        panels = [("prior", "prior argmax T[ℓ_t-1]"), ("forecast", "forecast argmax α_t-1 T")]
    fig = new_figure(8.0, 1.6 + 1.5 * len(panels))
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
    for ax, (col, name) in zip(axes, panels):
        pred = get[col]
        ax.step(w, ref, where="mid", color="k", lw=1.2, label=ref_name)
        ax.plot(w[ok], pred[ok], "o", ms=4, mfc="none", color="tab:blue", label=name)
        bad = ok & (pred != ref)
        ax.plot(w[bad], pred[bad], "x", ms=7, color="tab:red", label=f"error ({bad.sum()} of {ok.sum()})")
        if col == "corrected":
            fok = ok & (get["forecast"] >= 0)
            ax.plot(w[fok], get["forecast"][fok], ".", ms=3, color="tab:green", label="forecast (α_t-1 T)")
        ax.set_ylabel("letter")
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[-1].set_xlabel("window")
    against = "the ground truth" if has_truth(f) else "the observed letter (no ground truth in this log)"
    axes[0].set_title(f"Belief correction on {flight_id}: first {len(f)} windows, scored against {against}",
                      fontsize=9, parse_math=False)
    return save_figure(fig, path, crop=True)


def labels_figure(table: pl.DataFrame, experiment_id: str, path: str | Path, k: int) -> Path:
    """Fig. 22: label strips of every flight of one experiment: the ground truth (where the log has one), the
    original (observed), corrected, predicted (the filter's forecast) and prior letters."""
    flights = table.filter(pl.col("experiment_id") == experiment_id)["flight_id"].unique(maintain_order=True)
    truth = has_truth(table.filter(pl.col("experiment_id") == experiment_id))
    names = (["truth"] if truth else []) + ["original", "corrected", "predicted", "prior"]
    fig = new_figure(8.0, 1.1 + (1.6 + 0.3 * truth) * len(flights))
    axes = np.atleast_1d(fig.subplots(len(flights), 1))
    cmap = ListedColormap(np.vstack([[1, 1, 1, 1], _palette(k)]))
    for ax, fid in zip(axes, flights):
        f = _flight(table, fid)
        cols = (["truth"] if truth else []) + ["observed", "corrected", "forecast", "prior"]
        rows = np.vstack([f[c].fill_null(-1).to_numpy() for c in cols]) + 1
        ax.imshow(rows, aspect="auto", cmap=cmap, vmin=0, vmax=k, interpolation="nearest")
        ax.set_yticks(range(len(names)), names, fontsize=7)
        ax.set_title(fid, fontsize=8, parse_math=False)
        ax.tick_params(labelsize=6)
    axes[-1].set_xlabel("window (white: no prediction yet)")
    return save_figure(fig, path)


def _palette(k: int) -> np.ndarray:
    from matplotlib import colormaps

    return colormaps["tab20"](np.arange(k) % 20)


def trajectory_figure(path_df: pl.DataFrame, table: pl.DataFrame, flight_id: str, path: str | Path) -> Path:
    """Fig. 21: the observed 3-D trajectory against the one predicted window by window from the forecast
    letters; circled: with a ground truth, the windows whose observed letter was wrong and the corrected belief
    right; without one, the windows where the forecast was right and the prior wrong."""
    f = _flight(table, flight_id)
    scored = f.filter(pl.col("prior") >= 0)
    if has_truth(f):
        fixed = scored.filter((pl.col("observed") != pl.col("truth")) & (pl.col("corrected") == pl.col("truth")))
        what = "observed wrong, corrected right"
    else:
        fixed = scored.filter((pl.col("prior") != pl.col("observed")) & (pl.col("forecast") == pl.col("observed")))
        what = "prior wrong, forecast right"
    fixed = fixed["window"]
    fig = new_figure(6.5, 5.5)
    ax = fig.add_subplot(111, projection="3d")
    ax.plot(path_df["x"], path_df["y"], path_df["z"], color="k", lw=1.0, label="observed")
    for _, g in path_df.group_by("window", maintain_order=True):
        ax.plot(g["x_pred"], g["y_pred"], g["z_pred"], color="tab:blue", lw=1.0, ls="--")
    ax.plot([], [], color="tab:blue", ls="--", label="predicted (forecast letters)")
    starts = path_df.group_by("window", maintain_order=True).first().filter(pl.col("window").is_in(fixed.to_list()))
    ax.scatter(starts["x"], starts["y"], starts["z"], s=80, facecolors="none", edgecolors="tab:red",
               label=f"{what} ({starts.height})")
    ax.set_xlabel("east [m]", fontsize=7)
    ax.set_ylabel("north [m]", fontsize=7)
    ax.set_zlabel("up [m]", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"{flight_id}: observed vs predicted", fontsize=9, parse_math=False)
    return save_figure(fig, path)


def path_figure(paths: dict[str, pl.DataFrame], scores: dict[str, dict], path: str | Path) -> Path:
    """Fig. 24: human (flown) vs predicted local paths, top view, one panel per flight (at most four)."""
    items = list(paths.items())[:4]
    cols = min(max(len(items), 1), 2)
    rows = (max(len(items), 1) + cols - 1) // cols
    fig = new_figure(4.6 * cols, 4.4 * rows)
    axes = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    for ax in axes[len(items):]:
        ax.set_visible(False)
    for ax, (fid, p) in zip(axes, items):
        ax.plot(p["x"], p["y"], color="k", lw=1.2, label="flown (human)")
        wins = [g for _, g in p.group_by("window", maintain_order=True)]   # one collection per series (not a line
        for cx, cy, kw in (("x_pred", "y_pred", {"color": "tab:blue", "lw": 1.0, "label": "predicted"}),  # a window)
                           ("x_cv", "y_cv", {"color": "tab:orange", "lw": 0.7, "ls": ":",
                                             "label": "constant velocity"})):
            ax.add_collection(LineCollection([g.select(cx, cy).to_numpy() for g in wins], **kw))
        s = scores[fid]
        ax.set_title(f"{fid}\nRMSE {s['rmse']:.2f} m (cv {s['rmse_cv']:.2f}), DTW {s['dtw']:.2f} m", fontsize=7,
                     parse_math=False)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
        ax.legend(fontsize=6)
    return save_figure(fig, path)


def layout_figure(depot: np.ndarray, original: np.ndarray, moved: np.ndarray, routes: list[list[int]],
                  title: str, path: str | Path) -> Path:
    """Fig. 23: an unseen layout: the experiment's targets moved, the change marked, the planner's routes on
    the moved layout (model frame coordinates, target ids 1..N)."""
    fig = new_figure(5.5, 5.2)
    ax = fig.add_subplot(111)
    ax.scatter(original[:, 0], original[:, 1], s=25, facecolors="none", edgecolors="0.5", label="original layout")
    for a, b in zip(original, moved):
        ax.annotate("", xy=b[:2], xytext=a[:2], arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 0.8})
    ax.scatter(moved[:, 0], moved[:, 1], s=25, c="k", zorder=3, label="unseen layout")
    for u, r in enumerate(routes):
        if r:
            draw_route(ax, depot, moved, r, u, lw=1.2)
    ax.scatter([depot[0]], [depot[1]], marker="s", s=40, c="crimson", zorder=4, label="depot")
    ax.set_aspect("equal")
    ax.legend(fontsize=6)
    ax.tick_params(labelsize=6)
    ax.set_title(title, fontsize=8, parse_math=False)
    return save_figure(fig, path)


def success_figure(table: pl.DataFrame, path: str | Path) -> Path:
    """Fig. 25: success rate per experiment at the four levels (n/a levels drawn as hatched gaps)."""
    levels = ["division", "route", "motion", "completion"]
    exps = table["experiment_id"].to_list()
    fig = new_figure(max(6.0, 1.4 * len(exps) + 2.0), 3.8)
    ax = fig.add_subplot(111)
    width = 0.8 / len(levels)
    for j, lev in enumerate(levels):
        vals = table[lev].to_numpy().astype(float)
        x = np.arange(len(exps)) + (j - 1.5) * width
        ok = np.isfinite(vals)
        ax.bar(x[ok], 100 * vals[ok], width, label=lev)
        for xi in x[~ok]:
            ax.text(xi, 2, "n/a", ha="center", fontsize=6, rotation=90)
    ax.set_xticks(range(len(exps)), exps, fontsize=6, rotation=15, parse_math=False)
    ax.set_ylabel("success [%]")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=7, ncol=4, loc="lower center", bbox_to_anchor=(0.5, 1.0))
    return save_figure(fig, path, crop=True)


def belief_figures(seg: pl.DataFrame, table: pl.DataFrame, model, samples: pl.DataFrame, fig: dict) -> None:
    """Figs. 19–22 of the belief correction: the letters' transition matrix, label errors, the trajectory and the
    label strips of the flight with the most windows (one with a ground truth first)."""
    from pipeline.evaluation.belief_correction import sequences, transition_counts, transition_matrix
    from pipeline.evaluation.path_prediction import letter_prototypes, predict_path

    protos = letter_prototypes(model)
    k = len(protos)
    seqs = [s["letter"].to_numpy() for s in sequences(seg)]          # runs of consecutive windows
    transitions_figure(transition_matrix(transition_counts(seqs, k), 1e-9), protos, seg.height,
                         fig["transitions"])
    # the flight shown: the most windows (ties: first id), its experiment for the label strips
    counts = (table.group_by("flight_id").agg(pl.len(), truth=pl.col("truth").is_not_null().any())
              .sort(["truth", "len", "flight_id"], descending=[True, True, False]))   # a flight with a truth first
    fid = counts["flight_id"][0]
    exp = table.filter(pl.col("flight_id") == fid)["experiment_id"][0]
    label_errors_figure(table, fid, fig["errors"])
    labels_figure(table, exp, fig["labels"], k)
    path = predict_path(samples.filter(pl.col("flight_id") == fid), table.filter(pl.col("flight_id") == fid), protos,
                        "forecast")
    trajectory_figure(path, table, fid, fig["trajectory"])


def success_figures(table, layouts, paths, scores, config, fig: dict) -> None:
    """Figs. 23–25 of the real-flight validation: an unseen layout, local path prediction, the success rates."""
    if layouts:
        exp, inst, moved, routes = layouts[0]
        layout_figure(inst.depot, inst.targets, moved.targets, routes,
                        f"{exp}: targets rotated {config.rotation_deg:g}°, "
                        f"radius ×{config.radial_scale:g} (model frame)",
                        fig["layout"])
    else:
        note_figure(fig["layout"], "no experiment with targets")
    if paths:
        path_figure(paths, scores, fig["paths"])
    else:
        note_figure(fig["paths"], "no lettered real flights")
    if table.height:
        success_figure(table, fig["success"])
    else:
        note_figure(fig["success"], "no real experiments")
