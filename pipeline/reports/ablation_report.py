"""The attribution section of the report (what decides the plan) and the sentences that say, for one decision,
what chose its candidate — both written from the data (reports/eval/ablations.json, the candidate tables)."""
from __future__ import annotations

import numpy as np
import polars as pl

from pipeline.reports.report import Figure, Table, fmt

__all__ = ["ablation_section", "level_sentence"]

LEVELS = ("mission", "route", "motion")


def _pct(x) -> str:
    return "–" if x is None else f"{100 * x:.0f} %"


def level_sentence(level: str, t: pl.DataFrame, tol: float) -> str:
    """What chose the selected candidate of one decision's table: Δ (the least Δ, alone or within the tie
    tolerance, then the cost among those), or — where every Δ lies within the tolerance — the cost tie-break alone;
    or, under another rule, its score although another candidate had less Δ."""
    if t.height == 0 or not t["selected"].any():
        return f"{level}: no candidates"
    d = t["delta"].to_numpy()
    sel = int(np.flatnonzero(t["selected"].to_numpy())[0])
    lo, hi = float(np.nanmin(d)), float(np.nanmax(d))
    band = int((d <= lo + tol).sum())
    head = f"{level} ({t.height} candidates, Δ {lo:.2f}–{hi:.2f} nats)"
    if hi - lo <= tol:
        return f"{head}: Δ is flat here (every candidate within {tol:g} nats), so the cost tie-break chose"
    if d[sel] > lo + tol:
        return (f"{head}: the selected candidate's Δ {d[sel]:.2f} is not the least — its score under the rule "
                "chose it")
    if band > 1:
        return (f"{head}: the least Δ chose, {band} candidates within the {tol:g}-nat tolerance, the cheapest of them "
                "executed")
    return f"{head}: the least Δ chose (the executed candidate is the only one within {tol:g} nats of it)"


def ablation_section(ab: dict) -> tuple[list[Table], list[Figure]]:
    """(tables, figures) of the attribution: the variant table with its decision shares, the learning curve, and the
    targets it was built to check."""
    if not ab.get("variants"):
        return [], []
    rows = []
    for r in ab["variants"]:
        rows.append([r["label"] + (f" (= {r['same_as']})" if r.get("same_as") else ""),
                     fmt(r["cost_vs_expert"], 4), f"[{fmt(r['ci_lo'], 4)}, {fmt(r['ci_hi'], 4)}]", fmt(r["p90"], 3),
                     fmt(r["uavs"], 2), *(_pct(r.get(f"{lvl}_argmin_share")) for lvl in LEVELS),
                     *(_pct(r.get(f"{lvl}_tie_share")) for lvl in LEVELS),
                     _pct(r.get("model_allocation_share"))])
    by = {r["variant"]: r for r in ab["variants"]}
    d = by.get("default", {})
    t = ab.get("targets", {})
    note = (f"Every variant plans the same {d.get('missions', '–')} unseen test missions (plan level: allocation, "
            f"orders and each UAV's first motion decision); plan cost under the expert's own objective over the "
            f"expert's demonstration. The default rule: {ab.get('rule')}. Decision shares over each level's decisions "
            "(a route decision per UAV): \"argmin Δ\" = the executed candidate within 0.05 nats of the least Δ; "
            "\"tie\" = "
            "the cost tie-break chose a candidate other than the least score; \"model\" = the allocation came from a "
            "phrase or a word cover of the world model, not a sweep. Plan latency per variant (measured on this "
            "machine, so not in this file): reports/timings/latency.md. Source: reports/eval/ablations.json.")
    tables = [Table("What decides the plan: ablations and the learning curve",
                    ["variant", "cost / expert", "95 % interval", "p90", "UAVs", "argmin Δ mission", "route",
                     "motion", "tie mission", "route", "motion", "model allocation"], rows, note=note)]
    curve, mo = ab.get("learning_curve", []), ab.get("learning_curve_model_only", [])
    flat = by.get("flat", {})
    cap = ("Plan cost / expert's on the test missions (mean, 95 % interval) against the number of training "
           "demonstrations the world model was fitted on (nested subsets: "
           + ", ".join(f"{r['demonstrations']:,} → {fmt(r['cost_vs_expert'], 3)}" for r in curve)
           + "); model only (no sweeps, generic orders or polish): "
           + ", ".join(f"{r['demonstrations']:,} → {fmt(r['cost_vs_expert'], 3)}" for r in mo)
           + f". Flat world model (no learning): {fmt(flat.get('cost_vs_expert'), 3)}. "
           + ("The default planner's curve falls by more than its intervals" if t.get("learning_curve_falls")
              else "The default planner's curve does not fall by more than its intervals: its sweeps, generic orders "
                   "and polish make up for a small model")
           + "; " + ("the model-only curve falls by more than its intervals — what the world model learns is what "
                     "those plans are made of" if t.get("learning_curve_model_only_falls")
                     else "the model-only curve does not fall by more than its intervals")
           + f". Rule: {ab.get('rule')}. Not in the paper.")
    figs = [Figure("figures/fig_learning_curve.png", "Learning curve — plan cost vs demonstrations", cap)]
    return tables, figs
