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
from dataclasses import dataclass
from typing import Generic, Literal, TypeVar

import numpy as np
import polars as pl

from pipeline.config import check, param
from pipeline.control.context import MotionContext
from pipeline.control.decision import Decision, OnlinePlanner
from pipeline.control.field import R_DMIN, R_DSAT, R_KATT, field_at
from pipeline.control.filters import FilterConfig, LagModel, make_filter, measurement_noise
from pipeline.scenarios import MissionInstance

__all__ = ["SimConfig", "NewTarget", "SimResult", "simulate", "ref_point", "SIM_LOG_COLUMNS"]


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


SIM_LOG_COLUMNS = {"uav_id": pl.Int32, "t": pl.Float64, "x": pl.Float64, "y": pl.Float64, "z": pl.Float64,
                   "vx": pl.Float64, "vy": pl.Float64, "vz": pl.Float64, "x_est": pl.Float64, "y_est": pl.Float64,
                   "z_est": pl.Float64, "leg": pl.Int32, "letter": pl.Int32, "delta": pl.Float64}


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


def simulate(instance: MissionInstance, planner: OnlinePlanner, config: SimConfig, filter_config: FilterConfig,
             rng: np.random.Generator, events: Sequence[NewTarget] = (), motion_period_s: float = 1.0,
             motion_horizon_s: float = 3.0, par: np.ndarray | None = None) -> SimResult[Decision]:
    """Fly ``instance`` with ``planner`` to completion (or until every UAV is done or flagged)."""
    t_wall = time.perf_counter()
    par = planner.field_params(instance) if par is None else par
    decision = planner.plan(instance, rng)
    inst = decision.instance       # a planner may decide on an extended instance
    nodes = inst.nodes
    routes = [list(r) for r in decision.routes]
    Q = len(routes)
    dt = config.dt
    v_c = inst.cruise_speed
    depot = np.asarray(inst.depot, dtype=np.float64)
    model = LagModel(filter_config.tau_v, filter_config.q_acc, config.a_max)   # the filters know the UAV's limit
    F, B, _ = model.matrices(dt)
    static = np.ascontiguousarray(inst.static_obstacles, dtype=np.float64)
    dynamic = np.ascontiguousarray(inst.dynamic_obstacles, dtype=np.float64)
    stagger = 2.0 * inst.d_min / v_c
    used = [q for q in range(Q) if routes[q]]
    launch = np.full(Q, np.inf)
    for k, q in enumerate(used):
        launch[q] = k * stagger
    # state
    pos = np.repeat(depot[None, :], Q, axis=0)
    vel = np.zeros((Q, 3))
    status = np.where([bool(r) for r in routes], 0, 4)        # 0 waiting, 1 flying, 2 done, 3 flagged, 4 unused
    k_wp = np.zeros(Q, dtype=np.int64)                         # index into the UAV's waypoint list (route + depot)
    hover_until = np.full(Q, -1.0)
    visited: list[list[int]] = [[] for _ in range(Q)]
    done_t = np.full(Q, np.nan)
    filters: list = [None] * Q
    letter = np.zeros(Q, dtype=np.int64)
    letter_delta = np.full(Q, np.nan)
    next_decision = np.zeros(Q)
    has_motion = True              # until the planner's motion_step says it has no motion level (None)
    mlevel = planner.motion
    route_ids = _route_ids(decision, Q)

    def nominal(q):
        r = routes[q]
        path = np.vstack([depot[None, :], nodes[r], depot[None, :]])
        return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum() / v_c + config.service_s * len(r))

    deadline = np.array([launch[q] + config.t_max_factor * (nominal(q) + 60.0) if routes[q] else np.inf
                         for q in range(Q)])
    pending = sorted(events, key=lambda e: e.t)
    rows: list[tuple] = []
    err2 = raw2 = 0.0
    n_err = 0
    min_sep = np.inf
    min_clear = np.inf
    sep_viol = 0.0
    inside = 0.0
    n_dec = 0
    sum_delta = 0.0
    n_flat = n_arg = n_scored = 0
    dec_t: list[float] = []
    dec_d: list[float] = []
    t_event = min((e.t for e in events), default=math.nan)
    ks = par[R_KATT] * par[R_DSAT]
    t = 0.0
    t_end = float(np.max(np.where(np.isfinite(deadline), deadline, 0.0))) + 1.0
    step = 0
    while t <= t_end:
        t = step * dt
        # scripted events
        while pending and pending[0].t <= t:
            ev = pending.pop(0)
            progress = [len(v) for v in visited]
            decision = planner.on_new_target(decision, inst, ev.xyz, visited=progress)
            inst = decision.instance
            nodes = inst.nodes
            done_ids = {t for v in visited for t in v}
            for q in range(Q):
                # a UAV keeps what it has flown; the rest of its route is the planner's, minus targets
                # already visited by anyone (a planner that re-solves from scratch may reassign them)
                new_route = visited[q] + [t for t in decision.routes[q] if t not in done_ids]
                if new_route != routes[q]:
                    routes[q] = new_route
                    # hovering at its last visited target: stay there until the hover ends (which then moves on)
                    k_wp[q] = len(visited[q]) - (1 if hover_until[q] >= 0 else 0)
                    if status[q] == 2 or status[q] == 4:       # back at the depot or never flown: launch again
                        status[q] = 0
                        launch[q] = t
                        deadline[q] = t + config.t_max_factor * (nominal(q) + 60.0)
                        t_end = max(t_end, deadline[q] + 1.0)
            decision.routes = [list(r) for r in routes]     # the decision describes what is flown
            route_ids = _route_ids(decision, Q) if decision.route_ids is not None else route_ids
        # launches
        for q in range(Q):
            if status[q] == 0 and t >= launch[q]:
                status[q] = 1
                x0 = np.r_[depot, 0.0, 0.0, 0.0]
                filters[q] = make_filter(filter_config.kind, filter_config, x0, rng=rng, model=model)
        air = np.flatnonzero(status == 1)
        if len(air) == 0 and not np.any(status == 0) and not pending:
            break
        est = np.zeros((Q, 6))
        truth = np.hstack([pos[air], vel[air]])[:, : filter_config.dim_z]
        Z = truth + measurement_noise(filter_config, rng, len(air))
        for i, q in enumerate(air):
            filters[q].update(Z[i])
            est[q] = filters[q].x
        e = est[air, :3] - pos[air]
        err2 += float((e * e).sum())
        r = Z[:, :3] - pos[air]
        raw2 += float((r * r).sum())
        n_err += len(air)
        U = np.zeros((Q, 3))
        for q in air:
            wps = routes[q] + [0]
            k = min(k_wp[q], len(wps) - 1)
            goal = nodes[wps[k]]
            prev = depot if k == 0 else nodes[wps[k - 1]]
            others_idx = air[air != q]
            others = est[others_idx]
            x = est[q]
            if has_motion and t >= next_decision[q] and hover_until[q] < 0:
                ref = ref_point(prev, goal, x[:3], v_c * motion_horizon_s)
                ctx = MotionContext(x=x, P=filters[q].P, t=t, goal=goal, ref=ref, par=par, static=static,
                                    dynamic=dynamic, others=others, depot=depot, model=model,
                                    route_id=int(route_ids[q]) if q < len(route_ids) else 0, uav=q)
                choice = planner.motion_step(ctx)
                next_decision[q] = t + motion_period_s
                if choice is None:
                    has_motion = False
                else:
                    letter[q] = choice.letter
                    letter_delta[q] = choice.delta
                    n_dec += 1
                    sum_delta += choice.delta
                    lo, hi = choice.delta_min, choice.delta_max
                    if math.isfinite(choice.delta) and math.isfinite(lo):      # a motion level that scores Δ
                        n_scored += 1
                        n_flat += int(hi - lo <= DELTA_TOL)
                        n_arg += int(choice.delta <= lo + DELTA_TOL)
                    dec_t.append(t)
                    dec_d.append(choice.delta)
            if hover_until[q] >= 0:            # hold the target: the attraction alone at low speed
                att, _, _, _, _, _ = field_at(x[:3], x[3:], goal, t, static, dynamic, others[:, :3], others[:, 3:],
                                              depot, par)
                U[q] = att * (2.0 / ks)
            elif has_motion and mlevel is not None:
                att, rep, _, _, _, _ = field_at(x[:3], x[3:], goal, t, static, dynamic, others[:, :3], others[:, 3:],
                                                depot, par)
                U[q] = mlevel.command(int(letter[q]), att, rep, par)
            elif config.fallback == "rf":
                att, rep, _, _, _, _ = field_at(x[:3], x[3:], goal, t, static, dynamic, others[:, :3], others[:, 3:],
                                                depot, par)
                U[q] = (v_c / ks) * (att + rep)
                s = float(np.sqrt(U[q] @ U[q]))
                if s > par[9]:
                    U[q] *= par[9] / s
            else:
                d = goal - x[:3]
                n = float(np.sqrt(d @ d))
                U[q] = d * (min(v_c, n) / max(n, 1e-9))
        # true dynamics: lag towards the command, acceleration limit, white acceleration noise
        va = vel[air]
        dv = va @ F[3:, 3:].T + U[air] @ B[3:].T - va
        n = np.sqrt((dv * dv).sum(axis=1))
        lim = config.a_max * dt
        dv *= np.minimum(1.0, lim / np.maximum(n, 1e-12))[:, None]
        noise = rng.standard_normal((len(air), 3)) * (config.process_noise * math.sqrt(dt))
        noise[:, 2] = 0.0
        v_new = va + dv + noise
        pos[air] = pos[air] + 0.5 * (va + v_new) * dt
        vel[air] = v_new
        for q in air:
            filters[q].predict(U[q], dt)
        # safety statistics on the truth
        pa = pos[air]
        if static.shape[0]:
            c = np.hypot(pa[:, None, 0] - static[None, :, 0], pa[:, None, 1] - static[None, :, 1]) - static[None, :, 2]
            min_clear = min(min_clear, float(c.min()))
            inside += dt * int((c < 0).any(axis=1).sum())
        if dynamic.shape[0]:
            cx = dynamic[:, 0] + dynamic[:, 3] * (t + dt)
            cy = dynamic[:, 1] + dynamic[:, 4] * (t + dt)
            c = np.hypot(pa[:, None, 0] - cx[None, :], pa[:, None, 1] - cy[None, :]) - dynamic[None, :, 2]
            min_clear = min(min_clear, float(c.min()))
            inside += dt * int((c < 0).any(axis=1).sum())
        po = pa[np.hypot(pa[:, 0] - depot[0], pa[:, 1] - depot[1]) >= par[12]]
        if len(po) > 1:
            dd = np.sqrt(((po[:, None, :] - po[None, :, :]) ** 2).sum(axis=2))
            dd = dd[np.triu_indices(len(po), 1)]
            min_sep = min(min_sep, float(dd.min()))
            if (dd < par[R_DMIN]).any():
                sep_viol += dt
        # waypoints (on the estimate: what the UAV knows)
        for q in air:
            wps = routes[q] + [0]
            k = min(k_wp[q], len(wps) - 1)
            goal = nodes[wps[k]]
            x = filters[q].x
            dist = float(np.linalg.norm(goal - x[:3]))
            if config.record:
                rows.append((q, t + dt, *pos[q], *vel[q], *x[:3], int(k), int(letter[q]), float(letter_delta[q])))
            if hover_until[q] >= 0:
                if t + dt >= hover_until[q]:
                    hover_until[q] = -1.0
                    k_wp[q] += 1
                    next_decision[q] = t + dt          # a new leg starts: decide its motion at once
            elif dist < config.wp_radius:
                if k < len(wps) - 1:
                    visited[q].append(int(wps[k]))
                    if config.service_s > 0:
                        hover_until[q] = t + dt + config.service_s
                    else:
                        k_wp[q] += 1
                else:
                    status[q] = 2
                    done_t[q] = t + dt
                    vel[q] = 0.0
            if status[q] == 1 and t + dt > deadline[q]:
                status[q] = 3
        step += 1
    flagged = [q for q in range(Q) if status[q] in (0, 1, 3) and routes[q]]
    log = (pl.DataFrame(rows, schema=SIM_LOG_COLUMNS, orient="row") if rows
           else pl.DataFrame(schema=SIM_LOG_COLUMNS))
    makespan = float(np.nanmax(done_t)) if not flagged and np.isfinite(done_t).any() else (
        0.0 if not used else float("inf"))
    windows = _event_windows(np.asarray(dec_t), np.asarray(dec_d), t_event)
    return SimResult(log=log, decision=decision, instance=inst, routes=routes, makespan=makespan, done_t=done_t,
                     flagged=flagged, visited=visited, min_sep=float(min_sep), sep_violation_s=float(sep_viol),
                     min_obs_clear=float(min_clear), inside_obstacle_s=float(inside),
                     rmse_est=float(math.sqrt(err2 / n_err)) if n_err else float("nan"),
                     rmse_raw=float(math.sqrt(raw2 / n_err)) if n_err else float("nan"), n_decisions=n_dec,
                     motion_delta=sum_delta / n_dec if n_dec else float("nan"), wall_s=time.perf_counter() - t_wall,
                     n_delta_scored=n_scored, n_delta_flat=n_flat, n_delta_argmin=n_arg, delta_pre=windows[0],
                     delta_post=windows[1],
                     delta_late=windows[2])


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
