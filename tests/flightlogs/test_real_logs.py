"""Acceptance on real logs written by other software (../shared/data/real; skipped when absent)."""
from __future__ import annotations

import numpy as np
import polars as pl

from pipeline.flightlogs import read_log, read_raw

MPH, FT = 0.44704, 0.3048


def test_dji_air2s_airdata(shared_data):
    path = shared_data / "real" / "dji_air2s_airdata.csv"
    fl = read_log(path)
    m = fl.meta
    assert m.format == "airdata"
    assert m.n_raw_rows == 11614
    assert abs(m.duration_s - 1184.6) < 1e-6
    log = pl.read_csv(path, infer_schema_length=0)
    lat = log["latitude"].cast(pl.Float64).to_numpy()
    lon = log["longitude"].cast(pl.Float64).to_numpy()
    no_fix = (lat == 0) & (lon == 0)
    first_fix = int(np.argmax(~no_fix))
    assert first_fix > 0 and no_fix[:first_fix].all()
    assert m.n_invalid_rows == int(no_fix.sum())
    s = fl.samples
    # the rows before GPS lock are invalid samples with no position, never positions near (0, 0)
    pre = s.filter(pl.col("t") < first_fix * 0.1 - 1e-6)
    assert pre.height > 0 and not pre["valid"].any() and pre["x"].null_count() == pre.height
    v = s.filter("valid")
    assert v["lat"].abs().min() > 40 and v["lon"].abs().min() > 100
    # max horizontal speed and max height equal the log's own columns in SI within 1 %
    vh = np.hypot(v["vx"].to_numpy(), v["vy"].to_numpy())
    log_speed = log["speed(mph)"].cast(pl.Float64).max() * MPH
    assert abs(vh.max() - log_speed) <= 0.01 * log_speed
    log_h = log["height_above_takeoff(feet)"].cast(pl.Float64).max() * FT
    assert abs(v["z"].max() - log_h) <= 0.01 * log_h
    # horizontal extent of hundreds of metres, positions continuous at 10 Hz (< 4 m per step at <= 15 m/s)
    ext = max(v["x"].max() - v["x"].min(), v["y"].max() - v["y"].min())
    assert 100 < ext < 2000
    steps = np.hypot(np.diff(v["x"].to_numpy()), np.diff(v["y"].to_numpy()))
    dt = np.diff(v["t"].to_numpy())
    assert np.all(steps[dt < 0.15] < 4.0)
    assert m.t0_utc.startswith("2021-09-06T02:47:58")
    # the log's 12.6 s recording gap stays a gap (no interpolated positions inside it)
    t_raw = log["time(millisecond)"].cast(pl.Float64).to_numpy() / 1000
    k = int(np.argmax(np.diff(t_raw)))
    assert t_raw[k + 1] - t_raw[k] > 10
    inside = s.filter((pl.col("t") > t_raw[k] + 0.05) & (pl.col("t") < t_raw[k + 1] - 0.05))
    assert inside.height > 100 and not inside["valid"].any()


def test_ros2_nav2_mcap(shared_data):
    path = shared_data / "real" / "ros2_nav2_turtlebot_odometry.mcap"
    raw = read_raw(path)
    assert raw.extra["topic"] == "/odom" and raw.extra["msg_type"] == "nav_msgs/msg/Odometry"
    assert raw.extra["time_source"] == "header.stamp"
    assert raw.n_raw_rows == 2639
    fl = read_log(path)
    assert fl.meta.n_raw_rows == 2639 and fl.meta.n_rows_kept == 2639
    # header stamps, not log times: compare with the recorder's log times
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        log_t = np.array([m.log_time for _, ch, m in make_reader(fh).iter_messages(topics=["/odom"])]) * 1e-9
    assert not np.allclose(raw.t, log_t - log_t[0], atol=1e-6)
    # continuous positions: a ground robot never exceeds 1 m/s between consecutive messages
    step = np.hypot(np.diff(raw.x), np.diff(raw.y))
    dt = np.diff(raw.t)
    assert np.all(np.isfinite(raw.x)) and np.all(dt > 0)
    assert np.all(step / dt < 1.0)
    assert fl.samples.filter("valid").height > 900
    # an explicit topic of another accepted type
    amcl = read_raw(path, mcap_topic="/amcl_pose")
    assert amcl.n_raw_rows == 135 and amcl.vx is None


def test_dji_air2s_in_blocks_equals_one_block(shared_data):
    """The real export read in 1000-row blocks (what a large log gets) gives exactly the one-block result."""
    path = shared_data / "real" / "dji_air2s_airdata.csv"
    whole, blocks = read_log(path, block_rows=None), read_log(path, block_rows=1000)
    assert blocks.samples.drop("yaw").equals(whole.samples.drop("yaw"))
    d = blocks.samples["yaw"].to_numpy() - whole.samples["yaw"].to_numpy()  # as angles: -pi and pi - 1 ulp agree
    np.testing.assert_allclose(np.angle(np.exp(1j * d[~np.isnan(d)])), 0.0, atol=1e-12)
    assert blocks.samples["yaw"].is_null().equals(whole.samples["yaw"].is_null())
    assert blocks.meta == whole.meta
