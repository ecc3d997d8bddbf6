"""The online active-inference planner (paper Algorithm 1; DESIGN §5.3–§5.4).

``Planner(world_model, config).plan(instance)`` decides level by level — mission (swarm size and
allocation), then route (each UAV's order given its mission word), then the first motion decision of
every UAV — each by the abnormality rule of :mod:`pipeline.inference.belief` with its parent fixed.
``on_new_target`` inserts a target without re-running anything else: the mission level scores "add c*
to UAV q" for every UAV of the fleet (Eq. new_city_assignment), the route level every insertion index
of the chosen UAV's route (Eq. route_insertion). ``motion_step`` is one control-tick decision of the
motion level (used by :mod:`pipeline.control.simulator`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from pipeline.control.context import MotionContext
from pipeline.control.decision import Decision, Delta, LevelRecord, MotionChoice
from pipeline.control.field import field_params
from pipeline.control.filters import LagModel
from pipeline.expert.config import ExpertConfig
from pipeline.inference.belief import select, total_abnormality
from pipeline.inference.config import PlannerConfig
from pipeline.inference.lexicon import Lexicon
from pipeline.inference.mission import (
    MissionScorer,
    mission_candidates,
    q_candidates,
    score_allocations,
)
from pipeline.inference.motion import MotionLevel
from pipeline.inference.route import RouteScorer, choose_route
from pipeline.inference.scene import Scene, letter_centres
from pipeline.inference.tours import pad
from pipeline.scenarios import MissionInstance
from pipeline.worldmodel import WorldModel

__all__ = ["Planner", "PlanDecision"]


@dataclass(eq=False, kw_only=True)
class PlanDecision(Decision):
    """The proposed planner's :class:`~pipeline.control.decision.Decision`: also its mission and route words and
    the scene it decided on (what ``on_new_target`` extends)."""

    mission_words: list[str]         # per fleet UAV ("" when not flown)
    route_words: list[str]
    scene: Scene = field(repr=False)
    masks: np.ndarray = field(repr=False)          # (n_uavs,) letter bitmask of each UAV's mission word
    mission_ids: np.ndarray = field(repr=False)    # (n_uavs,) world-model ids (0 unseen / not flown)
    context: int = 0


class Planner:
    """Online planner over one world model. ``plan``, ``on_new_target`` and ``motion_step`` are the API."""

    def __init__(self, world_model: WorldModel, config: PlannerConfig | None = None,
                 field_config: ExpertConfig | None = None):
        self.wm = world_model
        self.config = config or PlannerConfig()
        # the RF field its motion primitives command (the stages pass params.yaml's expert.planner)
        self.field = field_config or ExpertConfig()
        self.lex = Lexicon(world_model)
        self.centres = letter_centres(self.lex.grid)
        self._route_supports: dict = {}      # scorer caches kept across decisions (RouteScorer, MissionScorer)
        self._contexts: dict = {}
        fc = self.config.filter
        self.model = LagModel(fc.tau_v, fc.q_acc)
        P0 = np.diag([fc.init_pos_sigma ** 2] * 3 + [fc.init_vel_sigma ** 2] * 3)
        self.motion = MotionLevel(self.lex, self.config.motion, self.config.rule, self.model, P0, self.field)

    # ----------------------------------------------------------------------------------------- plan
    def plan(self, instance: MissionInstance, rng: np.random.Generator | None = None) -> PlanDecision:
        """Mission, route and first motion decision for ``instance`` (deterministic; ``rng`` is accepted
        for the planner protocol and unused)."""
        t0 = time.perf_counter()
        cfg = self.config
        if instance.n_targets == 0:
            raise ValueError("mission has no targets: nothing to plan")
        scene = Scene.build(instance, self.lex.grid)
        qs = q_candidates(self.lex, instance.n_targets, cfg.mission, instance.n_uavs)
        allocs = mission_candidates(self.lex, scene, cfg.mission, qs, self.centres)
        m = score_allocations(self.lex, scene, allocs, cfg.mission, cfg.rule, self._contexts)
        groups = list(m.allocation.groups)
        # fleet slots: flying UAVs by the polar angle of their targets' centroid (as the expert orders them)
        ang = [float(np.arctan2(*scene.xy[g].mean(0)[::-1])) for g in groups]
        slot = np.argsort(ang, kind="stable")
        n_fleet = instance.n_uavs
        masks = np.zeros(n_fleet, dtype=np.uint64)
        mids = np.zeros(n_fleet, dtype=np.int64)
        masks[: len(groups)] = m.masks[slot]
        mids[: len(groups)] = m.word_ids[slot]
        groups = [groups[i] for i in slot]
        routes, route_ids, rwords, tables, rd, rs = self._routes(scene, groups, masks, mids)
        routes += [[] for _ in range(n_fleet - len(routes))]
        d = self._decision(instance, scene, routes, masks, mids, route_ids, rwords, m.context,
                           LevelRecord("mission", m.table, m.delta, m.surprise),
                           LevelRecord("route", tables, float(np.mean(rd)), float(np.mean(rs))), t0)
        return d

    def _routes(self, scene, groups, masks, mids):
        scorer = RouteScorer(self.lex, scene, self.config.route, self._route_supports)
        provisional = [g for g in groups]
        out, rids, rwords, tables, ds, ss = [], [], [], [], [], []
        for q, g in enumerate(groups):
            others = out + provisional[q + 1:]
            r = choose_route(scorer, g, int(mids[q]), int(masks[q]), others, self.centres, self.config.rule, uav=q)
            out.append(r.order)
            rids.append(r.word_id)
            rwords.append(r.word)
            tables.append(r.table)
            ds.append(r.delta)
            ss.append(r.surprise)
        return [o.tolist() for o in out], rids, rwords, tables, ds, ss

    def _decision(self, instance, scene, routes, masks, mids, route_ids, rwords, context, mrec, rrec, t0,
                  motion: LevelRecord | None = None, words: list[str] | None = None) -> PlanDecision:
        n_fleet = instance.n_uavs
        rid = np.zeros(n_fleet, dtype=np.int64)
        rid[: len(route_ids)] = route_ids
        if words is None:
            words = [self.lex.mission_word(int(masks[q])) if routes[q] else "" for q in range(n_fleet)]
        rw = list(rwords) + [""] * (n_fleet - len(rwords))
        records = {"mission": mrec, "route": rrec}
        d = PlanDecision(routes=routes, records=records, delta=Delta(mission=mrec.delta, route=rrec.delta),
                         instance=instance, mission_words=words, route_words=rw, latency_s=0.0, planner="proposed",
                         scene=scene, masks=masks, mission_ids=mids, route_ids=rid, context=context)
        if motion is None:
            motion = self.motion.initial_record(d)
        records["motion"] = motion
        levels = {"mission": mrec.delta, "route": rrec.delta, "motion": motion.delta}
        d.delta = Delta(**levels, total=total_abnormality(levels, self.config.lambdas))
        d.latency_s = time.perf_counter() - t0
        return d

    # ----------------------------------------------------------------------------------------- new target
    def on_new_target(self, decision: PlanDecision, instance: MissionInstance, target_xyz,
                      visited: list[int] | None = None) -> PlanDecision:
        """Insert one new target (id N+1) into ``decision`` (Eqs. new_city_assignment, route_insertion).

        ``visited[q]``: targets UAV q has already visited (insertion only after them; default none).
        Only the chosen UAV's route changes, by the one insertion: the mission level picks the UAV
        (:meth:`_insert_mission`), the route level the insertion index (:meth:`_insert_route`)."""
        t0 = time.perf_counter()
        if decision.instance.n_targets != instance.n_targets:
            raise ValueError(f"on_new_target: decision has {decision.instance.n_targets} targets, instance "
                             f"{instance.n_targets}")
        inst2 = instance.add_target(target_xyz)
        scene = decision.scene.with_target(inst2, self.lex.grid)
        n_fleet = len(decision.routes)
        visited = [0] * n_fleet if visited is None else list(visited)
        padded = pad(decision.routes)
        ms = MissionScorer(self.lex, scene, self.config.mission, self._contexts)
        u, swarm_size, mrec = self._insert_mission(decision, scene, ms, padded, visited)
        masks = decision.masks.copy()
        masks[u] |= self._letter_bit(scene)
        mids = decision.mission_ids.copy()
        mids[u] = self.lex.mission_id(int(masks[u]))
        order, rword, rrec = self._insert_route(scene, np.asarray(decision.routes[u], dtype=np.int64), padded, u,
                                                int(mids[u]), int(masks[u]), visited[u])
        new_routes = [list(r) for r in decision.routes]
        new_routes[u] = order.tolist()
        rids = decision.route_ids.copy()
        rids[u] = self.wm.symbol_id("route", rword)
        rwords = list(decision.route_words)
        rwords[u] = rword
        words = list(decision.mission_words)
        words[u] = self.lex.mission_word(int(masks[u]))
        return self._decision(inst2, scene, new_routes, masks, mids, rids, rwords, ms.context(swarm_size), mrec,
                              rrec, t0, motion=decision.records["motion"], words=words)

    @staticmethod
    def _letter_bit(scene: Scene) -> np.uint64:
        """The mission-word bit of the new target's spatial letter (the new target is the scene's last node)."""
        return np.uint64(1) << np.uint64(scene.letters[scene.n])

    def _insert_mission(self, decision: PlanDecision, scene: Scene, ms: MissionScorer,
                        padded: tuple[np.ndarray, np.ndarray], visited: list[int]) -> tuple[int, int, LevelRecord]:
        """Mission level of a new target: "add it to UAV q" for every UAV of the fleet (``padded`` routes), each at
        its cheapest insertion after what it has visited; returns (the chosen UAV, its swarm size, the level's
        record)."""
        cfg = self.config
        R, lens = padded
        n_fleet = len(lens)
        bit = self._letter_bit(scene)
        qsz, delta, surpr, cost, insert_at = ms.insertions(R, lens, np.asarray(visited, dtype=np.int64),
                                                           decision.masks, bit)
        sc = delta + surpr if cfg.rule == "free_energy" else delta
        u = select(sc, cost, cfg.mission.delta_tie)
        old_masks = decision.masks.copy()
        ids = lambda: np.arange(n_fleet, dtype=np.int32)  # noqa: E731   (columns formed when the table is read)
        table = {"candidate": ids, "uav_id": ids,
                 "word": lambda: [self.lex.mission_word(int(old_masks[q] | bit)) for q in range(n_fleet)],
                 "q_used": lambda: qsz.astype(np.int32), "delta": delta, "surprise": surpr, "score": sc,
                 "cost": cost, "insert_at": lambda: insert_at.astype(np.int32),
                 "selected": lambda: np.arange(n_fleet) == u}
        return u, int(qsz[u]), LevelRecord("mission", table, float(delta[u]), float(surpr[u]))

    def _insert_route(self, scene: Scene, route: np.ndarray, padded: tuple[np.ndarray, np.ndarray], u: int,
                      mission_id: int, mask: int, n_visited: int) -> tuple[np.ndarray, str, LevelRecord]:
        """Route level of a new target: every insertion index of UAV u's remaining ``route``; returns (the chosen
        order, its route word, the level's record)."""
        cfg = self.config
        rsc = RouteScorer(self.lex, scene, cfg.route, self._route_supports)
        lo = min(n_visited, len(route))
        n = len(route) + 1 - lo
        orders, costs, syms, b, J = rsc.insertions(rsc.support(mission_id, mask), route, lo, *padded, skip=u)
        rs = b.delta + b.surprise if cfg.rule == "free_energy" else b.delta
        i = select(rs, costs, cfg.route.delta_tie)
        table = {"uav_id": lambda: np.full(n, u, dtype=np.int32), "candidate": lambda: np.arange(n, dtype=np.int32),
                 "insert_at": lambda: np.arange(lo, lo + n, dtype=np.int32),
                 "word": lambda: [rsc.word(syms[0][j], syms[1][j], syms[2][j]) for j in range(n)],
                 "J": lambda: J.min(axis=1), "delta": b.delta, "surprise": b.surprise, "score": rs, "cost": costs,
                 "q_map": b.map_mass, "q_novel": b.novel_mass, "selected": lambda: np.arange(n) == i}
        rword = rsc.word(syms[0][i], syms[1][i], syms[2][i])
        return orders[i], rword, LevelRecord("route", table, float(b.delta[i]), float(b.surprise[i]))

    # ----------------------------------------------------------------------------------------- motion
    def motion_step(self, ctx: MotionContext) -> MotionChoice | None:
        """One motion-level decision for one UAV (DESIGN §5.4); None when the motion level is off (the
        simulator then flies its fallback control)."""
        if not self.config.motion.enabled:
            return None
        return self.motion.step(ctx)

    def field_params(self, instance: MissionInstance) -> np.ndarray:
        """The attractive/repulsive field its motion primitives use on ``instance`` (the expert's RF gains)."""
        return field_params(instance, self.field)
