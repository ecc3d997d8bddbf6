"""Bounded-memory readers (pipeline/batches.py): key-aligned batches, column chunks, the group spill."""
from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from pipeline.batches import GroupSpill, key_batches, n_rows, row_batches
from pipeline.errors import SchemaError
from pipeline.io import TableParts, read_table, write_table
from pipeline.reduce import group_reduce
from pipeline.schemas import schema


def _segments(mission_sizes, seed=0) -> pl.DataFrame:
    rng = np.random.default_rng(seed)
    ids = np.repeat(np.arange(len(mission_sizes)), mission_sizes)
    n = len(ids)
    cols = {"source": ["sim"] * n, "mission_or_flight_id": [str(i) for i in ids],
            "uav_id": rng.integers(0, 3, n).astype(np.int32), "leg": np.ones(n, np.int32),
            "window": np.arange(n, dtype=np.int32), "t0": np.arange(n, dtype=float), "t1": np.arange(n) + 1.0,
            "v": rng.normal(10, 2, n), "psi_dot": rng.normal(0, 0.1, n),
            "kappa": np.where(rng.random(n) < 0.1, np.nan, rng.random(n)), "rho": rng.random(n),
            "d_obs_min": rng.random(n) * 100, "d_uav_min": rng.random(n) * 100, "v_z": np.zeros(n),
            "letter": rng.integers(0, 7, n).astype(np.int32)}
    df = pl.DataFrame(cols).with_columns(pl.col("kappa").fill_nan(None))
    return df.select(schema("segments").names)


@pytest.mark.parametrize("batch_rows", [1, 7, 64, 10_000])
def test_key_batches_never_split_a_mission_and_concatenate_to_the_table(tmp_path, batch_rows):
    seg = _segments([5, 1, 40, 3, 17, 2, 60, 9])
    path = write_table(seg, tmp_path / "segments.parquet", "segments")
    batches = list(key_batches(path, "segments", "mission_or_flight_id", batch_rows=batch_rows))
    assert pl.concat(batches).equals(read_table(path, "segments"))
    keys = [set(b["mission_or_flight_id"].to_list()) for b in batches]
    assert sum(map(len, keys)) == len(set().union(*keys)) == 8          # no mission in two batches
    if batch_rows >= 10_000:
        assert len(batches) == 1


def test_key_batches_read_a_partitioned_table_and_project(tmp_path):
    seg = _segments([4, 4, 4, 4, 4, 4], seed=1)
    with TableParts(tmp_path / "seg", "segments") as parts:   # a mission runs across the part boundary
        parts.write(seg.slice(0, 10))
        parts.write(seg.slice(10))
    batches = list(key_batches(tmp_path / "seg", "segments", "mission_or_flight_id", columns=["letter"],
                               batch_rows=3))
    assert [b.columns for b in batches][0] == ["letter", "mission_or_flight_id"]
    assert pl.concat(batches).equals(seg.select("letter", "mission_or_flight_id"))
    assert all(b["mission_or_flight_id"].n_unique() == len(set(b["mission_or_flight_id"])) for b in batches)


@pytest.mark.parametrize("batch_rows", [7, 1 << 20])
def test_key_batches_across_row_groups_and_the_row_of_a_bad_value(tmp_path, batch_rows):
    """Read a row group at a time: missions running across group boundaries stay whole, and an error in a
    later group is reported at its table row."""
    import pyarrow.parquet as pq

    from pipeline.batches import TableWriter

    seg = _segments([30, 40, 50, 13], seed=5)
    with TableWriter(tmp_path / "s.parquet", "segments", row_group_rows=25) as w:
        w.write(seg)
    assert pq.ParquetFile(tmp_path / "s.parquet").metadata.num_row_groups == 6
    batches = list(key_batches(tmp_path / "s.parquet", "segments", "mission_or_flight_id", batch_rows=batch_rows))
    assert pl.concat(batches).equals(seg)
    assert sum(b["mission_or_flight_id"].n_unique() for b in batches) == 4
    # mission 0 again at table row 110, in the fifth row group
    again = pl.concat([seg.slice(0, 110), seg.slice(0, 1), seg.slice(110)])
    with TableWriter(tmp_path / "b.parquet", "segments", row_group_rows=25) as w:
        w.write(again)
    with pytest.raises(SchemaError, match=r"b.parquet: table 'segments' row 110: mission_or_flight_id '0' reappears"):
        list(key_batches(tmp_path / "b.parquet", "segments", "mission_or_flight_id", batch_rows=batch_rows))


def test_a_mission_that_comes_back_is_a_typed_error_naming_file_and_row(tmp_path):
    seg = _segments([3, 3, 3])
    bad = pl.concat([seg.slice(0, 2), seg.slice(3, 3), seg.slice(2, 1), seg.slice(6)])   # mission 0 again at row 5
    path = write_table(bad, tmp_path / "segments.parquet", "segments")
    with pytest.raises(SchemaError, match=r"segments.parquet.*row 5: mission_or_flight_id '0' reappears"):
        list(key_batches(path, "segments", "mission_or_flight_id", batch_rows=2))


def test_key_batches_check_types_and_nulls_as_read_table_does(tmp_path):
    seg = _segments([3, 3]).with_columns(letter=pl.Series([1, 2, 3, 4, 5, 6], dtype=pl.Int32))
    path = tmp_path / "segments.parquet"
    write_table(seg, path, "segments")
    import pyarrow.parquet as pq

    t = pq.read_table(path)
    import pyarrow as pa

    bad = t.set_column(t.schema.get_field_index("uav_id"), "uav_id",
                       pa.array(t.column("uav_id").to_pylist()[:5] + [None], type=pa.int32()))
    pq.write_table(bad.replace_schema_metadata(t.schema.metadata), path)
    with pytest.raises(SchemaError, match="uav_id"):
        list(key_batches(path, "segments", "mission_or_flight_id"))


def test_one_column_a_batch_at_a_time_and_the_row_count(tmp_path):
    seg = _segments([50, 50, 50])
    path = write_table(seg, tmp_path / "segments.parquet", "segments")
    assert n_rows(path, "segments") == 150
    for c in ("kappa", "mission_or_flight_id"):
        chunks = [df[c] for df in row_batches(path, "segments", [c], batch_rows=16)]
        assert len(chunks) > 1 and pl.concat(chunks).equals(seg[c])


def test_group_spill_equals_group_reduce_bit_for_bit(tmp_path):
    seg = _segments([300, 1000, 7, 2500], seed=3).with_columns(pl.col("v") * 1e3)
    spill = GroupSpill("letter", ["v", "kappa", "rho"], directory=tmp_path)
    for b in key_batches_of(seg, 333):
        spill.add(b)
    got = spill.reduce().sort("key", "stat")
    for c in ("v", "kappa", "rho"):
        want = group_reduce(seg.select("letter", c).drop_nulls(c), ["letter"],
                            {"n": (c, "count"), "mean": (c, "mean"), "std": (c, "std")})
        g = got.filter(pl.col("stat") == c).sort("key")
        assert g["key"].to_list() == want["letter"].to_list()
        assert g["n"].to_list() == want["n"].to_list()
        assert g["mean"].to_numpy().tobytes() == want["mean"].to_numpy().tobytes()   # bit for bit
        assert g["std"].to_numpy().tobytes() == want["std"].to_numpy().tobytes()
    assert not list(tmp_path.iterdir())   # the spill files are gone


def key_batches_of(df: pl.DataFrame, n: int):
    return [df.slice(i, n) for i in range(0, df.height, n)]


def test_table_writer_writes_batches_as_one_table_in_row_groups(tmp_path):
    import pyarrow.parquet as pq

    from pipeline.batches import TableWriter, row_batches

    seg = _segments([30, 40, 50], seed=4)
    with TableWriter(tmp_path / "s.parquet", "segments", row_group_rows=25) as w:
        for i in range(0, seg.height, 17):
            w.write(seg.slice(i, 17))
    assert w.n_rows == seg.height and read_table(tmp_path / "s.parquet", "segments").equals(seg)
    assert [pq.ParquetFile(tmp_path / "s.parquet").metadata.row_group(i).num_rows for i in range(5)] == [25] * 4 + [20]
    assert pl.concat(list(row_batches(tmp_path / "s.parquet", "segments", batch_rows=10))).equals(seg)
    with TableWriter(tmp_path / "e.parquet", "segments"):
        pass
    assert read_table(tmp_path / "e.parquet", "segments").height == 0


def test_table_writer_leaves_nothing_on_an_error_and_keeps_the_old_file(tmp_path):
    from pipeline.batches import TableWriter

    seg = _segments([5, 5])
    path = write_table(seg, tmp_path / "s.parquet", "segments")
    with pytest.raises(SchemaError, match=r"s.parquet \(rows from 10\).*uav_id"):
        with TableWriter(path, "segments", row_group_rows=4) as w:
            w.write(seg)
            w.write(seg.with_columns(uav_id=pl.lit(None, dtype=pl.Int32)))
    assert read_table(path, "segments").equals(seg)
    assert [p.name for p in tmp_path.iterdir()] == ["s.parquet"]
