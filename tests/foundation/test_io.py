import numpy as np
import polars as pl
import pyarrow.parquet as pq
import pytest

from pipeline.errors import SchemaError
from pipeline.io import atomic_path, read_npz, read_table, write_json, write_npz, write_table


def _targets(n=3):
    return pl.DataFrame({"mission_id": [0] * n, "target_id": list(range(1, n + 1)), "x": [1.0] * n,
                         "y": [2.0] * n, "z": [3.0] * n})


def test_roundtrip_and_exact_schema(tmp_path):
    p = write_table(_targets(), tmp_path / "t.parquet", "targets")
    meta = pq.read_schema(p).metadata
    assert meta[b"table"] == b"targets" and meta[b"schema_version"] == b"1"
    back = read_table(p, "targets")
    assert back["target_id"].dtype == pl.Int32 and back.shape == (3, 5)


def test_deterministic_bytes(tmp_path):
    a = write_table(_targets(), tmp_path / "a.parquet", "targets").read_bytes()
    b = write_table(_targets(), tmp_path / "b.parquet", "targets").read_bytes()
    assert a == b


def test_validation_errors_name_column_and_row(tmp_path):
    with pytest.raises(SchemaError, match="missing column 'z'"):
        write_table(_targets().drop("z"), tmp_path / "x.parquet", "targets")
    with pytest.raises(SchemaError, match="unexpected column 'w'"):
        write_table(_targets().with_columns(w=pl.lit(1)), tmp_path / "x.parquet", "targets")
    bad = _targets().with_columns(pl.when(pl.col("target_id") == 2).then(None).otherwise(pl.col("x")).alias("x"))
    with pytest.raises(SchemaError, match="column 'x' has a null at row 1"):
        write_table(bad, tmp_path / "x.parquet", "targets")
    assert not (tmp_path / "x.parquet").exists()


def test_reader_refuses_unknown_version(tmp_path):
    p = tmp_path / "t.parquet"
    pq.write_table(_targets().to_arrow(), p)  # no metadata
    with pytest.raises(SchemaError, match=r"rebuild it with `dvc repro scenarios`"):
        read_table(p, "targets")
    with pytest.raises(SchemaError, match="not found; build it with `dvc repro expert`"):
        read_table(tmp_path / "missing.parquet", "plans")


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.json"
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert not target.exists() and list(tmp_path.iterdir()) == []
    write_json({"a": np.int64(3), "b": np.float64(0.5)}, target)
    assert target.read_text().strip().startswith("{")


def test_npz_no_pickle(tmp_path):
    write_npz(tmp_path / "m.npz", a=np.arange(3))
    assert np.array_equal(read_npz(tmp_path / "m.npz")["a"], np.arange(3))
    with pytest.raises(TypeError, match="object arrays"):
        write_npz(tmp_path / "m2.npz", a=np.array([{"x": 1}], dtype=object))


def test_partitioned_table_atomic_write_read_scan_and_iterate(tmp_path):
    from pipeline.io import TableParts, iter_parts, scan_table, table_parts

    path = tmp_path / "t"
    a, b = _targets(2), _targets(3).with_columns(pl.lit(1, pl.Int64).alias("mission_id"))
    with TableParts(path, "targets") as parts:
        parts.write(a)
        parts.write(b)
        assert not path.exists()                        # only a temporary folder until the exit
    assert [p.name for p in table_parts(path)] == ["part-000000.parquet", "part-000001.parquet"]
    assert read_table(path, "targets").equals(pl.concat([read_table(p, "targets") for p in table_parts(path)]))
    assert [d.height for d in iter_parts(path, "targets")] == [2, 3]
    got = scan_table(path, "targets").filter(pl.col("mission_id") == 1).collect()
    assert got.equals(read_table(path, "targets").filter(pl.col("mission_id") == 1))

    with pytest.raises(RuntimeError):                   # an error: the previous folder stays, no temporary left
        with TableParts(path, "targets") as parts:
            parts.write(a)
            raise RuntimeError("boom")
    assert read_table(path, "targets").height == 5
    assert [p.name for p in tmp_path.iterdir()] == ["t"]

    (tmp_path / ".t.killed.tmpdir").mkdir()             # a killed run's leftover goes at the next write
    with TableParts(path, "targets"):
        pass                                            # no parts: one empty part keeps the schema
    assert read_table(path, "targets").height == 0 and [p.name for p in tmp_path.iterdir()] == ["t"]

    write_table(_targets(), tmp_path / "o.parquet", "targets")
    with pytest.raises(SchemaError, match="targets"):   # a part of another table is refused by both readers
        with TableParts(tmp_path / "bad", "obstacles"):
            pass
        scan_table(tmp_path / "bad", "targets")
    with pytest.raises(SchemaError, match="not found"):
        scan_table(tmp_path / "missing", "targets")
