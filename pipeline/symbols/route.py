"""Route-level symbols (DESIGN §5.2).

Route word of a UAV: its letter labels in visiting order with consecutive repeats collapsed, joined
by ``-``, then ``:`` and the rotation sense about the depot: ``"0a-1a-1b:ccw"``.

Rotation sense: sign of the signed (shoelace) area of the closed polygon depot → targets in order →
depot, ``ccw`` if positive, ``cw`` if negative, ``col`` (collinear: one target, or an out-and-back
line) when ``|2A| <= eps · Σ r_i²`` with r_i the targets' distances to the depot (scale-free).
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import polars as pl

__all__ = ["LETTER_SEP", "SENSES", "collapse_repeats", "rotation_sense", "route_word", "route_words",
           "parse_route_word"]

LETTER_SEP = "-"
SENSES = ("ccw", "cw", "col")


def collapse_repeats(seq: Sequence) -> list:
    """``[a, a, b, a, a] -> [a, b, a]``."""
    return [s for i, s in enumerate(seq) if i == 0 or s != seq[i - 1]]


def rotation_sense(dx: np.ndarray, dy: np.ndarray, eps: float = 1e-3) -> str:
    """Sense of a tour whose targets are at ``(dx, dy)`` relative to the depot, in visiting order."""
    dx, dy = np.asarray(dx, dtype=np.float64), np.asarray(dy, dtype=np.float64)
    area2 = float(np.sum(dx[:-1] * dy[1:] - dx[1:] * dy[:-1])) if len(dx) > 1 else 0.0
    scale = float(np.sum(dx ** 2 + dy ** 2))
    if abs(area2) <= eps * scale or scale == 0.0:
        return "col"
    return "ccw" if area2 > 0 else "cw"


def route_word(labels: Sequence[str], sense: str) -> str:
    if sense not in SENSES:
        raise ValueError(f"route word: rotation sense {sense!r}, expected one of {SENSES}")
    if not labels:
        raise ValueError("route word: expected at least one letter, got none")
    return LETTER_SEP.join(collapse_repeats(list(labels))) + ":" + sense


def parse_route_word(word: str) -> tuple[list[str], str]:
    """``"0a-1a:ccw" -> (["0a", "1a"], "ccw")``."""
    body, _, sense = word.rpartition(":")
    if not body or sense not in SENSES:
        raise ValueError(f"route word {word!r}: expected 'letters:sense' with sense in {SENSES}")
    return body.split(LETTER_SEP), sense


def route_words(stops: pl.DataFrame, eps: float = 1e-3) -> pl.DataFrame:
    """Route word of every tour, vectorised over the whole table.

    ``stops``: one row per visited target with mission_id, uav_id, seq, label, dx, dy (target minus
    depot). Returns mission_id, uav_id, route_word, sense, signed_area2, sorted by (mission_id, uav_id).
    """
    key = ["mission_id", "uav_id"]
    s = stops.sort(*key, "seq")
    s = s.with_columns(
        cross=(pl.col("dx") * pl.col("dy").shift(-1) - pl.col("dx").shift(-1) * pl.col("dy")).over(key),
        keep=(pl.col("label") != pl.col("label").shift(1)).over(key).fill_null(True),
    )
    agg = s.group_by(key, maintain_order=True).agg(
        signed_area2=pl.col("cross").fill_null(0.0).sum(),
        scale=(pl.col("dx") ** 2 + pl.col("dy") ** 2).sum(),
        letters=pl.col("label").filter(pl.col("keep")).str.join(LETTER_SEP),
    )
    sense = (pl.when((pl.col("signed_area2").abs() <= eps * pl.col("scale")) | (pl.col("scale") == 0))
             .then(pl.lit("col")).when(pl.col("signed_area2") > 0).then(pl.lit("ccw")).otherwise(pl.lit("cw")))
    return (agg.with_columns(sense=sense)
            .with_columns(route_word=pl.col("letters") + pl.lit(":") + pl.col("sense"))
            .select(*key, "route_word", "sense", "signed_area2"))
