"""Deterministic reductions over sorted groups (numpy ``reduceat``): the same bytes on every run and every number
of threads, unlike a parallel hash aggregation."""
from __future__ import annotations

import numpy as np
import polars as pl
from numba import njit

__all__ = ["group_reduce", "same_group", "np_sum"]


@njit(cache=True)
def _block_sum(a, lo, n):
    """numpy's pairwise_sum on a block of n <= 128: sequential below 8, else 8 running sums, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r = np.empty(8)
    for t in range(8):
        r[t] = a[lo + t]
    i = 8
    while i < n - n % 8:
        for t in range(8):
            r[t] += a[lo + i + t]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def _pairwise_sum(a):
    """numpy's recursive halving above 128 elements (n/2 rounded down to a multiple of 8, then the rest), written
    with an explicit stack (a recursive numba function does not survive its on-disk cache)."""
    n = a.shape[0]
    if n <= 128:
        return _block_sum(a, 0, n)
    lo_s = np.empty(128, np.int64)        # frames: (lo, n, combine?) — depth <= 2 log2(n)
    n_s = np.empty(128, np.int64)
    c_s = np.empty(128, np.bool_)
    vals = np.empty(128)
    top, nv = 0, 0
    lo_s[0], n_s[0], c_s[0] = 0, n, False
    top = 1
    while top:
        top -= 1
        lo, m, comb = lo_s[top], n_s[top], c_s[top]
        if comb:
            nv -= 1
            vals[nv - 1] = vals[nv - 1] + vals[nv]
        elif m <= 128:
            vals[nv] = _block_sum(a, lo, m)
            nv += 1
        else:
            m2 = m // 2
            m2 -= m2 % 8
            lo_s[top], n_s[top], c_s[top] = lo, m, True
            lo_s[top + 1], n_s[top + 1], c_s[top + 1] = lo + m2, m - m2, False
            lo_s[top + 2], n_s[top + 2], c_s[top + 2] = lo, m2, False
            top += 3
    return vals[0]


@njit(cache=True)
def np_sum(a):
    """Σ of a contiguous float64 vector in exactly numpy's order (``np.add.reduce``, also a C-contiguous array's
    ``sum(axis=-1)``: the identity 0 plus a pairwise sum — 8 running sums per block of up to 128 elements, halves
    above), so that a kernel reproduces a numpy sum bit for bit (a test checks it against numpy)."""
    return 0.0 + _pairwise_sum(a)


def same_group(*keys: np.ndarray) -> np.ndarray:
    """``out[i]`` is True when row i belongs to the same group as row i-1 (rows sorted by keys)."""
    n = len(keys[0])
    out = np.zeros(n, dtype=bool)
    if n > 1:
        same = np.ones(n - 1, dtype=bool)
        for k in keys:
            same &= k[1:] == k[:-1]
        out[1:] = same
    return out


def group_reduce(df: pl.DataFrame, keys: list[str], aggs: dict[str, tuple[str, str]]) -> pl.DataFrame:
    """Deterministic group-by: a stable sort by ``keys``, then numpy ``reduceat`` over contiguous groups.

    ``aggs``: output name -> (column, op), op in sum | mean | min | max | std (population) | count.
    Polars' parallel hash aggregation may add floats in a different order from run to run; this does
    not, so outputs are byte-identical. NaN values propagate (filter them before)."""
    keys = list(keys)
    d = df.sort(keys, maintain_order=True)
    if d.height == 0:
        return d.select(keys).with_columns([pl.lit(None, dtype=pl.Float64).alias(n) for n in aggs]).head(0)
    starts = np.flatnonzero(~same_group(*[d[k].to_numpy() for k in keys]))
    counts = np.diff(np.r_[starts, d.height])
    out = {k: d[k].gather(starts) for k in keys}
    for name, (col, op) in aggs.items():
        if op == "count":
            out[name] = pl.Series(name, counts, dtype=pl.Int64)
            continue
        v = d[col].cast(pl.Float64).to_numpy()
        if op in ("sum", "mean", "std"):
            r = np.add.reduceat(v, starts)
            if op != "sum":
                r = r / counts
            if op == "std":
                dev = (v - np.repeat(r, counts)) ** 2
                r = np.sqrt(np.add.reduceat(dev, starts) / counts)
        elif op == "min":
            r = np.minimum.reduceat(v, starts)
        elif op == "max":
            r = np.maximum.reduceat(v, starts)
        else:
            raise ValueError(f"group_reduce: unknown op {op!r}")
        out[name] = pl.Series(name, r, dtype=pl.Float64)
    return pl.DataFrame(out)
