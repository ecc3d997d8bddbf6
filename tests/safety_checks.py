"""The safety guarantee checked on a run's outputs (the default run's in tests/expert/test_default_run_safety.py,
the smoke run's in tests/e2e): no kept demonstration keeps a pair below d_min or enters an obstacle inflated by
d_min_obs, a rejected one is no demonstration, and the proposed planner's closed-loop flights violate neither."""
from __future__ import annotations

from pathlib import Path

import polars as pl


def check_run(repo: Path, min_flights: int = 1) -> dict:
    """Assert the guarantee on the outputs under ``repo``; returns the counts (for the test's print)."""
    missions = pl.read_parquet(repo / "data/scenarios/missions.parquet").select("mission_id", "split", "d_min",
                                                                               "d_min_obs")
    costs = pl.read_parquet(repo / "data/demos/costs").join(missions, on="mission_id")
    kept = costs.filter(pl.col("safety") != "rejected")
    close = kept.filter(pl.col("min_sep") < pl.col("d_min"))
    assert close.height == 0, f"kept demonstrations below d_min: {close.select('mission_id', 'min_sep').rows()}"
    enter = kept.filter(pl.col("min_obs_clear") < pl.col("d_min_obs"))
    assert enter.height == 0, f"kept demonstrations entering an inflated obstacle: {enter['mission_id'].to_list()}"
    assert (kept["n_flagged"] == 0).all()
    rejected = costs.filter(pl.col("safety") == "rejected")
    plans = pl.read_parquet(repo / "data/demos/plans")
    bad_train = rejected.filter(pl.col("split") == "train")["mission_id"].to_list()
    assert plans.filter(pl.col("mission_id").is_in(bad_train)).height == 0, "a rejected plan is a demonstration"
    repaired = costs.filter(pl.col("safety") == "repaired")
    assert (repaired["repair"] != "").all() and repaired["j_before"].null_count() == 0
    flights = pl.read_parquet(repo / "data/eval/sim_flights.parquet").filter(pl.col("planner") == "proposed")
    out = {"demonstrations": costs.height, "repaired": repaired.height, "rejected": rejected.height}
    for (filt,), g in flights.group_by("filter", maintain_order=True):
        assert g.height >= min_flights, f"proposed/{filt}: {g.height} closed-loop flights < {min_flights}"
        assert not g["sep_violated"].any(), f"proposed/{filt}: separation violated in {g.filter('sep_violated')}"
        assert not g["obs_entered"].any(), f"proposed/{filt}: obstacle entered in {g.filter('obs_entered')}"
        out[f"proposed/{filt}"] = g.height
    return out
