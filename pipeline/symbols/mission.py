"""Mission-level symbols (DESIGN §5.2).

- mission word of a UAV: the *set* of spatial letters of its targets, written as the sorted letter
  labels joined by ``+`` (``"0a+0b+1a"``);
- mission phrase of a mission: the sorted *multiset* of its UAVs' words joined by ``|``
  (``"0a+1a|0c|0c+1d"``);
- mission context: ``(N bucket, Q_used)`` written ``"N20/Q3"``, with the N bucket of
  :func:`pipeline.scenarios.n_bucket`.

Letter labels sort lexicographically in letter-id order (ring digit, then sector letter), so the
string forms are canonical.
"""
from __future__ import annotations

from collections.abc import Iterable

import polars as pl

from pipeline.scenarios import n_bucket

__all__ = ["WORD_SEP", "PHRASE_SEP", "mission_word", "mission_phrase", "context_key", "nbucket_key",
           "mission_words", "mission_phrases"]

WORD_SEP = "+"
PHRASE_SEP = "|"


def mission_word(labels: Iterable[str]) -> str:
    """Canonical mission word of a set of letter labels (duplicates are dropped)."""
    out = sorted(set(labels))
    if not out:
        raise ValueError("mission word: a UAV that flies has at least one target letter, got none")
    return WORD_SEP.join(out)


def mission_phrase(words: Iterable[str]) -> str:
    """Canonical mission phrase of a multiset of mission words (duplicates are kept)."""
    out = sorted(words)
    if not out:
        raise ValueError("mission phrase: expected at least one mission word, got none")
    return PHRASE_SEP.join(out)


def nbucket_key(n_targets: int) -> str:
    return f"N{n_bucket(int(n_targets))}"


def context_key(n_targets: int, q_used: int) -> str:
    """Context word of a mission with ``n_targets`` targets flown by ``q_used`` UAVs."""
    return f"{nbucket_key(n_targets)}/Q{int(q_used)}"


def mission_words(stops: pl.DataFrame) -> pl.DataFrame:
    """Mission word of every tour.

    ``stops``: one row per visited target with columns mission_id, uav_id, seq, label (its letter
    label). Returns mission_id, uav_id, n_stops, mission_word, sorted by (mission_id, uav_id).
    """
    return (stops.group_by("mission_id", "uav_id")
            .agg(pl.len().cast(pl.Int64).alias("n_stops"),
                 pl.col("label").unique().sort().str.join(WORD_SEP).alias("mission_word"))
            .sort("mission_id", "uav_id"))


def mission_phrases(words: pl.DataFrame, n_targets: pl.DataFrame) -> pl.DataFrame:
    """Phrase and context of every mission.

    ``words``: output of :func:`mission_words`; ``n_targets``: mission_id, n_targets. Returns
    mission_id, n_targets, q_used, nbucket, q_used_word, context, phrase sorted by mission_id.
    """
    per = (words.group_by("mission_id")
           .agg(pl.len().cast(pl.Int64).alias("q_used"),
                pl.col("mission_word").sort().str.join(PHRASE_SEP).alias("phrase"))
           .join(n_targets.select("mission_id", pl.col("n_targets").cast(pl.Int64)), on="mission_id", how="left")
           .sort("mission_id"))
    buckets = n_bucket(per["n_targets"].to_numpy())
    return per.with_columns(
        nbucket=pl.Series(["N" + str(int(b)) for b in buckets], dtype=pl.Utf8),
    ).with_columns(
        q_used_word=pl.col("q_used").cast(pl.Utf8),
        context=pl.col("nbucket") + pl.lit("/Q") + pl.col("q_used").cast(pl.Utf8),
    ).select("mission_id", "n_targets", "q_used", "nbucket", "q_used_word", "context", "phrase")
