"""The interactive charts of ``reports/index.html``: Vega-Lite specs built with Altair from the same JSON the static
figures and the claims read (reports/eval/{summary,compare,ablations}.json), each with tooltips and a legend that
toggles its planners (click; shift-click for several). They render offline: the page inlines one Vega bundle
(:mod:`pipeline.reports.vega`) shared by every chart. A chart whose data the run lacks is not drawn (``None``).

Why Altair and not Plotly: the specs are small JSON (the data of a chart is a few hundred rows), the Vega bundle
(≈ 0.9 MB, once per page) is the one ``dvc plots show`` uses too, and Vega-Lite's legend-bound selections give
the per-planner toggles without custom JavaScript; Plotly's bundle alone is ≈ 3.5 MB."""

from __future__ import annotations

import math
from dataclasses import dataclass

import altair as alt

from pipeline.reports.common import PLANNER_LABELS

__all__ = ["Chart", "by_n_chart", "ablation_chart", "learning_curve_chart", "filters_chart", "PLANNER_HEX"]

PLANNER_HEX = {"proposed": "#1f77b4", "ga_rf": "#000000", "qlearning": "#d62728", "insertion": "#2ca02c",
               "pyvrp": "#9467bd", "ortools": "#ff7f0e"}


@dataclass(frozen=True)
class Chart:
    """One interactive chart: its anchor id, title, caption (from the data), the file its data come from and the
    Vega-Lite spec."""

    id: str
    title: str
    caption: str
    source: str
    spec: dict


def _num(x) -> float | None:
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else float(x)


def _colour(planners) -> alt.Scale:
    labels = [PLANNER_LABELS.get(p, p) for p in planners]
    return alt.Scale(domain=labels, range=[PLANNER_HEX.get(p, "#7f7f7f") for p in planners])


def _spec(chart) -> dict:
    return chart.properties(width="container").configure_view(stroke=None).to_dict()


def by_n_chart(summary: dict, planners, metrics: dict[str, tuple]) -> Chart | None:
    """Mean and 95 % interval by N of every per-N measure (``metrics``: PLOT_METRICS, name → (table, column,
    label)), one measure at a time (a drop-down), one line per planner."""
    rows = []
    for name, (*_, label) in metrics.items():
        for r in summary.get(name, {}).get("by_n", []):
            for p in planners:
                m = _num(r.get(p))
                if m is None:
                    continue
                rows.append({"measure": label, "N": int(r["N"]), "planner": PLANNER_LABELS.get(p, p), "mean": m,
                             "lo": _num(r.get(f"{p}_lo")), "hi": _num(r.get(f"{p}_hi")), "n": r.get(f"{p}_n")})
    if not rows:
        return None
    labels = list(dict.fromkeys(r["measure"] for r in rows))
    present = [p for p in planners if any(r["planner"] == PLANNER_LABELS.get(p, p) for r in rows)]
    pick = alt.selection_point(fields=["planner"], bind="legend", name="planner_by_n")
    measure = alt.param(name="measure_by_n", value=labels[0],
                        bind=alt.binding_select(options=labels, name="measure: "))
    base = alt.Chart(alt.Data(values=rows)).transform_filter(alt.datum.measure == measure)
    colour = alt.Color("planner:N", scale=_colour(present), title="planner (click to toggle)")
    tip = [alt.Tooltip("planner:N"), alt.Tooltip("N:Q"), alt.Tooltip("mean:Q", format=".4~g"),
           alt.Tooltip("lo:Q", title="95 % low", format=".4~g"), alt.Tooltip("hi:Q", title="95 % high", format=".4~g"),
           alt.Tooltip("n:Q", title="missions")]
    band = base.mark_area(opacity=0.15).encode(
        x="N:Q", y="lo:Q", y2="hi:Q", color=colour,
        opacity=alt.condition(pick, alt.value(0.15), alt.value(0.0)))
    ns = sorted({r["N"] for r in rows})
    line = base.mark_line(point=True).encode(
        x=alt.X("N:Q", title="targets N (bucket)", axis=alt.Axis(values=ns, format="d")),
        y=alt.Y("mean:Q", title="mean (95 % band)", scale=alt.Scale(zero=False)),
        color=colour, opacity=alt.condition(pick, alt.value(1.0), alt.value(0.08)), tooltip=tip)
    spec = _spec((band + line).add_params(pick, measure).properties(height=340))
    return Chart("chart-by-n", "Planners by number of targets N (interactive)",
                 f"{len(labels)} measures × {len(present)} planners; each point is the mean over the test missions of "
                 "that N with its 95 % interval as a band. Pick the measure above the chart; click a planner in the "
                 "legend to isolate it.", "eval/summary.json", spec)


def ablation_chart(ab: dict) -> Chart | None:
    """Plan cost / expert's per ablation variant, with its 95 % interval."""
    rows = [{"variant": r["label"], "cost": _num(r.get("cost_vs_expert")), "lo": _num(r.get("ci_lo")),
             "hi": _num(r.get("ci_hi")), "group": r.get("group", ""), "missions": r.get("missions"),
             "same as": r.get("same_as") or ""}
            for r in ab.get("variants", []) if _num(r.get("cost_vs_expert")) is not None]
    if not rows:
        return None
    order = [r["variant"] for r in sorted(rows, key=lambda r: r["cost"])]
    pick = alt.selection_point(fields=["group"], bind="legend", name="ablation_group")
    y = alt.Y("variant:N", sort=order, title=None)
    tip = [alt.Tooltip("variant:N"), alt.Tooltip("cost:Q", title="cost / expert", format=".4f"),
           alt.Tooltip("lo:Q", title="95 % low", format=".4f"), alt.Tooltip("hi:Q", title="95 % high", format=".4f"),
           alt.Tooltip("missions:Q"), alt.Tooltip("group:N"), alt.Tooltip("same as:N")]
    base = alt.Chart(alt.Data(values=rows))
    colour = alt.Color("group:N", title="group (click to toggle)")
    op = alt.condition(pick, alt.value(1.0), alt.value(0.1))
    bars = base.mark_rule(strokeWidth=2).encode(x=alt.X("lo:Q", title="plan cost / expert's (95 % interval)",
                                                        scale=alt.Scale(zero=False)), x2="hi:Q", y=y, color=colour,
                                                 opacity=op)
    pts = base.mark_point(filled=True, size=60).encode(x="cost:Q", y=y, color=colour, opacity=op, tooltip=tip)
    one = alt.Chart(alt.Data(values=[{"x": 1.0}])).mark_rule(strokeDash=[4, 4], color="#555").encode(x="x:Q")
    spec = _spec((bars + pts + one).add_params(pick).properties(height=max(160, 22 * len(rows))))
    return Chart("chart-ablations", "Ablations: plan cost relative to the expert (interactive)",
                 f"{len(rows)} variants of the planner, each planning the same unseen test missions; the dashed "
                 f"line is the expert (1.0). Rule of the default: {ab.get('rule', '–')}.", "eval/ablations.json", spec)


def learning_curve_chart(ab: dict) -> Chart | None:
    """Plan cost / expert's against the number of demonstrations learned from (log scale), for the default planner
    and the world model alone, with the no-learning floors as horizontal lines."""
    rows = []
    for key, who in (("learning_curve", "default planner"), ("learning_curve_model_only", "world model only")):
        for r in ab.get(key, []):
            if r.get("demonstrations") and _num(r.get("cost_vs_expert")) is not None:
                rows.append({"series": who, "demonstrations": int(r["demonstrations"]),
                             "cost": _num(r["cost_vs_expert"]), "lo": _num(r.get("ci_lo")),
                             "hi": _num(r.get("ci_hi"))})
    if len(rows) < 2:
        return None
    floors = [{"floor": f["label"], "cost": _num(f.get("cost_vs_expert"))} for f in ab.get("floors", [])
              if _num(f.get("cost_vs_expert")) is not None]
    pick = alt.selection_point(fields=["series"], bind="legend", name="curve_series")
    base = alt.Chart(alt.Data(values=rows))
    x = alt.X("demonstrations:Q", scale=alt.Scale(type="log"), title="demonstrations learned from (log)")
    colour = alt.Color("series:N", title="series (click to toggle)")
    tip = [alt.Tooltip("series:N"), alt.Tooltip("demonstrations:Q"),
           alt.Tooltip("cost:Q", title="cost / expert", format=".4f"),
           alt.Tooltip("lo:Q", title="95 % low", format=".4f"), alt.Tooltip("hi:Q", title="95 % high", format=".4f")]
    band = base.mark_area(opacity=0.15).encode(x=x, y="lo:Q", y2="hi:Q", color=colour,
                                               opacity=alt.condition(pick, alt.value(0.15), alt.value(0.0)))
    line = base.mark_line(point=True).encode(x=x, y=alt.Y("cost:Q", title="plan cost / expert's",
                                                          scale=alt.Scale(zero=False)),
                                             color=colour, opacity=alt.condition(pick, alt.value(1), alt.value(0.1)),
                                             tooltip=tip)
    layers = [band, line]
    if floors:
        layers.append(alt.Chart(alt.Data(values=floors)).mark_rule(strokeDash=[4, 4], color="#888").encode(
            y="cost:Q", tooltip=[alt.Tooltip("floor:N"), alt.Tooltip("cost:Q", format=".4f")]))
    spec = _spec(alt.layer(*layers).add_params(pick).properties(height=300))
    n = sorted({r["demonstrations"] for r in rows})
    return Chart("chart-learning-curve", "Learning curve (interactive)",
                 f"Plan cost / expert's of the planner learned from {n[0]} to {n[-1]} demonstrations "
                 "(mean, 95 % band); "
                 "dashed lines: the no-learning floors (hover for their names).", "eval/ablations.json", spec)


def filters_chart(compare: dict, filters) -> Chart | None:
    """Position RMSE of the estimate against the raw measurement, per planner and filter, with 95 % intervals."""
    rows = []
    for name, m in compare.get("planners", {}).items():
        if "/" not in name:
            continue
        planner, filt = name.split("/", 1)
        for key, what in (("rmse_est", "filter estimate"), ("rmse_raw", "raw measurement")):
            c = m.get(key) or {}
            if _num(c.get("mean")) is not None:
                rows.append({"flight": f"{PLANNER_LABELS.get(planner, planner)} / {filt}", "planner":
                             PLANNER_LABELS.get(planner, planner), "filter": filt, "what": what,
                             "rmse": _num(c["mean"]), "lo": _num(c.get("ci_lo")), "hi": _num(c.get("ci_hi")),
                             "flights": c.get("n")})
    if not rows:
        return None
    pick = alt.selection_point(fields=["what"], bind="legend", name="rmse_what")
    base = alt.Chart(alt.Data(values=rows))
    y = alt.Y("flight:N", title=None)
    colour = alt.Color("what:N", title="(click to toggle)", scale=alt.Scale(range=["#1f77b4", "#bbbbbb"]))
    op = alt.condition(pick, alt.value(1.0), alt.value(0.1))
    tip = [alt.Tooltip("flight:N"), alt.Tooltip("what:N"), alt.Tooltip("rmse:Q", title="RMSE [m]", format=".3f"),
           alt.Tooltip("lo:Q", title="95 % low", format=".3f"), alt.Tooltip("hi:Q", title="95 % high", format=".3f"),
           alt.Tooltip("flights:Q")]
    pts = base.mark_point(filled=True, size=70).encode(
        x=alt.X("rmse:Q", title="position RMSE [m] (95 % interval)"), y=y, color=colour, opacity=op, tooltip=tip,
        yOffset="what:N")
    err = base.mark_rule(strokeWidth=2).encode(x="lo:Q", x2="hi:Q", y=y, color=colour, opacity=op, yOffset="what:N")
    spec = _spec((err + pts).add_params(pick).properties(height=max(140, 40 * len({r["flight"] for r in rows}))))
    return Chart("chart-filters", "Filters: position error of the estimate and of the raw measurement (interactive)",
                 f"Closed-loop flights with the {', '.join(filters)} filters: the RMSE of the filtered position "
                 "against the truth next to that of the raw measurements it corrected.", "eval/compare.json", spec)
