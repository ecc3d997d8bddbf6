"""The whole report in two steps, so that a dropped-in flight log re-draws nothing simulated:

- :func:`pipeline.reports.sim_report.sim_part` (stage ``report_sim``) draws every figure of the simulated
  evaluation and the ablations and returns their tables and figures as a :class:`SimSection` (written to
  ``reports/sections/sim.json``), with the hashes of its inputs and the counts of the demonstrations;
- :func:`assemble` (stage ``report``) adds the real-flight section and the claims computed from the JSON results
  (reports/eval/*.json): the :class:`Report` that ``REPORT.md`` and ``index.html`` show, in their order; and
  :func:`page_inputs` the results page's facts, findings, planners table and interactive charts."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from pipeline.evaluation.claims import Claim, ClaimInputs, claims
from pipeline.evaluation.summary import PLOT_METRICS, Headline
from pipeline.reports import charts as C
from pipeline.reports.findings import compare_table, findings, run_facts
from pipeline.reports.page import PageInputs
from pipeline.reports.real_report import real_section
from pipeline.reports.report import Figure, Table

__all__ = ["SimSection", "Results", "Report", "assemble", "page_inputs"]


@dataclass(frozen=True)
class SimSection:
    """The simulated half of the report, drawn: its tables (the planners table first), the ablation tables, every
    figure (simulated, then the ablations'), the sha256 of its inputs and the demonstrations' counts."""

    tables: list[Table]
    ablation_tables: list[Table]
    figures: list[Figure]
    inputs: dict = field(default_factory=dict)
    demos: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict) -> SimSection:
        return cls([Table(**t) for t in d["tables"]], [Table(**t) for t in d["ablation_tables"]],
                   [Figure(**f) for f in d["figures"]], d.get("inputs", {}), d.get("demos", {}))


@dataclass(frozen=True)
class Results:
    """The JSON results the assembly reads (reports/eval/*.json) and the latencies measured here (reports/timings/
    latency.json; empty when not measured: the latency claim is then not measurable)."""

    headline: dict
    summary: dict
    compare: dict
    ablations: dict
    belief: dict
    real: dict
    latency: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Report:
    tables: list[Table]
    figures: list[Figure]
    claims: list[Claim]


def assemble(sec: SimSection, r: Results, filters) -> Report:
    """The planners compared, the ablations, the rest of the simulated evaluation, the real flights; then the claims
    computed from the same results."""
    real_tables, real_figs = real_section(r.belief, r.real)
    checks = claims(ClaimInputs(compare=r.compare, summary=r.summary, headline=Headline.from_json(r.headline),
                                ablations=r.ablations, belief=r.belief, real=r.real, latency=r.latency,
                                filters=tuple(filters)))
    return Report(sec.tables[:1] + sec.ablation_tables + sec.tables[1:] + real_tables, sec.figures + real_figs, checks)


def page_inputs(info: dict, sec: SimSection, r: Results, checks: list[Claim], planners, filters) -> PageInputs:
    """The results page's facts of the run, headline findings, planners table and interactive charts."""
    charts = [c for c in (C.by_n_chart(r.summary, planners, PLOT_METRICS), C.ablation_chart(r.ablations),
                          C.learning_curve_chart(r.ablations), C.filters_chart(r.compare, filters)) if c]
    return PageInputs(run_facts(info, sec.demos, r.compare, r.real),
                      findings(r.compare, checks, planners, filters, r.ablations, r.real),
                      compare_table(r.compare, planners, filters), charts)
