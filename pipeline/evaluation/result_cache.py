"""A content-addressed cache of closed-loop results inside a stage (the ``success_rate`` stage's
``success_rate.cache_dir``, default ``.cache/success_rate``; outside every DVC output, git- and DVC-ignored).

DVC re-runs a stage whole when one file of a directory dependency changes: dropping one log into
``data/raw/flights/`` re-runs ``success_rate`` over every experiment, and its closed-loop flights (a plan and two
simulations per experiment) are most of its time. An entry is keyed by everything such a result depends on: the
salt (the source code of the ``pipeline`` package, numpy's version, the world model's files and the configs the
caller names) and the entry's own parts (the instances flown and their seeds, as bytes). A hit returns exactly what
the run computed (JSON round-trips every float), so the stage's outputs are byte-identical with and without the
cache (tested).

The cache mirrors the last run: ``entries.json`` (replaced atomically at :meth:`ResultCache.save`, after the
outputs) holds exactly the entries that run used; a crash leaves the previous one."""
from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np

from pipeline.io import atomic_path

__all__ = ["ResultCache", "code_version", "salt_of", "tree_digest", "value_bytes"]

_FORMAT = "flyinf-result-cache-1"
_PKG = Path(__file__).resolve().parents[1]      # the pipeline package


def tree_digest(*roots: str | Path) -> str:
    """sha256 over the relative names and bytes of every file under ``roots`` (files or folders), in name order."""
    h = hashlib.sha256()
    for root in map(Path, roots):
        files = [root] if root.is_file() else sorted(p for p in root.rglob("*") if p.is_file())
        for p in files:
            h.update(str(p.relative_to(root.parent)).encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def code_version() -> str:
    """sha256 of the ``pipeline`` package's Python sources and numpy's version: a code change invalidates every
    entry."""
    h = hashlib.sha256(f"{_FORMAT}\0{np.__version__}".encode())
    for p in sorted(_PKG.rglob("*.py")):
        h.update(str(p.relative_to(_PKG)).encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


def value_bytes(v) -> bytes:
    """A canonical byte form of a key part: arrays by dtype, shape and bytes; dataclasses field by field; floats by
    their exact hex; containers element by element; anything else by ``repr``."""
    if isinstance(v, np.ndarray):
        a = np.ascontiguousarray(v)
        return b"A" + str(a.dtype).encode() + repr(a.shape).encode() + a.tobytes()
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return b"D" + type(v).__name__.encode() + b"(" + b",".join(
            f.name.encode() + b"=" + value_bytes(getattr(v, f.name)) for f in dataclasses.fields(v)) + b")"
    if isinstance(v, float):
        return b"F" + v.hex().encode()
    if isinstance(v, (list, tuple)):
        return b"L(" + b",".join(value_bytes(x) for x in v) + b")"
    if isinstance(v, dict):
        return b"M(" + b",".join(value_bytes(k) + b":" + value_bytes(x) for k, x in sorted(v.items())) + b")"
    return b"R" + repr(v).encode()


def salt_of(*parts) -> str:
    """The salt of a cache whose entries depend on ``parts`` (configs, digests of input files) and on the code."""
    return hashlib.sha256(value_bytes((code_version(), *parts))).hexdigest()


class ResultCache:
    """Entries (JSON values) by key under ``root``; ``salt`` names what every entry depends on besides its key."""

    def __init__(self, root: str | Path, salt: str):
        self.path = Path(root) / "entries.json"
        self.salt = salt
        self.used: dict[str, object] = {}
        self.hits = self.misses = 0
        try:
            data = json.loads(self.path.read_text())
            self.entries = data["entries"] if data.get("format") == _FORMAT and data.get("salt") == salt else {}
        except (OSError, ValueError, KeyError, TypeError):
            self.entries = {}

    def key(self, *parts) -> str:
        return hashlib.sha256(self.salt.encode() + b"\0" + value_bytes(parts)).hexdigest()

    def get(self, key: str):
        """The entry, or None (a miss)."""
        if key in self.entries:
            self.hits += 1
            self.used[key] = self.entries[key]
            return self.entries[key]
        self.misses += 1
        return None

    def put(self, key: str, value) -> None:
        self.entries[key] = self.used[key] = value

    def save(self) -> None:
        """Keep exactly the entries this run used (atomically)."""
        with atomic_path(self.path, ".json") as tmp:
            tmp.write_text(json.dumps({"format": _FORMAT, "salt": self.salt, "entries": self.used},
                                      allow_nan=True, sort_keys=True))
