"""The canonicaliser: raw blocks (SI arrays from any reader) -> canonical ``samples`` and a :class:`FlightMeta`.

Canonical means: local ENU metres about an origin (given, else the log's first fix), a fixed-rate grid from the
first raw timestamp, grid points in gaps (> ``gap_s``) or without a fix null with ``valid = false``, yaw
unwrapped then wrapped to [-pi, pi), velocities from the log or, when it has none, Savitzky-Golay derivatives
of the resampled positions.

Every path (``read_log``, the ``ingest`` stage, ``flyinf ingest``) feeds a log through one
:class:`Canonicaliser`, as one block (small files, binary logs) or as consecutive blocks of rows (large text
logs, bounded working memory). The result is the same either way: each block carries the last kept raw sample,
the running maximum timestamp and the unwrapped yaw into the next; the few things only a whole-file view can
do -- sort rows that reach back before an earlier block, apply an altitude reference that appears only after
rows were placed -- raise :class:`Restart` and the file is fed again as one block."""
from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow as pa

from pipeline.errors import FlightLogError
from pipeline.flightlogs._resample import interp_rows, plausible_rows, valid_grid
from pipeline.flightlogs.config import CanonConfig
from pipeline.flightlogs.core import (
    SAMPLE_COLUMNS,
    Flight,
    FlightMeta,
    RawLog,
    _derivative,
    _enu,
    unwrap,
    wrap_pi,
)

__all__ = ["Canonicaliser", "Restart", "canonicalise", "feed_blocks"]

_FLOATS = ("x", "y", "z", "vx", "vy", "vz", "yaw", "lat", "lon", "alt")
_GRID_COLUMNS = ("t",) + _FLOATS + ("valid",)


class Restart(Exception):
    """Block by block cannot give the whole-file result for this log: feed it again as one block."""


def _f64(v: np.ndarray, valid: np.ndarray | None = None) -> pa.Array:
    """float64 Arrow array over ``v`` (zero-copy), null where ``valid`` is false or ``v`` is NaN. ``pa.array``
    on a numpy array would import pandas (~0.5 CPU-s per process)."""
    v = np.ascontiguousarray(v, dtype=np.float64)
    nan = np.isnan(v)
    if nan.any():
        valid = ~nan if valid is None else valid & ~nan
    if valid is None:
        return pa.Array.from_buffers(pa.float64(), v.size, [None, pa.py_buffer(v)], null_count=0)
    bits = pa.py_buffer(np.packbits(valid, bitorder="little"))
    return pa.Array.from_buffers(pa.float64(), v.size, [bits, pa.py_buffer(v)], null_count=int(v.size - valid.sum()))


def _bool(b: np.ndarray) -> pa.Array:
    return pa.Array.from_buffers(pa.bool_(), b.size, [None, pa.py_buffer(np.packbits(b, bitorder="little"))],
                                 null_count=0)


def _rows(sel: np.ndarray, n: int):
    """``sel`` (sorted row indices) as a slice when it is one contiguous run (no gather copies)."""
    if sel.size == n:
        return slice(None)
    if sel.size and sel[-1] - sel[0] + 1 == sel.size:
        return slice(int(sel[0]), int(sel[-1]) + 1)
    return sel


class Canonicaliser:
    """Feed a log's raw blocks in file order with :meth:`feed`, then :meth:`flight` (or :meth:`finish`).

    With ``emit``, each grid block goes to ``emit`` (an Arrow table of the ``samples`` columns without
    ``flight_id``) as soon as it is complete instead of being kept, so the flight is never held whole -- except
    a log without velocity columns, whose derivatives need the whole grid: its blocks are emitted by
    :meth:`finish`. The emitted blocks are exactly the tables :meth:`finish` would return."""

    def __init__(self, path: str | Path, config: CanonConfig, origin=None, flight_id: str | None = None,
                 emit: Callable[[pa.Table], None] | None = None):
        self.path = Path(path)
        self.emit = emit
        self.config = config
        self.origin = None if origin is None else tuple(float(v) for v in origin)
        self.flight_id = flight_id if flight_id is not None else self.path.name
        self.format: str | None = None
        self.geodetic = False
        self.alt_relative: bool | None = None
        self.derive = False          # no velocity columns: derived from the whole grid in finish()
        self.t0_utc = None
        self.extra: dict = {}
        self.reader_warnings: list[str] = []
        self.n_raw = self.n_invalid = self.n_dup = self.n_back = self.n_kept = 0
        self.first_back: tuple[str, float, float] | None = None
        self.n_implausible = 0
        self.first_implausible: str | None = None
        self.t_first: float | None = None
        self.run_max = -np.inf
        self.k_next = 0              # next grid index to emit
        self.n_valid = 0
        self.carry: dict | None = None   # the last kept raw sample so far (starts the next block's interpolation)
        self.parts: list[dict] = []      # grid blocks: column -> numpy array, plus the validity
        self._done = False

    # ------------------------------------------------------------------------------------------------ feed
    def feed(self, raw: RawLog, last: bool) -> None:
        """Add the next block of raw rows (``last``: no more rows follow)."""
        if self.format is None:
            self.format, self.geodetic, self.t0_utc = raw.format, raw.geodetic, raw.t0_utc
            self.extra = dict(raw.extra)
            self.derive = any(getattr(raw, k) is None for k in ("vx", "vy", "vz"))
        for w in raw.warnings:
            if w not in self.reader_warnings:
                self.reader_warnings.append(w)
        n = raw.n_raw_rows
        if n:
            self._rows(raw, n)
        if last:
            self._grid(last=True)

    def _rows(self, raw: RawLog, n: int) -> None:
        t = raw.t
        if not np.all(np.isfinite(t)):
            bad = int(np.argmax(~np.isfinite(t)))
            raise self._error(f"{raw.row_label} {raw.row0 + bad}: timestamp is {t[bad]}, expected a finite number")
        prev_max = self.run_max
        order = None
        if t[0] < prev_max or np.any(t[1:] < t[:-1]):
            if self.n_raw and float(t.min()) < prev_max:
                raise Restart(f"{self.path}: rows reach back before an earlier block")
            rm = np.maximum.accumulate(t)
            back = np.empty(n, bool)
            back[0] = t[0] < prev_max
            back[1:] = t[1:] < rm[:-1]
            nb = int(np.count_nonzero(back))
            if nb:
                if self.first_back is None:
                    i = int(np.argmax(back))
                    self.first_back = (f"{raw.row_label} {raw.row0 + i}", float(t[i]),
                                       float(rm[i - 1] if i else prev_max))
                self.n_back += nb
                order = np.argsort(t, kind="stable")
        ts = t if order is None else t[order]
        self._check_gaps(raw, ts, order, prev_max)
        dup = np.empty(n, bool)
        dup[0] = ts[0] == prev_max
        np.equal(ts[1:], ts[:-1], out=dup[1:])
        n_dup = int(np.count_nonzero(dup))
        self.n_dup += n_dup
        self.run_max = max(prev_max, float(ts[-1]))
        self.n_raw += n
        if self.t_first is None:
            self.t_first = float(ts[0])
        fix = raw.fix_mask()
        if order is not None:
            fix = fix[order]
        n_fix = int(np.count_nonzero(fix))
        self.n_invalid += n - n_fix
        if raw.geodetic:
            if self.alt_relative is not None and raw.alt_relative != self.alt_relative and self.n_kept:
                raise Restart(f"{self.path}: the altitude reference appears only after rows were placed")
            self.alt_relative = raw.alt_relative
            if self.origin is None and n_fix:
                self.origin = raw.first_fix()
        if n_fix == n and not n_dup and order is None:
            rows, n_sel = slice(None), n
        else:
            sel = np.flatnonzero(fix & ~dup)
            if order is not None:
                sel = order[sel]
                rows = sel
            else:
                rows = _rows(sel, n)
            n_sel = sel.size
        self.n_kept += n_sel
        self._grid(last=False, raw=raw, rows=rows, n_sel=n_sel)

    def _check_gaps(self, raw: RawLog, ts: np.ndarray, order, prev_max: float) -> None:
        """A forward jump longer than ``max_gap_s`` (a corrupted stamp) is an error naming its row: the grid would
        span it."""
        gap = self.config.max_gap_s
        if ts.size > 1 and float(ts[-1] - ts[0]) <= gap and not (np.isfinite(prev_max) and ts[0] - prev_max > gap):
            return  # the usual case: the whole block is shorter than one allowed gap
        d = np.diff(ts, prepend=prev_max if np.isfinite(prev_max) else ts[0])
        if np.any(d > gap):
            j = int(np.argmax(d > gap))
            i = j if order is None else int(order[j])
            raise self._error(f"{raw.row_label} {raw.row0 + i}: timestamp jumps forward by {float(d[j]):.6g} s "
                              f"(more than max_gap_s {self.config.max_gap_s:g} s): a corrupted timestamp?")

    # ------------------------------------------------------------------------------------------------ grid
    def _body(self, raw: RawLog, rows) -> dict:
        """This block's kept raw samples (views where they are contiguous), t relative to the first stamp."""
        body = {"t": raw.t[rows] - self.t_first}
        if raw.geodetic:
            lat, lon, alt = raw.lat[rows], raw.lon[rows], raw.alt[rows]
            if raw.alt_relative and self.origin is not None and raw.alt_ref is not None:
                alt = alt + (self.origin[2] - raw.alt_ref)  # take-off placed at the origin's altitude
            body["x"], body["y"], body["z"] = _enu(lat, lon, alt, self.origin)
            body.update(lat=lat, lon=lon, alt=alt)
        else:
            body.update(x=raw.x[rows], y=raw.y[rows], z=raw.z[rows])
        if not self.derive:
            body.update(vx=raw.vx[rows], vy=raw.vy[rows], vz=raw.vz[rows])
        if raw.yaw is not None:
            yw = raw.yaw[rows]
            prev = self.carry.get("yaw") if self.carry is not None else None
            body["yaw"] = unwrap(np.concatenate(([prev], yw)))[1:] if prev is not None else unwrap(yw)
        return body

    def _plausible(self, body: dict, raw: RawLog, rows) -> dict:
        """Drop the kept rows that are physically impossible: a logged speed above ``max_speed`` (or infinite),
        a non-finite position, or a position more than ``max_speed * dt`` from the last plausible row (a bit
        flip, a GPS glitch). Nothing is copied when every row passes (the usual case)."""
        vmax = self.config.max_speed
        ok = np.ones(body["t"].size, bool)
        if "vx" in body:
            with np.errstate(over="ignore", invalid="ignore"):   # 1e300 m/s overflows to inf: rejected
                sp = np.sqrt(body["vx"] ** 2 + body["vy"] ** 2 + body["vz"] ** 2)
            ok &= ~(sp > vmax)              # NaN (velocity unknown) passes; inf does not
        c = self.carry
        prev = np.array([c["t"], c["x"], c["y"], c["z"]] if c is not None else [np.nan] * 4)
        keep = plausible_rows(body["t"], body["x"], body["y"], body["z"], ok, prev, vmax)
        n_bad = int(keep.size - np.count_nonzero(keep))
        if not n_bad:
            return body
        if self.first_implausible is None:
            j = int(np.argmin(keep))
            i = (rows.start or 0) + j if isinstance(rows, slice) else int(rows[j])
            why = (f"logged speed {float(sp[j]):.4g} m/s" if "vx" in body and not ok[j]
                   else "non-finite position" if not all(np.isfinite(body[k][j]) for k in "xyz")
                   else "position jump")
            self.first_implausible = f"{raw.row_label} {raw.row0 + i} ({why})"
        self.n_implausible += n_bad
        self.n_kept -= n_bad
        if not keep.any():
            return {}
        return {k: v[keep] for k, v in body.items()}

    def _grid(self, last: bool, raw: RawLog | None = None, rows=None, n_sel: int = 0) -> None:
        """Emit the grid points up to this block's last kept sample (up to the last stamp when ``last``)."""
        if self.t_first is None:
            return
        rate = self.config.rate_hz
        tol = 1e-6 * max(1.0, rate)
        body = self._body(raw, rows) if n_sel else {}
        if body:
            body = self._plausible(body, raw, rows)
        c = self.carry
        if body:
            tv = np.concatenate(([c["t"]], body["t"])) if c is not None else body["t"]
        elif c is not None:
            tv = np.array([c["t"]])
        else:
            tv = None
        if last:
            k_end = int(np.floor((self.run_max - self.t_first) * rate + 1e-6))
        elif tv is not None:
            k_end = int(np.floor(tv[-1] * rate + 1e-6))
        else:
            return
        if body:
            self.carry = {k: v[-1] for k, v in body.items()}
        k_start = self.k_next
        n = k_end + 1 - k_start
        if n <= 0:
            return
        self.k_next = k_end + 1
        tg = np.arange(k_start, k_end + 1) / rate
        off = 1 if (c is not None and body) else 0  # body rows follow the carry in tv
        # raw stamps exactly on the grid (a 10 Hz DJI log at 10 Hz): copy values instead of interpolating
        on_grid, loc, ins, loc_b, ins_b, ident = False, None, None, None, None, False
        if tv is not None:
            tr = tv * rate
            kk = np.rint(tr)
            np.subtract(kk, tr, out=tr)
            np.abs(tr, out=tr)
            if np.all(tr < tol):
                on_grid = True
                loc = kk.astype(np.int64)
                loc -= k_start
                ins = (loc >= 0) & (loc < n)
                loc_b, ins_b = loc[off:], ins[off:]
                ident = bool(body) and loc_b.size == n and loc_b[0] == 0 and loc_b[-1] == n - 1 and bool(
                    np.all(np.diff(loc_b) == 1))  # raw sample j of the body on grid point j
        # a log that samples slower than gap_s allows (telemetry at ~1 Hz) gives its own tolerance: a gap is then a
        # missing message, not the stream's normal period
        gap_s = max(self.config.gap_s, float(self.extra.get("min_gap_s", 0.0)))
        vg = np.zeros(n, bool) if tv is None else valid_grid(tg, tv, gap_s)
        n_vg = int(np.count_nonzero(vg))
        keys = body.keys() if body else (c.keys() if c is not None else ())
        mode = "interp"
        if on_grid and int(np.count_nonzero(ins)) == n_vg and np.all(vg[loc[ins]]):
            mode = "same" if (ident and n_vg == n) else "scatter"  # "same": the values as they are
        with_carry = c is not None and (not body or bool(ins[0])) if mode == "scatter" else True

        def full(k):  # the raw samples behind tv: the carry (if any) then the body
            if c is not None and body:
                return np.concatenate(([c[k]], body[k]))
            return body[k] if body else np.array([c[k]])

        part = {"t": tg, "valid": vg}
        present = [k for k in _FLOATS if k in keys]
        if mode == "interp" and present:  # every column in one pass (np.interp would search the grid once per column)
            src = np.empty((len(present), tv.size))   # the rows of full(k), written in place (no per-column copies)
            for r, k in enumerate(present):
                if c is not None:
                    src[r, 0] = c[k]
                if body:
                    src[r, off:] = body[k]
            rows = interp_rows(tg, tv, src)
        for r, k in enumerate(present):
            if mode == "same":
                v = body[k]
            elif mode == "scatter":
                v = np.full(n, np.nan)
                if with_carry:  # the carry itself lands on this block's grid (or there is no body)
                    v[loc[ins]] = full(k)[ins]
                else:
                    v[loc_b[ins_b]] = body[k][ins_b]
            else:
                v = rows[r]
                if k == "yaw":
                    v[:] = wrap_pi(v)  # in place: the block's interpolated rows stay one array
                    part[k] = v
                    continue
            part[k] = wrap_pi(v) if k == "yaw" else v
        self.n_valid += n_vg
        if self.emit is not None and not self.derive:
            self.emit(self._table(part))
        else:
            self.parts.append(part)

    @staticmethod
    def _table(p: dict) -> pa.Table:
        """A grid block as Arrow (zero-copy over its arrays; nulls where not valid)."""
        vg = p["valid"]
        m = p["t"].size
        all_valid = bool(vg.all())
        cols = [_f64(p["t"])]
        for k in _FLOATS:
            cols.append(_f64(p[k], None if all_valid else vg) if k in p else pa.nulls(m, pa.float64()))
        cols.append(_bool(vg))
        return pa.Table.from_arrays(cols, names=list(_GRID_COLUMNS))

    # ---------------------------------------------------------------------------------------------- finish
    def _error(self, msg: str) -> FlightLogError:
        err = FlightLogError(f"{self.path}: {msg}")
        err.format, err.n_raw_rows = self.format, self.n_raw
        return err

    def finish(self) -> tuple[list[pa.Table], FlightMeta]:
        """The grid blocks (Arrow tables, ``samples`` columns without ``flight_id``; none left with ``emit``:
        they went there) and the meta. Raises :class:`FlightLogError` when the flight is unusable."""
        if self._done:
            raise RuntimeError("finish() called twice")
        self._done = True
        cfg = self.config
        if self.n_raw == 0:
            raise self._error("no data rows")
        if self.n_back > cfg.max_backwards_fraction * self.n_raw:
            where, t, prev = self.first_back
            raise self._error(f"{where}: timestamp {t:.6g} s goes backwards (previous maximum {prev:.6g} s); "
                              f"{self.n_back} of {self.n_raw} rows go backwards, expected at most "
                              f"{cfg.max_backwards_fraction:.0%}")
        if self.n_valid == 0:
            extra = (f"; {self.n_implausible} implausible (first at {self.first_implausible})"
                     if self.n_implausible else "")
            raise self._error(f"none of the {self.n_raw} rows has a usable position (no GPS fix / all rows "
                              f"flagged invalid{extra})")
        tracked = self.extra.get("tracked_fraction")
        if tracked is not None and tracked < cfg.min_tracked_fraction:
            raise self._error(f"only {tracked:.0%} of the {self.n_raw} rows are tracked (the rest are dropouts: empty "
                              f"or NaN cells), expected at least min_tracked_fraction {cfg.min_tracked_fraction:.0%}")
        if self.n_implausible > self.n_kept:
            raise self._error(f"{self.n_implausible} of {self.n_raw} rows are physically implausible (faster than "
                              f"max_speed {cfg.max_speed:g} m/s from the previous good row; first at "
                              f"{self.first_implausible}): more than the {self.n_kept} plausible ones, so the track "
                              "itself is in doubt")
        if self.derive and self.parts:  # Savitzky-Golay needs both sides of a sample: over the whole grid
            vg = np.concatenate([p["valid"] for p in self.parts])
            bounds = np.cumsum([0] + [p["t"].size for p in self.parts])
            for k, axis in (("vx", "x"), ("vy", "y"), ("vz", "z")):
                pos = np.concatenate([p.get(axis, np.full(p["t"].size, np.nan)) for p in self.parts])
                d = _derivative(pos, vg, cfg.rate_hz, cfg.smooth_s)
                for p, a, b in zip(self.parts, bounds[:-1], bounds[1:]):
                    p[k] = d[a:b]
        tables = []
        while self.parts:  # converted (and released) one block at a time
            tab = self._table(self.parts.pop(0))
            if self.emit is not None:
                self.emit(tab)
            else:
                tables.append(tab)
        warnings = list(self.reader_warnings)
        if self.n_back:
            warnings.append(f"{self.n_back} backwards timestamps sorted (first at {self.first_back[0]})")
        if self.n_dup:
            warnings.append(f"{self.n_dup} duplicate timestamps dropped")
        if self.n_invalid:
            warnings.append(f"{self.n_invalid} rows without a usable position fix marked invalid")
        if self.n_implausible:
            warnings.append(f"{self.n_implausible} implausible rows dropped (faster than max_speed "
                            f"{cfg.max_speed:g} m/s; first at {self.first_implausible})")
        o = self.origin if self.geodetic else None
        meta = FlightMeta(
            format=self.format, n_raw_rows=self.n_raw, n_invalid_rows=self.n_invalid, n_duplicate_rows=self.n_dup,
            n_backwards_rows=self.n_back, n_rows_kept=self.n_kept,
            duration_s=round(self.run_max - self.t_first, 9),
            origin=None if o is None else tuple(float(v) for v in o), t0_utc=self.t0_utc,
            n_samples=self.k_next, n_valid_samples=self.n_valid, warnings=tuple(warnings), extra=dict(self.extra))
        return tables, meta

    def flight(self) -> Flight:
        """The canonical :class:`Flight` (its samples are the grid blocks, not copied)."""
        tables, meta = self.finish()
        df = pl.from_arrow(pa.concat_tables(tables), rechunk=False)
        df = df.with_columns(pl.lit(self.flight_id, pl.Utf8).alias("flight_id")).select(SAMPLE_COLUMNS)
        return Flight(samples=df, meta=meta)


def feed_blocks(blocks: Iterable[tuple[RawLog, bool]], path: str | Path, config: CanonConfig, origin=None,
                flight_id: str | None = None, emit: Callable[[pa.Table], None] | None = None) -> Canonicaliser:
    """A :class:`Canonicaliser` fed one log given as ``(raw block, is_last)`` pairs in file order (then call
    :meth:`~Canonicaliser.flight` or :meth:`~Canonicaliser.finish`)."""
    can = Canonicaliser(path, config, origin=origin, flight_id=flight_id, emit=emit)
    for raw, last in blocks:
        can.feed(raw, last)
    return can


def canonicalise(raw: RawLog, config: CanonConfig, origin=None, flight_id: str | None = None) -> Flight:
    """Canonicalise a whole log held in memory (one block)."""
    return feed_blocks([(raw, True)], raw.path, config, origin=origin, flight_id=flight_id).flight()
