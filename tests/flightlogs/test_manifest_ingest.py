"""Manifests, experiment discovery, batch ingestion (one bad file never stops the others), visits."""
from __future__ import annotations

import hashlib

import numpy as np
import polars as pl
import pymap3d
import pytest
import yaml

from pipeline.errors import FlightLogError, ManifestError
from pipeline.flightlogs import IngestConfig, VisitConfig
from pipeline.flightlogs.ingest import ingest_experiments
from pipeline.flightlogs.manifest import discover_experiments, load_manifest
from pipeline.flightlogs.visits import cluster_dwells, dwell_points, radius_visits
from pipeline.io import read_table, write_table
from tests.flightlogs import writers as W
from tests.flightlogs.tables import output_bytes, write_parts

TARGETS = np.array([[3.0, 0.0], [0.0, 4.0], [-3.0, -2.0]])


def tour(targets, pad=(0.0, 0.0), speed=0.5, hover=4.0, rate=10.0, z=1.0):
    """A piecewise-linear tour pad -> targets (hovering) -> pad, with analytic velocities."""
    pts = [np.array(pad)] + [np.asarray(t) for t in targets] + [np.array(pad)]
    t_l, p_l, v_l = [], [], []
    t0 = 0.0
    for a, b in zip(pts[:-1], pts[1:]):
        d = np.linalg.norm(b - a)
        n = int(round(d / speed * rate))
        s = np.arange(n) / rate
        u = (b - a) / d
        t_l.append(t0 + s)
        p_l.append(a + np.outer(s * speed, u))
        v_l.append(np.tile(u * speed, (n, 1)))
        t0 += n / rate
        m = int(hover * rate)
        t_l.append(t0 + np.arange(m) / rate)
        p_l.append(np.tile(b, (m, 1)))
        v_l.append(np.zeros((m, 2)))
        t0 += m / rate
    t = np.concatenate(t_l)
    p2, v2 = np.vstack(p_l), np.vstack(v_l)
    pos = np.column_stack([p2, np.full(t.size, z)])
    vel = np.column_stack([v2, np.zeros(t.size)])
    return t, pos, vel, np.zeros(t.size)


def _experiment(folder, with_targets=True, extra_flights=()):
    folder.mkdir(parents=True, exist_ok=True)
    W.write_airdata(folder / "uav1.csv", *tour(TARGETS[:2]), n_nofix=5)
    W.write_airdata(folder / "uav2.csv", *tour(TARGETS[2:], pad=(0.6, 0.0)), units="metric")
    man = {"experiment": folder.name, "origin": {"lat": W.ORIGIN[0], "lon": W.ORIGIN[1], "alt": W.ORIGIN[2]},
           "depot": {"x": 0.0, "y": 0.0, "z": 0.0},
           "flights": [{"file": "uav1.csv", "uav": 1}, {"file": "uav2.csv", "uav": 2}, *extra_flights],
           "pilot_allocation": {1: [1, 2], 2: [3]}}
    if with_targets:
        man["targets"] = [{"id": i + 1, "x": float(x), "y": float(y), "z": 1.0} for i, (x, y) in enumerate(TARGETS)]
    else:
        man.pop("pilot_allocation")
    (folder / "manifest.yaml").write_text(yaml.safe_dump(man, sort_keys=False))
    return folder


def test_manifest_fields(tmp_path):
    exp = load_manifest(_experiment(tmp_path / "exp1") / "manifest.yaml")
    assert exp.experiment_id == "exp1" and exp.origin == W.ORIGIN
    assert [(f.name, f.uav_id) for f in exp.flights] == [("uav1.csv", 1), ("uav2.csv", 2)]
    assert [tid for tid, _ in exp.targets] == [1, 2, 3] and exp.pilot_allocation == {1: (1, 2), 2: (3,)}


def _bad_manifest(folder, text):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "manifest.yaml").write_text(text)
    return folder / "manifest.yaml"


def test_manifest_path_escaping_folder(tmp_path):
    m = _bad_manifest(tmp_path / "e", "flights:\n  - {file: ../../etc/passwd, uav: 1}\n")
    with pytest.raises(ManifestError, match=r"flights\[0\].file: '../../etc/passwd' escapes the experiment folder"):
        load_manifest(m)
    m = _bad_manifest(tmp_path / "f", "flights:\n  - {file: /etc/passwd, uav: 1}\n")
    with pytest.raises(ManifestError, match="absolute path"):
        load_manifest(m)


def test_manifest_missing_file(tmp_path):
    m = _bad_manifest(tmp_path / "e", "flights:\n  - {file: uav1.csv, uav: 1}\n  - {file: gone.csv, uav: 2}\n")
    (tmp_path / "e" / "uav1.csv").write_text("x")
    with pytest.raises(ManifestError, match=r"flights\[1\].file: 'gone.csv' does not exist"):
        load_manifest(m)


def test_manifest_malformed_yaml(tmp_path):
    m = _bad_manifest(tmp_path / "e", "flights:\n  - {file: uav1.csv, uav: 1\n  depot: [\n")
    with pytest.raises(ManifestError, match=r"manifest.yaml: line \d+, column \d+: malformed YAML"):
        load_manifest(m)


def test_manifest_bad_keys(tmp_path):
    (tmp_path / "e").mkdir()
    (tmp_path / "e" / "a.csv").write_text("x")
    for text, match in [("flights: [{file: a.csv, uav: 1}]\ntargetz: []\n", "targetz: unknown key"),
                        ("flights: [{file: a.csv, uav: 0}]\n", r"flights\[0\].uav: got 0"),
                        ("flights: [{file: a.csv}]\ntargets: [{id: 1, x: 1}]\n", r"targets\[0\]: got keys"),
                        ("flights: [{file: a.csv, uav: 1}]\npilot_allocation: {1: [4]}\n", "target 4 is not")]:
        with pytest.raises(ManifestError, match=match):
            load_manifest(_bad_manifest(tmp_path / "e", text))


def test_folder_without_manifest_is_one_experiment_per_log(tmp_path):
    d = tmp_path / "loose"
    d.mkdir()
    t, pos, vel, yaw = W.circle(duration=3.0)
    W.write_airdata(d / "a.csv", t, pos, vel, yaw)
    W.write_tum(d / "b.txt", t, pos, yaw)
    (d / "notes.md").write_text("not a log")
    exps = discover_experiments(tmp_path)
    assert [(e.experiment_id, len(e.flights)) for e in exps] == [("loose/a", 1), ("loose/b", 1)]


def _hashes(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_ingest_batch_with_a_bad_file(tmp_path):
    root = tmp_path / "flights"
    exp = _experiment(root / "exp1")
    (exp / "uav3.csv").write_bytes(b"\x00\x01binary" * 50)
    man = yaml.safe_load((exp / "manifest.yaml").read_text())
    man["flights"].append({"file": "uav3.csv", "uav": 3})
    (exp / "manifest.yaml").write_text(yaml.safe_dump(man))
    _bad_manifest(root / "exp2", "flights: [{file: ../../etc/passwd, uav: 1}]\n")
    before = _hashes(root)
    res = ingest_experiments(discover_experiments(root), IngestConfig(), base=tmp_path)
    assert _hashes(root) == before  # raw files are never modified
    rep = {r.file: r for r in res.report}
    assert rep["flights/exp1/uav1.csv"].status == "ok" and rep["flights/exp1/uav2.csv"].status == "ok"
    assert rep["flights/exp1/uav1.csv"].n_invalid_rows == 5
    assert rep["flights/exp1/uav3.csv"].status == "rejected" and "binary" in rep["flights/exp1/uav3.csv"].reason
    assert rep["flights/exp1/uav3.csv"].reason.startswith("flights/exp1/uav3.csv: ")  # relative: reproducible
    assert "escapes the experiment folder" in rep["flights/exp2/manifest.yaml"].reason
    fl = res.tables["flights"]
    assert fl.filter(pl.col("status") == "ok").height == 2 and fl.filter(pl.col("status") == "rejected").height == 1
    # every table validates against its schema and round-trips
    for name, df in res.tables.items():
        write_table(df, tmp_path / f"{name}.parquet", name)
        assert read_table(tmp_path / f"{name}.parquet", name).height == df.height
    # visits: each UAV stops at its targets in order
    v = res.tables["visits"].sort("flight_id", "t_arrive")
    assert v.filter(pl.col("uav_id") == 1)["target_id"].to_list() == [1, 2]
    assert v.filter(pl.col("uav_id") == 2)["target_id"].to_list() == [3]
    assert res.tables["pilot_plans"].height == 3
    # both flights share the experiment origin: pads 0.6 m apart in one frame (uav1 has moved 0.25 m toward
    # target 1 by its first fix at t = 0.5 s)
    s = res.tables["samples"].filter("valid")
    first = s.group_by("flight_id").agg(pl.col("x").first()).sort("flight_id")["x"].to_list()
    assert first == pytest.approx([0.25, 0.6], abs=1e-3)
    with pytest.raises((FlightLogError, ManifestError)):
        ingest_experiments(discover_experiments(root), IngestConfig(strict=True), base=tmp_path)


def test_ingest_is_deterministic(tmp_path):
    root = tmp_path / "flights"
    _experiment(root / "exp1")
    outs = []
    for k in range(2):
        res = ingest_experiments(discover_experiments(root), IngestConfig(), base=tmp_path)
        p = tmp_path / f"samples{k}.parquet"
        write_table(res.tables["samples"], p, "samples")
        outs.append(p.read_bytes())
    assert outs[0] == outs[1]


def test_dwell_detection_and_clustering_without_targets(tmp_path):
    root = tmp_path / "flights"
    _experiment(root / "exp1", with_targets=False)
    res = ingest_experiments(discover_experiments(root), IngestConfig(), base=tmp_path)
    tg = res.tables["exp_targets"].filter(pl.col("source") == "dwell").sort("target_id")
    assert tg.height == 3  # three stops, the depot excluded
    found = tg.select("x", "y").to_numpy()
    for p in TARGETS:
        assert np.min(np.hypot(*(found - p).T)) < 0.1
    v = res.tables["visits"]
    assert v.height == 3 and v["target_id"].n_unique() == 3


def test_radius_visits_overshoot_is_one_visit():
    # arrive, overshoot out of the radius for 1 s, come back, hover: one visit
    rate = 10
    x = np.concatenate([np.linspace(-3, 0.8, 60), np.full(10, 0.8), np.linspace(0.8, 0, 10), np.zeros(40)])
    t = np.arange(x.size) / rate
    vx = np.gradient(x, t)
    s = pl.DataFrame({"t": t, "x": x, "y": 0 * x, "vx": vx, "vy": 0 * x, "valid": np.ones(x.size, bool)})
    v = radius_visits(s, np.array([[0.0, 0.0]]), np.array([7]), VisitConfig(visit_radius=0.5), min_stay_s=1.0)
    assert v.height == 1 and v["target_id"][0] == 7
    # a fly-through at cruise speed is not a visit
    x2 = np.linspace(-3, 3, 61)
    s2 = s.head(61).with_columns(x=pl.Series(x2), vx=pl.lit(1.0))
    assert radius_visits(s2, np.array([[0.0, 0.0]]), np.array([7]), VisitConfig(), min_stay_s=1.0).height == 0


def test_cluster_dwells_labels():
    pts = np.array([[0, 0], [5, 5], [0.2, 0.1], [5.1, 4.9], [9, 0]])
    lab = cluster_dwells(pts, VisitConfig(cluster_radius=1.0))
    assert lab.tolist() == [0, 1, 0, 1, 2]
    assert dwell_points(pl.DataFrame({"t": [], "x": [], "y": [], "vx": [], "vy": [], "valid": []},
                                     schema={"t": pl.Float64, "x": pl.Float64, "y": pl.Float64, "vx": pl.Float64,
                                             "vy": pl.Float64, "valid": pl.Boolean}), VisitConfig()).height == 0


def test_origin_comes_from_the_first_readable_flight_when_an_earlier_one_is_rejected(tmp_path):
    """No manifest origin, the experiment's first log unreadable: the origin is the next log's first fix, the
    bad one is reported (typed entry, relative path), nothing crashes."""
    exp = tmp_path / "flights" / "e"
    exp.mkdir(parents=True)
    (exp / "a_bad.csv").write_bytes(b"\x00\x01 not a log\n")
    t, pos, vel, yaw = W.circle(duration=20.0)
    W.write_airdata(exp / "b_good.csv", t, pos, vel, yaw, n_nofix=4)
    (exp / "manifest.yaml").write_text(yaml.safe_dump({"flights": [{"file": "a_bad.csv", "uav": 1},
                                                                   {"file": "b_good.csv", "uav": 2}]}))
    res = ingest_experiments(discover_experiments(tmp_path / "flights"), IngestConfig(), base=tmp_path)
    bad, good = sorted(res.report, key=lambda r: r.file)
    assert bad.status == "rejected" and bad.file == "flights/e/a_bad.csv" and bad.reason.startswith(bad.file)
    assert good.status == "ok" and good.n_raw_rows is not None and res.n_rejected == 1
    assert good.as_dict()["flight_id"] == "e/b_good.csv"
    fl = res.tables["flights"].filter(pl.col("status") == "ok")
    assert fl.height == 1 and fl["origin_lat"][0] == pytest.approx(W.ORIGIN[0], abs=1e-3)


def test_cluster_dwells_per_component_equals_one_global_linkage():
    from scipy.cluster.hierarchy import fcluster, linkage

    rng = np.random.default_rng(4)
    for trial in range(40):
        centres = rng.uniform(0, 8, (int(rng.integers(1, 9)), 2))
        pts = centres[rng.integers(0, len(centres), int(rng.integers(2, 120)))] + rng.normal(0, 0.35, (1, 2))
        pts += rng.normal(0, float(rng.choice([0.05, 0.3, 0.6])), pts.shape)
        if trial % 4 == 0:
            pts[: pts.shape[0] // 2] = pts[0]  # exact duplicates (a flight repeated)
        got = cluster_dwells(pts, VisitConfig(cluster_radius=1.0))
        ref = fcluster(linkage(pts, method="complete"), t=1.0, criterion="distance")
        # the same partition (labels may be numbered differently)
        assert len(set(zip(got, ref))) == len(set(got)) == len(set(ref))
        _, first = np.unique(got, return_index=True)
        assert np.array_equal(np.sort(first), first[np.argsort(np.unique(got))])  # numbered by first appearance


def test_run_ingest_streams_flights_to_the_writer_with_the_in_memory_result(tmp_path):
    """run_ingest writes each flight's samples as it is read (one flight in memory); its five tables are the in-memory
    ingest's, byte for byte: manifest targets in the local frame, dwell-clustered targets, geodetic targets that wait
    for the origin of a later flight (the first one is unreadable), and geodetic targets no flight can place."""
    from pipeline.flightlogs.ingest import TABLES, output_paths, run_ingest

    root = tmp_path / "flights"
    _experiment(root / "exp1")
    _experiment(root / "exp2", with_targets=False)
    for name, good in (("exp3", True), ("exp4", False)):
        e = root / name
        e.mkdir()
        (e / "a_bad.csv").write_bytes(b"\x00\x01 not a log\n")
        flights = [{"file": "a_bad.csv", "uav": 1}]
        if good:
            W.write_airdata(e / "b.csv", *tour(TARGETS[:2]), n_nofix=5)
            flights.append({"file": "b.csv", "uav": 2})
        lat, lon, alt = pymap3d.enu2geodetic(*TARGETS[1], 1.0, *W.ORIGIN)   # target 2 of the tour
        (e / "manifest.yaml").write_text(yaml.safe_dump({"flights": flights, "targets": [
            {"id": 1, "lat": float(lat), "lon": float(lon), "alt": float(alt)}]}))
    exps = discover_experiments(root)
    mem = ingest_experiments(exps, IngestConfig(), base=tmp_path)
    ref = tmp_path / "ref"
    ref.mkdir()
    write_parts(mem.tables["samples"], ref / "samples")
    others = [n for n in TABLES if n != "samples"]
    for name in others:
        write_table(mem.tables[name], ref / f"{name}.parquet", name)
    out = tmp_path / "out"
    res = run_ingest([(root, "")], output_paths(out), out / "ingest.json", IngestConfig(), base=tmp_path)
    assert res.tables["samples"].height == 0 and res.n_samples == mem.n_samples > 0
    assert output_bytes(out / "samples") == output_bytes(ref / "samples")   # one part per accepted flight
    for name in others:
        assert (out / f"{name}.parquet").read_bytes() == (ref / f"{name}.parquet").read_bytes(), name
    v = res.tables["visits"]
    assert v.filter(pl.col("experiment_id") == "exp3")["target_id"].to_list() == [1]   # placed by b.csv's origin
    rejected = {r.file for r in res.report if r.status != "ok"}
    assert "flights/exp4/manifest.yaml" in rejected and "flights/exp3/manifest.yaml" not in rejected


def test_a_flight_rejected_after_its_first_blocks_leaves_no_rows(tmp_path):
    """A bad cell past the first 100k-row block: the blocks already canonicalised are dropped with the flight
    (nothing of it in samples or visits), the experiment's other flight is ingested whole."""
    from pipeline.flightlogs.blocks import BLOCK_ROWS
    from pipeline.flightlogs.ingest import output_paths, run_ingest

    root = tmp_path / "flights"
    exp = _experiment(root / "exp1")
    t, pos, vel, yaw = W.circle(duration=(BLOCK_ROWS + 20_000) / 10.0)
    f = W.write_airdata(exp / "uav3.csv", t, pos, vel, yaw)
    lines = f.read_bytes().splitlines(keepends=True)
    row = BLOCK_ROWS + 10_000
    cells = lines[row].split(b",")
    cells[2] = b"north"
    lines[row] = b",".join(cells)
    f.write_bytes(b"".join(lines))
    man = yaml.safe_load((exp / "manifest.yaml").read_text())
    man["flights"].append({"file": "uav3.csv", "uav": 3})
    (exp / "manifest.yaml").write_text(yaml.safe_dump(man))
    out = tmp_path / "out"
    res = run_ingest([(root, "")], output_paths(out), out / "ingest.json", IngestConfig(), base=tmp_path)
    bad = next(r for r in res.report if r.file.endswith("uav3.csv"))
    assert bad.status == "rejected" and f"line {row + 1}, column 'latitude'" in bad.reason
    s = read_table(out / "samples", "samples")
    assert sorted(s["flight_id"].unique().to_list()) == ["exp1/uav1.csv", "exp1/uav2.csv"]
    good = ingest_experiments(discover_experiments(root), IngestConfig(), base=tmp_path)
    assert s.equals(good.tables["samples"])
    write_parts(good.tables["samples"], tmp_path / "good")   # the bytes of never having written the bad flight
    assert output_bytes(out / "samples") == output_bytes(tmp_path / "good")
    assert "exp1/uav3.csv" not in read_table(out / "visits.parquet", "visits")["flight_id"].to_list()


def test_a_recording_gap_splits_a_dwell_and_short_pieces_are_dropped():
    """Take off at x = 0, fly to x = 5 (1 m/s), hover 5-15 s with no samples in 9-12 s, fly to x = 9, hover
    19-20 s, fly off: with t_dwell = 2 s the gap splits the hover into two dwells and the 1-s stop is none."""
    t = np.round(np.arange(0, 30, 0.1), 1)
    t = t[(t < 9) | (t >= 12)]
    hover = ((t >= 5) & (t < 15)) | ((t >= 19) & (t < 20))
    vx = np.where(hover, 0.0, 1.0)
    x = np.clip(t, 0, 5) + np.clip(t - 15, 0, 4) + np.clip(t - 20, 0, None)
    s = pl.DataFrame({"t": t, "x": x, "y": 0 * x, "vx": vx, "vy": 0 * x, "valid": np.ones(t.size, bool)})
    d = dwell_points(s, VisitConfig(t_dwell=2.0, v_dwell=0.3, depot_radius=0.5)).sort("t_arrive")
    assert d["t_arrive"].to_list() == pytest.approx([5.0, 12.0])
    assert d["t_leave"].to_list() == pytest.approx([8.9, 14.9])
    assert d["x"].to_list() == pytest.approx([5.0, 5.0])


def test_cluster_means_are_the_numpy_means_and_do_not_depend_on_the_run():
    from pipeline.flightlogs.visits import cluster_means

    rng = np.random.default_rng(3)
    pts = rng.normal(size=(40_000, 2)) * 1e3
    lab = rng.integers(0, 7, len(pts))
    ids, means = cluster_means(pts, lab)
    assert ids.tolist() == list(range(7))
    for k in range(7):
        assert means[k].tolist() == [pts[lab == k, 0].mean(), pts[lab == k, 1].mean()]
    runs = {cluster_means(pts, lab)[1].tobytes() for _ in range(10)}
    assert len(runs) == 1
