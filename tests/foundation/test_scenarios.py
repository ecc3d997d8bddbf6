import numpy as np
import pytest

from pipeline.scenarios import (
    MissionInstance,
    ScenarioConfig,
    generate_missions,
    missions_from_tables,
    missions_to_tables,
    n_bucket,
    read_tsplib,
)


def test_generated_missions_follow_the_distribution():
    cfg = ScenarioConfig(n_min=10, n_max=50)
    ms = generate_missions(cfg, np.random.default_rng(0), 200)
    ns = np.array([m.n_targets for m in ms])
    assert ns.min() >= 10 and ns.max() <= 50 and len(set(ns)) > 20
    for m in ms:
        assert np.allclose(m.depot, [500, 500, 200])
        assert (m.targets[:, :2] >= 0).all() and (m.targets[:, :2] <= 1000).all()
        assert np.allclose(m.targets[:, 2], 200.0)
        so = m.static_obstacles
        if len(so):
            d = np.hypot(m.targets[:, None, 0] - so[None, :, 0], m.targets[:, None, 1] - so[None, :, 1])
            assert (d > so[None, :, 2] + cfg.d_min_obs).all()
        assert cfg.n_static_min <= len(so) <= cfg.n_static_max


def test_missions_are_reproducible_individually():
    cfg = ScenarioConfig()
    a = generate_missions(cfg, np.random.default_rng(1), 5)
    b = generate_missions(cfg, np.random.default_rng(1), 5)
    c = generate_missions(cfg, np.random.default_rng(2), 5)
    assert all(np.array_equal(x.targets, y.targets) for x, y in zip(a, b))
    assert not np.array_equal(a[0].targets, c[0].targets)


def test_tables_roundtrip():
    ms = generate_missions(ScenarioConfig(), np.random.default_rng(3), 4)
    t = missions_to_tables(ms, "train")
    back = missions_from_tables(t["missions"], t["targets"], t["obstacles"], split="train")
    for m, b in zip(ms, back):
        assert np.array_equal(m.targets, b.targets)
        assert np.array_equal(m.static_obstacles, b.static_obstacles)
        assert np.array_equal(m.dynamic_obstacles, b.dynamic_obstacles)
        assert (m.mission_id, m.seed, m.n_uavs) == (b.mission_id, b.seed, b.n_uavs)


def test_read_tsplib(shared_data):
    inst = read_tsplib(shared_data / "benchmarks" / "tsplib" / "eil51.tsp", 2)
    assert inst.n_targets == 50 and np.allclose(inst.depot[:2], [37, 52])
    D = inst.distance_matrix()
    assert D[0, 1] == pytest.approx(np.hypot(49 - 37, 49 - 52))  # unrounded Euclidean


def test_read_tsplib_rejects_other_types(tmp_path):
    p = tmp_path / "x.tsp"
    p.write_text("NAME : x\nTYPE : TSP\nDIMENSION : 2\nEDGE_WEIGHT_TYPE : GEO\nNODE_COORD_SECTION\n1 0 0\n2 1 1\nEOF\n")
    with pytest.raises(ValueError, match="GEO"):
        read_tsplib(p, 1)


def test_instance_validation_and_buckets():
    with pytest.raises(ValueError, match="n_uavs"):
        MissionInstance(depot=[0, 0, 0], targets=[[1, 1, 0]], n_uavs=0)
    assert n_bucket(12) == 10 and n_bucket(47) == 50 and list(n_bucket(np.array([24, 26]))) == [20, 30]


def test_add_target_equals_a_rebuilt_instance():
    import numpy as np
    import pytest

    from pipeline.scenarios import ScenarioConfig, generate_missions

    m = generate_missions(ScenarioConfig(), np.random.default_rng(0), 1)[0]
    a = m.add_target((10.0, 20.0))
    b = m.replace(targets=np.vstack([m.targets, [[10.0, 20.0, m.altitude]]]))
    assert a.n_targets == m.n_targets + 1 and np.array_equal(a.targets, b.targets)
    assert np.array_equal(a.distance_matrix(), b.distance_matrix()) and m.n_targets == a.n_targets - 1
    with pytest.raises(ValueError, match="finite"):
        m.add_target((np.nan, 1.0))
    with pytest.raises(ValueError):
        a.targets[0, 0] = 1.0          # still read-only
