"""Aggregation of the simulated evaluation: means and 95 % intervals by N bucket and planner, the headline
numbers of the metrics files (one row per planner in ``dvc metrics show``), and the per-N tables DVC plots
draw."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import polars as pl

from pipeline.errors import SchemaError
from pipeline.evaluation.metrics import mean_ci
from pipeline.scenarios import n_bucket

__all__ = [
    "with_ratios",
    "by_n",
    "headline",
    "Headline",
    "planner_row",
    "latency_summary",
    "LATENCY_PLOT",
    "PLOT_METRICS",
    "ROW_KEYS",
    "metric_files",
    "plot_tables",
    "compare",
    "new_target_delta",
    "safety",
    "upper_bound",
    "efficiency",
]

# per-N curves drawn by `dvc plots` and the report: (table, column, label)
PLOT_METRICS = {
    "completion_time": ("plans", "completion_s", "nominal completion time [s]"),
    "distance": ("plans", "distance", "total distance [m]"),
    "objective_vs_expert": ("plans", "objective_ratio", "plan cost / expert's (paper objective)"),
    "division_similarity": ("plans", "division_ari", "division similarity to the expert (ARI)"),
    "order_similarity": ("plans", "order_tau", "visiting-order similarity to the expert (Kendall τ)"),
    "swarm_size": ("plans", "n_uavs", "UAVs flown"),
    "makespan": ("flights", "makespan", "closed-loop completion time [s]"),
    "min_separation": ("flights", "min_sep", "minimum inter-UAV distance [m]"),
    "separation_violation": ("flights", "sep_violation_s", "time closer than d_min [s]"),
}
# measured on this machine, varies run to run: written to the untracked timings folder, not a plot output
LATENCY_PLOT = ("timings", "latency_ms", "plan decision latency [ms] (this machine)")


def _nb(df: pl.DataFrame) -> pl.DataFrame:
    return df.with_columns(
        N=pl.Series(
            n_bucket(df["n_targets"].to_numpy()).astype(np.int32) if df.height else np.zeros(0, np.int32),
            dtype=pl.Int32,
        )
    )


def with_ratios(plans: pl.DataFrame) -> pl.DataFrame:
    """Add ``objective_ratio``: each plan's objective over the expert's on the same mission and phase."""
    exp = plans.filter(pl.col("planner") == "ga_rf").select("mission_id", "phase", pl.col("objective").alias("_e"))
    return (
        plans.join(exp, on=["mission_id", "phase"], how="left")
        .with_columns(objective_ratio=pl.col("objective") / pl.col("_e"))
        .drop("_e")
    )


def by_n(df: pl.DataFrame, column: str, planners) -> pl.DataFrame:
    """Wide table N × planner of the mean, lower and upper 95 % bounds of ``column``."""
    d = _nb(df)
    rows = []
    for N in sorted(set(d["N"].to_list())):
        row = {"N": int(N)}
        for p in planners:
            v = (
                d.filter((pl.col("N") == N) & (pl.col("planner") == p))[column].to_numpy()
                if column in d.columns
                else []
            )
            m, lo, hi, n = mean_ci(v)
            row[p], row[f"{p}_lo"], row[f"{p}_hi"], row[f"{p}_n"] = _f(m), _f(lo), _f(hi), n
        rows.append(row)
    return pl.DataFrame(rows)


def _f(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), 6)


def _mean(v) -> float | None:
    return _f(mean_ci(v)[0])


HEADLINE_BASELINES = ("ga_rf", "qlearning", "insertion", "pyvrp", "ortools")


@dataclass(frozen=True)
class Headline:
    """The proposed planner's headline numbers (reports/eval/headline.json, ``dvc metrics show``): its plan cost
    against each baseline's and the expert's (mean ratio), its division and order similarity to the expert, and its
    closed-loop flights. None: not measured in this run (absent from the JSON)."""

    missions: int = 0
    cost_vs_ga_rf: float | None = None
    cost_vs_qlearning: float | None = None
    cost_vs_insertion: float | None = None
    cost_vs_pyvrp: float | None = None
    cost_vs_ortools: float | None = None
    division_ari: float | None = None
    order_tau: float | None = None
    order_tau_undirected: float | None = None
    violation_free_share: float | None = None      # share of closed-loop flights without a separation violation
    min_separation_m: float | None = None
    min_obstacle_clearance_m: float | None = None
    rmse_ekf_m: float | None = None
    rmse_pf_m: float | None = None
    rmse_raw_m: float | None = None

    def to_json(self) -> dict:
        """The measured numbers, by name (sorted)."""
        return {k: v for k, v in sorted(dataclasses.asdict(self).items()) if v is not None}

    @classmethod
    def from_json(cls, d: dict, where: str = "reports/eval/headline.json") -> Headline:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise SchemaError(f"{where}: unknown headline key {unknown[0]!r} (expected some of {sorted(names)}); "
                              "re-run `dvc repro evaluate_sim`")
        return cls(**d)


def headline(plans: pl.DataFrame, flights: pl.DataFrame) -> Headline:
    """About a dozen numbers a person can scan (``dvc metrics show``): the proposed planner against each
    baseline and the expert, and its flights."""
    pl0 = with_ratios(plans.filter(pl.col("phase") == "plan"))
    prop = pl0.filter(pl.col("planner") == "proposed")
    out = {"missions": int(prop.height)}
    for b in HEADLINE_BASELINES:
        other = pl0.filter(pl.col("planner") == b).select("mission_id", pl.col("objective").alias("_o"))
        j = prop.join(other, on="mission_id")
        if j.height:
            out[f"cost_vs_{b}"] = _mean((j["objective"] / j["_o"]).to_numpy())
    out["division_ari"] = _mean(prop["division_ari"].to_numpy())
    out["order_tau"] = _mean(prop["order_tau"].to_numpy())
    out["order_tau_undirected"] = _mean(prop["order_tau_undirected"].to_numpy())
    f = flights.filter(pl.col("planner") == "proposed")
    if f.height:
        out["violation_free_share"] = _f(float((f["sep_violation_s"] <= 0).mean()))
        out["min_separation_m"] = _f(float(f["min_sep"].min()))
        out["min_obstacle_clearance_m"] = _f(float(f["min_obs_clear"].min()))
        for filt in ("ekf", "pf"):
            ff = f.filter(pl.col("filter") == filt)
            if ff.height:
                out[f"rmse_{filt}_m"] = _mean(ff["rmse_est"].to_numpy())
        out["rmse_raw_m"] = _mean(f["rmse_raw"].to_numpy())
    return Headline(**out)


def _median_ms(t: pl.DataFrame) -> float | None:
    return _f(float(np.median(t["latency_s"].to_numpy()) * 1e3)) if t.height else None


def latency_summary(timings: pl.DataFrame) -> dict:
    """Median decision latency [ms] per planner and phase (varies run to run: an untracked timings file)."""
    out = {f"{p}_{ph}_ms": _median_ms(g) for (p, ph), g in timings.group_by("planner", "phase", maintain_order=True)}
    return dict(sorted(out.items()))


# the columns of `dvc metrics show`: one row (file) per planner, the same keys in every file
ROW_KEYS = ("cost_vs_expert", "distance_km", "division_ari", "order_tau", "uavs", "makespan_s", "min_sep_m",
            "violation_free", "min_clear_m", "rmse_m")


def planner_row(plans: pl.DataFrame, flights: pl.DataFrame, planner: str, filt: str | None = None) -> dict:
    """One planner's headline numbers under :data:`ROW_KEYS` (plan level over all missions; the closed loop over
    its flights, with filter ``filt`` when given). Deterministic: latencies are in :func:`latency_summary`."""
    p = with_ratios(plans.filter(pl.col("phase") == "plan")).filter(pl.col("planner") == planner)
    f = flights.filter(pl.col("planner") == planner)
    if filt is not None:
        f = f.filter(pl.col("filter") == filt)
    fin = f.filter(pl.col("makespan").is_finite()) if f.height else f
    row = {"cost_vs_expert": _mean(p["objective_ratio"].to_numpy()),
           "distance_km": _f(float(p["distance"].mean()) / 1000) if p.height else None,
           "division_ari": _mean(p["division_ari"].to_numpy()), "order_tau": _mean(p["order_tau"].to_numpy()),
           "uavs": _mean(p["n_uavs"].to_numpy()),
           "makespan_s": _mean(fin["makespan"].to_numpy()) if fin.height else None,
           "min_sep_m": _f(float(f["min_sep"].min())) if f.height else None,
           "violation_free": _f(float((f["sep_violation_s"] <= 0).mean())) if f.height else None,
           "min_clear_m": _f(float(f["min_obs_clear"].min())) if f.height else None,
           "rmse_m": _mean(f["rmse_est"].to_numpy()) if f.height else None}
    return {k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()}


def metric_files(planners, filters) -> list[tuple[str, str, str | None]]:
    """(planner, metrics file, filter) of the rows of `dvc metrics show`: ``sim.json`` is the proposed planner
    with the first filter, then one file per other filter and one per baseline (flown with the first filter)."""
    rows = [("proposed", "reports/metrics/sim.json", filters[0])]
    rows += [("proposed", f"reports/metrics/sim_proposed_{f}.json", f) for f in filters[1:]]
    rows += [(p, f"reports/metrics/sim_{p}.json", None) for p in planners if p != "proposed"]
    return rows


def plot_tables(plans: pl.DataFrame, flights: pl.DataFrame, timings: pl.DataFrame, filt: str) -> dict:
    """The tables :data:`PLOT_METRICS` reads: plan-phase plans with cost ratios, the flights with filter
    ``filt`` and the plan-phase latencies in ms with each mission's N."""
    plan = with_ratios(plans.filter(pl.col("phase") == "plan"))
    n = plan.select("mission_id", "n_targets").unique("mission_id")
    tim = (
        timings.filter(pl.col("phase") == "plan")
        .join(n, on="mission_id", how="inner")
        .with_columns(latency_ms=pl.col("latency_s") * 1e3)
    )
    return {"plans": plan, "flights": flights.filter(pl.col("filter") == filt), "timings": tim}


def _ci(v) -> dict:
    m, lo, hi, n = mean_ci(np.asarray(v, dtype=float))
    return {"mean": _f(m), "ci_lo": _f(lo), "ci_hi": _f(hi), "n": int(n)}


# per planner: plan-level metrics (every test mission) and closed-loop metrics (per filter for the proposed one)
COMPARE_PLAN = ("objective_ratio", "distance", "completion_s", "division_ari", "order_tau", "order_tau_undirected",
                "n_uavs")
COMPARE_FLIGHT = ("makespan", "flown_distance", "min_sep", "sep_violation_s", "heading_rate", "jerk", "rmse_est",
                  "rmse_raw", "n_uavs", "motion_flat_share", "motion_argmin_share")


def compare(plans: pl.DataFrame, flights: pl.DataFrame) -> dict:
    """Mean and 95 % interval of every compared metric for every planner (the closed-loop ones per filter, as
    ``<planner>/<filter>``): what the claims compare, each with both intervals (reports/eval/compare.json)."""
    p = with_ratios(plans.filter(pl.col("phase") == "plan"))
    out: dict = {}
    for (name,), g in p.group_by("planner", maintain_order=True):
        out.setdefault(name, {}).update({k: _ci(g[k].to_numpy()) for k in COMPARE_PLAN if k in g.columns})
    for (name, filt), g in flights.group_by("planner", "filter", maintain_order=True):
        fin = g.filter(pl.col("makespan").is_finite())
        out.setdefault(f"{name}/{filt}", {}).update(
            {k: _ci((fin if k == "makespan" else g)[k].to_numpy()) for k in COMPARE_FLIGHT if k in g.columns})
    return dict(sorted(out.items()))


def new_target_delta(plans: pl.DataFrame, flights: pl.DataFrame, planner: str = "proposed") -> dict:
    """How the abnormality responds to a new target: at the decision (Δ_total of the plan after the insertion minus
    before it, per mission with an event) and in flight (the motion Δ in the windows before, just after and long
    after the event, :data:`pipeline.control.simulator.EVENT_WINDOWS`, paired per flight)."""
    p = plans.filter(pl.col("planner") == planner)
    before = p.filter(pl.col("phase") == "plan").select("mission_id", pl.col("delta_total").alias("_b"))
    after = p.filter(pl.col("phase") == "new_target").select("mission_id", pl.col("delta_total").alias("_a"))
    j = after.join(before, on="mission_id")
    f = flights.filter((pl.col("planner") == planner) & pl.col("new_target"))
    f = f.filter(pl.col("delta_pre").is_finite() & pl.col("delta_post").is_finite() & pl.col("delta_late").is_finite())
    return {"decision_before": _ci(j["_b"].to_numpy()), "decision_after": _ci(j["_a"].to_numpy()),
            "decision_rise": _ci((j["_a"] - j["_b"]).to_numpy()),
            "flight_pre": _ci(f["delta_pre"].to_numpy()), "flight_post": _ci(f["delta_post"].to_numpy()),
            "flight_late": _ci(f["delta_late"].to_numpy()),
            "flight_rise": _ci((f["delta_post"] - f["delta_pre"]).to_numpy()),
            "flight_settled": _ci((f["delta_late"] - f["delta_pre"]).to_numpy())}


def upper_bound(k: int, n: int, level: float = 0.95) -> float | None:
    """One-sided Clopper–Pearson upper bound of a rate with ``k`` events in ``n`` trials (``1 - 0.05^(1/n)`` for
    k = 0 at 95 %: "0 violations in 200 flights" bounds the rate below 1.5 %); None without trials."""
    if n == 0:
        return None
    if k >= n:
        return 1.0
    from scipy.stats import beta

    return float(beta.ppf(level, k + 1, n - k))


def safety(flights: pl.DataFrame) -> dict:
    """Per planner and filter (``<planner>/<filter>``) over every closed-loop flight it flew (the proposed planner's
    safety sample included): flights, separation violations (a pair below d_min), obstacle entries (an obstacle
    inflated by d_min_obs entered) and entries of the obstacle itself, each with its 95 % upper bound on the rate
    per flight, and the smallest separation and clearance (reports/eval/compare.json ``safety``)."""
    out = {}
    for (name, filt), g in flights.group_by("planner", "filter", maintain_order=True):
        n = g.height
        sep = int(g["sep_violated"].sum())
        obs = int(g["obs_entered"].sum())
        inside = int((g["inside_obstacle_s"] > 0).sum())
        out[f"{name}/{filt}"] = {
            "flights": n, "missions": int(g["mission_id"].n_unique()),
            "separation_violations": sep, "separation_violation_ub95": upper_bound(sep, n),
            "obstacle_entries": obs, "obstacle_entry_ub95": upper_bound(obs, n),
            "obstacle_body_entries": inside,
            "min_separation_m": _f(float(g["min_sep"].min())) if n else None,
            "min_clearance_m": _f(float(g["min_obs_clear"].min())) if n else None,
        }
    return dict(sorted(out.items()))


def efficiency(flights: pl.DataFrame) -> dict:
    """The motion level's efficiency (issue 24 §3), per planner and filter (``<planner>/<filter>``) over the flights
    given (the shared ones: the same missions for every planner): closed-loop makespan / the nominal completion time
    of the routes flown, by N bucket and over all, and where a UAV's time goes (mean UAV-seconds per flight phase per
    UAV, and the mean speed while cruising) — reports/eval/compare.json ``efficiency``."""
    f = flights.filter(pl.col("makespan").is_finite() & (pl.col("nominal_s") > 0)).with_columns(
        ratio=pl.col("makespan") / pl.col("nominal_s"), key=pl.col("planner") + "/" + pl.col("filter"),
        N=pl.col("n_targets").map_elements(lambda n: int(n_bucket(int(n))), return_dtype=pl.Int64))
    by_n: dict = {}
    for (n, key), g in f.sort("N", "key").group_by("N", "key", maintain_order=True):
        by_n.setdefault(str(n), {})[key] = {"ratio": _f(float(g["ratio"].mean())), "flights": g.height}
    phases = {}
    for (key,), g in f.sort("key").group_by("key", maintain_order=True):
        u = g["n_uavs"].cast(pl.Float64).clip(lower_bound=1.0)
        phases[key] = {"ratio": _f(float(g["ratio"].mean())), "ratio_median": _f(float(g["ratio"].median())),
                       **{f"{c}_s_per_uav": _f(float((g[f"t_{c}"] / u).mean())) for c in
                          ("hover", "depart", "cruise", "approach")},
                       "cruise_speed": _f(float(g["v_cruise"].drop_nans().mean())) if g.height else None}
    return {"by_n": by_n, "planners": phases}
