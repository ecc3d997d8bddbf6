"""Stage `belief_correction` on real Parquet files in a scratch directory: no lettered flights gives valid
empty outputs; lettered flights of two experiments give one scored row per window after the first."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import polars as pl
import pytest
import yaml

from pipeline.io import read_table, write_table
from pipeline.symbols.features import empty_segments
from pipeline.symbols.gng import GNGConfig, add_letters, fit_letters, save_gng
from tests.flightlogs.tables import write_parts

PARAMS = {"belief_correction": {"alpha": 0.5, "protocol": "loeo", "online_update": False, "cov_shrink": 5.0,
                                "cov_reg": 0.001}}
FIGS = ("fig19_velocity_transitions", "fig20_belief_errors", "fig21_belief_trajectory", "fig22_belief_labels")


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(PARAMS))
    monkeypatch.setattr("pipeline.stages.common.PARAMS_FILE", str(tmp_path / "params.yaml"))
    return tmp_path


def _flights(ids):
    n = len(ids)
    return pl.DataFrame({"flight_id": ids, "experiment_id": [i.split("/")[0] for i in ids], "uav_id": [1] * n,
                         "file": ids, "sha256": ["0"] * n, "format": ["airdata"] * n, "n_samples": [100] * n,
                         "duration_s": [10.0] * n, "t0_utc": [f"2025-01-0{k + 1}T00:00:00Z" for k in range(n)],
                         "origin_lat": [None] * n, "origin_lon": [None] * n, "origin_alt": [None] * n,
                         "status": ["ok"] * n, "reason": [None] * n, "synthetic": [True] * n})


def _samples(fid, n=400):
    t = np.arange(n) * 0.1
    return pl.DataFrame({"flight_id": [fid] * n, "t": t, "x": 0.5 * t, "y": np.sin(t), "z": np.full(n, 3.0),
                         "vx": np.full(n, 0.5), "vy": np.cos(t), "vz": np.zeros(n), "yaw": np.zeros(n),
                         "lat": np.zeros(n), "lon": np.zeros(n), "alt": np.zeros(n), "valid": np.ones(n, bool)})


def _run():
    from pipeline.stages import belief_correction

    belief_correction.main()


def test_no_lettered_flights_gives_valid_empty_outputs(workdir):
    write_table(empty_segments(), "data/symbols/segments_real.parquet", "segments")
    write_table(_flights([]), "data/flights/flights.parquet", "flights")
    save_gng(GNGConfig().estimator("real"), "models/gng/real.npz", feature_names=("v", "v_z", "psi_dot"))
    _run()
    assert read_table("data/eval/belief.parquet", "belief").height == 0
    assert json.loads((workdir / "reports/eval/belief.json").read_text())["headline"]["n_experiments"] == 0
    for f in FIGS:
        assert (workdir / f"reports/figures/{f}.png").read_bytes()[:4] == b"\x89PNG"


def test_two_experiments_are_scored_each_with_the_others_statistics(workdir):
    rng = np.random.default_rng(0)
    ids = ["a/uav1.csv", "b/uav1.csv"]
    rows = []
    for fid in ids:
        for w in range(30):
            slow = w % 4 < 2
            rows.append({"source": "real", "mission_or_flight_id": fid, "uav_id": 1, "leg": 0, "window": w,
                         "t0": 2.0 * w, "t1": 2.0 * w + 1.9, "v": (0.05 if slow else 0.5) + rng.normal(0, 0.02),
                         "psi_dot": rng.normal(0, 0.05), "kappa": None, "rho": None, "d_obs_min": None,
                         "d_uav_min": None, "v_z": rng.normal(0, 0.02), "letter": None})
    seg = pl.DataFrame(rows).cast({"uav_id": pl.Int32, "leg": pl.Int32, "window": pl.Int32, "letter": pl.Int32,
                                   "kappa": pl.Float64, "rho": pl.Float64, "d_obs_min": pl.Float64,
                                   "d_uav_min": pl.Float64})
    cfg = GNGConfig(max_nodes_real=2, refine=5, utility_moves=0)
    model, _ = fit_letters(seg, ("v", "v_z", "psi_dot"), cfg.estimator("real"))
    lettered = add_letters(seg, ("v", "v_z", "psi_dot"), model)
    save_gng(model, "models/gng/real.npz", feature_names=("v", "v_z", "psi_dot"))
    write_table(lettered, "data/symbols/segments_real.parquet", "segments")
    write_table(_flights(ids), "data/flights/flights.parquet", "flights")
    write_parts(pl.concat([_samples(f) for f in ids]), Path("data/flights/samples"))
    _run()
    table = read_table("data/eval/belief.parquet", "belief")
    assert table.height == 60 and (table.filter(pl.col("window") == 0)["prior"] == -1).all()
    details = json.loads((workdir / "reports/eval/belief.json").read_text())
    assert details["order"] == ["a", "b"] and details["protocol"] == "loeo"
    per = {e["experiment_id"]: e for e in details["experiments"]}
    assert per["a"]["n_train_windows"] == per["b"]["n_train_windows"] == 30     # the other experiment only
    # the slow/fast alternation (2 + 2 windows) is learnable: the prior is right half the time, corrected always
    for e in per.values():
        assert e["n_windows"] == 29 and e["corrected_error"] == 0.0 and e["prior_error"] < 0.6
    assert set(details["headline"]) >= {"prior_error", "forecast_error", "corrected_error", "improved_share"}
