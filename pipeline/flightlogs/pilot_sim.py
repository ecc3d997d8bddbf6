"""Synthetic human-piloted indoor flights, written as AirData-format CSVs + manifest.yaml (labelled synthetic).

The arena is the paper's indoor set-up: a depot and ``n_targets`` fixed targets a few metres apart; each
experiment visits ``n_visited`` of them with ``n_uavs`` UAVs. The pilots divide the targets among themselves
by a rule the online planner does not use (DESIGN §5.6): whoever is free first claims the unclaimed target
nearest to where it is (now and then the second nearest: an occasional crossing), so the split and the orders
emerge from the pilots' positions and timing, not from angular sectors or a nearest-neighbour tour of a
given group. Their allocation goes to the manifest. Motion is human-like: uneven speed (an Ornstein-Uhlenbeck
speed factor), late braking that overshoots targets, hesitation (hover of random length, occasional mid-leg
slow-downs), lateral detours through a via point, heading wobble, and VIO-like drift (random walk) plus white
noise on the logged position and velocity. The noise-free flown state of every sample is the ground truth of
the motion the pilot flew (:func:`truth_table`): the stages read it only to score belief correction. All
randomness comes from the ``numpy.random.Generator`` passed in; the integrator is numba-compiled.
"""
from __future__ import annotations

from datetime import datetime, timedelta
from pathlib import Path

import numba
import numpy as np
import polars as pl
import pymap3d
import yaml

from pipeline.flightlogs.config import PilotSimConfig
from pipeline.io import atomic_path, write_text

__all__ = ["arena", "pilot_allocation", "simulate_uav", "to_airdata", "write_experiment", "generate", "truth_table"]

FT, MPH = 0.3048, 0.44704


def arena(config: PilotSimConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Depot (3,) at the arena centre and ``n_targets`` fixed targets (n, 3) at least 1 m apart."""
    depot = np.array([0.0, 0.0, 0.0])
    sep = 1.0
    pts: list[np.ndarray] = []
    for _ in range(100000):
        hw, hh = config.arena_w / 2 - 0.3, config.arena_h / 2 - 0.3
        p = rng.uniform([-hw, -hh], [hw, hh])
        if np.hypot(*p) >= 1.2 and all(np.hypot(*(p - q)) >= sep for q in pts):
            pts.append(p)
            if len(pts) == config.n_targets:
                break
    else:  # pragma: no cover - arena too small for the requested targets
        raise ValueError("pilot_sim: cannot place the targets 1 m apart; enlarge arena_w/arena_h")
    t = np.column_stack([np.array(pts), np.full(config.n_targets, config.altitude)])
    return depot, t


def pilot_allocation(depot: np.ndarray, targets: np.ndarray, chosen: np.ndarray, n_uavs: int,
                     rng: np.random.Generator, config: PilotSimConfig | None = None) -> list[list[int]]:
    """A pilot team's split and orders, claimed as they fly: the pilot free first (ties: lower index) claims
    the unclaimed target nearest to where it is — with probability ``p_not_nearest`` the second nearest —
    flies there (time = distance / cruise speed + a hover drawn in [hover_min_s, hover_max_s]) and claims
    again, until every chosen target is claimed. Target ids are 1-based; every pilot gets at least one."""
    config = config or PilotSimConfig()
    pos = [np.asarray(depot[:2], dtype=np.float64).copy() for _ in range(n_uavs)]
    free = np.arange(n_uavs) * 1e-6                    # launched in turn
    left = [int(c) for c in chosen]
    out: list[list[int]] = [[] for _ in range(n_uavs)]
    while left:
        waiting = [q for q in range(n_uavs) if not out[q]]
        q = waiting[0] if len(left) <= len(waiting) else int(np.argmin(free))
        d = np.array([np.hypot(*(targets[g, :2] - pos[q])) for g in left])
        order = np.argsort(d, kind="stable")
        j = int(order[1]) if len(left) > 1 and rng.random() < config.p_not_nearest else int(order[0])
        g = left.pop(j)
        out[q].append(g + 1)
        free[q] += d[j] / config.cruise_speed + rng.uniform(config.hover_min_s, config.hover_max_s)
        pos[q] = targets[g, :2].copy()
    return out


@numba.njit(cache=True)
def _fly(wps, hover, brake, via, dt, cruise, a_max, n_max, speed_noise, hover_noise, stall):
    """Integrate one pilot's flight through waypoints ``wps`` (k, 3); a ``via`` waypoint (a detour) is passed
    through within ``brake`` of it, without stopping. Returns (n, 6) pos+vel and the step count."""
    out = np.zeros((n_max, 6))
    p = wps[0].copy()
    v = np.zeros(3)
    k, n, hold, s = 1, 0, 0.0, 1.0
    settle = 0
    while n < n_max and k < wps.shape[0]:
        s += 0.05 * (1.0 - s) + speed_noise[n]          # OU speed factor: uneven speed
        if s < 0.35:
            s = 0.35
        if s > 1.6:
            s = 1.6
        d = wps[k] - p
        dist = np.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        vd = np.zeros(3)
        if via[k] and dist < brake[k]:                  # detour point passed: on to the next waypoint
            k += 1
            continue
        if hold > 0.0:                                  # hesitation / hover: small drift around the target
            hold -= dt
            vd = 0.8 * d + hover_noise[n]
            if hold <= 0.0:
                k += 1
        elif dist > brake[k]:                           # cruise toward the target (late braking -> overshoot)
            vd = d / dist * cruise * s * stall[n]
            settle = 0
        else:                                           # correct back onto the target
            vd = 0.9 * d
            settle += 1
            if dist < 0.08 or settle > 200:
                hold = hover[k]
        dv = vd - v
        nv = np.sqrt(dv[0] ** 2 + dv[1] ** 2 + dv[2] ** 2)
        if nv > a_max * dt:
            dv = dv / nv * a_max * dt
        v = v + dv
        p = p + v * dt
        out[n, :3] = p
        out[n, 3:] = v
        n += 1
    return out, n


@numba.njit(cache=True)
def _heading(course, hv):
    """The pilot turns the nose toward the course (first-order, when moving); holds it when hovering."""
    out = np.empty(course.shape[0])
    h = 0.0
    for i in range(course.shape[0]):
        if hv[i] > 0.15:
            d = (course[i] - h + np.pi) % (2 * np.pi) - np.pi
            h += 0.2 * d
        out[i] = h
    return out


def _with_detours(up: np.ndarray, waypoints: np.ndarray, config: PilotSimConfig, rng: np.random.Generator):
    """The flown waypoints: take-off point, the targets, back over the pad; each leg between them gets, with
    probability ``p_detour``, a via point beside its midpoint (a lateral offset of up to ``detour_m``).
    Returns (points (k, 3), is_via (k,))."""
    pts, via = [up], [False]
    for p in [*waypoints, up]:
        a = pts[-1]
        e = p[:2] - a[:2]
        n = float(np.hypot(*e))
        if n > 0.5 and rng.random() < config.p_detour:
            side = np.array([-e[1], e[0]]) / n * rng.uniform(-config.detour_m, config.detour_m)
            pts.append(np.r_[(a[:2] + p[:2]) / 2 + side, (a[2] + p[2]) / 2])
            via.append(True)
        pts.append(np.asarray(p, dtype=np.float64))
        via.append(False)
    return np.array(pts), np.array(via)


def simulate_uav(pad: np.ndarray, waypoints: np.ndarray, config: PilotSimConfig, rng: np.random.Generator) -> dict:
    """True and logged (VIO-like) trajectory of one UAV: take-off at ``pad``, ``waypoints`` (k, 3), back, land.
    ``true``/``true_vel``: the noise-free flown state; ``logged``/``vel``: what the log records."""
    dt = 1.0 / config.rate_hz
    up = pad + np.array([0.0, 0.0, config.altitude])
    mid, via_mid = _with_detours(up, waypoints, config, rng)
    wps = np.vstack([pad, mid, pad])
    via = np.r_[False, via_mid, False]
    target = ~via
    target[[0, 1, -2, -1]] = False
    hover = np.zeros(len(wps))
    hover[target] = rng.uniform(config.hover_min_s, config.hover_max_s, int(target.sum()))
    hover[1], hover[-2] = rng.uniform(0.5, 1.5, 2)
    hover[-1] = 1.0
    brake = np.full(len(wps), 0.05)
    brake[target] = rng.uniform(0.0, 0.25, int(target.sum()))   # pilots brake late: overshoot grows as brake -> 0
    brake[via] = 0.3
    length = np.sum(np.linalg.norm(np.diff(wps, axis=0), axis=1))
    n_max = int((3.0 * length / config.cruise_speed + hover.sum() + 60.0) * config.rate_hz)
    speed_noise = rng.normal(0.0, 0.04, n_max)
    hover_noise = rng.normal(0.0, 0.05, (n_max, 3))
    stall = np.ones(n_max)
    for _ in range(rng.poisson(len(waypoints) * 0.7)):     # mid-leg hesitations
        a = int(rng.integers(0, n_max))
        stall[a:a + int(rng.uniform(1.0, 2.5) * config.rate_hz)] = rng.uniform(0.1, 0.4)
    traj, n = _fly(wps, hover, brake, via, dt, config.cruise_speed, 1.0, n_max, speed_noise, hover_noise, stall)
    traj = traj[:n]
    n_fix = int(round(config.no_fix_s * config.rate_hz))
    pos = np.vstack([np.repeat(pad[None], n_fix, 0), traj[:, :3]])
    vel = np.vstack([np.zeros((n_fix, 3)), traj[:, 3:]])
    m = pos.shape[0]
    drift = np.cumsum(rng.normal(0.0, config.drift * np.sqrt(dt), (m, 3)), axis=0)
    drift[:, 2] *= 0.3
    logged = pos + drift + rng.normal(0.0, config.pos_noise, (m, 3))
    logged[:n_fix + 1] = pos[:n_fix + 1]
    vlog = vel + rng.normal(0.0, config.vel_noise, (m, 3))
    hv = np.hypot(vel[:, 0], vel[:, 1])
    course = np.arctan2(vel[:, 0], vel[:, 1])                # compass: clockwise from north
    wob = rng.normal(0.0, np.radians(config.heading_wobble_deg), m)
    heading = np.degrees(_heading(course, hv) + wob) % 360.0
    return {"t": np.arange(m) * dt, "true": pos, "true_vel": vel, "logged": logged, "vel": vlog, "heading": heading,
            "n_fix": n_fix}


def to_airdata(sim: dict, config: PilotSimConfig, units: str, start: datetime) -> pl.DataFrame:
    """AirData UAV CSV columns (header units imperial: feet/mph, or metric: meters/m/s)."""
    e, n, u = sim["logged"].T
    lat, lon, alt = pymap3d.enu2geodetic(e, n, u, config.origin_lat, config.origin_lon, config.origin_alt)
    nf = sim["n_fix"]
    lat[:nf] = 0.0
    lon[:nf] = 0.0
    lf, sf, lu, su = (FT, MPH, "feet", "mph") if units == "imperial" else (1.0, 1.0, "meters", "m/s")
    v = sim["vel"]
    ms = np.round(sim["t"] * 1000).astype(np.int64)
    dts = [(start + timedelta(milliseconds=int(x))).strftime("%Y-%m-%d %H:%M:%S") for x in ms[::10]]
    dt_col = np.repeat(np.array(dts), 10)[: ms.size]
    state = np.where(np.arange(ms.size) < nf, "Motors_Started",
                     np.where(sim["true"][:, 2] < 0.3 * config.altitude, "Assisted_Takeoff", "P-GPS"))
    r = lambda a, d: np.round(a, d)  # noqa: E731
    return pl.DataFrame({
        "time(millisecond)": ms, "datetime(utc)": dt_col, "latitude": lat, "longitude": lon,
        f"height_above_takeoff({lu})": r(u / lf, 4),
        f"altitude_above_seaLevel({lu})": r((u + config.origin_alt) / lf, 4),
        f"speed({su})": r(np.hypot(v[:, 0], v[:, 1]) / sf, 4), "satellites": np.where(np.arange(ms.size) < nf, 0, 14),
        f" xSpeed({su})": r(v[:, 1] / sf, 4), f" ySpeed({su})": r(v[:, 0] / sf, 4),
        f" zSpeed({su})": r(-v[:, 2] / sf, 4), " compass_heading(degrees)": r(sim["heading"], 1),
        "flycState": state, "message": pl.Series("message", [None] * ms.size, pl.Utf8)})


def write_experiment(folder: Path, e: int, depot, targets, chosen_alloc, sims, config: PilotSimConfig, units: str):
    folder.mkdir(parents=True, exist_ok=True)
    start = datetime(2025, 6, 2 + e, 10, 0, 0)
    flights = []
    for q, sim in enumerate(sims, start=1):
        name = f"uav{q}.csv"
        with atomic_path(folder / name, ".csv") as tmp:
            to_airdata(sim, config, units, start).write_csv(tmp, float_precision=None)
        flights.append({"file": name, "uav": q, "format": "airdata"})
    man = {
        "experiment": folder.name, "synthetic": True,
        "description": "SYNTHETIC human-piloted indoor flights generated by the pilot_sim stage (not real data)",
        "generator": "pipeline.flightlogs.pilot_sim", "seed": config.seed, "units": units,
        "origin": {"lat": config.origin_lat, "lon": config.origin_lon, "alt": config.origin_alt},
        "depot": {"x": float(depot[0]), "y": float(depot[1]), "z": float(depot[2])},
        "targets": [{"id": i + 1, "x": round(float(t[0]), 4), "y": round(float(t[1]), 4), "z": round(float(t[2]), 4)}
                    for i, t in enumerate(targets)],
        "flights": flights,
        "pilot_allocation": {q: seq for q, seq in enumerate(chosen_alloc, start=1)},
    }
    write_text(yaml.safe_dump(man, sort_keys=False), folder / "manifest.yaml")


def truth_table(experiment_id: str, sims: list[dict]) -> pl.DataFrame:
    """The ground truth of one experiment (table ``pilot_truth``): per UAV (1-based, as in the manifest) and
    logged sample, the log time and the noise-free flown position and velocity (arena ENU). What the pilot
    flew before the sensors added noise; read only to score belief correction."""
    parts = []
    for q, sim in enumerate(sims, start=1):
        ms = np.round(sim["t"] * 1000).astype(np.int64)       # the CSV's time(millisecond), exactly
        (x, y, z), (vx, vy, vz) = sim["true"].T, sim["true_vel"].T
        parts.append(pl.DataFrame({"experiment_id": experiment_id, "uav_id": np.full(ms.size, q, np.int32),
                                   "t": ms / 1000.0, "x": x, "y": y, "z": z, "vx": vx, "vy": vy, "vz": vz}))
    return pl.concat(parts)


def generate(config: PilotSimConfig, out: str | Path, rng: np.random.Generator,
             prefix: str = "pilot_sim/") -> tuple[list[Path], pl.DataFrame]:
    """Write ``cfg.n_experiments`` experiment folders under ``out``; returns them and the ground-truth table of
    every experiment (:func:`truth_table`; experiment ids ``prefix`` + folder name, as ingest names them)."""
    out = Path(out)
    depot, targets = arena(config, rng)
    folders, truth = [], []
    for e in range(config.n_experiments):
        chosen = np.sort(rng.choice(config.n_targets, config.n_visited, replace=False))
        alloc = pilot_allocation(depot, targets, chosen, config.n_uavs, rng, config)
        sims = []
        for q, seq in enumerate(alloc):
            off = (q - (config.n_uavs - 1) / 2) * 0.6                    # pads 0.6 m apart around the depot
            pad = depot + np.array([off, 0.0, 0.0])
            sims.append(simulate_uav(pad, targets[np.array(seq) - 1], config, rng))
        units = config.units if config.units != "mixed" else ("imperial", "metric")[e % 2]
        folder = out / f"exp{e + 1:02d}"
        write_experiment(folder, e, depot, targets, alloc, sims, config, units)
        folders.append(folder)
        truth.append(truth_table(f"{prefix}{folder.name}", sims))
    return folders, pl.concat(truth)
