"""Local path prediction: exact on a circle flown with the prototype's speed and turn rate; DTW by hand."""
from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from pipeline.evaluation.path_prediction import dtw_distance, path_scores, predict_path


def _circle(v=1.5, om=0.2, climb=0.1, rate=10.0, duration=20.0):
    t = np.arange(0, duration, 1 / rate)
    psi = 0.3 + om * t
    x = v / om * (np.sin(psi) - np.sin(0.3))
    y = -v / om * (np.cos(psi) - np.cos(0.3))
    return pl.DataFrame({"t": t, "x": x, "y": y, "z": 2.0 + climb * t, "vx": v * np.cos(psi), "vy": v * np.sin(psi),
                         "vz": np.full(len(t), climb), "valid": np.ones(len(t), bool)})


def _windows(n, letter):
    return pl.DataFrame({"window": np.arange(n, dtype=np.int32), "t0": 2.0 * np.arange(n),
                         "t1": 2.0 * np.arange(n) + 1.9, "forecast": np.asarray(letter, np.int32)})


def test_the_right_primitive_predicts_the_circle_exactly_and_beats_constant_velocity():
    samples = _circle()
    protos = np.array([[1.5, 0.1, 0.2], [1.5, 0.1, -0.2]])     # letter 0 = the flown turn, 1 = the mirror turn
    path = predict_path(samples, _windows(10, [-1] + [0] * 9), protos, "forecast")
    assert path.height == 9 * 20 and path["window"].min() == 1   # window 0 has no prediction
    good = path_scores(path)
    assert good["rmse"] < 1e-9 and good["dtw"] < 1e-9
    assert good["rmse_cv"] > 0.05                                # holding the start velocity drifts off the arc
    wrong = path_scores(predict_path(samples, _windows(10, [-1] + [1] * 9), protos, "forecast"))
    assert wrong["rmse"] > good["rmse_cv"] and wrong["rmse_cv"] == pytest.approx(good["rmse_cv"])


def test_straight_line_limit_of_the_arc():
    samples = _circle(om=1e-9)
    path = predict_path(samples, _windows(10, [0] * 10), np.array([[1.5, 0.1, 0.0]]), "forecast")
    assert path_scores(path)["rmse"] < 1e-6


def test_dtw_by_hand():
    assert dtw_distance(np.array([[0.0], [1.0], [2.0]]), np.array([[0.0], [1.0], [1.0], [2.0]])) == 0.0
    assert dtw_distance(np.array([[0.0], [2.0]]), np.array([[1.0]])) == pytest.approx(2.0 / 2)
    assert dtw_distance(np.array([[0.0, 0.0]]), np.array([[3.0, 4.0]])) == pytest.approx(5.0)
    assert np.isnan(dtw_distance(np.zeros((0, 2)), np.zeros((3, 2))))


def _dtw_brute(a, b, allowed):
    n, m = len(a), len(b)
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            if allowed(i - 1, j - 1):
                D[i, j] = np.linalg.norm(a[i - 1] - b[j - 1]) + min(D[i - 1, j - 1], D[i - 1, j], D[i, j - 1])
    return D[n, m] / max(n, m)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dtw_in_a_time_band_equals_the_full_matrix_restricted_to_the_band(seed):
    rng = np.random.default_rng(seed)
    n = 40
    t = np.cumsum(rng.uniform(0.05, 0.3, n))            # uneven sampling
    a, b = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    for band in (0.0, 0.4, 1.5):
        want = _dtw_brute(a, b, lambda i, j, band=band: abs(t[i] - t[j]) <= band)
        assert dtw_distance(a, b, t, band) == pytest.approx(want, rel=1e-12)
    assert dtw_distance(a, b, t, 1e9) == pytest.approx(dtw_distance(a, b), rel=1e-12)
    assert dtw_distance(a, b, t, 0.0) == pytest.approx(np.linalg.norm(a - b, axis=1).sum() / n)   # the diagonal
    assert dtw_distance(a, b, t, 0.4) >= dtw_distance(a, b) - 1e-12          # a band can only forbid alignments


def test_a_band_needs_shared_timestamps():
    with pytest.raises(ValueError, match="same 3 timestamps"):
        dtw_distance(np.zeros((3, 2)), np.zeros((4, 2)), np.arange(3.0), 1.0)
