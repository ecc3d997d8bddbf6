"""The whole report from its inputs: :func:`build_report` draws every figure and returns the :class:`Report` — its
tables, figures and claims in the order ``REPORT.md`` and ``index.html`` show them. The ``report`` stage only loads
the inputs (paths from dvc.yaml) and writes the files."""

from __future__ import annotations

from dataclasses import dataclass, field

from pipeline.evaluation.claims import Claim, ClaimInputs, claims
from pipeline.reports.ablation_report import ablation_section
from pipeline.reports.real_report import real_section
from pipeline.reports.report import Figure, Table
from pipeline.reports.sim_report import SimReportInputs, sim_section

__all__ = ["ReportInputs", "Report", "build_report"]


@dataclass(frozen=True, eq=False)
class ReportInputs:
    """Everything the report reads: the simulated half (:class:`SimReportInputs`), the ablations, belief and
    real-flight results (reports/eval/{ablations,belief,real}.json) and the latencies measured on this machine
    (reports/timings/latency.json; empty when not measured here: the latency claim is then not measurable)."""

    sim: SimReportInputs
    ablations: dict
    belief: dict
    real: dict
    latency: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Report:
    tables: list[Table]
    figures: list[Figure]
    claims: list[Claim]


def build_report(inp: ReportInputs) -> Report:
    """Draw every figure (into ``inp.sim.fig_dir``) and assemble the sections: the planners compared, the ablations,
    the rest of the simulated evaluation, the real flights; then the claims computed from the same inputs."""
    sim_tables, sim_figs = sim_section(inp.sim)
    ab_tables, ab_figs = ablation_section(inp.ablations)
    real_tables, real_figs = real_section(inp.belief, inp.real)
    s = inp.sim
    checks = claims(ClaimInputs(compare=s.compare, summary=s.summary, headline=s.headline, ablations=inp.ablations,
                                belief=inp.belief, real=inp.real, latency=inp.latency,
                                filters=tuple(s.params.evaluate_sim.filters)))
    return Report(sim_tables[:1] + ab_tables + sim_tables[1:] + real_tables, sim_figs + ab_figs + real_figs, checks)
