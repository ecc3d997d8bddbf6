"""Issue 23 §4: one vehicle and one field config. The proposed planner flies the RF field that params.yaml's
``expert.planner`` declares (before, it built its field from ExpertConfig() defaults, so
``dvc exp run -S expert.planner.eta_obs=...`` changed the expert and the baselines but not the proposed planner);
the vehicle's constants are declared once."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline.control.simulator import simulate
from pipeline.errors import ConfigError
from pipeline.evaluation.simulated import PlannerSet
from pipeline.params import load_params

ROOT = Path(__file__).resolve().parents[2]


def _params(tmp_path, edit=None):
    data = yaml.safe_load((ROOT / "params.yaml").read_text())
    if edit:
        edit(data)
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_params(path, sections=("planner", "simulation", "expert"))


def _fly(p, wm_path, mission):
    """The proposed planner as the evaluate_sim stage builds it (PlannerSet), flown in closed loop."""
    pset = PlannerSet(str(wm_path), None, p.planner, p.expert.planner, p.simulation, p.expert.seed, {})
    planner = pset.build(["proposed"])["proposed"]
    return simulate(mission, planner, p.simulation, p.planner.filter, np.random.default_rng(0))


def test_a_field_gain_in_params_yaml_changes_the_proposed_planners_flight(tmp_path, small_paths, small_world):
    wm_path = small_paths[0]
    mission = small_world[1][0]
    base = _params(tmp_path)

    def strong(d):
        d["expert"]["planner"]["eta_obs"] = 40 * d["expert"]["planner"]["eta_obs"]
        d["expert"]["planner"]["eta_uav"] = 40 * d["expert"]["planner"]["eta_uav"]

    changed = _params(tmp_path, strong)
    assert changed.expert.planner.eta_obs == 40 * base.expert.planner.eta_obs
    a, b = _fly(base, wm_path, mission), _fly(changed, wm_path, mission)
    assert a.routes == b.routes                             # the plan does not read the field ...
    xa, xb = a.log.select("x", "y").to_numpy(), b.log.select("x", "y").to_numpy()
    assert xa.shape != xb.shape or np.abs(xa - xb).max() > 1.0   # ... the flight does


def test_the_vehicle_is_declared_once_and_the_planners_weights_follow_the_experts(tmp_path):
    def edit(d):
        d["vehicle"]["service_s"] = 5.0
        d["expert"]["planner"]["mu_obs"] = 7.0
        d["planner"]["route"]["w_obs"] = 3.0            # set: keeps its own value

    p = _params(tmp_path, edit)
    assert p.expert.planner.service_s == p.planner.mission.service_s == p.simulation.service_s == 5.0
    assert p.planner.mission.w_safe == 7.0 and p.planner.route.w_obs == 3.0
    assert p.planner.mission.w_bal == p.expert.planner.mu_bal and p.planner.mission.l_ref == p.expert.planner.l_ref
    assert p.planner.mission.w_launch == p.expert.planner.mu_launch
    assert p.simulation.a_max == p.expert.planner.a_max and p.simulation.wp_radius == p.expert.planner.wp_radius

    def twice(d):
        d["simulation"]["service_s"] = 8.0

    with pytest.raises(ConfigError, match=r"simulation\.service_s: declared once, at vehicle\.service_s"):
        _params(tmp_path, twice)


def test_every_stage_tracks_the_params_sections_it_reads():
    """Each stage's `setup(name, sections)` call against its dvc.yaml `params:` (the check setup itself makes)."""
    import ast

    from pipeline.stages.dvcfile import missing_params

    calls = []
    for f in sorted((ROOT / "pipeline/stages").glob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup" and len(node.args) == 2:
                sections = ast.literal_eval(node.args[1])
                if isinstance(node.args[0], ast.JoinedStr):     # setup(f"gng_{source}", ...): both sides
                    calls += [(ast.unparse(node.args[0])[2:-1].replace("{source}", side), sections)
                              for side in ("sim", "real")]
                else:
                    calls.append((ast.literal_eval(node.args[0]), sections))
    assert len(calls) == 16
    assert {stage: missing_params(stage, sections) for stage, sections in calls} == {s: [] for s, _ in calls}
    assert missing_params("success_rate", ("success_rate", "planner", "simulation", "expert", "gng")) == ["gng"]
