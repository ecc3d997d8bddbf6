"""The results page: the planners table marks the right best, the findings quote the numbers they are given, and
the page (with every interactive chart) draws offline in headless Chromium with the claims above the first figure."""
from __future__ import annotations

import re

import polars as pl

from pipeline.evaluation.claims import Claim
from pipeline.evaluation.summary import PLOT_METRICS
from pipeline.reports import charts as C
from pipeline.reports.findings import COLUMNS, compare_table, demo_counts, findings, run_facts
from pipeline.reports.page import PageInputs, section_of, write_page
from pipeline.reports.report import Figure, Table
from tests.browser import look, not_blank

PLANNERS = ("proposed", "ga_rf", "insertion")


def _ci(m, lo, hi, n=100):
    return {"mean": m, "ci_lo": lo, "ci_hi": hi, "n": n}


COMPARE = {
    "planners": {
        "proposed": {"objective_ratio": _ci(1.02, 1.01, 1.03), "distance": _ci(5000, 4900, 5100),
                     "division_ari": _ci(0.8, 0.7, 0.9)},
        "ga_rf": {"objective_ratio": _ci(1.0, 1.0, 1.0), "distance": _ci(5050, 4950, 5150),
                  "division_ari": _ci(1.0, 1.0, 1.0)},
        "insertion": {"objective_ratio": _ci(1.10, 1.08, 1.12), "distance": _ci(5600, 5500, 5700),
                      "division_ari": _ci(0.5, 0.4, 0.6)},
        "proposed/ekf": {"makespan": _ci(230, 220, 240, 200), "rmse_est": _ci(0.9, 0.8, 1.0, 200)},
        "proposed/pf": {"makespan": _ci(231, 221, 241, 200), "rmse_est": _ci(1.4, 1.3, 1.5, 200)},
        "ga_rf/ekf": {"makespan": _ci(250, 245, 255, 50), "rmse_est": _ci(2.0, 1.9, 2.1, 50)},
        "insertion/ekf": {"makespan": _ci(260, 250, 270, 50)},
    },
    "safety": {"proposed/ekf": {"flights": 200, "separation_violations": 0, "obstacle_entries": 0,
                                "separation_violation_ub95": 0.0148, "min_clearance_m": 11.6},
               "proposed/pf": {"flights": 200, "separation_violations": 0, "obstacle_entries": 0,
                               "separation_violation_ub95": 0.0148, "min_clearance_m": 12.0}},
    "efficiency": {"planners": {"proposed/ekf": {"ratio": 1.098}, "ga_rf/ekf": {"ratio": 1.102}}},
}


def test_the_best_of_each_column_is_marked_and_ties_are_told_apart():
    labels, rows = compare_table(COMPARE, PLANNERS, ("ekf", "pf"))
    assert labels == ["proposed (active inference) (EKF)", "proposed (active inference) (PF)", "GA–RF expert",
                      "cheapest insertion + 2-opt"]
    col = {c.key: j for j, c in enumerate(COLUMNS)}
    best = {k: [i for i, r in enumerate(rows) if r[j].best] for k, j in col.items()}
    assert best["objective_ratio"] == [0] and not rows[0][col["objective_ratio"]].tied   # the expert: the reference
    assert best["distance"] == [0] and rows[0][col["distance"]].tied                     # 4900–5100 overlaps 4950–
    assert best["division_ari"] == [0]                                                   # higher is better
    assert best["makespan"] == [0] and rows[0][col["makespan"]].tied                     # EKF 230 vs PF 231
    assert best["rmse_est"] == [0] and not rows[0][col["rmse_est"]].tied
    assert best["n_uavs"] == [] and best["min_sep"] == []                                # no direction: no mark
    assert rows[1][col["distance"]].mean is None                                         # PF row: closed loop only
    assert rows[0][col["distance"]].text(COLUMNS[col["distance"]]) == ("5.00", "[4.90, 5.10]")


def test_findings_quote_the_numbers_and_link_their_evidence():
    claims = [Claim("a", "p", "m", True), Claim("b", "p", "m", False), Claim("c", "p", "m", None)]
    ab = {"learning_curve": [{"demonstrations": 50, "cost_vs_expert": 1.2}, {"demonstrations": 5000,
                                                                              "cost_vs_expert": 1.02}],
          "targets": {"learning_curve_falls": True}}
    real = {"experiments": [{"synthetic": True}, {"synthetic": False}]}
    f = findings(COMPARE, claims, PLANNERS, ("ekf", "pf"), ab, real)
    assert 3 <= len(f) <= 5
    text = " | ".join(x.text for x in f)
    assert "1.020× the GA–RF expert's (95 % CI 1.010–1.030)" in text and "cheapest insertion + 2-opt, 1.100×" in text
    assert "0 separation violations and 0 obstacle entries in 200 + 200 flights" in text and "1.48 %" in text
    assert "1.098×" in text and "1.102×" in text and "from 50 to 5,000 demonstrations" in text
    assert "1 of 3 claims held, 1 did not, 1 not measurable" in text and "1 of them real logs" in text
    assert [x.href for x in f] == ["#planners", "#safety", "#safety", "#ablations", "#claims"]
    assert findings({}, [], PLANNERS, ("ekf",), {}, {}) == []            # nothing measured: nothing said


def test_tables_and_figures_find_their_section():
    assert section_of("Fig. 12 — proposed vs Q-learning") == "by-n"
    assert section_of("Fig. 3a — world model x") == "expert" and section_of("Fig. 2 — a GA–RF") == "expert"
    assert section_of("Fig. 9–10 — filters") == "filters" and section_of("Fig. 21 — belief") == "real"
    assert section_of("Synthetic pilot_sim experiments: success") == "synthetic"
    assert section_of("Safety: every closed-loop flight") == "safety"
    assert section_of("something new") == "more"


def _summary():
    rows = [{"N": n, **{p: v + n / 100 for p, v in zip(PLANNERS, (1.0, 1.1, 1.2))},
             **{f"{p}_lo": v for p, v in zip(PLANNERS, (0.9, 1.0, 1.1))},
             **{f"{p}_hi": v + 0.3 for p, v in zip(PLANNERS, (1.0, 1.1, 1.2))}, **{f"{p}_n": 20 for p in PLANNERS}}
            for n in (10, 20, 30)]
    return {k: {"label": lab, "by_n": rows} for k, (_, _, lab) in list(PLOT_METRICS.items())[:3]}


def test_the_page_draws_offline_with_the_claims_before_the_first_figure(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (tmp_path / "figures").mkdir()
    for name in ("fig02_a.png", "fig12_b.png"):
        plt.figure(figsize=(3, 2))
        plt.plot([0, 1], [0, 1])
        plt.savefig(tmp_path / "figures" / name)
        plt.close()
    (tmp_path / "timings").mkdir()
    (tmp_path / "timings/run.js").write_text('window.__run = {"commit": "abc123"};')
    ab = {"rule": "r", "variants": [{"label": "default", "cost_vs_expert": 1.02, "ci_lo": 1.0, "ci_hi": 1.04,
                                     "group": "rule", "missions": 10}],
          "learning_curve": [{"demonstrations": 50, "cost_vs_expert": 1.2, "ci_lo": 1.1, "ci_hi": 1.3},
                             {"demonstrations": 500, "cost_vs_expert": 1.05, "ci_lo": 1.0, "ci_hi": 1.1}]}
    charts = [c for c in (C.by_n_chart(_summary(), PLANNERS, PLOT_METRICS), C.ablation_chart(ab),
                          C.learning_curve_chart(ab), C.filters_chart(COMPARE, ("ekf", "pf"))) if c]
    assert len(charts) == 4
    costs = pl.DataFrame({"mission_id": [1, 2, 3], "safety": ["safe", "repaired", "rejected"]})
    facts = run_facts({"params_sha256": "p" * 16, "inputs": {"a": "b"}, "packages": {"x": "1"}}, demo_counts(costs),
                      COMPARE,
                      {"experiments": [{"synthetic": True}]})
    got = (facts.solved, facts.demonstrations, facts.repaired, facts.rejected, facts.test_missions)
    assert got == (3, 2, 1, 1, 100)
    claims = [Claim("`T` held", "p", "m", True), Claim("b", "p", "m", False)]
    page = write_page(tmp_path / "index.html", [Table("By number of targets", ["N"], [["10"]])],
                      [Figure("figures/fig02_a.png", "Fig. 2 — a", "cap"), Figure("figures/fig12_b.png", "Fig. 12 — b",
                                                                                  "cap")], claims,
                      PageInputs(facts, findings(COMPARE, claims, PLANNERS, ("ekf", "pf"), ab, {}),
                                 compare_table(COMPARE, PLANNERS, ("ekf", "pf")), charts))
    text = page.read_text()
    body = text[text.index('<header class="top">'):]   # (the inlined Vega bundle in <head> has "<img" strings)
    assert body.index('id="claims"') < body.index("<img ") and "<code>T</code> held" in body
    assert not re.search(r"""(src|href)=["']https?:""", text)
    for width in (1400, 400):
        title, dom, shot = look(page, tmp_path / f"w{width}", width, 1800)
        assert title == "ok 4 charts 2 images", f"{width}px: {title}"
        assert dom.count("<svg") >= 4 and "abc123" in dom
        assert not_blank(shot) > 0.05
