"""Deterministic reductions over sorted groups (numpy ``reduceat``): the same bytes on every run and every number
of threads, unlike a parallel hash aggregation."""
from __future__ import annotations

import numpy as np
import polars as pl

__all__ = ["group_reduce", "same_group"]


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
