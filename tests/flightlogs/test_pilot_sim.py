"""The synthetic pilot flights: the paper's indoor set-up, AirData CSVs read back through the real-log path."""
from __future__ import annotations

import numpy as np
import polars as pl
import pytest
import yaml

from pipeline.flightlogs import IngestConfig, PilotSimConfig, read_log
from pipeline.flightlogs.ingest import ingest_experiments
from pipeline.flightlogs.manifest import discover_experiments
from pipeline.flightlogs.pilot_sim import generate, pilot_allocation


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    out = tmp_path_factory.mktemp("pilot")
    cfg = PilotSimConfig()
    folders, truth = generate(cfg, out / "a", np.random.default_rng(cfg.seed))
    return cfg, out, folders, truth


def test_layout_and_labels(sim):
    cfg, out, folders, truth = sim
    assert [f.name for f in folders] == ["exp01", "exp02", "exp03"]
    targets0 = None
    units = []
    for f in folders:
        man = yaml.safe_load((f / "manifest.yaml").read_text())
        assert man["synthetic"] is True and "SYNTHETIC" in man["description"]
        assert len(man["targets"]) == 10 and man["depot"] == {"x": 0.0, "y": 0.0, "z": 0.0}
        assert targets0 is None or man["targets"] == targets0  # fixed targets across experiments
        targets0 = man["targets"]
        alloc = man["pilot_allocation"]
        assert sorted(alloc) == [1, 2]
        visited = [t for seq in alloc.values() for t in seq]
        assert len(visited) == 6 and len(set(visited)) == 6
        assert [fl["file"] for fl in man["flights"]] == ["uav1.csv", "uav2.csv"]
        header = (f / "uav1.csv").read_text().splitlines()[0]
        assert header.startswith("time(millisecond),datetime(utc),latitude,longitude,height_above_takeoff(")
        units.append("feet" if "(feet)" in header else "meters")
        assert " xSpeed(" in header
        xy = np.array([[t["x"], t["y"]] for t in man["targets"]])
        assert np.abs(xy).max() < 3.0  # indoor scale
    assert set(units) == {"feet", "meters"}


def test_read_back_through_airdata_reader(sim):
    cfg, out, folders, truth = sim
    fl = read_log(folders[0] / "uav1.csv")
    assert fl.meta.format == "airdata"
    assert fl.meta.n_invalid_rows == int(cfg.no_fix_s * cfg.rate_hz)
    s = fl.samples.filter("valid")
    assert s["z"].max() == pytest.approx(cfg.altitude, abs=0.3)
    vh = np.hypot(s["vx"].to_numpy(), s["vy"].to_numpy())
    assert 0.3 < vh.max() < 1.5  # human-paced indoor flight
    # uneven speed: cruise speed varies along legs
    moving = vh[vh > 0.2]
    assert moving.std() / moving.mean() > 0.15


def test_ingest_visits_follow_pilot_allocation(sim):
    cfg, out, folders, truth = sim
    res = ingest_experiments(discover_experiments(out / "a", prefix="pilot_sim/"), IngestConfig())
    assert res.n_rejected == 0
    fl = res.tables["flights"]
    assert fl.height == 6 and fl["synthetic"].all() and fl["experiment_id"].n_unique() == 3
    v = res.tables["visits"]
    plans = res.tables["pilot_plans"]
    for (eid, uav), grp in plans.group_by(["experiment_id", "uav_id"]):
        seq = grp.sort("seq")["target_id"].to_list()
        got = v.filter((pl.col("experiment_id") == eid) & (pl.col("uav_id") == uav)).sort("t_arrive")
        # each allocated target is visited by its UAV, first visits in the pilot's order
        firsts = got.unique("target_id", keep="first").sort("t_arrive")["target_id"].to_list()
        assert [t for t in firsts if t in seq] == seq
    # the depot of every experiment is target 0 in exp_targets
    tg = res.tables["exp_targets"]
    assert tg.filter(pl.col("target_id") == 0).height == 3


def test_overshoot_and_heading_wobble(sim):
    cfg, out, folders, truth = sim
    res = ingest_experiments(discover_experiments(out / "a"), IngestConfig())
    s = res.tables["samples"].filter("valid")
    v = res.tables["visits"]
    tg = res.tables["exp_targets"]
    overs = []
    for row in v.iter_rows(named=True):
        p = tg.filter((pl.col("experiment_id") == row["experiment_id"]) & (pl.col("target_id") == row["target_id"]))
        w = s.filter((pl.col("flight_id") == row["flight_id"]) & (pl.col("t") >= row["t_arrive"]) &
                     (pl.col("t") <= row["t_leave"]))
        overs.append(np.hypot(w["x"] - p["x"][0], w["y"] - p["y"][0]).max())
    assert max(overs) > 0.15  # at least one visible overshoot beyond the target
    yaw = s.filter(pl.col("flight_id") == s["flight_id"][0])["yaw"].to_numpy()
    assert np.std(np.diff(np.unwrap(yaw))) > np.radians(0.5)


def test_deterministic_bytes(sim, tmp_path):
    cfg, out, folders, truth = sim
    again, truth2 = generate(cfg, tmp_path / "b", np.random.default_rng(cfg.seed))
    assert truth.equals(truth2)
    for a, b in zip(folders, again):
        for name in ("manifest.yaml", "uav1.csv", "uav2.csv"):
            assert (a / name).read_bytes() == (b / name).read_bytes()


def test_pilots_claim_nearest_unclaimed_target_as_they_fly():
    """Hand case: depot at 0, two pilots, cruise 0.5 m/s, 1 s hovers; targets 1, 2 and 3 m east and 1.5 m west.
    Pilot 1 (launched first) claims the nearest (east 1 m, free at t = 3 s); pilot 2 the nearest unclaimed
    (west 1.5 m, free at t = 4 s); pilot 1 is free first and claims east 2 m (free at 6 s); pilot 2, free next,
    claims the last one, east 3 m, flying back across the depot: the split follows who is free and where."""
    depot = np.zeros(3)
    t = np.array([[1.0, 0, 3], [2.0, 0, 3], [3.0, 0, 3], [-1.5, 0, 3]])
    cfg = PilotSimConfig(p_not_nearest=0.0, hover_min_s=1.0, hover_max_s=1.0)
    assert pilot_allocation(depot, t, np.arange(4), 2, np.random.default_rng(0), cfg) == [[1, 2], [4, 3]]
    # every pilot flies: three pilots, three targets in a row -> one each
    assert sorted(map(len, pilot_allocation(depot, t[:3], np.arange(3), 3, np.random.default_rng(0), cfg))) == [1, 1, 1]


def test_pilot_split_is_not_a_sector_sweep(sim):
    """Over many draws the claimed split is often not a set of contiguous angular sectors (the planner's sweep
    candidates): agreement with the pilots is then evidence, not construction."""
    cfg = PilotSimConfig()
    rng = np.random.default_rng(5)
    depot = np.zeros(3)
    non_sector = 0
    for _ in range(200):
        t = np.column_stack([rng.uniform(-2.7, 2.7, (10, 2)), np.full(10, 3.5)])
        chosen = np.sort(rng.choice(10, 6, replace=False))
        alloc = pilot_allocation(depot, t, chosen, 2, rng, cfg)
        ang = {g: np.arctan2(t[g - 1, 1], t[g - 1, 0]) for seq in alloc for g in seq}
        order = sorted(ang, key=ang.get)
        lab = [0 if g in alloc[0] else 1 for g in order]
        changes = sum(lab[i] != lab[i - 1] for i in range(len(lab)))   # circular: 2 = two sectors
        non_sector += changes > 2
    assert non_sector >= 40


def test_truth_is_the_noise_free_flight(sim):
    cfg, out, folders, truth = sim
    assert truth["experiment_id"].unique().sort().to_list() == ["pilot_sim/exp01", "pilot_sim/exp02",
                                                                  "pilot_sim/exp03"]
    log = pl.read_csv(folders[0] / "uav1.csv")
    tr = truth.filter((pl.col("experiment_id") == "pilot_sim/exp01") & (pl.col("uav_id") == 1))
    assert tr.height == log.height
    assert np.array_equal(np.round(tr["t"].to_numpy() * 1000).astype(np.int64), log["time(millisecond)"].to_numpy())
    speed_col = next(c for c in log.columns if c.startswith("speed("))
    f = 0.44704 if "mph" in speed_col else 1.0
    logged = log[speed_col].to_numpy() * f
    true = np.hypot(tr["vx"].to_numpy(), tr["vy"].to_numpy())
    err = logged - true
    assert 0.0 < np.std(err) < 4 * cfg.vel_noise    # the log is the truth plus sensor noise
