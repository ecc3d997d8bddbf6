"""``reports/index.html``: the results page. It leads with the answer — what was run, the headline findings
(sentences from the numbers, each linking to its evidence) and the claims with clear marks — then the sections
behind a sticky table of contents: planners compared (values with their 95 % intervals, the best per column
marked), by N, ablations and the learning curve, the expert and the world model, the online decision, the
filters, safety and efficiency, real flights (real experiments apart from synthetic), reproducibility.

Every figure is numbered, captioned from the data and linked to its PNG and to the file behind it; the
interactive charts (:mod:`pipeline.reports.charts`) share one inlined Vega bundle, so the page needs no network.
Every string is ``html.escape``-d (attributes included); a :class:`~pipeline.reports.markdown.Markdown` string
(code-written) gets its backticks and ``**bold**`` rendered after escaping. The page's scripts report in its title
what a headless browser found ("ok N charts M images", "failed: <url>", "missing: <img>", "error: <msg>").

The commit of the run is not on the page (the page is a DVC output and must be the same bytes at every commit):
the page loads it from ``timings/run.js``, which the report stage writes next to ``timings/latency.md``."""

from __future__ import annotations

import html
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.evaluation.claims import Claim
from pipeline.io import write_text
from pipeline.reports import vega
from pipeline.reports.charts import Chart
from pipeline.reports.findings import COLUMNS, Cell, Finding, RunFacts
from pipeline.reports.markdown import Markdown

__all__ = ["PageInputs", "SECTIONS", "section_of", "source_of", "write_page", "RUN_JS"]

RUN_JS = "timings/run.js"

# (id, title, regex over table and figure titles, chart ids): the first match places a table or figure
SECTIONS = (
    ("planners", "Planners compared", r"^(Headline numbers by planner|The proposed planner against)", ()),
    ("by-n", "By number of targets N", r"^(By number of targets|Fig\. 1[2-8]\b)", ("chart-by-n",)),
    ("ablations", "Ablations and the learning curve", r"(ablation|[Ll]earning curve|What decides the plan)",
     ("chart-ablations", "chart-learning-curve")),
    ("expert", "The expert and the world model", r"^Fig\. (2|3[a-z]?)\b", ()),
    ("decision", "The online decision", r"^Fig\. [4-8]\b", ()),
    ("filters", "The filters", r"^Fig\. (9|1[01])\b", ("chart-filters",)),
    ("safety", "Safety and efficiency", r"^(Safety|Motion efficiency|Where a UAV)", ()),
    ("real", "Real flights", r"^(Real flights|Belief correction|Fig\. (19|2[0-5])\b)", ()),
    ("synthetic", "Synthetic flight experiments", r"^Synthetic", ()),
    ("more", "More results", r".", ()),
)
# the file behind a figure (relative to reports/), by its PNG's name
SOURCES = ((r"^figures/fig02", "../data/demos/costs"), (r"^figures/worldmodel_", "worldmodel.json"),
           (r"^figures/fig(0[4-9]|1[01])", "../data/eval/sim_logs.parquet"),
           (r"^figures/fig1[2-8]", "eval/summary.json"), (r"^figures/fig_learning", "eval/ablations.json"),
           (r"^figures/fig(19|2[0-2])", "eval/belief.json"), (r"^figures/fig2[3-5]", "eval/real.json"))


def section_of(title: str) -> str:
    return next(s for s, _, rx, _ in SECTIONS if re.search(rx, title))


def source_of(file: str) -> str | None:
    return next((src for rx, src in SOURCES if re.search(rx, file)), None)


@dataclass(frozen=True, eq=False)
class PageInputs:
    """What the page shows beyond the tables, figures and claims of the report."""

    facts: RunFacts | None = None
    findings: list[Finding] = field(default_factory=list)
    compare: tuple[list[str], list[list[Cell]]] | None = None    # findings.compare_table
    charts: list[Chart] = field(default_factory=list)


_E = html.escape


def _md(s) -> str:
    """Escaped text; a :class:`Markdown` string (code-written) gets `code` and **bold** rendered."""
    t = _E(str(s))
    if isinstance(s, Markdown):
        t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
        t = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", t)
    return t


def _table(header, rows, cls="") -> str:
    h = "".join(f"<th>{_E(x)}</th>" for x in header)
    b = "".join("<tr>" + "".join(f"<td>{_md(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f'<div class="scroll"><table class="{cls}"><thead><tr>{h}</tr></thead><tbody>{b}</tbody></table></div>'


_MARK = {True: ('<span class="mark held">✓ held</span>'), False: '<span class="mark no">✗ did not hold</span>',
         None: '<span class="mark na">– not measurable</span>'}


def _claims(checks: list[Claim]) -> str:
    held = sum(1 for c in checks if c.held)
    no = sum(1 for c in checks if c.held is False)
    out = [f'<p class="tally"><span class="mark held">✓ {held} held</span> <span class="mark no">✗ {no} did not '
           f'hold</span> <span class="mark na">– {len(checks) - held - no} not measurable</span> — each verdict '
           "computed from this run's outputs (where the paper compares, both 95 % intervals must be apart).</p>"]
    for title, group in (("The paper's claims", [c for c in checks if not c.beyond]),
                         ("Beyond the paper", [c for c in checks if c.beyond])):
        if not group:
            continue
        rows = "".join(f'<tr class="v-{ {True: "held", False: "no", None: "na"}[c.held]}"><td>{_MARK[c.held]}</td>'
                       f'<td>{_md(Markdown(c.text))}</td><td data-label="paper">{_md(Markdown(c.paper))}</td>'
                       f'<td data-label="measured">{_E(c.measured)}</td></tr>' for c in group)
        out.append(f'<h3>{_E(title)}</h3><div class="scroll"><table class="claims"><thead><tr><th>verdict</th>'
                   f"<th>claim (as tested)</th><th>paper</th><th>measured</th></tr></thead><tbody>{rows}</tbody>"
                   "</table></div>")
    return "".join(out)


def _compare(labels: list[str], rows: list[list[Cell]]) -> str:
    head = "".join(f"<th>{_E(c.label)}" + (f" [{_E(c.unit)}]" if c.unit else "")
                   + ({"low": " ↓", "high": " ↑"}.get(c.better, "")) + "</th>" for c in COLUMNS)
    body = []
    for lab, r in zip(labels, rows):
        cells = []
        for c, x in zip(COLUMNS, r):
            v, ci = x.text(c)
            cls = ("best tied" if x.tied else "best") if x.best else ""
            star = ('<span class="star" title="best mean; its 95 % interval overlaps the runner-up\'s">☆</span>'
                    if x.tied else '<span class="star" title="best, beyond the runner-up\'s 95 % interval">★</span>'
                    ) if x.best else ""
            cells.append(f'<td class="{cls}">{star}{_E(v)}<span class="ci">{_E(ci)}</span></td>')
        body.append(f"<tr><th>{_E(lab)}</th>{''.join(cells)}</tr>")
    return ('<div class="scroll"><table class="compare"><thead><tr><th>planner</th>' + head + "</tr></thead><tbody>"
            + "".join(body) + "</tbody></table></div>"
            '<p class="note">Mean with its 95 % interval; ↓/↑: lower/higher is better; ★ best (beyond the runner-up\'s '
            "interval), ☆ best mean within the runner-up's interval. Plan columns over every unseen test mission; "
            "closed-loop columns (makespan, separation, RMSE) over the closed-loop flights. Source: "
            '<a href="eval/compare.json">eval/compare.json</a>.</p>')


def _facts(f: RunFacts | None) -> str:
    if f is None:
        return ""

    def n(x):
        return "–" if x is None else f"{x:,}"
    items = [("commit", '<span id="run-commit">(see timings/run.js)</span>'),
             ("params.yaml", f"<code>{_E(f.params_sha256)}</code>"),
             ("expert plans", f"{n(f.demonstrations)} of {n(f.solved)} missions (train and test) solved safely by "
                              f"the GA–RF expert: {n(f.repaired)} repaired, {n(f.rejected)} rejected (no "
                              "demonstration)"),
             ("test missions", f"{n(f.test_missions)} unseen, every planner"),
             ("closed-loop flights", f"{n(f.closed_loop_flights)} of the proposed planner"),
             ("flight experiments", f"{f.real_experiments} real (data/raw/flights/), {f.synthetic_experiments} "
                                    "synthetic")]
    return '<dl class="facts">' + "".join(f"<dt>{_E(k)}</dt><dd>{v}</dd>" for k, v in items) + "</dl>"


_PAPER_FIG = re.compile(r"^(Fig\. [0-9]+[a-z]?(?:[–-][0-9]+)?) — (.*)$")


def _figure(i: int, f) -> str:
    """Figure ``i`` of the page; a title "Fig. 13 — x" (the paper's number) reads "Figure i (paper Fig. 13). x"."""
    src = source_of(f.file)
    links = f'<a href="{_E(f.file)}">PNG</a>' + (f' · data: <a href="{_E(src)}">{_E(src)}</a>' if src else "")
    m = _PAPER_FIG.match(f.title)
    num, title = (f"Figure {i} (paper {m.group(1)}).", m.group(2)) if m else (f"Figure {i}.", f.title)
    return (f'<figure id="figure-{i}"><img src="{_E(f.file)}" alt="{_E(f.title)}" loading="lazy">'
            f"<figcaption><strong>{_E(num)}</strong> {_E(title[:1].upper() + title[1:])}. {_E(f.caption)} "
            f'<span class="links">{links}</span></figcaption></figure>')


def _chart(c: Chart) -> str:
    spec = json.dumps(c.spec, sort_keys=True, ensure_ascii=True).replace("</", "<\\/").replace("<!--", "<\\!--")
    return (f'<figure class="chart-fig" id="{_E(c.id)}-fig"><h3>{_E(c.title)}</h3><div class="chart" id="{_E(c.id)}">'
            f'</div><figcaption>{_E(c.caption)} <span class="links">data: <a href="{_E(c.source)}">{_E(c.source)}</a>'
            f'</span></figcaption><script>vegaEmbed("#{_E(c.id)}", {spec}, {{"actions": false, "renderer": "svg"}})'
            '.catch(function (e) { document.title = "error: " + e; });</script></figure>')


CSS = """
:root{--fg:#1b1f24;--mut:#5b6470;--line:#d8dde3;--bg:#fff;--soft:#f5f7f9;--acc:#1f5fa8}
*{box-sizing:border-box}
body{margin:0;font:15px/1.5 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;color:var(--fg)}
header.top{padding:1.2em 2em;background:#0f2a47;color:#fff}header.top h1{margin:0;font-size:1.5em}
header.top p{margin:.3em 0 0;color:#c9d6e6}header.top code{background:rgba(255,255,255,.15);color:#fff}
.layout{display:grid;grid-template-columns:230px minmax(0,1fr);gap:2em;max-width:1500px;margin:auto;padding:0 2em}
nav.toc{position:sticky;top:0;align-self:start;max-height:100vh;overflow:auto;padding:1em 0;font-size:14px}
nav.toc a{display:block;padding:.25em .5em;color:var(--acc);text-decoration:none;border-left:3px solid transparent}
nav.toc a:hover{border-left-color:var(--acc);background:var(--soft)}
main{min-width:0;padding-bottom:4em}h2{margin-top:2em;border-bottom:2px solid var(--line);padding-bottom:.2em}
section{scroll-margin-top:1em}
dl.facts{display:grid;grid-template-columns:max-content 1fr;gap:.2em 1em;background:var(--soft);padding:1em;
border-radius:6px}dl.facts dt{color:var(--mut)}dl.facts dd{margin:0}
ol.findings{padding-left:1.4em}ol.findings li{margin:.5em 0;font-size:16px}ol.findings a{font-size:13px}
.scroll{overflow-x:auto}table{border-collapse:collapse;font-size:13px;margin:.5em 0}
td,th{border-bottom:1px solid var(--line);padding:4px 8px;text-align:left;vertical-align:top}
thead th{background:var(--soft);position:sticky;top:0}
table.compare td{white-space:nowrap;text-align:right}table.compare .ci{display:block;color:var(--mut);font-size:11px}
table.compare td.best{background:#e7f4ea;font-weight:600}table.compare td.best.tied{background:#f3f8f4}
.star{color:#1a7f37;margin-right:.2em}
.mark{display:inline-block;padding:0 .5em;border-radius:9px;font-size:12px;white-space:nowrap}
.mark.held{background:#dcf3e3;color:#0f5a2a}.mark.no{background:#fbe0e0;color:#8a1111}.mark.na{background:#eceff2;color:#555}
tr.v-no td{background:#fff6f6}
figure{margin:1.5em 0}figure img{max-width:100%;height:auto;border:1px solid var(--line)}
figcaption{font-size:13px;color:#333}.links{color:var(--mut)}.links a{color:var(--acc)}
.chart{width:100%;min-height:200px}.note{font-size:13px;color:var(--mut)}
code{background:var(--soft);padding:0 .25em;border-radius:3px;font-size:.92em}
@media (max-width:820px){.layout{display:block;padding:0 1em}nav.toc{position:sticky;top:0;z-index:2;
background:#fff;max-height:none;white-space:nowrap;overflow-x:auto;border-bottom:1px solid var(--line);padding:.3em 0}
nav.toc a{display:inline-block;border-left:none}header.top{padding:1em}dl.facts{grid-template-columns:1fr}
table.claims thead{display:none}table.claims,table.claims tbody,table.claims tr,table.claims td{display:block}
table.claims tr{border-bottom:2px solid var(--line);padding:.4em 0}table.claims td{border:none;padding:2px 4px}
table.claims td[data-label]::before{content:attr(data-label) ": ";color:var(--mut)}}
"""


def write_page(path: str | Path, tables, figures, checks: list[Claim], inputs: PageInputs | None = None) -> Path:
    """The results page (see the module docstring); ``tables``/``figures``/``checks`` are the report's."""
    inp = inputs or PageInputs()
    by_sec: dict[str, list[str]] = {s: [] for s, *_ in SECTIONS}
    for t in tables:
        by_sec[section_of(t.title)].append(
            f"<h3>{_E(t.title)}</h3>" + (f'<p class="note">{_md(Markdown(t.note))}</p>' if t.note else "")
            + _table(t.header, t.rows))
    charts = {c.id: c for c in inp.charts}
    for s, _, _, ids in SECTIONS:
        by_sec[s] += [_chart(charts[i]) for i in ids if i in charts]
    for i, f in enumerate(figures, 1):
        by_sec[section_of(f.title)].append(_figure(i, f))
    if inp.compare:
        by_sec["planners"].insert(0, _compare(*inp.compare))
    secs = [("run", "What was run", _facts(inp.facts)),
            ("findings", "Findings", "<ol class=\"findings\">" + "".join(
                f'<li>{_E(x.text)} <a href="{_E(x.href)}">evidence →</a></li>' for x in inp.findings) + "</ol>"
             if inp.findings else ""),
            ("claims", "Claims", _claims(checks) if checks else "")]
    secs += [(s, title, "".join(by_sec[s])) for s, title, *_ in SECTIONS]
    if inp.facts:
        secs.append(("repro", "Reproducibility", _table(["input", "sha256 (first 16 hex)"],
                                                        [[k, v] for k, v in inp.facts.inputs.items()])
                     + _table(["package", "version"], [[k, v] for k, v in inp.facts.packages.items()])
                     + '<p class="note">Rebuild: <code>make repro</code> (or <code>dvc repro</code>); the commit and '
                       'the latencies measured on this machine: <a href="timings/latency.md">timings/latency.md</a>.'
                       "</p>"))
    secs = [s for s in secs if s[2]]
    nav = "".join(f'<a href="#{s}">{_E(t)}</a>' for s, t, _ in secs)
    body = "".join(f'<section id="{s}"><h2>{_E(t)}</h2>{c}</section>' for s, t, c in secs)
    lib = vega.script(vega.bundle(vega.page_vl())) if inp.charts else ""
    run = (f'<script src="{RUN_JS}"></script><script>if (window.__run) document.getElementById("run-commit")'
           '.textContent = window.__run.commit;</script>') if inp.facts else ""
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1">
<title>loading</title>{vega.PROBE_SCRIPT}<style>{CSS}</style>{lib}</head><body>
<header class="top"><h1>Flying by Inference — results</h1><p>Active-inference world models for UAV swarms against
the GA–RF expert and the baselines, in simulation and on flight logs. Generated by <code>dvc repro</code> (stage
<code>report</code>) from the metrics; do not edit.</p></header>
<div class="layout"><nav class="toc">{nav}</nav><main>{body}</main></div>
{run}{vega.COUNT_SCRIPT}
</body></html>
"""
    return write_text(page, path)
