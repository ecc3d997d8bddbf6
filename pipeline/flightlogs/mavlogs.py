"""MAVLink telemetry logs (``.tlog``, what Mission Planner and QGroundControl record) and ArduPilot DataFlash logs
(``.bin``, the vehicle's own), read with ``pymavlink`` (the ecosystem's library: no hand-written MAVLink parser).

A tlog is a stream of MAVLink packets, each preceded by an 8-byte big-endian Unix time in microseconds (when the
ground station received it). The vehicle is the system that sends the most position messages. Its position comes
from ``GLOBAL_POSITION_INT`` (lat/lon ×1e7, the height above home placed on home's MSL altitude,
NED velocity cm/s; lat = lon = 0 before the fix, so those rows are invalid, as for DJI), else ``GPS_RAW_INT`` (3-D fix
or better), else ``LOCAL_POSITION_NED``
(NED → ENU); its yaw from ``GLOBAL_POSITION_INT.hdg`` or, where that is unknown, ``ATTITUDE`` (NED yaw → ENU); its
flight modes from the autopilot's ``HEARTBEAT``. **The uploaded mission is in the log**: ``MISSION_ITEM`` /
``MISSION_ITEM_INT`` (seq, command, frame, position; the ground station re-reads the mission, so an item arrives
more than once: the last copy of each seq counts) and ``MISSION_CURRENT`` (the item being flown). Its navigation
waypoints (not home, take-off, land or return) are the experiment's targets, in their planned order
(``extra["mission"]``; :func:`mission_targets`).

A DataFlash log starts with the ``FMT`` message describing itself (bytes ``A3 95 80``); ``POS`` (lat, lng, alt)
gives the position, ``GPS`` the fix status (and the position where there is no ``POS``), ``ATT`` the yaw and ``MODE``
the flight modes; ``CMD`` the mission items, as far as the vehicle logged them.
"""
from __future__ import annotations

import contextlib
import io
import math
import os
import struct
import sys
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from pipeline.errors import FlightLogError
from pipeline.flightlogs.core import RawLog, heading_to_yaw, wrap_pi

__all__ = ["read_tlog", "read_dataflash", "is_tlog", "is_dataflash", "mission_targets", "mission_visits",
           "NAV_TARGET_COMMANDS", "DATAFLASH_MAGIC"]

DATAFLASH_MAGIC = b"\xa3\x95\x80"            # HEAD1, HEAD2, the FMT message id (128)
# MAV_CMD navigation commands whose position is a place to visit (not home 0, TAKEOFF 22, LAND 21, RTL 20)
NAV_TARGET_COMMANDS = {16: "NAV_WAYPOINT", 17: "NAV_LOITER_UNLIM", 18: "NAV_LOITER_TURNS", 19: "NAV_LOITER_TIME",
                       82: "NAV_SPLINE_WAYPOINT"}
RELATIVE_FRAMES = {3, 6, 10, 11}   # MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT), GLOBAL_TERRAIN_ALT(_INT): alt above home
_GCS_TYPE = 6             # MAV_TYPE_GCS
_AUTOPILOT_INVALID = 8    # MAV_AUTOPILOT_INVALID: a heartbeat of a component without an autopilot


def is_tlog(head: bytes) -> bool:
    """A tlog: an 8-byte big-endian µs Unix time (years 2000–2100) then a MAVLink v1 (0xFE) or v2 (0xFD) start
    byte, twice in a row (the second packet where the first one's length says it is)."""
    if len(head) < 9 or head[8] not in (0xFE, 0xFD):
        return False
    ok = lambda us: 946_684_800e6 <= us <= 4_102_444_800e6  # noqa: E731
    if not ok(struct.unpack(">Q", head[:8])[0]):
        return False
    if len(head) < 10:
        return True
    n = head[9] + (8 if head[8] == 0xFE else 12) + (13 if head[8] == 0xFD and len(head) > 10 and head[10] & 1 else 0)
    nxt = 8 + n
    if len(head) < nxt + 9:
        return True
    return ok(struct.unpack(">Q", head[nxt:nxt + 8])[0]) and head[nxt + 8] in (0xFE, 0xFD)


def is_dataflash(head: bytes) -> bool:
    return head.startswith(DATAFLASH_MAGIC)


@contextlib.contextmanager
def _quiet_fds():
    """Silence stdout and stderr at the file-descriptor level (a C extension's printf), restoring them after."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


def _mavutil():
    os.environ.setdefault("MAVLINK20", "1")   # the v2 parser reads v1 packets too
    from pymavlink import mavutil

    return mavutil


def _messages(path: Path, reader, what: str):
    """Every message of a pymavlink reader, as (type, message); a library error is a corrupted file."""
    from pipeline.flightlogs.binlogs import _quiet

    n = 0
    while True:
        try:
            with _quiet():   # per message: the library prints its parse notices ("bad header ...")
                msg = reader.recv_msg()
        except Exception as e:  # noqa: BLE001 - pymavlink raises anything on corrupted bytes
            raise FlightLogError(f"{path}: message {n}: corrupted {what} ({type(e).__name__}: "
                                 f"{str(e)[:200]})") from None
        if msg is None:
            return
        n += 1
        t = msg.get_type()
        if t != "BAD_DATA":
            yield t, msg


def _mode(mavutil, msg) -> str:
    try:
        return str(mavutil.mode_string_v10(msg))
    except Exception:  # noqa: BLE001 - an unknown vehicle type or mode number
        return f"mode {getattr(msg, 'custom_mode', '?')}"


def _transitions(rows: list) -> list:
    """[(t, value)] keeping only the rows where the value changes."""
    out = []
    for t, v in rows:
        if not out or out[-1][1] != v:
            out.append([float(t), v])
    return out


def _deg(v: float, scaled: bool) -> float:
    """A MISSION_ITEM coordinate: degrees, or degrees ×1e7 (MISSION_ITEM_INT, and some ground stations'
    MISSION_ITEM)."""
    return v * 1e-7 if scaled or abs(v) > 360.0 else float(v)


def read_tlog(path: str | Path) -> RawLog:
    """A MAVLink telemetry log: the vehicle's positions, velocity, yaw, flight modes and uploaded mission."""
    path = Path(path)
    if path.stat().st_size == 0:
        raise FlightLogError(f"{path}: empty file (0 bytes), expected a MAVLink telemetry log")
    mavutil = _mavutil()
    reader = mavutil.mavlogfile(str(path), robust_parsing=True)
    gpi, gps, lpn, att, beats, items, current = {}, {}, {}, {}, {}, {}, {}
    try:
        for tp, m in _messages(path, reader, "MAVLink telemetry log"):
            ts, src = float(m._timestamp), int(m.get_srcSystem())
            if tp == "GLOBAL_POSITION_INT":
                gpi.setdefault(src, []).append((ts, m.lat, m.lon, m.alt, m.relative_alt, m.vx, m.vy, m.vz, m.hdg))
            elif tp == "GPS_RAW_INT":
                gps.setdefault(src, []).append((ts, m.fix_type, m.lat, m.lon, m.alt, m.vel, m.cog))
            elif tp == "LOCAL_POSITION_NED":
                lpn.setdefault(src, []).append((ts, m.x, m.y, m.z, m.vx, m.vy, m.vz))
            elif tp == "ATTITUDE":
                att.setdefault(src, []).append((ts, m.yaw))
            elif tp == "HEARTBEAT" and m.type != _GCS_TYPE and m.autopilot != _AUTOPILOT_INVALID:
                beats.setdefault(src, []).append((ts, _mode(mavutil, m)))
            elif tp in ("MISSION_ITEM", "MISSION_ITEM_INT"):
                items.setdefault(int(m.target_system) if src == 255 else src, {})[int(m.seq)] = (
                    ts, int(m.command), int(m.frame), _deg(m.x, tp.endswith("_INT")), _deg(m.y, tp.endswith("_INT")),
                    float(m.z))
            elif tp == "MISSION_CURRENT":
                current.setdefault(src, []).append((ts, int(m.seq)))
    finally:
        reader.close()
    counts = {s: len(gpi.get(s, ())) + len(gps.get(s, ())) + len(lpn.get(s, ()))
              for s in set(gpi) | set(gps) | set(lpn)}
    if not counts:
        raise FlightLogError(f"{path}: no position message (GLOBAL_POSITION_INT, GPS_RAW_INT or LOCAL_POSITION_NED) "
                             "in the MAVLink log")
    sysid = max(sorted(counts), key=lambda s: counts[s])
    if sysid in gpi:
        a = np.asarray(gpi[sysid], dtype=np.float64)
        ts = a[:, 0]
        fix = (a[:, 1] != 0) | (a[:, 2] != 0)                 # lat = lon = 0: no fix yet
        # height above home (relative_alt) placed on home's MSL altitude, the median of MSL − relative over the fixes
        # (the MSL altitude alone jumps when the barometer's offset is set at arming)
        rel = a[:, 4] * 1e-3
        ref = float(np.median(a[fix, 3] * 1e-3 - rel[fix])) if fix.any() else 0.0
        raw = RawLog(path=path, format="tlog", t=ts - ts[0], lat=a[:, 1] * 1e-7, lon=a[:, 2] * 1e-7, alt=rel + ref,
                     alt_ref=ref, row_label="message", row0=0, extra={"message": "GLOBAL_POSITION_INT"})
        raw.valid = fix
        raw.vx, raw.vy, raw.vz = a[:, 6] / 100.0, a[:, 5] / 100.0, -a[:, 7] / 100.0   # NED cm/s -> ENU m/s
        hdg = a[:, 8]
        yaw = np.where(hdg < 36000, heading_to_yaw(hdg / 100.0), np.nan)
        raw.yaw = _fill_yaw(yaw, ts, att.get(sysid))
    elif sysid in gps and any(r[1] >= 3 for r in gps[sysid]):
        a = np.asarray(gps[sysid], dtype=np.float64)
        ts = a[:, 0]
        raw = RawLog(path=path, format="tlog", t=ts - ts[0], lat=a[:, 2] * 1e-7, lon=a[:, 3] * 1e-7,
                     alt=a[:, 4] * 1e-3, row_label="message", row0=0, extra={"message": "GPS_RAW_INT"})
        raw.valid = a[:, 1] >= 3
        v, cog = a[:, 5] / 100.0, np.radians(a[:, 6] / 100.0)
        known = (a[:, 5] < 65535) & (a[:, 6] < 36000)
        raw.vx, raw.vy = np.where(known, v * np.sin(cog), np.nan), np.where(known, v * np.cos(cog), np.nan)
        raw.yaw = _fill_yaw(np.full(ts.size, np.nan), ts, att.get(sysid))
    elif sysid in lpn:
        a = np.asarray(lpn[sysid], dtype=np.float64)
        ts = a[:, 0]
        raw = RawLog(path=path, format="tlog", t=ts - ts[0], x=a[:, 2].copy(), y=a[:, 1].copy(), z=-a[:, 3],
                     row_label="message", row0=0, extra={"message": "LOCAL_POSITION_NED"})
        raw.vx, raw.vy, raw.vz = a[:, 5].copy(), a[:, 4].copy(), -a[:, 6]
        raw.yaw = _fill_yaw(np.full(ts.size, np.nan), ts, att.get(sysid))
    else:
        raise FlightLogError(f"{path}: the vehicle (system {sysid}) never has a GPS fix and sends no local position")
    raw.valid = (raw.valid if raw.valid is not None else np.ones(raw.n_raw_rows, bool)) & np.all(
        np.isfinite(np.column_stack([c for c in (raw.lat, raw.lon, raw.alt, raw.x, raw.y, raw.z) if c is not None])),
        axis=1)
    raw.extra["min_gap_s"] = _slow_stream_gap(raw.t[raw.valid])
    t0 = ts[0]
    if t0 > 5e8:
        raw.t0_utc = datetime.fromtimestamp(t0, UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")
    mission = items.get(sysid) or (next(iter(items.values())) if len(items) == 1 else {})
    raw.extra.update(vehicle=sysid, modes=_transitions([(t - t0, v) for t, v in beats.get(sysid, [])]),
                     mission={"items": [[s, c, f, lat, lon, z]
                                        for s, (_, c, f, lat, lon, z) in sorted(mission.items())],
                              "current": _transitions([(t - t0, s) for t, s in current.get(sysid, [])])})
    if len(counts) > 1:
        raw.warnings.append(f"{len(counts)} systems send positions; using system {sysid} (the most messages)")
    return raw


def _slow_stream_gap(t: np.ndarray) -> float:
    """The gap tolerance of a slow stream: 2.5 × its median interval (telemetry positions come at ~1 Hz, so an
    interval of 1.1 s is the stream's period, not a missing message)."""
    d = np.diff(t)
    d = d[d > 0]
    return round(2.5 * float(np.median(d)), 3) if d.size else 0.0


def _fill_yaw(yaw: np.ndarray, ts: np.ndarray, attitude: list | None) -> np.ndarray:
    """ENU yaw where known; elsewhere the nearest ``ATTITUDE`` yaw (NED: 0 = north, clockwise), else 0."""
    miss = ~np.isfinite(yaw)
    if miss.any() and attitude:
        a = np.asarray(attitude, dtype=np.float64)
        j = np.clip(np.searchsorted(a[:, 0], ts[miss]), 0, len(a) - 1)
        yaw = yaw.copy()
        yaw[miss] = wrap_pi(np.pi / 2 - a[j, 1])
    return np.where(np.isfinite(yaw), yaw, 0.0)


def _collect_df(tp: str, m, pos: list, gps: list, att: list, modes: list, cmds: dict) -> None:
    """File one DataFlash message under its kind; a field its type must have and does not is an AttributeError."""
    us = getattr(m, "TimeUS", None)
    if us is None:
        return
    t = float(us) * 1e-6
    if tp == "POS":
        pos.append((t, float(m.Lat), float(m.Lng), float(m.Alt)))
    elif tp == "GPS":
        gps.append((t, float(getattr(m, "Status", 3)), float(m.Lat), float(m.Lng), float(m.Alt),
                    float(getattr(m, "Spd", math.nan)), float(getattr(m, "GCrs", math.nan)),
                    float(getattr(m, "VZ", math.nan))))
    elif tp == "ATT":
        att.append((t, math.radians(float(m.Yaw))))
    elif tp == "MODE":
        modes.append((t, str(getattr(m, "Mode", "?"))))
    elif tp == "CMD":
        cmds[int(m.CNum)] = (int(m.CId), int(getattr(m, "Frame", 3)), float(m.Lat), float(m.Lng), float(m.Alt))


def read_dataflash(path: str | Path) -> RawLog:
    """An ArduPilot DataFlash log: ``POS`` (else ``GPS``) positions, ``GPS`` fix status, ``ATT`` yaw, ``MODE`` flight
    modes and ``CMD`` mission items; time from the messages' ``TimeUS`` (µs since boot)."""
    path = Path(path)
    if path.stat().st_size == 0:
        raise FlightLogError(f"{path}: empty file (0 bytes), expected an ArduPilot DataFlash log")
    from pymavlink import DFReader

    try:
        with _quiet_fds():   # its C indexer prints "bad header" notices straight to the file descriptor
            reader = DFReader.DFReader_binary(str(path), zero_time_base=True)
    except Exception as e:  # noqa: BLE001 - a corrupted FMT block
        raise FlightLogError(f"{path}: corrupted DataFlash log ({type(e).__name__}: {str(e)[:200]})") from None
    pos, gps, att, modes, cmds = [], [], [], [], {}
    for k, (tp, m) in enumerate(_messages(path, reader, "DataFlash log")):
        try:
            _collect_df(tp, m, pos, gps, att, modes, cmds)
        except (AttributeError, TypeError, ValueError, OverflowError) as e:
            # a corrupted FMT block declares a message without the fields its type must have
            raise FlightLogError(f"{path}: message {k} ({tp}): malformed DataFlash message "
                                 f"({type(e).__name__}: {str(e)[:120]})") from None
    if pos:
        a = np.asarray(pos, dtype=np.float64)
        src = "POS"
    elif gps:
        a = np.asarray([(g[0], g[2], g[3], g[4]) for g in gps], dtype=np.float64)
        src = "GPS"
    else:
        raise FlightLogError(f"{path}: no POS or GPS message in the DataFlash log")
    ts = a[:, 0]
    raw = RawLog(path=path, format="dataflash", t=ts - ts[0], lat=a[:, 1].copy(), lon=a[:, 2].copy(),
                 alt=a[:, 3].copy(), row_label="message", row0=0, extra={"message": src})
    valid = (a[:, 1] != 0) | (a[:, 2] != 0)
    if gps:
        g = np.asarray(gps, dtype=np.float64)
        j = np.clip(np.searchsorted(g[:, 0], ts, side="right") - 1, 0, len(g) - 1)
        valid &= (g[j, 1] >= 3) & (g[j, 0] <= ts + 1.0)
        if src == "GPS":
            spd, crs, vz = g[:, 5], np.radians(g[:, 6]), g[:, 7]
            raw.vx, raw.vy = spd * np.sin(crs), spd * np.cos(crs)
            raw.vz = np.where(np.isfinite(vz), -vz, np.nan)
    raw.valid = valid & np.isfinite(a[:, 1:]).all(axis=1)
    raw.extra["min_gap_s"] = _slow_stream_gap(raw.t[raw.valid])
    raw.yaw = _fill_yaw(np.full(ts.size, np.nan), ts, att or None)
    raw.extra.update(modes=_transitions([(t - ts[0], v) for t, v in modes]),
                     mission={"items": [[s, c, f, lat, lon, z] for s, (c, f, lat, lon, z) in sorted(cmds.items())],
                              "current": []})
    return raw


def mission_targets(extra: dict) -> list[dict]:
    """The navigation waypoints of a log's mission, in their planned order: [{"id": 1.., "seq", "command", "lat",
    "lon", "alt"}] — home (seq 0 on ArduPilot), take-off, land, return-to-launch and non-navigation items left out;
    items without a position (lat = lon = 0) too. ``relative_alt``: the altitude is above home, not above sea level."""
    out = []
    for seq, cmd, frame, lat, lon, alt in (extra.get("mission") or {}).get("items", []):
        if seq == 0 or cmd not in NAV_TARGET_COMMANDS or (lat == 0 and lon == 0) or not (
                math.isfinite(lat) and math.isfinite(lon) and math.isfinite(alt)):
            continue
        out.append({"id": len(out) + 1, "seq": int(seq), "command": NAV_TARGET_COMMANDS[cmd], "lat": float(lat),
                    "lon": float(lon), "alt": float(alt), "relative_alt": int(frame) in RELATIVE_FRAMES})
    return out


def mission_visits(extra: dict, seq_to_target: dict[int, tuple[int, float, float]]) -> list[tuple] | None:
    """When each mission waypoint was flown, from ``MISSION_CURRENT``: the vehicle reached item s when the current
    item moved on from s to a later one. ``seq_to_target``: item seq -> (target id, x, y). Returns visit rows
    (target_id, t_arrive, t_leave, x, y) in time order — t_arrive = t_leave = the moment it moved on — or None when
    the log has no ``MISSION_CURRENT`` (then the visits come from the positions)."""
    cur = (extra.get("mission") or {}).get("current") or []
    if not cur:
        return None
    out = []
    for (_, s), (t, nxt) in zip(cur, cur[1:]):
        if nxt > s and s in seq_to_target:
            tid, x, y = seq_to_target[s]
            out.append((tid, float(t), float(t), float(x), float(y)))
    return out
