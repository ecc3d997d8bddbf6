"""A small real world model for the inference and closed-loop tests: random missions, the GA–RF expert,
motion features, a Growing Neural Gas and WorldModel.fit — the pipeline's own components, in process."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.expert.config import ExpertConfig
from pipeline.expert.demonstrations import solve_missions
from pipeline.scenarios import ScenarioConfig, generate_missions, missions_to_tables
from pipeline.symbols.features import FeatureConfig, sim_features
from pipeline.symbols.gng import GNGConfig, add_letters, fit_letters
from pipeline.worldmodel import Demonstrations, WorldModel, WorldModelConfig

SCEN = ScenarioConfig(n_train=60, n_test=0, n_min=10, n_max=22, n_uavs=4, n_dynamic_min=0, n_dynamic_max=1)
EXPERT = ExpertConfig(generations=25, patience=6, time_budget_s=2.0)


@pytest.fixture(scope="session")
def small_world():
    """(world model, training missions, demo tables) built from 60 demonstrations."""
    missions = generate_missions(SCEN, np.random.default_rng(11))
    tabs = missions_to_tables(missions, "train")
    out = solve_missions(missions, EXPERT, root_seed=5, rate_hz=2.0)
    seg = sim_features(out["trajectories"], tabs["missions"], tabs["obstacles"], FeatureConfig())
    cols = ("v", "psi_dot", "kappa", "rho", "d_obs_min", "d_uav_min")
    gng, _ = fit_letters(seg, cols, GNGConfig(max_nodes=24, utility_moves=5).estimator("sim"))
    lettered = add_letters(seg, cols, gng)
    wm = WorldModel.fit(Demonstrations(tabs["missions"], tabs["targets"], out["plans"]), lettered, WorldModelConfig())
    return wm, missions, out


@pytest.fixture(scope="session")
def small_wm(small_world):
    return small_world[0]


@pytest.fixture(scope="session")
def small_paths(small_world, tmp_path_factory):
    """The small world model and a Q-table trained on the same demonstrations, saved as the stages do."""
    from pipeline.baselines.qlearning import QLearningConfig, motion_windows, train
    from pipeline.symbols.features import FeatureConfig, sim_features
    from pipeline.symbols.gng import GNGConfig, add_letters, fit_letters

    wm, missions, out = small_world
    d = tmp_path_factory.mktemp("models")
    wm.save(d / "worldmodel")
    tabs = missions_to_tables(missions, "train")
    seg = sim_features(out["trajectories"], tabs["missions"], tabs["obstacles"], FeatureConfig())
    cols = ("v", "psi_dot", "kappa", "rho", "d_obs_min", "d_uav_min")
    gng, _ = fit_letters(seg, cols, GNGConfig(max_nodes=24, utility_moves=5).estimator("sim"))
    lettered = add_letters(seg, cols, gng)
    win = motion_windows(lettered, out["trajectories"], out["plans"], tabs["targets"], tabs["missions"])
    routes = {mid: [g["target_id"].to_list() for _, g in grp.sort("uav_id", "seq").group_by("uav_id",
                                                                                         maintain_order=True)]
              for (mid,), grp in out["plans"].group_by("mission_id")}
    model = train(missions, routes, win, wm, QLearningConfig(episodes=200), EXPERT, np.random.default_rng(0))
    model.save(d / "qtable.npz")
    return d / "worldmodel", d / "qtable.npz", routes
