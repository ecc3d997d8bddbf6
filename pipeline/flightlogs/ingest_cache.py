"""Per-file incremental ingest: a content-addressed cache of canonicalised flights inside the ``ingest`` stage.

DVC re-runs a stage whole when one file of a directory dependency changes, so the stage keeps its own cache
(``ingest.cache_dir``, default ``.cache/ingest``; outside every DVC output, git- and DVC-ignored). A flight's
entry is keyed by everything its canonical samples depend on: the file's sha256, its format and MCAP topic
override, the ENU origin it was read with, the ``ingest.canon`` parameters and the source code of the flight-log
package (a code change invalidates every entry). An entry holds the samples (without ``flight_id``) and the
:class:`FlightMeta`, or the :class:`FlightLogError` the file gave (a bad file is not re-read either).

The cache mirrors the last run: its store (``flights-<id>.arrow``, one Arrow IPC file memory-mapped on the next run,
so a hit is a zero-copy slice) is rewritten at the end of every run with exactly the flights of that run; files
that left the folder leave the cache. A ``(path, size, mtime)`` index says which digest a file had last time,
so the stage looks an entry up while the file is still being hashed and only waits for the hash to confirm it.
Outputs are byte-identical to an ingest without the cache (tested). Flights of more than ``MAX_ROWS`` samples are
not cached (their parse dominates anyway, and their copy would double the disk use).
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict
from pathlib import Path

import pyarrow as pa

from pipeline.errors import FlightLogError
from pipeline.flightlogs.config import CanonConfig
from pipeline.flightlogs.core import FlightMeta
from pipeline.io import atomic_path

__all__ = ["IngestCache", "MAX_ROWS"]

MAX_ROWS = 1 << 20
_FORMAT = "flyinf-ingest-cache-1"
_PATH = "\0path\0"   # the file's path in a cached error message (restored to the path it has now)


def _code_version() -> str:
    h = hashlib.sha256(_FORMAT.encode())
    pkg = Path(__file__).resolve().parent
    for p in sorted(pkg.glob("*.py")) + [pkg.parent / "schemas.py"]:
        h.update(p.name.encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


class _Recorder:
    """``write_flight`` observer: passes each block on to ``inner`` and keeps it for the cache (given up past
    ``MAX_ROWS`` rows)."""

    def __init__(self, inner):
        self.inner = inner
        self.blocks: list[pa.Table] | None = []
        self.n = 0

    def add(self, tab: pa.Table) -> None:
        self.inner.add(tab)
        if self.blocks is not None:
            self.n += tab.num_rows
            if self.n <= MAX_ROWS:
                self.blocks.append(tab)
            else:
                self.blocks = None

    def clear(self) -> None:
        self.inner.clear()
        self.blocks, self.n = [], 0


class IngestCache:
    def __init__(self, folder: str | Path, config: CanonConfig):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._salt = json.dumps({"code": _code_version(), "canon": asdict(config)}, sort_keys=True, default=str)
        self._index: dict = {}
        self._entries: dict = {}
        self._store = None
        self._store_name = None
        try:
            state = json.loads((self.folder / "entries.json").read_text())
            if state.get("format") == _FORMAT:
                self._index, self._entries = state["index"], state["entries"]
                self._store_name = state["store"]
                self._store = pa.ipc.open_file(pa.memory_map(str(self.folder / self._store_name))).read_all()
        except (OSError, ValueError, KeyError, pa.ArrowInvalid):
            self._index, self._entries, self._store = {}, {}, None   # no cache (or an unreadable one): start again
        self._new_index: dict = {}
        self._new_entries: dict = {}
        self._new_blocks: list[pa.Table] = []
        self._n_new = 0
        self.hits = self.misses = 0

    # ---------------------------------------------------------------------------------------------- lookup
    def key(self, sha256: str, format: str | None, topic: str | None, origin) -> str:
        o = None if origin is None else [float(v) for v in origin]
        return hashlib.sha256(json.dumps([self._salt, sha256, format, topic, o]).encode()).hexdigest()

    def expected_sha(self, path: Path) -> str | None:
        """The digest ``path`` had in the last run, if its size and modification time are unchanged."""
        st = path.stat()
        rec = self._index.get(str(path))
        return rec[2] if rec and rec[0] == st.st_size and rec[1] == st.st_mtime_ns else None

    def get(self, key: str) -> dict | None:
        """The entry of ``key`` from the last run (a good flight or a rejected file), or None."""
        e = self._entries.get(key)
        if e is None or (e["status"] == "ok" and self._store is None):
            return None
        return e

    # ------------------------------------------------------------------------------------------ this run
    def remember(self, path: Path, sha256: str) -> None:
        st = path.stat()
        self._new_index[str(path)] = [st.st_size, st.st_mtime_ns, sha256]

    def replay(self, key: str, entry: dict, path: Path):
        """A cached entry as this run's: returns (meta, [tables]) or raises its FlightLogError."""
        self.hits += 1
        self._new_entries[key] = dict(entry)
        if entry["status"] != "ok":
            err = FlightLogError(entry["message"].replace(_PATH, str(path)))
            err.format, err.n_raw_rows = entry.get("format"), entry.get("n_raw_rows")
            raise err
        tab = self._store.slice(entry["offset"], entry["n"])
        self._new_entries[key] = dict(self._new_entries[key], offset=self._n_new)
        self._new_blocks.append(tab)
        self._n_new += tab.num_rows
        m = dict(entry["meta"])
        m["origin"] = None if m["origin"] is None else tuple(m["origin"])
        m["warnings"] = tuple(w.replace(_PATH, str(path)) for w in m["warnings"])
        return FlightMeta(**m), [tab]

    def recorder(self, inner) -> _Recorder:
        return _Recorder(inner)

    def put_ok(self, key: str, meta: FlightMeta, rec: _Recorder, path: Path) -> None:
        self.misses += 1
        if rec.blocks is None:
            return
        m = asdict(meta)
        m["warnings"] = [w.replace(str(path), _PATH) for w in meta.warnings]
        try:
            json.dumps(m)
        except TypeError:   # a meta the cache cannot store exactly: not cached
            return
        n = sum(t.num_rows for t in rec.blocks)
        self._new_entries[key] = {"status": "ok", "meta": m, "offset": self._n_new, "n": n}
        self._new_blocks.extend(rec.blocks)
        self._n_new += n

    def put_error(self, key: str, err: FlightLogError, path: Path) -> None:
        self.misses += 1
        self._new_entries[key] = {"status": "rejected", "message": str(err).replace(str(path), _PATH),
                                  "format": getattr(err, "format", None), "n_raw_rows": getattr(err, "n_raw_rows", None)}

    def save(self) -> None:
        """Write this run's flights as the cache. The store gets a new name and ``entries.json`` (replaced
        atomically) names it, so a crash at any point leaves the previous cache or this one, never a mix."""
        name = f"flights-{hashlib.sha256(os.urandom(16)).hexdigest()[:16]}.arrow"
        with atomic_path(self.folder / name, ".arrow") as tmp:
            schema = self._new_blocks[0].schema if self._new_blocks else pa.schema([])
            with pa.OSFile(str(tmp), "wb") as fh, pa.ipc.new_file(fh, schema) as w:
                for t in self._new_blocks:
                    w.write_table(t)
        with atomic_path(self.folder / "entries.json", ".json") as tmp:
            tmp.write_text(json.dumps({"format": _FORMAT, "store": name, "index": self._new_index,
                                       "entries": self._new_entries}))
        self._store = None
        self._new_blocks = []
        for p in self.folder.glob("flights-*.arrow"):   # earlier stores (and any a crash left behind)
            if p.name != name:
                p.unlink(missing_ok=True)
