"""Test helpers for the ingest outputs' layout (the partitioned ``samples/`` table)."""
from __future__ import annotations

import polars as pl


def write_parts(samples: pl.DataFrame, folder):
    """``samples`` as the ingest stage lays it out: one part per flight, in order."""
    from pipeline.flightlogs.writer import SamplesParts

    with SamplesParts(folder) as parts:
        for fid in samples["flight_id"].unique(maintain_order=True):
            with parts.flight() as w:
                w.write(samples.filter(pl.col("flight_id") == fid))


def output_bytes(folder) -> dict:
    """Every file under ``folder`` (e.g. each part of ``samples/``) -> its bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}
