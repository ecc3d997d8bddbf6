"""Route level: the visiting order of one UAV's targets (DESIGN §5.3).

Candidates come from the world model: the most probable route words under the UAV's mission word
(row of T_Msn→Rte; a mission word never demonstrated backs off to the most similar known one), each
turned into an order by visiting its letters in sequence, within a letter by nearest neighbour, by
the direction of flow from the previous to the next letter, or by nearest neighbour backwards from
the next letter (:func:`pipeline.inference.tours.letter_order`); plus (``generic``) the nearest-neighbour
order and the angular sweeps clockwise and counter-clockwise. The optional 2-opt polish (``polish``, an
ablation) proposes the chosen order's 2-opt improvement as one more candidate, flown only if the rule prefers
it.

Scoring (Eqs. likelihood_model … kl_expanded): J(o, w, a) = d_E(σ(a), w) + κ · max(0, c(a) − ĉ(w)) / ĉ(w)
over the route words w observed under the mission word (plus ∅ with J = τ), σ(a) the candidate's route
word, d_E the normalised edit distance, c = ω_L L + ω_T J_turn + ω_C J_cross (Eq. route_cost): L the tour
length, J_turn = Σ |heading change| at the targets, J_cross the number of crossings of the tour with
itself and with the other UAVs' routes (L counts the length inside obstacles inflated by d_min_obs
(1 + w_obs) times, the expert's treatment); ĉ(w) = ω_L·length(w) + ω_T·turn(w) from the expert's statistics.
"""
from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from pipeline.inference.belief import Belief, _score_rows, select
from pipeline.inference.config import RouteLevelConfig
from pipeline.inference.lexicon import Lexicon, Support, edit_distance_matrix
from pipeline.inference.mission import first_equal_rows, first_rows
from pipeline.inference.scene import Scene
from pipeline.inference.tours import (
    insertion_costs,
    insertions,
    nn_order,
    pad,
    route_costs,
    route_symbols,
    two_opt,
    word_orders,
)

__all__ = ["RouteResult", "RouteScorer", "WordSupport", "route_candidates", "choose_route"]


@dataclass(frozen=True, eq=False)
class RouteResult:
    order: np.ndarray        # flown order (the rule's choice; a polish candidate when ``polished``)
    word: str                # route word of the flown order
    word_id: int             # its world-model id (0 = unseen)
    delta: float             # Δ of the flown order
    surprise: float
    score: float
    cost: float
    parent: int              # mission-word id whose row was used (after back-off)
    table: dict              # one entry per candidate (columns of the route LevelRecord)
    polished: bool


@dataclass(frozen=True, eq=False)
class WordSupport:
    """The route words a UAV's mission word admits (its T_Msn→Rte row, after back-off) with what scoring reads."""

    support: Support
    c_hat: np.ndarray        # (k,) typical cost ω_L length + ω_T turn of each word
    seq: np.ndarray          # (k, w) its letter sequences (padded), lengths and sense codes
    len: np.ndarray
    sense: np.ndarray


class RouteScorer:
    """Costs, route words and beliefs of candidate orders on one scene. ``supports``: a dict kept across scorers
    of one planner (the route words under a mission word and their typical costs depend on the world model and
    the config only)."""

    def __init__(self, lex: Lexicon, scene: Scene, config: RouteLevelConfig,
                 supports: dict[int, WordSupport] | None = None):
        self.lex, self.scene, self.cfg = lex, scene, config
        self.eps = lex.wm.config.rotation_eps
        self._sup = {} if supports is None else supports

    @functools.cached_property
    def C(self) -> np.ndarray:
        """The obstacle-aware leg cost D + w_obs · O the orders are measured on."""
        return self.scene.leg_cost(self.cfg.w_obs)

    def symbols(self, orders) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Route words of orders (a list, or padded rows of equal length): padded letter sequences, lengths,
        sense codes."""
        o, n = _rows(orders)
        return route_symbols(self.scene.letters, self.scene.xy, o, n, self.eps)

    def costs(self, orders, others: list[np.ndarray] | tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """c = ω_L L + ω_T J_turn + ω_C J_cross (Eq. route_cost) of every order; ``others``: the other UAVs'
        routes (a list, or padded rows and their lengths)."""
        o, n = _rows(orders)
        if isinstance(others, tuple):
            oth, on = others
        else:
            oth, on = pad(others)
        c = self.cfg
        return route_costs(self.C, self.scene.xy, o, n, oth, on, c.w_len, c.w_turn, c.w_cross)

    def word(self, seq: np.ndarray, n: int, sense: int) -> str:
        return self.lex.route_word(seq[:n], sense)

    def support(self, mission_id: int, mask: int) -> WordSupport:
        key = mission_id or -int(mask) - 1        # an unseen word backs off by its own letters
        hit = self._sup.get(key)
        if hit is None:
            sup = self.lex.support("mission", "route", mission_id) if mission_id else self._backoff(mask)
            c_hat = (self.cfg.w_len * self.lex.stat("route", "length")[sup.ids]
                     + self.cfg.w_turn * self.lex.stat("route", "turn")[sup.ids])
            lex = self.lex
            hit = WordSupport(sup, c_hat, lex.route_seq[sup.ids], lex.route_len[sup.ids], lex.route_sense[sup.ids])
            self._sup[key] = hit
        return hit

    def _backoff(self, mask: int) -> Support:
        near = self.lex.nearest_mission(mask, exclude_empty=self.lex.wm.counts("mission", "route"))
        sup = self.lex.support("mission", "route", near)
        return Support(parent=sup.parent, requested=0, ids=sup.ids, log_p=sup.log_p, n=sup.n)

    def beliefs(self, ws: WordSupport, syms: tuple, costs: np.ndarray) -> tuple[Belief, np.ndarray]:
        """Beliefs of candidates with route words ``syms`` (from :meth:`symbols`) and costs (:func:`_route_beliefs`).
        Returns (belief, J)."""
        seq, slen, sense = syms
        cfg = self.cfg
        J, *b = _route_beliefs(seq, slen, sense, ws.seq, ws.len, ws.sense,
                               np.ascontiguousarray(costs, dtype=np.float64), ws.c_hat, ws.support.log_p, cfg.tau,
                               cfg.kappa, cfg.beta, cfg.cost_reference == "instance")
        return Belief(*b), J

    def insertions(self, ws: WordSupport, route: np.ndarray, lo: int, others: np.ndarray, olens: np.ndarray,
                   skip: int) -> tuple:
        """The route level of a new target (the scene's last node) in one kernel (:func:`_insertion_beliefs`):
        every order of ``route`` with it inserted at index lo..len, scored against ``ws``; ``others``: the fleet's
        padded routes (lengths ``olens``) of which row ``skip`` is this UAV's. Returns (orders, costs, symbols,
        belief, J)."""
        cfg, sc = self.cfg, self.scene
        orders, costs, seq, slen, sense, J, *b = _insertion_beliefs(
            route, sc.n, lo, sc.D, sc.O, float(cfg.w_obs), sc.xy, sc.letters, others, olens, skip, float(cfg.w_len),
            float(cfg.w_turn), float(cfg.w_cross), float(self.eps), ws.seq, ws.len, ws.sense, ws.c_hat,
            ws.support.log_p, float(cfg.tau), float(cfg.kappa), float(cfg.beta), cfg.cost_reference == "instance")
        return orders, costs, (seq, slen, sense), Belief(*b), J


@njit(cache=True)
def _route_beliefs(seq, slen, sense, wseq, wlen, wsense, costs, c_hat, log_p, tau, kappa, beta, instance):
    """J(o, w, a) = d_E(σ(a), w) + κ · max(0, c(a) − s ĉ(w)) / (s ĉ(w)) of every candidate against every route word
    of the support (column 0 = ∅, J = τ), scored by :func:`pipeline.inference.belief.score` -> (J, Belief arrays).
    Edit distances are computed once per distinct route word.

    s is ĉ "scaled to the observed instance" (DESIGN §5.3; 1 unless ``instance``): the factor that makes the
    cheapest candidate exactly typical, s = min_a c(a) / ĉ(w_a) with w_a the symbol nearest to a's own (smallest
    d_E). The expert's statistics of a symbol are averages over missions of every size and layout; s carries them to
    this instance, so that the cost excess measures a candidate against what this instance admits."""
    n, k = slen.shape[0], wlen.shape[0]
    J = np.empty((n, k + 1))
    J[:, 0] = tau
    if k:
        u, inv = _distinct_words(seq, slen, sense)        # candidates often share a route word
        du = edit_distance_matrix(seq[u], slen[u], sense[u], wseq, wlen, wsense)
        scale = 1.0
        if instance:
            lo, found = np.inf, False
            for i in range(n):
                row = inv[i]
                w = 0
                for j in range(1, k):
                    if du[row, j] < du[row, w]:
                        w = j
                r = costs[i] / c_hat[w]
                if np.isfinite(r) and r > 0 and r < lo:
                    lo, found = r, True
            if found:
                scale = lo
        for i in range(n):
            row = inv[i]
            for j in range(k):
                ch = c_hat[j] * scale
                J[i, j + 1] = du[row, j] + kappa * max(0.0, costs[i] - ch) / ch
    delta, surpr, mapi, mapm, novel = _score_rows(J, log_p, beta)
    return J, delta, surpr, mapi, mapm, novel


@njit(cache=True)
def _insertion_beliefs(route, node, lo, D, O, w_obs, xy, letters, others, olens, skip, w_len, w_turn, w_cross, eps,
                       wseq, wlen, wsense, c_hat, log_p, tau, kappa, beta, instance):
    """:func:`~pipeline.inference.tours.insertions` → their costs (:func:`~pipeline.inference.tours.insertion_costs`
    on C = D + w_obs·O, against every route of ``others`` but row ``skip``: :meth:`RouteScorer.costs`' values) →
    :func:`~pipeline.inference.tours.route_symbols` → :func:`_route_beliefs`, in one call."""
    orders = insertions(route, node, lo)
    lens = np.full(orders.shape[0], orders.shape[1], np.int64)
    costs = insertion_costs(D + w_obs * O, xy, route, node, lo, others, olens, skip, w_len, w_turn, w_cross)
    seq, slen, sense = route_symbols(letters, xy, orders, lens, eps)
    J, delta, surpr, mapi, mapm, novel = _route_beliefs(seq, slen, sense, wseq, wlen, wsense, costs, c_hat, log_p, tau,
                                                        kappa, beta, instance)
    return orders, costs, seq, slen, sense, J, delta, surpr, mapi, mapm, novel


@njit(cache=True)
def _distinct_words(seq, slen, sense):
    """Rows of the first candidate of every distinct route word, and each candidate's index into them (route words
    as :func:`~pipeline.inference.tours.route_symbols` pads them: -1 after the letters)."""
    n, w = seq.shape
    keys = np.empty((n, w + 2), np.uint64)
    for i in range(n):
        keys[i, 0] = slen[i]
        keys[i, 1] = sense[i]
        for t in range(w):
            keys[i, t + 2] = seq[i, t]
    rep = first_equal_rows(keys)
    first = np.empty(n, np.int64)
    slot = np.empty(n, np.int64)
    inv = np.empty(n, np.int64)
    k = 0
    for i in range(n):
        if rep[i] == i:
            slot[i] = k
            first[k] = i
            k += 1
        inv[i] = slot[rep[i]]
    return first[:k].copy(), inv


def _rows(orders):
    if isinstance(orders, np.ndarray) and orders.ndim == 2:
        return orders, np.full(len(orders), orders.shape[1], dtype=np.int64)
    return pad(orders)


def _sweeps(scene: Scene, group: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Targets by polar angle about the depot, starting after the largest angular gap: counter-clockwise and
    clockwise."""
    th = scene.theta[group]
    o = np.argsort(th, kind="stable")
    s = th[o]
    gap = np.empty(len(s))
    gap[:-1] = s[1:] - s[:-1]
    gap[-1] = s[0] + 2 * np.pi - s[-1]
    k = (int(np.argmax(gap)) + 1) % len(s)
    g = group[o]
    ccw = np.concatenate((g[k:], g[:k]))
    return ccw, ccw[::-1]


_MODE_TAGS = ("", ":flow", ":exit", ":nn-exit")     # letter_order's modes 0..3
_GENERIC = ("nn", "sweep:ccw", "sweep:cw")


def route_candidates(lex: Lexicon, scene: Scene, group: np.ndarray, sup: Support, config: RouteLevelConfig,
                     centres: np.ndarray) -> tuple[np.ndarray, Callable[[int], str]]:
    """Candidate orders of ``group`` (target ids) as rows, deduplicated (first occurrence kept), and the source of
    candidate j as a function of j (names are formed only when a table or the flown choice reads them)."""
    group = np.asarray(group, dtype=np.int64)
    C = scene.leg_cost(config.w_obs)          # nearest-neighbour steps avoid obstacle-crossing legs
    rows = []
    top = np.zeros(0, dtype=np.int64)
    if config.n_words and len(sup.ids):
        top = sup.ids[np.argsort(-sup.log_p[1:], kind="stable")[: config.n_words]]
        rows.append(word_orders(C, scene.xy, group, scene.letters[group], lex.route_seq[top], lex.route_len[top],
                                centres))
    if config.generic or not rows:
        rows.append(np.vstack([nn_order(C, group, 0), *_sweeps(scene, group)]))
    orders = np.vstack(rows)
    keep = first_rows(orders)
    n_word = 4 * len(top)

    def source(j: int) -> str:
        i = int(keep[j])
        return f"word:{int(top[i // 4])}{_MODE_TAGS[i % 4]}" if i < n_word else _GENERIC[i - n_word]
    return orders[keep], source


def choose_route(scorer: RouteScorer, group: np.ndarray, mission_id: int, mask: int, others: list[np.ndarray],
                 centres: np.ndarray, rule: str, uav: int = 0) -> RouteResult:
    """Route decision of one UAV given its mission word and the other UAVs' routes.

    With ``polish``, the 2-opt polish of the chosen order is one more candidate (source ``polish``), scored with
    the others (the instance scale of ĉ recomputed over all of them) and the rule applied again: the polished
    order is flown only if the rule prefers it, so what is flown is always what the rule chose."""
    cfg = scorer.cfg
    ws = scorer.support(mission_id, mask)
    orders, source = route_candidates(scorer.lex, scorer.scene, group, ws.support, cfg, centres)

    def decide(orders):
        costs = scorer.costs(orders, others)
        syms = scorer.symbols(orders)
        b, J = scorer.beliefs(ws, syms, costs)
        sc = b.delta + b.surprise if rule == "free_energy" else b.delta
        return costs, syms, b, J, sc, select(sc, costs, cfg.delta_tie)

    costs, syms, b, J, sc, i = decide(orders)
    n_first = len(orders)
    if cfg.polish and orders.shape[1] > 3:
        p = two_opt(scorer.C, orders[i])
        if not (orders == p).all(axis=1).any():
            first_choice = i
            orders = np.vstack([orders, p])
            costs, syms, b, J, sc, i = decide(orders)
            plain = source
            source = lambda j: plain(j) if j < n_first else f"polish:{plain(first_choice)}"  # noqa: E731
    seq, slen, sense = syms
    n = len(orders)
    table = {
        "uav_id": np.full(n, uav, dtype=np.int32), "candidate": np.arange(n, dtype=np.int32),
        "source": lambda: [source(j) for j in range(n)],
        "word": lambda: [scorer.word(seq[j], slen[j], sense[j]) for j in range(n)], "J": J.min(axis=1),
        "delta": b.delta, "surprise": b.surprise, "score": sc, "cost": costs, "q_map": b.map_mass,
        "q_novel": b.novel_mass, "selected": np.arange(n) == i}
    word = scorer.word(seq[i], slen[i], sense[i])
    return RouteResult(orders[i], word, scorer.lex.wm.symbol_id("route", word), float(b.delta[i]),
                       float(b.surprise[i]), float(sc[i]), float(costs[i]), ws.support.parent, table,
                       i >= n_first)
