"""``read_log``: detect the format, read the log in blocks, canonicalise it with the one canonicaliser."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from pipeline.errors import FlightLogError
from pipeline.flightlogs.binlogs import read_mcap, read_ulog
from pipeline.flightlogs.blocks import BLOCK_ROWS
from pipeline.flightlogs.canon import Canonicaliser, Restart, feed_blocks
from pipeline.flightlogs.config import CanonConfig
from pipeline.flightlogs.core import Flight, FlightMeta, RawLog
from pipeline.flightlogs.csvlogs import Blocks, airdata_blocks, dji_csv_blocks, euroc_blocks, tum_blocks
from pipeline.flightlogs.detect import FORMATS, detect_format
from pipeline.flightlogs.mavlogs import read_dataflash, read_tlog
from pipeline.flightlogs.tables import TableSpec, read_pose_table

__all__ = ["iter_raw", "read_raw", "read_log", "read_log_into"]

_TEXT = {"airdata": airdata_blocks, "dji_csv": dji_csv_blocks, "euroc": euroc_blocks, "tum": tum_blocks}


def iter_raw(path: str | Path, format: str | None = None, *, mcap_topic: str | None = None,
             block_rows: int | None = BLOCK_ROWS, table: TableSpec | None = None) -> Blocks:
    """A log's raw rows in SI units as ``(RawLog block, is_last)`` in file order: CSV logs in blocks of
    ``block_rows`` rows (None: one block), TUM, MCAP, ULog, tlog, DataFlash and pose tables as one block.
    ``format`` overrides detection; ``table`` (a manifest's ``format: table`` entry) describes a pose table."""
    path = Path(path)
    if not path.is_file():
        raise FlightLogError(f"{path}: no such file")
    if format is not None and format not in FORMATS:
        raise FlightLogError(f"{path}: unknown format {format!r} (expected one of {', '.join(FORMATS)})")
    fmt = format or ("table" if table is not None else detect_format(path))
    if fmt == "table":
        return iter([(read_pose_table(path, table), True)])
    if fmt == "mcap":
        return iter([(read_mcap(path, topic=mcap_topic), True)])
    if fmt == "ulog":
        return iter([(read_ulog(path), True)])
    if fmt == "tlog":
        return iter([(read_tlog(path), True)])
    if fmt == "dataflash":
        return iter([(read_dataflash(path), True)])
    return _TEXT[fmt](path, block_rows)


def read_raw(path: str | Path, format: str | None = None, *, mcap_topic: str | None = None,
             table: TableSpec | None = None) -> RawLog:
    """The whole log's raw rows in SI arrays (no resampling), as one block."""
    ((raw, _),) = list(iter_raw(path, format, mcap_topic=mcap_topic, block_rows=None, table=table))
    return raw


def _canonicalised(path, format, config, origin, flight_id, mcap_topic, block_rows, emit=None,
                   restart=None, table=None) -> Canonicaliser:
    cfg = config or CanonConfig()
    if mcap_topic is not None:
        cfg = dataclasses.replace(cfg, mcap_topic=mcap_topic)

    def run(br):
        return feed_blocks(iter_raw(path, format, mcap_topic=cfg.mcap_topic, block_rows=br, table=table), path, cfg,
                           origin=origin, flight_id=flight_id, emit=emit)
    try:
        return run(block_rows)
    except Restart:
        if restart is not None:
            restart()
        return run(None)


def read_log(path: str | Path, format: str | None = None, *, config: CanonConfig | None = None,
             origin: tuple[float, float, float] | None = None, flight_id: str | None = None,
             mcap_topic: str | None = None, block_rows: int | None = BLOCK_ROWS,
             table: TableSpec | None = None) -> Flight:
    """Read and canonicalise one flight log -- the path every caller takes (the ``ingest`` stage, the CLI).

    Returns a :class:`Flight`: ``samples`` (polars, schema ``samples``: ENU metres about ``origin`` or the log's
    first fix, resampled at ``config.rate_hz``) and ``meta`` (:class:`FlightMeta`). A large text log is read
    and canonicalised in blocks (bounded working memory); a log that needs a whole-file view is read again as
    one block (see :mod:`pipeline.flightlogs.canon`). ``mcap_topic`` overrides ``config.mcap_topic``. Raises
    :class:`FlightLogError` naming the file and the row or column. ``table``: a pose table's manifest description
    (:class:`~pipeline.flightlogs.tables.TableSpec`: columns, vehicle group, time unit, frame)."""
    return _canonicalised(path, format, config, origin, flight_id, mcap_topic, block_rows, table=table).flight()


def read_log_into(path: str | Path, emit, restart, format: str | None = None, *, config: CanonConfig | None = None,
                  origin: tuple[float, float, float] | None = None, flight_id: str | None = None,
                  mcap_topic: str | None = None, block_rows: int | None = BLOCK_ROWS,
                  table: TableSpec | None = None) -> FlightMeta:
    """:func:`read_log` without holding the flight: each grid block (Arrow, ``samples`` columns without
    ``flight_id``) goes to ``emit`` as it is complete; ``restart()`` is called when the blocks emitted so far must
    be dropped because the file is read again as one block. The blocks are :func:`read_log`'s samples, in
    order. Returns the meta; on :class:`FlightLogError` the blocks emitted so far are not a flight."""
    can = _canonicalised(path, format, config, origin, flight_id, mcap_topic, block_rows, emit, restart, table)
    return can.finish()[1]
