"""Issue 22: MAVLink telemetry (tlog) and ArduPilot DataFlash logs through pymavlink, the log's own mission as the
experiment's targets, and pose tables from any lab (auto-detected, or described by a manifest; wide files with
several vehicles; tracking dropouts)."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import polars as pl
import pymap3d
import pytest

from pipeline.cli import main
from pipeline.errors import FlightLogError, ManifestError
from pipeline.flightlogs import IngestConfig, read_log
from pipeline.flightlogs.config import CanonConfig
from pipeline.flightlogs.detect import detect_format
from pipeline.flightlogs.ingest import ingest_experiments
from pipeline.flightlogs.manifest import discover_experiments, load_manifest
from pipeline.flightlogs.mavlogs import mission_targets
from pipeline.flightlogs.tables import TableSpec
from tests.flightlogs import writers as W

# a waypoint mission about the writers' origin: home, take-off, three waypoints (40 m apart), land
WAYPOINTS = [(20.0, 0.0), (0.0, 20.0), (-20.0, 0.0)]


def _mission():
    wps = [pymap3d.enu2geodetic(x, y, 10.0, *W.ORIGIN)[:2] for x, y in WAYPOINTS]
    return [(0, 16, *W.ORIGIN), (1, 22, 0.0, 0.0, 10.0)] + [(2 + k, 16, la, lo, 10.0) for k, (la, lo) in
                                                               enumerate(wps)] + [(5, 21, 0.0, 0.0, 0.0)]


def _truth_error(fl, t, pos, col=0):
    s = fl.samples.filter("valid")
    return float(np.abs(s[("x", "y", "z")[col]].to_numpy() - np.interp(s["t"].to_numpy() + t[0], t, pos[:, col])).max())


# ------------------------------------------------------------------------------------------------ MAVLink
@pytest.mark.parametrize("v1", [False, True])
def test_tlog_positions_yaw_modes_and_mission(tmp_path, v1):
    t, pos, vel, yaw = W.circle(duration=30.0)
    cur = [(0.0, 1), (5.0, 2), (12.0, 3), (20.0, 4), (27.0, 5)]
    p = W.write_tlog(tmp_path / "flight.bin.weird", t, pos, vel, yaw, mission=_mission(), current=cur, v1=v1)
    assert detect_format(p) == "tlog"                        # from content, not the extension
    fl = read_log(p, origin=W.ORIGIN)
    m = fl.meta
    assert m.format == "tlog" and m.n_raw_rows == t.size and m.n_invalid_rows == 3      # lat = lon = 0: no fix
    assert m.t0_utc.startswith("2023-11-14T22:13:20")
    for c in range(3):
        assert _truth_error(fl, t, pos, c) < 0.02
    s = fl.samples.filter("valid")
    assert np.abs(s["vx"].to_numpy() - np.interp(s["t"].to_numpy() + t[0], t, vel[:, 0])).max() < 0.02
    d = np.angle(np.exp(1j * (s["yaw"].to_numpy() - np.interp(s["t"].to_numpy() + t[0], t, np.unwrap(yaw)))))
    assert np.abs(d).max() < 0.02
    assert [v for _, v in m.extra["modes"]] == ["GUIDED", "AUTO"]
    # the ground station sent the mission twice: each seq counts once; home, take-off and land are not targets
    assert [i[0] for i in m.extra["mission"]["items"]] == [0, 1, 2, 3, 4, 5]
    tg = mission_targets(m.extra)
    assert [w["seq"] for w in tg] == [2, 3, 4] and [w["id"] for w in tg] == [1, 2, 3]
    e, n, _ = pymap3d.geodetic2enu(tg[1]["lat"], tg[1]["lon"], 10.0, *W.ORIGIN)
    assert abs(e - 0.0) < 0.05 and abs(n - 20.0) < 0.05
    assert [s for _, s in m.extra["mission"]["current"]] == [1, 2, 3, 4, 5]


def test_dataflash_positions_modes_and_mission(tmp_path):
    t, pos, vel, yaw = W.circle(duration=30.0)
    p = W.write_dataflash(tmp_path / "00000042.BIN", t, pos, vel, yaw, mission=_mission())
    assert detect_format(p) == "dataflash"
    fl = read_log(p, origin=W.ORIGIN)
    m = fl.meta
    assert m.format == "dataflash" and m.n_raw_rows == t.size and m.n_invalid_rows == 3   # GPS status < 3
    for c in range(3):
        assert _truth_error(fl, t, pos, c) < 0.02
    assert [v for _, v in m.extra["modes"]] == ["GUIDED", "AUTO"]
    assert [w["seq"] for w in mission_targets(m.extra)] == [2, 3, 4]


def test_corrupted_mavlink_logs_are_typed_errors(tmp_path):
    t, pos, vel, yaw = W.circle(duration=10.0)
    good = W.write_tlog(tmp_path / "a.tlog", t, pos, vel, yaw).read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(good[:12])            # a timestamp and the start of one packet: no position at all
    with pytest.raises(FlightLogError, match=r"cut\.tlog: no position message"):
        read_log(cut)
    df = tmp_path / "df.bin"
    df.write_bytes(b"\xa3\x95\x80" + bytes(20))
    with pytest.raises(FlightLogError, match=r"df\.bin"):
        read_log(df)


def test_the_real_tlog_gives_its_flight_modes_and_its_uploaded_mission(shared_data, capsys):
    path = shared_data / "real" / "mavlink" / "pixhawk_waypoint_mission.tlog"
    fl = read_log(path)
    m = fl.meta
    assert m.format == "tlog" and m.t0_utc.startswith("2018-09-17")
    assert 860 < m.duration_s < 870 and m.n_valid_samples > 0.8 * m.n_samples
    assert {v for _, v in m.extra["modes"]} == {"STABILIZE", "LOITER", "AUTO"}
    items = m.extra["mission"]["items"]
    assert [i[:2] for i in items] == [[0, 16], [1, 22], [2, 16], [3, 16], [4, 21]]
    assert [w["seq"] for w in mission_targets(m.extra)] == [2, 3]       # home, take-off and land are not targets
    z = fl.samples.filter("valid")["z"]
    assert -5 < z.min() and z.max() < 25                                # height above home; the mission flies at 20 m
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "format: tlog" in out and "flight modes: STABILIZE -> LOITER -> AUTO" in out
    assert "mission items: 5 (2 waypoints as targets)" in out


def test_the_real_tlog_experiment_takes_its_targets_and_order_from_the_mission(shared_data, tmp_path):
    exp = tmp_path / "flights" / "pixhawk"
    exp.mkdir(parents=True)
    shutil.copy(shared_data / "real" / "mavlink" / "pixhawk_waypoint_mission.tlog", exp / "mission1.tlog")
    res = ingest_experiments(discover_experiments(tmp_path / "flights"), IngestConfig())
    assert res.n_rejected == 0
    tg = res.tables["exp_targets"]
    assert tg.height == 2 and (tg["source"] == "mission").all()
    # the two waypoints lie ~10 m and ~110 m from home (the first fix)
    d = np.hypot(tg["x"].to_numpy(), tg["y"].to_numpy())
    assert 5 < d[0] < 20 and 90 < d[1] < 130
    plan = res.tables["pilot_plans"].sort("seq")
    assert plan["target_id"].to_list() == [1, 2]
    v = res.tables["visits"].sort("t_arrive")
    assert v.height == 10 and v["target_id"].to_list() == [1, 2] * 5          # the mission was flown five times


def test_a_mission_log_without_mission_current_is_visited_by_position(tmp_path):
    """A DataFlash log has the mission (CMD) but not when each item was flown: visits within mission_radius."""
    t, pos, vel, yaw = W.circle(duration=60.0, radius=20.0)
    exp = tmp_path / "flights" / "df"
    exp.mkdir(parents=True)
    W.write_dataflash(exp / "log.bin", t, pos, vel, yaw, mission=_mission(), n_nofix=0)
    res = ingest_experiments(discover_experiments(tmp_path / "flights"), IngestConfig())
    assert res.n_rejected == 0 and (res.tables["exp_targets"]["source"] == "mission").all()
    assert res.tables["pilot_plans"].sort("seq")["target_id"].to_list() == [1, 2, 3]
    # the circle (radius 20 m about the writers' origin) passes through the waypoints (20, 0), (0, 20), (-20, 0)
    v = res.tables["visits"].sort("t_arrive")
    assert set(v["target_id"].to_list()) == {1, 2, 3}


# ------------------------------------------------------------------------------------------------ pose tables
def _wide(path: Path, dropout=(100, 140)) -> tuple[np.ndarray, list]:
    t = np.arange(0.0, 20.0, 0.05)
    truth = []
    lines = [",CF1,,,CF2,,,CF3 (degraded),,", "T (Secs),px,py,pz,px,py,pz,px,py,pz"]
    for k in range(3):
        truth.append(np.column_stack([np.cos(t / 5 + k) * (1 + k), np.sin(t / 5 + k) * (1 + k), np.full(t.size, 1.0)]))
    for i, ti in enumerate(t):
        row = [f"{ti:.3f}"]
        for k in range(3):
            if k == 2 and dropout[0] <= i < dropout[1]:
                row += ["", "nan", ""]
            else:
                row += [f"{v:.4f}" for v in truth[k][i]]
        lines.append(",".join(row))
    path.write_text("\n".join(lines) + "\n")
    return t, truth


MANIFEST = """flights:
  - file: swarm.csv
    uav: 1
    format: table
    group: CF1
    columns: {t: "T (Secs)", x: px, y: py, z: pz}
  - file: swarm.csv
    uav: 2
    format: table
    group: CF2
    columns: {t: "T (Secs)", x: px, y: py, z: pz}
  - file: swarm.csv
    uav: 3
    format: table            # the configurable reader
    group: CF3               # wide files: the vehicle's name in the group header row above the columns
    columns: {t: "T (Secs)", x: px, y: py, z: pz}
    time_unit: s
    frame: enu
"""


def test_a_wide_table_of_three_vehicles_is_three_flights_with_its_dropout_invalid(tmp_path):
    exp = tmp_path / "flights" / "swarm"
    exp.mkdir(parents=True)
    t, truth = _wide(exp / "swarm.csv")
    (exp / "manifest.yaml").write_text(MANIFEST)
    res = ingest_experiments(discover_experiments(tmp_path / "flights"), IngestConfig())
    fl = res.tables["flights"].sort("uav_id")
    assert fl.height == 3 and (fl["status"] == "ok").all() and fl["experiment_id"].n_unique() == 1
    assert fl["flight_id"].to_list() == ["swarm/swarm.csv#CF1", "swarm/swarm.csv#CF2", "swarm/swarm.csv#CF3"]
    rep = {r.flight_id: r for r in res.report}
    assert rep["swarm/swarm.csv#CF3"].n_invalid_rows == 40 and rep["swarm/swarm.csv#CF1"].n_invalid_rows == 0
    for k, _fid in enumerate(fl["flight_id"].to_list()):
        f = read_log(exp / "swarm.csv", table=TableSpec(columns=(("t", "T (Secs)"), ("x", "px"), ("y", "py"),
                                                                 ("z", "pz")), group=f"CF{k + 1}"))
        s = f.samples
        v = s.filter("valid")
        # each vehicle's own columns, in the table's (local) frame
        assert np.abs(v["x"].to_numpy() - np.interp(v["t"].to_numpy(), t, truth[k][:, 0])).max() < 1e-3
        bad = s.filter((pl.col("t") > 5.0 + 1e-9) & (pl.col("t") < 7.0 - 1e-9))
        assert bad["valid"].any() == (k != 2)              # the dropout run (rows 100..139, t 5.0..6.95 s)


@pytest.mark.parametrize("group, message", [
    ("CF9", r"group 'CF9' not in the table \(groups: CF1, CF2, CF3 \(degraded\)\)"),
    ("CF", r"group 'CF' is ambiguous: it begins CF1, CF2, CF3 \(degraded\)"),
])
def test_bad_groups_are_typed_errors_naming_the_file_and_its_groups(tmp_path, group, message):
    p = tmp_path / "swarm.csv"
    _wide(p)
    spec = TableSpec(columns=(("t", "T (Secs)"), ("x", "px"), ("y", "py"), ("z", "pz")), group=group)
    with pytest.raises(FlightLogError, match=r"swarm\.csv: " + message):
        read_log(p, table=spec)


def test_a_missing_column_and_a_wide_file_without_a_group_are_typed_errors(tmp_path):
    p = tmp_path / "swarm.csv"
    _wide(p)
    spec = TableSpec(columns=(("t", "T (Secs)"), ("x", "px"), ("y", "py"), ("z", "height")), group="CF1")
    with pytest.raises(FlightLogError, match=r"swarm\.csv: no header row with the manifest's columns .*'height'"):
        read_log(p, table=spec)
    with pytest.raises(FlightLogError, match=r"swarm\.csv: a wide table with 3 vehicle groups .*group: <name>"):
        read_log(p, format="table")


def test_manifest_table_entries_are_validated(tmp_path):
    exp = tmp_path / "swarm"
    exp.mkdir()
    _wide(exp / "swarm.csv")
    bad = {
        "columns: {t: T, x: px, y: py}": r"columns\.z: missing",
        "columns: {t: T, x: px, y: py, z: pz, w: q}": r"columns\.w: unknown field",
        "time_unit: minutes": r"time_unit: got 'minutes'",
        "frame: nwu": r"frame: got 'nwu'",
    }
    for line, msg in bad.items():
        (exp / "manifest.yaml").write_text(f"flights:\n  - file: swarm.csv\n    uav: 1\n    format: table\n"
                                           f"    group: CF1\n    {line}\n")
        with pytest.raises(ManifestError, match=r"manifest\.yaml: flights\[0\]\." + msg):
            load_manifest(exp / "manifest.yaml")
    (exp / "manifest.yaml").write_text("flights:\n  - file: swarm.csv\n    uav: 1\n    group: CF1\n")
    with pytest.raises(ManifestError, match=r"flights\[0\]\.group: only for `format: table` entries"):
        load_manifest(exp / "manifest.yaml")
    (exp / "manifest.yaml").write_text("flights:\n  - {file: swarm.csv, uav: 1, format: table}\n"
                                       "  - {file: swarm.csv, uav: 2, format: table}\n")
    with pytest.raises(ManifestError, match=r"'swarm\.csv' is listed twice"):
        load_manifest(exp / "manifest.yaml")


def test_tables_with_units_separators_and_frames(tmp_path):
    t = np.arange(0.0, 10.0, 0.1)
    x, y, z = np.cos(t / 3), np.sin(t / 3), 1.0 + 0.1 * t
    semi = tmp_path / "lab.txt"
    semi.write_text("time_ms;X(mm);Y(mm);Z(mm)\n" + "\n".join(
        f"{1000 * a:.0f};{1000 * b:.3f};{1000 * c:.3f};{1000 * d:.3f}" for a, b, c, d in zip(t, x, y, z)) + "\n")
    ws = tmp_path / "pose.dat"
    ws.write_text("# recorded by a lab script\ntimestamp x y z qx qy qz qw\n" + "\n".join(
        f"{1700000000 + a:.3f} {b:.5f} {c:.5f} {d:.5f} 0 0 0 1" for a, b, c, d in zip(t, x, y, z)) + "\n")
    ned = tmp_path / "ned.csv"
    ned.write_text("t,x,y,z\n" + "\n".join(f"{a:.3f},{c:.5f},{b:.5f},{-d:.5f}" for a, b, c, d in zip(t, x, y, z)))
    for p, spec in ((semi, None), (ws, None), (ned, TableSpec(frame="ned"))):
        assert detect_format(p) == "table"
        f = read_log(p, table=spec)
        v = f.samples.filter("valid")
        assert v.height == f.meta.n_samples == 100
        assert np.abs(v["x"].to_numpy() - x).max() < 1e-3, p.name                # metres, ENU, the table's frame
        assert np.abs(v["z"].to_numpy() - z).max() < 1e-3, p.name
    assert read_log(ws).meta.t0_utc.startswith("2023-11-14T22:13:20")


def test_a_table_that_is_mostly_dropouts_is_rejected(tmp_path):
    p = tmp_path / "lost.csv"
    rows = [f"{0.1 * i:.1f},{i * 0.01:.2f},0,1" if i < 10 else f"{0.1 * i:.1f},,," for i in range(100)]
    p.write_text("t,x,y,z\n" + "\n".join(rows) + "\n")
    with pytest.raises(FlightLogError, match=r"lost\.csv: only 10% of the 100 rows are tracked"):
        read_log(p)
    f = read_log(p, config=CanonConfig(min_tracked_fraction=0.05))
    assert f.meta.n_invalid_rows == 90


def test_the_real_crazyflie_mocap_table_is_detected_without_a_manifest(shared_data):
    path = shared_data / "real" / "mocap" / "crazyflie_mocap_pose.csv"
    assert detect_format(path) == "table"
    fl = read_log(path)
    m = fl.meta
    assert m.format == "table" and m.n_raw_rows == 2307 and m.n_invalid_rows == 0
    assert 39 < m.duration_s < 41 and m.t0_utc.startswith("2024-08-15")
    v = fl.samples.filter("valid")
    assert v.height == m.n_samples and 0.5 < v["z"].max() < 1.5                     # an indoor hop of ~1 m
    assert np.hypot(v["vx"].to_numpy(), v["vy"].to_numpy()).max() < 2.0


def _swarm_with_targets(path: Path) -> tuple[dict[int, list[int]], dict[tuple[float, float], int]]:
    """A wide table of three vehicles, each flying from (0, 0) to two manifest targets of its own (dwelling 4 s at
    each) and home; returns which targets each UAV visits, in order, and the targets' ids by position."""
    tours = {1: [(10.0, 0.0), (20.0, 0.0)], 2: [(0.0, 10.0), (0.0, 20.0)], 3: [(-10.0, 0.0), (-20.0, -5.0)]}
    t = np.arange(0.0, 60.0, 0.1)

    def track(points):
        knots, xy, tk = [0.0], [(0.0, 0.0)], 0.0
        for p in points + [(0.0, 0.0)]:
            tk += np.hypot(p[0] - xy[-1][0], p[1] - xy[-1][1]) / 2.0   # 2 m/s legs
            knots.append(tk), xy.append(p)
            if p != (0.0, 0.0):
                tk += 4.0
                knots.append(tk), xy.append(p)
        xy = np.asarray(xy)
        return np.column_stack([np.interp(t, knots, xy[:, 0]), np.interp(t, knots, xy[:, 1]), np.full(t.size, 1.5)])

    pos = {k: track(v) for k, v in tours.items()}
    lines = [",CF1,,,CF2,,,CF3,,", "T (Secs),px,py,pz,px,py,pz,px,py,pz"]
    lines += [",".join([f"{ti:.2f}"] + [f"{v:.3f}" for k in (1, 2, 3) for v in pos[k][i]]) for i, ti in enumerate(t)]
    path.write_text("\n".join(lines) + "\n")
    ids = {(10.0, 0.0): 1, (20.0, 0.0): 2, (0.0, 10.0): 3, (0.0, 20.0): 4, (-10.0, 0.0): 5, (-20.0, -5.0): 6}
    return {k: [ids[p] for p in v] for k, v in tours.items()}, ids


def test_a_wide_multi_vehicle_experiment_is_one_experiment_divided_by_who_visited_what(tmp_path):
    """Issue 22 §3: one wide file, three flights, one experiment; with manifest targets and no pilot plan, the
    division level compares the planner's allocation with which vehicle visited which target."""
    from pipeline.evaluation.success import experiment_levels, flown_routes

    exp = tmp_path / "flights" / "swarm"
    exp.mkdir(parents=True)
    who, ids = _swarm_with_targets(exp / "swarm.csv")
    targets = "".join(f"  - {{id: {i}, x: {x}, y: {y}}}\n" for (x, y), i in ids.items())
    (exp / "manifest.yaml").write_text("targets:\n" + targets + MANIFEST)
    res = ingest_experiments(discover_experiments(tmp_path / "flights"), IngestConfig())
    assert res.n_rejected == 0 and res.tables["flights"]["experiment_id"].n_unique() == 1
    assert res.tables["pilot_plans"].height == 0
    v = res.tables["visits"]
    order = sorted(ids.values())
    flown = flown_routes(v, order)
    assert flown == [who[1], who[2], who[3]]                      # UAV k visited its own two targets, in order
    right = experiment_levels([[1, 2], [3, 4], [5, 6]], None, flown, 6, 3)
    assert right["division"] == 1.0 and right["route_flown"] == 1.0 and "route" not in right
    wrong = experiment_levels([[1, 3], [2, 4], [5, 6]], None, flown, 6, 3)   # two targets on the wrong vehicle
    assert wrong["division"] == pytest.approx(4 / 6)
    with_pilots = experiment_levels([[1, 3], [2, 4], [5, 6]], [[1, 3], [2, 4], [5, 6]], flown, 6, 3)
    assert with_pilots["division"] == 1.0 and with_pilots["route"] == 1.0   # a pilot plan, when given, is the reference
    alone = experiment_levels([[1, 2, 3]], [[1, 2, 3]], [[1, 2, 3]], 3, 1)
    assert alone["division"] is None and alone["route"] == 1.0           # one vehicle: nothing to divide
