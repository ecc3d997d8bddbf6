"""The new-target path's fused kernels against the numpy compositions they replace, bit for bit: numpy's row sums,
the route level's incremental insertion costs, and the mission level's one-pass scoring of every candidate fleet."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.inference.config import PlannerConfig
from pipeline.inference.lexicon import Lexicon
from pipeline.inference.mission import MissionScorer, fleet_insertions
from pipeline.inference.scene import Scene
from pipeline.inference.tours import insertion_costs, insertions, pad, route_costs
from pipeline.reduce import np_sum


def test_np_sum_is_numpys_sum_bit_for_bit():
    rng = np.random.default_rng(3)
    for n in [*range(0, 300), 511, 1000, 1029, 4096, 10_001]:
        a = rng.standard_normal(n) * 10.0 ** rng.uniform(-6, 6, n)
        assert np_sum(a) == a.sum(), n
        rows = rng.standard_normal((3, n % 40 + 1)) * 1e3
        assert [np_sum(r) for r in rows] == rows.sum(axis=1).tolist()      # a C-contiguous row sum, as the planner's


def _points(rng, n, kind):
    if kind == "grid":          # collinear legs, shared coordinates: the orientation tests' degenerate cases
        return rng.integers(-3, 4, (n, 2)).astype(float) * 50.0
    return rng.uniform(-400, 400, (n, 2))


@pytest.mark.parametrize("kind", ["random", "grid"])
def test_insertion_costs_equal_route_costs_of_every_insertion(kind):
    rng = np.random.default_rng(11 if kind == "random" else 12)
    for trial in range(300):
        n_nodes = int(rng.integers(3, 40))
        xy = _points(rng, n_nodes, kind)
        xy[0] = 0.0
        C = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)) * rng.uniform(1.0, 1.3)
        perm = rng.permutation(np.arange(1, n_nodes))
        node = int(perm[-1])
        cuts = np.sort(rng.integers(0, n_nodes - 1, int(rng.integers(1, 5))))
        fleet = [np.asarray(r, dtype=np.int64) for r in np.split(perm[:-1], cuts)]
        R, lens = pad(fleet)
        u = int(rng.integers(len(fleet)))
        route = fleet[u]
        lo = int(rng.integers(0, len(route) + 1))
        w = tuple(rng.uniform(0.2, 2.0, 3))
        orders = insertions(route, node, lo)
        keep = np.arange(len(fleet)) != u
        want = route_costs(C, xy, orders, np.full(len(orders), orders.shape[1]), R[keep], lens[keep], *w)
        got = insertion_costs(C, xy, route, node, lo, R, lens, u, *w)
        assert got.tolist() == want.tolist(), (kind, trial)


def _numpy_mission_level(ms: MissionScorer, scene: Scene, R, lens, visited, masks, bit):
    """The mission level of a new target as numpy compositions (the code the fused kernel replaced)."""
    cfg = ms.cfg
    cand, insert_at, fly, la, ia, ca, ma = fleet_insertions(scene.D, scene.O, R, lens, visited, scene.n,
                                                            float(cfg.w_safe), masks, bit)
    n_cand, n_fleet = fly.shape
    cost_g = np.where(fly, ms.group_cost(la, ia, ca), 0.0)
    qs = fly.sum(axis=1)
    d_g, s_g = np.zeros((n_cand, n_fleet)), np.zeros((n_cand, n_fleet))
    for qv in sorted(set(qs.tolist())):
        sel = fly & (qs == qv)[:, None]
        b, _, _ = ms.beliefs(ms.context(int(qv)), ma[sel], cost_g[sel])
        d_g[sel], s_g[sel] = b.delta, b.surprise
    cost_m = cost_g.sum(axis=1) + cfg.w_launch * qs
    bq = ms.swarm_belief(qs, cost_m)
    row = np.zeros(n_fleet, dtype=np.int64)
    row[cand] = np.arange(n_cand)
    unused = np.flatnonzero(lens == 0)
    if len(unused):
        row[unused] = n_cand - 1
        insert_at[unused] = 0
    return (qs[row], (bq.delta + d_g.sum(axis=1) / qs)[row], (bq.surprise + s_g.sum(axis=1) / qs)[row],
            cost_m[row], insert_at)


def test_fused_mission_level_equals_the_numpy_composition(small_world, small_wm):
    """Fleets of 1..12 UAVs (row sums of 9+ entries take numpy's pairwise path), with and without unused UAVs,
    with visited prefixes."""
    lex = Lexicon(small_wm)
    rng = np.random.default_rng(5)
    checked = 0
    for m in small_world[1][:12]:
        scene = Scene.build(m, lex.grid)
        inst2 = m.add_target((rng.uniform(-300, 300), rng.uniform(-300, 300)))
        s2 = scene.with_target(inst2, lex.grid)
        for n_fleet in (1, 3, 9, 12):
            perm = rng.permutation(np.arange(1, m.n_targets + 1))
            cuts = np.sort(rng.integers(0, len(perm) + 1, n_fleet - 1))
            fleet = [np.asarray(r, dtype=np.int64) for r in np.split(perm, cuts)]
            R, lens = pad(fleet)
            visited = np.array([int(rng.integers(0, len(r) + 1)) for r in fleet], dtype=np.int64)
            masks = np.array([lex.mask_of_letters(s2.letters[r]) if len(r) else 0 for r in fleet], dtype=np.uint64)
            bit = np.uint64(1) << np.uint64(s2.letters[s2.n])
            for mission_cfg in (PlannerConfig().mission, PlannerConfig().mission.__class__(kappa_plan=0.0)):
                ms = MissionScorer(lex, s2, mission_cfg)
                want = _numpy_mission_level(ms, s2, R, lens, visited, masks, bit)
                got = ms.insertions(R, lens, visited, masks, bit)
                for g, w, name in zip(got, want, ("q", "delta", "surprise", "cost", "insert_at")):
                    assert g.tolist() == w.tolist(), (name, n_fleet)
                checked += 1
    assert checked == 96
