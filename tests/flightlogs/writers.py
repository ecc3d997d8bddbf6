"""Fixture writers: a known trajectory written in every supported format (documented layouts)."""
from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import polars as pl
import pymap3d

ORIGIN = (44.4027, 8.9605, 30.0)
FT, MPH = 0.3048, 0.44704
EUROC_HEADER = ("#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], "
                "v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], "
                "b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], "
                "b_a_RS_S_z [m s^-2]")


def circle(duration: float = 30.0, rate: float = 10.0, radius: float = 20.0, period: float = 60.0):
    """ENU circle climbing slowly: t, pos (n,3), vel (n,3), yaw (direction of motion, ENU)."""
    t = np.arange(int(round(duration * rate)) + 1) / rate
    w = 2 * np.pi / period
    pos = np.column_stack([radius * np.cos(w * t), radius * np.sin(w * t), 5.0 + 0.1 * t])
    vel = np.column_stack([-radius * w * np.sin(w * t), radius * w * np.cos(w * t), np.full(t.size, 0.1)])
    yaw = np.arctan2(vel[:, 1], vel[:, 0])
    return t, pos, vel, yaw


def quat_from_yaw(yaw):
    return np.cos(yaw / 2), np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2)  # w, x, y, z


def airdata_frame(t, pos, vel, yaw, units="imperial", n_nofix=0, origin=ORIGIN) -> pl.DataFrame:
    lat, lon, alt = pymap3d.enu2geodetic(pos[:, 0], pos[:, 1], pos[:, 2], *origin)
    lat, lon = lat.copy(), lon.copy()
    lat[:n_nofix] = 0.0
    lon[:n_nofix] = 0.0
    lf, lu = (FT, "feet") if units == "imperial" else (1.0, "meters")
    sf, su = {"imperial": (MPH, "mph"), "metric": (1.0, "m/s"), "kph": (1 / 3.6, "kph")}[units]
    heading = (90.0 - np.degrees(yaw)) % 360.0
    return pl.DataFrame({
        "time(millisecond)": np.round(t * 1000).astype(np.int64),
        "datetime(utc)": ["2024-05-01 12:00:00"] * t.size, "latitude": lat, "longitude": lon,
        f"height_above_takeoff({lu})": (alt - origin[2]) / lf, f"speed({su})": np.hypot(vel[:, 0], vel[:, 1]) / sf,
        f" xSpeed({su})": vel[:, 1] / sf, f" ySpeed({su})": vel[:, 0] / sf, f" zSpeed({su})": -vel[:, 2] / sf,
        " compass_heading(degrees)": heading, "flycState": ["P-GPS"] * t.size,
        "message": pl.Series([None] * t.size, dtype=pl.Utf8)})


def write_airdata(path: Path, *args, **kw) -> Path:
    airdata_frame(*args, **kw).write_csv(path)
    return path


def write_dji(path: Path, t, pos, vel, yaw, units="m", origin=ORIGIN) -> Path:
    lat, lon, alt = pymap3d.enu2geodetic(pos[:, 0], pos[:, 1], pos[:, 2], *origin)
    lf, sf, su = (1.0, 1.0, "m/s") if units == "m" else (FT, MPH, "MPH")
    base = np.datetime64("2024-05-01T12:00:00.000")
    stamps = (base + (t * 1000).round().astype("timedelta64[ms]")).astype(str)
    pl.DataFrame({
        "CUSTOM.date [local]": ["5/1/2024"] * t.size,
        "CUSTOM.updateTime": [s.replace("-", "/").replace("T", " ") for s in stamps],
        "OSD.flyTime [s]": t, "OSD.latitude": lat, "OSD.longitude": lon,
        f"OSD.height [{units}]": (alt - origin[2]) / lf,
        f"OSD.xSpeed [{su}]": vel[:, 1] / sf, f"OSD.ySpeed [{su}]": vel[:, 0] / sf,
        f"OSD.zSpeed [{su}]": -vel[:, 2] / sf,
        "OSD.yaw": (90.0 - np.degrees(yaw) + 180.0) % 360.0 - 180.0, "OSD.flycState": ["P-GPS"] * t.size,
    }).write_csv(path)
    return path


def write_euroc(path: Path, t, pos, vel, yaw, t0_ns: int = 1403636579758555392) -> Path:
    w, x, y, z = quat_from_yaw(yaw)
    ns = t0_ns + np.round(t * 1e9).astype(np.int64)
    with open(path, "w") as fh:
        fh.write(EUROC_HEADER + "\n")
        for i in range(t.size):
            vals = ([pos[i, 0], pos[i, 1], pos[i, 2], w[i], x[i], y[i], z[i], vel[i, 0], vel[i, 1], vel[i, 2]]
                    + [0.0] * 6)
            fh.write(f"{ns[i]}," + ",".join(f"{v:.9f}" for v in vals) + "\n")
    return path


def write_tum(path: Path, t, pos, yaw, t0: float = 1700000000.0) -> Path:
    w, x, y, z = quat_from_yaw(yaw)
    with open(path, "w") as fh:
        fh.write("# TUM trajectory written by the test suite\n# timestamp tx ty tz qx qy qz qw\n")
        for i in range(t.size):
            if i == t.size // 2:
                fh.write("# a comment in the middle\n\n")
            fh.write(f"{t0 + t[i]:.6f}  {pos[i, 0]:.6f} {pos[i, 1]:.6f}\t{pos[i, 2]:.6f} {x[i]:.9f} {y[i]:.9f} "
                     f"{z[i]:.9f} {w[i]:.9f}\n")
    return path


# ---- ROS 2 MCAP (mcap-ros2-support writer) --------------------------------------------------------------
_HEADER_DEF = """builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec"""
_POSE_DEF = """Point position
Quaternion orientation
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1"""
POSE_STAMPED_DEF = f"""std_msgs/Header header
geometry_msgs/Pose pose
================================================================================
MSG: std_msgs/Header
{_HEADER_DEF}
================================================================================
MSG: geometry_msgs/Pose
{_POSE_DEF.replace('Point position', 'geometry_msgs/Point position')
          .replace('Quaternion orientation', 'geometry_msgs/Quaternion orientation')}"""


def write_mcap(path: Path, t, pos, yaw, topic="/vio/pose", stamp0: float = 1700000000.0,
               log_offset: float = 5.0, extra_topic: bool = True) -> Path:
    from mcap_ros2.writer import Writer

    w, x, y, z = quat_from_yaw(yaw)
    with open(path, "wb") as fh:
        wr = Writer(fh)
        sch = wr.register_msgdef("geometry_msgs/msg/PoseStamped", POSE_STAMPED_DEF)
        for i in range(t.size):
            st = stamp0 + t[i]
            sec = int(np.floor(st))
            msg = {"header": {"stamp": {"sec": sec, "nanosec": int(round((st - sec) * 1e9))}, "frame_id": "map"},
                   "pose": {"position": {"x": pos[i, 0], "y": pos[i, 1], "z": pos[i, 2]},
                            "orientation": {"x": x[i], "y": y[i], "z": z[i], "w": w[i]}}}
            lt = int((st + log_offset) * 1e9)  # log times deliberately offset from header stamps
            wr.write_message(topic, sch, msg, log_time=lt, publish_time=lt)
            if extra_topic and i % 10 == 0:
                wr.write_message("/other/pose", sch, msg, log_time=lt, publish_time=lt)
        wr.finish()
    return path


# ---- PX4 ULog (written by hand in the documented format) -------------------------------------------------
def _msg(mtype: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), mtype[0]) + payload


def write_ulog(path: Path, t, pos, vel, yaw, ref=(47.39, 8.54, 400.0)) -> Path:
    """ULog v1: header, flag bits, format + subscription of vehicle_local_position (NED), data messages."""
    fields = ("uint64_t timestamp;float x;float y;float z;float vx;float vy;float vz;float heading;bool xy_valid;"
              "bool z_valid;bool xy_global;double ref_lat;double ref_lon;float ref_alt;")
    out = bytearray(b"ULog\x01\x12\x35" + struct.pack("<BQ", 1, 0))
    out += _msg(b"B", bytes(8) + bytes(8) + bytes(24))
    out += _msg(b"F", f"vehicle_local_position:{fields}".encode())
    out += _msg(b"A", struct.pack("<BH", 0, 0) + b"vehicle_local_position")
    heading = np.pi / 2 - yaw
    for i in range(t.size):
        payload = struct.pack("<Q7f3?2df", int(1_000_000 + t[i] * 1e6), pos[i, 1], pos[i, 0], -pos[i, 2],
                              vel[i, 1], vel[i, 0], -vel[i, 2], heading[i], True, True, True, ref[0], ref[1], ref[2])
        out += _msg(b"D", struct.pack("<H", 0) + payload)
    Path(path).write_bytes(bytes(out))
    return path


# ---- MAVLink telemetry log (packets encoded by pymavlink, each after an 8-byte big-endian µs time) ---------
def write_tlog(path: Path, t, pos, vel, yaw, origin=ORIGIN, t0: float = 1_700_000_000.0, n_nofix: int = 3,
               mission: list | None = None, current: list | None = None, sysid: int = 1, v1: bool = False) -> Path:
    """A tlog of one vehicle: HEARTBEAT (GUIDED, then AUTO after a third of the flight), GLOBAL_POSITION_INT and
    ATTITUDE at every row of ``t`` (lat = lon = 0 for the first ``n_nofix`` rows), the ground station's
    MISSION_ITEM_INT upload of ``mission`` [(seq, command, lat, lon, alt)] sent twice (a re-read) and
    MISSION_CURRENT ``current`` [(t, seq)]."""
    import os

    import pymap3d

    os.environ.setdefault("MAVLINK20", "1")
    if v1:
        from pymavlink.dialects.v10 import ardupilotmega as mav
    else:
        from pymavlink.dialects.v20 import ardupilotmega as mav
    veh = mav.MAVLink(None, srcSystem=sysid, srcComponent=1)
    gcs = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    recs: list[tuple[float, bytes]] = []
    lat, lon, alt = pymap3d.enu2geodetic(pos[:, 0], pos[:, 1], pos[:, 2], *origin)
    for k, item in enumerate((mission or []) * 2):
        seq, cmd, la, lo, al = item
        m = mav.MAVLink_mission_item_int_message(sysid, 1, seq, 3, cmd, 0, 1, 0, 0, 0, 0, int(round(la * 1e7)),
                                                 int(round(lo * 1e7)), al)
        recs.append((t0 - 5.0 + 0.01 * k, m.pack(gcs)))
    for i, ti in enumerate(t):
        ts = t0 + float(ti)
        mode = 4 if ti < t[-1] / 3 else 3          # ArduCopter GUIDED, then AUTO
        recs.append((ts, mav.MAVLink_heartbeat_message(2, 3, 81, mode, 4, 3).pack(veh)))
        fix = i >= n_nofix
        hdg = int(round((np.degrees(np.pi / 2 - yaw[i]) % 360.0) * 100))
        recs.append((ts + 0.001, mav.MAVLink_global_position_int_message(
            int(ti * 1000), int(round(lat[i] * 1e7)) if fix else 0, int(round(lon[i] * 1e7)) if fix else 0,
            int(round(alt[i] * 1000)), int(round(pos[i, 2] * 1000)), int(round(vel[i, 1] * 100)),
            int(round(vel[i, 0] * 100)), int(round(-vel[i, 2] * 100)), hdg).pack(veh)))
        recs.append((ts + 0.002, mav.MAVLink_attitude_message(int(ti * 1000), 0.0, 0.0, float(np.pi / 2 - yaw[i]),
                                                             0.0, 0.0, 0.0).pack(veh)))
    for ts, seq in current or []:
        recs.append((t0 + ts + 0.003, mav.MAVLink_mission_current_message(seq).pack(veh)))
    recs.sort(key=lambda r: r[0])
    Path(path).write_bytes(b"".join(struct.pack(">Q", int(round(ts * 1e6))) + b for ts, b in recs))
    return path


# ---- ArduPilot DataFlash log (written by hand in the documented format: FMT messages, then the data) --------
_DF_FMT = {  # name: (id, struct format, DataFlash format letters, columns)
    "POS": (200, "<QiifB", "QLLfB", "TimeUS,Lat,Lng,Alt,I"),
    "GPS": (201, "<QBiiffff", "QBLLffff", "TimeUS,Status,Lat,Lng,Alt,Spd,GCrs,VZ"),
    "ATT": (202, "<Qfff", "Qfff", "TimeUS,Roll,Pitch,Yaw"),
    "MODE": (203, "<Q16s", "QN", "TimeUS,Mode"),
    "CMD": (204, "<QHHHfffB", "QHHHfffB", "TimeUS,CTot,CNum,CId,Lat,Lng,Alt,Frame"),
}


def _df(mid: int, payload: bytes) -> bytes:
    return b"\xa3\x95" + bytes([mid]) + payload


def write_dataflash(path: Path, t, pos, vel, yaw, origin=ORIGIN, n_nofix: int = 3, mission: list | None = None) -> Path:
    """A DataFlash log: FMT of FMT and of POS, GPS, ATT, MODE and CMD; then per row of ``t`` a GPS (status 1 for
    the first ``n_nofix`` rows, else 3), a POS and an ATT message; MODE GUIDED then AUTO; ``mission`` as CMD."""
    import pymap3d

    out = bytearray(_df(128, struct.pack("<BB4s16s64s", 128, 89, b"FMT", b"BBnNZ", b"Type,Length,Name,Format,Columns")))
    for name, (mid, sf, letters, cols) in _DF_FMT.items():
        out += _df(128, struct.pack("<BB4s16s64s", mid, 3 + struct.calcsize(sf), name.encode(), letters.encode(),
                                    cols.encode()))
    lat, lon, alt = pymap3d.enu2geodetic(pos[:, 0], pos[:, 1], pos[:, 2], *origin)
    for k, (seq, cmd, la, lo, al) in enumerate(mission or []):
        out += _df(204, struct.pack("<QHHHfffB", 1000 + k, len(mission), seq, cmd, la, lo, al, 3))
    out += _df(203, struct.pack("<Q16s", 500_000, b"GUIDED"))
    for i, ti in enumerate(t):
        us = int(1_000_000 + ti * 1e6)
        if ti >= t[-1] / 3 and (i == 0 or t[i - 1] < t[-1] / 3):
            out += _df(203, struct.pack("<Q16s", us, b"AUTO"))
        fix = i >= n_nofix
        spd = float(np.hypot(vel[i, 0], vel[i, 1]))
        crs = float(np.degrees(np.arctan2(vel[i, 0], vel[i, 1])) % 360.0)
        out += _df(201, struct.pack("<QBiiffff", us, 3 if fix else 1, int(round(lat[i] * 1e7)) if fix else 0,
                                    int(round(lon[i] * 1e7)) if fix else 0, alt[i], spd, crs, -vel[i, 2]))
        out += _df(200, struct.pack("<QiifB", us + 1, int(round(lat[i] * 1e7)) if fix else 0,
                                    int(round(lon[i] * 1e7)) if fix else 0, alt[i], 0))
        out += _df(202, struct.pack("<Qfff", us + 2, 0.0, 0.0, float(np.degrees(np.pi / 2 - yaw[i]) % 360.0)))
    Path(path).write_bytes(bytes(out))
    return path


def square_mission(origin=ORIGIN, half: float = 15.0) -> list:
    """A MAVLink mission about ``origin``: home, take-off, the four corners of a square, land."""
    corners = [(half, half), (-half, half), (-half, -half), (half, -half)]
    wps = [pymap3d.enu2geodetic(x, y, 10.0, *origin)[:2] for x, y in corners]
    return [(0, 16, *origin), (1, 22, 0.0, 0.0, 10.0)] + [(2 + k, 16, la, lo, 10.0) for k, (la, lo) in
                                                           enumerate(wps)] + [(6, 21, 0.0, 0.0, 0.0)]


def write_pose_table(path: Path, t, pos, yaw, t0: float = 1_700_000_000.0) -> Path:
    """A lab pose table: ``t,x,y,z,qx,qy,qz,qw`` (Unix seconds, metres, a unit quaternion), comma separated."""
    w, qx, qy, qz = quat_from_yaw(yaw)
    rows = [f"{t0 + ti:.4f},{p[0]:.5f},{p[1]:.5f},{p[2]:.5f},{a:.6f},{b:.6f},{c:.6f},{d:.6f}"
            for ti, p, a, b, c, d in zip(t, pos, qx, qy, qz, w)]
    Path(path).write_text("t,x,y,z,qx,qy,qz,qw\n" + "\n".join(rows) + "\n")
    return path
