"""Fuzzed and corrupted logs: a seeded subset of benchmarks/fuzz_readers.py's cases, property-based unit round trips
(hypothesis) per format, and the regressions the fuzzing found."""
from __future__ import annotations

import signal
import struct

import numpy as np
import polars as pl
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.errors import FlightLogError
from pipeline.flightlogs import read_log
from tests.flightlogs import fuzzing as F
from tests.flightlogs import writers as W


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    return F.corpus(tmp_path_factory.mktemp("seeds"))


class _Timeout(Exception):
    pass


def _bounded(fn, seconds: int):
    def on_alarm(*_):
        raise _Timeout(f"no result after {seconds} s")
    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        return fn()
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def test_seeded_fuzz_subset_gives_a_table_or_a_typed_error(seeds, tmp_path):
    """360 cases (every seed x mutation pair about twice): each is a valid canonical table or a FlightLogError naming
    the file, leaves no output, and takes under 20 s; benign edits parse."""
    counts = {"parsed": 0, "typed": 0}
    for k, seed_name, mutation in F.cases(seeds, 360, seed=7):
        k, _, _, out = _bounded(lambda k=k, seed_name=seed_name, mutation=mutation:
                                F.run_case((seeds, k, seed_name, mutation, tmp_path, 7)), 20)
        assert out.kind != "failure", (k, seed_name, mutation.name, out.detail)
        if mutation.benign:
            assert out.kind == "parsed", (k, seed_name, mutation.name, out.detail)
        counts[out.kind] += 1
    assert counts["parsed"] > 50 and counts["typed"] > 50          # both outcomes are exercised
    assert [p.name for p in tmp_path.iterdir()] == []              # nothing left behind


@pytest.mark.parametrize("mutation", [m for m in F.MUTATIONS if m.benign], ids=lambda m: m.name)
@pytest.mark.parametrize("fmt", F.TEXT_FORMATS)
def test_benign_edits_give_the_unedited_samples(seeds, tmp_path, fmt, mutation):
    ref = read_log(seeds[fmt]).samples
    f = tmp_path / seeds[fmt].name
    f.write_bytes(mutation.fn(seeds[fmt].read_bytes(), np.random.default_rng(0)))
    got = read_log(f).samples
    assert got.drop("flight_id").equals(ref.drop("flight_id"))


def test_the_real_dji_export_with_trailing_blank_lines_and_crlf(tmp_path):
    src = F.REAL / "dji_air2s_airdata.csv"
    if not src.is_file():
        pytest.skip("../shared/data/real is not available")
    ref = read_log(src).samples
    f = tmp_path / "edited.csv"
    f.write_bytes(src.read_bytes().replace(b"\r\n", b"\n").replace(b"\n", b"\r\n") + b"\r\n\r\n")
    assert read_log(f).samples.drop("flight_id").equals(ref.drop("flight_id"))


# ------------------------------------------------------------------------------ property-based round trips
_traj = dict(duration=st.floats(2.0, 60.0), rate=st.sampled_from([5.0, 10.0, 20.0]), radius=st.floats(1.0, 200.0),
             period=st.floats(10.0, 300.0))
_SETTINGS = settings(max_examples=15, deadline=None, derandomize=True,
                     suppress_health_check=[HealthCheck.function_scoped_fixture])


def _on_grid(samples, t, pos):
    """The canonical positions at the raw stamps that fall on the 10 Hz grid."""
    s = samples.filter(pl.col("valid"))
    tg = s["t"].to_numpy()
    idx = np.searchsorted(tg, t - t[0] - 1e-6)
    ok = (idx < tg.size) & (np.abs(tg[np.minimum(idx, tg.size - 1)] - (t - t[0])) < 1e-6)
    return s, idx[ok], ok


@_SETTINGS
@given(units=st.sampled_from(["imperial", "metric", "kph"]), **_traj)
def test_airdata_units_round_trip(tmp_path, units, duration, rate, radius, period):
    t, pos, vel, yaw = W.circle(duration, rate, radius, period)
    f = W.write_airdata(tmp_path / f"a_{units}.csv", t, pos, vel, yaw, units=units)
    s, idx, ok = _on_grid(read_log(f, origin=W.ORIGIN).samples, t, pos)
    assert ok.sum() >= t.size // 4
    np.testing.assert_allclose(s["x"].to_numpy()[idx], pos[ok, 0], atol=0.02)   # feet / mph / kph back to SI
    np.testing.assert_allclose(s["y"].to_numpy()[idx], pos[ok, 1], atol=0.02)
    np.testing.assert_allclose(s["vx"].to_numpy()[idx], vel[ok, 0], atol=1e-6 * max(1, radius))
    np.testing.assert_allclose(s["vz"].to_numpy()[idx], vel[ok, 2], atol=1e-6)


@_SETTINGS
@given(fmt=st.sampled_from(["dji_csv", "euroc", "tum", "ulog"]), **_traj)
def test_local_and_geodetic_formats_round_trip(tmp_path, fmt, duration, rate, radius, period):
    t, pos, vel, yaw = W.circle(duration, rate, radius, period)
    write = {"dji_csv": lambda p: W.write_dji(p, t, pos, vel, yaw),
             "euroc": lambda p: W.write_euroc(p, t, pos, vel, yaw),
             "tum": lambda p: W.write_tum(p, t, pos, yaw), "ulog": lambda p: W.write_ulog(p, t, pos, vel, yaw)}[fmt]
    f = write(tmp_path / f"log.{fmt}")
    fl = read_log(f, origin=W.ORIGIN if fmt == "dji_csv" else None)
    s, idx, ok = _on_grid(fl.samples, t, pos)
    assert ok.sum() >= t.size // 4
    tol = 0.05 if fmt == "dji_csv" else 1e-3   # geodetic round trip / float32 ULog positions
    np.testing.assert_allclose(s["x"].to_numpy()[idx], pos[ok, 0], atol=tol * max(1, radius / 20))
    np.testing.assert_allclose(s["y"].to_numpy()[idx], pos[ok, 1], atol=tol * max(1, radius / 20))
    yaw_got = s["yaw"].to_numpy()[idx]
    d = np.angle(np.exp(1j * (yaw_got - yaw[ok])))
    assert np.abs(d).max() < 1e-3
    assert ((yaw_got >= -np.pi) & (yaw_got < np.pi)).all()


# ------------------------------------------------------------------------------ regressions from the fuzzing
def test_corrupted_compressed_mcap_chunk_is_a_typed_error_with_a_byte_offset(tmp_path):
    src = F.REAL / "ros2_nav2_turtlebot_odometry.mcap"
    if not src.is_file():
        pytest.skip("../shared/data/real is not available")
    b = bytearray(src.read_bytes())
    mid = len(b) // 2
    b[mid:mid + 32] = bytes(32)              # inside a zstd-compressed chunk: zstd raised an untyped ZstdError
    f = tmp_path / "flipped.mcap"
    f.write_bytes(bytes(b))
    with pytest.raises(FlightLogError, match=r"flipped\.mcap.*near byte \d+: corrupted MCAP"):
        read_log(f)


def test_ulog_with_never_valid_local_position_falls_back_to_gps(tmp_path):
    """vehicle_local_position with xy_valid = 0 throughout, vehicle_gps_position with a 3-D fix: the GPS track."""
    t, pos, vel, yaw = W.circle(duration=10.0)
    f = W.write_ulog(tmp_path / "f.ulg", t, pos, vel, yaw)
    b = bytearray(f.read_bytes())
    # rewrite: xy_valid false in every local-position message, plus a GPS topic
    fields = "uint64_t timestamp;int32_t lat;int32_t lon;int32_t alt;uint8_t fix_type;"
    import pymap3d
    lat, lon, alt = pymap3d.enu2geodetic(pos[:, 0], pos[:, 1], pos[:, 2], *W.ORIGIN)
    out = bytearray()
    i = 16
    out += b[:16]
    while i < len(b):
        size, mtype = struct.unpack_from("<HB", b, i)
        payload = bytearray(b[i + 3:i + 3 + size])
        if mtype == ord("D"):
            payload[2 + 8 + 28] = 0          # xy_valid (after msg_id, timestamp, 7 floats)
        if mtype == ord("A"):
            out += W._msg(b"F", f"vehicle_gps_position:{fields}".encode())
            out += W._msg(b"A", struct.pack("<BH", 0, 1) + b"vehicle_gps_position")
        out += struct.pack("<HB", size, mtype) + payload
        i += 3 + size
    for k in range(t.size):
        out += W._msg(b"D", struct.pack("<H", 1) + struct.pack("<Qiiib", int(1_000_000 + t[k] * 1e6),
                                                             int(round(lat[k] * 1e7)), int(round(lon[k] * 1e7)),
                                                             int(round(alt[k] * 1e3)), 3))
    f.write_bytes(bytes(out))
    fl = read_log(f, origin=W.ORIGIN)
    assert fl.meta.extra["topic"] == "vehicle_gps_position"
    assert any("vehicle_local_position has no valid position" in w for w in fl.meta.warnings)
    s = fl.samples.filter(pl.col("valid"))
    assert s.height > 50
    np.testing.assert_allclose(s["x"].to_numpy()[:5], pos[:5, 0], atol=0.05)


def test_a_position_glitch_is_dropped_and_counted(tmp_path):
    t, pos, vel, yaw = W.circle(duration=20.0)
    df = W.airdata_frame(t, pos, vel, yaw)
    lat = df["latitude"].to_numpy().copy()
    lat[100] += 0.05                          # one fix 5.5 km away for 0.1 s
    f = tmp_path / "glitch.csv"
    df.with_columns(pl.Series("latitude", lat)).write_csv(f)
    fl = read_log(f)
    s = fl.samples.filter(pl.col("valid"))
    step = np.hypot(np.diff(s["x"].to_numpy()), np.diff(s["y"].to_numpy())) / np.diff(s["t"].to_numpy())
    assert step.max() < 10.0
    assert any("1 implausible rows dropped" in w and "line 102 (position jump)" in w for w in fl.meta.warnings)
    assert fl.meta.n_rows_kept == t.size - 1


def test_a_track_that_is_mostly_implausible_is_rejected(tmp_path):
    t, pos, vel, yaw = W.circle(duration=5.0)
    df = W.airdata_frame(t, pos, vel, yaw)
    lat = df["latitude"].to_numpy().copy()
    lat[0] += 1.0                             # the first fix 111 km off: everything after it "jumps"
    f = tmp_path / "first.csv"
    df.with_columns(pl.Series("latitude", lat)).write_csv(f)
    with pytest.raises(FlightLogError, match=r"first\.csv: .* rows are physically implausible"):
        read_log(f)


def test_an_absurd_logged_speed_drops_the_row(tmp_path):
    t, pos, vel, yaw = W.circle(duration=10.0)
    df = W.airdata_frame(t, pos, vel, yaw)
    vx = df[" ySpeed(mph)"].to_numpy().copy()
    vx[30] = 1e30
    f = tmp_path / "fast.csv"
    df.with_columns(pl.Series(" ySpeed(mph)", vx)).write_csv(f)
    fl = read_log(f)
    assert any("logged speed" in w for w in fl.meta.warnings)
    v = fl.samples.filter(pl.col("valid"))
    assert np.nanmax(np.abs(v["vx"].to_numpy())) < 50


def test_a_corrupted_timestamp_far_in_the_future_is_a_typed_error(tmp_path):
    t, pos, vel, yaw = W.circle(duration=10.0)
    df = W.airdata_frame(t, pos, vel, yaw)
    ms = df["time(millisecond)"].to_numpy().copy()
    ms[-1] = 10**15                           # ~31,700 years: the grid would need 3e14 points
    f = tmp_path / "future.csv"
    df.with_columns(pl.Series("time(millisecond)", ms)).write_csv(f)
    with pytest.raises(FlightLogError, match=r"future\.csv: line \d+: timestamp jumps forward"):
        read_log(f)


def test_wrap_pi_never_returns_pi():
    from pipeline.flightlogs.core import wrap_pi

    a = np.array([-np.pi - 1e-17, -np.pi - 4e-16, np.nextafter(-np.pi, -4), 3 * np.pi, np.pi, -np.pi, 0.5])
    w = wrap_pi(a)
    assert ((w >= -np.pi) & (w < np.pi)).all()
    assert w[-1] == 0.5 and w[5] == -np.pi and w[4] == -np.pi


def test_a_first_row_with_an_extra_field_is_a_typed_error(tmp_path):
    f = W.write_airdata(tmp_path / "extra.csv", *W.circle(duration=5.0))
    lines = f.read_bytes().splitlines(keepends=True)
    cells = lines[1].split(b",")
    cells[2] = b"1,5"                         # a decimal comma: one field more than the header
    lines[1] = b",".join(cells)
    f.write_bytes(b"".join(lines))
    with pytest.raises(FlightLogError, match=r"extra\.csv: cannot parse as CSV"):
        read_log(f)
