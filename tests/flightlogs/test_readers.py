"""Every format on fixtures written in its documented layout: positions, velocities, yaw, units, detection."""
from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from pipeline.flightlogs import CanonConfig, FlightLogError, detect_format, read_log, read_raw
from tests.flightlogs import writers as W


@pytest.fixture(scope="module")
def traj():
    return W.circle()


def _check_local(fl, traj, *, pos_tol, vel_tol, yaw_tol=1e-3, offset=(0.0, 0.0, 0.0)):
    t, pos, vel, yaw = traj
    s = fl.samples.filter("valid")
    assert s.height >= len(t) - 1
    ts = s["t"].to_numpy()
    for k, c in enumerate("xyz"):
        np.testing.assert_allclose(s[c].to_numpy(), np.interp(ts, t, pos[:, k]) - offset[k], atol=pos_tol)
    for k, c in enumerate(("vx", "vy", "vz")):
        np.testing.assert_allclose(s[c].to_numpy(), np.interp(ts, t, vel[:, k]), atol=vel_tol)
    err = np.angle(np.exp(1j * (s["yaw"].to_numpy() - np.interp(ts, t, np.unwrap(yaw)))))
    assert np.abs(err).max() < yaw_tol


@pytest.mark.parametrize("units", ["imperial", "metric", "kph"])
def test_airdata_units_and_enu(tmp_path, traj, units):
    f = W.write_airdata(tmp_path / "a.csv", *traj, units=units)
    fl = read_log(f, origin=W.ORIGIN)
    assert fl.meta.format == "airdata"
    assert fl.samples.columns == ["flight_id", "t", "x", "y", "z", "vx", "vy", "vz", "yaw", "lat", "lon", "alt",
                                  "valid"]
    # the origin alt is the take-off reference, heights are above take-off
    _check_local(fl, traj, pos_tol=2e-3, vel_tol=1e-6, offset=(0, 0, 0))


def test_airdata_default_origin_is_first_fix(tmp_path, traj):
    f = W.write_airdata(tmp_path / "a.csv", *traj, n_nofix=7)
    fl = read_log(f)
    s = fl.samples
    assert fl.meta.n_invalid_rows == 7
    assert not s["valid"][:7].any() and s["valid"][7:].all()
    first = s.filter("valid").row(0, named=True)
    assert abs(first["x"]) < 1e-6 and abs(first["y"]) < 1e-6
    assert fl.meta.origin[0] == pytest.approx(first["lat"])


def test_geodetic_conversion_is_not_flat_earth(tmp_path):
    """20 km east at constant altitude: the ENU up component drops by ~d^2 / 2R = 31 m (tangent plane)."""
    t = np.arange(0, 11) * 1.0
    pos = np.zeros((t.size, 3))
    import pymap3d

    lat, lon, alt = pymap3d.enu2geodetic(np.linspace(0, 20000, t.size), 0 * t, 0 * t, *W.ORIGIN)
    alt_const = np.full(t.size, W.ORIGIN[2])  # same height above the ellipsoid along the way
    df = W.airdata_frame(t, pos, np.zeros_like(pos), np.zeros(t.size), units="metric")
    df = df.with_columns(pl.Series("latitude", lat), pl.Series("longitude", lon),
                         pl.Series("height_above_takeoff(meters)", alt_const - W.ORIGIN[2]))
    df.write_csv(tmp_path / "far.csv")
    fl = read_log(tmp_path / "far.csv", origin=W.ORIGIN,     # 2 km/s: faster than any UAV, so max_speed raised
                  config=CanonConfig(rate_hz=1.0, gap_s=5.0, max_speed=5000.0))
    s = fl.samples
    assert s["x"][-1] == pytest.approx(20000, abs=50)
    assert s["z"][-1] == pytest.approx(-20000 ** 2 / (2 * 6.371e6), rel=0.02)


@pytest.mark.parametrize("units", ["m", "ft"])
def test_dji_verbose_csv(tmp_path, traj, units):
    f = W.write_dji(tmp_path / "FLY042.csv", *traj, units=units)
    assert detect_format(f) == "dji_csv"
    fl = read_log(f, origin=W.ORIGIN)
    _check_local(fl, traj, pos_tol=2e-3, vel_tol=1e-6)
    assert fl.meta.t0_utc == "2024-05-01T12:00:00.000000Z"


def test_euroc(tmp_path, traj):
    f = W.write_euroc(tmp_path / "data.csv", *traj)
    assert f.read_text().splitlines()[0].startswith("#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w []")
    fl = read_log(f)
    assert fl.meta.format == "euroc" and fl.meta.origin is None
    assert fl.samples["lat"].null_count() == fl.samples.height
    _check_local(fl, traj, pos_tol=1e-6, vel_tol=1e-6)
    assert fl.meta.t0_utc.startswith("2014-06-24T")


def test_tum_with_comments(tmp_path, traj):
    t, pos, vel, yaw = traj
    f = W.write_tum(tmp_path / "traj.txt", t, pos, yaw)
    assert detect_format(f) == "tum"
    fl = read_log(f)
    assert fl.meta.n_raw_rows == t.size
    # no velocities in TUM: smoothed differences of the positions
    _check_local(fl, traj, pos_tol=1e-5, vel_tol=0.02)


def test_mcap_pose_stamped_header_stamps(tmp_path, traj):
    t, pos, vel, yaw = traj
    f = W.write_mcap(tmp_path / "vio.mcap", t, pos, yaw)
    raw = read_raw(f)
    assert raw.extra["topic"] == "/vio/pose"  # the topic with most messages among equal types
    assert raw.extra["time_source"] == "header.stamp"
    np.testing.assert_allclose(raw.t, t, atol=1e-6)
    fl = read_log(f)
    _check_local(fl, traj, pos_tol=1e-6, vel_tol=0.02)
    other = read_raw(f, mcap_topic="/other/pose")
    assert other.n_raw_rows == len(range(0, t.size, 10))
    with pytest.raises(FlightLogError, match="'/nope' not in the recording"):
        read_raw(f, mcap_topic="/nope")


def test_ulog_local_position_ned_to_enu(tmp_path, traj):
    f = W.write_ulog(tmp_path / "log.ulg", *traj)
    assert detect_format(f) == "ulog"
    fl = read_log(f)
    assert fl.meta.format == "ulog" and fl.meta.extra["reference"][0] == pytest.approx(47.39)
    _check_local(fl, traj, pos_tol=1e-4, vel_tol=1e-5, yaw_tol=1e-5)


def test_detection_uses_content_not_extension(tmp_path, traj):
    t, pos, vel, yaw = traj
    a = W.write_airdata(tmp_path / "airdata_export.txt", *traj)
    e = W.write_euroc(tmp_path / "groundtruth.log", *traj)
    m = W.write_mcap(tmp_path / "recording.csv", t, pos, yaw)
    assert [detect_format(p) for p in (a, e, m)] == ["airdata", "euroc", "mcap"]
    assert read_log(m).meta.format == "mcap"
    # format= overrides detection (and fails loudly when wrong)
    with pytest.raises(FlightLogError, match="required column 'OSD.latitude'"):
        read_log(a, format="dji_csv")
