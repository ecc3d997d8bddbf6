"""Batch ingestion: experiments -> ``flights``, ``samples``, ``visits`` (+ experiment targets, pilot plans) and a
per-file report. One bad file never stops the others unless ``strict``."""
from __future__ import annotations

import dataclasses
import hashlib
import logging
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow as pa

from pipeline.errors import FlightLogError, ManifestError
from pipeline.flightlogs.config import IngestConfig
from pipeline.flightlogs.manifest import Experiment, discover_experiments, to_local
from pipeline.flightlogs.ingest_cache import IngestCache
from pipeline.flightlogs.writer import SamplesWriter, write_blocks, write_flight
from pipeline.flightlogs.visits import (
    VISIT_COLUMNS,
    VisitInput,
    cluster_dwells,
    cluster_means,
    dwell_points,
    radius_visits,
)
from pipeline.io import write_json, write_table
from pipeline.schemas import polars_schema

__all__ = ["IngestResult", "ingest_experiments", "run_ingest", "sha256_file", "empty_tables", "TABLES"]

TABLES = ("flights", "samples", "visits", "exp_targets", "pilot_plans")   # the stage's output tables
log = logging.getLogger(__name__)

FLIGHT_SCHEMA, SAMPLE_SCHEMA, VISIT_SCHEMA, TARGET_SCHEMA, PLAN_SCHEMA = (
    polars_schema(n) for n in ("flights", "samples", "visits", "exp_targets", "pilot_plans"))   # pipeline/schemas.py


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

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        if self.flight_id is None:
            del d["flight_id"]
        return d


@dataclass
class IngestResult:
    tables: dict[str, pl.DataFrame]
    report: list[FileReport] = field(default_factory=list)
    n_samples: int | None = None   # samples rows (also when they went to a writer and tables["samples"] is empty)
    n_cached: int = 0              # flights taken from the ingest cache (run_ingest with ingest.cache_dir)
    n_read: int = 0                # flights (and rejected files) read from their log

    @property
    def n_rejected(self) -> int:
        return sum(r.status != "ok" for r in self.report)


def _display(path: Path, base: Path | None) -> str:
    if base is not None:
        try:
            return path.resolve().relative_to(base.resolve()).as_posix()
        except ValueError:
            pass
    return str(path)


def _reject_manifest(eid: str, man: Path, err: Exception, base, strict: bool) -> FileReport:
    if strict:
        raise err
    return FileReport(file=_display(man, base), experiment_id=eid, status="rejected", format="manifest",
                      reason=str(err))


def _read_flight(fe, fid: str, sink, samples: VisitInput, config: IngestConfig, origin, cache, digest):
    """One flight into ``sink`` and ``samples``: from the cache when it holds the file's entry (``digest``, the
    future of the file's sha256, confirms it), else read with :func:`write_flight` (and kept in the cache)."""
    kw = dict(config=config.canon, origin=origin, mcap_topic=fe.topic)
    if cache is None:
        return write_flight(sink, fe.path, fid, fe.format, observer=samples, **kw)
    sha = cache.expected_sha(fe.path)
    if sha is not None:
        key = cache.key(sha, fe.format, fe.topic, origin)
        entry = cache.get(key)
        if entry is not None and digest.result() == sha:
            cache.remember(fe.path, sha)
            meta, blocks = cache.replay(key, entry, fe.path)     # a cached rejection raises its error
            write_blocks(sink, blocks, fid, samples)
            return meta
    rec = cache.recorder(samples)
    try:
        meta = write_flight(sink, fe.path, fid, fe.format, observer=rec, **kw)
    except FlightLogError as e:
        sha = digest.result()
        cache.remember(fe.path, sha)
        cache.put_error(cache.key(sha, fe.format, fe.topic, origin), e, fe.path)
        raise
    sha = digest.result()
    cache.remember(fe.path, sha)
    cache.put_ok(cache.key(sha, fe.format, fe.topic, origin), meta, rec, fe.path)
    return meta


def _experiment(exp: Experiment, config: IngestConfig, base: Path | None, out: dict[str, list],
                report: list[FileReport], sink, hasher: ThreadPoolExecutor, cache=None):
    """Ingest one experiment. Each flight is read block by block straight into ``sink`` (:func:`write_flight`:
    rolled back if the flight is rejected); once accepted its visit rows are computed (dwells at once; radius
    visits as soon as the targets' local positions are final), so memory holds one flight's visit input
    (:class:`VisitInput`: t, x, y and two slow masks of its valid samples), not its samples -- more only while
    manifest targets wait for an origin no flight has given yet."""
    origin = exp.origin  # else the first accepted geodetic flight's first fix (never changes once set)
    vc = config.visits
    where = str(exp.manifest or exp.folder)
    digests = {fe: hasher.submit(sha256_file, fe.path) for fe in exp.flights}
    targets = {"pos": None, "error": None}   # manifest targets in the local frame, computed once
    pending = []                             # (flight_id, uav_id, samples) of flights waiting for the targets
    dwells = []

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
                out["visits"].append(v.with_columns(flight_id=pl.lit(fid),
                                                    experiment_id=pl.lit(exp.experiment_id),
                                                    uav_id=pl.lit(uav_id, pl.Int32)))
        pending.clear()

    for fe in exp.flights:
        fid = f"{exp.experiment_id}/{fe.name}"
        rec = FileReport(file=_display(fe.path, base), experiment_id=exp.experiment_id, flight_id=fid)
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
            else:  # no manifest targets: this flight's dwells, clustered across the experiment below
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
    elif dwells:
        dw = pl.concat(dwells).sort(["t_arrive", "flight_id"])
        xy = dw.select("x", "y").to_numpy()
        lab = cluster_dwells(xy, vc)
        dw = dw.with_columns(target_id=pl.Series(lab + 1, dtype=pl.Int32))
        out["exp_targets"].extend((exp.experiment_id, int(t) + 1, float(x), float(y), float("nan"), "dwell")
                                  for t, (x, y) in zip(*cluster_means(xy, lab)))
        out["visits"].append(dw)
    if exp.pilot_allocation:
        for u, seq in sorted(exp.pilot_allocation.items()):
            out["pilot_plans"].extend((exp.experiment_id, u, k, t) for k, t in enumerate(seq))


class _Blocks:
    """The in-memory samples sink of :func:`ingest_experiments` (``write_flight``'s mark/write/rollback)."""

    def __init__(self, blocks: list):
        self.blocks = blocks

    def mark(self) -> int:
        return len(self.blocks)

    def write(self, tab) -> None:
        self.blocks.append(tab)

    def rollback(self, mark: int) -> None:
        del self.blocks[mark:]


def ingest_experiments(experiments: list, config: IngestConfig, base: Path | None = None,
                       progress: bool = False, samples: SamplesWriter | None = None,
                       cache: IngestCache | None = None) -> IngestResult:
    """Ingest experiments (from :func:`discover_experiments`); ``base`` makes report/file paths relative.
    With an open ``samples`` writer each flight's samples are written as it is read and ``tables["samples"]`` of
    the result is empty (memory holds a block of a flight and its visit input, not the samples); without one they
    are collected in memory."""
    from tqdm import tqdm

    out: dict[str, list] = {k: [] for k in ("flights", "samples", "visits", "exp_targets", "pilot_plans")}
    report: list[FileReport] = []
    # one thread hashes the files (hashlib releases the GIL): a file hashes while it is parsed
    with ThreadPoolExecutor(max_workers=1) as hasher:
        for exp in tqdm(experiments, desc="ingest", unit="experiment", disable=not progress):
            if isinstance(exp, tuple):  # a manifest that failed to load
                eid, man, err = exp
                report.append(_reject_manifest(eid, man, err, base, config.strict))
                continue
            _experiment(exp, config, base, out, report, _Blocks(out["samples"]) if samples is None else samples,
                        hasher, cache)
    tables = empty_tables()
    if out["flights"]:
        tables["flights"] = pl.DataFrame(out["flights"], schema=FLIGHT_SCHEMA)
    if out["samples"]:
        tables["samples"] = pl.from_arrow(pa.concat_tables(out["samples"]), rechunk=False)
    if out["visits"]:
        tables["visits"] = pl.concat([v.select(VISIT_COLUMNS).cast(VISIT_SCHEMA) for v in out["visits"]])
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
    experiments = []
    for folder, prefix in sources:
        experiments += discover_experiments(folder, prefix=prefix)
    cache = IngestCache(config.cache_dir, config.canon) if config.cache_dir else None
    with SamplesWriter(out["samples"]) as w:  # atomic: nothing is left behind if ingest raises (strict)
        res = ingest_experiments(experiments, config, base=base, progress=progress, samples=w, cache=cache)
    res.n_samples = w.n_rows
    for name in ("flights", "visits", "exp_targets", "pilot_plans"):
        write_table(res.tables[name], out[name], name)
    ok = [r for r in res.report if r.status == "ok"]
    write_json({"n_files": len(res.report), "n_ok": len(ok), "n_rejected": res.n_rejected,
                "n_experiments": res.tables["flights"]["experiment_id"].n_unique(),
                "files": [r.as_dict() for r in res.report]}, report_path)
    if cache is not None:
        cache.save()   # after the outputs: a crash before leaves the previous cache, still valid
        res.n_cached, res.n_read = cache.hits, cache.misses
    return res
