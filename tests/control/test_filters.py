"""Filters against independent oracles: a closed-form Kalman filter, filterpy's own resampling, and the
paper's claim that the particle filter beats the EKF under heavy-tailed measurement noise."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.control.filters import FilterConfig, LagModel, make_filter, measurement_noise, systematic_resample


def _kalman_oracle(x0, P0, us, zs, dt, tau, q, R):
    """Textbook KF written from the continuous model (matrix exponential, van Loan-free closed form)."""
    a = math.exp(-dt / tau)
    F = np.zeros((6, 6))
    F[:3, :3] = np.eye(3)
    F[:3, 3:] = tau * (1 - a) * np.eye(3)
    F[3:, 3:] = a * np.eye(3)
    B = np.zeros((6, 3))
    B[:3] = (dt - tau * (1 - a)) * np.eye(3)
    B[3:] = (1 - a) * np.eye(3)
    Q = np.zeros((6, 6))
    Q[:3, :3] = q * dt ** 3 / 3 * np.eye(3)
    Q[:3, 3:] = Q[3:, :3] = q * dt ** 2 / 2 * np.eye(3)
    Q[3:, 3:] = q * dt * np.eye(3)
    H = np.hstack([np.eye(3), np.zeros((3, 3))])
    x, P = x0.copy(), P0.copy()
    out = []
    for u, z in zip(us, zs):
        x = F @ x + B @ u
        P = F @ P @ F.T + Q
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        x = x + K @ (z - H @ x)
        P = (np.eye(6) - K @ H) @ P
        out.append((x.copy(), P.copy()))
    return out


def _truth(rng, n, dt, cfg, noise_cfg):
    model = LagModel(cfg.tau_v, cfg.q_acc)
    F, B, Q = model.matrices(dt)
    Lq = np.linalg.cholesky(Q + 1e-12 * np.eye(6))
    x = np.zeros(6)
    xs, us, zs = [], [], []
    for k in range(n):
        u = np.array([10 * math.cos(0.02 * k), 10 * math.sin(0.02 * k), 0.0])
        x = F @ x + B @ u + Lq @ rng.standard_normal(6)
        z = x[:3] + measurement_noise(noise_cfg, rng)
        xs.append(x.copy()), us.append(u), zs.append(z)
    return np.array(xs), np.array(us), np.array(zs)


def test_ekf_on_the_linear_model_equals_the_closed_form_kalman_filter():
    cfg = FilterConfig(q_acc=0.3, meas_sigma=1.5, tau_v=0.7)
    rng = np.random.default_rng(3)
    _, us, zs = _truth(rng, 80, 0.25, cfg, cfg)
    ekf = make_filter("ekf", cfg, np.zeros(6))
    P0 = ekf.P.copy()
    oracle = _kalman_oracle(np.zeros(6), P0, us, zs, 0.25, cfg.tau_v, cfg.q_acc, np.eye(3) * cfg.meas_sigma ** 2)
    for (u, z), (xo, Po) in zip(zip(us, zs), oracle):
        ekf.predict(u, 0.25)
        ekf.update(z)
        np.testing.assert_allclose(ekf.x, xo, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ekf.P, Po, rtol=0, atol=1e-9)


def test_predict_mean_is_one_predict_step():
    cfg = FilterConfig()
    f = make_filter("ekf", cfg, np.array([1.0, 2, 3, 4, 5, 6]))
    U = np.array([[1.0, 0, 0], [0, 3, 0]])
    m = f.predict_mean(U, 0.5)
    f.predict(U[1], 0.5)
    np.testing.assert_allclose(m[1], f.x, atol=1e-12)


def test_systematic_resample_matches_filterpy(monkeypatch):
    from filterpy.monte_carlo import resampling

    rng = np.random.default_rng(0)
    for _trial in range(20):
        w = rng.random(50) ** 4
        w /= w.sum()
        u = float(rng.random())
        monkeypatch.setattr(resampling, "random", lambda u=u: u)
        np.testing.assert_array_equal(systematic_resample(w, u), resampling.systematic_resample(w))


def _rmse(kind, cfg, seeds, n=240, dt=0.25, noise_cfg=None):
    errs = []
    for s in seeds:
        rng = np.random.default_rng(s)
        xs, us, zs = _truth(rng, n, dt, cfg, noise_cfg or cfg)
        f = make_filter(kind, cfg, np.zeros(6), rng=np.random.default_rng(1000 + s))
        est = []
        for u, z in zip(us, zs):
            f.predict(u, dt)
            f.update(z)
            est.append(f.x[:3].copy())
        errs.append(((np.array(est) - xs[:, :3]) ** 2).sum(axis=1))
    return float(np.sqrt(np.mean(np.concatenate(errs)[20:])))


def test_pf_within_ten_percent_of_ekf_on_linear_gaussian():
    cfg = FilterConfig(n_particles=500, meas_sigma=2.0, q_acc=0.5)
    e = _rmse("ekf", cfg, range(4))
    p = _rmse("pf", cfg, range(4))
    print(f"linear-Gaussian position RMSE: EKF {e:.3f} m, PF(500) {p:.3f} m, ratio {p / e:.3f}")
    assert abs(p / e - 1) <= 0.10


def test_pf_beats_ekf_under_heavy_tailed_noise():
    cfg = FilterConfig(n_particles=500, meas_sigma=1.0, noise="student_t", nu=2.5, q_acc=0.5)
    e = _rmse("ekf", cfg, range(4))
    p = _rmse("pf", cfg, range(4))
    print(f"Student-t (nu=2.5) position RMSE: EKF {e:.3f} m, PF(500) {p:.3f} m, ratio {p / e:.3f}")
    assert p < e


def test_make_filter_rejects_unknown_kind_and_pf_without_rng():
    cfg = FilterConfig()
    with pytest.raises(ValueError, match="kind"):
        make_filter("ukf", cfg, np.zeros(6))
    with pytest.raises(ValueError, match="rng"):
        make_filter("pf", cfg, np.zeros(6))


def test_make_filter_defaults_to_rest_at_the_origin():
    cfg = FilterConfig()
    for kind in ("ekf", "pf"):
        f = make_filter(kind, cfg, rng=np.random.default_rng(0))
        assert f.x.shape == (6,) and f.P.shape == (6, 6)
        f.predict(np.array([1.0, 0.0, 0.0]), 0.5)
        f.update(np.array([0.2, 0.0, 0.0]))
        assert np.all(np.isfinite(f.x)) and f.x[0] > 0


def test_acceleration_limited_step_clips_the_velocity_change_and_its_jacobian_is_exact():
    dt, amax = 0.25, 4.0
    free, lim = LagModel(0.8, 0.5), LagModel(0.8, 0.5, a_max=amax)
    x = np.array([10.0, -5.0, 200.0, 12.0, 0.0, 0.0])
    u = np.array([-12.0, 3.0, 0.0])                       # a reversal: far beyond a_max · dt
    F, B, _ = free.matrices(dt)
    np.testing.assert_allclose(free.step(x, u, dt)[0], F @ x + B @ u)
    xn, J = lim.step(x, u, dt)
    assert np.linalg.norm(xn[3:] - x[3:]) == pytest.approx(amax * dt)           # |Δv| = a_max dt exactly
    assert np.linalg.norm((F @ x + B @ u)[3:] - x[3:]) > 3 * amax * dt
    # the clipped step is the lag model under the effective command: position follows through B
    u_eff = (xn[3:] - F[3, 3] * x[3:]) / (1 - F[3, 3])
    np.testing.assert_allclose(xn, F @ x + B @ u_eff, atol=1e-12)
    # Jacobian against central differences
    Jn = np.zeros((6, 6))
    for k in range(6):
        e = np.zeros(6)
        e[k] = 1e-5
        Jn[:, k] = (lim.step(x + e, u, dt)[0] - lim.step(x - e, u, dt)[0]) / 2e-5
    np.testing.assert_allclose(J, Jn, atol=1e-7)
    # a gentle command is not clipped: the linear model
    np.testing.assert_allclose(lim.step(x, x[3:] + 0.1, dt)[0], free.step(x, x[3:] + 0.1, dt)[0])


def test_particles_follow_the_same_limited_step():
    cfg = FilterConfig(n_particles=64, q_acc=0.0)
    model = LagModel(cfg.tau_v, 0.0, a_max=3.0)
    pf = make_filter("pf", cfg, np.array([0, 0, 200, 10.0, 0, 0]), rng=np.random.default_rng(2), model=model)
    before = pf.particles.copy()
    pf.predict(np.array([-10.0, 5.0, 0.0]), 0.5)      # q = 0: the step alone (ε multiplies a zero Cholesky)
    want = np.stack([model.step(p, np.array([-10.0, 5.0, 0.0]), 0.5)[0] for p in before])
    np.testing.assert_allclose(pf.particles, want, atol=1e-5)


def _saturated_rmse(kind, limit_known, seeds=range(3), n=240, dt=0.25, amax=3.0):
    cfg = FilterConfig(n_particles=500, meas_sigma=2.0, q_acc=0.5)
    truth_model = LagModel(cfg.tau_v, cfg.q_acc, a_max=amax)
    _, _, Q = truth_model.matrices(dt)
    Lq = np.linalg.cholesky(Q + 1e-12 * np.eye(6))
    errs = []
    for s in seeds:
        rng = np.random.default_rng(s)
        model = LagModel(cfg.tau_v, cfg.q_acc, a_max=amax if limit_known else None)
        f = make_filter(kind, cfg, np.zeros(6), rng=np.random.default_rng(100 + s), model=model)
        x = np.zeros(6)
        for k in range(n):
            u = np.array([12.0, 0, 0]) * (1 if (k // 20) % 2 == 0 else -1)       # bang-bang: always saturated
            x = truth_model.step(x, u, dt)[0] + Lq @ rng.standard_normal(6)
            f.predict(u, dt)
            f.update(x[:3] + measurement_noise(cfg, rng))
            if k >= 20:
                errs.append(float(((f.x[:3] - x[:3]) ** 2).sum()))
    return float(np.sqrt(np.mean(errs)))


@pytest.mark.parametrize("kind", ["ekf", "pf"])
def test_knowing_the_acceleration_limit_fixes_saturated_manoeuvres(kind):
    known, unknown = _saturated_rmse(kind, True), _saturated_rmse(kind, False)
    print(f"{kind} under saturated commands: RMSE {known:.2f} m with the limit in the model, {unknown:.2f} m without")
    assert known < 0.6 * unknown
