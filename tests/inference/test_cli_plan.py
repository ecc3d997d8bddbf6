"""`flyinf plan`: a mission file in, the decision out (routes, Δ per level, candidates), typed errors for bad
files; the closed-loop log it can write is a valid `sim_log` table."""
from __future__ import annotations

import json
import re

import pytest

from pipeline.cli import main
from pipeline.errors import MissionFileError
from pipeline.io import read_table
from pipeline.scenarios import read_mission_file

MISSION = """name: demo
depot: [500, 500]
n_uavs: 3
targets:
  - [200, 700]
  - [250, 820]
  - [800, 760]
  - [870, 600]
  - [700, 200]
  - [620, 150]
  - [300, 300]
  - {x: 180, y: 420, z: 200}
  - [560, 900]
  - [910, 350]
static_obstacles: [[650, 650, 40]]
dynamic_obstacles: [[300, 500, 15, 2.0, 1.0]]
"""


@pytest.fixture
def world_dir(small_wm, tmp_path_factory):
    d = tmp_path_factory.mktemp("wm") / "worldmodel"
    small_wm.save(d)
    return d


def test_plan_command_writes_the_decision_and_a_sim_log(world_dir, tmp_path, capsys):
    mf = tmp_path / "m.yaml"
    mf.write_text(MISSION)
    out, log, fig = tmp_path / "d.json", tmp_path / "log.parquet", tmp_path / "fig.png"
    rc = main(["plan", str(mf), "--world-model", str(world_dir), "--params", str(tmp_path / "none.yaml"),
               "--new-target", "520,300", "-o", str(out), "--simulate", str(log), "--figure", str(fig)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "Δ: mission" in text and "route candidates" in text
    # the times printed are a running planner's; the kernels' one-off loading is reported apart
    m = re.search(r"decided in plan ([0-9.]+) ms, new target ([0-9.]+) ms; one-off start-up ([0-9]+) ms", text)
    assert m, text
    assert float(m[1]) < float(m[3]) or float(m[3]) < 50
    d = json.loads(out.read_text())
    assert sorted(t for r in d["routes"] for t in r) == list(range(1, 12))      # 10 targets + the new one
    assert set(d["delta"]) == {"mission", "route", "motion", "total"}
    assert {"mission", "route", "motion"} <= set(d["candidates"])
    assert read_table(log, "sim_log").height > 0
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_mission_files_are_typed_errors(tmp_path, world_dir, capsys):
    cases = {"no_targets.yaml": "depot: [1, 2]\n", "nan.yaml": "depot: [1, 2]\ntargets: [[1, .nan]]\n",
             "bad.json": "{not json", "key.yaml": "depot: [0, 0]\ntargets: [[1, 2]]\ncolour: red\n",
             "obst.yaml": "depot: [0, 0]\ntargets: [[1, 2]]\nstatic_obstacles: [[1, 2]]\n"}
    expect = {"no_targets.yaml": "targets: missing key", "nan.yaml": r"targets\[0\]: NaN", "bad.json": "malformed JSON",
              "key.yaml": "colour: unknown key", "obst.yaml": r"static_obstacles\[0\]: expected 3 numbers"}
    for name, text in cases.items():
        p = tmp_path / name
        p.write_text(text)
        with pytest.raises(MissionFileError, match=expect[name]) as e:
            read_mission_file(p)
        assert str(p) in str(e.value)
        assert main(["plan", str(p), "--world-model", str(world_dir)]) == 2
    assert "error:" in capsys.readouterr().err
