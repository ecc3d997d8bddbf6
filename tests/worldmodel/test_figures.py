"""World-model figures: aggregation keeps rows stochastic; the four PNGs are written deterministically."""
from __future__ import annotations

import numpy as np

from pipeline.reports.figures import WORLDMODEL_FIGURES, aggregate_matrix, worldmodel_figures
from pipeline.worldmodel import Demonstrations, WorldModel
from tests.worldmodel.test_worldmodel import CFG, _tables


def test_aggregate_matrix_orders_by_frequency_and_keeps_rows_stochastic():
    from scipy import sparse

    C = np.array([[0, 0, 0, 0, 0, 0, 0],     # ∅ row, never observed
                  [0, 1, 3, 0, 1, 0, 0],     # r1: 5
                  [0, 0, 1, 0, 0, 0, 0],     # r2: 1
                  [0, 1, 2, 1, 4, 0, 1],     # r3: 9
                  [0, 0, 1, 0, 2, 0, 0],     # r4: 3
                  [0, 0, 1, 0, 0, 0, 1]])    # r5: 2      column totals: c2 8, c4 7, c6 2, c1 2, c3 1
    alpha, K = 0.5, 7
    T = (C + alpha) / (C.sum(1, keepdims=True) + alpha * K)
    words_r = ["∅", "r1", "r2", "r3", "r4", "r5"]
    words_c = ["∅", "c1", "c2", "c3", "c4", "c5", "c6"]
    for counts in (C, sparse.csr_array(C)):
        M, rl, cl = aggregate_matrix(counts, alpha, words_r, words_c, top_k=2)
        assert rl == ["r3", "r1", "other (3)"]
        assert cl == ["c2", "c4", "other (4)", "∅"]
        np.testing.assert_allclose(M.sum(1), 1.0)
        np.testing.assert_allclose(M[0], [T[3, 2], T[3, 4], T[3, [1, 3, 5, 6]].sum(), T[3, 0]])
        w = np.array([3, 2, 1.0])                      # rows r4, r5, r2 merged, weighted by their counts
        other = (w[:, None] * T[[4, 5, 2]]).sum(0) / w.sum()
        np.testing.assert_allclose(M[2], [other[2], other[4], other[[1, 3, 5, 6]].sum(), other[0]])


def test_numeric_order_for_ordinal_axes():
    C = np.array([[0, 0, 0], [1, 0, 0], [3, 1, 1], [0, 2, 0]])
    M, rl, cl = aggregate_matrix(C, 1.0, ["∅", "N30", "N10", "N20"], ["∅", "3", "1"], top_k=10, numeric=True)
    assert rl == ["N10", "N20", "N30"] and cl == ["1", "3", "∅"]
    np.testing.assert_allclose(M.sum(1), 1.0)


def test_worldmodel_figures_written_and_deterministic(tmp_path):
    missions, targets, plans, seg = _tables()
    wm = WorldModel.fit(Demonstrations(missions, targets, plans), seg, CFG)
    a = worldmodel_figures(wm, tmp_path / "a", top_k=3)
    b = worldmodel_figures(wm, tmp_path / "b", top_k=3)
    assert [p.name for p in a] == [v[0] for v in WORLDMODEL_FIGURES.values()]
    for pa, pb in zip(a, b):
        data = pa.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
        assert data == pb.read_bytes()
