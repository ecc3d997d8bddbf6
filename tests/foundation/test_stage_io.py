"""Stage I/O is declared once, in dvc.yaml: stages look their paths up there and cannot use undeclared ones."""
from __future__ import annotations

import pytest
import yaml

from pipeline.errors import ConfigError
from pipeline.stages import dvcfile
from pipeline.stages.common import stage_io

FOUNDATION = ("pipeline/schemas.py", "pipeline/io.py", "pipeline/config.py", "pipeline/params.py",
              "pipeline/errors.py", "pipeline/stages/common.py", "pipeline/stages/dvcfile.py")


def test_lookup_by_suffix_and_undeclared_paths_are_errors(tmp_path, monkeypatch):
    (tmp_path / "dvc.yaml").write_text(yaml.safe_dump({"stages": {"s": {
        "cmd": "x", "deps": ["data/a/plans.parquet", "models/m"],
        "outs": ["reports/eval/real.json", {"data/b/t.parquet": {"cache": False}}],
        "metrics": [{"reports/metrics/real.json": {"cache": False}}]}}}))
    monkeypatch.chdir(tmp_path)
    io = stage_io("s")
    assert str(io.dep("plans.parquet")) == "data/a/plans.parquet" and str(io.dep("models/m")) == "models/m"
    assert str(io.out("t.parquet")) == "data/b/t.parquet"
    assert str(io.out("metrics/real.json")) == "reports/metrics/real.json"
    with pytest.raises(ConfigError, match=r"stage 's' declares 2 .*real\.json"):
        io.out("real.json")  # ambiguous
    with pytest.raises(ConfigError, match=r"stage 's' declares no dep matching 'costs.parquet'"):
        io.dep("costs.parquet")
    with pytest.raises(ConfigError, match="no stage 'nope'"):
        stage_io("nope")


def test_every_stage_lists_the_foundation_modules():
    spec = yaml.safe_load(dvcfile.ROOT_DVC.read_text())
    for name, st in spec["stages"].items():
        missing = [f for f in FOUNDATION if f not in st["deps"]]
        assert not missing, (name, missing)


def test_no_timing_output_is_declared():
    """Wall-clock numbers vary run to run: no declared output may hold them (a fresh repro keeps dvc.lock)."""
    text = dvcfile.ROOT_DVC.read_text()
    assert "timings" not in text and "latency" not in text


def test_every_stage_lists_every_pipeline_module_its_code_imports():
    """dvc.yaml deps cover the stage's whole import closure inside pipeline/, so editing any module a stage runs
    re-runs the stage (a file, or a directory the stage lists)."""
    from tools.dvc_deps import closure, stage_module

    root = dvcfile.ROOT_DVC.parent
    spec = yaml.safe_load(dvcfile.ROOT_DVC.read_text())
    for name, st in spec["stages"].items():
        deps = [str(d) for d in st["deps"]]
        missing = sorted(f for f in closure(stage_module(st), root)
                         if f not in deps and not any(f.startswith(d.rstrip("/") + "/") for d in deps))
        assert not missing, (name, missing)


def test_dvc_yaml_code_deps_are_what_the_tool_writes():
    """Package folders where a stage uses most of a package, files elsewhere (tools/dvc_deps.py): dvc.yaml is
    kept in step with the code by `python -m tools.dvc_deps`."""
    from tools.dvc_deps import main

    assert main(["--check"]) == 0


def test_atomic_write_removes_what_a_killed_write_left(tmp_path):
    from pipeline.io import atomic_path

    out = tmp_path / "t.parquet"
    left = tmp_path / ".t.parquet.abc123.parquet"      # what a SIGKILL mid-write leaves
    left.write_bytes(b"half")
    other = tmp_path / ".u.parquet.abc123.parquet"     # another output's: not touched
    other.write_bytes(b"x")
    with atomic_path(out, ".parquet") as tmp:
        tmp.write_bytes(b"whole")
    assert out.read_bytes() == b"whole" and not left.exists() and other.exists()
