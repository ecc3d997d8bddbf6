import shutil
from pathlib import Path

import pytest
import yaml

from pipeline.config import merge
from pipeline.errors import ConfigError
from pipeline.expert import ExpertConfig
from pipeline.params import load_params
from pipeline.scenarios import ScenarioConfig

ROOT = Path(__file__).resolve().parents[2]


def _write(tmp_path, data):
    p = tmp_path / "params.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.fixture
def params_data():
    return yaml.safe_load((ROOT / "params.yaml").read_text())


def test_default_params_load(params_data):
    p = load_params(ROOT / "params.yaml")
    assert p.scenarios.n_train == params_data["scenarios"]["n_train"]
    assert isinstance(p.expert.planner, ExpertConfig)


def test_unknown_key_names_the_key(tmp_path, params_data):
    params_data["expert"]["planner"]["mu_balance"] = 1.0
    with pytest.raises(ConfigError, match=r"expert\.planner\.mu_balance: unknown key"):
        load_params(_write(tmp_path, params_data))


def test_missing_key_names_the_key(tmp_path, params_data):
    del params_data["scenarios"]["d_min"]
    with pytest.raises(ConfigError, match=r"scenarios\.d_min: missing key \(expected float\)"):
        load_params(_write(tmp_path, params_data))


@pytest.mark.parametrize("key,value,msg", [
    ("n_train", "many", r"scenarios\.n_train: got 'many', expected int"),
    ("n_train", 1.5, r"scenarios\.n_train: got 1\.5, expected int"),
    ("n_train", True, r"scenarios\.n_train: got True, expected int"),
    ("area_w", -3.0, r"scenarios\.area_w: got -3\.0, expected > 0"),
    ("n_max", 5, r"scenarios\.n_max: got 5, expected >= n_min"),
])
def test_ill_typed_or_out_of_range(tmp_path, params_data, key, value, msg):
    params_data["scenarios"][key] = value
    with pytest.raises(ConfigError, match=msg):
        load_params(_write(tmp_path, params_data))


def test_choice_and_unknown_section(tmp_path, params_data):
    params_data["expert"]["planner"]["objective"] = "fastest"
    with pytest.raises(ConfigError, match=r"expert\.planner\.objective: got 'fastest', expected one of"):
        load_params(_write(tmp_path, params_data))
    params_data["expert"]["planner"]["objective"] = "paper"
    params_data["nonsense"] = {}
    with pytest.raises(ConfigError, match=r"nonsense: unknown section"):
        load_params(_write(tmp_path, params_data))


def test_malformed_yaml(tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text("scenarios: [unclosed\n")
    with pytest.raises(ConfigError, match="malformed YAML"):
        load_params(p)


def test_library_configs_validate_on_construction():
    with pytest.raises(ConfigError, match="objective"):
        ExpertConfig(objective="nope")
    with pytest.raises(ConfigError, match="pop_size"):
        ExpertConfig(pop_size=1)
    assert ScenarioConfig(n_train=3).n_train == 3
    assert ExpertConfig(mu_bal=1).mu_bal == 1.0 and isinstance(ExpertConfig(mu_bal=1).mu_bal, float)


def test_profile_merge_rejects_unknown_override(params_data):
    with pytest.raises(ConfigError, match=r"scenarios\.n_trains: unknown key in profile override"):
        merge(params_data, {"scenarios": {"n_trains": 3}})
    smoke = yaml.safe_load((ROOT / "params-smoke.yaml").read_text())
    merged = merge(params_data, smoke)
    assert merged["scenarios"]["n_train"] == smoke["scenarios"]["n_train"]


def test_apply_profile_writes_valid_params(tmp_path):
    from pipeline.stages.profile import apply_profile

    shutil.copy(ROOT / "params.yaml", tmp_path / "params.yaml")
    shutil.copy(ROOT / "params-smoke.yaml", tmp_path / "params-smoke.yaml")
    apply_profile(str(tmp_path / "params.yaml"), str(tmp_path / "params-smoke.yaml"))
    p = load_params(tmp_path / "params.yaml")
    assert p.scenarios.n_train == yaml.safe_load((ROOT / "params-smoke.yaml").read_text())["scenarios"]["n_train"]
