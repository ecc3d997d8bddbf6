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
                                "cov_reg": 0.001},
          "features": {"window_s": 2.0, "real_window_s": 2.0, "d_clip_obs": None, "d_clip_uav": None, "v_eps": 0.5,
                       "real_v_eps": 0.1, "planner": "expert", "split": "train", "chunk_rows": 1000000}}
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
        assert e["n_windows"] == 29 and e["prior_error"] < 0.6 and e["n_truth"] == 0
        assert e["truth_corrected_error"] is None and e["truth_observed_error"] is None   # no truth: not scored
    head = details["headline"]
    assert head["n_experiments_truth"] == 0 and head["corrected_better_share"] is None
    assert head["truth_corrected_error"] is None and head["prior_error"] is not None


def test_truth_scores_the_corrected_belief_only_where_a_log_has_one(workdir):
    """Experiment a has a ground truth (a pilot_truth table, as pilot_sim writes): its windows get a truth
    letter — the GNG letter of the noise-free samples, windowed like the observed ones — and every letter is
    scored against it; experiment b has none: only the prior and the forecast are scored."""
    rng = np.random.default_rng(1)
    ids = ["a/uav1.csv", "b/uav1.csv"]
    samples = pl.concat([_samples(f) for f in ids])
    # observed velocity = truth + noise; truth alternates slow / fast every 2 windows (4 s)
    t = samples["t"].to_numpy()
    fast = (np.floor(t / 4.0) % 2).astype(bool)
    v_true = np.where(fast, 0.5, 0.05)
    samples = samples.with_columns(vx=pl.Series(v_true + rng.normal(0, 0.08, len(t))), vy=pl.lit(0.0))
    from pipeline.symbols.features import FeatureConfig, flight_features
    seg = flight_features(samples, FeatureConfig(), _flights(ids))
    cfg = GNGConfig(max_nodes_real=2, refine=5, utility_moves=0)
    model, _ = fit_letters(seg, ("v", "v_z", "psi_dot"), cfg.estimator("real"))
    save_gng(model, "models/gng/real.npz", feature_names=("v", "v_z", "psi_dot"))
    write_table(add_letters(seg, ("v", "v_z", "psi_dot"), model), "data/symbols/segments_real.parquet", "segments")
    write_table(_flights(ids), "data/flights/flights.parquet", "flights")
    write_parts(samples, Path("data/flights/samples"))
    a = samples.filter(pl.col("flight_id") == ids[0])
    truth = pl.DataFrame({"experiment_id": "a", "uav_id": np.ones(a.height, np.int32), "t": a["t"],
                          "x": a["x"], "y": a["y"], "z": a["z"], "vx": v_true[: a.height], "vy": 0.0, "vz": 0.0})
    write_table(truth, "data/interim/pilot_truth.parquet", "pilot_truth")
    _run()
    table = read_table("data/eval/belief.parquet", "belief")
    ta = table.filter(pl.col("experiment_id") == "a")
    assert ta["truth"].null_count() == 0 and table.filter(pl.col("experiment_id") == "b")["truth"].null_count() == 20
    # the truth letter is the GNG letter of the noise-free window: slow windows and fast windows differ
    slow = model.predict(np.array([[0.05, 0.0, 0.0]]))[0]
    assert (ta.filter((pl.col("window") // 2) % 2 == 0)["truth"] == slow).all()
    assert (ta.filter((pl.col("window") // 2) % 2 == 1)["truth"] != slow).all()
    per = {e["experiment_id"]: e for e in json.loads((workdir / "reports/eval/belief.json").read_text())["experiments"]}
    assert per["a"]["n_truth"] == 19 and per["b"]["n_truth"] == 0
    sa = ta.filter(pl.col("prior") >= 0)
    assert per["a"]["truth_corrected_error"] == pytest.approx(float((sa["corrected"] != sa["truth"]).mean()))
    assert per["a"]["truth_observed_error"] == pytest.approx(float((sa["observed"] != sa["truth"]).mean()))
    assert per["b"]["truth_corrected_error"] is None and per["b"]["forecast_error"] is not None
