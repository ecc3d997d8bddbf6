"""The paper's modified Q-learning baseline, trained on the same demonstrations (DESIGN §5.5).

Route level — tabular Q over a sequential construction: UAVs leave the depot one after the other; the
flying UAV picks its next target among the ``k`` nearest unvisited ones (by the expert's obstacle-aware
leg cost) or returns. State = (spatial letter of the current node (depot: its own value), heading sector of
the last leg (none at the depot), remaining-work bucket = targets served / the expected share N / Q̂, with
Q̂ the demonstrations' most frequent swarm size for the N bucket). Rewards are minus the expert's
objective increments over l_ref (leg cost; at a return the leg home and the UAV's workload term; a new
launch μ_launch), so an episode's return is −J/l_ref. Q is warm-started from the expert's transitions
(Q_E(s, a), the mean discounted return of the demonstrations after a in s, replayed through the same
encoding; pessimistic where the expert never acted; plus ``warm_start`` · π_E(a | s), its empirical
policy), then trained by ε-greedy episodes on training missions with an expert-agreement bonus
``agreement_bonus`` · π_E(a | s) added to the reward. Greedy at test time; a new target re-runs the greedy
construction on the instance plus the target.

Motion level — Q over (threat-distance bin, heading-error bin) × motion letters, the expert-agreement
term alone: the share of the expert's windows in that state that carry each letter (threat = the window's
smaller of d_obs_min and d_uav_min; heading error = the angle between the velocity and the direction to
the leg's waypoint at the window's start). Greedy: the state's most frequent letter, flown as the same
primitive (speed, repulsion gain) as the online planner's.

Storage: ``save``/``load`` as ``.npz`` (no pickle) with a JSON header.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import polars as pl

from pipeline.baselines.common import RouteBaseline, swarm_size_mode
from pipeline.config import check, param
from pipeline.expert.config import ExpertConfig
from pipeline.geometry import leg_costs
from pipeline.io import read_npz, write_npz
from pipeline.scenarios import MissionInstance, n_bucket

__all__ = ["QLearningConfig", "QLearningModel", "QLearningPlanner", "train", "motion_windows",
           "batched_motion_windows", "SEGMENT_COLUMNS", "FORMAT"]

FORMAT = "flyinf-qlearning-1"


@dataclass(frozen=True)
class QLearningConfig:
    k_nearest: int = param(5, ge=1, doc="actions: the k nearest unvisited targets, or return")
    heading_sectors: int = param(8, ge=1, doc="state: sectors of the last leg's heading")
    work_bins: int = param(5, ge=2, doc="state: buckets of targets served / expected share (last bucket open)")
    episodes: int = param(2000, ge=0, doc="ε-greedy training episodes (one training mission each)")
    alpha: float = param(0.01, gt=0, le=1, doc="learning rate")
    gamma: float = param(0.98, ge=0, le=1, doc="discount")
    epsilon: float = param(0.3, ge=0, le=1, doc="initial exploration rate (decays linearly to epsilon_min)")
    epsilon_min: float = param(0.02, ge=0, le=1, doc="final exploration rate")
    warm_start: float = param(20.0, ge=0, doc="weight of the expert's empirical policy in the initial Q")
    agreement_bonus: float = param(5.0, ge=0, doc="reward bonus × π_expert(a | s) during training")
    threat_bins: tuple[float, ...] = param((10.0, 20.0, 35.0, 50.0), doc="motion: threat-distance bin edges [m]")
    heading_bins: tuple[float, ...] = param((15.0, 45.0, 90.0), doc="motion: heading-error bin edges [deg]")
    seed: int = param(0, ge=0, doc="seed of the episodes")

    def __post_init__(self):
        check(self)


# --------------------------------------------------------------------------------------------- encoding
class _Encoder:
    def __init__(self, config: QLearningConfig, grid, q_mode: dict[int, int]):
        self.cfg, self.grid, self.q_mode = config, grid, q_mode
        self.L = grid.n_letters + 1  # + the depot
        self.H = config.heading_sectors + 1  # + no heading (at the depot)
        self.W = config.work_bins
        self.A = config.k_nearest + 1  # + return
        self.n_states = self.L * self.H * self.W

    def expected_share(self, n: int) -> float:
        return n / max(1, self.q_mode.get(int(n_bucket(n)), max(1, round(n / 10))))

    def state(self, letter: int, heading: int, served: int, share: float) -> int:
        w = min(self.W - 1, int(served / max(share, 1e-9) * (self.W - 1)))
        return (letter * self.H + heading) * self.W + w

    def heading(self, xy, a: int, b: int) -> int:
        if a == b:
            return self.H - 1
        d = xy[b] - xy[a]
        ang = math.atan2(d[1], d[0]) % (2 * math.pi)
        return min(self.cfg.heading_sectors - 1, int(ang / (2 * math.pi / self.cfg.heading_sectors)))


class _Mission:
    """Arrays of one instance for the construction."""

    def __init__(self, inst: MissionInstance, enc: _Encoder, ecfg: ExpertConfig):
        self.inst = inst
        self.D, self.C = leg_costs(inst, ecfg.mu_obs)
        self.xy = inst.nodes[:, :2]
        rel = self.xy[1:] - inst.depot[:2]
        self.letters = np.r_[enc.L - 1, enc.grid.letters(rel[:, 0], rel[:, 1])].astype(np.int64)
        self.n = inst.n_targets
        self.share = enc.expected_share(self.n)
        self.service_m = ecfg.service_s * inst.cruise_speed


def _candidates(C, cur: int, unvisited: np.ndarray, k: int) -> np.ndarray:
    idx = np.flatnonzero(unvisited)
    if len(idx) > k:
        part = np.argpartition(C[cur, idx], k - 1)[:k]
        idx = idx[part]
    return idx[np.argsort(C[cur, idx], kind="stable")]


def _allowed(cands: np.ndarray, cur: int, last_uav: bool, A: int) -> np.ndarray:
    ok = np.zeros(A, dtype=bool)
    ok[: len(cands)] = True
    # return: not from the depot, not while the last UAV still has targets left; forced when none are left
    ok[A - 1] = (cur != 0) and (len(cands) == 0 or not last_uav)
    return ok


def _exact_fleet(ok: np.ndarray, cur: int, n_left: int, n_started: int, n_fleet: int) -> np.ndarray:
    """The allowed actions when exactly ``n_fleet`` UAVs must fly: the current UAV must go home once the targets
    left are just enough to give each UAV not yet launched one (n_left <= n_fleet − n_started), and the policy
    chooses among the rest as usual (the last UAV already cannot return early)."""
    if cur != 0 and n_started < n_fleet and n_left <= n_fleet - n_started:
        ok = np.zeros_like(ok)
        ok[-1] = True
    return ok


def _rollout(
    m: _Mission,
    enc: _Encoder,
    ecfg: ExpertConfig,
    Q: np.ndarray,
    rng,
    eps: float,
    n_fleet: int,
    pi_e: np.ndarray | None = None,
    learn: tuple | None = None,
    exact: bool = False,
) -> tuple[list[list[int]], float]:
    """One construction; with ``learn`` = (alpha, gamma, bonus) the Q-learning update is applied in place.
    ``exact``: exactly ``n_fleet`` UAVs fly (see :func:`_exact_fleet`)."""
    unvisited = np.ones(m.n + 1, dtype=bool)
    unvisited[0] = False
    routes: list[list[int]] = [[]]
    cur, prev, L, served = 0, 0, 0.0, 0
    total = 0.0
    k = enc.cfg.k_nearest
    A = enc.A
    s = enc.state(m.letters[0], enc.H - 1, 0, m.share)
    cands = _candidates(m.C, cur, unvisited, k)
    ok = _allowed(cands, cur, len(routes) >= n_fleet, A)
    if exact:
        ok = _exact_fleet(ok, cur, int(unvisited.sum()), len(routes), n_fleet)
    while True:
        if rng is not None and rng.random() < eps:
            a = int(rng.choice(np.flatnonzero(ok)))
        else:
            qs = np.where(ok, Q[s], -np.inf)
            a = int(np.argmax(qs))
        done = False
        if a == A - 1:  # return to the depot
            W = L + m.D[cur, 0] + m.service_m * served
            r = -(m.C[cur, 0] + ecfg.mu_bal * W * W / ecfg.l_ref) / ecfg.l_ref
            if unvisited.any():
                r -= ecfg.mu_launch / ecfg.l_ref
                routes.append([])
                cur, prev, L, served = 0, 0, 0.0, 0
            else:
                done = True
        else:
            t = int(cands[a])
            r = -m.C[cur, t] / ecfg.l_ref
            L += m.D[cur, t]
            prev, cur = cur, t
            served += 1
            unvisited[t] = False
            routes[-1].append(t)
        total += r
        if done:
            s2, ok2 = None, None
        else:
            h = enc.heading(m.xy, prev, cur) if cur != 0 else enc.H - 1
            s2 = enc.state(m.letters[cur], h, served, m.share)
            cands2 = _candidates(m.C, cur, unvisited, k)
            ok2 = _allowed(cands2, cur, len(routes) >= n_fleet, A)
            if exact:
                ok2 = _exact_fleet(ok2, cur, int(unvisited.sum()), len(routes), n_fleet)
        if learn is not None:
            alpha, gamma, bonus = learn
            shaped = r + (bonus * pi_e[s, a] if pi_e is not None else 0.0)
            target = shaped if s2 is None else shaped + gamma * float(np.max(np.where(ok2, Q[s2], -np.inf)))
            Q[s, a] += alpha * (target - Q[s, a])
        if done:
            break
        s, cands, ok = s2, cands2, ok2
    return [r for r in routes if r], total


def _expert_policy(
    missions: Iterable[MissionInstance], routes_of: dict, enc: _Encoder, ecfg: ExpertConfig, gamma: float
) -> tuple[np.ndarray, np.ndarray, dict]:
    """The demonstrations replayed through the encoding: π_E(a | s) (empirical policy) and Q_E(s, a), the
    mean discounted return-to-go of the expert's episodes after taking a in s (same rewards as training).
    Steps whose next target is not among the k nearest unvisited are not representable: their reward
    still counts in the return, their transition is not recorded. One mission's arrays are alive at a time."""
    counts = np.zeros((enc.n_states, enc.A))
    gsum = np.zeros((enc.n_states, enc.A))
    used = skipped = 0
    k, A = enc.cfg.k_nearest, enc.A
    for inst in missions:
        m = _Mission(inst, enc, ecfg)
        unvisited = np.ones(m.n + 1, dtype=bool)
        unvisited[0] = False
        steps: list[tuple[int, int, float]] = []  # (state, action or -1, reward)
        routes = [r for r in routes_of[m.inst.mission_id] if len(r)]
        for ri, route in enumerate(routes):
            cur, prev, served, L = 0, 0, 0, 0.0
            for nxt in list(route) + [0]:
                h = enc.heading(m.xy, prev, cur) if cur != 0 else enc.H - 1
                st = enc.state(m.letters[cur], h, served, m.share)
                if nxt == 0:
                    a = A - 1
                    W = L + m.D[cur, 0] + m.service_m * served
                    r = -(m.C[cur, 0] + ecfg.mu_bal * W * W / ecfg.l_ref) / ecfg.l_ref
                    if ri < len(routes) - 1:
                        r -= ecfg.mu_launch / ecfg.l_ref
                else:
                    cands = _candidates(m.C, cur, unvisited, k)
                    hit = np.flatnonzero(cands == nxt)
                    a = int(hit[0]) if len(hit) else -1
                    r = -m.C[cur, nxt] / ecfg.l_ref
                    L += m.D[cur, nxt]
                    prev, cur = cur, int(nxt)
                    served += 1
                    unvisited[nxt] = False
                steps.append((st, a, r))
        g = 0.0
        for st, a, r in reversed(steps):
            g = r + gamma * g
            if a >= 0:
                counts[st, a] += 1
                gsum[st, a] += g
                used += 1
            else:
                skipped += 1
    tot = counts.sum(axis=1, keepdims=True)
    pi = np.divide(counts, tot, out=np.zeros_like(counts), where=tot > 0)
    q_e = np.divide(gsum, counts, out=np.full_like(gsum, np.nan), where=counts > 0)
    return pi, q_e, {"expert_steps": used, "expert_steps_not_representable": skipped}


# --------------------------------------------------------------------------------------------- motion table
def _motion_state(threat: np.ndarray, heading_err_deg: np.ndarray, config: QLearningConfig) -> np.ndarray:
    tb = np.searchsorted(np.asarray(config.threat_bins), threat, side="right")
    hb = np.searchsorted(np.asarray(config.heading_bins), heading_err_deg, side="right")
    return tb * (len(config.heading_bins) + 1) + hb


SEGMENT_COLUMNS = ("mission_or_flight_id", "uav_id", "leg", "t0", "d_obs_min", "d_uav_min", "letter")  # what it reads


def motion_windows(
    segments: pl.DataFrame,
    trajectories: pl.DataFrame,
    plans: pl.DataFrame,
    targets: pl.DataFrame,
    missions: pl.DataFrame,
) -> pl.DataFrame:
    """Threat distance and heading error at the start of every lettered expert window."""
    seg = (
        segments.filter(pl.col("letter").is_not_null())
        .with_columns(mission_id=pl.col("mission_or_flight_id").cast(pl.Int64))
        .select("mission_id", "uav_id", "leg", "t0", "d_obs_min", "d_uav_min", "letter")
    )
    tr = trajectories.filter(pl.col("planner") == "expert").select("mission_id", "uav_id", "t", "x", "y", "vx", "vy")
    seg = seg.sort("mission_id", "uav_id", "t0").join_asof(
        tr.sort("mission_id", "uav_id", "t"),
        left_on="t0",
        right_on="t",
        by=["mission_id", "uav_id"],
        strategy="nearest",
        check_sortedness=False,
    )
    wp = (
        plans.filter(pl.col("planner") == "expert")
        .join(targets, on=["mission_id", "target_id"])
        .select("mission_id", "uav_id", pl.col("seq").alias("leg"), pl.col("x").alias("gx"), pl.col("y").alias("gy"))
    )
    seg = seg.join(wp, on=["mission_id", "uav_id", "leg"], how="left").join(
        missions.select("mission_id", "depot_x", "depot_y"), on="mission_id", how="left"
    )
    seg = seg.with_columns(gx=pl.col("gx").fill_null(pl.col("depot_x")), gy=pl.col("gy").fill_null(pl.col("depot_y")))
    d = pl.arctan2(pl.col("vy"), pl.col("vx")) - pl.arctan2(pl.col("gy") - pl.col("y"), pl.col("gx") - pl.col("x"))
    return (
        seg.with_columns(
            threat=pl.min_horizontal("d_obs_min", "d_uav_min"),
            heading_err=(pl.arctan2(d.sin(), d.cos()).abs() * 180.0 / math.pi),
        )
        .select("threat", "heading_err", "letter")
        .drop_nulls()
    )


def batched_motion_windows(segment_batches: Iterable[pl.DataFrame], trajectories: pl.LazyFrame, plans: pl.DataFrame,
                           targets: pl.DataFrame, missions: pl.DataFrame) -> Iterator[pl.DataFrame]:
    """:func:`motion_windows` a batch of whole missions at a time (bounded memory): ``segment_batches`` as
    :func:`pipeline.batches.key_batches` gives them (in mission order), ``trajectories`` a lazy scan of which
    only each batch's mission-id range is collected (a pushed-down filter: the parts and row groups holding
    it). Concatenated, the batches are the rows, in order, of one call on the whole tables; :func:`train`
    takes them as they come."""
    for seg in segment_batches:
        ids = seg["mission_or_flight_id"].cast(pl.Int64, strict=False)
        in_batch = pl.col("mission_id").is_between(ids.min(), ids.max())
        tr = (trajectories.filter((pl.col("planner") == "expert") & in_batch)
              .select("mission_id", "planner", "uav_id", "t", "x", "y", "vx", "vy").collect())
        yield motion_windows(seg, tr, plans, targets, missions)


# --------------------------------------------------------------------------------------------- model
@dataclass(eq=False)
class QLearningModel:
    config: QLearningConfig
    q_route: np.ndarray  # (states, k + 1)
    pi_expert: np.ndarray  # (states, k + 1)
    q_motion: np.ndarray  # (threat bins × heading bins, letters of the GNG) expert-agreement shares
    q_mode: dict  # N bucket -> most frequent swarm size of the demonstrations
    k_theta: int
    k_r: int
    r_max: float
    ring_spacing: str
    summary: dict

    def save(self, path: str | Path) -> Path:
        header = {
            "format": FORMAT,
            "config": asdict(self.config),
            "q_mode": {str(k): v for k, v in self.q_mode.items()},
            "grid": [self.k_theta, self.k_r, self.r_max, self.ring_spacing],
            "summary": self.summary,
        }
        return write_npz(
            path,
            q_route=self.q_route,
            pi_expert=self.pi_expert,
            q_motion=self.q_motion,
            header=np.frombuffer(json.dumps(header, sort_keys=True).encode(), dtype=np.uint8),
        )

    @classmethod
    def load(cls, path: str | Path) -> QLearningModel:
        from pipeline.errors import SchemaError

        try:
            a = read_npz(path)
            header = json.loads(a["header"].tobytes().decode())
        except (OSError, KeyError, ValueError) as e:
            raise SchemaError(f"{path}: not a Q-learning model ({e}); rebuild it with `dvc repro qlearning`") from None
        if header.get("format") != FORMAT:
            raise SchemaError(
                f"{path}: format {header.get('format')!r}, this code reads {FORMAT}; rebuild it "
                "with `dvc repro qlearning`"
            )
        cfg = QLearningConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in header["config"].items()})
        kt, kr, rmax, sp = header["grid"]
        return cls(
            cfg,
            a["q_route"],
            a["pi_expert"],
            a["q_motion"],
            {int(k): v for k, v in header["q_mode"].items()},
            kt,
            kr,
            rmax,
            sp,
            header["summary"],
        )

    def grid(self):
        from pipeline.symbols.spatial import SpatialGrid

        return SpatialGrid(self.k_theta, self.k_r, self.r_max, self.ring_spacing)


def train(
    missions: Sequence[MissionInstance],
    routes_of: dict,
    windows: pl.DataFrame | Iterable[pl.DataFrame],
    wm,
    config: QLearningConfig,
    ecfg: ExpertConfig,
    rng: np.random.Generator,
) -> QLearningModel:
    """Q tables from the training demonstrations (``routes_of``: mission id -> expert routes; ``windows``:
    :func:`motion_windows`, or its batches as :func:`batched_motion_windows` yields them); ``wm`` gives the
    spatial grid, P(Q_used | N bucket) and the letter dictionary. Memory: one mission's arrays at a time, one
    batch of windows at a time."""
    t0 = time.perf_counter()
    grid = wm.config.grid()
    q_mode = swarm_size_mode(wm)
    enc = _Encoder(config, grid, q_mode)
    pi, q_e, info = _expert_policy(missions, routes_of, enc, ecfg, config.gamma)
    # warm start: the expert's returns where it acted, pessimistic elsewhere (below the state's worst seen
    # action, or below the worst seen return in unseen states), plus warm_start × π_E
    floor = float(np.nanmin(q_e)) if np.isfinite(q_e).any() else -1.0
    state_min = np.where(
        np.isfinite(q_e).any(axis=1), np.nanmin(np.where(np.isfinite(q_e), q_e, np.inf), axis=1), floor
    )
    Q = np.where(np.isfinite(q_e), q_e, (state_min - 1.0)[:, None]) + config.warm_start * pi
    returns = []
    for e in range(config.episodes):   # a drawn mission's arrays are built for its episode (bounded memory)
        m = _Mission(missions[int(rng.integers(0, len(missions)))], enc, ecfg)
        frac = e / max(1, config.episodes - 1)
        eps = config.epsilon + (config.epsilon_min - config.epsilon) * frac
        _, ret = _rollout(m, enc, ecfg, Q, rng, eps, m.inst.n_uavs, pi,
                          (config.alpha, config.gamma, config.agreement_bonus))
        returns.append(ret)
    # motion table: expert-agreement shares per (threat, heading-error) state
    n_ms = (len(config.threat_bins) + 1) * (len(config.heading_bins) + 1)
    K = wm.size("letter")
    qm = np.zeros((n_ms, K))
    n_windows = 0
    for batch in [windows] if isinstance(windows, pl.DataFrame) else windows:   # counts: exact in any batching
        if not batch.height:
            continue
        st = _motion_state(batch["threat"].to_numpy(), batch["heading_err"].to_numpy(), config)
        uniq, inv = np.unique(batch["letter"].to_numpy(), return_inverse=True)   # one lookup per distinct letter
        ids = np.array([wm.symbol_id("letter", int(x)) for x in uniq], dtype=np.int64)[inv.ravel()]
        np.add.at(qm, (st, ids), 1.0)
        n_windows += batch.height
    tot = qm.sum(axis=1, keepdims=True)
    qm = np.divide(qm, tot, out=np.zeros_like(qm), where=tot > 0)
    r = np.asarray(returns)
    summary = {
        **info,
        "missions": len(missions),
        "episodes": config.episodes,
        "states_seen": int((pi.sum(axis=1) > 0).sum()),
        "states": enc.n_states,
        "return_first_10pct": float(r[: max(1, len(r) // 10)].mean()) if len(r) else None,
        "return_last_10pct": float(r[-max(1, len(r) // 10) :].mean()) if len(r) else None,
        "motion_windows": n_windows,
    }
    # the wall time is logged, never saved: the table must be byte-identical run to run
    logging.getLogger(__name__).info("Q-learning trained in %.1f s", time.perf_counter() - t0)
    return QLearningModel(config, Q, pi, qm, q_mode, grid.k_theta, grid.k_r, grid.r_max, grid.spacing, summary)


# --------------------------------------------------------------------------------------------- planner
class QLearningPlanner(RouteBaseline):
    """Greedy Q-learning policy behind the planner protocol, with its motion level."""

    name = "qlearning"

    def __init__(self, model: QLearningModel, world_model=None, expert_config: ExpertConfig | None = None):
        super().__init__(expert_config)
        self.model = model
        self.enc = _Encoder(model.config, model.grid(), model.q_mode)
        self.motion = None
        if world_model is not None:
            from pipeline.inference.config import MotionLevelConfig
            from pipeline.inference.lexicon import Lexicon
            from pipeline.inference.motion import MotionLevel

            self.motion = MotionLevel(Lexicon(world_model), MotionLevelConfig(shield=False), "delta", None, None,
                                      self.field_config)
            self._fallback_letter = int(np.argmax(model.q_motion.sum(axis=0)))

    def solve(self, instance: MissionInstance, rng: np.random.Generator, n_uavs: int | None = None
              ) -> list[list[int]]:
        """The greedy policy's routes; ``n_uavs``: exactly that many UAVs fly (the state's expected share becomes
        N / n_uavs) — the comparison at equal swarm size."""
        m = _Mission(instance, self.enc, self.field_config)
        if n_uavs is None:
            routes, _ = _rollout(m, self.enc, self.field_config, self.model.q_route, None, 0.0, instance.n_uavs)
            return routes
        q = int(min(max(1, n_uavs), instance.n_uavs, instance.n_targets))
        m.share = instance.n_targets / q
        routes, _ = _rollout(m, self.enc, self.field_config, self.model.q_route, None, 0.0, q, exact=True)
        return routes

    def motion_step(self, ctx):
        if self.motion is None or not self.motion.available:
            return None
        from pipeline.control.decision import MotionChoice
        from pipeline.control.field import field_at

        x = np.asarray(ctx.x, dtype=np.float64)
        att, rep, _, _, clear, sep = field_at(
            x[:3],
            x[3:],
            np.asarray(ctx.goal, dtype=np.float64),
            float(ctx.t),
            ctx.static,
            ctx.dynamic,
            ctx.others[:, :3],
            ctx.others[:, 3:],
            ctx.depot,
            ctx.par,
        )
        g = np.asarray(ctx.goal) - x[:3]
        if math.hypot(x[3], x[4]) < 0.5:
            herr = 0.0
        else:
            d = math.atan2(x[4], x[3]) - math.atan2(g[1], g[0])
            herr = abs(math.atan2(math.sin(d), math.cos(d))) * 180.0 / math.pi
        s = int(_motion_state(np.array([min(clear, sep)]), np.array([herr]), self.model.config)[0])
        row = self.model.q_motion[s]
        letter = int(np.argmax(row)) if row.sum() > 0 else self._fallback_letter
        u = self.motion.command(letter, att, rep, ctx.par)
        return MotionChoice(
            letter,
            self.motion.words[letter],
            u,
            float(self.motion.speed[letter]),
            float(self.motion.gain[letter]),
            float("nan"),
            float("nan"),
            float("nan"),
            float("nan"),
            letter,
        )
