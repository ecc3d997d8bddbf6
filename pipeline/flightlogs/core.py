"""What readers and the canonicaliser share: the raw-block and flight types, angles, geodetic -> ENU, the
resampling grid helpers (the canonicaliser itself is :mod:`pipeline.flightlogs.canon`)."""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl
import pymap3d

__all__ = ["RawLog", "Flight", "FlightMeta", "SAMPLE_COLUMNS", "quat_yaw", "wrap_pi", "heading_to_yaw", "unwrap"]

SAMPLE_COLUMNS = ("flight_id", "t", "x", "y", "z", "vx", "vy", "vz", "yaw", "lat", "lon", "alt", "valid")
_CHUNK = 1 << 15  # cache-sized blocks (the ~6 live temporaries of a chunk stay in L2)


@dataclass
class RawLog:
    """What a reader extracts, already in SI units: seconds, metres, m/s, radians (ENU yaw: 0 = east, CCW).

    Either ``lat``/``lon``/``alt`` (geodetic, degrees / metres) or ``x``/``y``/``z`` (local ENU metres) are set.
    ``valid`` marks rows the log itself flags as unusable (e.g. no GPS fix); ``row0`` is the file line of row 0
    (for messages). Velocities are ENU [m/s]; any of them may be None (then derived from positions)."""

    path: Path
    format: str
    t: np.ndarray
    lat: np.ndarray | None = None
    lon: np.ndarray | None = None
    alt: np.ndarray | None = None
    x: np.ndarray | None = None
    y: np.ndarray | None = None
    z: np.ndarray | None = None
    vx: np.ndarray | None = None
    vy: np.ndarray | None = None
    vz: np.ndarray | None = None
    yaw: np.ndarray | None = None
    valid: np.ndarray | None = None
    t0_utc: str | None = None
    alt_ref: float | None = None   # altitude of the log's zero height (take-off), used as the default origin alt
    alt_relative: bool = False     # alt is height above take-off only (no sea-level reference in the log)
    row0: int = 2
    row_label: str = "line"
    warnings: list[str] = field(default_factory=list)
    extra: dict = field(default_factory=dict)

    @property
    def geodetic(self) -> bool:
        return self.lat is not None

    @property
    def n_raw_rows(self) -> int:
        return int(self.t.shape[0])

    def fix_mask(self) -> np.ndarray:
        """Rows with a usable position: log validity, finite, and for geodetic logs a real fix (not 0,0)."""
        ok = np.ones(self.n_raw_rows, bool) if self.valid is None else self.valid.astype(bool).copy()
        if self.geodetic:
            ok &= ~((self.lat == 0.0) & (self.lon == 0.0))
            ok &= (np.abs(self.lat) <= 90.0) & (np.abs(self.lon) <= 180.0)
        return ok

    def first_fix(self) -> tuple[float, float, float] | None:
        if not self.geodetic:
            return None
        idx = np.flatnonzero(self.fix_mask())
        if idx.size == 0:
            return None
        i = idx[0]
        alt = self.alt_ref if self.alt_ref is not None else self.alt[i]
        return float(self.lat[i]), float(self.lon[i]), float(alt)


@dataclass(frozen=True)
class FlightMeta:
    """What canonicalisation found out about one log (typed; ``extra`` holds format-specific details such as
    the MCAP ``topic``, ``msg_type``, ``time_source`` or the ULog ``reference``)."""

    format: str
    n_raw_rows: int
    n_invalid_rows: int
    n_duplicate_rows: int
    n_backwards_rows: int
    n_rows_kept: int
    duration_s: float
    origin: tuple | None            # (lat, lon, alt) of the ENU origin, None for local-frame logs
    t0_utc: str | None
    n_samples: int
    n_valid_samples: int
    warnings: tuple = ()
    extra: dict = field(default_factory=dict)


@dataclass
class Flight:
    """A canonical flight: ``samples`` (polars, schema ``samples``) and its :class:`FlightMeta`."""

    samples: pl.DataFrame
    meta: FlightMeta


def wrap_pi(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi) (a float modulo only on the elements outside the range)."""
    a = np.array(a, dtype=np.float64, copy=True)
    out = (a < -np.pi) | (a >= np.pi)
    n_out = int(np.count_nonzero(out))
    if n_out == a.size and n_out:  # e.g. a long unwrapped yaw: the same operations without the fancy indexing
        np.add(a, np.pi, out=a)
        np.remainder(a, 2 * np.pi, out=a)
        np.subtract(a, np.pi, out=a)
    elif n_out:
        a[out] = (a[out] + np.pi) % (2 * np.pi) - np.pi
    if n_out:
        # a hair below -pi: (a + pi) % 2pi rounds to exactly 2pi, and the result to pi -- it is -pi
        a[a >= np.pi] = -np.pi
    return a


def unwrap(p: np.ndarray) -> np.ndarray:
    """``np.unwrap(p)`` (1-D, period 2 pi), bit for bit (tested), but with the modulo evaluated only where
    ``|diff| >= pi`` -- everywhere else numpy's correction is overwritten by 0 anyway."""
    p = np.asarray(p, dtype=np.float64)
    period = 2 * np.pi
    high = period / 2
    low = -high
    up = np.empty_like(p)
    if p.size == 0:
        return up
    dd = np.diff(p)
    ph = np.zeros_like(dd)
    big = np.flatnonzero(~(np.abs(dd) < high))  # NaN differences go this way too, as in numpy
    if big.size:
        d = dd[big]
        m = np.mod(d - low, period) + low
        np.copyto(m, high, where=(m == low) & (d > 0))
        ph[big] = m - d
    up[0] = p[0]
    np.add(p[1:], np.cumsum(ph), out=up[1:])
    return up


def heading_to_yaw(heading_deg: np.ndarray) -> np.ndarray:
    """Compass heading (degrees clockwise from north) -> ENU yaw (radians counter-clockwise from east)."""
    return wrap_pi(np.pi / 2 - np.radians(heading_deg))


def quat_yaw(w, x, y, z) -> np.ndarray:
    """Yaw (rotation about z) of a quaternion, radians (a corrupted, huge quaternion overflows quietly)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


_WGS84 = pymap3d.Ellipsoid.from_name("wgs84")
_A = _WGS84.semimajor_axis
_B = _WGS84.semiminor_axis
_A2 = _A**2              # the same Python-float constants pymap3d.geodetic2ecef uses
_BA2 = (_B / _A) ** 2


def _enu_block(lat, lon, alt, o_ecef, o_rot, e, nn, u):
    """pymap3d.geodetic2enu (WGS-84, degrees) written out: the same IEEE operations in the same order, so the
    result is bit-identical, but each trig function evaluated once (pymap3d computes cos(lat) three times,
    sin(lat) twice) and the temporaries reused in place."""
    x2, y2, z2 = o_ecef
    clat0, slat0, clon0, slon0 = o_rot
    r = np.radians(lat)
    cl = np.cos(r)
    sl = np.sin(r, out=r)
    nrm = np.multiply(_A, cl)
    tmp = np.multiply(_B, sl)
    np.hypot(nrm, tmp, out=nrm)
    np.divide(_A2, nrm, out=nrm)                   # N, radius of curvature in the prime vertical
    nac = np.add(nrm, alt)
    np.multiply(nac, cl, out=nac)                  # (N + alt) * cos(lat)
    np.multiply(nrm, _BA2, out=nrm)
    np.add(nrm, alt, out=nrm)
    np.multiply(nrm, sl, out=nrm)                  # z = (N * (b/a)^2 + alt) * sin(lat)
    np.subtract(nrm, z2, out=nrm)                  # dz
    lr = np.radians(lon)
    dx = np.cos(lr, out=cl)
    np.multiply(nac, dx, out=dx)                   # x = (N + alt) * cos(lat) * cos(lon)
    dy = np.sin(lr, out=lr)
    np.multiply(nac, dy, out=dy)                   # y = (N + alt) * cos(lat) * sin(lon)
    np.subtract(dx, x2, out=dx)
    np.subtract(dy, y2, out=dy)
    # uvw2enu
    t = np.multiply(clon0, dx, out=nac)
    np.multiply(slon0, dy, out=tmp)
    np.add(t, tmp, out=t)                          # t = cos(lon0) * u + sin(lon0) * v
    np.multiply(-slon0, dx, out=e)
    np.multiply(clon0, dy, out=tmp)
    np.add(e, tmp, out=e)                          # East = -sin(lon0) * u + cos(lon0) * v
    np.multiply(clat0, t, out=u)
    np.multiply(slat0, nrm, out=tmp)
    np.add(u, tmp, out=u)                          # Up = cos(lat0) * t + sin(lat0) * w
    np.multiply(-slat0, t, out=nn)
    np.multiply(clat0, nrm, out=tmp)
    np.add(nn, tmp, out=nn)                        # North = -sin(lat0) * t + cos(lat0) * w


def _enu(lat, lon, alt, origin: tuple[float, float, float]):
    """WGS84 geodetic -> local ENU, equal bit for bit to ``pymap3d.geodetic2enu`` (tested), in cache-sized
    chunks on two threads (numpy releases the GIL)."""
    lat = np.ascontiguousarray(lat, dtype=np.float64)
    lon = np.ascontiguousarray(lon, dtype=np.float64)
    alt = np.ascontiguousarray(alt, dtype=np.float64)
    n = lat.shape[0]
    e, nn, u = np.empty(n), np.empty(n), np.empty(n)
    lat0, lon0, h0 = origin
    o_ecef = pymap3d.geodetic2ecef(lat0, lon0, h0)  # the scalar origin exactly as pymap3d computes it
    r_lat0, r_lon0 = np.radians(lat0), np.radians(lon0)
    o_rot = (np.cos(r_lat0), np.sin(r_lat0), np.cos(r_lon0), np.sin(r_lon0))

    def work(s):
        sl = slice(s, s + _CHUNK)
        _enu_block(lat[sl], lon[sl], alt[sl], o_ecef, o_rot, e[sl], nn[sl], u[sl])

    starts = range(0, n, _CHUNK)
    if n > 2 * _CHUNK:
        with ThreadPoolExecutor(max_workers=2) as pool:
            list(pool.map(work, starts))
    else:
        for s in starts:
            work(s)
    return e, nn, u


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), ends.tolist()))


def _derivative(pos: np.ndarray, valid: np.ndarray, rate: float, smooth_s: float) -> np.ndarray:
    from scipy.signal import savgol_filter

    out = np.full(pos.shape[0], np.nan)
    win = max(3, int(round(smooth_s * rate)) | 1)
    for a, b in _runs(valid):
        seg = pos[a:b]
        if seg.shape[0] >= win:
            out[a:b] = savgol_filter(seg, win, 2, deriv=1, delta=1.0 / rate)
        elif seg.shape[0] >= 2:
            out[a:b] = np.gradient(seg, 1.0 / rate)
        else:
            out[a:b] = 0.0
    return out
