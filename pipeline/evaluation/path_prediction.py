"""Local path prediction from motion primitives (paper: *Local Path Prediction*).

Each window of a flight is predicted before it is flown: from the observed position and course at the
window's first sample, the predicted letter's prototype (horizontal speed v, vertical speed v_z, turn rate
ψ̇ — the real GNG node in physical units) is integrated in closed form over the window's sample times,

    ψ(τ) = ψ0 + ψ̇ τ,  x(τ) = x0 + v/ψ̇ (sin ψ(τ) − sin ψ0),  y(τ) = y0 − v/ψ̇ (cos ψ(τ) − cos ψ0),  z = z0 + v_z τ

(a straight line when ψ̇ → 0; ψ is the math angle atan2(v_y, v_x), as in the features). The path restarts
from the flown position every window, so it is *local*: errors do not accumulate across windows. The same
integration with the velocity at the window start held constant is the anchor (constant-velocity) path.
Scores: RMSE over the time-aligned samples and the dynamic-time-warping distance per sample, warping within
±``DTW_BAND_S`` (a Sakoe–Chiba band in time: a local prediction is compared with what was flown around it).
"""
from __future__ import annotations

import math

import numba
import numpy as np
import polars as pl

__all__ = ["DTW_BAND_S", "letter_prototypes", "predict_path", "dtw_distance", "path_scores"]


def letter_prototypes(model) -> np.ndarray:
    """The nodes of a fitted real-flight GNG (features v, v_z, psi_dot) in physical units: rows [v_h, v_z, ψ̇]."""
    return model.cluster_centers_ * model.feature_scale_ + model.feature_mean_


def predict_path(samples: pl.DataFrame, windows: pl.DataFrame, protos: np.ndarray, letter: str) -> pl.DataFrame:
    """Predicted positions of every valid sample of the windows that have a prediction.

    ``samples``: one flight's `samples` (t, x, y, z, vx, vy, vz, valid); ``windows``: that flight's windows
    (t0, t1 and the column ``letter``, -1 = no prediction); ``protos``: (k, 3) physical prototypes
    [v, v_z, ψ̇]. Returns t, window, x, y, z (flown) and x_pred, y_pred, z_pred, x_cv, y_cv, z_cv."""
    w = windows.filter(pl.col(letter) >= 0).select("window", "t0", "t1", pl.col(letter).alias("_l")).sort("t0")
    s = (samples.filter(pl.col("valid")).select("t", "x", "y", "z", "vx", "vy", "vz").sort("t")
         .join_asof(w, left_on="t", right_on="t0", strategy="backward")
         .filter(pl.col("_l").is_not_null() & (pl.col("t") <= pl.col("t1") + 1e-9)))
    if s.height == 0:
        return s.select("t", "window", "x", "y", "z").with_columns(
            *(pl.lit(0.0).alias(c) for c in ("x_pred", "y_pred", "z_pred", "x_cv", "y_cv", "z_cv")))
    first = pl.col("t").first().over("window")
    s = s.with_columns(tau=pl.col("t") - first,
                       **{f"{c}0": pl.col(c).first().over("window") for c in ("x", "y", "z", "vx", "vy", "vz")})
    lab = s["_l"].to_numpy()
    v, vz, om = protos[lab, 0], protos[lab, 1], protos[lab, 2]
    tau = s["tau"].to_numpy()
    x0, y0, z0 = (s[f"{c}0"].to_numpy() for c in ("x", "y", "z"))
    vx0, vy0, vz0 = (s[f"{c}0"].to_numpy() for c in ("vx", "vy", "vz"))
    psi0 = np.arctan2(vy0, vx0)
    dx, dy = _arc(v, om, psi0, tau)
    return s.select("t", "window", "x", "y", "z").with_columns(
        x_pred=x0 + dx, y_pred=y0 + dy, z_pred=z0 + vz * tau,
        x_cv=x0 + vx0 * tau, y_cv=y0 + vy0 * tau, z_cv=z0 + vz0 * tau)


def _arc(v: np.ndarray, om: np.ndarray, psi0: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Displacement after τ at speed v and turn rate ω from course ψ0 (series expansion near ω = 0)."""
    small = np.abs(om * tau) < 1e-6
    safe = np.where(small, 1.0, om)
    psi = psi0 + om * tau
    dx = np.where(small, v * tau * np.cos(psi0 + 0.5 * om * tau), v / safe * (np.sin(psi) - np.sin(psi0)))
    dy = np.where(small, v * tau * np.sin(psi0 + 0.5 * om * tau), -v / safe * (np.cos(psi) - np.cos(psi0)))
    return dx, dy


DTW_BAND_S = 10.0     # the warping window of the path scores: ±10 s (five 2 s windows) of the same timestamps


@numba.njit(cache=True)
def _dtw(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """DTW over the cells (i, j) with lo[i-1] <= j <= hi[i-1] (1-based; lo and hi non-decreasing): a row costs its
    band, not m. Row i writes cur over [lo_i - 1, hi_{i+1}]: infinity outside its band, so the next row reads no
    stale cell."""
    n, m = a.shape[0], b.shape[0]
    prev = np.full(m + 1, np.inf)
    prev[0] = 0.0
    cur = np.full(m + 1, np.inf)
    for i in range(1, n + 1):
        l, h = lo[i - 1], hi[i - 1]
        h_next = hi[i] if i < n else h
        cur[l - 1] = np.inf
        for j in range(l, h + 1):
            d = 0.0
            for k in range(a.shape[1]):
                e = a[i - 1, k] - b[j - 1, k]
                d += e * e
            best = prev[j - 1]
            if prev[j] < best:
                best = prev[j]
            if cur[j - 1] < best:
                best = cur[j - 1]
            cur[j] = np.sqrt(d) + best
        for j in range(h + 1, min(h_next, m) + 1):
            cur[j] = np.inf
        prev, cur = cur, prev
    return prev[m]


def dtw_distance(a: np.ndarray, b: np.ndarray, t: np.ndarray | None = None, band_s: float = math.inf) -> float:
    """Dynamic-time-warping distance (sum of Euclidean distances along the best monotone alignment) between
    two paths (n, d) and (m, d), divided by max(n, m): metres per sample. With ``t`` (the timestamps both paths
    share, n = m) and a finite ``band_s``, sample i may only be aligned with samples within ±band_s of t[i] (a
    Sakoe–Chiba band in time): O(n × band) instead of O(n m)."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    n, m = len(a), len(b)
    if n == 0 or m == 0:
        return float("nan")
    if t is None or not math.isfinite(band_s):
        lo, hi = np.ones(n, np.int64), np.full(n, m, np.int64)
    else:
        t = np.asarray(t, dtype=np.float64)
        if len(t) != n or n != m:
            raise ValueError(f"dtw_distance: a band in time needs two paths on the same {len(t)} timestamps, got "
                             f"{n} and {m} samples")
        lo = np.searchsorted(t, t - band_s, side="left").astype(np.int64) + 1
        hi = np.searchsorted(t, t + band_s, side="right").astype(np.int64)
    return float(_dtw(a, b, lo, hi)) / max(n, m)


def path_scores(path: pl.DataFrame) -> dict:
    """RMSE and DTW (warping within ±DTW_BAND_S) of the predicted and of the constant-velocity path against the
    flown one [m]."""
    if path.height == 0:
        return {"n_samples": 0, "rmse": None, "dtw": None, "rmse_cv": None, "dtw_cv": None}
    true = path.select("x", "y", "z").to_numpy()
    t = path["t"].to_numpy()
    out = {"n_samples": path.height}
    for tag, cols in (("", ("x_pred", "y_pred", "z_pred")), ("_cv", ("x_cv", "y_cv", "z_cv"))):
        pred = path.select(cols).to_numpy()
        out[f"rmse{tag}"] = float(np.sqrt(np.mean(np.sum((pred - true) ** 2, axis=1))))
        out[f"dtw{tag}"] = dtw_distance(pred, true, t, DTW_BAND_S)
    return out
