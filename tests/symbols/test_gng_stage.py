"""Stage `gng` end to end on real Parquet files in a temporary working directory."""
from __future__ import annotations

import json

import numpy as np
import polars as pl
import pytest
import yaml

from pipeline.errors import SchemaError
from pipeline.io import read_table, write_table
from pipeline.symbols import load_gng
from pipeline.symbols.gng import fit_sample

GNG_PARAMS = {"gng": {"max_nodes": 12, "max_nodes_real": 5, "lam": 50, "eps_b": 0.05, "eps_n": 0.0006, "a_max": 50,
                      "alpha": 0.5, "d": 0.995, "passes": 3, "max_epochs": 100, "tol": 0.0, "anneal": 0.02,
                      "refine": 10, "utility_moves": 3, "random_state": 0, "max_fit_samples": 2000000}}


def segments(source: str, n: int, seed: int) -> pl.DataFrame:
    rng = np.random.default_rng(seed)
    blob = rng.integers(0, 3, n)
    centres = np.array([[5.0, 0.0, 0.0, 0.0, 50.0, 60.0], [15.0, 0.3, 0.02, 0.1, 30.0, 60.0],
                        [15.0, -0.3, 0.02, 0.6, 5.0, 20.0]])
    f = centres[blob] + rng.normal(0, 0.1, (n, 6)) * np.array([1.0, 0.1, 0.01, 0.05, 3.0, 3.0])
    real = source == "real"
    null = pl.Series([None] * n, dtype=pl.Float64)
    return pl.DataFrame({
        "source": [source] * n, "mission_or_flight_id": [f"m{i // 20}" for i in range(n)],
        "uav_id": np.zeros(n, np.int32), "leg": np.zeros(n, np.int32), "window": (np.arange(n) % 20).astype(np.int32),
        "t0": np.arange(n) * 2.0, "t1": np.arange(n) * 2.0 + 2.0, "v": f[:, 0], "psi_dot": f[:, 1],
        "kappa": null if real else f[:, 2], "rho": null if real else f[:, 3],
        "d_obs_min": null if real else f[:, 4], "d_uav_min": null if real else f[:, 5],
        "v_z": f[:, 3] if real else null, "letter": pl.Series([None] * n, dtype=pl.Int32)})


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(GNG_PARAMS))
    monkeypatch.setattr("pipeline.stages.common.PARAMS_FILE", str(tmp_path / "params.yaml"))
    return tmp_path


def run_stage():
    from pipeline.stages import gng

    gng.main("sim")
    gng.main("real")


def test_stage_fits_both_models_and_writes_letters(workdir):
    write_table(segments("sim", 900, 1), "data/features/sim.parquet", "segments")
    write_table(segments("real", 300, 2), "data/features/real.parquet", "segments")
    run_stage()
    metrics = {s: json.loads((workdir / f"reports/gng_{s}.json").read_text()) for s in ("sim", "real")}
    for source, cols, max_nodes in (("sim", ["v", "psi_dot", "kappa", "rho", "d_obs_min", "d_uav_min"], 12),
                                    ("real", ["v", "v_z", "psi_dot"], 5)):
        model = load_gng(workdir / f"models/gng/{source}.npz")
        assert model.feature_names_ == tuple(cols) and model.standardize
        seg = read_table(f"data/symbols/segments_{source}.parquet", "segments")
        feats = read_table(f"data/features/{source}.parquet", "segments")
        assert seg.drop("letter").equals(feats.drop("letter"))
        letters = seg["letter"].to_numpy()
        np.testing.assert_array_equal(letters, model.predict(feats.select(cols).to_numpy()))
        assert model.n_nodes_ == max_nodes == metrics[source]["nodes"]
        assert metrics[source]["fitted"] and metrics[source]["edges"] == len(model.edges_)
        assert metrics[source]["quantisation_error"] == pytest.approx(model.quantisation_error_)
        # the stored scaling is the training data's
        X = feats.select(cols).to_numpy()
        np.testing.assert_allclose(model.feature_mean_, X.mean(axis=0))


def test_stage_without_real_flights_and_twice_byte_identical(workdir):
    from pipeline.symbols.features import empty_segments

    write_table(segments("sim", 600, 3), "data/features/sim.parquet", "segments")
    write_table(empty_segments(), "data/features/real.parquet", "segments")
    run_stage()
    outs = ["models/gng/sim.npz", "models/gng/real.npz", "data/symbols/segments_sim.parquet",
            "data/symbols/segments_real.parquet", "reports/gng_sim.json", "reports/gng_real.json"]
    first = {p: (workdir / p).read_bytes() for p in outs}
    assert json.loads(first["reports/gng_real.json"]) == {"features": ["v", "v_z", "psi_dot"], "n_samples": 0,
                                                           "fit_samples": 0, "fitted": False, "nodes": 0,
                                                           "edges": 0, "quantisation_error": None, "n_iter": 0,
                                                           "converged": False, "max_nodes": 5}
    assert read_table("data/symbols/segments_real.parquet", "segments").height == 0
    real = load_gng(workdir / "models/gng/real.npz")
    assert real.max_nodes == 5 and not hasattr(real, "cluster_centers_")
    run_stage()
    assert {p: (workdir / p).read_bytes() for p in outs} == first


def test_stage_fits_on_a_sample_when_there_are_more_windows_and_letters_them_all(workdir):
    params = {"gng": {**GNG_PARAMS["gng"], "max_fit_samples": 250}}
    (workdir / "params.yaml").write_text(yaml.safe_dump(params))
    write_table(segments("sim", 900, 6), "data/features/sim.parquet", "segments")
    write_table(segments("real", 40, 7), "data/features/real.parquet", "segments")
    run_stage()
    summary = json.loads((workdir / "reports/gng_sim.json").read_text())
    assert summary["n_samples"] == 900 and summary["fit_samples"] == 250
    cols = ["v", "psi_dot", "kappa", "rho", "d_obs_min", "d_uav_min"]
    model = load_gng(workdir / "models/gng/sim.npz")
    feats = read_table("data/features/sim.parquet", "segments").select(cols).to_numpy()
    sample, _ = fit_sample("data/features/sim.parquet", cols, 250, 0)
    np.testing.assert_allclose(model.feature_mean_, sample.mean(axis=0))     # fitted on the sample alone
    assert len(model.labels_) == 250 and model.node_count_.sum() == 250
    letters = read_table("data/symbols/segments_sim.parquet", "segments")["letter"].to_numpy()
    assert len(letters) == 900
    np.testing.assert_array_equal(letters, model.predict(feats))              # every window lettered
    assert json.loads((workdir / "reports/gng_real.json").read_text())["fit_samples"] == 40


def test_fit_sample_keeps_every_row_in_order_up_to_the_cap(tmp_path):
    seg = segments("sim", 700, 8)
    path = write_table(seg, tmp_path / "s.parquet", "segments")
    cols = ["v", "kappa", "d_uav_min"]
    X, n = fit_sample(path, cols, 700, 0, batch_rows=64)
    assert n == 700 and X.flags.c_contiguous and X.dtype == np.float64
    np.testing.assert_array_equal(X, seg.select(cols).to_numpy())
    np.testing.assert_array_equal(fit_sample(seg, cols)[0], X)


def test_fit_sample_is_uniform_exact_in_size_ordered_and_seeded(tmp_path):
    n, k = 60, 12
    seg = segments("sim", n, 9).with_columns(v=pl.Series(np.arange(n, dtype=np.float64)))
    path = write_table(seg, tmp_path / "s.parquet", "segments")
    hits = np.zeros(n)
    for seed in range(1500):
        X, _ = fit_sample(path, ["v"], k, seed, batch_rows=7)     # 9 batches: the hypergeometric split
        rows = X[:, 0].astype(int)
        assert len(rows) == k and len(set(rows)) == k and (np.diff(rows) > 0).all()
        hits[rows] += 1
    # every row is kept with probability k / n = 0.2: 300 of 1500 (sd 15.5); 5 sd either side
    assert hits.min() > 300 - 78 and hits.max() < 300 + 78
    a, b = fit_sample(path, ["v"], k, 3, batch_rows=7)[0], fit_sample(path, ["v"], k, 3, batch_rows=7)[0]
    np.testing.assert_array_equal(a, b)


def test_fit_sample_names_the_row_of_a_bad_window_in_a_later_batch(tmp_path):
    bad = segments("sim", 200, 10).with_columns(
        pl.when(pl.int_range(pl.len()) == 150).then(float("inf")).otherwise(pl.col("kappa")).alias("kappa"))
    path = write_table(bad, tmp_path / "s.parquet", "segments")
    with pytest.raises(SchemaError, match=r"s.parquet: feature 'kappa' is inf at row 150"):
        fit_sample(path, ["v", "kappa"], 20, 0, batch_rows=64)


def test_stage_rejects_non_finite_feature(workdir):
    bad = segments("sim", 50, 4).with_columns(
        pl.when(pl.int_range(pl.len()) == 7).then(float("nan")).otherwise(pl.col("rho")).alias("rho"))
    write_table(bad, "data/features/sim.parquet", "segments")
    write_table(segments("real", 50, 5), "data/features/real.parquet", "segments")
    with pytest.raises(SchemaError, match=r"sim.parquet: feature 'rho' is nan at row 7"):
        run_stage()


def test_stage_rejects_null_feature(workdir):
    bad = segments("real", 50, 4).with_columns(
        pl.when(pl.int_range(pl.len()) == 3).then(None).otherwise(pl.col("v_z")).alias("v_z"))
    write_table(segments("sim", 50, 5), "data/features/sim.parquet", "segments")
    write_table(bad, "data/features/real.parquet", "segments")
    with pytest.raises(SchemaError, match=r"real.parquet: feature 'v_z' is null at row 3"):
        run_stage()


def test_stage_missing_features_says_how_to_build(workdir):
    with pytest.raises(SchemaError, match="dvc repro features_sim features_real"):
        run_stage()

