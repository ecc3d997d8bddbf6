"""`reports/REPORT.md` (the page, `reports/index.html`: :mod:`pipeline.reports.page`), written by code from the
metrics (never by hand): what was run, the headline numbers, the table by N, every figure with a caption that puts
the measured claim next to the paper's, and the claims that did not hold.

Untrusted strings (log file names, flight and experiment ids, manifest names) reach the reports only as table
cells and ``Claim.measured``: the Markdown writers pass every cell through
:func:`~pipeline.reports.markdown.md_escape` (a :class:`~pipeline.reports.markdown.Markdown` cell is code-written
Markdown, kept as is), the HTML page ``html.escape``-s every string, attributes included. Titles, headers,
notes, captions and claim texts are written by code."""

from __future__ import annotations

import hashlib
import subprocess
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from pipeline.evaluation.claims import Claim, fmt
from pipeline.io import write_text
from pipeline.reports.common import PLANNER_LABELS
from pipeline.reports.markdown import Markdown, md_escape

__all__ = [
    "Figure",
    "Claim",
    "Table",
    "fmt",
    "run_info",
    "by_n_rows",
    "planner_rows",
    "write_report",
    "write_latency_page",
    "input_hashes",
]

PACKAGES = (
    "numpy",
    "polars",
    "pyarrow",
    "scikit-learn",
    "scipy",
    "numba",
    "filterpy",
    "hmmlearn",
    "dvc",
    "matplotlib",
    "altair",
    "vl-convert-python",
    "pyvrp",
    "ortools",
)


@dataclass(frozen=True)
class Figure:
    file: str  # relative to reports/
    title: str
    caption: str


@dataclass(frozen=True)
class Table:
    title: str
    header: list[str]
    rows: list[list[str]]  # plain text (may come from data): escaped for Markdown and HTML
    note: str = ""  # one line under the title (the source file, caveats); written by code


def _sha(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


def input_hashes(root: Path, inputs: list[str]) -> dict[str, str]:
    """sha256 (16 hex) of every input file or folder (a folder: of its files' names and hashes)."""
    files = {}
    for f in inputs:
        p = root / f
        files[f] = _sha(p) if p.is_file() else ("missing" if not p.exists() else _dir_sha(p))
    return files


def run_info(root: Path, inputs: dict[str, str]) -> dict:
    """Git commit, params hash, the input hashes given (:func:`input_hashes`) and package versions."""
    try:
        commit = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--abbrev=12"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown (not a git checkout)"
    versions = {}
    for p in PACKAGES:
        try:
            versions[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            versions[p] = "not installed"
    return {"commit": commit, "params_sha256": _sha(root / "params.yaml"), "inputs": dict(inputs),
            "packages": versions}


def _dir_sha(d: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(x for x in d.rglob("*") if x.is_file()):
        h.update(str(f.relative_to(d)).encode())
        h.update(_sha(f).encode())
    return h.hexdigest()[:16]


def by_n_rows(summary: dict, metrics: list[str], planners) -> list[list[str]]:
    """Rows (N, planner, metric means) of the table by N."""
    rows = []
    ns = sorted({r["N"] for m in metrics for r in summary[m]["by_n"]})
    for N in ns:
        for p in planners:
            row = [str(N), PLANNER_LABELS.get(p, p)]
            for m in metrics:
                r = next((x for x in summary[m]["by_n"] if x["N"] == N), {})
                row.append(fmt(r.get(p)))
            rows.append(row)
    return rows


def planner_rows(rows: dict[str, dict]) -> tuple[list[str], list[list[str]]]:
    """(header, rows) of the per-planner headline table: one row per metrics file (label → its numbers), the
    columns of `dvc metrics show`."""
    keys = list(next(iter(rows.values()))) if rows else []
    return ["planner", *keys], [[label, *(fmt(r.get(k)) for k in keys)] for label, r in rows.items()]


def _table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table: ``header`` is written by code; every cell goes through :func:`md_escape` (one cell on
    one line whatever it contains; a :class:`Markdown` cell is kept as is)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(md_escape(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def write_report(path: str | Path, info: dict, tables: list[Table], figures: list[Figure], checks: list[Claim]) -> Path:
    held = [c for c in checks if c.held]
    failed = [c for c in checks if c.held is False]
    md = [
        "# Flying by Inference — evaluation report (simulated and real flights)",
        "",
        "Generated by `dvc repro` (stage `report`) from the metrics; do not edit by hand.",
        "",
        "## What was run",
        "",
        f"- params.yaml sha256 `{info['params_sha256']}` (the commit and the measured latencies of this run: "
        "reports/timings/latency.md -- kept out of this file so that it is the same on every run)",
        "- inputs (sha256, first 16 hex): " + ", ".join(f"`{k}` {v}" for k, v in info["inputs"].items()),
        "- packages: " + ", ".join(f"{k} {v}" for k, v in info["packages"].items()),
        "",
    ]
    for t in tables:
        md += [f"## {t.title}", ""] + ([t.note, ""] if t.note else []) + [_table(t.header, t.rows), ""]
    md += [
        f"## Claims ({len(held)} held, {len(failed)} did not, {len(checks) - len(held) - len(failed)} not measurable)",
        "",
        "Each verdict is computed from this run's outputs (where the paper compares, both 95 % intervals must be "
        "apart); \"not measurable\" = the run lacks the data.",
        "",
    ]
    for title, group in (("The paper's claims", [c for c in checks if not c.beyond]),
                         ("Beyond the paper", [c for c in checks if c.beyond])):
        if group:
            md += [f"### {title}", "", _table(
                ["claim (as tested)", "paper", "measured", "verdict"],
                [[Markdown(c.text), Markdown(c.paper), c.measured,
                  Markdown({True: "held", False: "**did not hold**", None: "not measurable"}[c.held])]
                 for c in group]), ""]
    md += [
        "## Claims that did not hold",
        "",
    ]
    md += [f"- {c.text}: {md_escape(c.measured)}." for c in failed] or ["- none"]
    md += ["", "## Figures", ""]
    for f in figures:
        md += [f"### {f.title}", "", f"![{f.title}]({f.file})", "", f.caption, ""]
    return write_text("\n".join(md), path)


def write_latency_page(path: str | Path, info: dict, latency: dict, variants: dict | None = None) -> Path:
    """The run-specific part of the report (untracked): the commit and the decision latencies measured here
    (``variants``: the plan latency of every ablation variant, reports/timings/ablations.json)."""
    rows = [[k.removesuffix("_ms"), fmt(v, 2)] for k, v in latency.items() if k.endswith("_ms")]
    md = ["# Measured decision latencies (this machine, the last `dvc repro`)", "",
          f"- commit `{info['commit']}`", "- medians in ms, from reports/timings/latency.json (evaluate_sim); "
          "GA-RF's new-target latency is its re-run, the expert stage's solve time", "",
          _table(["planner / phase", "ms"], rows) if rows else "not measured in this run", ""]
    by_n = latency.get("by_n")
    if by_n:
        planners = [k for k in by_n["by_n"][0] if k != "N" and not k.endswith(("_lo", "_hi", "_n"))] \
            if by_n["by_n"] else []
        md += [f"## {by_n['label']} by N", "",
               _table(["N"] + [md_escape(p) for p in planners],
                      [[str(r["N"])] + [fmt(r.get(p), 2) for p in planners] for r in by_n["by_n"]]),
               ""]
    if variants:
        md += ["## Plan latency per ablation variant (stage `ablations`)", "",
               _table(["variant", "median ms", "p95 ms"],
                      [[k, fmt(v.get("median_ms"), 2), fmt(v.get("p95_ms"), 2)] for k, v in variants.items()]),
               ""]
    return write_text("\n".join(md), path)
