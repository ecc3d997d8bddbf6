"""The Q-learning baseline (trained on real demonstrations; stored without pickle) and every baseline
behind the planner protocol, flown by the same simulator."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from pipeline.baselines.common import swarm_size_mode
from pipeline.baselines.insertion import InsertionPlanner
from pipeline.baselines.qlearning import QLearningConfig, QLearningModel, QLearningPlanner, motion_windows, train
from pipeline.baselines.solvers import ExpertReplanner, SolverPlanner
from pipeline.control.simulator import NewTarget, SimConfig, simulate
from pipeline.expert.config import ExpertConfig
from pipeline.inference import PlannerConfig
from pipeline.scenarios import missions_to_tables, n_bucket

ECFG = ExpertConfig(generations=25, patience=6, time_budget_s=2.0)


def _routes_of(plans: pl.DataFrame) -> dict:
    return {
        mid: [g["target_id"].to_list() for _, g in grp.sort("uav_id", "seq").group_by("uav_id", maintain_order=True)]
        for (mid,), grp in plans.group_by("mission_id")
    }


@pytest.fixture(scope="module")
def qmodel(small_world, tmp_path_factory):
    from pipeline.symbols.features import FeatureConfig, sim_features
    from pipeline.symbols.gng import GNGConfig, add_letters, fit_letters

    wm, missions, out = small_world
    tabs = missions_to_tables(missions, "train")
    seg = sim_features(out["trajectories"], tabs["missions"], tabs["obstacles"], FeatureConfig())
    cols = ("v", "psi_dot", "kappa", "rho", "d_obs_min", "d_uav_min")
    gng, _ = fit_letters(seg, cols, GNGConfig(max_nodes=24, utility_moves=5).estimator("sim"))
    lettered = add_letters(seg, cols, gng)
    win = motion_windows(lettered, out["trajectories"], out["plans"], tabs["targets"], tabs["missions"])

    def fit(windows=win):
        return train(
            missions, _routes_of(out["plans"]), windows, wm, QLearningConfig(episodes=300), ECFG,
            np.random.default_rng(0)
        )

    model = fit()
    path = model.save(tmp_path_factory.mktemp("q") / "qtable.npz")
    return model, path, win, fit, (lettered, out, tabs)


def test_q_tables_round_trip_without_pickle(qmodel):
    model, path, win, _, _ = qmodel
    with np.load(path, allow_pickle=False) as z:
        assert set(z.files) == {"q_route", "pi_expert", "q_motion", "header"}
    back = QLearningModel.load(path)
    assert np.array_equal(back.q_route, model.q_route) and np.array_equal(back.q_motion, model.q_motion)
    assert back.config == model.config and back.q_mode == model.q_mode
    assert model.summary["expert_steps"] > 0 and win.height > 0
    assert np.allclose(model.pi_expert.sum(axis=1)[model.pi_expert.sum(axis=1) > 0], 1.0)
    assert np.allclose(model.q_motion.sum(axis=1)[model.q_motion.sum(axis=1) > 0], 1.0)


def test_training_again_writes_a_byte_identical_table(qmodel, tmp_path):
    _, path, _, fit, _ = qmodel
    again = fit().save(tmp_path / "again.npz")
    assert again.read_bytes() == path.read_bytes()   # nothing run-dependent (e.g. a wall time) in the file


def test_q_learning_plans_visit_every_target_once(qmodel, small_world, small_wm):
    model = qmodel[0]
    p = QLearningPlanner(model, small_wm, ECFG)
    for m in small_world[1][:10]:
        d = p.plan(m)
        assert sorted(t for r in d.routes for t in r) == list(range(1, m.n_targets + 1))
        assert len(d.routes) == m.n_uavs


def test_q_learning_forced_to_a_fleet_size_flies_exactly_that_many(qmodel, small_world):
    """The comparison at equal swarm size: with ``n_uavs`` exactly that many UAVs fly, every target once."""
    p = QLearningPlanner(qmodel[0], None, ECFG)
    flown = []
    for m in small_world[1][:12]:
        free = [r for r in p.solve(m, None) if r]
        flown.append(len(free))
        for q in (1, 2, 3, m.n_uavs):
            routes = [r for r in p.solve(m, None, n_uavs=q) if r]
            assert len(routes) == min(q, m.n_uavs, m.n_targets), (m.mission_id, q)
            assert sorted(t for r in routes for t in r) == list(range(1, m.n_targets + 1))
    assert len(set(flown)) >= 1


def test_swarm_size_mode_is_the_demonstrations_most_frequent(small_wm, small_world):
    mode = swarm_size_mode(small_wm)
    plans = small_world[2]["plans"]
    q = plans.group_by("mission_id").agg(pl.col("uav_id").n_unique().alias("q"))
    n = {m.mission_id: m.n_targets for m in small_world[1]}
    q = q.with_columns(nb=pl.Series([int(n_bucket(n[i])) for i in q["mission_id"]]))
    for nb, g in q.group_by("nb"):
        counts = g["q"].value_counts().sort(["count", "q"], descending=[True, False])
        assert mode[nb[0]] == counts["q"][0]


@pytest.mark.parametrize("name", ["qlearning", "insertion", "pyvrp", "ortools", "ga_rf"])
def test_every_baseline_flies_a_mission_with_a_new_target(name, qmodel, small_world, small_wm):
    model = qmodel[0]
    mode = swarm_size_mode(small_wm)

    def q_of(inst):
        return mode[int(n_bucket(inst.n_targets))]

    p = {
        "qlearning": lambda: QLearningPlanner(model, small_wm, ECFG),
        "insertion": lambda: InsertionPlanner(q_of, ECFG),
        "pyvrp": lambda: SolverPlanner("pyvrp", q_of, 100, ECFG),
        "ortools": lambda: SolverPlanner("ortools", q_of, 5, ECFG),
        "ga_rf": lambda: ExpertReplanner(ECFG),
    }[name]()
    m = max(small_world[1], key=lambda x: x.n_targets)
    res = simulate(
        m,
        p,
        SimConfig(),
        PlannerConfig().filter,
        np.random.default_rng(0),
        events=[NewTarget(40.0, (850.0, 150.0, m.altitude))],
    )
    assert not res.flagged, name
    assert sorted(t for v in res.visited for t in v) == list(range(1, m.n_targets + 2)), name
    assert res.inside_obstacle_s == 0.0
    if name == "qlearning":
        assert res.n_decisions > 0  # its motion level flew


@pytest.mark.parametrize("batch_rows", [50, 1 << 20])
def test_batched_motion_windows_equal_the_whole_table_call(qmodel, tmp_path, batch_rows):
    """The stage's path: segments a batch of whole missions at a time, trajectories a lazy scan of a
    partitioned table filtered to each batch's missions -- the same windows in the same order."""
    from pipeline.baselines.qlearning import SEGMENT_COLUMNS, batched_motion_windows
    from pipeline.batches import key_batches
    from pipeline.io import TableParts, scan_table, write_table

    _, _, win, _, (lettered, out, tabs) = qmodel
    seg_path = write_table(lettered, tmp_path / "segments_sim.parquet", "segments")
    tr = out["trajectories"].sort("mission_id")
    with TableParts(tmp_path / "trajectories", "trajectories") as parts:
        for (_,), g in tr.group_by("mission_id", maintain_order=True):
            parts.write(g)
    def batches():
        return batched_motion_windows(
            key_batches(seg_path, "segments", "mission_or_flight_id", columns=SEGMENT_COLUMNS, batch_rows=batch_rows),
            scan_table(tmp_path / "trajectories", "trajectories"), out["plans"], tabs["targets"], tabs["missions"])

    got = list(batches())
    assert len(got) > (1 if batch_rows == 50 else 0) and pl.concat(got).equals(win)
    # trained on the batches as they come (the stage's path): the same bytes as on the whole table
    _, path, _, fit, _ = qmodel
    assert fit(batches()).save(tmp_path / "batched.npz").read_bytes() == path.read_bytes()
