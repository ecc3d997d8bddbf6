import numpy as np
import pytest

from pipeline.expert.objective import objective_params, total
from pipeline.geometry import obstacle_matrix, segment_inside_length


def test_segment_inside_circle_lengths():
    circles = np.array([[0.0, 0.0, 10.0]])
    p = np.array([[-20.0, 0.0], [-20.0, 10.0], [-5.0, 0.0], [-20.0, 6.0], [30.0, 30.0]])
    q = np.array([[20.0, 0.0], [20.0, 10.0], [5.0, 0.0], [20.0, 6.0], [40.0, 40.0]])
    got = segment_inside_length(p, q, circles)
    assert got == pytest.approx([20.0, 0.0, 10.0, 16.0, 0.0])


def test_obstacle_matrix_is_symmetric_with_margin():
    nodes = np.array([[-50.0, 0.0], [50.0, 0.0], [0.0, 50.0]])
    O = obstacle_matrix(nodes, np.array([[0.0, 0.0, 10.0]]), margin=5.0)
    assert O[0, 1] == pytest.approx(30.0) and O[1, 0] == O[0, 1]
    assert O[0, 2] == 0.0 and np.all(np.diag(O) == 0)


def test_objective_modes_by_hand():
    Ld = np.array([100.0, 50.0, 0.0])
    Lc = np.array([110.0, 50.0, 0.0])
    cnt = np.array([3, 1, 0])
    assert total(Ld, Lc, cnt, objective_params("minsum", 0, 1, 0, None)) == pytest.approx(160.0)
    assert total(Ld, Lc, cnt, objective_params("minmax", 0, 1, 0, None)) == pytest.approx(110 + 1e-6 * 160)
    par = objective_params("paper", 0.5, 100.0, 20.0, None, service_m=10.0)
    # used routes only: 110 + 0.5*(100+30)^2/100 + 20  +  50 + 0.5*(50+10)^2/100 + 20
    assert total(Ld, Lc, cnt, par) == pytest.approx(110 + 84.5 + 20 + 50 + 18 + 20)
    # capacity penalty
    assert total(Ld, Lc, cnt, objective_params("minsum", 0, 1, 0, 2)) > 1e8
