"""One canonicaliser: a log read in blocks of any size gives exactly what the whole file as one block gives,
for every text format (velocities from the log or derived), through read_log, and the samples writer's bytes do
not depend on how its rows arrive."""
from __future__ import annotations

import hashlib

import numpy as np
import polars as pl
import pytest

from pipeline.errors import FlightLogError
from pipeline.flightlogs import read_log
from pipeline.flightlogs.writer import SamplesWriter
from pipeline.io import read_table
from tests.flightlogs import writers as W


def _gappy_frame():
    t, pos, vel, yaw = W.circle(duration=120.0, period=20.0)  # yaw wraps several times
    keep = np.ones(t.size, bool)
    keep[300:340] = False          # a 4 s recording gap (> gap_s)
    keep[500:505] = False          # a 0.5 s gap (interpolated)
    df = W.airdata_frame(t[keep], pos[keep], vel[keep], yaw[keep], n_nofix=13)
    return pl.concat([df.slice(0, 700), df.slice(699, 1), df.slice(700)])  # one duplicate timestamp


def _same(a, b):
    assert a.samples.drop("yaw").equals(b.samples.drop("yaw"))
    d = a.samples["yaw"].to_numpy() - b.samples["yaw"].to_numpy()  # as angles: -pi and pi - 1 ulp agree
    np.testing.assert_allclose(np.angle(np.exp(1j * d[~np.isnan(d)])), 0.0, atol=1e-12)
    assert a.samples["yaw"].is_null().equals(b.samples["yaw"].is_null())
    for k in ("format", "n_raw_rows", "n_invalid_rows", "n_duplicate_rows", "n_backwards_rows", "n_rows_kept",
              "duration_s", "origin", "n_samples", "n_valid_samples", "t0_utc", "warnings"):
        assert getattr(a.meta, k) == getattr(b.meta, k), k


@pytest.mark.parametrize("block", [20, 77, 10**6])
def test_airdata_blocks_equal_one_block(tmp_path, block):
    f = tmp_path / "gappy.csv"
    _gappy_frame().write_csv(f)
    whole = read_log(f, block_rows=None)
    got = read_log(f, block_rows=block)
    _same(got, whole)
    assert got.meta.n_duplicate_rows == 1 and got.meta.n_invalid_rows == 13
    assert got.samples.schema == whole.samples.schema


@pytest.mark.parametrize("asl", [True, False])
@pytest.mark.parametrize("block", [30, 10**6])
def test_airdata_off_grid_blocks(tmp_path, asl, block):
    t, pos, vel, yaw = W.circle(duration=90.0, period=15.0)
    t = t + np.random.default_rng(0).uniform(0.0, 0.04, t.size)  # jittered stamps: interpolated, not copied
    keep = np.ones(t.size, bool)
    keep[400:430] = False  # a gap longer than gap_s
    df = W.airdata_frame(t[keep], pos[keep], vel[keep], yaw[keep], n_nofix=7)
    if asl:
        df = df.with_columns((pl.col("height_above_takeoff(feet)") + 55.0).alias("altitude_above_seaLevel(feet)"))
    f = tmp_path / "j.csv"
    df.write_csv(f)
    _same(read_log(f, block_rows=block), read_log(f, block_rows=None))
    if asl:  # the sea-level reference of take-off is the origin altitude
        assert read_log(f, block_rows=block).meta.origin[2] == pytest.approx(55.0 * W.FT)


def test_airdata_without_velocity_columns_derives_them_over_block_boundaries(tmp_path):
    df = _gappy_frame().drop([c for c in _gappy_frame().columns if "Speed" in c])
    f = tmp_path / "novel.csv"
    df.write_csv(f)
    whole = read_log(f, block_rows=None)
    _same(read_log(f, block_rows=15), whole)
    v = whole.samples.filter(pl.col("valid"))
    speed = np.hypot(v["vx"].to_numpy(), v["vy"].to_numpy())
    assert np.median(speed) == pytest.approx(2 * np.pi * 20 / 20, rel=0.02)  # radius 20 m, period 20 s


@pytest.mark.parametrize("fmt", ["dji", "euroc"])
def test_other_csv_formats_in_blocks(tmp_path, fmt):
    t, pos, vel, yaw = W.circle(duration=60.0)
    f = (W.write_dji if fmt == "dji" else W.write_euroc)(tmp_path / f"{fmt}.csv", t, pos, vel, yaw)
    whole = read_log(f, block_rows=None)
    _same(read_log(f, block_rows=25), whole)
    x = whole.samples["x"].to_numpy()
    np.testing.assert_allclose(x - x[0], pos[:, 0] - pos[0, 0], atol=1e-2)  # DJI: about its first fix


def test_backwards_rows_sort_within_a_block_or_restart_as_one_block(tmp_path):
    t, pos, vel, yaw = W.circle(duration=30.0)
    t2 = t.copy()
    t2[10], t2[11] = t[11], t[10]   # within the first block
    t2[239], t2[240] = t[240], t[239]  # across blocks 7 and 8 at block_rows=30: re-read as one block
    f = W.write_airdata(tmp_path / "b.csv", t2, pos, vel, yaw)
    whole = read_log(f, block_rows=None)
    assert whole.meta.n_backwards_rows == 2 and "2 backwards timestamps sorted" in whole.meta.warnings[0]
    for block in (30, 10**6):
        _same(read_log(f, block_rows=block), whole)
    assert whole.samples["t"].is_sorted()


def test_too_many_backwards_rows_is_a_typed_error(tmp_path):
    t, pos, vel, yaw = W.circle(duration=30.0)
    f = W.write_airdata(tmp_path / "r.csv", t[::-1].copy(), pos, vel, yaw)
    with pytest.raises(FlightLogError, match=r"r\.csv: line 3: timestamp .* goes backwards"):
        read_log(f, block_rows=20)


def test_bad_cell_in_a_later_block_names_its_line(tmp_path):
    t, pos, vel, yaw = W.circle(duration=30.0)
    f = W.write_airdata(tmp_path / "a.csv", t, pos, vel, yaw)
    lines = f.read_text().splitlines(keepends=True)
    cells = lines[200].split(",")
    cells[3] = "east"
    lines[200] = ",".join(cells)
    f.write_text("".join(lines))
    with pytest.raises(FlightLogError, match=r"line 201, column 'longitude': 'east' is not a number"):
        read_log(f, block_rows=40)


def test_experiment_origin_is_used_in_every_block(tmp_path):
    f = tmp_path / "gappy.csv"
    _gappy_frame().write_csv(f)
    o = (W.ORIGIN[0] + 1e-4, W.ORIGIN[1], W.ORIGIN[2] + 2.0)
    got = read_log(f, origin=o, flight_id="a", block_rows=50)
    _same(got, read_log(f, origin=o, flight_id="a", block_rows=None))
    assert got.meta.origin == o and set(got.samples["flight_id"]) == {"a"}
    ref = read_log(f)  # about its own first fix: the same flight shifted by the offset between the origins
    import pymap3d
    want = list(pymap3d.geodetic2enu(*ref.meta.origin, *o))
    want[2] = 0.0  # heights above take-off: the take-off is placed at the origin's altitude
    for k, w in zip("xyz", want):
        d = got.samples.filter(pl.col("valid"))[k].to_numpy() - ref.samples.filter(pl.col("valid"))[k].to_numpy()
        np.testing.assert_allclose(d, w, atol=1e-3)


def _digest(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_writer_bytes_do_not_depend_on_how_rows_arrive(tmp_path):
    f = tmp_path / "gappy.csv"
    _gappy_frame().write_csv(f)
    s = read_log(f).samples
    s = pl.concat([s, s.with_columns(pl.lit("other").alias("flight_id"))])
    outs = []
    for k, cuts in enumerate([[], [1], [17, 500, 1203], list(range(0, s.height, 97))]):
        out = tmp_path / f"s{k}.parquet"
        with SamplesWriter(out, row_group=1000) as w:
            for a, b in zip([0] + cuts, cuts + [s.height]):
                w.write(s.slice(a, b - a))
        outs.append(_digest(out))
        assert read_table(out, "samples").equals(s)
    assert len(set(outs)) == 1


@pytest.mark.parametrize("b_rows", [200, 1000])   # B still buffered / B partly encoded already (rewrite at exit)
def test_writer_rollback_gives_the_bytes_of_never_writing_the_rows(tmp_path, b_rows):
    f = tmp_path / "gappy.csv"
    _gappy_frame().write_csv(f)
    s = read_log(f).samples                                              # 1201 rows
    s = pl.concat([s, s.with_columns(pl.lit("b").alias("flight_id")), s.with_columns(pl.lit("c").alias("flight_id"))])
    a, b, c = s.slice(0, 700), s.slice(700, b_rows), s.slice(1800, 1500)
    assert b.height == b_rows
    with SamplesWriter(tmp_path / "direct.parquet", row_group=1000) as w:
        w.write(a)
        w.write(c)
    with SamplesWriter(tmp_path / "rolled.parquet", row_group=1000) as w:
        w.write(a)
        m = w.mark()
        for k in range(0, b.height, 400):
            w.write(b.slice(k, 400))
        w.rollback(m)
        w.rollback(w.mark())                 # nothing since: no-op
        assert w.n_rows == a.height
        w.write(c)
        assert w.n_rows == a.height + c.height
    assert _digest(tmp_path / "rolled.parquet") == _digest(tmp_path / "direct.parquet")
    assert not list(tmp_path.glob(".rolled.parquet*"))   # no temporary file left


def test_writer_rollback_of_every_row_leaves_a_valid_empty_table(tmp_path):
    f = tmp_path / "gappy.csv"
    _gappy_frame().write_csv(f)
    s = read_log(f).samples
    with SamplesWriter(tmp_path / "s.parquet", row_group=500) as w:
        w.write(s)
        w.rollback(0)
    assert read_table(tmp_path / "s.parquet", "samples").height == 0


def test_writer_leaves_nothing_on_error(tmp_path):
    out = tmp_path / "s.parquet"
    with pytest.raises(RuntimeError):
        with SamplesWriter(out) as w:
            w.write(read_log(W.write_airdata(tmp_path / "a.csv", *W.circle(duration=5.0))).samples)
            raise RuntimeError("boom")
    assert not out.exists() and not list(tmp_path.glob(".s.parquet*"))


def _emitted(f, block, **kw):
    """read_log_into's blocks as a samples frame, and how often it asked to drop what it had emitted."""
    import pyarrow as pa

    from pipeline.flightlogs.readers import read_log_into

    got, restarts = [], []
    meta = read_log_into(f, got.append, lambda: (restarts.append(1), got.clear()), block_rows=block,
                         flight_id="x", **kw)
    tab = pa.concat_tables(got)
    tab = tab.add_column(0, "flight_id", pa.repeat(pa.scalar("x", pa.string()), tab.num_rows))
    return pl.from_arrow(tab), meta, len(restarts)


def test_read_log_into_emits_exactly_read_logs_samples(tmp_path):
    """The streaming consumer's blocks (the ingest stage) are read_log's samples: in blocks, after a re-read as one
    block (the emitted blocks are dropped first), and for a log whose velocities are derived over the whole grid."""
    f = tmp_path / "gappy.csv"
    _gappy_frame().write_csv(f)
    t, pos, vel, yaw = W.circle(duration=30.0)
    t2 = t.copy()
    t2[239], t2[240] = t[240], t[239]   # reaches back across blocks of 30 rows: Restart
    b = W.write_airdata(tmp_path / "b.csv", t2, pos, vel, yaw)
    d = tmp_path / "novel.csv"
    _gappy_frame().drop([c for c in _gappy_frame().columns if "Speed" in c]).write_csv(d)
    for path, block, n_restart in ((f, 77, 0), (b, 30, 1), (d, 15, 0)):
        ref = read_log(path, block_rows=block, flight_id="x")
        df, meta, restarts = _emitted(path, block)
        assert restarts == n_restart, path.name
        assert df.equals(ref.samples), path.name
        assert meta == ref.meta
