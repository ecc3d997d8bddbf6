"""Figures. World-model heatmaps (paper Fig. 3 a–d).

Every heatmap shows a smoothed conditional matrix P(column | row). Rows and columns are ordered by
decreasing demonstration frequency (for Fig. 3a, N buckets and Q_used in numeric order); the
``top_k`` most frequent symbols are drawn, the remaining rows are merged into one ``other (m)`` row
(the count-weighted mean of their rows) and the remaining columns into one ``other (m)`` column (the
sum of their probabilities), followed by the novelty column ∅, so every drawn row still sums to 1. The
colour scale is set by the individually drawn cells (an aggregated column above it saturates; the
printed values are exact).
PNG files are written atomically and without timestamps (byte-identical across runs).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy import sparse

from pipeline.reports.common import save_figure

__all__ = ["aggregate_matrix", "heatmap", "worldmodel_figures", "WORLDMODEL_FIGURES", "LETTER_NOTE"]

LETTER_NOTE = ("Spatial letter = ring digit (0 = nearest the depot) + sector letter (a = first sector "
               "counter-clockwise from east). Mission word = letters of a UAV's targets joined by '+'; route word = "
               "letters in visiting order joined by '-', ':ccw'/':cw'/':col' = rotation about the depot; motion "
               "word = run-length-collapsed GNG motion letters of a leg joined by '.'; ∅ = novelty symbol.")

WORLDMODEL_FIGURES = {
    "a": ("worldmodel_a_qused_given_nbucket.png", "nbucket", "q_used",
          "(a) P(Q_used | N bucket)", "N bucket (nearest of 10..50 targets)", "UAVs used Q_used"),
    "b": ("worldmodel_b_mission_given_context.png", "context", "mission",
          "(b) P(mission word | context)", "context N bucket / Q_used", "mission word"),
    "c": ("worldmodel_c_route_given_mission.png", "mission", "route",
          "(c) T Msn→Rte: P(route word | mission word)", "mission word", "route word"),
    "d": ("worldmodel_d_motion_given_route.png", "route", "motion",
          "(d) T Rte→Mot: P(motion word | route word)", "route word", "motion word"),
}


def _order(counts: np.ndarray, words: list[str], numeric: bool) -> np.ndarray:
    """Indices of the observed symbols (not ∅, id 0), most frequent first (or numeric order)."""
    ids = np.flatnonzero(counts > 0)
    ids = ids[ids != 0]
    if numeric:
        key = [float("".join(ch for ch in words[i] if ch.isdigit() or ch == ".") or "inf") for i in ids]
        return ids[np.argsort(key, kind="stable")]
    return ids[np.lexsort((ids, -counts[ids]))]


def aggregate_matrix(counts, alpha: float, row_words: list[str], col_words: list[str], top_k: int,
                     numeric: bool = False):
    """Top-k rows/columns of the smoothed matrix ``(n_sd + α) / (n_s + α K)`` of ``counts`` (dense or
    scipy sparse, K_src × K_dst, id 0 = ∅) with the rest aggregated (see module doc). Only the drawn
    rows are densified. Returns ``(matrix, row_labels, col_labels)``; every returned row sums to 1."""
    C = sparse.csr_array(counts)
    K = C.shape[1]
    row_counts = np.asarray(C.sum(axis=1)).ravel().astype(np.float64)
    col_counts = np.asarray(C.sum(axis=0)).ravel().astype(np.float64)
    rows = _order(row_counts, row_words, numeric)
    cols = _order(col_counts, col_words, numeric)
    top_r, rest_r = rows[:top_k], rows[top_k:]
    top_c = cols[:top_k]
    rest_c = np.setdiff1d(np.arange(1, K), top_c)
    blocks = [(C[top_r].toarray() + alpha) / (row_counts[top_r, None] + alpha * K)] if len(top_r) else []
    row_labels = [row_words[i] for i in top_r]
    if len(rest_r):
        n = row_counts[rest_r]
        s = n / (n + alpha * K)                  # count weight / normaliser of each merged row
        blocks.append(((C[rest_r].T @ s) + alpha * s.sum())[None, :] / n.sum())
        row_labels.append(f"other ({len(rest_r)})")
    M = np.vstack(blocks) if blocks else np.zeros((0, K))
    out = [M[:, top_c]]
    col_labels = [col_words[i] for i in top_c]
    if len(rest_c):
        out.append(M[:, rest_c].sum(1, keepdims=True))
        col_labels.append(f"other ({len(rest_c)})")
    out.append(M[:, [0]])
    col_labels.append(col_words[0])
    return np.hstack(out), row_labels, col_labels


def heatmap(matrix: np.ndarray, row_labels: list[str], col_labels: list[str], title: str, ylabel: str,
            xlabel: str, path: str | Path, note: str = "") -> Path:
    """Draw one annotated heatmap and write it as PNG (atomic, no timestamp)."""
    nr, nc = matrix.shape
    fig = Figure(figsize=(max(6.0, 0.45 * nc + 3.0), max(4.0, 0.35 * nr + 3.0)), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    # colour scale from the individually drawn cells: an aggregated 'other' column would wash them out
    own = [j for j, lab in enumerate(col_labels) if not lab.startswith("other (")]
    vmax = max(float(matrix[:, own].max(initial=0.0)), 1e-12)
    im = ax.imshow(matrix, cmap="viridis", vmin=0.0, vmax=vmax, aspect="auto")
    ax.set_xticks(range(nc), labels=col_labels, rotation=90, fontsize=7)
    ax.set_yticks(range(nr), labels=row_labels, fontsize=7)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    if nr * nc <= 400:
        for i in range(nr):
            for j in range(nc):
                v = matrix[i, j]
                ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=5.5,
                        color="black" if v > 0.6 * vmax else "white")
    fig.colorbar(im, ax=ax, fraction=0.04, pad=0.02, label="probability",
                 extend="max" if matrix.max() > vmax else "neither")
    if note:
        fig.text(0.01, 0.005, note, fontsize=5.5, wrap=True, va="bottom")
    return save_figure(fig, path, rect=(0, 0.06 if note else 0, 1, 1))


def worldmodel_figures(wm, outdir: str | Path, top_k: int = 15) -> list[Path]:
    """Paper Fig. 3 a–d from a fitted :class:`~pipeline.worldmodel.WorldModel`."""
    paths = []
    for key, (name, src, dst, title, ylabel, xlabel) in WORLDMODEL_FIGURES.items():
        M, rl, cl = aggregate_matrix(wm.counts(src, dst), wm.alpha, wm.dictionary(src)["word"].to_list(),
                                     wm.dictionary(dst)["word"].to_list(), top_k, numeric=(key == "a"))
        paths.append(heatmap(M, rl, cl, title, ylabel, xlabel, Path(outdir) / name, note=LETTER_NOTE))
    return paths
