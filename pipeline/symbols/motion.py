"""Motion-level symbols (DESIGN §5.2).

Motion word of a leg: the run-length-collapsed sequence of its windows' GNG motion letters, capped
at ``max_len`` runs, written as the letter ids joined by ``.`` (``"3.7.3"``).

Cap: when a leg has more than ``max_len`` runs, the ``max_len`` longest runs (ties: the earlier run)
are kept in their temporal order and consecutive equal letters are merged again, so the word keeps
the dominant primitives of the leg and drops short transients.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import polars as pl

__all__ = ["MOTION_SEP", "run_lengths", "motion_word", "motion_words", "parse_motion_word"]

MOTION_SEP = "."


def run_lengths(letters: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """Run values and run lengths of a letter sequence."""
    a = np.asarray(letters, dtype=np.int64)
    if a.size == 0:
        return a, a
    start = np.r_[True, a[1:] != a[:-1]]
    idx = np.flatnonzero(start)
    return a[idx], np.diff(np.r_[idx, a.size])


def motion_word(letters: Sequence[int], max_len: int) -> str:
    """Motion word of one leg (reference implementation of :func:`motion_words`)."""
    if max_len < 1:
        raise ValueError(f"max_len: got {max_len}, expected >= 1")
    vals, lens = run_lengths(letters)
    if vals.size == 0:
        raise ValueError("motion word: expected at least one window letter, got none")
    if vals.size > max_len:
        order = np.lexsort((np.arange(vals.size), -lens))[:max_len]
        vals = vals[np.sort(order)]
        vals, _ = run_lengths(vals)
    return MOTION_SEP.join(str(int(v)) for v in vals)


def parse_motion_word(word: str) -> list[int]:
    try:
        return [int(p) for p in word.split(MOTION_SEP)]
    except ValueError:
        raise ValueError(f"motion word {word!r}: expected letter ids joined by {MOTION_SEP!r}") from None


def motion_words(segments: pl.DataFrame, max_len: int, key: Sequence[str] = ("mission_or_flight_id", "uav_id", "leg")
                 ) -> pl.DataFrame:
    """Motion word of every leg of a segments table with ``letter`` filled, vectorised.

    Returns the ``key`` columns, ``n_windows``, ``n_runs`` (before the cap) and ``motion_word``.
    """
    if max_len < 1:
        raise ValueError(f"max_len: got {max_len}, expected >= 1")
    key = list(key)
    s = segments.select(*key, "window", "letter").sort(*key, "window")
    s = s.with_columns(run=(pl.col("letter") != pl.col("letter").shift(1)).over(key).fill_null(True)
                       .cast(pl.Int64).cum_sum().over(key))
    runs = s.group_by(*key, "run", maintain_order=True).agg(pl.col("letter").first(), n=pl.len())
    runs = runs.with_columns(
        n_runs=pl.len().over(key),
        n_windows=pl.col("n").sum().over(key),
        rank=pl.struct(neg=-pl.col("n").cast(pl.Int64), run=pl.col("run")).rank("ordinal").over(key),
    )
    kept = runs.filter(pl.col("rank") <= max_len).sort(*key, "run")
    kept = kept.with_columns(keep=(pl.col("letter") != pl.col("letter").shift(1)).over(key).fill_null(True))
    return (kept.group_by(key, maintain_order=True)
            .agg(pl.col("n_windows").first().cast(pl.Int64), pl.col("n_runs").first().cast(pl.Int64),
                 motion_word=pl.col("letter").filter(pl.col("keep")).cast(pl.Utf8).str.join(MOTION_SEP))
            .sort(key))
