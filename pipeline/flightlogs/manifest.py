"""Experiment folders and their ``manifest.yaml`` (schema documented in data/raw/flights/README.md).

A manifest is untrusted input: it is parsed with ``yaml.safe_load`` and every file it names must stay inside the
experiment folder (after resolving symlinks)."""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pymap3d
import yaml

from pipeline.errors import ManifestError
from pipeline.flightlogs.detect import FORMATS
from pipeline.flightlogs.tables import TABLE_FIELDS, TableSpec

__all__ = ["FlightEntry", "Experiment", "load_manifest", "discover_experiments", "LOG_SUFFIXES", "to_local"]

LOG_SUFFIXES = (".csv", ".txt", ".tum", ".mcap", ".ulg", ".ulog", ".tlog", ".bin", ".log", ".tsv", ".dat")
_KEYS = {"experiment", "synthetic", "origin", "depot", "targets", "flights", "pilot_allocation", "description",
         "generator", "units", "seed"}


@dataclass(frozen=True)
class FlightEntry:
    path: Path           # resolved absolute path, inside the experiment folder
    # path relative to the experiment folder (posix); "<file>#<group>" for a vehicle of a wide table
    name: str
    uav_id: int
    format: str | None = None
    topic: str | None = None
    table: TableSpec | None = None   # a manifest's `format: table` description (columns, group, time unit, frame)


@dataclass(frozen=True)
class Experiment:
    experiment_id: str
    folder: Path
    flights: tuple[FlightEntry, ...]
    manifest: Path | None = None
    origin: tuple[float, float, float] | None = None
    depot: dict | None = None                      # {"x","y","z"} or {"lat","lon","alt"}
    targets: tuple[tuple[int, dict], ...] = ()     # (id, position)
    pilot_allocation: dict[int, tuple[int, ...]] | None = None
    synthetic: bool = False
    extra: dict = field(default_factory=dict)


def _num(v, key: str, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise ManifestError(f"{where}: {key}: got {v!r}, expected a finite number")
    return float(v)


def _position(v, key: str, where: str) -> dict:
    if not isinstance(v, dict):
        raise ManifestError(f"{where}: {key}: got {v!r}, expected a mapping with x, y[, z] or lat, lon[, alt]")
    if {"lat", "lon"} <= set(v):
        unknown = set(v) - {"lat", "lon", "alt", "id"}
        if unknown:
            raise ManifestError(f"{where}: {key}.{sorted(unknown)[0]}: unknown key (expected lat, lon, alt)")
        lat, lon = _num(v["lat"], f"{key}.lat", where), _num(v["lon"], f"{key}.lon", where)
        if abs(lat) > 90 or abs(lon) > 180:
            raise ManifestError(f"{where}: {key}: lat/lon ({lat}, {lon}) out of range")
        return {"lat": lat, "lon": lon, "alt": _num(v.get("alt", 0.0), f"{key}.alt", where)}
    if {"x", "y"} <= set(v):
        unknown = set(v) - {"x", "y", "z", "id"}
        if unknown:
            raise ManifestError(f"{where}: {key}.{sorted(unknown)[0]}: unknown key (expected x, y, z)")
        return {"x": _num(v["x"], f"{key}.x", where), "y": _num(v["y"], f"{key}.y", where),
                "z": _num(v.get("z", 0.0), f"{key}.z", where)}
    raise ManifestError(f"{where}: {key}: got keys {sorted(v)}, expected x, y[, z] or lat, lon[, alt]")


def to_local(pos: dict, origin: tuple[float, float, float] | None, where: str, key: str) -> tuple[float, float, float]:
    """A manifest position in the experiment's local ENU frame."""
    if "x" in pos:
        return pos["x"], pos["y"], pos["z"]
    if origin is None:
        raise ManifestError(f"{where}: {key}: geodetic position but the experiment has no origin (no manifest origin "
                            "and no GPS fix in any flight)")
    e, n, u = pymap3d.geodetic2enu(pos["lat"], pos["lon"], pos["alt"], *origin)
    return float(e), float(n), float(u)


def _inside(folder: Path, name, key: str, where: str) -> Path:
    if not isinstance(name, str) or not name.strip():
        raise ManifestError(f"{where}: {key}: got {name!r}, expected a file name relative to the experiment folder")
    p = Path(name)
    if p.is_absolute():
        raise ManifestError(f"{where}: {key}: {name!r} is an absolute path, expected a path inside the experiment "
                            "folder")
    target = (folder / p).resolve()
    if not target.is_relative_to(folder.resolve()):
        raise ManifestError(f"{where}: {key}: {name!r} escapes the experiment folder")
    if not target.is_file():
        raise ManifestError(f"{where}: {key}: {name!r} does not exist in {folder}")
    return target


def load_manifest(path: str | Path, experiment_id: str | None = None) -> Experiment:
    path = Path(path)
    folder = path.parent
    where = str(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f" line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ManifestError(f"{where}:{at}: malformed YAML ({getattr(e, 'problem', None) or e})") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ManifestError(f"{where}: cannot read manifest ({e})") from None
    if not isinstance(data, dict):
        raise ManifestError(f"{where}: expected a mapping at top level, got {type(data).__name__}")
    unknown = sorted(set(map(str, data)) - _KEYS)
    if unknown:
        raise ManifestError(f"{where}: {unknown[0]}: unknown key (known: {', '.join(sorted(_KEYS))})")
    exp_id = experiment_id or str(data.get("experiment") or folder.name)
    origin = None
    if data.get("origin") is not None:
        o = _position(data["origin"], "origin", where)
        if "lat" not in o:
            raise ManifestError(f"{where}: origin: expected lat, lon[, alt]")
        origin = (o["lat"], o["lon"], o["alt"])
    depot = _position(data["depot"], "depot", where) if data.get("depot") is not None else None
    targets = []
    raw_targets = data.get("targets") or []
    if not isinstance(raw_targets, list):
        raise ManifestError(f"{where}: targets: expected a list of {{id, x, y[, z]}} or {{id, lat, lon[, alt]}}")
    seen = set()
    for i, t in enumerate(raw_targets):
        key = f"targets[{i}]"
        if not isinstance(t, dict) or "id" not in t:
            raise ManifestError(f"{where}: {key}: expected a mapping with an id")
        tid = t["id"]
        if isinstance(tid, bool) or not isinstance(tid, int) or tid < 1:
            raise ManifestError(f"{where}: {key}.id: got {tid!r}, expected an integer >= 1 (0 is the depot)")
        if tid in seen:
            raise ManifestError(f"{where}: {key}.id: duplicate target id {tid}")
        seen.add(tid)
        targets.append((tid, _position(t, key, where)))
    raw_flights = data.get("flights")
    if not isinstance(raw_flights, list) or not raw_flights:
        raise ManifestError(f"{where}: flights: expected a non-empty list of {{file, uav}}")
    flights = []
    for i, f in enumerate(raw_flights):
        key = f"flights[{i}]"
        if not isinstance(f, dict) or "file" not in f:
            raise ManifestError(f"{where}: {key}: expected a mapping with 'file' and 'uav'")
        bad = sorted(set(f) - _FLIGHT_KEYS)
        if bad:
            raise ManifestError(f"{where}: {key}.{bad[0]}: unknown key (expected {', '.join(sorted(_FLIGHT_KEYS))})")
        p = _inside(folder, f["file"], f"{key}.file", where)
        uav = f.get("uav", i + 1)
        if isinstance(uav, bool) or not isinstance(uav, int) or uav < 1:
            raise ManifestError(f"{where}: {key}.uav: got {uav!r}, expected an integer >= 1")
        fmt = f.get("format")
        if fmt is not None and fmt not in FORMATS:
            raise ManifestError(f"{where}: {key}.format: got {fmt!r}, expected one of {', '.join(FORMATS)}")
        topic = f.get("topic")
        if topic is not None and not isinstance(topic, str):
            raise ManifestError(f"{where}: {key}.topic: got {topic!r}, expected a string")
        table = _table_spec(f, key, where) if fmt == "table" else None
        if fmt != "table" and any(k in f for k in _TABLE_KEYS):
            k = next(k for k in _TABLE_KEYS if k in f)
            raise ManifestError(f"{where}: {key}.{k}: only for `format: table` entries")
        name = p.relative_to(folder.resolve()).as_posix()
        flights.append(FlightEntry(path=p, name=name + (f"#{table.group}" if table and table.group else ""),
                                   uav_id=uav, format=fmt, topic=topic, table=table))
    uavs = [f.uav_id for f in flights]
    if len(set(uavs)) != len(uavs):
        raise ManifestError(f"{where}: flights: uav ids {uavs} are not unique (one flight per UAV)")
    names = [f.name for f in flights]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise ManifestError(f"{where}: flights: {dup!r} is listed twice (a wide table: give each entry its `group`)")
    alloc = None
    if data.get("pilot_allocation") is not None:
        pa = data["pilot_allocation"]
        if not isinstance(pa, dict):
            raise ManifestError(f"{where}: pilot_allocation: expected a mapping uav -> [target ids]")
        alloc = {}
        for u, seq in pa.items():
            key = f"pilot_allocation.{u}"
            if isinstance(u, bool) or not isinstance(u, int) or u not in uavs:
                raise ManifestError(f"{where}: {key}: uav {u!r} is not one of the flights' uav ids {sorted(uavs)}")
            if not isinstance(seq, list) or any(isinstance(s, bool) or not isinstance(s, int) for s in seq):
                raise ManifestError(f"{where}: {key}: got {seq!r}, expected a list of target ids")
            missing = [s for s in seq if s not in seen]
            if missing:
                raise ManifestError(f"{where}: {key}: target {missing[0]} is not among the manifest targets")
            alloc[u] = tuple(seq)
    synthetic = data.get("synthetic", False)
    if not isinstance(synthetic, bool):
        raise ManifestError(f"{where}: synthetic: got {synthetic!r}, expected true/false")
    return Experiment(experiment_id=exp_id, folder=folder, flights=tuple(flights), manifest=path, origin=origin,
                      depot=depot, targets=tuple(targets), pilot_allocation=alloc, synthetic=synthetic)


_FLIGHT_KEYS = {"file", "uav", "format", "topic", "group", "columns", "time_unit", "frame"}
_TABLE_KEYS = ("group", "columns", "time_unit", "frame")


def _table_spec(f: dict, key: str, where: str) -> TableSpec:
    """A `format: table` entry's description of its pose table (:class:`~pipeline.flightlogs.tables.TableSpec`)."""
    cols = f.get("columns") or {}
    if not isinstance(cols, dict):
        raise ManifestError(f"{where}: {key}.columns: expected a mapping field -> header name, got {cols!r}")
    bad = sorted(set(map(str, cols)) - set(TABLE_FIELDS))
    if bad:
        raise ManifestError(f"{where}: {key}.columns.{bad[0]}: unknown field (known: {', '.join(TABLE_FIELDS)})")
    for k, v in cols.items():
        if not isinstance(v, str) or not v.strip():
            raise ManifestError(f"{where}: {key}.columns.{k}: got {v!r}, expected a header name")
    if cols and not all(k in cols for k in ("t", "x", "y", "z")):
        missing = next(k for k in ("t", "x", "y", "z") if k not in cols)
        raise ManifestError(f"{where}: {key}.columns.{missing}: missing (columns needs at least t, x, y, z)")
    group = f.get("group")
    if group is not None and (not isinstance(group, str) or not group.strip()):
        raise ManifestError(f"{where}: {key}.group: got {group!r}, expected the vehicle's name in the group row")
    unit = f.get("time_unit")
    if unit is not None and unit not in ("s", "ms", "us", "ns"):
        raise ManifestError(f"{where}: {key}.time_unit: got {unit!r}, expected s, ms, us or ns")
    frame = f.get("frame", "enu")
    if frame not in ("enu", "ned"):
        raise ManifestError(f"{where}: {key}.frame: got {frame!r}, expected enu (z up) or ned (z down)")
    return TableSpec(columns=tuple((str(k), str(v)) for k, v in cols.items()), group=group, time_unit=unit,
                     frame=frame)


def _is_log(e: os.DirEntry) -> bool:
    return not e.name.startswith(".") and os.path.splitext(e.name)[1].lower() in LOG_SUFFIXES and e.is_file()


def _entries(d: Path) -> list[os.DirEntry]:
    with os.scandir(d) as it:
        return sorted(it, key=lambda e: e.name)


def _walk_logs(d: Path, real: Path, rel: str = ""):
    """(path relative to the walk's top, resolved path) of every log under ``d``, in ``sorted(d.rglob("*"))``
    order (pre-order, names sorted; symlinked folders are not entered, as rglob does), with one ``realpath`` per
    symlink instead of one per file (``real`` is ``d`` resolved)."""
    for e in _entries(d):
        if _is_log(e):
            yield rel + e.name, (d / e.name).resolve() if e.is_symlink() else real / e.name
        if e.is_dir(follow_symlinks=False):
            yield from _walk_logs(d / e.name, real / e.name, f"{rel}{e.name}/")


def discover_experiments(root: str | Path, prefix: str = "") -> list[Experiment | tuple[str, Path, Exception]]:
    """Experiments under ``root``: each sub-folder with a manifest is one experiment; a folder without one (and
    loose logs in ``root``) gives one single-UAV experiment per log. A bad manifest yields (id, path, error)."""
    root = Path(root)
    out: list = []
    if not root.is_dir():
        return out
    entries, real = _entries(root), root.resolve()
    for e in entries:
        if _is_log(e):
            p = root / e.name
            out.append(Experiment(f"{prefix}{Path(e.name).stem}", root,
                                  (FlightEntry(p.resolve() if e.is_symlink() else real / e.name, e.name, 1),)))
    for e in entries:
        if e.name.startswith(".") or not e.is_dir():
            continue
        d = root / e.name
        man = d / "manifest.yaml"
        if man.is_file():
            try:
                out.append(load_manifest(man, experiment_id=f"{prefix}{d.name}"))
            except ManifestError as err:
                out.append((f"{prefix}{d.name}", man, err))
        else:
            for rel, path in _walk_logs(d, d.resolve()):
                eid = f"{prefix}{d.name}/{os.path.splitext(rel)[0]}"
                out.append(Experiment(eid, d, (FlightEntry(path, rel, 1),)))
    return out
