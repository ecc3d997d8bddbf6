"""State estimation of one UAV (DESIGN §5.4): an EKF on filterpy and a particle filter.

Model (Eqs. continuous_state, discrete_state): state x = [p_x, p_y, p_z, v_x, v_y, v_z] in ENU metres;
the velocity tracks the commanded velocity u with a first-order lag τ, the position integrates it:

    ṗ = v,   v̇ = (u − v) / τ + w,   w ~ white acceleration noise of intensity q

Exact discretisation over a step dt with a = exp(−dt/τ) and b = τ (1 − a):

    x' = F x + B u,   F = [[I, b I], [0, a I]],   B = [[(dt − b) I], [(1 − a) I]]
    Q  = q [[dt³/3 I, dt²/2 I], [dt²/2 I, dt I]]       (white-noise-acceleration process covariance)

Acceleration limit (``a_max``, the vehicle's, known to the model when given): the step's velocity change
is clipped to a_max · dt, exactly as the simulated UAV's; the clipped step equals the lag model driven by the
*effective* command u_eff = (v' − a v) / (1 − a), so the position follows through the same B. The EKF
propagates the mean through this nonlinear f and the covariance through its Jacobian; each particle is
propagated through f. Without the limit in the model, the filters mispredict every saturated manoeuvre
(an RF controller's turn at a waypoint): position RMSE 3.2 m against 1.0 m with it, raw 3.4 m.

Measurements (Eq. measurement_model): z = H x + n with H selecting the position (and, when
``measure_velocity``, the velocity); n is Gaussian (σ) or heavy-tailed Student-t (ν dof, scale σ, per axis).
The EKF linearises h (here h is linear, so it is the Kalman filter; filterpy's Joseph-form update) and
uses the noise's true variance; the particle filter (Eq. pf_representation) weights particles with the
exact Gaussian or Student-t density and resamples systematically when the effective sample size falls
below ``resample_threshold`` · N_p.

Both filters expose ``predict(u, dt)``, ``update(z)``, ``x`` (6,), ``P`` (6, 6) and ``predict_mean(U, dt)``
(the one-step-ahead mean for a batch of candidate commands, used by the motion level).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from numba import njit
from scipy.special import gammaln

from pipeline.config import check, param

__all__ = ["FilterConfig", "LagModel", "EKF", "ParticleFilter", "make_filter", "systematic_resample",
           "measurement_noise"]


@dataclass(frozen=True)
class FilterConfig:
    kind: Literal["ekf", "pf"] = param("ekf", doc="state estimator of the motion level")
    tau_v: float = param(0.8, gt=0, doc="velocity lag τ of the motion model [s]")
    q_acc: float = param(0.5, ge=0, doc="white-acceleration process noise intensity q [m²/s³]")
    meas_sigma: float = param(2.0, gt=0, doc="position measurement noise scale σ [m]")
    vel_sigma: float = param(0.5, gt=0, doc="velocity measurement noise scale [m/s] (measure_velocity only)")
    measure_velocity: bool = param(False, doc="the sensor also measures velocity")
    noise: Literal["gaussian", "student_t"] = param(
        "gaussian", doc="measurement noise model (the simulator's sensors and the filters)")
    nu: float = param(3.0, gt=2, doc="Student-t degrees of freedom (heavy tails; > 2 for a finite variance)")
    n_particles: int = param(500, ge=10, doc="particle filter: number of particles N_p")
    resample_threshold: float = param(0.5, gt=0, le=1, doc="PF: resample when N_eff < threshold · N_p")
    init_pos_sigma: float = param(2.0, gt=0, doc="initial position uncertainty [m]")
    init_vel_sigma: float = param(0.5, gt=0, doc="initial velocity uncertainty [m/s]")

    def __post_init__(self):
        check(self)

    @property
    def dim_z(self) -> int:
        return 6 if self.measure_velocity else 3

    def noise_scale(self) -> np.ndarray:
        """Per-axis scale of the measurement noise."""
        s = [self.meas_sigma] * 3 + ([self.vel_sigma] * 3 if self.measure_velocity else [])
        return np.asarray(s, dtype=np.float64)

    def noise_variance(self) -> np.ndarray:
        """Per-axis variance (σ² for Gaussian, σ² ν/(ν − 2) for Student-t)."""
        v = self.noise_scale() ** 2
        return v * (self.nu / (self.nu - 2.0)) if self.noise == "student_t" else v


class LagModel:
    """F, B, Q of the first-order-lag model for a step dt (cached per dt), with an optional acceleration
    limit ``a_max`` [m/s²] (None: unbounded, the linear model)."""

    def __init__(self, tau: float, q: float, a_max: float | None = None):
        self.tau, self.q = float(tau), float(q)
        self.a_max = None if a_max is None else float(a_max)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        dt = float(dt)
        hit = self._cache.get(dt)
        if hit is not None:
            return hit
        a = math.exp(-dt / self.tau)
        b = self.tau * (1.0 - a)
        I3 = np.eye(3)
        F = np.block([[I3, b * I3], [np.zeros((3, 3)), a * I3]])
        B = np.vstack([(dt - b) * I3, (1.0 - a) * I3])
        Q = self.q * np.block([[dt ** 3 / 3 * I3, dt ** 2 / 2 * I3], [dt ** 2 / 2 * I3, dt * I3]])
        out = (F, B, Q)
        if len(self._cache) < 16:
            self._cache[dt] = out
        return out

    def step(self, x: np.ndarray, u: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Mean of the next state and the Jacobian ∂x'/∂x of one step from ``x`` (6,) under command ``u``
        (3,): F x + B u and F without a limit; with it, the velocity change clipped to a_max · dt."""
        F, B, _ = self.matrices(dt)
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        lin = F @ x + B @ u
        if self.a_max is None:
            return lin, F
        v = x[3:]
        dv = lin[3:] - v
        n = float(np.sqrt(dv @ dv))
        lim = self.a_max * dt
        if n <= lim:
            return lin, F
        a, c = F[3, 3], B[0, 0] / B[3, 0]          # c = (dt − b) / (1 − a)
        nh = dv / n
        # v' = v + lim · dv/|dv|;  ∂v'/∂v = I − (1 − a) (lim/|dv|) (I − n̂ n̂ᵀ)
        Jvv = np.eye(3) - (1.0 - a) * (lim / n) * (np.eye(3) - np.outer(nh, nh))
        v_new = v + lim * nh
        u_eff = (v_new - a * v) / (1.0 - a)
        out = F @ x + B @ u_eff
        J = F.copy()
        J[3:, 3:] = Jvv
        J[:3, 3:] = F[0, 3] * np.eye(3) + c * (Jvv - a * np.eye(3))     # ∂p'/∂v = b I + c (∂v'/∂v − a I)
        return out, J


def _H(config: FilterConfig) -> np.ndarray:
    return np.eye(6)[: config.dim_z]


def measurement_noise(config: FilterConfig, rng: np.random.Generator, size: int | tuple = ()) -> np.ndarray:
    """Draw measurement noise of the configured kind (used by the simulator's sensors)."""
    shape = (size,) if isinstance(size, int) else tuple(size)
    scale = config.noise_scale()
    if config.noise == "student_t":
        return rng.standard_t(config.nu, size=shape + (config.dim_z,)) * scale
    return rng.standard_normal(shape + (config.dim_z,)) * scale


class _LagFilter:
    """What both filters share: one-step-ahead predictions from the current estimate (x, P, model)."""

    model: LagModel

    def predict_mean(self, U: np.ndarray, dt: float) -> np.ndarray:
        """Mean of x after one step under each command row of ``U`` (k, 3) -> (k, 6) (through the model's
        acceleration limit, when it has one)."""
        x = self.x
        return np.stack([self.model.step(x, u, dt)[0] for u in np.atleast_2d(np.asarray(U, dtype=np.float64))])


class _ModelEKF(ExtendedKalmanFilter):
    """filterpy's EKF whose state prediction is the model's nonlinear step (``predict_x`` is filterpy's hook
    for that); ``F`` is set to the step's Jacobian for the covariance."""

    x_next: np.ndarray

    def predict_x(self, u=0):
        self.x = self.x_next


class EKF(_LagFilter):
    """filterpy ``ExtendedKalmanFilter`` on the lag model: the mean through the (acceleration-limited) step,
    the covariance through its Jacobian; h is linear (without a limit: the exact Kalman filter)."""

    def __init__(self, config: FilterConfig, x0: np.ndarray, P0: np.ndarray | None = None,
                 model: LagModel | None = None):
        self.config = config
        self.model = LagModel(config.tau_v, config.q_acc) if model is None else model
        f = _ModelEKF(dim_x=6, dim_z=config.dim_z, dim_u=3)
        f.x = np.asarray(x0, dtype=np.float64).reshape(6, 1).copy()
        f.P = _initial_P(config) if P0 is None else np.asarray(P0, dtype=np.float64).copy()
        f.R = np.diag(config.noise_variance())
        self._H = _H(config)
        self._f = f

    @property
    def x(self) -> np.ndarray:
        return self._f.x[:, 0]

    @property
    def P(self) -> np.ndarray:
        return self._f.P

    def predict(self, u: np.ndarray, dt: float) -> None:
        _, B, Q = self.model.matrices(dt)
        f = self._f
        x_next, J = self.model.step(self.x, u, dt)
        f.x_next = x_next.reshape(6, 1)
        f.F, f.B, f.Q = J, B, Q
        f.predict(u=np.asarray(u, dtype=np.float64).reshape(3, 1))

    def update(self, z: np.ndarray) -> None:
        H = self._H
        self._f.update(np.asarray(z, dtype=np.float64).reshape(-1, 1), lambda x: H, lambda x: H @ x)



def _initial_P(config: FilterConfig) -> np.ndarray:
    return np.diag([config.init_pos_sigma ** 2] * 3 + [config.init_vel_sigma ** 2] * 3)


def systematic_resample(weights: np.ndarray, u: float) -> np.ndarray:
    """Systematic resampling with offset ``u`` ∈ [0, 1): index of the particle holding position (u + i)/N.

    The algorithm of filterpy's ``monte_carlo.systematic_resample`` (a test checks the two agree), but
    vectorised and with the offset drawn from the caller's Generator: filterpy's function draws it from
    numpy's global legacy RNG (not reproducible from a seeded Generator) and walks the particles in a
    Python loop (~0.3 ms at 500 particles)."""
    w = np.asarray(weights, dtype=np.float64)
    n = len(w)
    positions = (u + np.arange(n)) / n
    idx = np.searchsorted(np.cumsum(w), positions, side="right")
    return np.minimum(idx, n - 1)


@njit(cache=True)
def _propagate(X, F, B, u, L, eps, lim):
    """x' = f(x, u) + L ε for every particle row (ε standard normal, drawn by the caller's Generator), f the
    lag step F x + B u with the velocity change clipped to ``lim`` (lim ≤ 0: unbounded), as in
    :meth:`LagModel.step`."""
    n, d = X.shape
    out = np.empty_like(X)
    a = F[3, 3]
    ue = np.empty(3)
    for i in range(n):
        for k in range(3):
            ue[k] = u[k]
        if lim > 0.0:
            dv2 = 0.0
            for k in range(3):
                dvk = (a - 1.0) * X[i, 3 + k] + B[3 + k, k] * u[k]
                dv2 += dvk * dvk
            nrm = np.sqrt(dv2)
            if nrm > lim:
                s = lim / nrm
                for k in range(3):
                    vk = X[i, 3 + k]
                    dvk = (a - 1.0) * vk + B[3 + k, k] * u[k]
                    ue[k] = (vk + s * dvk - a * vk) / (1.0 - a)
        for r in range(d):
            v = 0.0
            for c in range(3):
                v += B[r, c] * ue[c]
            for c in range(d):
                v += F[r, c] * X[i, c] + L[r, c] * eps[i, c]
            out[i, r] = v
    return out


@njit(cache=True)
def _weighted_moments(X, w):
    n, d = X.shape
    m = np.zeros(d)
    for i in range(n):
        for r in range(d):
            m[r] += w[i] * X[i, r]
    P = np.zeros((d, d))
    for i in range(n):
        for r in range(d):
            a = w[i] * (X[i, r] - m[r])
            for c in range(r, d):
                P[r, c] += a * (X[i, c] - m[c])
    for r in range(d):
        for c in range(r):
            P[r, c] = P[c, r]
    return m, P


@njit(cache=True)
def _loglik(X, z, scale, nu, const):
    """Σ_k log density of (z_k − x_k)/scale_k: Gaussian (nu = 0) or Student-t with nu dof; + const."""
    n = X.shape[0]
    k = z.shape[0]
    out = np.empty(n)
    for i in range(n):
        s = 0.0
        for j in range(k):
            r = (z[j] - X[i, j]) / scale[j]
            if nu > 0:
                s -= 0.5 * (nu + 1.0) * np.log1p(r * r / nu)
            else:
                s -= 0.5 * r * r
        out[i] = s + const
    return out


class ParticleFilter(_LagFilter):
    """Bootstrap particle filter on the lag model (Eq. pf_representation)."""

    def __init__(self, config: FilterConfig, x0: np.ndarray, rng: np.random.Generator,
                 P0: np.ndarray | None = None, model: LagModel | None = None):
        self.config = config
        self.model = LagModel(config.tau_v, config.q_acc) if model is None else model
        self.rng = rng
        n = config.n_particles
        P0 = _initial_P(config) if P0 is None else np.asarray(P0, dtype=np.float64)
        L0 = np.linalg.cholesky(P0)
        self.particles = np.asarray(x0, dtype=np.float64)[None, :] + rng.standard_normal((n, 6)) @ L0.T
        self.weights = np.full(n, 1.0 / n)
        self._H = _H(config)
        self._scale = config.noise_scale()
        if config.noise == "student_t":
            nu = config.nu
            self._lc = (gammaln((nu + 1) / 2) - gammaln(nu / 2) - 0.5 * math.log(nu * math.pi)) * len(self._scale) \
                - float(np.log(self._scale).sum())
        else:
            self._lc = -0.5 * math.log(2 * math.pi) * len(self._scale) - float(np.log(self._scale).sum())
        self._chol: dict[float, np.ndarray] = {}
        self.n_resampled = 0
        self._moments()

    def _moments(self) -> None:
        self._stale = True          # mean and covariance are computed when first read

    def _refresh(self) -> None:
        if self._stale:
            self._x, self._P = _weighted_moments(self.particles, self.weights)
            self._stale = False

    @property
    def x(self) -> np.ndarray:
        self._refresh()
        return self._x

    @property
    def P(self) -> np.ndarray:
        self._refresh()
        return self._P

    @property
    def n_eff(self) -> float:
        return float(1.0 / np.sum(self.weights ** 2))

    def predict(self, u: np.ndarray, dt: float) -> None:
        F, B, Q = self.model.matrices(dt)
        L = self._chol.get(dt)
        if L is None:
            L = np.linalg.cholesky(Q + 1e-12 * np.eye(6))
            self._chol[dt] = L
        lim = -1.0 if self.model.a_max is None else self.model.a_max * float(dt)
        self.particles = _propagate(self.particles, F, B, np.asarray(u, dtype=np.float64), L,
                                    self.rng.standard_normal(self.particles.shape), lim)
        self._moments()

    def log_likelihood(self, z: np.ndarray) -> np.ndarray:
        """log p(z | particle) under the configured noise, per particle (the measured components of the
        state are the first dim_z: position, then velocity)."""
        nu = self.config.nu if self.config.noise == "student_t" else 0.0
        return _loglik(self.particles, np.asarray(z, dtype=np.float64), self._scale, nu, self._lc)

    def update(self, z: np.ndarray) -> None:
        lw = np.log(self.weights) + self.log_likelihood(z)
        lw -= lw.max()
        w = np.exp(lw)
        self.weights = w / w.sum()
        if self.n_eff < self.config.resample_threshold * len(w):
            idx = systematic_resample(self.weights, float(self.rng.random()))
            self.particles = self.particles[idx]
            self.weights = np.full(len(w), 1.0 / len(w))
            self.n_resampled += 1
        self._moments()



def make_filter(kind: str, config: FilterConfig, x0: np.ndarray | None = None,
                rng: np.random.Generator | None = None, P0: np.ndarray | None = None,
                model: LagModel | None = None) -> EKF | ParticleFilter:
    """``"ekf"`` or ``"pf"`` on the lag model (``model``; default: the config's, without an acceleration
    limit), started at ``x0`` (default: rest at the origin) with covariance ``P0`` (default: the config's
    initial uncertainties); the PF needs ``rng``."""
    x0 = np.zeros(6) if x0 is None else x0
    if kind == "ekf":
        return EKF(config, x0, P0, model)
    if kind == "pf":
        if rng is None:
            raise ValueError("make_filter('pf'): a particle filter needs an rng")
        return ParticleFilter(config, x0, rng, P0, model)
    raise ValueError(f"make_filter: kind {kind!r}, expected 'ekf' or 'pf'")
