"""Binary readers: ROS 2 MCAP (``mcap`` + ``mcap-ros2-support``) and PX4 ULog (``pyulog``)."""
from __future__ import annotations

import contextlib
import io
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from pipeline.errors import FlightLogError
from pipeline.flightlogs.core import RawLog, quat_yaw, wrap_pi

__all__ = ["read_mcap", "read_ulog", "MCAP_MAGIC", "ULOG_MAGIC", "MCAP_TYPES"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
ULOG_MAGIC = b"ULog\x01\x12\x35"
# preference order for auto-detection
MCAP_TYPES = ("nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseWithCovarianceStamped", "geometry_msgs/msg/PoseStamped")


@contextlib.contextmanager
def _quiet():
    """Silence a library's prints (stdout/stderr) while it reads an untrusted file."""
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
        yield


def _rotate(qw, qx, qy, qz, v):
    """Rotate body-frame vectors v (n, 3) by unit quaternions (vectorised)."""
    u = np.stack([qx, qy, qz], axis=1)
    t = 2.0 * np.cross(u, v)
    return v + qw[:, None] * t + np.cross(u, t)


def _choose_topic(path: Path, channels: dict, counts: dict, topic: str | None) -> tuple[int, str, str]:
    cand = []
    for cid, (name, stype) in channels.items():
        if topic is not None and name == topic:
            if stype not in MCAP_TYPES:
                raise FlightLogError(f"{path}: topic {topic!r} has type {stype!r}, expected one of "
                                     f"{', '.join(MCAP_TYPES)}")
            return cid, name, stype
        if stype in MCAP_TYPES:
            cand.append((MCAP_TYPES.index(stype), "odom" not in name.lower(), -counts.get(cid, 0), name, cid, stype))
    if topic is not None:
        raise FlightLogError(f"{path}: topic {topic!r} not in the recording (topics: "
                             f"{', '.join(sorted(n for n, _ in channels.values()))})")
    if not cand:
        raise FlightLogError(f"{path}: no pose topic; expected a channel of type {', '.join(MCAP_TYPES)} (found: "
                             f"{', '.join(sorted(f'{n} [{s}]' for n, s in channels.values())) or 'none'})")
    best = min(cand)
    return best[4], best[3], best[5]


def read_mcap(path: str | Path, topic: str | None = None) -> RawLog:
    """Poses (and odometry twist, rotated to the world frame) of one topic; time = header stamps."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = Path(path)
    size = path.stat().st_size
    if size == 0:
        raise FlightLogError(f"{path}: empty file (0 bytes), expected an MCAP recording")
    rows: list[tuple] = []
    name = topic
    with open(path, "rb") as fh:
        try:
            if fh.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                raise FlightLogError(f"{path}: byte 0: not an MCAP file (magic bytes missing)")
            fh.seek(0)
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            if summary is None:
                raise FlightLogError(f"{path}: MCAP has no summary section (truncated or still being written?)")
            channels = {cid: (ch.topic, summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas else "")
                        for cid, ch in summary.channels.items()}
            counts = dict(summary.statistics.channel_message_counts) if summary.statistics else {}
            _, name, stype = _choose_topic(path, channels, counts, topic)
            odom = stype == MCAP_TYPES[0]
            with _quiet():  # mcap_ros2 prints the schema it cannot parse before raising
                for _, _, msg, ros in reader.iter_decoded_messages(topics=[name]):
                    pose = ros.pose.pose if stype != MCAP_TYPES[2] else ros.pose
                    p, q = pose.position, pose.orientation
                    st = ros.header.stamp
                    lin = ros.twist.twist.linear if odom else None
                    rows.append((st.sec + st.nanosec * 1e-9, msg.log_time * 1e-9, p.x, p.y, p.z, q.w, q.x, q.y,
                                 q.z, *((lin.x, lin.y, lin.z) if odom else ())))
        except FlightLogError:
            raise
        except Exception as e:  # noqa: BLE001 - corrupted chunks (zstd/lz4 errors), bad CDR, truncated records:
            # any exception of the mcap, compression or CDR libraries on untrusted bytes means a corrupted file
            where = f" message {len(rows)} of topic {name!r}," if rows else ""
            kind = "McapError" if isinstance(e, McapError) else type(e).__name__
            raise FlightLogError(f"{path}:{where} near byte {fh.tell()}: corrupted MCAP ({kind}: "
                                 f"{str(e)[:200]})") from None
    if not rows:
        raise FlightLogError(f"{path}: topic {name!r} has no messages")
    a = np.asarray(rows, dtype=np.float64)
    stamp, logt = a[:, 0], a[:, 1]
    warnings = []
    if np.all(stamp == 0):
        warnings.append(f"topic {name}: all header stamps are zero; using log times")
        stamp = logt
    t = stamp - stamp[0]
    raw = RawLog(path=path, format="mcap", t=t, x=a[:, 2].copy(), y=a[:, 3].copy(), z=a[:, 4].copy(),
                 row_label="message", row0=0, warnings=warnings,
                 extra={"topic": name, "msg_type": stype,
                        "time_source": "header.stamp" if not warnings else "log_time"})
    qw, qx, qy, qz = a[:, 5], a[:, 6], a[:, 7], a[:, 8]
    with np.errstate(over="ignore", invalid="ignore"):   # a corrupted quaternion overflows: no yaw (0)
        qn = np.sqrt(qw ** 2 + qx ** 2 + qy ** 2 + qz ** 2)
    ok_q = qn > 1e-9
    qn = np.where(ok_q, qn, 1.0)
    qw, qx, qy, qz = qw / qn, qx / qn, qy / qn, qz / qn
    raw.yaw = np.where(ok_q, quat_yaw(qw, qx, qy, qz), 0.0)
    if odom:  # nav_msgs/Odometry twist is expressed in child_frame_id (body): rotate to the world frame
        v = _rotate(qw, qx, qy, qz, a[:, 9:12])
        raw.vx, raw.vy, raw.vz = v[:, 0].copy(), v[:, 1].copy(), v[:, 2].copy()
    fin = np.isfinite(a).all(axis=1)
    if not fin.all():
        i = int(np.argmin(fin))
        raise FlightLogError(f"{path}: message {i} of topic {name!r}: non-finite pose/stamp, expected finite numbers")
    if stamp[0] > 5e8:
        raw.t0_utc = datetime.fromtimestamp(stamp[0], UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")
    return raw


def read_ulog(path: str | Path) -> RawLog:
    """PX4 ULog: ``vehicle_local_position`` (NED -> ENU); ``vehicle_gps_position`` when there is no local one or
    the local one never has a valid position."""
    from pyulog import ULog

    path = Path(path)
    if path.stat().st_size == 0:
        raise FlightLogError(f"{path}: empty file (0 bytes), expected a PX4 ULog")
    with open(path, "rb") as fh:
        if fh.read(len(ULOG_MAGIC)) != ULOG_MAGIC:
            raise FlightLogError(f"{path}: byte 0: not a ULog file (magic bytes missing)")
    try:
        with _quiet():  # pyulog prints its corruption notices; file_corruption says the same, as a warning
            ulog = ULog(str(path), ["vehicle_local_position", "vehicle_gps_position"])
    except Exception as e:  # noqa: BLE001 -- pyulog raises a variety of exceptions on corrupted input
        raise FlightLogError(f"{path}: corrupted ULog ({type(e).__name__}: {str(e)[:200]})") from None
    data = {d.name: d.data for d in ulog.data_list if d.multi_id == 0}
    warnings = ["pyulog reported file corruption; data after the corrupted part may be missing"] \
        if ulog.file_corruption else []
    with np.errstate(invalid="ignore", over="ignore"):   # corrupted records: NaN/huge values are masked below
        return _ulog_raw(path, data, warnings)


def _ulog_raw(path: Path, data: dict, warnings: list[str]) -> RawLog:
    local = _ulog_local(path, data["vehicle_local_position"], warnings) if "vehicle_local_position" in data else None
    if local is not None and local.valid.any():
        return local
    # no local position, or one that is never valid (e.g. the EKF never had xy): the GPS receiver's fixes
    gps = _ulog_gps(path, data["vehicle_gps_position"], warnings) if "vehicle_gps_position" in data else None
    if gps is not None and (local is None or gps.fix_mask().any()):
        if local is not None:
            gps.warnings.append(f"vehicle_local_position has no valid position in its {local.n_raw_rows} messages; "
                                "using vehicle_gps_position")
        return gps
    if local is not None:
        return local   # rejected downstream: no usable position
    raise FlightLogError(f"{path}: ULog has neither vehicle_local_position nor vehicle_gps_position "
                         f"(topics: {', '.join(sorted(data)) or 'none'})")


def _ulog_local(path: Path, d: dict, warnings: list[str]) -> RawLog:
    """``vehicle_local_position`` (NED -> ENU), valid where xy/z are flagged valid and every value is finite."""
    for k in ("timestamp", "x", "y", "z"):
        if k not in d:
            raise FlightLogError(f"{path}: topic vehicle_local_position: field {k!r} missing")
    ts = d["timestamp"].astype(np.int64)
    raw = RawLog(path=path, format="ulog", t=(ts - ts[0]) / 1e6, x=d["y"].astype(np.float64),
                 y=d["x"].astype(np.float64), z=-d["z"].astype(np.float64), row_label="message", row0=0,
                 warnings=list(warnings), extra={"topic": "vehicle_local_position"})
    if all(k in d for k in ("vx", "vy", "vz")):
        raw.vx, raw.vy, raw.vz = (d["vy"].astype(np.float64), d["vx"].astype(np.float64),
                                  -d["vz"].astype(np.float64))
    if "heading" in d:
        raw.yaw = wrap_pi(np.pi / 2 - d["heading"].astype(np.float64))
    valid = np.ones(ts.shape[0], bool)
    for k in ("xy_valid", "z_valid"):
        if k in d:
            valid &= d[k].astype(bool)
    raw.valid = valid
    if raw.yaw is not None:
        raw.yaw[~np.isfinite(raw.yaw)] = 0.0
    for a in [raw.x, raw.y, raw.z] + [v for v in (raw.vx, raw.vy, raw.vz) if v is not None]:
        raw.valid &= np.isfinite(a)
    if "xy_global" in d and bool(d["xy_global"][0]) and "ref_lat" in d:
        raw.extra["reference"] = (float(d["ref_lat"][0]), float(d["ref_lon"][0]), float(d.get("ref_alt", [0])[0]))
    return raw


def _ulog_gps(path: Path, d: dict, warnings: list[str]) -> RawLog:
    """``vehicle_gps_position`` (geodetic), valid where the fix is 3-D or better."""
    if "timestamp" not in d:
        raise FlightLogError(f"{path}: topic vehicle_gps_position: field 'timestamp' missing")
    ts = d["timestamp"].astype(np.int64)
    if "latitude_deg" in d:
        lat, lon = d["latitude_deg"].astype(np.float64), d["longitude_deg"].astype(np.float64)
        alt = d["altitude_msl_m"].astype(np.float64)
    elif all(k in d for k in ("lat", "lon", "alt")):
        lat, lon, alt = d["lat"] * 1e-7, d["lon"] * 1e-7, d["alt"] * 1e-3
    else:
        raise FlightLogError(f"{path}: topic vehicle_gps_position: no latitude/longitude fields")
    raw = RawLog(path=path, format="ulog", t=(ts - ts[0]) / 1e6, lat=lat, lon=lon, alt=alt, row_label="message",
                 row0=0, warnings=list(warnings), extra={"topic": "vehicle_gps_position"})
    if all(k in d for k in ("vel_n_m_s", "vel_e_m_s", "vel_d_m_s")):
        raw.vx, raw.vy, raw.vz = (d["vel_e_m_s"].astype(np.float64), d["vel_n_m_s"].astype(np.float64),
                                  -d["vel_d_m_s"].astype(np.float64))
    valid = (d["fix_type"] >= 3) if "fix_type" in d else np.ones(ts.shape[0], bool)
    for a in [lat, lon, alt] + [v for v in (raw.vx, raw.vy, raw.vz) if v is not None]:
        valid = valid & np.isfinite(a)
    raw.valid = valid
    return raw
