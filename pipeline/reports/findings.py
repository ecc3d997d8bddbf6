"""What the results page leads with, computed from the run's numbers (reports/eval/*.json): the planners compared
(each value with its 95 % interval, units and precision, the best per column marked), the facts of the run (how many
demonstrations, test missions, closed-loop flights, real and synthetic experiments) and three to five headline
findings as sentences, each pointing at the section that holds its evidence. Nothing here is written by hand: a
number the run did not measure is left out (and its sentence with it)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from pipeline.evaluation.claims import Claim
from pipeline.reports.common import PLANNER_LABELS

__all__ = ["Column", "Cell", "COLUMNS", "compare_table", "Finding", "RunFacts", "demo_counts", "run_facts",
           "findings"]


@dataclass(frozen=True)
class Column:
    key: str          # compare.json metric
    label: str
    unit: str
    digits: int
    better: str       # "low", "high" or "" (no direction: not marked)
    scale: float = 1.0
    closed_loop: bool = False   # a closed-loop (per filter) metric
    vs_expert: bool = False     # measured against the expert: the expert is the reference, never marked best


COLUMNS = (
    Column("objective_ratio", "plan cost / expert's", "", 3, "low", vs_expert=True),
    Column("distance", "distance", "km", 2, "low", 1e-3),
    Column("completion_s", "nominal completion", "s", 0, "low"),
    Column("division_ari", "division vs expert (ARI)", "", 2, "high", vs_expert=True),
    Column("order_tau", "order vs expert (τ)", "", 2, "high", vs_expert=True),
    Column("n_uavs", "UAVs", "", 2, ""),
    Column("makespan", "closed-loop makespan", "s", 0, "low", closed_loop=True),
    Column("min_sep", "min separation (mean)", "m", 1, "", closed_loop=True),
    Column("rmse_est", "position RMSE", "m", 2, "low", closed_loop=True),
)


@dataclass(frozen=True)
class Cell:
    mean: float | None
    lo: float | None
    hi: float | None
    n: int
    best: bool = False
    tied: bool = False    # best, but its 95 % interval overlaps the runner-up's

    def text(self, c: Column) -> tuple[str, str]:
        """(value, "[lo, hi]") as shown."""
        if self.mean is None:
            return "–", ""
        f = f"{{:,.{c.digits}f}}"
        ci = f"[{f.format(self.lo * c.scale)}, {f.format(self.hi * c.scale)}]" if self.lo is not None else ""
        return f.format(self.mean * c.scale), ci


def _ok(x) -> bool:
    return x is not None and not (isinstance(x, float) and not math.isfinite(x))


def compare_table(compare: dict, planners, filters) -> tuple[list[str], list[list[Cell]]]:
    """(row labels, rows of cells in :data:`COLUMNS` order): one row per planner (its closed-loop columns with the
    first filter) and one per further filter of the proposed planner (closed-loop columns only). The best mean of
    each column with a direction is marked (the expert is not a candidate in the columns measured against it);
    ``tied`` when its 95 % interval overlaps the runner-up's."""
    cmp_ = compare.get("planners", {})
    labels, rows, expert = [], [], []

    def cell(name, col):
        r = cmp_.get(name, {}).get(col.key) or {}
        return Cell(r.get("mean") if _ok(r.get("mean")) else None, r.get("ci_lo"), r.get("ci_hi"), int(r.get("n") or 0))

    for p in planners:
        closed = f"{p}/{filters[0]}"
        expert.append(p == "ga_rf")
        labels.append(PLANNER_LABELS.get(p, p) + (f" ({filters[0].upper()})" if p == "proposed" else ""))
        rows.append([cell(closed if c.closed_loop else p, c) for c in COLUMNS])
        if p == "proposed":
            for f in filters[1:]:
                expert.append(False)
                labels.append(f"{PLANNER_LABELS.get(p, p)} ({f.upper()})")
                rows.append([cell(f"{p}/{f}", c) if c.closed_loop else Cell(None, None, None, 0) for c in COLUMNS])
    for j, c in enumerate(COLUMNS):
        if not c.better:
            continue
        have = sorted((i for i, r in enumerate(rows) if r[j].mean is not None and not (c.vs_expert and expert[i])),
                      key=lambda i: rows[i][j].mean * (1 if c.better == "low" else -1))
        if len(have) < 2:
            continue
        b, r2 = rows[have[0]][j], rows[have[1]][j]
        tied = None not in (b.lo, b.hi, r2.lo, r2.hi) and (b.hi >= r2.lo if c.better == "low" else b.lo <= r2.hi)
        rows[have[0]][j] = Cell(b.mean, b.lo, b.hi, b.n, best=True, tied=bool(tied))
    return labels, rows


@dataclass(frozen=True)
class RunFacts:
    params_sha256: str
    solved: int | None             # missions the expert solved (train and test)
    demonstrations: int | None     # ... of them safely (a train mission's safe plan is a demonstration)
    repaired: int | None
    rejected: int | None
    test_missions: int | None
    closed_loop_flights: int | None
    real_experiments: int
    synthetic_experiments: int
    inputs: dict
    packages: dict


def demo_counts(costs) -> dict:
    """How many missions the expert solved (``costs``: its costs table, train and test), how many of its chosen
    flights were repaired and how many rejected (no safe flight: not a demonstration)."""
    safety = costs["safety"].to_list() if "safety" in costs.columns else []
    return {"solved": costs.height, "repaired": sum(1 for s in safety if s == "repaired"),
            "rejected": sum(1 for s in safety if s == "rejected")}


def run_facts(info: dict, demos: dict, compare: dict, real: dict) -> RunFacts:
    """The facts of the run (``demos``: :func:`demo_counts`)."""
    plans = compare.get("planners", {}).get("proposed", {}).get("objective_ratio") or {}
    flights = sum(v.get("flights", 0) for k, v in compare.get("safety", {}).items() if k.startswith("proposed/"))
    exps = real.get("experiments", [])
    synth = sum(1 for e in exps if e.get("synthetic"))
    solved = demos.get("solved")
    return RunFacts(info["params_sha256"], solved, None if solved is None else solved - demos.get("rejected", 0),
                    demos.get("repaired"), demos.get("rejected"), plans.get("n"), flights or None,
                    len(exps) - synth, synth, info["inputs"], info["packages"])


@dataclass(frozen=True)
class Finding:
    text: str     # a sentence written by code from the numbers (escaped by the page)
    href: str     # the section with its evidence ("#planners")


def _ci(r: dict | None, d: int = 3) -> str:
    return "" if not r or r.get("ci_lo") is None else f" (95 % CI {r['ci_lo']:.{d}f}–{r['ci_hi']:.{d}f})"


def findings(compare: dict, claims: list[Claim], planners, filters, ablations: dict, real: dict) -> list[Finding]:
    """Three to five sentences, in order: the plan cost against the expert and the best baseline, closed-loop
    safety with its upper bound, the motion level's efficiency, the learning curve, the claims' verdicts."""
    out = []
    cp = compare.get("planners", {})
    prop = (cp.get("proposed") or {}).get("objective_ratio")
    others = {p: (cp.get(p) or {}).get("objective_ratio") for p in planners if p not in ("proposed", "ga_rf")}
    others = {p: r for p, r in others.items() if r and _ok(r.get("mean"))}
    if prop and _ok(prop.get("mean")):
        s = (f"On {prop['n']:,} unseen test missions the proposed planner's plans cost {prop['mean']:.3f}× the GA–RF "
             f"expert's{_ci(prop)}")
        if others:
            b = min(others, key=lambda p: others[p]["mean"])
            s += f"; the best baseline, {PLANNER_LABELS.get(b, b)}, {others[b]['mean']:.3f}×{_ci(others[b])}"
        out.append(Finding(s + ".", "#planners"))
    saf = {k: v for k, v in compare.get("safety", {}).items() if k.startswith("proposed/")}
    if saf:
        n = [v["flights"] for v in saf.values()]
        sep = sum(v["separation_violations"] for v in saf.values())
        obs = sum(v["obstacle_entries"] for v in saf.values())
        ub = max((v.get("separation_violation_ub95") or 0) for v in saf.values())
        clear = min((v.get("min_clearance_m") for v in saf.values() if _ok(v.get("min_clearance_m"))), default=None)
        out.append(Finding(
            f"Closed loop, the proposed planner flew {sep} separation violations and {obs} obstacle entries in "
            f"{' + '.join(f'{x:,}' for x in n)} flights ({', '.join(k.split('/')[1].upper() for k in saf)}); the 95 % "
            f"upper bound on the violation rate per flight is {100 * ub:.2f} %"
            + (f", the smallest obstacle clearance {clear:.1f} m." if clear is not None else "."), "#safety"))
    eff = compare.get("efficiency", {}).get("planners", {})
    pe, ge = eff.get(f"proposed/{filters[0]}", {}), eff.get(f"ga_rf/{filters[0]}", {})
    if _ok(pe.get("ratio")) and _ok(ge.get("ratio")):
        out.append(Finding(
            f"Its closed-loop makespan is {pe['ratio']:.3f}× the nominal time of the routes it flew "
            f"({filters[0].upper()}), "
            f"against {ge['ratio']:.3f}× for the GA–RF expert flying the RF field.", "#safety"))
    curve = ablations.get("learning_curve", [])
    if len(curve) >= 2 and _ok(curve[0].get("cost_vs_expert")) and _ok(curve[-1].get("cost_vs_expert")):
        a, b = curve[0], curve[-1]
        falls = ablations.get("targets", {}).get("learning_curve_falls")
        out.append(Finding(
            f"Learning from {a['demonstrations']:,} to {b['demonstrations']:,} demonstrations takes the plan cost from "
            f"{a['cost_vs_expert']:.3f}× to {b['cost_vs_expert']:.3f}× the expert's"
            + (" (beyond both intervals)." if falls else " (within the intervals: not a measured fall)."),
            "#ablations"))
    if claims:
        held = sum(1 for c in claims if c.held)
        no = [c for c in claims if c.held is False]
        na = len(claims) - held - len(no)
        exps = real.get("experiments", [])
        s = (f"{held} of {len(claims)} claims held, {len(no)} did not, {na} not measurable in this run "
             f"({len(exps)} flight experiments, {sum(1 for e in exps if not e.get('synthetic'))} of them real logs)")
        out.append(Finding(s + ".", "#claims"))
    return out[:5]
