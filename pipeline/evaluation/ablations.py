"""Attribution: what decides the plan (DESIGN §5.3 — "the report never credits the world model with what
the sweeps, the generic orders or the polish did").

The proposed planner plans every test mission (plan level: mission, route and the first motion decision;
no closed loop) under named *variants* — the selection rule, the candidate generators, the polish, the cost
term of J, the world model itself (flat, or learned from a fraction of the demonstrations: the learning
curve) — and each plan is costed by the expert's own objective, as a ratio to the expert's demonstration of
the same mission. For every decision the planner's candidate tables say how it was made:

- ``argmin``: the executed candidate's Δ is within ``tol`` of the least Δ of that decision's candidates;
- ``tie``: the executed candidate is not the one of least score — the tie band's cost tie-break chose it;
- ``flat``: every candidate's Δ is within ``tol`` of the others (Δ cannot discriminate there);
- ``model`` (mission level): the executed allocation came from the world model (a phrase or a word cover,
  rotated or not) rather than an angular sweep.

A variant is a name, a label and a set of dotted changes to the planner's config (``"mission.n_sweeps": 0``)
and, for the learning curve and the no-learning floor, which world model it plans with.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import polars as pl

from pipeline.config import check, param
from pipeline.evaluation.metrics import mean_ci, nominal_completion_time, total_distance

__all__ = ["AblationConfig", "Variant", "default_variants", "apply_changes", "decision_stats", "plan_variant",
           "summarise", "ABLATION_COLUMNS", "LEVELS", "nested_subsets", "equal_fleet_rows", "unique_runs",
           "UNCALIBRATED", "PAPER_RULE", "MODEL_ONLY", "AblationSpec", "run_chunk", "fit_curve_models",
           "expert_objectives", "with_copies", "equal_fleet", "report", "latency_summary"]

LEVELS = ("mission", "route", "motion")


@dataclass(frozen=True)
class AblationConfig:
    """params.yaml section ``ablations`` (stage `ablations`)."""

    n_missions: int | None = param(None, ge=1, doc="test missions planned per variant (null = all)")
    fractions: tuple[float, ...] = param((0.01, 0.05, 0.2), doc="learning curve: world models from these shares "
                                                                "of the training demonstrations (1.0 is the default)")
    seed: int = param(5, ge=0, doc="seed of the nested subsets of training missions of the learning curve")
    tol: float = param(0.05, gt=0, doc="argmin Δ tolerance of the decision shares [nats]")
    n_jobs: int = param(2, doc="worker processes (-1 = all cores)")
    chunk_size: int = param(50, ge=1, doc="missions per parallel task")

    def __post_init__(self):
        check(self)
        bad = [f for f in self.fractions if not 0 < f < 1]
        if bad:
            from pipeline.errors import ConfigError

            raise ConfigError(f"ablations.fractions: got {bad[0]!r}, expected shares in (0, 1)")


@dataclass(frozen=True)
class Variant:
    name: str                                   # short id (a table row, a column value)
    label: str                                  # what it is, for the report
    changes: Mapping[str, object] = field(default_factory=dict)   # dotted planner-config changes
    world_model: str = "full"                   # "full", "flat" or "share:<f>" (learning curve)
    group: str = "ablation"                     # rule | candidates | cost | model | calibration | learning curve


def apply_changes(config, changes: Mapping[str, object]):
    """``config`` (a frozen dataclass tree) with dotted fields replaced: ``{"mission.n_sweeps": 0}``; a field of
    every level at once with ``"*.delta_tie"`` (mission, route and motion)."""
    out = config
    for key, value in changes.items():
        head, _, rest = key.partition(".")
        if head == "*":
            for lvl in LEVELS:
                out = apply_changes(out, {f"{lvl}.{rest}": value})
            continue
        if not rest:
            if not any(f.name == head for f in dataclasses.fields(out)):
                raise KeyError(f"{type(out).__name__} has no field {head!r}")
            out = dataclasses.replace(out, **{head: value})
        else:
            out = dataclasses.replace(out, **{head: apply_changes(getattr(out, head), {rest: value})})
    return out


# the planner's values before the calibration of issue 21 (the previous defaults), for the calibration rows
# (plan level: the motion level's β, κ do not change a plan's cost; they were calibrated in closed loop)
UNCALIBRATED = {"mission.kappa_plan": 0.0, "mission.beta": 6.0, "mission.tau": 1.0, "route.kappa": 6.0}
PAPER_RULE = {"rule": "delta", "*.delta_tie": 0.05}
MODEL_ONLY = {"mission.n_sweeps": 0, "route.generic": False, "route.polish": False}


def default_variants(fractions: Sequence[float]) -> list[Variant]:
    """The named variants of the attribution (issue 21 §1), each a set of changes to the default planner config
    (params.yaml ``planner``); the default row is that config as it stands, whatever rule it names. Variants
    whose config and world model equal an earlier one are planned once (:func:`unique_runs`)."""
    out = [
        Variant("default", "the default planner (params.yaml `planner`)", {}, group="default"),
        Variant("paper_rule", "the paper's rule: argmin Δ, tie tolerance 0.05 nats at every level", PAPER_RULE,
                group="rule"),
        Variant("free_energy", "Δ + surprise (free energy), tie tolerance 0.05 nats",
                {"rule": "free_energy", "*.delta_tie": 0.05}, group="rule"),
        Variant("cost_band", "cost bands: Δ + surprise with ties of 1.0 / 0.3 / 0.2 nats broken by cost (the "
                "previous default; a band this wide is a second selection rule)",
                {"rule": "free_energy", "mission.delta_tie": 1.0, "route.delta_tie": 0.3, "motion.delta_tie": 0.2},
                group="rule"),
        Variant("model_only", "model only: no sweeps, no generic orders, no polish", MODEL_ONLY, group="candidates"),
        Variant("generic_only", "generic only: no phrases, covers or route words, no polish",
                {"mission.n_phrases": 0, "mission.n_covers": 0, "route.n_words": 0, "route.polish": False},
                group="candidates"),
        Variant("no_polish", "no 2-opt polish candidate", {"route.polish": False}, group="candidates"),
        Variant("kappa0", "κ = 0: no cost excess in J at any level (κ, κ_plan)",
                {"*.kappa": 0.0, "mission.kappa_plan": 0.0}, group="cost"),
        Variant("flat", "flat world model, no learning: every distribution uniform over its dictionary", {},
                world_model="flat", group="model"),
        Variant("flat_vocabulary", "vocabulary only: uniform over the words observed under each parent", {},
                world_model="vocabulary", group="model"),
        Variant("uncalibrated", "the paper's rule with the previous likelihood parameters (before calibration)",
                {**PAPER_RULE, **UNCALIBRATED}, group="calibration"),
        Variant("calib_plan_cost", "… + the mission cost in the swarm-size J (κ_plan)",
                {**PAPER_RULE, **{k: v for k, v in UNCALIBRATED.items() if k != "mission.kappa_plan"}},
                group="calibration"),
        Variant("calib_mission", "… + mission β and τ",
                {**PAPER_RULE, **{k: v for k, v in UNCALIBRATED.items() if k.startswith("route")}},
                group="calibration"),
        Variant("calib_route", "… + route κ (= the paper's rule as calibrated)", PAPER_RULE, group="calibration"),
    ]
    for f in sorted(fractions):
        out.append(Variant(f"share_{f:g}", f"world model from {100 * f:g} % of the training demonstrations", {},
                           world_model=f"share:{f:g}", group="learning curve"))
    for f in sorted(fractions):
        out.append(Variant(f"model_only_share_{f:g}", f"model only, world model from {100 * f:g} % of the training "
                           "demonstrations", MODEL_ONLY, world_model=f"share:{f:g}",
                           group="learning curve (model only)"))
    return out


def unique_runs(variants: Sequence[Variant], base_config) -> dict[str, str]:
    """Variant name -> the name of the first variant with the same resulting config and world model (so each
    distinct planner plans the missions once)."""
    seen: dict = {}
    out = {}
    for v in variants:
        key = (repr(apply_changes(base_config, v.changes)), v.world_model)
        out[v.name] = seen.setdefault(key, v.name)
    return out


def nested_subsets(mission_ids: Sequence[int], fractions: Sequence[float], seed: int) -> dict[float, np.ndarray]:
    """Nested subsets of training mission ids: one random order (``seed``), each share a prefix of it (at least
    one mission), so the 1 % subset lies inside the 5 % one and so on."""
    ids = np.sort(np.asarray(mission_ids, dtype=np.int64))
    order = np.random.default_rng(seed).permutation(len(ids))
    return {f: np.sort(ids[order[: max(1, int(round(f * len(ids))))]]) for f in fractions}


def _parts(columns) -> list[dict]:
    """The candidate columns of a level record as a list of dicts of arrays (one per decision: the route and
    motion levels hold one per UAV), without building the polars table."""
    if isinstance(columns, pl.DataFrame):
        return [] if columns.height == 0 else [{c: columns[c].to_numpy() for c in columns.columns}]
    return list(columns) if isinstance(columns, list) else [columns]


def _column(part, key: str, default=()):
    """One column of a record part; a zero-argument callable (a column built on first read) is called."""
    v = part.get(key, default)
    return v() if callable(v) else v


def _level_stats(columns, tol: float) -> dict:
    """(n, argmin, tie, flat) counts over the decisions of one level record (see the module docstring)."""
    n = arg = tie = flat = 0
    for part in _parts(columns):
        if "delta" not in part:
            continue
        delta = np.asarray(_column(part, "delta"), dtype=float)
        score = np.asarray(_column(part, "score"), dtype=float)
        sel = np.asarray(_column(part, "selected"), dtype=bool)
        if not sel.any() or not np.isfinite(delta).any():
            continue
        i = int(np.flatnonzero(sel)[0])
        lo = float(np.nanmin(delta))
        n += 1
        arg += int(delta[i] <= lo + tol)
        tie += int(score[i] > float(np.nanmin(score)) + 1e-12)
        flat += int(float(np.nanmax(delta)) - lo <= tol)
    return {"n": n, "argmin": arg, "tie": tie, "flat": flat}


def decision_stats(decision, tol: float) -> dict:
    """Per level of one plan decision: decisions, how many executed the argmin Δ, how many a tie band decided,
    how many had a flat Δ; and whether the allocation came from the world model (mission level)."""
    out = {}
    for lvl in LEVELS:
        rec = decision.records.get(lvl)
        st = _level_stats(rec.columns if rec is not None else [], tol)
        out.update({f"{lvl}_{k}": v for k, v in st.items()})
    m = _parts(decision.records["mission"].columns)
    src = [s for part in m for s, on in zip(_column(part, "source"), part["selected"]) if on]
    out["mission_model"] = int(bool(src) and not str(src[0]).startswith("sweep"))
    return out


def plan_variant(planner, missions, expert_objective: Mapping[int, float], expert_config, variant: str,
                 tol: float) -> tuple[list[dict], list[dict]]:
    """Plan every mission with ``planner``: (rows of :data:`ABLATION_COLUMNS`, latency rows)."""
    from pipeline.expert.objective import plan_objective

    rows, lat = [], []
    for m in missions:
        t0 = time.perf_counter()
        d = planner.plan(m)
        dt = time.perf_counter() - t0
        routes = [r for r in d.routes if r]
        obj = plan_objective(m, routes, expert_config)
        e = expert_objective.get(m.mission_id, float("nan"))
        rows.append({"mission_id": m.mission_id, "n_targets": m.n_targets, "variant": variant, "n_uavs": len(routes),
                     "objective": obj, "cost_vs_expert": obj / e if e > 0 else float("nan"),
                     "distance": total_distance(m, routes),
                     "completion_s": nominal_completion_time(m, routes, expert_config.service_s),
                     "delta_mission": float(d.delta["mission"]), "delta_route": float(d.delta["route"]),
                     "delta_motion": float(d.delta["motion"]), **decision_stats(d, tol)})
        lat.append({"mission_id": m.mission_id, "variant": variant, "latency_s": dt})
    return rows, lat


def equal_fleet_rows(qlearning, missions, fleet: Mapping[int, int], expert_config) -> list[dict]:
    """Q-learning with exactly the proposed planner's number of UAVs on each mission (``fleet``: mission id ->
    Q): distance and nominal completion time at plan level (the comparison at equal swarm size)."""
    rows = []
    for m in missions:
        routes = [r for r in qlearning.solve(m, None, n_uavs=fleet[m.mission_id]) if r]
        rows.append({"mission_id": m.mission_id, "n_uavs": len(routes), "distance": total_distance(m, routes),
                     "completion_s": nominal_completion_time(m, routes, expert_config.service_s)})
    return rows


ABLATION_COLUMNS = {
    "mission_id": pl.Int64, "n_targets": pl.Int32, "variant": pl.Utf8, "n_uavs": pl.Int32, "objective": pl.Float64,
    "cost_vs_expert": pl.Float64, "distance": pl.Float64, "completion_s": pl.Float64, "delta_mission": pl.Float64,
    "delta_route": pl.Float64, "delta_motion": pl.Float64,
    **{f"{lvl}_{k}": pl.Int32 for lvl in LEVELS for k in ("n", "argmin", "tie", "flat")},
    "mission_model": pl.Int32,
}


def _r(x, d=4):
    return None if x is None or not math.isfinite(x) else round(float(x), d)


def summarise(table: pl.DataFrame, variants: Sequence[Variant]) -> list[dict]:
    """One row per variant: plan cost / expert's (mean, 95 % interval, p90), UAVs flown, and per level the share
    of decisions that executed the argmin Δ, that a tie band decided and whose Δ was flat; at the mission level
    the share of allocations from the world model."""
    out = []
    for v in variants:
        t = table.filter(pl.col("variant") == v.name)
        if t.height == 0:
            continue
        r = t["cost_vs_expert"].drop_nans().drop_nulls().to_numpy()
        m, lo, hi, n = mean_ci(r)
        row = {"variant": v.name, "label": v.label, "group": v.group, "world_model": v.world_model,
               "changes": {k: (list(x) if isinstance(x, tuple) else x) for k, x in v.changes.items()},
               "missions": int(n), "cost_vs_expert": _r(m), "ci_lo": _r(lo), "ci_hi": _r(hi),
               "p90": _r(float(np.quantile(r, 0.9))) if len(r) else None, "uavs": _r(float(t["n_uavs"].mean()), 3),
               "model_allocation_share": _r(float(t["mission_model"].mean()))}
        for lvl in LEVELS:
            dn = int(t[f"{lvl}_n"].sum())
            for k in ("argmin", "tie", "flat"):
                row[f"{lvl}_{k}_share"] = _r(int(t[f"{lvl}_{k}"].sum()) / dn) if dn else None
            row[f"{lvl}_decisions"] = dn
        out.append(row)
    return out


@dataclass(eq=False)
class AblationSpec:
    """What a worker needs to plan any variant (picklable: paths and configs, no models)."""

    world_models: dict            # world-model key of a variant ("full", "share:0.05") -> directory
    planner_config: object        # the default PlannerConfig
    expert_config: object         # the expert's ExpertConfig (its objective costs every plan)
    expert_objective: dict        # mission id -> the expert demonstration's objective
    variants: dict                # name -> Variant
    tol: float


_CACHE: dict = {}   # per worker process: world models and planners (a task's spec arrives pickled each time)


def _spec_key(spec: AblationSpec) -> tuple:
    return tuple(sorted(spec.world_models.items())) + (repr(spec.planner_config),)


def _world_model(spec: AblationSpec, key: str):
    from pipeline.worldmodel import WorldModel

    hit = _CACHE.get(("wm", key, _spec_key(spec)))
    if hit is None:
        base = spec.world_models["full"] if key in ("flat", "vocabulary") else spec.world_models[key]
        hit = WorldModel.load(base)
        if key in ("flat", "vocabulary"):
            hit = hit.flattened("dictionary" if key == "flat" else "vocabulary")
        if len(_CACHE) > 64:
            _CACHE.clear()
        _CACHE[("wm", key, _spec_key(spec))] = hit
    return hit


def run_chunk(items: Sequence[tuple[str, object]], spec: AblationSpec) -> tuple[list[dict], list[dict]]:
    """Plan (variant name, mission) items, all of one variant: (ablation rows, latency rows). The planner's
    kernels are compiled on the chunk's first mission before anything is timed."""
    from pipeline.inference import Planner

    if not items:
        return [], []
    v = spec.variants[items[0][0]]
    missions = [m for _, m in items]
    key = ("planner", v.name, _spec_key(spec))
    planner = _CACHE.get(key)
    if planner is None:             # one planner (and its lexicon) per variant and worker process
        planner = Planner(_world_model(spec, v.world_model), apply_changes(spec.planner_config, v.changes),
                          spec.expert_config)
        planner.plan(missions[0])   # compile and warm the caches before anything is timed
        _CACHE[key] = planner
    return plan_variant(planner, missions, spec.expert_objective, spec.expert_config, v.name, spec.tol)


def fit_curve_models(demos, letters_path, config, fractions: Sequence[float], seed: int, out_dir
                     ) -> dict[str, tuple[str, int]]:
    """The learning curve's world models: one per share of the training missions (nested subsets,
    :func:`nested_subsets`), fitted like the stage's model (same letters, same config) and saved under
    ``out_dir/share_<f>``. Returns world-model key ``share:<f>`` -> (directory, missions learned from). The
    letters are read once, only those of the largest subset."""
    from pathlib import Path

    from pipeline.io import scan_table
    from pipeline.worldmodel import Demonstrations, WorldModel
    from pipeline.worldmodel.demos import LETTER_COLUMNS

    train = demos.missions.filter(pl.col("split") == config.split)["mission_id"].to_numpy()
    subsets = nested_subsets(train, fractions, seed)
    if not subsets:
        return {}
    widest = subsets[max(subsets)]
    letters = (scan_table(letters_path, "segments").select(LETTER_COLUMNS)
               .filter(pl.col("mission_or_flight_id").is_in([str(i) for i in widest])).collect())
    out = {}
    for f, ids in sorted(subsets.items()):
        keep = demos.missions.filter((pl.col("split") != config.split) | pl.col("mission_id").is_in(ids.tolist()))
        wm = WorldModel.fit(Demonstrations(keep, demos.targets, demos.plans),
                            letters.filter(pl.col("mission_or_flight_id").is_in([str(i) for i in ids])), config)
        d = Path(out_dir) / f"share_{f:g}"
        wm.save(d)
        out[f"share:{f:g}"] = (str(d), len(ids))
    return out


def expert_objectives(missions, plans: pl.DataFrame, expert_config) -> dict[int, float]:
    """Mission id -> the objective (the expert's own, ``expert_config``) of the expert's demonstration of it."""
    from pipeline.expert.objective import plan_objective

    ids = {m.mission_id for m in missions}
    routes = {mid: [g["target_id"].to_list() for _, g in grp.sort("uav_id", "seq").group_by("uav_id",
                                                                                          maintain_order=True)]
              for (mid,), grp in plans.filter(pl.col("mission_id").is_in(list(ids))).group_by("mission_id")}
    return {m.mission_id: plan_objective(m, routes[m.mission_id], expert_config) for m in missions
            if m.mission_id in routes}


def with_copies(table: pl.DataFrame, runs: Mapping[str, str]) -> pl.DataFrame:
    """The planned rows plus, for every variant planned as another (:func:`unique_runs`), a copy of that one's
    rows under its own name; sorted by variant order then mission."""
    parts = []
    order = list(runs)
    for name, src in runs.items():
        t = table.filter(pl.col("variant") == src)
        parts.append(t if name == src else t.with_columns(variant=pl.lit(name)))
    out = pl.concat(parts) if parts else table
    rank = {n: i for i, n in enumerate(order)}
    return (out.with_columns(_r=pl.col("variant").replace_strict(rank, return_dtype=pl.Int32))
            .sort("_r", "mission_id").drop("_r"))


def equal_fleet(table: pl.DataFrame, missions, qtable_path, world_model_path, fleet: Mapping[int, int],
                expert_config) -> pl.DataFrame:
    """Per mission: the default planner's distance and nominal completion time next to Q-learning's with exactly
    the same number of UAVs (:func:`equal_fleet_rows`)."""
    from pipeline.baselines.qlearning import QLearningModel, QLearningPlanner

    q = QLearningPlanner(QLearningModel.load(qtable_path), None, expert_config)
    rows = pl.DataFrame(equal_fleet_rows(q, [m for m in missions if m.mission_id in fleet], fleet, expert_config),
                        schema={"mission_id": pl.Int64, "n_uavs": pl.Int32, "distance": pl.Float64,
                                "completion_s": pl.Float64})
    prop = table.filter(pl.col("variant") == "default").select("mission_id", "n_targets", "n_uavs", "distance",
                                                               "completion_s")
    return (prop.join(rows, on="mission_id", suffix="_qlearning").sort("mission_id")
            .select("mission_id", "n_targets", pl.col("n_uavs").alias("n_uavs_proposed"), "n_uavs_qlearning",
                    pl.col("distance").alias("distance_proposed"), "distance_qlearning",
                    pl.col("completion_s").alias("completion_proposed"),
                    pl.col("completion_s_qlearning").alias("completion_qlearning")))


def _ci(v) -> dict:
    m, lo, hi, n = mean_ci(np.asarray(v, dtype=float))
    return {"mean": _r(m, 3), "ci_lo": _r(lo, 3), "ci_hi": _r(hi, 3), "n": int(n)}


def report(table: pl.DataFrame, equal: pl.DataFrame, variants: Sequence[Variant], runs: Mapping[str, str],
           curve_missions: Mapping[str, int], n_train: int, planner_config) -> dict:
    """reports/eval/ablations.json: one row per variant (:func:`summarise`, with ``same_as`` when it was planned
    as another variant), the learning curve (demonstrations learned from → plan cost), the no-learning floors,
    the comparison with Q-learning at equal swarm size, and the issue's targets checked on these numbers."""
    rows = summarise(table, variants)
    for r in rows:
        src = runs.get(r["variant"], r["variant"])
        r["same_as"] = None if src == r["variant"] else src
        wmk = r["world_model"]
        r["demonstrations"] = curve_missions.get(wmk, n_train) if wmk.startswith(("share", "full")) else None
    by = {r["variant"]: r for r in rows}

    def curve_of(group, full):
        return sorted([r for r in rows if r["group"] == group] + ([by[full]] if full in by else []),
                      key=lambda r: r["demonstrations"])
    curve = curve_of("learning curve", "default")
    curve_model = curve_of("learning curve (model only)", "model_only")
    floors = [dict(by[k], label=lab) for k, lab in (("flat", "flat world model (no learning)"),
                                                    ("flat_vocabulary", "vocabulary only (no frequencies)"))
              if k in by]
    eq = {"missions": equal.height,
          "uavs_proposed": _r(float(equal["n_uavs_proposed"].mean()), 3) if equal.height else None,
          "uavs_qlearning": _r(float(equal["n_uavs_qlearning"].mean()), 3) if equal.height else None,
          **{f"{k}_{who}": _ci(equal[f"{k}_{who}"].to_numpy()) for k in ("distance", "completion")
             for who in ("proposed", "qlearning")}}
    d = by.get("default", {})
    pr = by.get("paper_rule", {})
    flat = by.get("flat", {})

    def falls(c):
        return (None if len(c) < 2 or not flat
                else bool(c[-1]["ci_hi"] < c[0]["ci_lo"] and c[-1]["ci_hi"] < flat["ci_lo"]))
    targets = {
        "learning_curve_falls": falls(curve),
        "learning_curve_model_only_falls": falls(curve_model),
        "model_only_le_1_05": None if "model_only" not in by else bool(by["model_only"]["cost_vs_expert"] <= 1.05),
        "paper_rule_le_1_03": None if not pr else bool(pr["cost_vs_expert"] <= 1.03),
        "paper_rule_argmin_ge_95": None if not pr else bool(all(
            pr[f"{lvl}_argmin_share"] is None or pr[f"{lvl}_argmin_share"] >= 0.95 for lvl in LEVELS)),
        "default_is_paper_rule": bool(d.get("same_as") == "paper_rule" or pr.get("same_as") == "default"),
    }
    return {"rule": planner_config.rule_text(), "n_train": n_train, "variants": rows, "learning_curve": curve,
            "learning_curve_model_only": curve_model, "floors": floors, "equal_fleet": eq, "targets": targets}


def latency_summary(latencies: Sequence[dict], runs: Mapping[str, str]) -> dict:
    """Median and p95 plan latency [ms] per variant (measured on this machine: an untracked timings file)."""
    t = pl.DataFrame(latencies, schema={"mission_id": pl.Int64, "variant": pl.Utf8, "latency_s": pl.Float64})
    out = {}
    for name, src in runs.items():
        v = t.filter(pl.col("variant") == src)["latency_s"].to_numpy() * 1e3
        if len(v):
            out[name] = {"median_ms": round(float(np.median(v)), 3), "p95_ms": round(float(np.quantile(v, 0.95)), 3)}
    return out
