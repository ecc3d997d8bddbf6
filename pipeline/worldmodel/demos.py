"""Demonstration tables -> symbol tables (one row per tour, per mission, per leg, per window pair).

Input types (what :meth:`pipeline.worldmodel.WorldModel.fit` takes):

- :class:`Demonstrations`: polars DataFrames ``missions``, ``targets`` (scenario tables) and ``plans``
  (expert stage), schemas of DESIGN §4. Only missions of ``config.split`` planned by
  ``config.planner`` are used.
- ``letters``: the ``segments`` table with ``letter`` filled (``source = "sim"``), or None.
"""
from __future__ import annotations

import itertools
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import polars as pl

from pipeline.batches import GroupSpill
from pipeline.reduce import group_reduce
from pipeline.symbols.mission import mission_phrases, mission_words
from pipeline.symbols.motion import motion_words
from pipeline.symbols.route import route_words
from pipeline.symbols.spatial import letter_label

__all__ = ["Demonstrations", "SymbolTables", "symbolise", "LETTER_FEATURES", "LETTER_COLUMNS"]

# per-window features kept with every letter occurrence: the letter prototypes (mean features) of the
# motion level, in physical units (DESIGN §5.4: a letter's speed and repulsive ratio define its primitive)
LETTER_FEATURES = ("v", "psi_dot", "abs_psi_dot", "kappa", "rho", "d_obs_min", "d_uav_min")
# the segments columns symbolise reads
LETTER_COLUMNS = ("source", "mission_or_flight_id", "uav_id", "leg", "window", "t0", "t1", "v", "psi_dot", "kappa",
                  "rho", "d_obs_min", "d_uav_min", "letter")


@dataclass(frozen=True, eq=False)
class Demonstrations:
    missions: pl.DataFrame
    targets: pl.DataFrame
    plans: pl.DataFrame


@dataclass(frozen=True, eq=False)
class SymbolTables:
    tours: pl.DataFrame      # mission_id, uav_id, mission_word, route_word, cost columns
    missions: pl.DataFrame   # mission_id, n_targets, q_used, nbucket, q_used_word, context, phrase, cost columns
    legs: pl.DataFrame       # mission_id, uav_id, leg, route_word, motion_word, cost columns
    bigrams: pl.DataFrame    # prev, next (motion letters), count: how often next follows prev in a UAV's windows
    letters: pl.DataFrame    # letter, count: how many windows carry each letter
    letter_stats: pl.DataFrame   # letter, stat (one of LETTER_FEATURES), n, mean, std over the letter's windows


def _wrap(e: pl.Expr) -> pl.Expr:
    return pl.arctan2(e.sin(), e.cos())


def _stops(demos: Demonstrations, config) -> pl.DataFrame:
    ms = demos.missions.filter(pl.col("split") == config.split).select(
        "mission_id", "depot_x", "depot_y", "n_targets")
    plans = demos.plans.filter(pl.col("planner") == config.planner).join(ms, on="mission_id", how="inner")
    st = plans.join(demos.targets.select("mission_id", "target_id", "x", "y"), on=["mission_id", "target_id"],
                    how="left")
    missing = st.filter(pl.col("x").is_null())
    if missing.height:
        r = missing.row(0, named=True)
        raise ValueError(f"plans: mission {r['mission_id']} target {r['target_id']} is not in the targets table")
    st = st.with_columns(dx=pl.col("x") - pl.col("depot_x"), dy=pl.col("y") - pl.col("depot_y")).sort(
        "mission_id", "uav_id", "seq")
    grid = config.grid()
    letters = grid.letters(st["dx"].to_numpy(), st["dy"].to_numpy())
    labels = [letter_label(int(i), grid.k_theta) for i in range(grid.n_letters)]
    return st.with_columns(letter=pl.Series(letters, dtype=pl.Int32),
                           label=pl.Series(np.asarray(labels, dtype=object)[letters].tolist(), dtype=pl.Utf8))


def _tour_costs(stops: pl.DataFrame) -> pl.DataFrame:
    """Length, turn and balance of every tour (depot implicit at both ends, horizontal plane)."""
    key = ["mission_id", "uav_id"]
    s = stops.with_columns(
        px=pl.col("dx").shift(1).over(key).fill_null(0.0), py=pl.col("dy").shift(1).over(key).fill_null(0.0),
        nx=pl.col("dx").shift(-1).over(key).fill_null(0.0), ny=pl.col("dy").shift(-1).over(key).fill_null(0.0))
    s = s.with_columns(
        leg_in=((pl.col("dx") - pl.col("px")) ** 2 + (pl.col("dy") - pl.col("py")) ** 2).sqrt(),
        last_out=pl.when(pl.col("seq") == pl.col("seq").max().over(key))
        .then((pl.col("dx") ** 2 + pl.col("dy") ** 2).sqrt()).otherwise(0.0),
        turn=_wrap(pl.arctan2(pl.col("ny") - pl.col("dy"), pl.col("nx") - pl.col("dx"))
                   - pl.arctan2(pl.col("dy") - pl.col("py"), pl.col("dx") - pl.col("px"))).abs())
    s = s.with_columns(step=pl.col("leg_in") + pl.col("last_out"))
    t = group_reduce(s, key, {"n_stops": ("seq", "count"), "length": ("step", "sum"), "turn": ("turn", "sum"),
                              "n_targets": ("n_targets", "max")}).with_columns(pl.col("n_stops").cast(pl.Float64))
    mean_len = group_reduce(t, ["mission_id"], {"mean_length": ("length", "mean")})
    return t.join(mean_len, on="mission_id", how="left").with_columns(
        dist_per_target=pl.col("length") / pl.col("n_stops"), turn_per_target=pl.col("turn") / pl.col("n_stops"),
        target_share=pl.col("n_stops") / pl.col("n_targets"),
        balance=pl.col("length") / pl.col("mean_length")).drop("n_targets", "mean_length")


def _legs(batches: Iterable[pl.DataFrame], tours: pl.DataFrame, config
          ) -> tuple[pl.DataFrame, pl.DataFrame, pl.DataFrame, pl.DataFrame]:
    """Legs, letter-bigram counts, letter counts and the letters' feature statistics, a batch of whole missions
    at a time: what is kept is per leg, per letter and per letter pair; the per-window features go to a
    :class:`~pipeline.batches.GroupSpill` on disk (bounded memory at any number of demonstrations)."""
    key = ["mission_id", "uav_id", "leg"]
    legs, pairs, counts = [], [], []
    spill = GroupSpill("letter", LETTER_FEATURES)
    for batch in batches:
        seg = batch.filter((pl.col("source") == "sim") & pl.col("letter").is_not_null()).with_columns(
            mission_id=pl.col("mission_or_flight_id").cast(pl.Int64, strict=False))
        seg = seg.join(tours.select("mission_id", "uav_id"), on=["mission_id", "uav_id"], how="semi")
        words = motion_words(seg, config.motion_max_len, key=key)
        stats = group_reduce(seg.with_columns(abs_psi_dot=pl.col("psi_dot").abs()), key, {
            "_t0": ("t0", "min"), "_t1": ("t1", "max"), "v": ("v", "mean"), "abs_psi_dot": ("abs_psi_dot", "mean"),
            "kappa": ("kappa", "mean"), "rho": ("rho", "mean"), "d_obs_min": ("d_obs_min", "min"),
            "d_uav_min": ("d_uav_min", "min")}).with_columns(duration=pl.col("_t1") - pl.col("_t0")).drop("_t0",
                                                                                                          "_t1")
        legs.append(words.join(stats, on=key, how="left"))
        # windows in (mission, UAV, leg, window) order: batches come in mission order, so each letter's values
        # reach the spill in the order of the whole sorted table (its statistics are then bit for bit those)
        s = seg.sort("mission_id", "uav_id", "leg", "window")
        s = s.with_columns(prev=pl.col("letter").shift(1).over("mission_id", "uav_id"))
        pairs.append(s.filter(pl.col("prev").is_not_null()).group_by("prev", "letter").agg(count=pl.len())
                     .rename({"letter": "next"}))
        counts.append(s.group_by("letter").agg(count=pl.len()))
        spill.add(s.with_columns(abs_psi_dot=pl.col("psi_dot").abs()))
    legs = (pl.concat(legs).join(tours.select("mission_id", "uav_id", "route_word"), on=["mission_id", "uav_id"],
                                 how="left").with_columns(pl.col("n_windows").cast(pl.Float64)).sort(key))
    bigrams = pl.concat(pairs).group_by("prev", "next").agg(pl.col("count").sum().cast(pl.Int64)).sort("prev", "next")
    letters = pl.concat(counts).group_by("letter").agg(pl.col("count").sum().cast(pl.Int64)).sort("letter")
    letter_stats = spill.reduce().rename({"key": "letter"}).with_columns(pl.col("letter").cast(pl.Int32))
    return legs, bigrams, letters, letter_stats


def symbolise(demos: Demonstrations, letters: pl.DataFrame | Iterable[pl.DataFrame] | None, config
              ) -> SymbolTables:
    """Every symbol occurrence of the demonstrations, with the per-occurrence cost statistics.

    ``letters``: the lettered segments table, or an iterable of its row batches each holding whole missions
    (:func:`pipeline.batches.key_batches` on ``mission_or_flight_id``: bounded memory), or None."""
    stops = _stops(demos, config)
    if stops.height == 0:
        raise ValueError(f"plans: no {config.planner!r} plan of a {config.split!r} mission; nothing to learn from")
    tours = (mission_words(stops).join(route_words(stops, config.rotation_eps), on=["mission_id", "uav_id"])
             .join(_tour_costs(stops), on=["mission_id", "uav_id"]).sort("mission_id", "uav_id"))
    n_t = demos.missions.select("mission_id", "n_targets")
    per = mission_phrases(tours.select("mission_id", "uav_id", "mission_word"), n_t)
    mcost = group_reduce(tours, ["mission_id"], {"total_length": ("length", "sum"), "max_length": ("length", "max")})
    per = per.join(mcost, on="mission_id").with_columns(
        dist_per_target=pl.col("total_length") / pl.col("n_targets")).sort("mission_id")
    del stops, mcost   # a row per stop (~120 bytes; 430 MB at 100k demonstrations), not needed by the legs
    batches = [letters] if isinstance(letters, pl.DataFrame) else letters
    if batches is not None:
        batches = (b for b in batches if b.height)
        first = next(batches, None)
        batches = None if first is None else itertools.chain([first], batches)
    if batches is None:
        empty = pl.DataFrame(schema={"prev": pl.Int32, "next": pl.Int32, "count": pl.Int64})
        legs = pl.DataFrame(schema={"mission_id": pl.Int64, "uav_id": pl.Int32, "leg": pl.Int32,
                                    "route_word": pl.Utf8, "motion_word": pl.Utf8})
        return SymbolTables(tours, per, legs, empty, pl.DataFrame(schema={"letter": pl.Int32, "count": pl.Int64}),
                            pl.DataFrame(schema={"letter": pl.Int32, "stat": pl.Utf8, "n": pl.Int64,
                                                 "mean": pl.Float64, "std": pl.Float64}))
    return SymbolTables(tours, per, *_legs(batches, tours, config))
