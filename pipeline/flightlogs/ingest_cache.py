"""Incremental ingest: a content-addressed cache of flights and of whole experiments inside the ``ingest`` stage.

DVC re-runs a stage whole when one file of a directory dependency changes, so the stage keeps its own cache
(``ingest.cache_dir``, default ``.cache/ingest``; outside every DVC output, git- and DVC-ignored). Two levels:

* **Flights.** An entry is keyed by everything a flight's canonical samples depend on: the file's sha256, its
  format and MCAP topic override, the ENU origin it was read with, its ``flight_id``, the ``ingest.canon``
  parameters and the source code of the flight-log package (a code change invalidates every entry). It holds the
  flight's :class:`FlightMeta` and its part of the partitioned ``samples`` output (``parts/<key>.parquet``, a hard
  link to the part the run wrote, so keeping it costs no disk and re-using it copies no bytes), or the
  :class:`FlightLogError` the file gave (a bad file is not re-read either).
* **Experiments.** An entry is keyed by the :class:`Experiment` (manifest contents, folder, flights, as
  ``repr``), the sha256 of each of its files, the report's base folder and, on top of the flight key's salt, the
  ``ingest.visits`` parameters and ``strict``. It holds everything the experiment added to the outputs: its
  ``flights`` rows and report entries, visits, targets and pilot plans, and its flights' parts. An unchanged
  experiment is replayed without reading, hashing or computing anything: what makes adding one log to 1,000
  cost a few per cent of a full ingest (``benchmarks/bench_ingest_incremental.py``).

A file's sha256 is taken from a stat index (size, mtime, ctime, inode, as git's index and DVC's state do) when
none of these changed since it was hashed; any write changes ctime, which cannot be set back. As in git, a file
whose mtime or ctime was within ``RACY_NS`` of the moment it was recorded is not trusted (timestamps are coarse:
a write in the same tick would look unchanged) and is hashed again.

The cache mirrors the last run: ``entries.json`` (replaced atomically, at the end of a successful run, after the
outputs) holds exactly the entries that run used, and the part files no entry names are deleted then. A crash
leaves the previous ``entries.json``, whose parts are all still there. A part whose size or mtime changed (a
hard-linked output edited in place) is a miss. Outputs are byte-identical to an ingest without the cache
(tested).
"""
from __future__ import annotations

import contextlib
import gc
import hashlib
import json
import math
import os
import time
from dataclasses import asdict
from pathlib import Path

import orjson

from pipeline.errors import FlightLogError
from pipeline.flightlogs.config import IngestConfig
from pipeline.flightlogs.core import FlightMeta
from pipeline.flightlogs.writer import link_or_copy
from pipeline.io import atomic_path

__all__ = ["IngestCache", "RACY_NS", "paused_gc"]

_FORMAT = "flyinf-ingest-cache-2"
_PATH = "\0path\0"    # the file's path in a cached message (restored to the path it has now)
RACY_NS = 1_000_000_000


def _code_version() -> str:
    h = hashlib.sha256(_FORMAT.encode())
    pkg = Path(__file__).resolve().parent
    for p in sorted(pkg.glob("*.py")) + [pkg.parent / "schemas.py", pkg.parent / "io.py"]:
        h.update(p.name.encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


@contextlib.contextmanager
def paused_gc():
    """The cycle collector paused (restored after): the ingest and the cache's JSON make many long-lived,
    acyclic objects (dicts, lists, strings, tables); a full collection over a big heap costs tens of ms and
    finds nothing there. Reference counting still frees everything as usual."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _finite(v) -> bool:
    """No NaN or infinite float anywhere in ``v`` (nested dicts, lists, tuples)."""
    if isinstance(v, float):
        return math.isfinite(v)
    if isinstance(v, dict):
        return all(_finite(x) for x in v.values())
    if isinstance(v, (list, tuple)):
        return all(_finite(x) for x in v)
    return True


def _storable(v) -> bool:
    """``v`` goes through the cache's JSON unchanged: orjson can write it and it holds no NaN or infinity."""
    try:
        orjson.dumps(v)
    except TypeError:
        return False
    return _finite(v)


def _sha(*parts) -> str:
    return hashlib.sha256(json.dumps(parts).encode()).hexdigest()


class IngestCache:
    def __init__(self, folder: str | Path, config: IngestConfig):
        self.folder = Path(folder)
        self.parts = self.folder / "parts"
        self.parts.mkdir(parents=True, exist_ok=True)
        self._parts_s = str(self.parts)
        code = _code_version()
        self._salt = json.dumps({"code": code, "canon": asdict(config.canon)}, sort_keys=True, default=str)
        self._exp_salt = json.dumps({"code": code, "canon": asdict(config.canon), "visits": asdict(config.visits),
                                     "strict": config.strict}, sort_keys=True, default=str)
        self._exp_hash = hashlib.sha256(self._exp_salt.encode() + b"\0")
        self._index, self._flights, self._experiments = {}, {}, {}
        try:
            with paused_gc():
                state = orjson.loads((self.folder / "entries.json").read_bytes())
            if state.get("format") == _FORMAT:
                self._index, self._flights, self._experiments = state["index"], state["flights"], state["experiments"]
        except (OSError, ValueError, KeyError, TypeError):
            self._index, self._flights, self._experiments = {}, {}, {}   # no cache (or an unreadable one)
        self._new_index: dict = {}
        self._new_flights: dict = {}
        self._new_experiments: dict = {}
        self.run_parts: list = []     # [flight key, rows] of every part this run added, in order
        self.run_keys: list = []      # the key of every flight this run looked at (good or rejected), in order
        self.n_uncached = 0           # accepted flights that could not be cached (their experiment is not either)
        self.hits = self.misses = 0
        self.experiment_hits = 0

    # ------------------------------------------------------------------------------------------- file digests
    def known_sha(self, path: Path) -> str | None:
        """The sha256 ``path`` had when last hashed, if its stat says it is the same file, unchanged."""
        rec = self._index.get(str(path))
        if rec is None:
            return None
        try:
            st = os.stat(path)
        except OSError:   # gone since it was listed: reading it gives the error
            return None
        if rec[:4] != [st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino]:
            return None
        self._new_index[str(path)] = rec
        return rec[4]

    def remember(self, path: Path, sha256: str) -> None:
        st = os.stat(path)
        if max(st.st_mtime_ns, st.st_ctime_ns) < time.time_ns() - RACY_NS:   # else hashed again next time
            self._new_index[str(path)] = [st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino, sha256]

    # ------------------------------------------------------------------------------------------------ flights
    def flight_key(self, sha256: str, format: str | None, topic: str | None, origin, flight_id: str,
                   table=None) -> str:
        return _sha(self._salt, sha256, format, topic, None if origin is None else [float(v) for v in origin],
                    flight_id, None if table is None else repr(table))

    def _part_ok(self, key: str, e: dict) -> bool:
        if e.get("part") is None:
            return True
        try:
            st = os.stat(self.part_path(key))
        except OSError:
            return False
        return [st.st_size, st.st_mtime_ns] == e["part"]

    def flight(self, key: str) -> dict | None:
        """The entry of ``key`` from the last run (a good flight or a rejected file), or None."""
        e = self._flights.get(key)
        return e if e is not None and self._part_ok(key, e) else None

    def part_path(self, key: str) -> str:
        return f"{self._parts_s}/{key}.parquet"

    def replay_flight(self, key: str, entry: dict, path: Path) -> FlightMeta:
        """A cached flight as this run's: its meta (the caller adds its part), or raises its FlightLogError."""
        self.hits += 1
        self._new_flights[key] = entry
        self.run_keys.append(key)
        if entry["status"] != "ok":
            err = FlightLogError(entry["message"].replace(_PATH, str(path)))
            err.format, err.n_raw_rows = entry.get("format"), entry.get("n_raw_rows")
            raise err
        if entry["part"] is not None:
            self.run_parts.append([key, entry["meta"]["n_samples"]])
        m = dict(entry["meta"])
        m["origin"] = None if m["origin"] is None else tuple(m["origin"])
        m["warnings"] = tuple(w.replace(_PATH, str(path)) for w in m["warnings"])
        return FlightMeta(**m)

    def put_flight(self, key: str, meta: FlightMeta, part: str | None, path: Path) -> None:
        """A flight read this run, with its part of this run's output (None: it has no samples)."""
        self.misses += 1
        self.run_keys.append(key)
        m = asdict(meta)
        m["warnings"] = [w.replace(str(path), _PATH) for w in meta.warnings]
        if not _storable(m):   # a meta the cache cannot store exactly: not cached
            self.n_uncached += 1
            return
        stat = None
        if part is not None:
            dst = self.part_path(key)
            tmp = dst + ".tmp"
            if os.path.lexists(tmp):
                os.unlink(tmp)
            link_or_copy(part, tmp)   # no hard links here: the cache keeps its own copy
            os.replace(tmp, dst)
            st = os.stat(dst)
            stat = [st.st_size, st.st_mtime_ns]
            self.run_parts.append([key, meta.n_samples])
        self._new_flights[key] = {"status": "ok", "meta": m, "part": stat}

    def put_error(self, key: str, err: FlightLogError, path: Path) -> None:
        self.misses += 1
        self.run_keys.append(key)
        self._new_flights[key] = {"status": "rejected", "message": str(err).replace(str(path), _PATH),
                                  "format": getattr(err, "format", None),
                                  "n_raw_rows": getattr(err, "n_raw_rows", None)}

    # -------------------------------------------------------------------------------------------- experiments
    def experiment_key(self, exp, shas: list[str], base: Path | None) -> str:
        h = self._exp_hash.copy()
        h.update("\0".join([repr(exp), str(base), *shas]).encode())
        return h.hexdigest()

    def experiment(self, key: str) -> dict | None:
        """The entry of ``key`` from the last run, if all its flights' entries and parts are still there."""
        e = self._experiments.get(key)
        if e is None:
            return None
        for fk in e["flight_keys"]:
            f = self._flights.get(fk)
            if f is None or not self._part_ok(fk, f):
                return None
        return e

    def replay_experiment(self, key: str, entry: dict) -> None:
        """An experiment as this run's (its flights' entries carried over; the caller adds its outputs)."""
        self._new_experiments[key] = entry
        self.experiment_hits += 1
        for fk in entry["flight_keys"]:
            self._new_flights[fk] = self._flights[fk]
        self.hits += len(entry["flight_keys"])
        self.run_parts.extend(entry["parts"])

    def put_experiment(self, key: str, entry: dict) -> bool:
        """Keep an experiment computed this run; not kept (False) unless JSON holds it exactly (no NaN or
        infinity: orjson would write null)."""
        if not _storable(entry):
            return False
        self._new_experiments[key] = entry
        return True

    def save(self) -> None:
        """Write this run's entries as the cache (atomically: the previous state, or this one) and delete the
        parts no entry names."""
        with atomic_path(self.folder / "entries.json", ".json") as tmp, paused_gc():
            tmp.write_bytes(orjson.dumps({"format": _FORMAT, "index": self._new_index, "flights": self._new_flights,
                                          "experiments": self._new_experiments}))
        keep = {f"{k}.parquet" for k, e in self._new_flights.items() if e.get("part") is not None}
        with os.scandir(self.parts) as it:
            for d in it:
                if d.name not in keep:
                    Path(d.path).unlink(missing_ok=True)
