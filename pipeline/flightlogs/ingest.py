"""Batch ingestion: experiments -> ``flights``, ``samples``, ``visits`` (+ experiment targets, pilot plans) and a
per-file report. One bad file never stops the others unless ``strict``."""
from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import json
import logging
import math
import textwrap
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq

from pipeline.errors import FlightLogError, ManifestError
from pipeline.flightlogs.config import IngestConfig
from pipeline.flightlogs.ingest_cache import IngestCache, paused_gc
from pipeline.flightlogs.manifest import Experiment, discover_experiments, to_local
from pipeline.flightlogs.mavlogs import mission_targets, mission_visits
from pipeline.flightlogs.visits import (
    VISIT_COLUMNS,
    VisitInput,
    cluster_dwells,
    cluster_means,
    dwell_points,
    radius_visits,
)
from pipeline.flightlogs.writer import SamplesParts, write_flight
from pipeline.io import atomic_path, json_default, write_table
from pipeline.schemas import polars_schema

__all__ = ["IngestResult", "FileReport", "ingest_experiments", "run_ingest", "write_report", "output_paths",
           "sha256_file", "empty_tables", "TABLES"]

TABLES = ("flights", "samples", "visits", "exp_targets", "pilot_plans")   # the stage's output tables
log = logging.getLogger(__name__)

FLIGHT_SCHEMA, SAMPLE_SCHEMA, VISIT_SCHEMA, TARGET_SCHEMA, PLAN_SCHEMA = (
    polars_schema(n) for n in ("flights", "samples", "visits", "exp_targets", "pilot_plans"))   # pipeline/schemas.py


def output_paths(folder: str | Path) -> dict[str, Path]:
    """The stage's layout of the :data:`TABLES` under ``folder``: ``samples/`` (partitioned), ``<name>.parquet``."""
    folder = Path(folder)
    return {n: folder / (n if n == "samples" else f"{n}.parquet") for n in TABLES}


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 22), b""):
            h.update(block)
    return h.hexdigest()


def empty_tables() -> dict[str, pl.DataFrame]:
    return {"flights": pl.DataFrame(schema=FLIGHT_SCHEMA), "samples": pl.DataFrame(schema=SAMPLE_SCHEMA),
            "visits": pl.DataFrame(schema=VISIT_SCHEMA), "exp_targets": pl.DataFrame(schema=TARGET_SCHEMA),
            "pilot_plans": pl.DataFrame(schema=PLAN_SCHEMA)}


@dataclass
class FileReport:
    """One entry of ``reports/ingest.json``: a log (or a manifest) and what became of it."""

    file: str                       # relative to the run's base directory (reproducible)
    experiment_id: str
    flight_id: str | None = None    # None for a manifest entry
    status: str = "ok"              # ok | rejected
    format: str | None = None
    n_raw_rows: int | None = None
    n_rows_kept: int | None = None
    n_invalid_rows: int | None = None
    reason: str | None = None
    warnings: list = field(default_factory=list)
    rendered: str | None = field(default=None, repr=False, compare=False)   # json_text(), when already known

    def json_text(self) -> str:
        """This entry as ``reports/ingest.json`` nests it: ``write_json``'s layout (indent 2, sorted keys) two
        levels deep. Kept by the ingest cache, so a replayed experiment's entries are not rendered again."""
        if self.rendered is None:
            self.rendered = textwrap.indent(json.dumps(self.as_dict(), indent=2, sort_keys=True, allow_nan=False,
                                                       default=json_default),
                                            "    ")
        return self.rendered

    def as_dict(self, keep_none_flight: bool = False) -> dict:
        d = {f: getattr(self, f) for f in _REPORT_FIELDS}
        d["warnings"] = list(d["warnings"])
        if self.flight_id is None and not keep_none_flight:
            del d["flight_id"]
        return d


_REPORT_FIELDS = tuple(f.name for f in dataclasses.fields(FileReport) if f.name != "rendered")


def write_report(report: list[FileReport], path: str | Path, **header) -> Path:
    """``reports/ingest.json``: ``header`` and the entries as ``"files"``, byte for byte what
    ``write_json({**header, "files": [r.as_dict() ...]})`` writes, from each entry's :meth:`FileReport.json_text`
    (tested against ``write_json``)."""
    items = [(k, json.dumps(v, allow_nan=False, default=json_default)) for k, v in header.items()]
    files = ",\n".join(r.json_text() for r in report)
    items.append(("files", "[\n" + files + "\n  ]" if report else "[]"))
    body = ",\n".join(f"  {json.dumps(k)}: {v}" for k, v in sorted(items))
    with atomic_path(path, ".json") as tmp:
        tmp.write_text("{\n" + body + "\n}\n")
    return Path(path)


@dataclass
class IngestResult:
    tables: dict[str, pl.DataFrame]
    report: list[FileReport] = field(default_factory=list)
    n_samples: int | None = None   # samples rows (also when they went to a writer and tables["samples"] is empty)
    n_cached: int = 0              # flights taken from the ingest cache (run_ingest with ingest.cache_dir)
    n_read: int = 0                # flights (and rejected files) read from their log
    n_experiments_cached: int = 0  # experiments replayed whole from the cache (nothing read, hashed or computed)

    @property
    def n_rejected(self) -> int:
        return sum(r.status != "ok" for r in self.report)


def _display(path: Path, base: Path | None, resolved: bool = False) -> str:
    """``path`` relative to ``base`` (both resolved; ``resolved``: ``path`` already is, as a ``FlightEntry``'s)."""
    if base is not None:
        try:
            return (path if resolved else path.resolve()).relative_to(_resolved(base)).as_posix()
        except ValueError:
            pass
    return str(path)


@functools.lru_cache(maxsize=8)
def _resolved(base: Path) -> Path:
    return base.resolve()


def _reject_manifest(eid: str, man: Path, err: Exception, base, strict: bool) -> FileReport:
    if strict:
        raise err
    return FileReport(file=_display(man, base), experiment_id=eid, status="rejected", format="manifest",
                      reason=str(err))


def _read_flight(fe, fid: str, sink, samples: VisitInput, config: IngestConfig, origin, cache, digest):
    """One flight into ``sink`` (its own part) and ``samples``: from the cache when it holds the file's entry
    (keyed by ``digest``, the future of the file's sha256), else read with :func:`write_flight` (and kept in the
    cache)."""
    kw = dict(config=config.canon, origin=origin, mcap_topic=fe.topic, table=fe.table)
    if cache is None:
        with sink.flight() as w:
            return write_flight(w, fe.path, fid, fe.format, observer=samples, **kw)
    key = cache.flight_key(digest.result(), fe.format, fe.topic, origin, fid, fe.table)
    entry = cache.flight(key)
    if entry is not None:
        meta = cache.replay_flight(key, entry, fe.path)     # a cached rejection raises its error
        if entry["part"] is not None:
            part = cache.part_path(key)
            sink.add_part(part, meta.n_samples)
            for b in pq.ParquetFile(part).iter_batches(columns=list(VisitInput.COLUMNS)):
                samples.add(pa.Table.from_batches([b]))
        return meta
    n0 = len(sink.parts)
    try:
        with sink.flight() as w:
            meta = write_flight(w, fe.path, fid, fe.format, observer=samples, **kw)
    except FlightLogError as e:
        cache.put_error(key, e, fe.path)
        raise
    cache.put_flight(key, meta, sink.parts[-1] if len(sink.parts) > n0 else None, fe.path)
    return meta


def _experiment(exp: Experiment, config: IngestConfig, base: Path | None, out: dict[str, list],
                report: list[FileReport], sink, digests: dict, cache=None):
    """Ingest one experiment. Each flight is read block by block straight into ``sink`` (:func:`write_flight`:
    rolled back if the flight is rejected); once accepted its visit rows are computed (dwells at once; radius
    visits as soon as the targets' local positions are final), so memory holds one flight's visit input
    (:class:`VisitInput`: t, x, y and two slow masks of its valid samples), not its samples -- more only while
    manifest targets wait for an origin no flight has given yet."""
    origin = exp.origin  # else the first accepted geodetic flight's first fix (never changes once set)
    vc = config.visits
    where = str(exp.manifest or exp.folder)
    targets = {"pos": None, "error": None}   # manifest targets in the local frame, computed once
    pending = []                             # (flight_id, uav_id, samples) of flights waiting for the targets
    dwells = []
    missions = []                            # (flight_id, uav_id, meta, samples) of flights with their own mission

    def targets_final() -> bool:
        return origin is not None or all("x" in p for _, p in exp.targets)

    def visit_pending() -> None:
        if targets["pos"] is None and targets["error"] is None:
            try:
                targets["pos"] = np.array([to_local(p, origin, where, f"targets[id={tid}]") for tid, p in exp.targets])
            except ManifestError as e:
                targets["error"] = e
        if targets["pos"] is not None:
            ids = np.array([tid for tid, _ in exp.targets], np.int32)
            for fid, uav_id, samples in pending:
                v = radius_visits(samples, targets["pos"], ids, vc, min_stay_s=vc.t_dwell / 2)
                out["visits"].extend(_visit_rows(v.with_columns(flight_id=pl.lit(fid),
                                                                experiment_id=pl.lit(exp.experiment_id),
                                                                uav_id=pl.lit(uav_id, pl.Int32))))
        pending.clear()

    for fe in exp.flights:
        fid = f"{exp.experiment_id}/{fe.name}"
        rec = FileReport(file=_display(fe.path, base, resolved=True), experiment_id=exp.experiment_id, flight_id=fid)
        report.append(rec)
        row = {"flight_id": fid, "experiment_id": exp.experiment_id, "uav_id": fe.uav_id, "file": rec.file,
               "sha256": None, "format": None, "n_samples": 0, "duration_s": None, "t0_utc": None,
               "origin_lat": None, "origin_lon": None, "origin_alt": None, "status": "rejected", "reason": None,
               "synthetic": exp.synthetic}
        samples = VisitInput(vc.v_dwell)   # what visits read of the flight, filled block by block
        try:
            m = _read_flight(fe, fid, sink, samples, config, origin, cache, digests[fe])
        except FlightLogError as e:
            if config.strict:
                raise
            rec.status, rec.reason = "rejected", str(e).replace(str(fe.path), rec.file)
            # set when the log was read and canonicalisation rejected it
            rec.format, rec.n_raw_rows = getattr(e, "format", None), getattr(e, "n_raw_rows", None)
            row["format"] = rec.format
        else:
            o = m.origin or (None, None, None)
            if origin is None and m.origin is not None:
                origin = m.origin
            row.update(format=m.format, n_samples=m.n_samples, duration_s=m.duration_s, t0_utc=m.t0_utc,
                       origin_lat=o[0], origin_lon=o[1], origin_alt=o[2], status="ok")
            rec.format = m.format
            rec.n_raw_rows, rec.n_rows_kept, rec.n_invalid_rows = m.n_raw_rows, m.n_rows_kept, m.n_invalid_rows
            rec.warnings = list(m.warnings)
            if exp.targets:
                pending.append((fid, fe.uav_id, samples))
                if targets_final():
                    visit_pending()
            else:  # no manifest targets: the log's own mission, else this flight's dwells (clustered below)
                if mission_targets(m.extra):
                    missions.append((fid, fe.uav_id, m, samples))
                dwells.append(dwell_points(samples, vc).with_columns(
                    flight_id=pl.lit(fid), experiment_id=pl.lit(exp.experiment_id), uav_id=pl.lit(fe.uav_id, pl.Int32)))
            del samples
        row["reason"] = rec.reason
        row["sha256"] = digests[fe].result()
        out["flights"].append(row)
    # targets: manifest, else dwell clustering across the experiment's flights
    if exp.depot is not None:
        try:
            d = to_local(exp.depot, origin, where, "depot")
            out["exp_targets"].append((exp.experiment_id, 0, *d, "manifest"))
        except ManifestError as e:
            report.append(_reject_manifest(exp.experiment_id, exp.manifest, e, base, config.strict))
    if exp.targets:
        visit_pending()  # flights that waited for an origin (or no flight was accepted)
        if targets["error"] is not None:
            report.append(_reject_manifest(exp.experiment_id, exp.manifest, targets["error"], base, config.strict))
            return
        ids = np.array([tid for tid, _ in exp.targets], np.int32)
        out["exp_targets"].extend((exp.experiment_id, int(i), *map(float, p), "manifest")
                                  for i, p in zip(ids, targets["pos"]))
    elif missions:
        _mission_rows(exp, missions, origin, vc, where, out, report, base, config.strict)
        return
    elif dwells:
        dw = pl.concat(dwells).sort(["t_arrive", "flight_id"])
        xy = dw.select("x", "y").to_numpy()
        lab = cluster_dwells(xy, vc)
        dw = dw.with_columns(target_id=pl.Series(lab + 1, dtype=pl.Int32))
        out["exp_targets"].extend((exp.experiment_id, int(t) + 1, float(x), float(y), float("nan"), "dwell")
                                  for t, (x, y) in zip(*cluster_means(xy, lab)))
        out["visits"].extend(_visit_rows(dw))
    if exp.pilot_allocation:
        for u, seq in sorted(exp.pilot_allocation.items()):
            out["pilot_plans"].extend((exp.experiment_id, u, k, t) for k, t in enumerate(seq))


def _mission_rows(exp: Experiment, missions: list, origin, vc, where: str, out: dict, report: list, base, strict: bool):
    """The experiment's targets, planned orders and visits from its logs' own missions (DESIGN §5.6): the navigation
    waypoints of every flight's uploaded mission (the same place in two missions is one target, ids by first
    appearance), each UAV's planned order its mission's order, its visits the moments its log says it moved on to
    the next item (``MISSION_CURRENT``) or, without those, stays within ``mission_radius`` of a waypoint. A
    manifest's targets and pilot allocation override all of this."""
    ids: dict[tuple, int] = {}
    pos: list[tuple] = []
    plans = []
    try:
        for fid, uav_id, meta, samples in missions:
            seq_map, order = {}, []
            for wp in mission_targets(meta.extra):
                key = (round(wp["lat"], 6), round(wp["lon"], 6))
                if key not in ids:
                    ids[key] = len(ids) + 1
                    geo = dict(wp, alt=wp["alt"] + (origin[2] if wp["relative_alt"] and origin else 0.0))
                    pos.append(to_local(geo, origin, where, f"mission item {wp['seq']} of {fid}"))
                tid = ids[key]
                seq_map[wp["seq"]] = (tid, *pos[tid - 1][:2])
                if tid not in order:
                    order.append(tid)
            plans.append((fid, uav_id, meta, samples, seq_map, order))
    except ManifestError as e:
        report.append(_reject_manifest(exp.experiment_id, exp.manifest or exp.folder, e, base, strict))
        return
    out["exp_targets"].extend((exp.experiment_id, i + 1, *map(float, p), "mission") for i, p in enumerate(pos))
    radius = dataclasses.replace(vc, visit_radius=max(vc.visit_radius, vc.mission_radius))
    for fid, uav_id, meta, samples, seq_map, order in plans:
        rows = mission_visits(meta.extra, seq_map)
        if rows is None:
            tids = np.array([t for t, _, _ in seq_map.values()], np.int32)
            xy = np.array([[x, y] for _, x, y in seq_map.values()])
            v = radius_visits(samples, xy, tids, radius, min_stay_s=0.0)
            rows = [tuple(r) for r in v.select("target_id", "t_arrive", "t_leave", "x", "y").iter_rows()]
        out["visits"].extend((fid, exp.experiment_id, uav_id, *r) for r in rows)
        if not exp.pilot_allocation:
            out["pilot_plans"].extend((exp.experiment_id, uav_id, k, t) for k, t in enumerate(order))
    if exp.pilot_allocation:
        for u, seq in sorted(exp.pilot_allocation.items()):
            out["pilot_plans"].extend((exp.experiment_id, u, k, t) for k, t in enumerate(seq))


def _visit_rows(v: pl.DataFrame) -> list[tuple]:
    return v.select(VISIT_COLUMNS).cast(VISIT_SCHEMA).rows()


class _Done:
    """A finished future (a digest the cache already knows)."""

    def __init__(self, value):
        self.value = value

    def result(self):
        return self.value


def _cached_experiment(exp: Experiment, config: IngestConfig, base: Path | None, out: dict[str, list],
                       report: list[FileReport], sink, hasher: ThreadPoolExecutor, cache: IngestCache | None) -> None:
    """:func:`_experiment`, or its outputs replayed from the cache when neither the experiment nor any of its
    files changed (``ingest_cache``: experiment entries); a run that computed them stores them."""
    known = [cache.known_sha(fe.path) for fe in exp.flights] if cache is not None else [None] * len(exp.flights)
    if cache is not None and None not in known:
        key = cache.experiment_key(exp, known, base)
        e = cache.experiment(key)
        if e is not None:
            cache.replay_experiment(key, e)
            for fk, n in e["parts"]:
                sink.add_part(cache.part_path(fk), n)
            out["flights"].extend(e["flights"])
            report.extend(FileReport(**r, rendered=t) for r, t in zip(e["report"], e["report_json"]))
            out["visits"].extend(map(tuple, e["visits"]))
            out["exp_targets"].extend((*t[:4], math.nan if t[4] is None else t[4], t[5]) for t in e["exp_targets"])
            out["pilot_plans"].extend(map(tuple, e["pilot_plans"]))
            return
    # one thread hashes the files (hashlib releases the GIL): a file hashes while the one before is parsed
    digests = {fe: _Done(s) if s is not None else hasher.submit(sha256_file, fe.path)
               for fe, s in zip(exp.flights, known)}
    if cache is None:
        return _experiment(exp, config, base, out, report, sink, digests)
    at = {k: len(v) for k, v in out.items()}
    r0, p0, k0, u0 = len(report), len(cache.run_parts), len(cache.run_keys), cache.n_uncached
    _experiment(exp, config, base, out, report, sink, digests, cache)
    shas = [digests[fe].result() for fe in exp.flights]
    for fe, s, k in zip(exp.flights, shas, known):
        if k is None:
            cache.remember(fe.path, s)
    if cache.n_uncached == u0:
        cache.put_experiment(cache.experiment_key(exp, shas, base), {
            "flight_keys": cache.run_keys[k0:], "parts": cache.run_parts[p0:],
            "report": [r.as_dict(keep_none_flight=True) for r in report[r0:]],
            "report_json": [r.json_text() for r in report[r0:]],
            # a dwell target's z is NaN (null in the table): stored as None
            "exp_targets": [(*t[:4], None if t[4] != t[4] else t[4], t[5])
                            for t in out["exp_targets"][at["exp_targets"]:]],
            **{name: out[name][at[name]:] for name in ("flights", "visits", "pilot_plans")}})


class _Blocks:
    """The in-memory samples sink of :func:`ingest_experiments` (a flight's ``mark``/``write``/``rollback``)."""

    def __init__(self, blocks: list):
        self.blocks = blocks
        self.parts = ()

    @contextlib.contextmanager
    def flight(self):
        yield self

    def mark(self) -> int:
        return len(self.blocks)

    def write(self, tab) -> None:
        self.blocks.append(tab)

    def rollback(self, mark: int) -> None:
        del self.blocks[mark:]


def ingest_experiments(experiments: list, config: IngestConfig, base: Path | None = None,
                       progress: bool = False, samples: SamplesParts | None = None,
                       cache: IngestCache | None = None) -> IngestResult:
    """Ingest experiments (from :func:`discover_experiments`); ``base`` makes report/file paths relative.
    With an open ``samples`` output (:class:`SamplesParts`) each flight's samples are written to its part as it is
    read and ``tables["samples"]`` of the result is empty (memory holds a block of a flight and its visit input,
    not the samples); without one they are collected in memory. ``cache`` needs ``samples``."""
    if cache is not None and samples is None:
        raise ValueError("the ingest cache keeps the parts of a SamplesParts output: pass samples=")
    from tqdm import tqdm

    out: dict[str, list] = {k: [] for k in ("flights", "samples", "visits", "exp_targets", "pilot_plans")}
    report: list[FileReport] = []
    with ThreadPoolExecutor(max_workers=1) as hasher:
        for exp in tqdm(experiments, desc="ingest", unit="experiment", disable=not progress):
            if isinstance(exp, tuple):  # a manifest that failed to load
                eid, man, err = exp
                report.append(_reject_manifest(eid, man, err, base, config.strict))
                continue
            _cached_experiment(exp, config, base, out, report,
                               _Blocks(out["samples"]) if samples is None else samples, hasher, cache)
    tables = empty_tables()
    if out["flights"]:
        tables["flights"] = pl.DataFrame(out["flights"], schema=FLIGHT_SCHEMA)
    if out["samples"]:
        tables["samples"] = pl.from_arrow(pa.concat_tables(out["samples"]), rechunk=False)
    if out["visits"]:
        tables["visits"] = pl.DataFrame(out["visits"], schema=VISIT_SCHEMA, orient="row")
    if out["exp_targets"]:
        tables["exp_targets"] = pl.DataFrame(out["exp_targets"], schema=TARGET_SCHEMA, orient="row") \
            .with_columns(pl.col("z").fill_nan(None))
    if out["pilot_plans"]:
        tables["pilot_plans"] = pl.DataFrame(out["pilot_plans"], schema=PLAN_SCHEMA, orient="row")
    n_bad = sum(r.status != "ok" for r in report)
    log.info("ingested %d files (%d rejected)", len(report), n_bad)
    return IngestResult(tables=tables, report=report, n_samples=tables["samples"].height if samples is None else None)


def run_ingest(sources: list[tuple[str | Path, str]], out: dict[str, str | Path], report_path: str | Path,
               config: IngestConfig, base: Path | None = None, progress: bool = False) -> IngestResult:
    """What the ``ingest`` stage runs: discover the experiments of every ``(folder, id prefix)`` source, ingest
    them, write the tables of :data:`TABLES` to ``out[name]`` and the per-file report to ``report_path``."""
    with paused_gc():
        return _run_ingest(sources, out, report_path, config, base, progress)


def _run_ingest(sources, out, report_path, config: IngestConfig, base, progress) -> IngestResult:
    experiments = []
    for folder, prefix in sources:
        experiments += discover_experiments(folder, prefix=prefix)
    cache = IngestCache(config.cache_dir, config) if config.cache_dir else None
    with SamplesParts(out["samples"]) as w:  # atomic: nothing is left behind if ingest raises (strict)
        res = ingest_experiments(experiments, config, base=base, progress=progress, samples=w, cache=cache)
    res.n_samples = w.n_rows
    for name in ("flights", "visits", "exp_targets", "pilot_plans"):
        write_table(res.tables[name], out[name], name)
    ok = [r for r in res.report if r.status == "ok"]
    write_report(res.report, report_path, n_files=len(res.report), n_ok=len(ok), n_rejected=res.n_rejected,
                 n_experiments=res.tables["flights"]["experiment_id"].n_unique())
    if cache is not None:
        cache.save()   # after the outputs: a crash before leaves the previous cache, still valid
        res.n_cached, res.n_read, res.n_experiments_cached = cache.hits, cache.misses, cache.experiment_hits
    return res
