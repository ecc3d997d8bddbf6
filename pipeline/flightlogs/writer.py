"""The one writer of ``samples`` Parquet files (the ``ingest`` stage, ``flyinf ingest``) and the one way a flight log
goes into it (``write_flight``: block by block, rolled back if the flight turns out bad)."""
from __future__ import annotations

import contextlib
import os
import shutil
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq

from pipeline.flightlogs.core import FlightMeta
from pipeline.io import TableParts, atomic_path
from pipeline.schemas import schema, validate

__all__ = ["SamplesWriter", "SamplesParts", "write_flight", "write_blocks", "link_or_copy", "ROW_GROUP"]

ROW_GROUP = 1 << 20


class SamplesWriter:
    """Atomic, schema-validated Parquet writer of ``samples`` (dictionary only for flight_id, byte-stream-split
    floats, LZ4 -- the same size as zstd level 1 on these byte-split floats for ~25 % less writer CPU).

    Rows are buffered into row groups of exactly ``row_group`` rows, so the bytes depend only on the rows
    written, not on how they were split into ``write`` calls (deterministic output for any block size). A row
    group is encoded by one background thread (pyarrow releases the GIL) while the caller goes on; row groups
    are written in order, and ``__exit__`` waits for them (an error is raised there or at the next write).

    Flights are written as they are read, before they are known to be good: ``mark()`` before a flight,
    ``rollback(mark)`` drops everything written since. Rows still buffered are simply dropped; when some were
    already encoded, their range is recorded and ``__exit__`` rewrites the file without them, so the result is
    byte for byte the file the kept rows alone would give (a slow path for a flight rejected after its first
    ``row_group`` rows; a file rejected in its first block never reaches it)."""

    def __init__(self, path: str | Path, row_group: int = ROW_GROUP, atomic: bool = True):
        self.path = Path(path)
        self.atomic = atomic   # False: written in place (removed on an error) -- inside a folder that is atomic
        self.schema = schema("samples")
        self.row_group = row_group
        self._stack = contextlib.ExitStack()
        self._tmp: Path | None = None
        self._writer = None
        self._pending: list[pa.Table] = []
        self._n_pending = 0
        self._encoded = 0                         # rows handed to the Parquet writer (dropped ones included)
        self._dropped: list[tuple[int, int]] = []  # [start, stop) ranges of encoded rows to leave out
        self._pool: ThreadPoolExecutor | None = None
        self._inflight = None   # the row group being encoded

    @property
    def n_rows(self) -> int:
        """Rows written and not rolled back."""
        return self._encoded + self._n_pending - sum(b - a for a, b in self._dropped)

    def __enter__(self) -> SamplesWriter:
        self._tmp = self._stack.enter_context(atomic_path(self.path, ".parquet") if self.atomic
                                              else _removed_on_error(self.path))
        self._writer = self._parquet_writer(self._tmp)
        return self

    def _parquet_writer(self, path: Path) -> pq.ParquetWriter:
        floats = [f.name for f in self.schema if f.type == pa.float64()]
        return pq.ParquetWriter(path, self.schema, compression="lz4", use_dictionary=["flight_id"],
                                write_statistics=True, column_encoding={c: "BYTE_STREAM_SPLIT" for c in floats})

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

    def mark(self) -> int:
        """The position of the next row written, for :meth:`rollback`."""
        return self._encoded + self._n_pending

    def rollback(self, mark: int) -> None:
        """Drop every row written since ``mark`` (from :meth:`mark`)."""
        if mark >= self._encoded + self._n_pending:
            return
        if mark < self._encoded:
            self._dropped.append((mark, self._encoded))
            mark = self._encoded
        keep = mark - self._encoded
        buf = pa.concat_tables(self._pending).slice(0, keep) if keep else None
        self._pending = [buf] if keep else []
        self._n_pending = keep

    def _flush(self, n: int, last: bool = False) -> None:
        buf = pa.concat_tables(self._pending) if len(self._pending) > 1 else self._pending[0]
        part, rest = buf.slice(0, n), buf.slice(n)
        self._wait()
        if last:   # nothing to overlap with: written here (a flight of one row group never starts the thread)
            self._writer.write_table(part, row_group_size=n)
        else:
            if self._pool is None:
                self._pool = self._stack.enter_context(ThreadPoolExecutor(max_workers=1))
            self._inflight = self._pool.submit(self._writer.write_table, part, row_group_size=n)
        self._encoded += part.num_rows
        self._pending = [rest] if rest.num_rows else []
        self._n_pending = rest.num_rows

    def _wait(self) -> None:
        if self._inflight is not None:
            f, self._inflight = self._inflight, None
            f.result()

    def _without_dropped(self) -> None:
        """Rewrite the temporary file without the dropped ranges (row groups re-cut: the bytes of a direct write)."""
        spec = self._tmp.with_name(self._tmp.name + ".spec")
        os.replace(self._tmp, spec)
        try:
            with SamplesWriter(self._tmp, self.row_group, atomic=self.atomic) as w:
                pos = 0
                for batch in pq.ParquetFile(spec).iter_batches(batch_size=self.row_group):
                    idx = np.arange(pos, pos + batch.num_rows)
                    pos += batch.num_rows
                    keep = np.ones(batch.num_rows, bool)
                    for a, b in self._dropped:
                        keep &= (idx < a) | (idx >= b)
                    if keep.any():
                        w.write(pa.Table.from_batches([batch]).filter(pa.array(keep)))
        finally:
            spec.unlink(missing_ok=True)

    def __exit__(self, *exc):
        if exc[0] is None:
            try:
                if self._n_pending:
                    self._flush(self._n_pending, last=True)
                self._wait()
                if self._encoded == 0:  # an empty table still has a valid footer and schema
                    self._writer.write_table(self.schema.empty_table())
                self._writer.close()
                if self._dropped:
                    self._without_dropped()
            except BaseException as e:
                self._close_quietly()
                if self._stack.__exit__(type(e), e, e.__traceback__):
                    return True
                raise
        else:
            self._close_quietly()
        return self._stack.__exit__(*exc)

    def _close_quietly(self) -> None:
        try:
            self._wait()
        except Exception:  # noqa: BLE001 -- cleanup after a failure must not mask it
            pass  # the caller's error is the one to raise
        with contextlib.suppress(Exception):
            self._writer.close()


@contextlib.contextmanager
def _removed_on_error(path: Path):
    try:
        yield path
    except BaseException:
        path.unlink(missing_ok=True)
        raise


def link_or_copy(src: str | Path, dst: str | Path) -> None:
    """``dst`` as a hard link to ``src`` (no bytes copied), or a copy where links are impossible (another file
    system, a file system without them)."""
    try:
        os.link(src, dst)
    except OSError:
        shutil.copyfile(src, dst)


class SamplesParts(TableParts):
    """The partitioned ``samples`` table the ``ingest`` stage writes (a :class:`pipeline.io.TableParts`): one part
    per accepted flight in ingest order, each a :class:`SamplesWriter` file (a folder without flights holds one
    empty part). A part is either written (:meth:`flight`) or taken whole from an earlier run's bytes
    (:meth:`add_part`, e.g. the ingest cache's copy): parts are per flight so an unchanged flight is linked,
    never re-encoded."""

    def __init__(self, path: str | Path, row_group: int = ROW_GROUP):
        super().__init__(path, "samples")
        self.row_group = row_group

    @contextlib.contextmanager
    def flight(self):
        """A :class:`SamplesWriter` for the next flight's part (mark/write/rollback as ``write_flight`` needs).
        The part is kept when the block ends normally with rows, else removed; an error propagates."""
        p = self.next_part()
        with SamplesWriter(p, self.row_group, atomic=False) as w:   # the folder is what is atomic
            yield w
        if w.n_rows:
            self.keep(p, w.n_rows)
        else:
            os.unlink(p)

    def add_part(self, src: str | Path, n_rows: int) -> None:
        """An existing part file (a flight's samples as :meth:`flight` wrote them) as the next part."""
        p = self.next_part()
        link_or_copy(src, p)
        self.keep(p, n_rows)

    def _write_empty(self) -> None:
        p = self.next_part()
        with SamplesWriter(p, self.row_group, atomic=False):
            pass
        self.keep(p, 0)


def write_flight(sink, path: str | Path, flight_id: str, format: str | None = None, observer=None,
                 **kw) -> FlightMeta:
    """Read one flight log block by block (``read_log_into``; ``kw``: its keywords) straight into ``sink`` (a
    :class:`SamplesWriter` or anything with its ``mark``/``write``/``rollback``), each block with its
    ``flight_id`` column, and to ``observer.add`` (e.g. a ``visits.VisitInput``) without it. A re-read as one
    block (``Restart``) or an error rolls back what the flight wrote (``observer.clear()``), so a flight rejected
    half-way leaves nothing; the error is raised. Returns the flight's meta."""
    from pipeline.flightlogs.readers import read_log_into

    mark = sink.mark()

    def emit(tab: pa.Table) -> None:
        write_blocks(sink, [tab], flight_id, observer)

    def restart() -> None:
        sink.rollback(mark)
        if observer is not None:
            observer.clear()

    try:
        return read_log_into(path, emit, restart, format, flight_id=flight_id, **kw)
    except BaseException:
        restart()
        raise


def write_blocks(sink, blocks, flight_id: str, observer=None) -> None:
    """A flight's grid blocks (``samples`` columns without ``flight_id``) into ``sink`` with their ``flight_id``
    column, and to ``observer.add`` as they are (what ``write_flight`` does with every block it reads)."""
    fid = pa.scalar(flight_id, pa.string())
    for tab in blocks:
        sink.write(tab.add_column(0, "flight_id", pa.repeat(fid, tab.num_rows)))
        if observer is not None:
            observer.add(tab)
