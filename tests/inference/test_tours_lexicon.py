"""Tour kernels and world-model views against independent Python oracles."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from pipeline.inference.lexicon import Lexicon, edit_distance_matrix, jaccard_matrix
from pipeline.inference.tours import insertion_deltas, letter_order, pad, route_symbols, self_crossings, two_opt
from pipeline.symbols.route import collapse_repeats, rotation_sense


def _D(xy):
    return np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])


def _len(D, r):
    p = [0, *r, 0]
    return sum(D[a, b] for a, b in zip(p[:-1], p[1:]))


def test_two_opt_never_worse_and_leaves_no_improving_move():
    rng = np.random.default_rng(0)
    for _ in range(20):
        xy = rng.uniform(-500, 500, (12, 2))
        xy[0] = 0
        D = _D(xy)
        r = rng.permutation(np.arange(1, 12))
        out = two_opt(D, r)
        assert sorted(out) == sorted(r)
        assert _len(D, out) <= _len(D, r) + 1e-9
        p = [0, *out, 0]
        for i, j in itertools.combinations(range(1, len(p) - 1), 2):
            assert D[p[i - 1], p[j]] + D[p[i], p[j + 1]] - D[p[i - 1], p[i]] - D[p[j], p[j + 1]] > -1e-6


def test_insertion_deltas_equal_recomputed_lengths():
    rng = np.random.default_rng(1)
    xy = rng.uniform(-300, 300, (9, 2))
    xy[0] = 0
    D = _D(xy)
    r = np.array([3, 1, 5, 2, 7])
    d = insertion_deltas(D, r, 8)
    for i in range(len(r) + 1):
        assert d[i] == pytest.approx(_len(D, list(np.insert(r, i, 8))) - _len(D, r), abs=1e-9)


def test_route_symbols_equal_the_world_model_encoding():
    rng = np.random.default_rng(2)
    xy = rng.uniform(-400, 400, (15, 2))
    xy[0] = 0
    letters = rng.integers(0, 6, 15)
    orders = [rng.permutation(np.arange(1, 15))[: rng.integers(1, 14)] for _ in range(30)]
    seq, n, sense = route_symbols(letters, xy, *pad(orders), 1e-3)
    for i, o in enumerate(orders):
        assert seq[i, : n[i]].tolist() == collapse_repeats(letters[o].tolist())
        assert ("ccw", "cw", "col")[sense[i]] == rotation_sense(xy[o, 0], xy[o, 1], 1e-3)


def test_self_crossings_and_letter_order_permutation():
    xy = np.array([[0, 0], [1, 1], [-1, 2], [1, 2.5]])
    assert self_crossings(xy, np.array([1, 2, 3])) == 1          # leg 1 -> 2 crosses leg 3 -> depot
    assert self_crossings(xy, np.array([1, 3, 2])) == 0          # around: no crossing
    rng = np.random.default_rng(3)
    pts = rng.uniform(-500, 500, (20, 2))
    pts[0] = 0
    D = _D(pts)
    lt = rng.integers(0, 4, 20)
    centres = np.array([[300, 300], [-300, 300], [-300, -300], [300, -300.0]])
    tg = np.arange(1, 20)
    for mode in (0, 1, 2, 3):
        o = letter_order(D, pts, tg, lt[tg], np.array([0, 1, 3, 1]), centres, mode)
        assert sorted(o.tolist()) == tg.tolist()


def _lev(a, b):
    d = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        prev, d[0] = d[0], i
        for j, y in enumerate(b, 1):
            prev, d[j] = d[j], min(d[j] + 1, d[j - 1] + 1, prev + (x != y))
    return d[-1]


def test_jaccard_and_edit_distance_match_python():
    rng = np.random.default_rng(4)
    sets = [set(rng.choice(16, rng.integers(1, 6), replace=False).tolist()) for _ in range(12)]
    masks = np.array([sum(1 << s for s in st) for st in sets], dtype=np.uint64)
    J = jaccard_matrix(masks, masks)
    for i, a in enumerate(sets):
        for j, b in enumerate(sets):
            assert J[i, j] == pytest.approx(1 - len(a & b) / len(a | b))
    seqs = [rng.integers(0, 5, rng.integers(1, 7)).tolist() for _ in range(10)]
    senses = rng.integers(0, 3, 10)
    a, la = pad(seqs)
    E = edit_distance_matrix(a, la, senses, a, la, senses)
    for i in range(10):
        for j in range(10):
            want = (_lev(seqs[i], seqs[j]) + (senses[i] != senses[j])) / (max(len(seqs[i]), len(seqs[j])) + 1)
            assert E[i, j] == pytest.approx(want)


def test_bit_parallel_edit_distance_equals_the_dp_at_every_length():
    """Myers' bit-parallel Levenshtein (patterns up to 64 letters) and the DP fallback (longer ones) against the
    Python DP: word lengths 0..70 over alphabets of 2..64 letters, and kitten → sitting = 3."""
    rng = np.random.default_rng(11)
    seqs = [[10, 8, 19, 19, 4, 13], [18, 8, 19, 19, 8, 13, 6], []]
    for n in (1, 2, 63, 64, 65, 70):
        seqs.append(rng.integers(0, 64, n).tolist())
    for _ in range(120):
        seqs.append(rng.integers(0, int(rng.integers(2, 65)), int(rng.integers(0, 71))).tolist())
    a, la = pad(seqs)
    sense = np.zeros(len(seqs), np.int64)
    E = edit_distance_matrix(a, la, sense, a, la, sense)
    assert E[0, 1] * (max(6, 7) + 1) == pytest.approx(3)
    for i, x in enumerate(seqs):
        for j, y in enumerate(seqs):
            assert E[i, j] * (max(len(x), len(y)) + 1) == pytest.approx(_lev(x, y)), (len(x), len(y))


def test_parent_support_is_the_renormalised_world_model_row(small_wm):
    lex = Lexicon(small_wm)
    C = small_wm.counts("mission", "route")
    parent = int(np.argmax(np.diff(C.indptr)))            # the mission word with the most route children
    sup = lex.support("mission", "route", parent)
    p = np.exp(sup.log_p)
    assert p.sum() == pytest.approx(1.0, abs=1e-12) and len(sup.ids) == C.indptr[parent + 1] - C.indptr[parent]
    row = small_wm.p_ref("route", parent=small_wm.word("mission", parent))
    np.testing.assert_allclose(p[1:] / p[0], row[sup.ids] / row[0], rtol=1e-12)   # same ratios as the model
    # a mission word never demonstrated backs off to the most similar known one
    unseen = int(sum(1 << i for i in range(lex.n_letters)))        # every letter: never one UAV's word
    assert lex.mission_id(unseen) == 0
    near = lex.nearest_mission(unseen, exclude_empty=C)
    assert near > 0 and np.diff(C.indptr)[near] > 0


def test_scene_extended_by_one_target_equals_a_rebuilt_scene(small_world, small_wm):
    from pipeline.inference.scene import Scene

    grid = small_wm.config.grid()
    for m in small_world[1][:10]:
        if not len(m.static_obstacles):
            continue
        inst2 = m.replace(targets=np.vstack([m.targets, [[m.static_obstacles[0, 0] + 1, 40.0, m.altitude]]]))
        a, b = Scene.build(m, grid).with_target(inst2, grid), Scene.build(inst2, grid)
        for k in ("D", "xy", "letters", "theta"):
            np.testing.assert_allclose(getattr(a, k), getattr(b, k), rtol=0, atol=1e-9, err_msg=k)
        np.testing.assert_array_equal(a.O, b.O)          # the same chord kernel, bit for bit
        np.testing.assert_array_equal(a.letters, b.letters)
        np.testing.assert_array_equal(a.circles, b.circles)


def test_scene_extension_letter_and_angle_equal_the_grids_bit_for_bit(small_world, small_wm):
    """The kernel's letter and angle of a new target are PolarGrid.letters / np.arctan2 of the point, bit for bit,
    at points on the axes, on ring edges, on sector boundaries and at random."""
    from pipeline.inference.scene import Scene

    grid = small_wm.config.grid()
    m = small_world[1][0]
    scene = Scene.build(m, grid)
    rng = np.random.default_rng(7)
    edges = np.r_[grid.ring_edges[1:], grid.r_max]
    bounds = np.arange(grid.k_theta) * 2 * np.pi / grid.k_theta
    rel = np.vstack([rng.uniform(-700, 700, (300, 2)),
                     np.column_stack([edges * np.cos(0.3), edges * np.sin(0.3)]),
                     np.column_stack([100 * np.cos(bounds), 100 * np.sin(bounds)]),
                     [[0.0, 0.0], [-5.0, 0.0], [-5.0, -0.0], [0.0, -5.0], [5.0, -1e-300], [0.0, 5.0]]])
    from pipeline.errors import UnreachableTargetError

    tested = 0
    for dx, dy in rel:
        p = m.depot[:2] + (dx, dy)
        try:
            inst2 = m.add_target((p[0], p[1]))
        except UnreachableTargetError:       # inside an inflated static obstacle: refused, no letter to check
            continue
        tested += 1
        s2 = scene.with_target(inst2, grid)
        xy = p - m.depot[:2]
        assert s2.letters[-1] == grid.letters(xy[None, 0], xy[None, 1])[0], (dx, dy)
        assert s2.theta[-1] == np.arctan2(xy[1], xy[0]), (dx, dy)
        assert s2.xy[-1].tolist() == xy.tolist()
    assert tested >= 0.8 * len(rel)                  # the refusals are the few points inside an obstacle
