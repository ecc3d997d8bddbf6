"""Text readers: AirData CSV, DJI official/verbose CSV, EuRoC state CSV, TUM trajectory text.

Every reader parses with polars (explicit dtypes, only the columns it needs) or numpy's C parser, converts
units vectorised, and on bad content raises :class:`FlightLogError` naming the file, line and column."""
from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import polars as pl

from pipeline.errors import FlightLogError
from pipeline.flightlogs.blocks import BLOCK_ROWS, csv_blocks
from pipeline.flightlogs.core import RawLog, heading_to_yaw, quat_yaw

__all__ = ["airdata_blocks", "dji_csv_blocks", "euroc_blocks", "tum_blocks", "LENGTH_UNITS", "SPEED_UNITS"]

Blocks = Iterator[tuple[RawLog, bool]]  # (raw rows of one block, is_last), in file order

LENGTH_UNITS = {"feet": 0.3048, "ft": 0.3048, "meters": 1.0, "metres": 1.0, "m": 1.0}
SPEED_UNITS = {"mph": 0.44704, "kph": 1 / 3.6, "km/h": 1 / 3.6, "kmh": 1 / 3.6, "m/s": 1.0, "mps": 1.0}
ANGLE_UNITS = {"degrees": 1.0, "deg": 1.0, "360": 1.0}


def _header_line(path: Path) -> tuple[str, bool]:
    """First line of a text file (BOM stripped) and whether the file ends with a newline."""
    with open(path, "rb") as fh:
        first = fh.readline(1 << 20)
        fh.seek(0, 2)
        size = fh.tell()
        fh.seek(max(0, size - 1))
        ends_nl = fh.read(1) in (b"\n", b"\r")
    if not first.strip():
        raise FlightLogError(f"{path}: empty file (expected a header line)")
    try:
        text = first.decode("utf-8-sig").rstrip("\r\n")
    except UnicodeDecodeError:
        raise FlightLogError(f"{path}: line 1: header is not UTF-8 text") from None
    return text, ends_nl


def _split_unit(name: str, pattern: re.Pattern) -> tuple[str, str | None]:
    m = pattern.match(name.strip())
    return (m.group(1), m.group(2).strip()) if m else (name.strip(), None)


def _factor(path: Path, col: str, unit: str | None, table: dict, what: str) -> float:
    if unit is None or unit.lower() not in {k.lower() for k in table}:
        raise FlightLogError(f"{path}: line 1, column {col!r}: unknown {what} unit {unit!r} "
                             f"(expected one of {', '.join(table)})")
    return {k.lower(): v for k, v in table.items()}[unit.lower()]


def _numeric(path: Path, df: pl.DataFrame, col: str, row0: int, ends_nl: bool, *, required: bool = True,
             dtype=pl.Float64) -> np.ndarray:
    """Column as a numpy array; empty, non-numeric or non-finite cells raise naming the line."""
    s = df.get_column(col)
    if s.dtype == pl.Utf8:
        conv = s.str.strip_chars().cast(dtype, strict=False)
        bad = conv.is_null() & s.is_not_null() & (s.str.strip_chars() != "")
        if bad.any():
            i = int(bad.arg_max())
            raise FlightLogError(f"{path}: line {row0 + i}, column {col.strip()!r}: {s[i]!r} is not a number")
        s = conv
    if s.null_count():
        i = int(s.is_null().arg_max())
        if not required:
            return s.to_numpy().astype(np.float64)
        last = i == len(s) - 1
        hint = " (truncated last line)" if last and not ends_nl else ""
        raise FlightLogError(f"{path}: line {row0 + i}, column {col.strip()!r}: empty cell{hint}, expected a number")
    a = s.to_numpy()
    if a.dtype.kind == "f":
        fin = np.isfinite(a)
        if not fin.all():
            i = int(np.argmin(fin))
            raise FlightLogError(f"{path}: line {row0 + i}, column {col.strip()!r}: {a[i]} is not finite, expected a "
                                 "finite number")
    return a


def _need(path: Path, found: dict, key: str, expected: str):
    if key not in found:
        raise FlightLogError(f"{path}: line 1: required column {expected!r} is missing")
    return found[key]


def _header_only(path: Path) -> FlightLogError:
    return FlightLogError(f"{path}: header only, no data rows (expected at least one row after line 1)")


def _utc_iso(dt: datetime) -> str:
    return dt.replace(tzinfo=UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


# ---------------------------------------------------------------------------------------------- AirData
_AIRDATA_UNIT = re.compile(r"^([A-Za-z_]+)\s*\((.*)\)$")


@dataclass
class AirdataPlan:
    """Which columns of an AirData CSV are read and their SI factors (from the header suffixes); ``alt_ref``
    is the sea-level altitude of take-off once a block has fixed it (later blocks use it)."""

    names: list[str]
    numeric: dict
    t_col: str
    lat_c: str
    lon_c: str
    h_c: str
    h_f: float
    vel: dict
    head: str | None
    asl: tuple[str, float] | None
    dt_col: str | None
    ends_nl: bool
    alt_ref: float | None = None

    def convert(self, path: Path, df: pl.DataFrame, row0: int, last: bool) -> RawLog:
        """Parsed columns of one block (file line ``row0`` first) -> SI :class:`RawLog`."""
        ends_nl = self.ends_nl or not last
        g = lambda c, **kw: _numeric(path, df, c, row0, ends_nl, **kw)  # noqa: E731
        t = g(self.t_col) / 1000.0
        lat, lon = g(self.lat_c), g(self.lon_c)
        h = g(self.h_c) * self.h_f
        raw = RawLog(path=path, format="airdata", t=t, lat=lat, lon=lon, alt=h, alt_ref=0.0, alt_relative=True,
                     row0=row0)
        if self.alt_ref is not None:  # fixed by an earlier block
            raw.alt_ref, raw.alt, raw.alt_relative = self.alt_ref, h + self.alt_ref, False
        elif self.asl is not None:
            a = g(self.asl[0], required=False) * self.asl[1]
            fix = np.flatnonzero(raw.fix_mask() & np.isfinite(a))
            if fix.size:  # height above take-off, referenced to sea level; the default origin is the take-off point
                self.alt_ref = raw.alt_ref = float(a[fix[0]] - h[fix[0]])
                raw.alt = h + raw.alt_ref
                raw.alt_relative = False
        if self.vel:
            xs, ys, zs = (g(self.vel[k][0]) * self.vel[k][1] for k in ("xSpeed", "ySpeed", "zSpeed"))
            raw.vx, raw.vy, raw.vz = ys, xs, -zs  # DJI: x = north, y = east, z = down
        if self.head is not None:
            raw.yaw = heading_to_yaw(g(self.head))
        return raw


def airdata_plan(path: Path) -> AirdataPlan:
    header, ends_nl = _header_line(path)
    names = header.split(",")
    found: dict[str, tuple[str, str | None]] = {}
    for raw_name in names:
        base, unit = _split_unit(raw_name, _AIRDATA_UNIT)
        found.setdefault(base, (raw_name, unit))
    t_col = _need(path, found, "time", "time(millisecond)")
    if t_col[1] not in ("millisecond", "ms"):
        raise FlightLogError(f"{path}: line 1, column {t_col[0]!r}: unknown time unit {t_col[1]!r} "
                             "(expected millisecond)")
    lat_c = _need(path, found, "latitude", "latitude")[0]
    lon_c = _need(path, found, "longitude", "longitude")[0]
    h_c, h_u = _need(path, found, "height_above_takeoff", "height_above_takeoff(feet|meters)")
    h_f = _factor(path, h_c, h_u, LENGTH_UNITS, "length")
    numeric = {t_col[0]: pl.Float64, lat_c: pl.Float64, lon_c: pl.Float64, h_c: pl.Float64}
    vel = {}
    for k in ("xSpeed", "ySpeed", "zSpeed"):
        if k in found:
            c, u = found[k]
            vel[k] = (c, _factor(path, c, u, SPEED_UNITS, "speed"))
            numeric[c] = pl.Float64
    if vel and len(vel) != 3:
        missing = sorted({"xSpeed", "ySpeed", "zSpeed"} - set(vel))
        raise FlightLogError(f"{path}: line 1: velocity column {missing[0]!r} is missing (the others are present)")
    head = None
    if "compass_heading" in found:
        c, u = found["compass_heading"]
        _factor(path, c, u, ANGLE_UNITS, "angle")
        head = c
        numeric[c] = pl.Float64
    asl = None
    if "altitude_above_seaLevel" in found:
        c, u = found["altitude_above_seaLevel"]
        asl = (c, _factor(path, c, u, LENGTH_UNITS, "length"))
        numeric[c] = pl.Float64
    return AirdataPlan(names, numeric, t_col[0], lat_c, lon_c, h_c, h_f, vel, head, asl,
                       found.get("datetime", (None,))[0], ends_nl)


def airdata_t0(path: Path, plan: AirdataPlan) -> tuple[str | None, str | None]:
    """UTC start (ISO) from the first ``datetime(utc)`` cell, and a warning when it cannot be parsed."""
    if not plan.dt_col:
        return None, None
    first = pl.read_csv(path, columns=[plan.dt_col], n_rows=1, infer_schema=False).get_column(plan.dt_col)[0]
    try:
        return _utc_iso(datetime.strptime(str(first).strip(), "%Y-%m-%d %H:%M:%S")), None
    except ValueError:
        return None, f"line 2, column {plan.dt_col!r}: cannot parse {first!r} as a UTC datetime; t0_utc unknown"


def airdata_blocks(path: str | Path, block_rows: int | None = BLOCK_ROWS) -> Blocks:
    """AirData UAV export of a DJI flight record (units from the header suffix)."""
    path = Path(path)
    plan = airdata_plan(path)
    first = True
    for line, df, last in csv_blocks(path, plan.names, plan.numeric, block_rows):
        raw = plan.convert(path, df, line, last)
        if first:
            raw.t0_utc, warn = airdata_t0(path, plan)
            raw.warnings += [warn] if warn else []
            first = False
        yield raw, last
    if first:
        raise _header_only(path)


# ------------------------------------------------------------------------------------------ DJI verbose
_DJI_UNIT = re.compile(r"^(.*?)\s*\[(.*)\]$")
_DJI_TIME_FORMATS = ("%Y/%m/%d %H:%M:%S%.f", "%Y-%m-%d %H:%M:%S%.f", "%Y/%m/%d %H:%M:%S", "%Y-%m-%d %H:%M:%S",
                     "%m/%d/%Y %I:%M:%S%.f %p", "%m/%d/%Y %H:%M:%S%.f")


def dji_csv_blocks(path: str | Path, block_rows: int | None = BLOCK_ROWS) -> Blocks:
    """DJI official (TXTlogToCSVtool) / log-viewer verbose CSV: ``OSD.*`` columns with ``[unit]`` suffixes."""
    path = Path(path)
    header, ends_nl = _header_line(path)
    names = header.split(",")
    found: dict[str, tuple[str, str | None]] = {}
    for raw_name in names:
        base, unit = _split_unit(raw_name, _DJI_UNIT)
        found.setdefault(base, (raw_name, unit))
    lat_c = _need(path, found, "OSD.latitude", "OSD.latitude")[0]
    lon_c = _need(path, found, "OSD.longitude", "OSD.longitude")[0]
    h_c, h_u = _need(path, found, "OSD.height", "OSD.height [m|ft]")
    h_f = _factor(path, h_c, h_u, LENGTH_UNITS, "length")
    numeric = {lat_c: pl.Float64, lon_c: pl.Float64, h_c: pl.Float64}
    vel = {}
    for k in ("OSD.xSpeed", "OSD.ySpeed", "OSD.zSpeed"):
        if k in found:
            c, u = found[k]
            vel[k] = (c, _factor(path, c, u, SPEED_UNITS, "speed"))
            numeric[c] = pl.Float64
    if vel and len(vel) != 3:
        missing = sorted({"OSD.xSpeed", "OSD.ySpeed", "OSD.zSpeed"} - set(vel))
        raise FlightLogError(f"{path}: line 1: velocity column {missing[0]!r} is missing (the others are present)")
    yaw_c = None
    if "OSD.yaw" in found:
        yaw_c = found["OSD.yaw"][0]
        if found["OSD.yaw"][1] is not None:
            _factor(path, yaw_c, found["OSD.yaw"][1], ANGLE_UNITS, "angle")
        numeric[yaw_c] = pl.Float64
    time_c = found.get("CUSTOM.updateTime", (None,))[0]
    fly_c = found.get("OSD.flyTime", (None,))
    if time_c is None and fly_c[0] is None:
        raise FlightLogError(f"{path}: line 1: required column 'CUSTOM.updateTime' is missing")
    dtypes = {**numeric, (time_c or fly_c[0]): pl.String}
    us0, fmts, first = None, list(_DJI_TIME_FORMATS), True
    for line, df, last in csv_blocks(path, names, dtypes, block_rows):
        g = lambda c, df=df, line=line, last=last: _numeric(path, df, c, line, ends_nl or not last)  # noqa: E731
        raw = RawLog(path=path, format="dji_csv", t=np.empty(0), lat=g(lat_c), lon=g(lon_c), alt=g(h_c) * h_f,
                     alt_ref=0.0, alt_relative=True, row0=line)  # OSD.height is above take-off
        if time_c:
            s = df.get_column(time_c).str.strip_chars()
            parsed = None
            for fmt in fmts:
                p = s.str.to_datetime(fmt, strict=False, time_unit="us")
                if p.null_count() == 0:
                    parsed = p
                    fmts.remove(fmt)
                    fmts.insert(0, fmt)  # the next block tries this format first
                    break
                if parsed is None or p.null_count() < parsed.null_count():
                    parsed = p
            if parsed.null_count():
                i = int(parsed.is_null().arg_max())
                raise FlightLogError(f"{path}: line {line + i}, column {time_c!r}: {s[i]!r} is not a date-time "
                                     "(expected e.g. 2021/09/06 02:47:58.100)")
            us = parsed.dt.epoch("us").to_numpy()
            if us0 is None:
                us0 = us[0]
                raw.t0_utc = _utc_iso(parsed[0])
            raw.t = (us - us0) / 1e6
        else:
            f = _factor(path, fly_c[0], fly_c[1] or "s", {"s": 1.0, "ms": 1e-3}, "time")
            raw.t = g(fly_c[0]) * f
        if vel:
            xs, ys, zs = (g(vel[k][0]) * vel[k][1] for k in ("OSD.xSpeed", "OSD.ySpeed", "OSD.zSpeed"))
            raw.vx, raw.vy, raw.vz = ys, xs, -zs
        if yaw_c:
            raw.yaw = heading_to_yaw(g(yaw_c))
        first = False
        yield raw, last
    if first:
        raise _header_only(path)


# ----------------------------------------------------------------------------------------------- EuRoC
_EUROC_POS = ("p_RS_R_x", "p_RS_R_y", "p_RS_R_z")
_EUROC_Q = ("q_RS_w", "q_RS_x", "q_RS_y", "q_RS_z")
_EUROC_V = ("v_RS_R_x", "v_RS_R_y", "v_RS_R_z")


def euroc_blocks(path: str | Path, block_rows: int | None = BLOCK_ROWS) -> Blocks:
    """EuRoC ground-truth / state CSV (nanosecond timestamps, metres, quaternion w x y z, m/s)."""
    path = Path(path)
    header, ends_nl = _header_line(path)
    names = header.split(",")
    found = {}
    for raw_name in names:
        base, unit = _split_unit(raw_name.strip().lstrip("#").strip(), _DJI_UNIT)
        found.setdefault(base, (raw_name, unit))
    t_c = _need(path, found, "timestamp", "#timestamp")[0]
    expected_units = {**{k: ("m",) for k in _EUROC_POS}, **{k: ("",) for k in _EUROC_Q},
                      **{k: ("m s^-1", "m/s") for k in _EUROC_V}}
    for k in _EUROC_POS + _EUROC_Q:
        _need(path, found, k, k)
    for k, units in expected_units.items():
        if k in found and (found[k][1] or "") not in units:
            raise FlightLogError(f"{path}: line 1, column {found[k][0].strip()!r}: unknown unit {found[k][1]!r} "
                                 f"(expected [{units[0]}])")
    have_v = all(k in found for k in _EUROC_V)
    numeric = {found[k][0]: pl.Float64 for k in _EUROC_POS + _EUROC_Q + (_EUROC_V if have_v else ())}
    numeric[t_c] = pl.Int64
    ns0 = None
    for line, df, last in csv_blocks(path, names, numeric, block_rows):
        nl = ends_nl or not last
        g = lambda k, df=df, line=line, nl=nl, **kw: _numeric(path, df, found[k][0], line, nl, **kw)  # noqa: E731
        ns = _numeric(path, df, t_c, line, nl, dtype=pl.Int64).astype(np.int64)
        first = ns0 is None
        if first:
            ns0 = ns[0]
        t = (ns - ns0) / 1e9 + 0.0
        raw = RawLog(path=path, format="euroc", t=t, x=g("p_RS_R_x"), y=g("p_RS_R_y"), z=g("p_RS_R_z"), row0=line)
        raw.yaw = quat_yaw(*(g(k) for k in _EUROC_Q))
        if have_v:
            raw.vx, raw.vy, raw.vz = (g(k) for k in _EUROC_V)
        if first and ns0 > 1_000_000_000 * 10**9 // 2:  # plausible Unix time
            raw.t0_utc = _utc_iso(datetime.fromtimestamp(ns0 / 1e9, UTC).replace(tzinfo=None))
        yield raw, last
    if ns0 is None:
        raise _header_only(path)


# ------------------------------------------------------------------------------------------------- TUM
def _tum_line_numbers(path: Path) -> np.ndarray:
    """File line number of every data row (only computed to name a bad row)."""
    with open(path, "rb") as fh:
        lines = fh.read().removeprefix(b"\xef\xbb\xbf").split(b"\n")
    keep = [i + 1 for i, ln in enumerate(lines) if ln.strip() and not ln.lstrip().startswith(b"#")]
    return np.asarray(keep)


def tum_blocks(path: str | Path, block_rows: int | None = BLOCK_ROWS) -> Blocks:
    """TUM trajectory: ``timestamp tx ty tz qx qy qz qw`` whitespace separated, ``#`` comments. One block:
    motion-capture files are small (numpy's C parser reads the whole file)."""
    path = Path(path)
    with open(path, "rb") as fh:
        if not fh.read(1 << 16).strip():
            raise FlightLogError(f"{path}: empty file (expected TUM rows 'timestamp tx ty tz qx qy qz qw')")
    try:
        a = np.loadtxt(path, comments="#", dtype=np.float64, ndmin=2, encoding="utf-8-sig")  # a BOM is no data
    except ValueError as e:
        msg = str(e)
        m = re.search(r"row (\d+)", msg)
        where = ""
        if m:
            lines = _tum_line_numbers(path)
            r = int(m.group(1))  # numpy counts data rows from 0
            where = f" line {lines[r]}:" if 0 <= r < lines.size else ""
        raise FlightLogError(f"{path}:{where} not a TUM trajectory row ({msg}); expected 8 numbers "
                             "'timestamp tx ty tz qx qy qz qw'") from None
    if a.shape[0] == 0:
        raise FlightLogError(f"{path}: no data rows (only comments)")
    if a.shape[1] != 8:
        raise FlightLogError(f"{path}: line {_tum_line_numbers(path)[0]}: {a.shape[1]} columns, expected 8 "
                             "'timestamp tx ty tz qx qy qz qw'")
    fin = np.isfinite(a)
    if not fin.all():
        r, c = np.argwhere(~fin)[0]
        names = ("timestamp", "tx", "ty", "tz", "qx", "qy", "qz", "qw")
        raise FlightLogError(f"{path}: line {_tum_line_numbers(path)[r]}, column {names[c]!r}: {a[r, c]} is not "
                             "finite, expected a finite number")
    t_abs = a[:, 0]
    raw = RawLog(path=path, format="tum", t=t_abs - t_abs[0], x=a[:, 1].copy(), y=a[:, 2].copy(), z=a[:, 3].copy(),
                 row_label="data row", row0=1)
    raw.yaw = quat_yaw(a[:, 7], a[:, 4], a[:, 5], a[:, 6])
    if t_abs[0] > 5e8:
        raw.t0_utc = _utc_iso(datetime.fromtimestamp(t_abs[0], UTC).replace(tzinfo=None))
    yield raw, True
