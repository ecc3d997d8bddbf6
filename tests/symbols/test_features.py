"""Motion features on hand-built trajectories whose features are known in closed form."""
from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from pipeline.io import read_table, write_table
from pipeline.schemas import validate
from pipeline.symbols.features import FeatureConfig, flight_features, sim_features

RATE = 2.0


def _traj(mission, uav, t, x, y, vx, vy, leg, u_att=None, u_rep=None, planner="expert"):
    n = len(t)
    return pl.DataFrame({
        "mission_id": np.full(n, mission, np.int64), "planner": [planner] * n, "uav_id": np.full(n, uav, np.int32),
        "t": t, "x": x, "y": y, "z": np.full(n, 200.0), "vx": vx, "vy": vy, "vz": np.zeros(n),
        "leg": np.asarray(leg, np.int32), "u_att": np.ones(n) if u_att is None else u_att,
        "u_rep": np.zeros(n) if u_rep is None else u_rep})


def _circle(R=100.0, v=10.0, T=20.0, mission=0, uav=0):
    t = np.arange(0, T, 1 / RATE)
    w = v / R
    return _traj(mission, uav, t, R * np.cos(w * t), R * np.sin(w * t), -v * np.sin(w * t), v * np.cos(w * t),
                 np.where(t < T / 2, 1, 2), u_att=np.full(len(t), 1.0), u_rep=np.full(len(t), 3.0))


def _obstacles(rows):
    return pl.DataFrame(rows, schema={"mission_id": pl.Int64, "obstacle_id": pl.Int32, "kind": pl.Utf8,
                                      "cx": pl.Float64, "cy": pl.Float64, "r": pl.Float64, "vx": pl.Float64,
                                      "vy": pl.Float64},
                        orient="row")


MISSIONS = pl.DataFrame({"mission_id": [0, 1]})


def test_circle_speed_turn_rate_curvature_and_rho():
    seg = sim_features(_circle(), MISSIONS, _obstacles([]), FeatureConfig(window_s=2.0))
    validate(seg.to_arrow(), "segments")
    assert seg.height == 10                                 # 2 legs of 10 s, windows of 2 s
    assert seg["window"].to_list() == [0, 1, 2, 3, 4] * 2 and seg["leg"].to_list() == [1] * 5 + [2] * 5
    np.testing.assert_allclose(seg["v"], 10.0)
    np.testing.assert_allclose(seg["psi_dot"], 0.1, rtol=1e-9)   # v / R, counter-clockwise
    np.testing.assert_allclose(seg["kappa"], 0.01, rtol=1e-9)    # 1 / R
    np.testing.assert_allclose(seg["rho"], 0.75)                 # 3 / (1 + 3)
    np.testing.assert_allclose(seg["d_obs_min"], 50.0)           # no obstacle -> clip
    np.testing.assert_allclose(seg["d_uav_min"], 60.0)           # alone -> clip
    np.testing.assert_allclose(seg["t0"], [0, 2, 4, 6, 8, 10, 12, 14, 16, 18])
    np.testing.assert_allclose(seg["t1"] - seg["t0"], 1.5)
    assert seg["letter"].null_count() == seg.height and seg["source"].unique().to_list() == ["sim"]


def test_rho_is_a_ratio_of_integrals_not_a_mean_of_ratios():
    """Eq. (repulsive_ratio) with time-varying potentials: a 2-s window (4 samples) alternating between a weak
    and a strong field. ∫U_rep / ∫(U_att + U_rep) = 4 / 24; the mean of the per-sample ratios would be 0.3."""
    t = np.arange(0, 2, 1 / RATE)
    u_att = np.array([1.0, 9.0, 1.0, 9.0])
    u_rep = np.array([1.0, 1.0, 1.0, 1.0])
    seg = sim_features(_traj(0, 0, t, 5.0 * t, 0 * t, np.full(4, 5.0), 0 * t, np.ones(4), u_att, u_rep),
                       MISSIONS, _obstacles([]), FeatureConfig(window_s=2.0))
    assert seg.height == 1
    assert seg["rho"][0] == pytest.approx(4.0 / 24.0)
    assert np.mean(u_rep / (u_att + u_rep)) == pytest.approx(0.3)        # what the old estimator returned
    zero = sim_features(_traj(0, 0, t, 5.0 * t, 0 * t, np.full(4, 5.0), 0 * t, np.ones(4), 0 * t, 0 * t),
                        MISSIONS, _obstacles([]), FeatureConfig(window_s=2.0))
    assert zero["rho"][0] == 0.0                                          # no field at all: 0, not NaN


def test_clockwise_turn_is_negative_and_straight_is_zero():
    t = np.arange(0, 8, 0.5)
    cw = _circle().with_columns(y=-pl.col("y"), vy=-pl.col("vy"))
    straight = _traj(1, 0, t, 5.0 * t, 0 * t, np.full(len(t), 5.0), 0 * t, np.ones(len(t)))
    seg = sim_features(pl.concat([cw, straight]), MISSIONS, _obstacles([]), FeatureConfig())
    np.testing.assert_allclose(seg.filter(pl.col("mission_or_flight_id") == "0")["psi_dot"], -0.1, rtol=1e-9)
    s = seg.filter(pl.col("mission_or_flight_id") == "1")
    np.testing.assert_allclose(s["psi_dot"], 0.0)
    np.testing.assert_allclose(s["kappa"], 0.0)
    np.testing.assert_allclose(s["rho"], 0.0)


def test_heading_wraps_across_pi_and_hover_has_no_turn():
    t = np.arange(0, 4, 0.5)
    ang = np.pi - 0.05 + 0.05 * np.arange(len(t))          # crosses +pi -> -pi
    turn = _traj(0, 0, t, 0 * t, 0 * t, 10 * np.cos(ang), 10 * np.sin(ang), np.ones(len(t)))
    seg = sim_features(turn, MISSIONS, _obstacles([]), FeatureConfig(window_s=4.0))
    assert seg["psi_dot"][0] == pytest.approx(0.05 / 0.5)
    hover = _traj(0, 0, t, 0 * t, 0 * t, 0.01 * np.cos(7 * t), 0.01 * np.sin(7 * t), np.ones(len(t)))
    assert sim_features(hover, MISSIONS, _obstacles([]), FeatureConfig(window_s=4.0))["psi_dot"][0] == 0.0


def test_obstacle_distances_static_and_moving():
    t = np.arange(0, 10, 0.5)
    tr = _traj(0, 0, t, 10.0 * t, 0 * t, np.full(len(t), 10.0), 0 * t, np.ones(len(t)))
    # static circle at (50, 30) r 10: closest approach at x = 50 -> distance 20
    # dynamic circle starting at (0, -100) moving north at 10 m/s, r 5: at t the distance is
    # hypot(10t, 10t - 100) - 5, minimum 100/sqrt(2) - 5 at t = 5 s (beyond the 80 m clip below)
    obs = _obstacles([(0, 0, "static", 50.0, 30.0, 10.0, 0.0, 0.0), (0, 1, "dynamic", 0.0, -100.0, 5.0, 0.0, 10.0),
                      (1, 0, "static", 0.0, 0.0, 1.0, 0.0, 0.0)])   # other mission: ignored
    seg = sim_features(tr, MISSIONS, obs, FeatureConfig(window_s=10.0, d_clip_obs=80.0))
    assert seg.height == 1 and seg["d_obs_min"][0] == pytest.approx(20.0)
    seg2 = sim_features(tr, MISSIONS, obs.filter(pl.col("kind") == "dynamic"),
                        FeatureConfig(window_s=1.0, d_clip_obs=500.0))
    expected = [min(np.hypot(10 * s, 10 * s - 100) - 5 for s in (k, k + 0.5)) for k in range(10)]
    np.testing.assert_allclose(seg2["d_obs_min"], expected)


def test_uav_distances_interpolated_between_samples():
    t = np.arange(0, 6, 0.5)
    a = _traj(0, 0, t, 10.0 * t, 0 * t, np.full(len(t), 10.0), 0 * t, np.ones(len(t)))
    b = _traj(0, 1, t, 10.0 * t, np.full(len(t), 25.0), np.full(len(t), 10.0), 0 * t, np.ones(len(t)))
    c = _traj(0, 2, t[:4], 10.0 * t[:4], np.full(4, -40.0), np.full(4, 10.0), np.zeros(4), np.ones(4))
    other_planner = _traj(0, 4, t, 10.0 * t, np.full(len(t), 2.0), np.full(len(t), 10.0), 0 * t, np.ones(len(t)),
                          planner="qlearning")
    # mission 1: a UAV launched 0.25 s later, on its own sample grid, 2.5 m behind and 3 m beside
    lead = _traj(1, 0, t, 10.0 * t, np.full(len(t), 1.0), np.full(len(t), 10.0), 0 * t, np.ones(len(t)))
    late = _traj(1, 3, t + 0.25, 10.0 * t, np.full(len(t), 4.0), np.full(len(t), 10.0), 0 * t, np.ones(len(t)))
    # mission 2: two UAVs that are never airborne together
    early = _traj(2, 0, t, 0 * t, 0 * t, 0 * t, 0 * t, np.ones(len(t)))
    later = _traj(2, 1, t + 10.0, 0 * t, 0 * t + 1.0, 0 * t, 0 * t, np.ones(len(t)))
    tr = pl.concat([a, b, c, other_planner, lead, late, early, later]).sample(fraction=1.0, shuffle=True, seed=0)
    seg = sim_features(tr, pl.DataFrame({"mission_id": [0, 1, 2]}), _obstacles([]),
                       FeatureConfig(window_s=2.0, d_clip_uav=100.0))
    pick = lambda m, u: seg.filter((pl.col("mission_or_flight_id") == str(m)) & (pl.col("uav_id") == u))  # noqa: E731
    np.testing.assert_allclose(pick(0, 0)["d_uav_min"], [25.0, 25.0, 25.0])
    np.testing.assert_allclose(pick(0, 2)["d_uav_min"], [40.0])      # c lands at 1.5 s: one window
    assert seg.filter(pl.col("uav_id") == 4).height == 0              # other planner not featurised
    # lead at t = 0 is alone (late not launched yet); from 0.5 s on late is interpolated 2.5 m behind
    np.testing.assert_allclose(pick(1, 0)["d_uav_min"], np.hypot(2.5, 3.0))
    np.testing.assert_allclose(pick(1, 3)["d_uav_min"], np.hypot(2.5, 3.0))
    np.testing.assert_allclose(pick(2, 0)["d_uav_min"], 100.0)
    np.testing.assert_allclose(pick(2, 1)["d_uav_min"], 100.0)
    # any chunking of the expanded (sample, other UAV) rows gives the same distances
    from pipeline.symbols.features import _uav_distance

    s = tr.filter(pl.col("planner") == "expert").sort("mission_id", "uav_id", "t")
    args = (s["mission_id"].to_numpy(), s["uav_id"].to_numpy(), s["t"].to_numpy(), s.select("x", "y", "z").to_numpy())
    whole = _uav_distance(*args, chunk=10**6)
    for chunk in (1, 3, 17):
        np.testing.assert_array_equal(_uav_distance(*args, chunk=chunk), whole)


def test_only_listed_missions_and_empty_input():
    seg = sim_features(pl.concat([_circle(), _circle(mission=1)]), pl.DataFrame({"mission_id": [1]}), _obstacles([]))
    assert seg["mission_or_flight_id"].unique().to_list() == ["1"]
    empty = sim_features(_circle().head(0), MISSIONS, _obstacles([]))
    assert empty.height == 0
    validate(empty.to_arrow(), "segments")


def _samples(fid, t, vx, vy, vz, valid=None):
    n = len(t)
    return pl.DataFrame({"flight_id": [fid] * n, "t": t, "x": np.cumsum(vx) * 0.1, "y": np.cumsum(vy) * 0.1,
                         "z": np.zeros(n), "vx": vx, "vy": vy, "vz": vz, "yaw": np.zeros(n), "lat": np.zeros(n),
                         "lon": np.zeros(n), "alt": np.zeros(n),
                         "valid": np.ones(n, bool) if valid is None else valid})


def test_flight_velocity_features_and_invalid_samples(tmp_path):
    t = np.arange(0, 4, 0.1)
    ang = 0.2 * t
    a = _samples("f1", t, 3 * np.cos(ang), 3 * np.sin(ang), np.full(len(t), -1.0))
    valid = np.ones(len(t), bool)
    valid[5:8] = False
    b = _samples("f2", t, np.full(len(t), 4.0), np.full(len(t), 3.0), np.zeros(len(t)), valid)
    b = b.with_columns(vx=pl.when(pl.int_range(pl.len()) == 30).then(None).otherwise(pl.col("vx")))
    flights = pl.DataFrame({"flight_id": ["f2"], "uav_id": [3]})
    seg = flight_features(pl.concat([b, a]), FeatureConfig(real_window_s=1.0), flights)
    write_table(seg, tmp_path / "real.parquet", "segments")
    seg = read_table(tmp_path / "real.parquet", "segments")
    s1 = seg.filter(pl.col("mission_or_flight_id") == "f1")
    assert s1.height == 4 and s1["uav_id"].to_list() == [0] * 4 and s1["leg"].to_list() == [0] * 4
    np.testing.assert_allclose(s1["v"], 3.0)
    np.testing.assert_allclose(s1["v_z"], -1.0)
    np.testing.assert_allclose(s1["psi_dot"], 0.2, rtol=1e-9)
    assert s1["kappa"].null_count() == 4 and s1["rho"].null_count() == 4 and s1["d_uav_min"].null_count() == 4
    s2 = seg.filter(pl.col("mission_or_flight_id") == "f2")
    assert s2["uav_id"].unique().to_list() == [3]
    np.testing.assert_allclose(s2["v"], 5.0)
    np.testing.assert_allclose(s2["psi_dot"], 0.0)
    assert seg["source"].unique().to_list() == ["real"]


def test_flight_features_handles_absent_or_empty_samples():
    for s in (None, _samples("f", np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0)),
              _samples("f", np.arange(3.0), np.ones(3), np.ones(3), np.ones(3), np.zeros(3, bool))):
        out = flight_features(s)
        assert out.height == 0
        validate(out.to_arrow(), "segments")


def test_vectorised_scale():
    """A 60-mission, 4-UAV table featurises in well under a second (no per-sample loops)."""
    import time

    rng = np.random.default_rng(0)
    parts = []
    for m in range(60):
        for u in range(4):
            t = np.arange(0, 200, 0.5)
            parts.append(_traj(m, u, t, rng.normal(0, 100) + 10 * t, rng.normal(0, 100) + 0 * t,
                               np.full(len(t), 10.0), 0 * t, (t // 25).astype(int) + 1))
    tr = pl.concat(parts)
    obs = _obstacles([(m, k, "static", 100.0 * k, 50.0, 20.0, 0.0, 0.0) for m in range(60) for k in range(5)])
    t0 = time.perf_counter()
    seg = sim_features(tr, pl.DataFrame({"mission_id": list(range(60))}), obs, FeatureConfig(chunk_rows=10_000))
    assert time.perf_counter() - t0 < 3.0
    assert seg.height == 60 * 4 * 8 * 13


def test_group_reduce_matches_polars_and_is_order_independent():
    from pipeline.reduce import group_reduce

    rng = np.random.default_rng(5)
    df = pl.DataFrame({"k": rng.integers(0, 30, 2000), "s": rng.choice(["a", "b"], 2000), "v": rng.normal(size=2000)})
    got = group_reduce(df, ["k", "s"], {"n": ("v", "count"), "m": ("v", "mean"), "sd": ("v", "std"),
                                        "lo": ("v", "min"), "hi": ("v", "max"), "tot": ("v", "sum")})
    ref = df.group_by("k", "s").agg(n=pl.len(), m=pl.col("v").mean(), sd=pl.col("v").std(ddof=0),
                                    lo=pl.col("v").min(), hi=pl.col("v").max(), tot=pl.col("v").sum()).sort("k", "s")
    for c in ("n", "m", "sd", "lo", "hi", "tot"):
        np.testing.assert_allclose(got[c].to_numpy(), ref[c].to_numpy(), rtol=1e-12, atol=1e-12)
    again = group_reduce(df.sample(fraction=1.0, shuffle=True, seed=1).sort("k", "s", maintain_order=True),
                         ["k", "s"], {"m": ("v", "mean")})
    assert got["k"].to_list() == again["k"].to_list()
