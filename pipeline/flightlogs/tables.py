"""Pose tables from any lab: a text table with a header row naming a time column and x, y, z (and optionally a
quaternion, a yaw or velocities), comma, semicolon, tab or whitespace separated — what a motion-capture system or a
lab script writes. Detected from the header (:func:`is_pose_table`), or described by a manifest entry
(``format: table`` with ``columns``, ``group``, ``time_unit``, ``frame``: :class:`TableSpec`).

Wide multi-vehicle files put several vehicles side by side: a **group row** above the column header names each
vehicle over its first column (the cells to its right, up to the next name, belong to it; the time column is
shared). ``group`` selects one vehicle; a group whose name merely starts with the given one (``CF3 (degraded)``
for ``CF3``) matches; no match or several are a typed error naming the file and the groups it has.

Units come from the header where it says them (``X(m)``, ``x [mm]``, ``T (Secs)``, ``time_ms``), otherwise metres
and seconds; the manifest's ``time_unit`` overrides. Times are Unix (then ``t0_utc``) or relative. Tracking
dropouts — empty or NaN cells, a run of them — make those rows invalid (``valid = false``), not the file
(the canonicaliser rejects a table only when less than ``min_tracked_fraction`` of it is tracked).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from pipeline.errors import FlightLogError
from pipeline.flightlogs.core import RawLog, quat_yaw, wrap_pi

__all__ = ["TableSpec", "read_pose_table", "is_pose_table", "TABLE_FIELDS", "TIME_UNITS"]

TABLE_FIELDS = ("t", "x", "y", "z", "vx", "vy", "vz", "yaw", "qx", "qy", "qz", "qw")
TIME_UNITS = {"s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0, "ms": 1e-3, "msec": 1e-3,
              "millisecond": 1e-3, "milliseconds": 1e-3, "us": 1e-6, "µs": 1e-6, "usec": 1e-6, "microseconds": 1e-6,
              "ns": 1e-9, "nsec": 1e-9, "nanoseconds": 1e-9}
LENGTH = {"m": 1.0, "meters": 1.0, "metres": 1.0, "mm": 1e-3, "millimeters": 1e-3, "cm": 1e-2, "km": 1e3}
ANGLE = {"rad": 1.0, "radians": 1.0, "deg": math.pi / 180, "degrees": math.pi / 180, "°": math.pi / 180}
# the names each field goes by in headers people write (lower case, unit stripped)
_NAMES = {
    "t": ("t", "time", "timestamp", "stamp", "sec", "secs", "seconds", "time_s", "t_s", "time_ms", "time_us",
          "time_ns", "timestamp_ms", "timestamp_us", "timestamp_ns", "%time", "field.header.stamp"),
    "x": ("x", "px", "tx", "pos_x", "position_x", "pose_x", "p_x", "x_m"),
    "y": ("y", "py", "ty", "pos_y", "position_y", "pose_y", "p_y", "y_m"),
    "z": ("z", "pz", "tz", "pos_z", "position_z", "pose_z", "p_z", "z_m"),
    "vx": ("vx", "vel_x", "velocity_x", "v_x"), "vy": ("vy", "vel_y", "velocity_y", "v_y"),
    "vz": ("vz", "vel_z", "velocity_z", "v_z"), "yaw": ("yaw", "heading", "psi", "rz"),
    "qx": ("qx", "q_x", "quat_x", "orientation_x", "rot_x"), "qy": ("qy", "q_y", "quat_y", "orientation_y", "rot_y"),
    "qz": ("qz", "q_z", "quat_z", "orientation_z", "rot_z"), "qw": ("qw", "q_w", "quat_w", "orientation_w", "rot_w"),
}
_UNIT = re.compile(r"^(.*?)\s*[(\[]\s*([^)\]]*)\s*[)\]]\s*$")
_SUFFIX_UNIT = re.compile(r"^(time|timestamp|t)_(s|ms|us|ns)$")


@dataclass(frozen=True)
class TableSpec:
    """A manifest's description of a pose table (``format: table``): the header name of each field (``columns``:
    t, x, y, z and optionally vx, vy, vz, yaw, qx, qy, qz, qw), the vehicle ``group`` of a wide file, the
    ``time_unit`` (s, ms, us, ns; default from the header, else s) and the ``frame`` (enu: z up, or ned: z down)."""

    columns: tuple[tuple[str, str], ...] = ()
    group: str | None = None
    time_unit: str | None = None
    frame: str = "enu"

    def column(self, field: str) -> str | None:
        return dict(self.columns).get(field)


def _split(line: str, sep: str | None) -> list[str]:
    return [c.strip() for c in (line.split(sep) if sep else line.split())]


def _separator(line: str) -> str | None:
    for sep in (",", ";", "\t"):
        if sep in line:
            return sep
    return None   # whitespace


def _name_unit(cell: str) -> tuple[str, str | None]:
    m = _UNIT.match(cell.strip())
    name, unit = (m.group(1), m.group(2)) if m else (cell.strip(), None)
    name = name.strip().strip('"').strip().lower().replace(" ", "_").replace(".", "_") if name else ""
    m2 = _SUFFIX_UNIT.match(name)
    if m2 and unit is None:
        unit = m2.group(2)
    return name, (unit.strip().lower() if unit else None)


def _field_of(name: str) -> str | None:
    n = name.replace(".", "_")
    for f, names in _NAMES.items():
        if n in names:
            return f
    return None


def _header_fields(cells: list[str]) -> dict[str, list[int]]:
    """Field -> the column indices carrying it (a wide file repeats x, y, z per vehicle)."""
    out: dict[str, list[int]] = {}
    for i, c in enumerate(cells):
        f = _field_of(_name_unit(c)[0])
        if f is not None:
            out.setdefault(f, []).append(i)
    return out


def is_pose_table(lines: list[str]) -> bool:
    """Whether the first non-comment line of a text file is a pose-table header: a time column and x, y, z."""
    for ln in lines[:5]:
        s = ln.strip()
        if not s or s.startswith("#"):
            continue
        f = _header_fields(_split(s, _separator(s)))
        if all(k in f for k in ("t", "x", "y", "z")):
            return True
    return False


def _lines(path: Path) -> list[str]:
    raw = path.read_bytes()
    if not raw.strip():
        raise FlightLogError(f"{path}: empty file (expected a pose table with a header row)")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise FlightLogError(f"{path}: byte {e.start}: not UTF-8 text (expected a pose table)") from None
    return text.splitlines()


def _find_header(path: Path, lines: list[str], spec: TableSpec | None) -> tuple[int, str | None, list[str]]:
    """(line index of the column header, separator, its cells): the first line with the spec's (or a recognised)
    time and x, y, z columns, within the first 20 lines."""
    want = [spec.column(k) for k in ("t", "x", "y", "z")] if spec and spec.columns else None
    for i, ln in enumerate(lines[:20]):
        s = ln.strip()
        if not s or s.startswith("#"):
            continue
        sep = _separator(s)
        cells = _split(s, sep)
        if want:
            if all(w in cells for w in want):
                return i, sep, cells
        elif all(k in _header_fields(cells) for k in ("t", "x", "y", "z")):
            return i, sep, cells
    if want:
        raise FlightLogError(f"{path}: no header row with the manifest's columns {', '.join(repr(w) for w in want)} in "
                             "the first 20 lines")
    raise FlightLogError(f"{path}: no header row with a time column and x, y, z in the first 20 lines")


def _groups(lines: list[str], h: int, sep: str | None, n: int) -> list[str] | None:
    """The group row above the header (forward-filled names per column), or None."""
    k = h - 1
    while k >= 0 and not lines[k].strip():
        k -= 1
    if k < 0 or lines[k].lstrip().startswith("#"):
        return None
    cells = _split(lines[k], sep) + [""] * n
    cells = cells[:n]
    if not any(cells):
        return None
    out, cur = [], ""
    for c in cells:
        cur = c.strip().strip('"') or cur
        out.append(cur if c.strip() or cur else "")
    # the columns before the first name (time, frame) belong to no group
    first = next(i for i, c in enumerate(cells) if c.strip())
    return [("" if i < first else g) for i, g in enumerate(out)]


def _pick_group(path: Path, names: list[str], want: str | None) -> str | None:
    present = list(dict.fromkeys(g for g in names if g))
    if not present:
        if want is not None:
            raise FlightLogError(f"{path}: group {want!r} requested but the table has no group row above its header")
        return None
    if want is None:
        if len(present) == 1:
            return present[0]
        raise FlightLogError(f"{path}: a wide table with {len(present)} vehicle groups ({', '.join(present)}): say "
                             "which one a flight is with a manifest entry `format: table, group: <name>`")
    if want in present:
        return want
    hits = [g for g in present if g.startswith(want)]
    if len(hits) == 1:
        return hits[0]
    if not hits:
        raise FlightLogError(f"{path}: group {want!r} not in the table (groups: {', '.join(present)})")
    raise FlightLogError(f"{path}: group {want!r} is ambiguous: it begins {', '.join(hits)}")


def _cells(path: Path, lines: list[str], start: int, sep: str | None) -> tuple[list[list[str]], list[int]]:
    rows, numbers = [], []
    for i in range(start, len(lines)):
        s = lines[i].strip()
        if not s or s.startswith("#"):
            continue
        rows.append(_split(s, sep))
        numbers.append(i + 1)
    if not rows:
        raise FlightLogError(f"{path}: no data rows after the header")
    return rows, numbers


def _column(path: Path, rows: list[list[str]], lines: list[int], j: int, name: str) -> np.ndarray:
    """Column j as floats: an empty or NaN cell is NaN (a dropout); anything else that is not a number is an error
    naming the line."""
    out = np.empty(len(rows))
    for r, cells in enumerate(rows):
        c = cells[j] if j < len(cells) else ""
        if c == "" or c.lower() in ("nan", "na", "n/a", "null", "none", "-"):
            out[r] = np.nan
            continue
        try:
            out[r] = float(c)
        except ValueError:
            raise FlightLogError(f"{path}: line {lines[r]}, column {name!r}: {c!r} is not a number") from None
    return out


def read_pose_table(path: str | Path, spec: TableSpec | None = None) -> RawLog:
    """One vehicle's poses from a pose table (module docstring): ENU metres, seconds, yaw from the quaternion or
    the yaw column, velocities where the table has them; rows with a missing or non-finite value invalid."""
    path = Path(path)
    lines = _lines(path)
    h, sep, header = _find_header(path, lines, spec)
    groups = _groups(lines, h, sep, len(header))
    group = _pick_group(path, groups or [], spec.group if spec else None)
    in_group = [i for i in range(len(header)) if groups is None or group is None or groups[i] in (group, "")]
    cols: dict[str, int] = {}
    for f in TABLE_FIELDS:
        name = spec.column(f) if spec and spec.columns else None
        cand = [i for i in in_group if (header[i] == name if name else _field_of(_name_unit(header[i])[0]) == f)]
        if group is not None and f != "t":
            cand = [i for i in cand if groups[i] == group] or cand
        if f == "t" and groups is not None:
            cand = [i for i in cand if groups[i] == ""] or cand
        if cand:
            cols[f] = cand[0]
        elif name:
            raise FlightLogError(f"{path}: line {h + 1}: column {name!r} (the manifest's {f}) not in the header"
                                 + (f" of group {group!r}" if group else ""))
    for f in ("t", "x", "y", "z"):
        if f not in cols:
            raise FlightLogError(f"{path}: line {h + 1}: no {f} column" + (f" in group {group!r}" if group else ""))
    rows, numbers = _cells(path, lines, h + 1, sep)
    a = {f: _column(path, rows, numbers, j, header[j]) for f, j in cols.items()}
    t_unit = spec.time_unit if spec and spec.time_unit else _name_unit(header[cols["t"]])[1]
    if t_unit is not None and t_unit not in TIME_UNITS:
        raise FlightLogError(f"{path}: line {h + 1}, column {header[cols['t']]!r}: unknown time unit {t_unit!r} "
                             f"(expected one of s, ms, us, ns)")
    t = a["t"] * (TIME_UNITS[t_unit] if t_unit else 1.0)
    for f in ("x", "y", "z", "vx", "vy", "vz"):
        if f in a:
            u = _name_unit(header[cols[f]])[1]
            if u is not None:
                if u.removesuffix("/s") not in LENGTH:
                    raise FlightLogError(f"{path}: line {h + 1}, column {header[cols[f]]!r}: unknown length unit "
                                         f"{u!r} (expected m, cm or mm)")
                a[f] = a[f] * LENGTH[u.removesuffix("/s")]
    keep = np.isfinite(t)
    if not keep.any():
        raise FlightLogError(f"{path}: no row has a time")
    n_no_time = int((~keep).sum())
    t = t[keep]
    a = {f: v[keep] for f, v in a.items()}
    x, y, z = a["x"], a["y"], a["z"]
    vx, vy, vz = a.get("vx"), a.get("vy"), a.get("vz")
    ned = (spec.frame if spec else "enu") == "ned"
    if ned:
        x, y, z = y, x, -z
        if vx is not None and vy is not None:
            vx, vy = vy, vx
        if vz is not None:
            vz = -vz
    raw = RawLog(path=path, format="table", t=t - t[0], x=x, y=y, z=z, vx=vx, vy=vy, vz=vz, row_label="data row",
                 row0=1, extra={"header_line": h + 1, **({"group": group} if group else {}),
                                "columns": {f: header[j] for f, j in cols.items()}})
    tracked = np.isfinite(x) & np.isfinite(y) & np.isfinite(z)
    for v in (vx, vy, vz):
        if v is not None:
            tracked &= np.isfinite(v)
    raw.valid = tracked
    if all(k in a for k in ("qx", "qy", "qz", "qw")):
        qx, qy, qz, qw = a["qx"], a["qy"], a["qz"], a["qw"]
        with np.errstate(invalid="ignore", over="ignore"):
            qn = np.sqrt(qw ** 2 + qx ** 2 + qy ** 2 + qz ** 2)
        ok = np.isfinite(qn) & (qn > 1e-9)
        yaw = np.where(ok, quat_yaw(*(np.where(ok, q / np.where(ok, qn, 1.0), 0.0) for q in (qw, qx, qy, qz))), 0.0)
        raw.yaw = wrap_pi(np.pi / 2 - yaw) if ned else yaw
    elif "yaw" in a:
        u = _name_unit(header[cols["yaw"]])[1]
        yaw = a["yaw"] * ANGLE.get(u or "rad", 1.0)
        yaw = np.where(np.isfinite(yaw), yaw, 0.0)
        raw.yaw = wrap_pi(np.pi / 2 - yaw) if ned else wrap_pi(yaw)
    if n_no_time:
        raw.warnings.append(f"{n_no_time} rows without a time dropped")
    n_drop = int((~tracked).sum())
    if n_drop:
        raw.warnings.append(f"{n_drop} rows with a tracking dropout (empty or NaN cells) marked invalid")
    raw.extra["tracked_fraction"] = round(float(tracked.mean()), 6)
    if t[0] > 5e8:
        raw.t0_utc = datetime.fromtimestamp(float(t[0]), UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")
    return raw
