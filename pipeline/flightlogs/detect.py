"""Format detection from content (magic bytes, header line), not from the extension."""
from __future__ import annotations

import re
from pathlib import Path

from pipeline.errors import FlightLogError
from pipeline.flightlogs.binlogs import MCAP_MAGIC, ULOG_MAGIC
from pipeline.flightlogs.mavlogs import is_dataflash, is_tlog
from pipeline.flightlogs.tables import is_pose_table

__all__ = ["FORMATS", "detect_format"]

FORMATS = ("airdata", "dji_csv", "euroc", "tum", "mcap", "ulog", "tlog", "dataflash", "table")
_NUM = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf)$", re.I)


def detect_format(path: str | Path) -> str:
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(1 << 16)
    except IsADirectoryError:
        raise FlightLogError(f"{path}: is a directory, expected a flight-log file") from None
    except OSError as e:
        raise FlightLogError(f"{path}: cannot read ({e.strerror})") from None
    if not head:
        raise FlightLogError(f"{path}: empty file (0 bytes)")
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(ULOG_MAGIC):
        return "ulog"
    if is_dataflash(head):
        return "dataflash"
    if is_tlog(head):
        return "tlog"
    if b"\x00" in head:
        nul = head.index(b"\0")
        raise FlightLogError(f"{path}: byte {nul}: binary content without a known magic number "
                             f"(expected a text log, an MCAP, a ULog, a MAVLink telemetry log or a DataFlash file; "
                             f"extension {path.suffix!r} is not used)")
    cut = head if len(head) < (1 << 16) else head[: head.rfind(b"\n") + 1] or head
    try:
        text = cut.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise FlightLogError(f"{path}: byte {e.start}: not UTF-8 text and no known binary magic number") from None
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines:
        raise FlightLogError(f"{path}: empty file (only whitespace)")
    first = lines[0]
    if "time(millisecond)" in first:
        return "airdata"
    if "OSD.latitude" in first or "CUSTOM.updateTime" in first:
        return "dji_csv"
    if first.lstrip("#").strip().startswith("timestamp") and "p_RS_R_x" in first:
        return "euroc"
    data = [ln for ln in lines if not ln.lstrip().startswith("#")]
    if all(ln.lstrip().startswith("#") for ln in lines) and path.suffix.lower() in (".txt", ".tum"):
        return "tum"
    if data:
        tok = data[0].split()
        if len(tok) == 8 and all(_NUM.match(x) for x in tok):
            return "tum"
    if is_pose_table(lines):
        return "table"
    raise FlightLogError(f"{path}: line 1: unrecognised log format (header {first[:80]!r}); expected an AirData CSV "
                         "(time(millisecond),...), a DJI verbose CSV (CUSTOM.updateTime, OSD.latitude,...), EuRoC "
                         "(#timestamp, p_RS_R_x [m],...), TUM (8 numbers per line), a pose table (a header with a "
                         "time column and x, y, z), MCAP, ULog, MAVLink tlog or DataFlash")
