"""Closed-loop swarm simulation (DESIGN §5.4): true dynamics with process noise, noisy sensors, one state
estimator per UAV, static and moving obstacles, scripted events, and any planner plugged in through
:class:`OnlinePlanner`.

Per tick (``dt``): each airborne UAV's sensor measures its true position (Gaussian or Student-t noise of
the filter config), its filter updates; every ``motion.period_s`` the planner's motion level picks a
letter from the estimates (its own and the other UAVs' — the swarm shares estimates, not truth); the
command is the letter's field at the estimate (:meth:`pipeline.inference.motion.MotionLevel.command`);
the truth follows the first-order-lag model with an acceleration limit and white acceleration noise; the
filter predicts with the command. A planner without a motion level (``motion_step`` returning None, or
the motion level switched off) flies ``fallback``: ``pursuit`` (cruise speed straight at the waypoint, no
avoidance) or ``rf`` (the expert's field at cruise speed, gain 1). UAVs launch staggered by 2 d_min / v,
hover ``service_s`` at each target, and count as done back at the depot; a UAV not done after
``t_max_factor`` × its nominal time is flagged (and stops), never dropped.

Events: :class:`NewTarget` (a target appears at time t) calls ``planner.on_new_target`` with how many
targets each UAV has visited (of ``decision.routes``, which the simulator keeps equal to what is flown).
Each UAV keeps the targets it has visited and flies the rest of its new route minus targets anyone has
visited (a planner that re-solves from scratch may reassign them); a UAV already home is re-launched.

The per-tick log (:attr:`SimResult.log`, table ``sim_log``) holds the true state, the estimate, the
letter executed and the motion Δ of each airborne UAV.
"""
from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Generic, Literal, TypeVar

import numpy as np
import polars as pl

from pipeline.config import check, param
from pipeline.control.context import MotionContext
from pipeline.control.decision import Decision, OnlinePlanner
from pipeline.control.field import R_DEPOT, R_DMIN, R_DSAT, R_KATT, R_VMAX, field_at
from pipeline.control.filters import FilterConfig, LagModel, make_filter, measurement_noise
from pipeline.control.shield import shield
from pipeline.errors import UnreachableTargetError
from pipeline.geometry import swept_clearance, swept_separation
from pipeline.scenarios import MissionInstance
from pipeline.schemas import polars_schema

__all__ = ["SimConfig", "NewTarget", "SensorFault", "SimResult", "Simulator", "Status", "simulate", "ref_point",
           "SIM_LOG_COLUMNS", "RECOVERY_S", "PHASES"]


@dataclass(frozen=True)
class SimConfig:
    dt: float = param(0.25, gt=0, doc="simulation and control step [s]")
    process_noise: float = param(0.3, ge=0, doc="std of the white acceleration noise on the true velocity [m/s²]")
    a_max: float = param(4.0, gt=0, shared="vehicle.a_max", doc="acceleration limit of the true UAV [m/s²]")
    service_s: float = param(8.0, ge=0, shared="vehicle.service_s", doc="hover time at each target [s]")
    wp_radius: float = param(3.0, gt=0, shared="vehicle.wp_radius",
                             doc="a waypoint is reached when the estimate is within this radius [m]")
    t_max_factor: float = param(3.0, ge=1, shared="vehicle.t_max_factor",
                                doc="a UAV not done after this multiple of its nominal time is flagged")
    fallback: Literal["pursuit", "rf"] = param(
        "rf", doc="control without a motion level: the expert's field (rf) or straight pursuit, no avoidance")
    record: bool = param(True, doc="keep the per-tick log")

    def __post_init__(self):
        check(self)


@dataclass(frozen=True)
class NewTarget:
    t: float                    # time the target appears [s]
    xyz: tuple                  # its position (x, y[, z])


@dataclass(frozen=True)
class SensorFault:
    """A scripted sensor fault from ``t0`` to ``t1`` [s] on UAV ``uav`` (None: every UAV): ``dropout`` (no
    measurement: the filter only predicts), ``stuck`` (the measurement of the fault's first tick, repeated) or
    ``heavy_tails`` (Student-t noise with ``nu`` degrees of freedom at the filter's noise scale, whatever the filter
    assumes; nu = 2 has no finite variance)."""

    kind: Literal["dropout", "stuck", "heavy_tails"]
    t0: float
    t1: float
    uav: int | None = None
    nu: float = 2.0

    def active(self, t: float, q: int) -> bool:
        return self.t0 <= t < self.t1 and (self.uav is None or self.uav == q)


PHASES = ("hover", "depart", "cruise", "approach")   # where a UAV's flight time goes (issue 24 §3)
PHASE_M = 40.0     # depart: within this distance of the previous waypoint; approach: of the current one [m]
RECOVERY_S = 5.0   # s after a fault during which the filter is not counted as consistent (NEES) yet


# the per-tick log's columns (table ``sim_log`` without its mission_id and planner: pipeline/schemas.py)
SIM_LOG_COLUMNS = {k: v for k, v in polars_schema("sim_log").items() if k not in ("mission_id", "planner")}


D = TypeVar("D", bound=Decision)


@dataclass(eq=False)
class SimResult(Generic[D]):
    log: pl.DataFrame               # per tick and airborne UAV (empty when record is off)
    decision: D                     # the planner's last decision
    instance: MissionInstance       # with inserted targets
    routes: list                    # final routes
    makespan: float                 # time the last UAV is back [s] (inf if one is flagged)
    done_t: np.ndarray              # per UAV (NaN: unused or flagged)
    flagged: list
    visited: list                   # per UAV: target ids in the order reached
    min_sep: float                  # true minimum distance between airborne UAVs outside the depot pad
    sep_violation_s: float          # time any pair spent closer than d_min [s]
    min_obs_clear: float            # true minimum clearance to an obstacle boundary
    inside_obstacle_s: float        # time any UAV spent inside an obstacle [s]
    rmse_est: float                 # position RMSE of the estimates
    rmse_raw: float                 # position RMSE of the raw measurements
    n_decisions: int
    motion_delta: float             # mean motion Δ of the decisions (NaN without a motion level)
    wall_s: float
    n_delta_scored: int = 0         # motion decisions that scored candidates by Δ (0: a motion level without Δ)
    n_delta_flat: int = 0           # ... whose candidates' Δ all lay within 0.05 nats (Δ cannot choose)
    n_delta_argmin: int = 0         # motion decisions that executed a letter within 0.05 nats of the least Δ
    delta_pre: float = float("nan")   # mean motion Δ of the decisions in the 30 s before the first new target
    delta_post: float = float("nan")  # ... in the 15 s after it
    delta_late: float = float("nan")  # ... from 30 s to 90 s after it
    nees_mean: float = float("nan")   # mean position NEES (x̂ − x)ᵀ P⁻¹ (x̂ − x) after each update, over the ticks and
    nees_n: int = 0                   # UAVs free of sensor faults (and RECOVERY_S after one); and how many there were
    refused: tuple = ()               # new targets refused (UnreachableTargetError), with their messages
    phase_s: dict = field(default_factory=dict)   # UAV-seconds per flight phase (:data:`PHASES`), summed over UAVs
    cruise_speed: float = float("nan")            # mean true speed in the cruise phase [m/s]

    def log_table(self, mission_id: int, planner: str) -> pl.DataFrame:
        """The per-tick log as the ``sim_log`` table (write it with ``pipeline.io.write_table(.., "sim_log")``)."""
        return self.log.with_columns(mission_id=pl.lit(int(mission_id), dtype=pl.Int64),
                                     planner=pl.lit(planner, dtype=pl.Utf8)).select(
            "mission_id", "planner", *SIM_LOG_COLUMNS)


def ref_point(prev: np.ndarray, wp: np.ndarray, pos: np.ndarray, ahead: float) -> np.ndarray:
    """The nominal reference: the point of the leg prev → wp ``ahead`` metres beyond the projection of pos."""
    d = wp - prev
    L = float(np.sqrt(d @ d))
    if L < 1e-9:
        return wp.copy()
    s = float(np.clip((pos - prev) @ d / L, 0.0, L))
    return prev + d * (min(L, s + ahead) / L)


def _route_ids(decision: Decision, n_uavs: int) -> np.ndarray:
    """The world-model route word of each UAV (the motion level's prior), zeros for a planner without one."""
    if decision.route_ids is None:
        return np.zeros(n_uavs, dtype=np.int64)
    return np.asarray(decision.route_ids)


class Status(IntEnum):
    """A UAV's state in the closed loop."""

    WAITING = 0      # planned, not launched yet
    FLYING = 1
    DONE = 2         # back at the depot
    FLAGGED = 3      # not done within t_max_factor × (nominal + DEADLINE_SLACK_S): stopped, never dropped
    UNUSED = 4       # no route


# the per-tick code compares with plain ints: an IntEnum member lookup goes through EnumType.__getattr__ (≈ 1.5 µs,
# ~4 % of a closed-loop flight when done per UAV per tick)
_WAITING, _FLYING, _DONE, _FLAGGED = int(Status.WAITING), int(Status.FLYING), int(Status.DONE), int(Status.FLAGGED)


DEADLINE_SLACK_S = 60.0   # s added to a UAV's nominal time before the t_max_factor multiple (take-off, detours)
HOVER_GAIN = 2.0          # hold at a target: the attraction alone × HOVER_GAIN / (k_att d_sat) (a slow station-keep)
LAUNCH_SPACING = 2.0      # UAVs launch LAUNCH_SPACING × d_min / v apart (a staggered pad)


@dataclass(eq=False)
class SwarmState:
    """Everything the closed loop changes, per UAV (arrays of length Q) and for the swarm."""

    routes: list[list[int]]
    pos: np.ndarray                  # (Q, 3) true position
    vel: np.ndarray                  # (Q, 3) true velocity
    status: np.ndarray               # (Q,) Status
    k_wp: np.ndarray                 # (Q,) index into the UAV's waypoints (route + depot)
    hover_until: np.ndarray          # (Q,) end of the current hover (-1: not hovering) [s]
    launch: np.ndarray               # (Q,) launch time [s]
    deadline: np.ndarray             # (Q,) flagged after this time [s]
    visited: list[list[int]]
    done_t: np.ndarray
    filters: list
    letter: np.ndarray               # (Q,) letter executed
    letter_delta: np.ndarray         # (Q,) its Δ
    next_decision: np.ndarray        # (Q,) time of the next motion decision [s]
    t_end: float = 0.0
    has_motion: bool = True          # until the planner's motion_step says it has no motion level (None)


@dataclass(eq=False)
class LoopStats:
    """Running statistics of one closed loop: estimation error, safety on the truth, the motion decisions."""

    err2: float = 0.0
    raw2: float = 0.0
    n_err: int = 0
    min_sep: float = math.inf
    min_clear: float = math.inf
    sep_viol: float = 0.0
    inside: float = 0.0
    n_dec: int = 0
    sum_delta: float = 0.0
    n_flat: int = 0
    n_arg: int = 0
    n_scored: int = 0
    dec_t: list = field(default_factory=list)
    dec_d: list = field(default_factory=list)
    nees_sum: float = 0.0
    nees_n: int = 0
    phase: np.ndarray = field(default_factory=lambda: np.zeros(len(PHASES)))
    cruise_v: float = 0.0


class Simulator:
    """One closed loop (module docstring): :meth:`run` plans, then per tick applies the scripted events, launches,
    senses (filters update), controls (motion decisions and commands), steps the true dynamics, records the safety
    statistics on the truth and advances the waypoints on the estimates."""

    def __init__(self, instance: MissionInstance, planner: OnlinePlanner, config: SimConfig,
                 filter_config: FilterConfig, rng: np.random.Generator, events: Sequence[NewTarget | SensorFault] = (),
                 motion_period_s: float = 1.0, motion_horizon_s: float = 3.0, par: np.ndarray | None = None):
        self.planner, self.cfg, self.fcfg, self.rng = planner, config, filter_config, rng
        self.events = [e for e in events if isinstance(e, NewTarget)]
        self.faults = [e for e in events if isinstance(e, SensorFault)]
        self.motion_period_s, self.motion_horizon_s = motion_period_s, motion_horizon_s
        self.par = planner.field_params(instance) if par is None else par
        self.instance = instance
        self.model = LagModel(filter_config.tau_v, filter_config.q_acc, config.a_max)   # the filters know the limit
        self.F, self.B, _ = self.model.matrices(config.dt)
        self.ks = self.par[R_KATT] * self.par[R_DSAT]

    # ----------------------------------------------------------------------------------------------- run
    def run(self) -> SimResult[Decision]:
        t_wall = time.perf_counter()
        cfg = self.cfg
        self.decision = self.planner.plan(self.instance, self.rng)
        self._set_instance(self.decision.instance)        # a planner may decide on an extended instance
        inst = self.inst
        self.v_c = inst.cruise_speed
        self.depot = np.asarray(inst.depot, dtype=np.float64)
        self.static = np.ascontiguousarray(inst.static_obstacles, dtype=np.float64)
        self.dynamic = np.ascontiguousarray(inst.dynamic_obstacles, dtype=np.float64)
        self.mlevel = self.planner.motion
        self.route_ids = _route_ids(self.decision, len(self.decision.routes))
        self.s = s = self._initial_state()
        self.stats = LoopStats()
        self.pending = sorted(self.events, key=lambda e: e.t)
        self.rows: list[tuple] = []
        self.refused: list[tuple] = []
        self.stuck: dict[int, np.ndarray] = {}
        self.t_event = min((e.t for e in self.events), default=math.nan)
        t, step = 0.0, 0
        while t <= s.t_end:
            t = step * cfg.dt
            self._events(t)
            self._launches(t)
            air = np.flatnonzero(s.status == _FLYING)
            if len(air) == 0 and not np.any(s.status == _WAITING) and not self.pending:
                break
            est = self._sense(t, air)
            U = self._control(t, air, est)
            self._step(air, U)
            self._safety(t, air)
            self._waypoints(t, air)
            step += 1
        return self._result(time.perf_counter() - t_wall)

    def _set_instance(self, inst: MissionInstance) -> None:
        self.inst, self.nodes = inst, inst.nodes

    def _nominal(self, q: int) -> float:
        r = self.s.routes[q]
        path = np.vstack([self.depot[None, :], self.nodes[r], self.depot[None, :]])
        return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum() / self.v_c + self.cfg.service_s * len(r))

    def _deadline(self, q: int, start: float) -> float:
        return start + self.cfg.t_max_factor * (self._nominal(q) + DEADLINE_SLACK_S)

    def _initial_state(self) -> SwarmState:
        routes = [list(r) for r in self.decision.routes]
        Q = len(routes)
        used = [q for q in range(Q) if routes[q]]
        launch = np.full(Q, np.inf)
        for k, q in enumerate(used):
            launch[q] = k * (LAUNCH_SPACING * self.inst.d_min / self.v_c)
        self.used = used
        s = SwarmState(routes=routes, pos=np.repeat(self.depot[None, :], Q, axis=0), vel=np.zeros((Q, 3)),
                       status=np.where([bool(r) for r in routes], Status.WAITING, Status.UNUSED),
                       k_wp=np.zeros(Q, dtype=np.int64), hover_until=np.full(Q, -1.0), launch=launch,
                       deadline=np.full(Q, np.inf), visited=[[] for _ in range(Q)], done_t=np.full(Q, np.nan),
                       filters=[None] * Q, letter=np.zeros(Q, dtype=np.int64), letter_delta=np.full(Q, np.nan),
                       next_decision=np.zeros(Q))
        self.s = s
        s.deadline = np.array([self._deadline(q, launch[q]) if routes[q] else np.inf for q in range(Q)])
        s.t_end = float(np.max(np.where(np.isfinite(s.deadline), s.deadline, 0.0))) + 1.0
        return s

    # ----------------------------------------------------------------------------------------- phases
    def _events(self, t: float) -> None:
        """Scripted new targets: the planner inserts each; every UAV keeps what it has flown."""
        s = self.s
        while self.pending and self.pending[0].t <= t:
            ev = self.pending.pop(0)
            progress = [len(v) for v in s.visited]
            try:
                self.decision = self.planner.on_new_target(self.decision, self.inst, ev.xyz, visited=progress)
            except UnreachableTargetError as err:       # a clear, typed refusal: the mission goes on unchanged
                self.refused.append((ev, str(err)))
                continue
            self._set_instance(self.decision.instance)
            done_ids = {t for v in s.visited for t in v}
            for q in range(len(s.routes)):
                # a UAV keeps what it has flown; the rest of its route is the planner's, minus targets
                # already visited by anyone (a planner that re-solves from scratch may reassign them)
                new_route = s.visited[q] + [t for t in self.decision.routes[q] if t not in done_ids]
                if new_route != s.routes[q]:
                    s.routes[q] = new_route
                    # hovering at its last visited target: stay there until the hover ends (which then moves on)
                    s.k_wp[q] = len(s.visited[q]) - (1 if s.hover_until[q] >= 0 else 0)
                    if s.status[q] in (Status.DONE, Status.UNUSED):     # back at the depot or never flown: relaunch
                        s.status[q] = Status.WAITING
                        s.launch[q] = t
                        s.deadline[q] = self._deadline(q, t)
                        s.t_end = max(s.t_end, s.deadline[q] + 1.0)
            self.decision.routes = [list(r) for r in s.routes]     # the decision describes what is flown
            if self.decision.route_ids is not None:
                self.route_ids = _route_ids(self.decision, len(s.routes))

    def _launches(self, t: float) -> None:
        s = self.s
        for q in np.flatnonzero((s.status == _WAITING) & (t >= s.launch)):      # in UAV order, as the filters' rng
            s.status[q] = _FLYING
            x0 = np.r_[self.depot, 0.0, 0.0, 0.0]
            s.filters[q] = make_filter(self.fcfg.kind, self.fcfg, x0, rng=self.rng, model=self.model)

    def _sense(self, t: float, air: np.ndarray) -> np.ndarray:
        """Each airborne UAV measures its true position (the filter config's noise, or a scripted
        :class:`SensorFault`); its filter updates (not during a dropout). The position NEES of every update outside
        the faults (and RECOVERY_S after one) is accumulated."""
        s, st = self.s, self.stats
        est = np.zeros((len(s.routes), 6))
        truth = np.hstack([s.pos[air], s.vel[air]])[:, : self.fcfg.dim_z]
        Z = truth + measurement_noise(self.fcfg, self.rng, len(air))
        faults = self.faults
        for i, q in enumerate(air):
            fault = next((f for f in faults if f.active(t, q)), None) if faults else None
            if fault is None:
                self.stuck.pop(q, None)
            elif fault.kind == "heavy_tails":
                Z[i] = truth[i] + self.rng.standard_t(fault.nu, size=self.fcfg.dim_z) * self.fcfg.meas_sigma
            elif fault.kind == "stuck":
                Z[i] = self.stuck.setdefault(q, Z[i].copy())
            if fault is None or fault.kind != "dropout":
                s.filters[q].update(Z[i])
            est[q] = s.filters[q].x
            if not faults or not any(f.t0 <= t < f.t1 + RECOVERY_S and (f.uav is None or f.uav == q) for f in faults):
                e = est[q, :3] - s.pos[q]
                P = s.filters[q].P[:3, :3]
                st.nees_sum += float(e @ np.linalg.solve(P, e))
                st.nees_n += 1
        e = est[air, :3] - s.pos[air]
        st.err2 += float((e * e).sum())
        r = Z[:, :3] - s.pos[air]
        st.raw2 += float((r * r).sum())
        st.n_err += len(air)
        return est

    def _leg(self, q: int) -> tuple[int, list[int], np.ndarray]:
        wps = self.s.routes[q] + [0]
        k = min(self.s.k_wp[q], len(wps) - 1)
        return k, wps, self.nodes[wps[k]]

    def _control(self, t: float, air: np.ndarray, est: np.ndarray) -> np.ndarray:
        """Every airborne UAV's commanded velocity: a hover hold, the executed letter's command, or the fallback;
        shielded (:mod:`pipeline.control.shield`) when the planner's motion level asks for it."""
        s, par, cfg = self.s, self.par, self.cfg
        U = np.zeros((len(s.routes), 3))
        mcfg = getattr(self.mlevel, "cfg", None)
        shielded = s.has_motion and mcfg is not None and getattr(mcfg, "shield", False)
        if shielded:
            sig = np.zeros(len(s.routes))
            for q in air:
                P = s.filters[q].P
                sig[q] = math.sqrt(max((P[0, 0] + P[1, 1] + P[2, 2]) / 3.0, 0.0))
        for q in air:
            k, wps, goal = self._leg(q)
            prev = self.depot if k == 0 else self.nodes[wps[k - 1]]
            others = est[air[air != q]]
            x = est[q]
            if s.has_motion and t >= s.next_decision[q] and s.hover_until[q] < 0:
                self._decide_motion(q, t, x, prev, goal, others)
            if s.hover_until[q] >= 0:            # hold the target: the attraction alone at low speed
                att, _, _, _, _, _ = self._field(x, goal, t, others)
                U[q] = att * (HOVER_GAIN / self.ks)
            elif s.has_motion and self.mlevel is not None:
                att, rep, _, _, _, _ = self._field(x, goal, t, others)
                U[q] = self.mlevel.command(int(s.letter[q]), att, rep, par)
            elif cfg.fallback == "rf":
                att, rep, _, _, _, _ = self._field(x, goal, t, others)
                U[q] = (self.v_c / self.ks) * (att + rep)
                sp = float(np.sqrt(U[q] @ U[q]))
                if sp > par[R_VMAX]:
                    U[q] *= par[R_VMAX] / sp
            else:
                d = goal - x[:3]
                n = float(np.sqrt(d @ d))
                U[q] = d * (min(self.v_c, n) / max(n, 1e-9))
            if shielded and s.has_motion:
                oth = air[air != q]
                U[q] = shield(U[q], x[:3], sig[q], t, self.static, self.dynamic, est[oth, :3], est[oth, 3:],
                              sig[oth], self.depot, self.inst.d_min, self.inst.d_min_obs, par[R_DEPOT], par[R_VMAX],
                              self.fcfg.tau_v, mcfg.shield_brake, mcfg.shield_margin, mcfg.shield_k_sigma,
                              k == len(wps) - 1)
        return U

    def _field(self, x, goal, t, others):
        return field_at(x[:3], x[3:], goal, t, self.static, self.dynamic, others[:, :3], others[:, 3:], self.depot,
                        self.par)

    def _decide_motion(self, q: int, t: float, x, prev, goal, others) -> None:
        """One motion-level decision of UAV q (every motion period, not while hovering)."""
        s, st = self.s, self.stats
        ref = ref_point(prev, goal, x[:3], self.v_c * self.motion_horizon_s)
        ctx = MotionContext(x=x, P=s.filters[q].P, t=t, goal=goal, ref=ref, par=self.par, static=self.static,
                            dynamic=self.dynamic, others=others, depot=self.depot, model=self.model,
                            route_id=int(self.route_ids[q]) if q < len(self.route_ids) else 0, uav=q)
        choice = self.planner.motion_step(ctx)
        s.next_decision[q] = t + self.motion_period_s
        if choice is None:
            s.has_motion = False
            return
        s.letter[q] = choice.letter
        s.letter_delta[q] = choice.delta
        st.n_dec += 1
        st.sum_delta += choice.delta
        lo, hi = choice.delta_min, choice.delta_max
        if math.isfinite(choice.delta) and math.isfinite(lo):      # a motion level that scores Δ
            st.n_scored += 1
            st.n_flat += int(hi - lo <= DELTA_TOL)
            st.n_arg += int(choice.delta <= lo + DELTA_TOL)
        st.dec_t.append(t)
        st.dec_d.append(choice.delta)

    def _step(self, air: np.ndarray, U: np.ndarray) -> None:
        """True dynamics: lag towards the command, acceleration limit, white acceleration noise; filters predict."""
        s, cfg, dt = self.s, self.cfg, self.cfg.dt
        va = s.vel[air]
        dv = va @ self.F[3:, 3:].T + U[air] @ self.B[3:].T - va
        n = np.sqrt((dv * dv).sum(axis=1))
        lim = cfg.a_max * dt
        dv *= np.minimum(1.0, lim / np.maximum(n, 1e-12))[:, None]
        noise = self.rng.standard_normal((len(air), 3)) * (cfg.process_noise * math.sqrt(dt))
        noise[:, 2] = 0.0
        v_new = va + dv + noise
        self.prev_pos = s.pos[air].copy()            # the step's start, for the swept safety statistics
        s.pos[air] = s.pos[air] + 0.5 * (va + v_new) * dt
        s.vel[air] = v_new
        for q in air:
            s.filters[q].predict(U[q], dt)

    def _safety(self, t: float, air: np.ndarray) -> None:
        """Clearance, time inside obstacles and pairwise separation on the truth, over the whole step (the truth moves
        linearly within a step: :func:`~pipeline.geometry.swept_clearance`); a pair counts while both UAVs are
        outside the depot pad at the start or at the end of the step."""
        st, dt, par, depot = self.stats, self.cfg.dt, self.par, self.depot
        p0, p1 = self.prev_pos, self.s.pos[air]
        c = swept_clearance(p0, p1, t, t + dt, self.static, self.dynamic)
        if c.size:
            st.min_clear = min(st.min_clear, float(c.min()))
            st.inside += dt * int((c < 0).sum())
        if len(air) > 1:
            out0 = np.hypot(p0[:, 0] - depot[0], p0[:, 1] - depot[1]) >= par[R_DEPOT]
            out1 = np.hypot(p1[:, 0] - depot[0], p1[:, 1] - depot[1]) >= par[R_DEPOT]
            pad = (out0[:, None] & out0[None, :]) | (out1[:, None] & out1[None, :])
            dd = swept_separation(p0, p1)[pad]
            if dd.size:
                st.min_sep = min(st.min_sep, float(dd.min()))
                if (dd < par[R_DMIN]).any():
                    st.sep_viol += dt

    def _waypoints(self, t: float, air: np.ndarray) -> None:
        """Waypoints reached on the estimate (what the UAV knows): visits, hovers, home; deadlines."""
        s, cfg, dt = self.s, self.cfg, self.cfg.dt
        for q in air:
            k, wps, goal = self._leg(q)
            x = s.filters[q].x
            dist = float(np.linalg.norm(goal - x[:3]))
            if cfg.record:
                self.rows.append((q, t + dt, *s.pos[q], *s.vel[q], *x[:3], int(k), int(s.letter[q]),
                                  float(s.letter_delta[q])))
            if s.hover_until[q] >= 0:
                ph = 0
            else:
                prev = self.depot if k == 0 else self.nodes[wps[k - 1]]
                ph = 1 if float(np.linalg.norm(prev[:2] - s.pos[q, :2])) < PHASE_M else (
                    3 if float(np.linalg.norm(goal[:2] - s.pos[q, :2])) < PHASE_M else 2)
                if ph == 2:
                    self.stats.cruise_v += float(np.hypot(s.vel[q, 0], s.vel[q, 1])) * dt
            self.stats.phase[ph] += dt
            if s.hover_until[q] >= 0:
                if t + dt >= s.hover_until[q]:
                    s.hover_until[q] = -1.0
                    s.k_wp[q] += 1
                    s.next_decision[q] = t + dt          # a new leg starts: decide its motion at once
            elif dist < cfg.wp_radius:
                if k < len(wps) - 1:
                    s.visited[q].append(int(wps[k]))
                    if cfg.service_s > 0:
                        s.hover_until[q] = t + dt + cfg.service_s
                    else:
                        s.k_wp[q] += 1
                else:
                    s.status[q] = _DONE
                    s.done_t[q] = t + dt
                    s.vel[q] = 0.0
            if s.status[q] == _FLYING and t + dt > s.deadline[q]:
                s.status[q] = _FLAGGED

    def _result(self, wall_s: float) -> SimResult[Decision]:
        s, st = self.s, self.stats
        Q = len(s.routes)
        alive = (Status.WAITING, Status.FLYING, Status.FLAGGED)
        flagged = [q for q in range(Q) if s.status[q] in alive and s.routes[q]]
        log = (pl.DataFrame(self.rows, schema=SIM_LOG_COLUMNS, orient="row") if self.rows
               else pl.DataFrame(schema=SIM_LOG_COLUMNS))
        makespan = float(np.nanmax(s.done_t)) if not flagged and np.isfinite(s.done_t).any() else (
            0.0 if not self.used else float("inf"))
        windows = _event_windows(np.asarray(st.dec_t), np.asarray(st.dec_d), self.t_event)
        n = st.n_err
        return SimResult(log=log, decision=self.decision, instance=self.inst, routes=s.routes, makespan=makespan,
                         done_t=s.done_t, flagged=flagged, visited=s.visited, min_sep=float(st.min_sep),
                         sep_violation_s=float(st.sep_viol), min_obs_clear=float(st.min_clear),
                         inside_obstacle_s=float(st.inside),
                         rmse_est=float(math.sqrt(st.err2 / n)) if n else float("nan"),
                         rmse_raw=float(math.sqrt(st.raw2 / n)) if n else float("nan"), n_decisions=st.n_dec,
                         motion_delta=st.sum_delta / st.n_dec if st.n_dec else float("nan"), wall_s=wall_s,
                         n_delta_scored=st.n_scored, n_delta_flat=st.n_flat, n_delta_argmin=st.n_arg,
                         delta_pre=windows[0], delta_post=windows[1], delta_late=windows[2],
                         nees_mean=st.nees_sum / st.nees_n if st.nees_n else float("nan"), nees_n=st.nees_n,
                         refused=tuple(self.refused), phase_s=dict(zip(PHASES, st.phase.tolist())),
                         cruise_speed=st.cruise_v / st.phase[2] if st.phase[2] > 0 else float("nan"))


def simulate(instance: MissionInstance, planner: OnlinePlanner, config: SimConfig, filter_config: FilterConfig,
             rng: np.random.Generator, events: Sequence[NewTarget | SensorFault] = (), motion_period_s: float = 1.0,
             motion_horizon_s: float = 3.0, par: np.ndarray | None = None) -> SimResult[Decision]:
    """Fly ``instance`` with ``planner`` to completion (or until every UAV is done or flagged): one
    :class:`Simulator` run."""
    return Simulator(instance, planner, config, filter_config, rng, events, motion_period_s, motion_horizon_s,
                     par).run()


DELTA_TOL = 0.05   # nats: the tolerance of "Δ cannot choose" and "executed the least Δ" (the planner's tie tolerance)
EVENT_WINDOWS = ((-30.0, 0.0), (0.0, 15.0), (30.0, 90.0))   # s around the first new target: before, after, settled


def _event_windows(t: np.ndarray, delta: np.ndarray, t_event: float) -> tuple[float, float, float]:
    """Mean motion Δ of the decisions in each of :data:`EVENT_WINDOWS` around the first new target (NaN without
    one, or for a window without decisions)."""
    out = []
    for a, b in EVENT_WINDOWS:
        sel = ((t >= t_event + a) & (t < t_event + b) & np.isfinite(delta) if math.isfinite(t_event)
               else np.zeros(0, bool))
        out.append(float(delta[sel].mean()) if sel.any() else float("nan"))
    return out[0], out[1], out[2]
