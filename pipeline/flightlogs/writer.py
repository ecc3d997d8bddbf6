"""The one writer of ``samples`` Parquet files (the ``ingest`` stage, ``flyinf ingest``), and the spill that holds
a flight's blocks until the flight is known to be good."""
from __future__ import annotations

import contextlib
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq

from pipeline.flightlogs.core import FlightMeta
from pipeline.io import atomic_path
from pipeline.schemas import polars_schema, schema, validate

__all__ = ["SamplesWriter", "FlightSpill", "ROW_GROUP"]

ROW_GROUP = 1 << 20


class SamplesWriter:
    """Atomic, schema-validated Parquet writer of ``samples`` (dictionary only for flight_id, byte-stream-split
    floats, LZ4 -- the same size as zstd level 1 on these byte-split floats for ~25 % less writer CPU).

    Rows are buffered into row groups of exactly ``row_group`` rows, so the bytes depend only on the rows
    written, not on how they were split into ``write`` calls (deterministic output for any block size). A row
    group is encoded by one background thread (pyarrow releases the GIL) while the caller goes on; row groups
    are written in order, and ``__exit__`` waits for them (an error is raised there or at the next write)."""

    def __init__(self, path: str | Path, row_group: int = ROW_GROUP):
        self.path = Path(path)
        self.schema = schema("samples")
        self.row_group = row_group
        self._stack = contextlib.ExitStack()
        self._writer = None
        self._pending: list[pa.Table] = []
        self._n_pending = 0
        self.n_rows = 0
        self._pool: ThreadPoolExecutor | None = None
        self._inflight = None   # the row group being encoded

    def __enter__(self) -> "SamplesWriter":
        tmp = self._stack.enter_context(atomic_path(self.path, ".parquet"))
        floats = [f.name for f in self.schema if f.type == pa.float64()]
        self._writer = self._stack.enter_context(pq.ParquetWriter(
            tmp, self.schema, compression="lz4", use_dictionary=["flight_id"],
            write_statistics=True, column_encoding={c: "BYTE_STREAM_SPLIT" for c in floats}))
        self._pool = self._stack.enter_context(ThreadPoolExecutor(max_workers=1))
        return self

    def write(self, data: pl.DataFrame | pa.Table) -> None:
        s, n = 0, (data.height if isinstance(data, pl.DataFrame) else data.num_rows)
        while s < n:  # converted and validated (cast) a row group at a time: bounded extra memory
            m = min(self.row_group - self._n_pending, n - s)
            part = data.slice(s, m)
            part = part.to_arrow() if isinstance(part, pl.DataFrame) else part
            self._pending.append(validate(part, self.schema, where=str(self.path)))
            self._n_pending += m
            s += m
            if self._n_pending >= self.row_group:
                self._flush(self.row_group)

    def _flush(self, n: int) -> None:
        buf = pa.concat_tables(self._pending) if len(self._pending) > 1 else self._pending[0]
        part, rest = buf.slice(0, n), buf.slice(n)
        self._wait()
        self._inflight = self._pool.submit(self._writer.write_table, part, row_group_size=n)
        self.n_rows += part.num_rows
        self._pending = [rest] if rest.num_rows else []
        self._n_pending = rest.num_rows

    def _wait(self) -> None:
        if self._inflight is not None:
            f, self._inflight = self._inflight, None
            f.result()

    def __exit__(self, *exc):
        if exc[0] is None:
            try:
                if self._n_pending:
                    self._flush(self._n_pending)
                self._wait()
                if self.n_rows == 0:  # an empty table still has a valid footer and schema
                    self._writer.write_table(self.schema.empty_table())
            except BaseException as e:
                if self._stack.__exit__(type(e), e, e.__traceback__):
                    return True
                raise
        else:
            try:
                self._wait()
            except Exception:
                pass  # the caller's error is the one to raise
        return self._stack.__exit__(*exc)


class FlightSpill:
    """One flight's grid blocks on their way from the canonicaliser (``read_log_into``'s ``emit``/``restart``) to a
    samples sink: spilled to an anonymous temporary Arrow IPC file, so memory holds a block rather than the flight,
    and a flight rejected half-way (a bad cell in block 50, a re-read as one block) leaves nothing behind."""

    def __init__(self):
        self._fh = None
        self._writer = None

    def add(self, table: pa.Table) -> None:
        if self._writer is None:
            self._fh = tempfile.TemporaryFile()
            self._writer = pa.ipc.new_stream(self._fh, table.schema)
        self._writer.write_table(table)

    def read_log(self, path: str | Path, format: str | None = None, **kw) -> FlightMeta:
        """``read_log_into`` into this spill (``kw``: its keywords); on an error nothing is kept and it is raised."""
        from pipeline.flightlogs.readers import read_log_into

        try:
            return read_log_into(path, self.add, self.discard, format, **kw)
        except BaseException:
            self.discard()
            raise

    def discard(self) -> None:
        if self._fh is not None:
            self._fh.close()
        self._fh = self._writer = None

    def replay(self, flight_id: str, write, keep: tuple[str, ...] = ()) -> pl.DataFrame:
        """Pass the flight's blocks, with their ``flight_id`` column, to ``write`` in order; return the ``keep``
        columns of its valid samples (copied, so each block is released as it goes)."""
        kept = []
        if self._writer is not None:
            self._writer.close()
            self._fh.seek(0)
            for batch in pa.ipc.open_stream(self._fh):
                tab = pa.Table.from_batches([batch])
                write(tab.add_column(0, "flight_id", pa.repeat(pa.scalar(flight_id, pa.string()), tab.num_rows)))
                if keep:
                    cols = list(dict.fromkeys((*keep, "valid")))
                    kept.append(pl.from_arrow(tab.select(cols)).filter(pl.col("valid")).select(keep))
            self.discard()
        sch = polars_schema("samples")
        return pl.concat(kept) if kept else pl.DataFrame(schema={k: sch[k] for k in keep})
