"""Bounded-memory reading of a large table (issue 11 §4): row batches that never split a group, and one
column at a time.

A stage that reduces a table group by group (a mission's windows, a UAV's letters) reads it with
:func:`key_batches` and holds one batch; a digest over whole columns reads them one at a time with :func:`row_batches`.
Both check each file's schema as :func:`pipeline.io.read_table` does and validate every batch they yield (types,
nulls), so what they return equals slices of ``read_table(path, name)``.
"""
from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq

from pipeline.errors import SchemaError
from pipeline.io import PARQUET_OPTIONS, atomic_path, scan_table, table_parts
from pipeline.reduce import group_reduce
from pipeline.schemas import schema, validate

__all__ = ["key_batches", "row_batches", "n_rows", "TableWriter", "GroupSpill", "BATCH_ROWS"]

BATCH_ROWS = 1 << 20   # rows read at a time (~100 MB of a segments batch)


def _files(path: str | Path, name: str) -> list[Path]:
    scan_table(path, name)   # the not-found / version / schema checks of read_table, without reading data
    path = Path(path)
    return table_parts(path) if path.is_dir() else [path]


def _batches(path, name: str, columns: Sequence[str], batch_rows: int) -> Iterator[tuple[str, int, pl.DataFrame]]:
    full = schema(name)
    sub = pa.schema([full.field(c) for c in columns], metadata=full.metadata)
    for f in _files(path, name):
        start = 0
        pf = pq.ParquetFile(f)
        # a row group at a time: ParquetFile.iter_batches keeps buffers in the Arrow pool as it goes (+660 MB
        # over the 35 row groups of the 100k run's features), read_row_group frees each group (flat)
        for g in range(pf.num_row_groups):
            group = pf.read_row_group(g, columns=list(columns))
            for a in range(0, group.num_rows, batch_rows):
                t = validate(group.slice(a, batch_rows), sub, where=f"{f} (rows from {start})")
                yield str(f), start, pl.from_arrow(t)
                start += t.num_rows


def row_batches(path: str | Path, name: str, columns: Sequence[str] | None = None,
                batch_rows: int = BATCH_ROWS) -> Iterator[pl.DataFrame]:
    """Table ``name`` at ``path`` (a file or a partitioned folder) ``batch_rows`` rows at a time, in order."""
    for _, _, df in _batches(path, name, list(columns or schema(name).names), batch_rows):
        yield df


def key_batches(path: str | Path, name: str, key: str, columns: Sequence[str] | None = None,
                batch_rows: int = BATCH_ROWS) -> Iterator[pl.DataFrame]:
    """Batches of table ``name`` at ``path`` (a file or a partitioned folder), in file order, each holding
    whole groups of ``key`` — every row of a key value is in one batch — and about ``batch_rows`` rows (more
    when one group is larger). ``columns``: a projection (default: every column of the schema).

    The rows of one key value must be contiguous in the table (as the stages write them: sorted by
    mission); a value that reappears after its run ended raises :class:`SchemaError` naming the file and
    the row, since reducing such a table group by group would be wrong."""
    columns = list(columns or schema(name).names)
    if key not in columns:
        columns.append(key)
    done: set = set()          # key values whose rows have ended
    carry: pl.DataFrame | None = None   # the last group read so far (it may go on in the next batch)
    ready: pl.DataFrame | None = None   # whole groups, yielded when the next batch shows more rows follow
    for f, start, df in _batches(path, name, columns, batch_rows):
        n_carry = 0 if carry is None else carry.height
        if carry is not None:
            df = pl.concat([carry, df])
        k = df[key]
        run_rows = k.shift(1).ne_missing(k).fill_null(True).arg_true()
        runs = k.gather(run_rows).to_list()
        seen: set = set()
        for pos, v in zip(run_rows.to_list(), runs):
            if v in done or v in seen:
                raise SchemaError(f"{f}: table {name!r} row {start + pos - n_carry}: {key} {v!r} reappears after "
                                  f"its rows ended; the rows of one {key} must be contiguous")
            seen.add(v)
        cut = int(run_rows[-1])
        if cut:
            done.update(runs[:-1])
            if ready is not None:
                yield ready
            ready = df.slice(0, cut)
        carry = df.slice(cut)
    if carry is not None:   # the last group joins the last batch
        yield carry if ready is None else pl.concat([ready, carry])


def n_rows(path: str | Path, name: str) -> int:
    """Number of rows of table ``name`` at ``path`` (a file or a partitioned folder), from the Parquet footers."""
    return sum(pq.ParquetFile(f).metadata.num_rows for f in _files(path, name))


class TableWriter:
    """One Parquet file of table ``name`` written a batch at a time (bounded memory), atomically (a temporary
    file renamed onto ``path`` at a clean exit, removed on an error), in row groups of ``row_group_rows`` rows
    as :func:`pipeline.io.write_table` cuts them. Every batch is validated against the schema.

        with TableWriter(path, "segments") as w:
            for part in parts:
                w.write(features_of(part))
    """

    def __init__(self, path: str | Path, name: str, row_group_rows: int = 1 << 20):
        self.path, self.name, self.row_group_rows = Path(path), name, row_group_rows
        self.n_rows = 0
        self._buf: list[pa.Table] = []
        self._n_buf = 0

    def __enter__(self):
        self._ctx = atomic_path(self.path, ".parquet")
        tmp = self._ctx.__enter__()
        self._writer = pq.ParquetWriter(tmp, schema(self.name), **PARQUET_OPTIONS)
        return self

    def write(self, data: pl.DataFrame | pa.Table) -> None:
        t = validate(data.to_arrow() if isinstance(data, pl.DataFrame) else data, self.name,
                     where=f"{self.path} (rows from {self.n_rows})")
        self.n_rows += t.num_rows
        self._buf.append(t)
        self._n_buf += t.num_rows
        while self._n_buf >= self.row_group_rows:
            self._flush(self.row_group_rows)

    def _flush(self, n: int) -> None:
        t = pa.concat_tables(self._buf)
        self._writer.write_table(t.slice(0, n), row_group_size=n)
        rest = t.slice(n)
        self._buf, self._n_buf = [rest], rest.num_rows

    def __exit__(self, *exc):
        try:
            if exc[0] is None:
                if self._n_buf:
                    self._flush(self._n_buf)
                elif not self.n_rows:   # an empty table still has its schema
                    self._writer.write_table(schema(self.name).empty_table())
            self._writer.close()
        except BaseException as e:
            self._ctx.__exit__(type(e), e, e.__traceback__)
            raise
        return self._ctx.__exit__(*exc)


class GroupSpill:
    """Per-group mean / std / count of float columns over more rows than memory holds, bit for bit as
    :func:`pipeline.reduce.group_reduce` over the whole table gives them.

    :meth:`add` appends each group's non-null values of each column, in row order, to a temporary file per
    (group, column); :meth:`reduce` reads one group's values at a time and reduces them with ``group_reduce``
    (whose result for a group depends only on that group's values in order, not on where the group sits in
    the array). Memory is one batch plus the largest group of one column; disk is 8 bytes a value."""

    def __init__(self, key: str, columns: Sequence[str], directory: str | Path | None = None):
        import tempfile

        self.key, self.columns = key, list(columns)
        self._dir = tempfile.TemporaryDirectory(prefix="flyinf-spill-", dir=directory)
        self._keys: dict = {}   # key value -> file stem (insertion order: first seen)

    def add(self, df: pl.DataFrame) -> None:
        for (k,), g in df.select(self.key, *self.columns).group_by(self.key, maintain_order=True):
            stem = self._keys.setdefault(k, f"{self._dir.name}/{len(self._keys)}")
            for c in self.columns:
                v = g[c].drop_nulls().cast(pl.Float64).to_numpy()
                with open(f"{stem}.{self.columns.index(c)}", "ab") as fh:
                    v.tofile(fh)

    def reduce(self) -> pl.DataFrame:
        """``key, stat, n, mean, std`` (population std), a row per group and column that has values."""
        rows = []
        for k, stem in self._keys.items():
            for i, c in enumerate(self.columns):
                v = np.fromfile(f"{stem}.{i}", dtype=np.float64)
                if v.size:
                    g = group_reduce(pl.DataFrame({"value": v, "_k": np.zeros(v.size, np.int8)}), ["_k"],
                                     {"n": ("value", "count"), "mean": ("value", "mean"), "std": ("value", "std")})
                    rows.append({"key": k, "stat": c, "n": g["n"][0], "mean": g["mean"][0], "std": g["std"][0]})
        self._dir.cleanup()
        return pl.DataFrame(rows, schema_overrides={"stat": pl.Utf8, "n": pl.Int64, "mean": pl.Float64,
                                                    "std": pl.Float64}) if rows else pl.DataFrame(
            schema={"key": pl.Int64, "stat": pl.Utf8, "n": pl.Int64, "mean": pl.Float64, "std": pl.Float64})
