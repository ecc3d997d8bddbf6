"""Repulsive-force (RF) simulator: all UAVs fly their routes together (numba kernel).

Control law (DESIGN §5.1): v_des = -K grad(U_att + U_rep) plus a tangential term, velocity- and
acceleration-limited. U_att is the conic-quadratic attractive potential about the current waypoint
(quadratic within ``d_sat``, conic beyond, so that K * k_att * d_sat = cruise speed far away).
U_rep = sum 0.5 * eta * (1/rho - 1/d0)^2 over obstacles (rho = clearance beyond ``d_min_obs``) and
other airborne UAVs (rho = distance beyond ``d_min``) within the influence distance d0. The
tangential term (share ``k_tan`` of each repulsive push, rotated by 90 degrees) resolves the local
minima where attraction and repulsion cancel: around obstacles it turns to the side of the goal,
between UAVs it follows the right-hand rule so that head-on pairs pass each other. A predictive
(collision-cone) term looks ``t_horizon`` seconds ahead along the relative velocity: if the other UAV or
obstacle would come within its safety distance plus ``d_buffer``, the UAV side-steps towards the miss
direction with a speed up to ``k_pred`` x cruise (weight 1 - t_enter / t_horizon). It is what lets an
acceleration-limited UAV start avoiding early enough (braking from cruise takes v^2 / 2 a_max metres).
Static-obstacle repulsion is scaled by min(1, d_goal / goal_relief) (Ge & Cui's fix of goals non-reachable
with obstacles nearby), so a target close to an obstacle remains reachable. UAVs launch
from the depot staggered by 2 d_min / v; UAV-UAV interaction is off within ``depot_radius`` of the
depot (the shared take-off/landing pad). At each target the UAV hovers ``service_s`` seconds (the
attraction holds it on the target) before the next leg. A UAV not back at the depot within ``t_max_factor`` times
its nominal flight time is flagged (and stops), never silently dropped.

Penalties as the paper writes them (Eqs. uav_penalty, obstacle_penalty): squared hinges, J_uav over ordered pairs
J_uav = integral over time of sum over ordered airborne pairs (i, j), i != j, of max(0, d_min - d_ij)^2  [m^2 s]
J_obs = integral over time of sum over UAVs and obstacles of max(0, d_min_obs - clear)^2             [m^2 s]
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from pipeline.control.field import (  # noqa: F401
    N_PAR,
    R_AMAX,
    R_BUF,
    R_D0_O,
    R_D0_U,
    R_DEPOT,
    R_DMIN,
    R_DMINOBS,
    R_DSAT,
    R_DT,
    R_ETA_O,
    R_ETA_U,
    R_KATT,
    R_KPRED,
    R_KTAN,
    R_NOISE,
    R_RELIEF,
    R_SERVICE,
    R_TH,
    R_V,
    R_VMAX,
    R_WP,
    attraction,
    field_params,
    obstacle_push,
    pair_push,
)
from pipeline.geometry import swept_clearance, swept_separation

REC = 10  # recorded channels: x y z vx vy vz leg u_att u_rep status


@njit(cache=True)
def separation_penalty(dist: float, d_min: float, dt: float) -> float:
    """One step of Eq. (uav_penalty) for the unordered pair at ``dist``: the squared hinge counted for (i, j)
    and for (j, i), times dt."""
    h = d_min - dist
    return 2.0 * h * h * dt if h > 0.0 else 0.0


@njit(cache=True)
def clearance_penalty(clear: float, d_min_obs: float, dt: float) -> float:
    """One step of Eq. (obstacle_penalty) for one UAV and one obstacle: the squared hinge of the clearance."""
    h = d_min_obs - clear
    return h * h * dt if h > 0.0 else 0.0


@njit(cache=True)
def _simulate(wps, n_wp, depot, static, dynamic, launch, deadline, par, noise, n_steps):
    Q = wps.shape[0]
    v_c = par[R_V]
    dt = par[R_DT]
    k_att = par[R_KATT]
    d_sat = par[R_DSAT]
    K = v_c / (k_att * d_sat)
    vmax = par[R_VMAX]
    amax = par[R_AMAX]
    d_min = par[R_DMIN]
    d_min_obs = par[R_DMINOBS]
    rec = np.zeros((n_steps, Q, REC))
    pos = np.zeros((Q, 3))
    vel = np.zeros((Q, 3))
    k = np.zeros(Q, np.int64)
    status = np.zeros(Q, np.int64)     # 0 waiting, 1 flying, 2 landed, 3 flagged, 4 unused
    done_t = np.full(Q, np.nan)
    hover_until = np.full(Q, -1.0)
    for q in range(Q):
        pos[q] = depot
        if n_wp[q] == 0:
            status[q] = 4
    J_uav = 0.0
    J_obs = 0.0
    push = np.zeros((Q, 3))
    urep = np.zeros(Q)
    uatt = np.zeros(Q)
    steps = 0
    for s in range(n_steps):
        t = s * dt
        # launches
        for q in range(Q):
            if status[q] == 0 and t >= launch[q]:
                status[q] = 1
        # potentials and pushes
        for q in range(Q):
            push[q, :] = 0.0
            urep[q] = 0.0
            uatt[q] = 0.0
            if status[q] != 1:
                continue
            w = wps[q, k[q]]
            ex = w[0] - pos[q, 0]
            ey = w[1] - pos[q, 1]
            ez = w[2] - pos[q, 2]
            ax, ay, az, uatt[q], d = attraction(ex, ey, ez, k_att, d_sat)
            push[q, 0] = ax
            push[q, 1] = ay
            push[q, 2] = az
            # obstacles (static, then dynamic at time t)
            px, py, ur = push[q, 0], push[q, 1], urep[q]
            for o in range(static.shape[0] + dynamic.shape[0]):
                if o < static.shape[0]:
                    cx, cy, r, ovx, ovy = static[o, 0], static[o, 1], static[o, 2], 0.0, 0.0
                else:
                    oo = o - static.shape[0]
                    cx = dynamic[oo, 0] + dynamic[oo, 3] * t
                    cy = dynamic[oo, 1] + dynamic[oo, 4] * t
                    r, ovx, ovy = dynamic[oo, 2], dynamic[oo, 3], dynamic[oo, 4]
                px, py, ur, clear = obstacle_push(px, py, ur, pos[q, 0], pos[q, 1], vel[q, 0], vel[q, 1], ex, ey, d,
                                                  cx, cy, r, ovx, ovy, o < static.shape[0], par, K)
                if clear < d_min_obs:
                    J_obs += clearance_penalty(clear, d_min_obs, dt)
            push[q, 0], push[q, 1], urep[q] = px, py, ur
        # UAV-UAV interaction (both airborne and outside the depot pad)
        for i in range(Q):
            if status[i] != 1:
                continue
            di = np.sqrt((pos[i, 0] - depot[0]) ** 2 + (pos[i, 1] - depot[1]) ** 2)
            if di < par[R_DEPOT]:
                continue
            for j in range(i + 1, Q):
                if status[j] != 1:
                    continue
                dj = np.sqrt((pos[j, 0] - depot[0]) ** 2 + (pos[j, 1] - depot[1]) ** 2)
                if dj < par[R_DEPOT]:
                    continue
                dist, cx, cy, fx, fy, u = pair_push(pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1], pos[i, 2] - pos[j, 2],
                                                    vel[i, 0] - vel[j, 0], vel[i, 1] - vel[j, 1], par, K)
                if dist < d_min:
                    J_uav += separation_penalty(dist, d_min, dt)
                if cx != 0.0 or cy != 0.0:
                    push[i, 0] += cx
                    push[i, 1] += cy
                    push[j, 0] -= cx
                    push[j, 1] -= cy
                if u != 0.0 or fx != 0.0 or fy != 0.0:
                    urep[i] += u
                    urep[j] += u
                    push[i, 0] += fx
                    push[i, 1] += fy
                    push[j, 0] -= fx
                    push[j, 1] -= fy
        # integrate
        any_active = False
        for q in range(Q):
            st = status[q]
            if st == 1:
                vx = K * push[q, 0] + noise[s, q, 0]
                vy = K * push[q, 1] + noise[s, q, 1]
                vz = K * push[q, 2] + noise[s, q, 2]
                sp = np.sqrt(vx * vx + vy * vy + vz * vz)
                if sp > vmax:
                    vx, vy, vz = vx * vmax / sp, vy * vmax / sp, vz * vmax / sp
                dvx, dvy, dvz = vx - vel[q, 0], vy - vel[q, 1], vz - vel[q, 2]
                dv = np.sqrt(dvx * dvx + dvy * dvy + dvz * dvz)
                lim = amax * dt
                if dv > lim:
                    dvx, dvy, dvz = dvx * lim / dv, dvy * lim / dv, dvz * lim / dv
                vel[q, 0] += dvx
                vel[q, 1] += dvy
                vel[q, 2] += dvz
                pos[q, 0] += vel[q, 0] * dt
                pos[q, 1] += vel[q, 1] * dt
                pos[q, 2] += vel[q, 2] * dt
            rec[s, q, 0] = pos[q, 0]
            rec[s, q, 1] = pos[q, 1]
            rec[s, q, 2] = pos[q, 2]
            rec[s, q, 3] = vel[q, 0]
            rec[s, q, 4] = vel[q, 1]
            rec[s, q, 5] = vel[q, 2]
            rec[s, q, 6] = k[q]
            rec[s, q, 7] = uatt[q]
            rec[s, q, 8] = urep[q]
            rec[s, q, 9] = st
            if st == 1:
                w = wps[q, k[q]]
                d = np.sqrt((w[0] - pos[q, 0]) ** 2 + (w[1] - pos[q, 1]) ** 2 + (w[2] - pos[q, 2]) ** 2)
                if d < par[R_WP] and k[q] < n_wp[q] - 1 and hover_until[q] < 0.0 and par[R_SERVICE] > 0:
                    hover_until[q] = t + par[R_SERVICE]       # hold the target (attraction keeps it there)
                elif (d < par[R_WP] and hover_until[q] < 0.0) or (hover_until[q] >= 0.0 and t + dt >= hover_until[q]):
                    hover_until[q] = -1.0
                    k[q] += 1
                    if k[q] >= n_wp[q]:
                        status[q] = 2
                        done_t[q] = t + dt
                        vel[q, :] = 0.0
                        k[q] = n_wp[q] - 1
                elif t > deadline[q]:
                    status[q] = 3
            if status[q] <= 1:
                any_active = True
        steps = s + 1
        if not any_active:
            break
    return rec[:steps], steps, status, done_t, J_uav, J_obs


@dataclass
class RFResult:
    trajectories: list            # per UAV: dict of arrays t, x, y, z, vx, vy, vz, leg, u_att, u_rep (None if unused)
    j_uav: float
    j_obs: float
    min_sep: float                # closest approach of airborne pairs outside the depot pad, over every step (inf if
                                  # never two): the exact minimum of the piecewise-linear flight, not only at samples
    min_obs_clear: float          # minimum clearance to any obstacle boundary over every step (inf without obstacles)
    makespan: float               # time the last UAV lands [s] (inf if a UAV is flagged)
    flagged: list                 # UAV ids that did not complete
    done_t: np.ndarray


def swept_safety(rec: np.ndarray, depot: np.ndarray, static: np.ndarray, dynamic: np.ndarray, dt: float,
                 depot_radius: float) -> tuple[float, float]:
    """(minimum separation, minimum obstacle clearance) of a recorded RF flight over every step, exactly: a UAV moves
    linearly within a step (explicit Euler), from its recorded position at the previous step (the depot before the
    first) to the one at this step, during which it flies when its recorded status is 1. A pair counts while both
    fly and both are outside the depot pad at the start or at the end of the step."""
    steps, Q = rec.shape[0], rec.shape[1]
    if steps == 0:
        return float("inf"), float("inf")
    p1 = rec[:, :, 0:3]
    p0 = np.concatenate([np.broadcast_to(depot, (1, Q, 3)), p1[:-1]], axis=0)
    fly = rec[:, :, 9] == 1
    t0 = (np.arange(steps) * dt)[:, None]
    clear = swept_clearance(p0[fly], p1[fly], np.broadcast_to(t0, fly.shape)[fly],
                            np.broadcast_to(t0 + dt, fly.shape)[fly], static, dynamic)
    min_clear = float(clear.min()) if clear.size else float("inf")
    out0 = np.hypot(p0[..., 0] - depot[0], p0[..., 1] - depot[1]) >= depot_radius
    out1 = np.hypot(p1[..., 0] - depot[0], p1[..., 1] - depot[1]) >= depot_radius
    rows = np.flatnonzero(fly.sum(axis=1) >= 2)
    if len(rows) == 0:
        return float("inf"), min_clear
    sep = swept_separation(p0[rows], p1[rows])
    both = fly[rows, :, None] & fly[rows, None, :]
    pad = (out0[rows, :, None] & out0[rows, None, :]) | (out1[rows, :, None] & out1[rows, None, :])
    sep = np.where(both & pad, sep, np.inf)
    return float(sep.min()), min_clear


def simulate_rf(instance, routes, config, rng: np.random.Generator | None = None, *,
                launch_spacing: float = 2.0) -> RFResult:
    """Fly ``routes`` (list per UAV of target ids 1..N, depot implicit) on ``instance`` with the RF law; the used
    UAVs launch ``launch_spacing`` × d_min / v apart.

    The simulator is deterministic unless ``cfg.rf_noise`` > 0, in which case white velocity noise of that
    standard deviation [m/s] is drawn from ``rng`` (required then)."""
    routes = [list(map(int, r)) for r in routes]
    Q = len(routes)
    N = instance.n_targets
    for r in routes:
        for t in r:
            if not 1 <= t <= N:
                raise ValueError(f"route target id {t} outside 1..{N}")
    nodes = instance.nodes
    kmax = max([len(r) for r in routes] + [0]) + 1
    wps = np.zeros((Q, kmax, 3))
    n_wp = np.zeros(Q, np.int64)
    nominal = np.zeros(Q)
    for q, r in enumerate(routes):
        if not r:
            continue
        pts = nodes[r + [0]]
        wps[q, : len(pts)] = pts
        n_wp[q] = len(pts)
        path = np.vstack([instance.depot[None], pts])
        nominal[q] = (np.linalg.norm(np.diff(path, axis=0), axis=1).sum() / instance.cruise_speed
                      + config.service_s * len(r))
    stagger = launch_spacing * instance.d_min / instance.cruise_speed
    launch = np.zeros(Q)
    rank = 0
    for q in range(Q):
        if n_wp[q]:
            launch[q] = rank * stagger
            rank += 1
    slack = 30.0 + 4.0 * (kmax + 1)  # turning / deceleration at waypoints
    deadline = launch + config.t_max_factor * (nominal + slack)
    t_end = float(deadline.max()) + 1.0 if Q else 0.0
    n_steps = int(np.ceil(t_end / config.dt)) + 1
    par = field_params(instance, config)
    if par[R_NOISE] > 0:
        if rng is None:
            raise ValueError("simulate_rf: rf_noise > 0 needs an rng")
        noise = rng.normal(0.0, par[R_NOISE], size=(n_steps, Q, 3))
        noise[:, :, 2] = 0.0
    else:
        noise = np.zeros((n_steps, Q, 3))
    dyn = instance.dynamic_obstacles if len(instance.dynamic_obstacles) else np.zeros((0, 5))
    sta = instance.static_obstacles if len(instance.static_obstacles) else np.zeros((0, 3))
    depot = np.asarray(instance.depot, float)
    sta, dyn = np.ascontiguousarray(sta, dtype=np.float64), np.ascontiguousarray(dyn, dtype=np.float64)
    rec, steps, status, done_t, j_uav, j_obs = _simulate(wps, n_wp, depot, sta, dyn, launch, deadline, par, noise,
                                                         n_steps)
    min_sep, min_clear = swept_safety(rec, depot, sta, dyn, config.dt, config.depot_radius)
    t = np.arange(steps) * config.dt
    trajs = []
    for q in range(Q):
        if n_wp[q] == 0:
            trajs.append(None)
            continue
        st = rec[:, q, 9]
        # flying rows, plus the sample at which the UAV landed (recorded with status 1 on that step)
        sel = st == 1
        tr = {"t": t[sel] + config.dt}
        for c, name in enumerate(("x", "y", "z", "vx", "vy", "vz")):
            tr[name] = rec[sel, q, c]
        tr["leg"] = rec[sel, q, 6].astype(np.int32)
        tr["u_att"] = rec[sel, q, 7]
        tr["u_rep"] = rec[sel, q, 8]
        # prepend the launch state at the depot
        t_l = launch[q]
        for name in tr:
            first = {"t": t_l, "x": instance.depot[0], "y": instance.depot[1], "z": instance.depot[2],
                     "leg": 0}.get(name, 0.0)
            tr[name] = np.concatenate([[first], tr[name]]).astype(tr[name].dtype)
        trajs.append(tr)
    flagged = [q for q in range(Q) if status[q] in (0, 1, 3)]
    makespan = float(np.nanmax(done_t)) if (not flagged and np.isfinite(done_t).any()) else (
        0.0 if not np.any(n_wp) else float("inf"))
    return RFResult(trajs, float(j_uav), float(j_obs), float(min_sep), float(min_clear), makespan, flagged, done_t)
