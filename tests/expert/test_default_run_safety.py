"""Issue 24 §2 on the default run's outputs in this checkout (skipped before `make repro` has built them)."""
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.safety_checks import check_run

ROOT = Path(__file__).resolve().parents[2]


def test_the_default_run_keeps_every_demonstration_and_closed_loop_flight_safe():
    costs = ROOT / "data/demos/costs"
    parts = sorted(costs.glob("*.parquet")) if costs.is_dir() else []
    if not parts or (pq.read_schema(parts[0]).metadata or {}).get(b"schema_version") != b"2":
        pytest.skip("the default run's outputs are absent or older than this code: run `make repro`")
    print(check_run(ROOT, min_flights=200))
