"""Block-wise CSV parsing: a text log's data rows in blocks, parsed by polars' streaming engine (a lazy CSV scan,
explicit dtypes, only the columns a reader needs) while the caller converts the previous block. A small file is
one block; ``block_rows=None`` makes any file one block."""
from __future__ import annotations

import queue
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import polars as pl

from pipeline.errors import FlightLogError

__all__ = ["BLOCK_ROWS", "csv_blocks"]

BLOCK_ROWS = 100_000   # rows per block (~34 MB of a 46-column AirData export)


def _scan(path: Path, names: list[str], dtypes: dict, skip: int, as_text: bool) -> pl.LazyFrame:
    sch = {n: (pl.String if as_text else dtypes.get(n, pl.String)) for n in names}
    return pl.scan_csv(path, schema=sch, has_header=False, skip_rows=1 + skip, truncate_ragged_lines=True,
                       missing_columns="insert").select(list(dtypes))


def _batches(path: Path, names: list[str], dtypes: dict, block_rows: int | None) -> Iterator[pl.DataFrame]:
    """Typed blocks; on a cell that does not parse, the rest of the file as text blocks (from the first row not
    yet yielded) so that the reader's conversion names the bad cell."""
    done = 0
    for as_text in (False, True):
        lf = _scan(path, names, dtypes, done, as_text)
        try:
            if block_rows is None:
                df = lf.collect()
                done += df.height
                yield df
            else:
                for df in lf.collect_batches(chunk_size=block_rows):
                    done += df.height
                    yield df
            return
        except pl.exceptions.ComputeError as e:
            if as_text:
                raise FlightLogError(f"{path}: cannot parse as CSV ({str(e).splitlines()[0]})") from None
        except (pl.exceptions.NoDataError, pl.exceptions.SchemaError, UnicodeDecodeError) as e:
            # SchemaError: the first row read has more fields than the header names
            raise FlightLogError(f"{path}: cannot parse as CSV ({str(e).splitlines()[0]})") from None


def _prefetch(it: Iterator, depth: int = 2) -> Iterator:
    """``it`` advanced in a background thread (polars parses without the GIL while the caller converts)."""
    q: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()
    end = object()

    def put(item) -> bool:  # False once the consumer has gone
        while not stop.is_set():
            try:
                q.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def run():
        try:
            for x in it:
                if not put((x, None)):
                    return
            put((end, None))
        except BaseException as e:  # noqa: BLE001 -- handed to the consumer
            put((end, e))

    th = threading.Thread(target=run, daemon=True, name="csv-blocks")
    th.start()
    try:
        while True:
            x, err = q.get()
            if x is end:
                if err is not None:
                    raise err
                return
            yield x
    finally:
        stop.set()
        th.join()


def csv_blocks(path: Path, names: list[str], dtypes: dict,
               block_rows: int | None = BLOCK_ROWS) -> Iterator[tuple[int, pl.DataFrame, bool]]:
    """(file line of the block's first row, parsed block, is_last) for the columns of ``dtypes`` of a CSV whose
    header fields are ``names`` (one row a line)."""
    it = _prefetch(_batches(path, names, dtypes, block_rows)) if block_rows is not None else \
        _batches(path, names, dtypes, block_rows)
    cur = next(it, None)
    line = 2
    while cur is not None:
        nxt = next(it, None)
        if nxt is None:
            cur = _without_blank_tail(cur)
        if cur.height or (nxt is None and line > 2):  # an empty last block only to say "last"
            yield line, cur, nxt is None
        line += cur.height
        cur = nxt


def _without_blank_tail(df: pl.DataFrame) -> pl.DataFrame:
    """The last block without the blank lines that end the file (as editors leave them): rows whose every
    cell is empty or whitespace. Blank lines inside the data are not dropped (their line is named)."""
    if df.height == 0:
        return df
    blank = pl.all_horizontal([(pl.col(c).is_null() | (pl.col(c).str.strip_chars() == "")) if df[c].dtype == pl.String
                               else pl.col(c).is_null() for c in df.columns])
    b = df.select(blank).to_series().to_numpy()
    if not b[-1]:
        return df
    keep = b.size - int(np.argmin(b[::-1])) if not b.all() else 0
    return df.head(keep)
