"""Atomic writers (temporary file in the same folder + ``os.replace``) and schema-checked readers."""
from __future__ import annotations

import contextlib
import glob
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq

from pipeline.errors import SchemaError
from pipeline.schemas import check_version, schema, validate

__all__ = ["atomic_path", "write_table", "read_table", "table_parts", "write_json", "write_text", "write_npz",
           "read_npz", "json_default", "PART_GLOB"]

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


def _to_arrow(data: pl.DataFrame | pa.Table) -> pa.Table:
    if isinstance(data, pl.DataFrame):
        return data.to_arrow()
    return data


def write_table(data: pl.DataFrame | pa.Table, path: str | Path, name: str) -> Path:
    """Validate ``data`` against schema ``name`` and write it as Parquet atomically (deterministic bytes)."""
    table = validate(_to_arrow(data), name, where=str(path))
    with atomic_path(path, ".parquet") as tmp:
        pq.write_table(table, tmp, compression="zstd", write_statistics=True)
    return Path(path)


def table_parts(path: str | Path) -> list[Path]:
    """The part files of a partitioned table (a folder of ``part-NNNNNN.parquet``), in order."""
    return sorted(Path(path).glob(PART_GLOB))


def read_table(path: str | Path, name: str) -> pl.DataFrame:
    """Read a Parquet table written by :func:`write_table` -- or a partitioned table, a folder of parts
    (:func:`table_parts`, e.g. ``data/flights/samples/``), concatenated in order -- refusing unknown schema
    versions."""
    path = Path(path)
    if not path.exists():
        sch_stage = schema(name).metadata[b"stage"].decode()
        raise SchemaError(f"{path}: table {name!r} not found; build it with `dvc repro {sch_stage}`")
    parts = table_parts(path) if path.is_dir() else [path]
    if not parts:
        raise SchemaError(f"{path}: partitioned table {name!r} has no {PART_GLOB} files")
    tabs = []
    for p in parts:
        check_version(pq.read_schema(p).metadata, name, str(p))
        tabs.append(validate(pq.read_table(p), name, where=str(p)))
    return pl.from_arrow(tabs[0] if len(tabs) == 1 else pa.concat_tables(tabs))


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
