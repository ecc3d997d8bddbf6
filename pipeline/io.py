"""Atomic writers (temporary file in the same folder + ``os.replace``) and schema-checked readers."""
from __future__ import annotations

import contextlib
import glob
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq

from pipeline.errors import SchemaError
from pipeline.schemas import check_version, schema, validate

__all__ = ["atomic_path", "write_table", "read_table", "iter_parts", "scan_table", "table_parts", "TableParts",
           "write_json", "write_text", "write_npz",
           "read_npz", "json_default", "PART_GLOB", "PARQUET_OPTIONS"]

PARQUET_OPTIONS = {"compression": "zstd", "write_statistics": True}   # tables (the samples writer tunes its own)
PART_GLOB = "part-*.parquet"   # the files of a partitioned table (a folder; read in name order)


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success it is renamed onto ``path``, on error removed. A
    process killed mid-write (SIGKILL, power loss) leaves ``path`` as it was and its temporary file behind; the
    next successful write of ``path`` removes such leftovers (one writer per output, as DVC runs stages)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    prefix, sfx = f".{path.name}.", suffix or ".tmp"
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=sfx, dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise
    for stale in path.parent.glob(f"{glob.escape(prefix)}*{glob.escape(sfx)}"):
        with contextlib.suppress(FileNotFoundError):
            stale.unlink()


class TableParts:
    """A partitioned table (a folder of ``part-NNNNNN.parquet``, read by :func:`read_table`) written atomically,
    a part at a time, so a stage producing more rows than memory holds writes them as they come.

    :meth:`write` adds the next part (validated against schema ``name``, the bytes of :func:`write_table`);
    subclasses write parts their own way into :meth:`next_part` and :meth:`keep` them. Parts go to a temporary
    folder next to ``path`` that replaces ``path`` at a clean exit (a folder without parts gets one empty part,
    so the schema is always there) and is removed on an error. A killed run leaves ``path`` as it was (or,
    killed between the two renames, absent: DVC re-runs the stage) and its temporary folders, which the next
    successful write of ``path`` removes (one writer per output, as DVC runs stages)."""

    def __init__(self, path: str | Path, name: str):
        self.path = Path(path)
        self.name = name
        self.parts: list[str] = []   # the parts written (inside the temporary folder until the exit)
        self.n_rows = 0
        self._tmp: str | None = None

    def __enter__(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".tmpdir", dir=self.path.parent)
        return self

    def next_part(self) -> str:
        return f"{self._tmp}/part-{len(self.parts):06d}.parquet"

    def keep(self, part: str, n_rows: int) -> None:
        self.parts.append(part)
        self.n_rows += n_rows

    def write(self, data: pl.DataFrame | pa.Table) -> None:
        table = validate(_to_arrow(data), self.name, where=str(self.path))
        p = self.next_part()
        pq.write_table(table, p, **PARQUET_OPTIONS)
        self.keep(p, table.num_rows)

    def _write_empty(self) -> None:
        self.write(schema(self.name).empty_table())

    def __exit__(self, *exc):
        if exc[0] is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            return False
        try:
            if not self.parts:
                self._write_empty()
            if self.path.exists() or self.path.is_symlink():
                old = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".old", dir=self.path.parent))
                os.replace(self.path, old / "x")
            os.replace(self._tmp, self.path)
        except BaseException:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise
        self.parts = [str(self.path / os.path.basename(p)) for p in self.parts]
        for stale in self.path.parent.glob(f".{glob.escape(self.path.name)}.*"):  # this run's old copy, and
            if stale.suffix in (".tmpdir", ".old"):                               # a killed run's leftovers
                shutil.rmtree(stale, ignore_errors=True)
        return False


def _to_arrow(data: pl.DataFrame | pa.Table) -> pa.Table:
    if isinstance(data, pl.DataFrame):
        return data.to_arrow()
    return data


def write_table(data: pl.DataFrame | pa.Table, path: str | Path, name: str) -> Path:
    """Validate ``data`` against schema ``name`` and write it as Parquet atomically (deterministic bytes)."""
    table = validate(_to_arrow(data), name, where=str(path))
    with atomic_path(path, ".parquet") as tmp:
        pq.write_table(table, tmp, **PARQUET_OPTIONS)
    return Path(path)


def table_parts(path: str | Path) -> list[Path]:
    """The part files of a partitioned table (a folder of ``part-NNNNNN.parquet``), in order."""
    return sorted(Path(path).glob(PART_GLOB))


def read_table(path: str | Path, name: str) -> pl.DataFrame:
    """Read a Parquet table written by :func:`write_table` -- or a partitioned table, a folder of parts
    (:func:`table_parts`, e.g. ``data/flights/samples/``), concatenated in order -- refusing unknown schema
    versions."""
    tabs = list(_arrow_parts(path, name))
    return pl.from_arrow(tabs[0] if len(tabs) == 1 else pa.concat_tables(tabs))


def iter_parts(path: str | Path, name: str) -> Iterator[pl.DataFrame]:
    """The parts of a partitioned table one at a time (a single-file table is one part), each checked as
    :func:`read_table` checks it: a stage that works part by part holds one part in memory."""
    for tab in _arrow_parts(path, name):
        yield pl.from_arrow(tab)


def scan_table(path: str | Path, name: str) -> pl.LazyFrame:
    """A polars lazy scan of a table (or of every part of a partitioned one), after the checks
    :func:`read_table` makes on each file's schema (version, columns and types; no data is read): filters and
    projections are pushed down, so e.g. one mission's rows are read without loading the table."""
    path = Path(path)
    files = table_parts(path) if path.is_dir() else [path]
    if not path.exists() or not files:
        next(_arrow_parts(path, name))   # raises the not-found / no-parts error
    want = schema(name)
    for p in files:
        got = pq.read_schema(p)
        check_version(got.metadata, name, str(p))
        if got.remove_metadata() != want.remove_metadata():
            raise SchemaError(f"{p}: table {name!r} columns {got.names} ({got.types}) differ from its schema; "
                              f"rebuild it with `dvc repro {want.metadata[b'stage'].decode()}`")
    return pl.scan_parquet([str(p) for p in files])


def _arrow_parts(path: str | Path, name: str) -> Iterator[pa.Table]:
    path = Path(path)
    if not path.exists():
        sch_stage = schema(name).metadata[b"stage"].decode()
        raise SchemaError(f"{path}: table {name!r} not found; build it with `dvc repro {sch_stage}`")
    parts = table_parts(path) if path.is_dir() else [path]
    if not parts:
        raise SchemaError(f"{path}: partitioned table {name!r} has no {PART_GLOB} files")
    for p in parts:
        check_version(pq.read_schema(p).metadata, name, str(p))
        yield validate(pq.read_table(p), name, where=str(p))


def json_default(o: Any):
    """``json.dumps(default=)`` of every JSON writer here: numpy scalars and arrays, paths."""
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json(obj: Any, path: str | Path) -> Path:
    with atomic_path(path, ".json") as tmp:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=True, default=json_default, allow_nan=False) + "\n")
    return Path(path)


def write_text(text: str, path: str | Path) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_npz(path: str | Path, **arrays: np.ndarray) -> Path:
    """Write arrays to ``.npz`` atomically (no pickled objects: object arrays are refused)."""
    for k, v in arrays.items():
        if np.asarray(v).dtype == object:
            raise TypeError(f"{k}: object arrays are not allowed in .npz (no pickle)")
    with atomic_path(path, ".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
    return Path(path)


def read_npz(path: str | Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}
