"""Resampling kernels of the canonicaliser (numba): which grid points raw samples cover, and linear
interpolation of many columns with one shared index walk. Both equal their numpy definitions bit for bit
(tested): ``valid_grid`` the searchsorted rule below, ``interp_rows`` ``np.interp`` row by row."""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["valid_grid", "interp_rows", "plausible_rows"]

_EPS = 1e-6


@numba.njit(cache=True, nogil=True)
def valid_grid(tg: np.ndarray, tv: np.ndarray, gap_s: float) -> np.ndarray:
    """Grid points covered by raw stamps ``tv`` (sorted, distinct): exactly on one (within 1e-6 s) or between
    two closer than ``gap_s``. With ``i = searchsorted(tv, tg - 1e-6, "left")``: exact = i < n and
    |tv[i] - tg| <= 1e-6; inside = 0 < i < n and tv[i] - tv[i-1] <= gap_s."""
    n, m = tv.shape[0], tg.shape[0]
    out = np.zeros(m, np.bool_)
    i = 0
    for k in range(m):
        q = tg[k] - _EPS
        while i < n and tv[i] < q:  # tg ascending: the insertion point only moves right
            i += 1
        if i < n:
            if abs(tv[i] - tg[k]) <= _EPS:
                out[k] = True
            elif i > 0 and tv[i] - tv[i - 1] <= gap_s:
                out[k] = True
    return out


@numba.njit(cache=True, nogil=True, parallel=True)
def interp_rows(tg: np.ndarray, tv: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """``np.interp(tg, tv, fp[r])`` for every row r of ``fp`` (k, n): the bracketing index is found once per
    grid point, then numpy's arithmetic (its slope formula, the exact-hit and NaN rules) row by row, rows in
    parallel (every element is computed alone, so the result does not depend on the threads)."""
    n, m, k = tv.shape[0], tg.shape[0], fp.shape[0]
    jj = np.empty(m, np.int64)
    case = np.empty(m, np.int8)   # 0 between tv[j] and tv[j+1], 1 before tv[0], 2 at/after tv[-1], 3 on tv[j]
    j = 0
    for g in range(m):
        x = tg[g]
        while j < n - 1 and tv[j + 1] <= x:  # j: last index with tv[j] <= x
            j += 1
        jj[g] = j
        if x < tv[0]:
            case[g] = 1
        elif x >= tv[n - 1]:
            case[g] = 2
        elif x == tv[j]:
            case[g] = 3
        else:
            case[g] = 0
    out = np.empty((k, m))
    for r in numba.prange(k):
        f = fp[r]
        o = out[r]
        for g in range(m):
            c = case[g]
            j = jj[g]
            if c == 1:
                o[g] = f[0]
            elif c == 2:
                o[g] = f[n - 1]
            elif c == 3:
                o[g] = f[j]
            else:
                x = tg[g]
                slope = (f[j + 1] - f[j]) / (tv[j + 1] - tv[j])
                v = slope * (x - tv[j]) + f[j]
                if np.isnan(v):
                    v = slope * (x - tv[j + 1]) + f[j + 1]
                    if np.isnan(v) and f[j] == f[j + 1]:
                        v = f[j]
                o[g] = v
    return out


@numba.njit(cache=True, nogil=True)
def plausible_rows(t, x, y, z, ok, prev, max_speed):
    """Which rows to keep, in order: a row is kept when ``ok`` and its position is finite and within
    ``max_speed * dt`` (3-D) of the last kept row -- ``prev`` = (t, x, y, z) of the last kept row before these,
    NaN when there is none. A glitch is dropped and the track goes on from the last good row."""
    n = t.shape[0]
    keep = np.zeros(n, np.bool_)
    lt, lx, ly, lz = prev[0], prev[1], prev[2], prev[3]
    has = not np.isnan(lt)
    for i in range(n):
        if not ok[i] or not (np.isfinite(x[i]) and np.isfinite(y[i]) and np.isfinite(z[i])):
            continue
        if has:
            dx, dy, dz = x[i] - lx, y[i] - ly, z[i] - lz
            reach = max_speed * (t[i] - lt)
            if dx * dx + dy * dy + dz * dz > reach * reach:
                continue
        keep[i] = True
        lt, lx, ly, lz = t[i], x[i], y[i], z[i]
        has = True
    return keep


def compile_kernels() -> None:
    """Compile (or load from numba's cache) the three kernels for the argument types the canonicaliser passes
    (C-contiguous float64 arrays, a bool mask): :mod:`pipeline.stages.warm` runs this in the background, so the
    first log off the resampling grid does not pay the compilation."""
    t = np.array([0.0, 1.0])
    valid_grid(t, t, 1.0)
    interp_rows(t, t, np.zeros((1, 2)))
    plausible_rows(t, t, t, t, np.ones(2, np.bool_), np.full(4, np.nan), 1.0)
