"""The paper's claims, each stated once as the paper states it, with the measured figures and a verdict computed
from this run's outputs (a comparison of both 95 % intervals where the paper compares); then the claims beyond the
paper. No verdict is written by hand: a claim whose data the run lacks is "not measurable" (``held = None``).

Every claim is a function of :class:`ClaimInputs` (the parsed evaluation files), so a test can change one claim's
input and watch its verdict flip (tests/evaluation/test_claims.py)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from pipeline.evaluation.summary import Headline

__all__ = ["Claim", "ClaimInputs", "CLAIMS", "claims", "ci_text", "lower", "fmt"]


@dataclass(frozen=True)
class Claim:
    """One claim and its verdict, as the report shows it."""

    text: str  # the claim, with its test (written by code: Markdown)
    paper: str  # what the paper says (written by code: Markdown)
    measured: str  # what was measured (plain text: escaped for Markdown)
    held: bool | None  # None: not measurable here
    beyond: bool = False  # a claim beyond the paper's


def fmt(x, digits: int = 3) -> str:
    """A measured number as the report prints it: "–" when missing, thousands separated, ``digits`` decimals below
    1,000."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    if isinstance(x, (int,)) and not isinstance(x, bool):
        return f"{x:,}"
    return f"{x:.{digits}f}" if abs(x) < 1000 else f"{x:,.0f}"


@dataclass(frozen=True)
class ClaimInputs:
    """What the claims read: reports/eval/{compare,summary,headline,ablations,belief,real}.json and the latencies."""

    compare: dict = field(default_factory=dict)      # {"planners": {name: {metric: ci}}, "new_target": {...}}
    summary: dict = field(default_factory=dict)      # by-N tables
    headline: Headline = field(default_factory=Headline)   # the proposed planner against each baseline
    ablations: dict = field(default_factory=dict)    # variants, equal_fleet, targets
    belief: dict = field(default_factory=dict)       # belief.json (headline, order, experiments)
    real: dict = field(default_factory=dict)         # real.json (headline, experiments)
    latency: dict = field(default_factory=dict)      # reports/timings/latency.json (absent: not measured here)
    filters: tuple = ("ekf", "pf")

    def __post_init__(self):
        if isinstance(self.headline, dict):           # as read from reports/eval/headline.json
            object.__setattr__(self, "headline", Headline.from_json(self.headline))

    def stat(self, planner: str, metric: str) -> dict | None:
        r = self.compare.get("planners", {}).get(planner, {}).get(metric)
        return r if r and r.get("mean") is not None and r.get("n") else None


def ci_text(r: dict | None, digits: int = 3, unit: str = "") -> str:
    if not r:
        return "–"
    return f"{fmt(r['mean'], digits)}{unit} [{fmt(r['ci_lo'], digits)}, {fmt(r['ci_hi'], digits)}]"


def lower(a: dict | None, b: dict | None) -> bool | None:
    """a is lower than b with both 95 % intervals apart (a's upper bound below b's lower bound); None if either
    is missing."""
    if not a or not b or a.get("ci_hi") is None or b.get("ci_lo") is None:
        return None
    return a["ci_hi"] < b["ci_lo"]


def _all(*v):
    """True if all are True, False if any is False, else None (a part not measurable)."""
    return False if any(x is False for x in v) else (None if any(x is None for x in v) else True)


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.0f} %"


# ------------------------------------------------------------------------------------------- the paper's claims
def closer_to_expert(i: ClaimInputs) -> Claim:
    a, b = i.stat("proposed", "division_ari"), i.stat("qlearning", "division_ari")
    c, d = i.stat("proposed", "order_tau_undirected"), i.stat("qlearning", "order_tau_undirected")
    return Claim("Closer to the expert than Q-learning in mission division and route order (higher ARI and "
                 "undirected Kendall τ, intervals apart)",
                 "the proposed planner's divisions and orders follow the expert's more closely than Q-learning's",
                 f"division ARI: proposed {ci_text(a)}, Q-learning {ci_text(b)}; order τ: proposed {ci_text(c)}, "
                 f"Q-learning {ci_text(d)}", _all(lower(b, a), lower(d, c)))


def smoother(i: ClaimInputs) -> Claim:
    f = i.filters[0]
    a, b = i.stat(f"proposed/{f}", "heading_rate"), i.stat(f"qlearning/{f}", "heading_rate")
    c, d = i.stat(f"proposed/{f}", "jerk"), i.stat(f"qlearning/{f}", "jerk")
    return Claim("Smoother flights than Q-learning: lower heading-change rate and RMS jerk (closed loop, intervals "
                 "apart)", "the proposed planner's trajectories are smoother than Q-learning's oscillatory ones",
                 f"heading rate [rad/s]: proposed {ci_text(a)}, Q-learning {ci_text(b)}; jerk [m/s³]: proposed "
                 f"{ci_text(c)}, Q-learning {ci_text(d)}", _all(lower(a, b), lower(c, d)))


def faster_shorter(i: ClaimInputs) -> Claim:
    f = i.filters[0]
    a, b = i.stat(f"proposed/{f}", "makespan"), i.stat(f"qlearning/{f}", "makespan")
    c, d = i.stat("proposed", "distance"), i.stat("qlearning", "distance")
    qa, qb = i.stat("proposed", "n_uavs"), i.stat("qlearning", "n_uavs")
    return Claim("Lower completion time (closed loop) and distance (plan) than Q-learning, each planner with its own "
                 "swarm size (intervals apart)",
                 "the proposed planner outperforms modified Q-learning in completion time and distance",
                 f"completion [s]: proposed {ci_text(a, 1)}, Q-learning {ci_text(b, 1)}; distance [m]: proposed "
                 f"{ci_text(c, 0)}, Q-learning {ci_text(d, 0)}; UAVs flown: proposed {ci_text(qa, 2)}, Q-learning "
                 f"{ci_text(qb, 2)} (different swarm sizes: see the next claim)", _all(lower(a, b), lower(c, d)))


def equal_fleet(i: ClaimInputs) -> Claim:
    e = i.ablations.get("equal_fleet", {})
    a, b = e.get("completion_proposed"), e.get("completion_qlearning")
    c, d = e.get("distance_proposed"), e.get("distance_qlearning")
    ok = bool(e.get("missions"))
    return Claim("Lower completion time and distance than Q-learning at equal swarm size: Q-learning forced to the "
                 "proposed planner's number of UAVs on every test mission (plan level: nominal completion time)",
                 "the proposed planner outperforms modified Q-learning in completion time and distance",
                 (f"{e.get('missions')} missions, {fmt(e.get('uavs_proposed'), 2)} UAVs each: completion [s] "
                  f"proposed {ci_text(a, 1)}, Q-learning {ci_text(b, 1)}; distance [m] proposed {ci_text(c, 0)}, "
                  f"Q-learning {ci_text(d, 0)}") if ok else "not run (stage `ablations`)",
                 _all(lower(a, b), lower(c, d)) if ok else None)


def pf_better(i: ClaimInputs) -> Claim:
    a, b = i.stat("proposed/pf", "rmse_est"), i.stat("proposed/ekf", "rmse_est")
    return Claim("The particle filter estimates position better than the EKF (lower RMSE, intervals apart; the "
                 "default Gaussian sensor noise)", "the PF corrects the motion better than the EKF",
                 f"RMSE [m]: PF {ci_text(a, 2)}, EKF {ci_text(b, 2)}, raw sensor "
                 f"{ci_text(i.stat('proposed/ekf', 'rmse_raw'), 2)} (under Student-t noise the PF wins: "
                 "tests/control/test_filters.py)", lower(a, b))


def swarm_adapts(i: ClaimInputs) -> Claim:
    rows = [r for r in i.summary.get("swarm_size", {}).get("by_n", []) if r.get("proposed") is not None]
    if len(rows) < 2:
        return Claim("The inferred swarm size grows with N", "swarm size adapts to the number of targets",
                     "fewer than two N buckets", None)
    q = [r["proposed"] for r in rows]
    mono = all(b >= a - 1e-9 for a, b in zip(q, q[1:]))
    first, last = rows[0], rows[-1]
    apart = last["proposed_lo"] > first["proposed_hi"]
    return Claim("The inferred swarm size grows with N: non-decreasing over the N buckets, the largest bucket's "
                 "interval above the smallest's", "swarm size adapts to the number of targets",
                 "mean UAVs by N bucket: " + ", ".join(f"N{r['N']} {fmt(r['proposed'], 2)}" for r in rows),
                 mono and apart)


def _real_rows(i: ClaimInputs) -> list[dict]:
    return i.real.get("experiments", [])


def real_division_completion(i: ClaimInputs) -> Claim:
    rows = _real_rows(i)
    div = [e for e in rows if e.get("division") is not None]
    com = [e for e in rows if e.get("completion") is not None]
    kind = _kinds(rows)
    measured = ("; ".join(f"{e['experiment_id']}: division {_pct(e.get('division'))}, completion "
                          f"{_pct(e.get('completion'))}" for e in rows) + f" ({kind})") if rows else "no experiments"
    held = None if not div or not com else all(e["division"] >= 1.0 for e in div) and all(
        e["completion"] >= 1.0 for e in com)
    return Claim("Mission division and mission completion are 100 % in every real experiment",
                 "100 % mission-division and completion success in every real experiment", measured, held)


def _kinds(rows) -> str:
    s = sum(1 for e in rows if e.get("synthetic"))
    return f"{s} synthetic pilot_sim, {len(rows) - s} real" if rows else ""


def real_improve(i: ClaimInputs) -> Claim:
    order = [e for e in i.belief.get("order", [])]
    rows = {e["experiment_id"]: e for e in _real_rows(i)}
    seq = [rows[x] for x in order if x in rows]
    parts = []
    verdicts = []
    for lvl in ("route", "motion"):
        v = [e.get(lvl) for e in seq if e.get(lvl) is not None]
        parts.append(f"{lvl}: " + " → ".join(_pct(x) for x in v) if v else f"{lvl}: n/a")
        verdicts.append(None if len(v) < 2 else (all(b >= a for a, b in zip(v, v[1:])) and v[-1] > v[0]))
    return Claim("Route and motion success improve across the experiments in chronological order (non-decreasing, "
                 "the last above the first)", "route and motion success improve across experiments",
                 "; ".join(parts) + (f" ({_kinds(seq)})" if seq else ""), _all(*verdicts))


def delta_rises_settles(i: ClaimInputs) -> Claim:
    n = i.compare.get("new_target", {})
    rise, settled = n.get("decision_rise"), n.get("flight_settled")
    post = n.get("flight_rise")
    if not rise or not rise.get("n") or not settled or not settled.get("n"):
        return Claim("Δ rises at a new target and settles", "abnormality rises when a new target appears, then "
                     "settles", "no mission with a new target", None)
    rises = rise["ci_lo"] > 0
    settles = settled["ci_lo"] <= 0 <= settled["ci_hi"] or settled["ci_hi"] < 0
    return Claim("Δ rises at a new target (the plan's Δ_total after the insertion above before it, interval above 0) "
                 "and settles (the flight's motion Δ 30–90 s after the event back at its level of the 30 s before: "
                 "the difference's interval contains 0 or lies below it)",
                 "abnormality rises when a new target appears, then settles",
                 f"decision Δ_total {fmt(n['decision_before']['mean'], 2)} → {fmt(n['decision_after']['mean'], 2)} "
                 f"(rise {ci_text(rise, 2)}, {rise['n']} missions); flight motion Δ: just after − before "
                 f"{ci_text(post, 2)}, 30–90 s after − before {ci_text(settled, 2)} ({settled['n']} flights)",
                 rises and settles)


def belief_corrects(i: ClaimInputs) -> Claim:
    b = i.belief.get("headline", {})
    share, nt = b.get("corrected_better_share"), b.get("n_experiments_truth") or 0
    return Claim("Belief correction lowers the letter error in every experiment: the corrected belief is closer to "
                 "the ground truth than the observed letter",
                 "the learned world model corrects symbolic predictions under noisy observations",
                 (f"against the truth: corrected {_pct(b.get('truth_corrected_error'))} wrong, observed "
                  f"{_pct(b.get('truth_observed_error'))}; better in {_pct(share)} of {nt} experiments with a ground "
                  "truth (synthetic)") if nt else
                 "no experiment has a ground truth (the corrected belief cannot be scored on real logs)",
                 None if share is None or not nt else share >= 1.0)


def forecast_beats_prior(i: ClaimInputs) -> Claim:
    b = i.belief.get("headline", {})
    pe, fe = b.get("prior_error"), b.get("forecast_error")
    return Claim("The filter's one-step forecast beats the prior prediction argmax T[ℓ_t-1] (no peeking; against the "
                 "observed letter)", "prediction improves once the belief is corrected",
                 f"forecast error {_pct(fe)} vs prior {_pct(pe)}", None if pe is None or fe is None else fe < pe)


def unseen_layouts(i: ClaimInputs) -> Claim:
    u = i.real.get("headline", {}).get("unseen_completion")
    return Claim("Missions on unseen target layouts (targets rotated and moved radially) are completed in every "
                 "experiment", "the planner adapts to unseen layouts",
                 f"completion on moved layouts {_pct(u)} ({_kinds(_real_rows(i))})", None if u is None else u >= 1.0)


def path_prediction(i: ClaimInputs) -> Claim:
    h = i.real.get("headline", {})
    r, rc = h.get("path_rmse_m"), h.get("path_rmse_cv_m")
    return Claim("Local paths predicted from the forecast motion primitives are closer to the flown path than holding "
                 "the current velocity (RMSE, one window ahead)", "the predicted local paths follow the human-flown "
                 "paths", f"RMSE {fmt(r, 2)} m vs constant velocity {fmt(rc, 2)} m",
                 None if r is None or rc is None else r < rc)


# ------------------------------------------------------------------------------------------- beyond the paper
def cost_within(i: ClaimInputs) -> Claim:
    a = i.stat("proposed", "objective_ratio")
    return Claim("Plans within 5 % of the GA–RF expert's cost (mean ratio's upper bound ≤ 1.05) without re-running "
                 "an optimiser", "the active-inference planner reproduces the expert's plans online",
                 f"plan cost / expert's {ci_text(a)} under {i.ablations.get('rule', 'the default rule')}",
                 None if not a else a["ci_hi"] <= 1.05)


def collision_free(i: ClaimInputs) -> Claim:
    h = i.headline
    vf = h.violation_free_share
    return Claim("No separation violation in any closed-loop flight of the proposed planner",
                 "motion-level active inference keeps the UAVs apart and clear of obstacles",
                 f"violation-free flights {fmt(vf)}, minimum separation {fmt(h.min_separation_m, 1)} m, "
                 f"minimum obstacle clearance {fmt(h.min_obstacle_clearance_m, 1)} m",
                 None if vf is None else vf >= 1.0)


def new_target_fast(i: ClaimInputs) -> Claim:
    a, b = i.latency.get("proposed_new_target_ms"), i.latency.get("ga_rf_new_target_ms")
    return Claim("A new target is handled faster than re-running the GA–RF expert (median latency)",
                 "new targets are inserted online without re-running the optimiser",
                 "median latencies measured on this machine: reports/timings/latency.md (kept out of this report so "
                 "that it is the same bytes on every run)" if a is not None and b is not None else
                 "not measured in this run",
                 None if a is None or b is None else a < b)


def _cheaper_than(name: str, label: str) -> Callable[[ClaimInputs], Claim]:
    def claim(i: ClaimInputs) -> Claim:
        a, b = i.stat("proposed", "objective_ratio"), i.stat(name, "objective_ratio")
        return Claim(f"Cheaper plans than {label} (plan cost / expert's, intervals apart; beyond the paper)", "—",
                     f"proposed {ci_text(a)}, {label} {ci_text(b)}", lower(a, b))
    claim.__name__ = f"cheaper_than_{name}"
    return claim


CLAIMS: tuple[Callable[[ClaimInputs], Claim], ...] = (
    closer_to_expert, smoother, faster_shorter, equal_fleet, pf_better, swarm_adapts, real_division_completion,
    real_improve, delta_rises_settles, belief_corrects, forecast_beats_prior, unseen_layouts, path_prediction,
    cost_within, collision_free, new_target_fast,
    _cheaper_than("insertion", "cheapest insertion + 2-opt"), _cheaper_than("pyvrp", "PyVRP"),
    _cheaper_than("ortools", "OR-Tools"),
)
N_PAPER = 13   # the first N_PAPER entries of CLAIMS are the paper's; the rest go beyond it


def claims(inputs: ClaimInputs) -> list[Claim]:
    """Every claim's verdict on ``inputs``, the paper's first (the others marked ``beyond``)."""
    return [dataclasses.replace(c(inputs), beyond=k >= N_PAPER) for k, c in enumerate(CLAIMS)]
