"""Issue 11 §5, untrusted input: flight logs nobody here wrote (their file names, folder names, manifest names
and cell contents) never inject markup into reports/REPORT.md or reports/index.html, and nothing under
pipeline/ deserialises data unsafely (no pickle, YAML only through ``yaml.safe_load``)."""
from __future__ import annotations

import ast
import html
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import polars as pl
import pytest
import yaml

from pipeline.evaluation.claims import ClaimInputs
from pipeline.evaluation.claims import claims as all_claims
from pipeline.reports.markdown import Markdown, md_escape
from pipeline.reports.page import write_page
from pipeline.reports.real_report import real_section
from pipeline.reports.report import Claim, Figure, Table, write_latency_page, write_report

ROOT = Path(__file__).resolve().parents[2]
EVIL_FILE = "evil<script>alert(1)<_script>|[x](javascript:alert(1)).csv"   # no slash: a valid file name
EVIL_DIR = "exp<b>bold|x ![i](x.png) *em* `code` #h"
EVIL_FOLDER = "lab<b>1|2"                                                        # an experiment folder
EVIL_EXPERIMENT = "lab <b>x</b> | [y](javascript:alert(3))\n| forged | row |"   # a manifest `experiment:`
BAD_CELL = "<img/src=x/onerror=alert(2)>|[z](javascript:alert(2))"             # a cell a reason quotes
INFO = {"commit": "abc", "params_sha256": "0" * 16, "inputs": {"data/raw/flights": "1" * 16}, "packages": {}}


# --- the escaper ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("s", ["uav1.csv", "my_flight", "air2s_2023-05-01/uav0.csv", "pilot_sim/exp_0 (synthetic)",
                               "GA–RF expert", "cheapest insertion + 2-opt", "12,345", "-0.125", "53 %", "n/a",
                               "corrected < prior in 100 % of 3", "proposed_new_target", "ℓ_t"])
def test_ordinary_strings_are_unchanged(s):
    assert md_escape(s) == s


@pytest.mark.parametrize("s, out", [
    ("a|b", r"a\|b"), ("`x`", r"\`x\`"), ("<b>", "&lt;b&gt;"), ("</x>", "&lt;/x&gt;"), ("<!-- c", "&lt;\\!-- c"),
    ("a & b", "a &amp; b"), ("&lt;", "&amp;lt;"), ("[x](javascript:y)", r"\[x\](javascript:y)"),
    ("![i](u)", r"\!\[i\](u)"), ("*e*", r"\*e\*"), ("_e_", r"\_e\_"), ("a__b", r"a\_\_b"), ("#h", r"\#h"),
    ("a#h", "a#h"), ("l1\nl2\r\nl3\rl4", "l1 l2 l3 l4"), ("a\\|b", r"a\\\|b"), ("~~s~~", r"\~\~s\~\~"),
    ("$x$", r"\$x\$"), ("a\x00b\x1bc", "a b c"),
])
def test_markup_is_neutralised(s, out):
    assert md_escape(s) == out


def test_code_written_markdown_is_kept():
    assert md_escape(Markdown("**no**")) == "**no**" and md_escape("**no**") == r"\*\*no\*\*"


# --- hostile logs through the real ingest and the real report writers --------------------------------------

def _tum(path: Path, bad_row: str | None = None) -> None:
    t = np.arange(0.0, 30.0, 0.1)
    rows = [f"{1700000000 + ti:.3f} {5 * np.cos(ti / 5):.4f} {5 * np.sin(ti / 5):.4f} 1.0 0 0 0 1" for ti in t]
    if bad_row is not None:
        rows.insert(5, bad_row)
    path.write_text("# timestamp tx ty tz qx qy qz qw\n" + "\n".join(rows) + "\n")


@pytest.fixture(scope="module")
def hostile_ingest(tmp_path_factory):
    """A drop folder whose names and cells carry HTML/Markdown injection, through the real ingest: the
    flight/experiment ids and the per-file report reasons exactly as the pipeline would carry them."""
    from pipeline.flightlogs.config import IngestConfig
    from pipeline.flightlogs.ingest import ingest_experiments
    from pipeline.flightlogs.manifest import discover_experiments

    base = tmp_path_factory.mktemp("untrusted")
    root = base / "flights"
    loose = root / EVIL_DIR
    loose.mkdir(parents=True)
    _tum(loose / EVIL_FILE)
    named = root / EVIL_FOLDER
    named.mkdir()
    _tum(named / EVIL_FILE)
    (named / "manifest.yaml").write_text(yaml.safe_dump({"experiment": EVIL_EXPERIMENT,
                                                         "flights": [{"file": EVIL_FILE, "uav": 1}]}))
    _tum(root / "bad.csv", bad_row=f"1700000000.55 {BAD_CELL} 1 1 0 0 0 1")
    res = ingest_experiments(discover_experiments(root), IngestConfig(), base=base)
    return res.tables["flights"], res.report


def _report_inputs(flights: pl.DataFrame, report) -> tuple[list[Table], list[Figure], list[Claim]]:
    ok = flights.filter(pl.col("status") == "ok")
    exps = [{"experiment_id": e, "synthetic": False, "targets": "dwell", "n_targets": 2, "scale": 1.0,
             "division": None, "route": None, "motion": 0.5, "completion": 1.0, "unseen_completion": 1.0}
            for e in [*sorted(ok["experiment_id"].unique().to_list()), EVIL_EXPERIMENT]]
    belief = {"headline": {"n_experiments": len(exps), "prior_error": 0.4, "forecast_error": 0.3,
                           "n_experiments_truth": 0}, "protocol": "loeo",
              "order": [e["experiment_id"] for e in exps],
              "experiments": [{"experiment_id": e["experiment_id"], "n_windows": 5, "n_truth": 0, "prior_error": 0.4,
                               "forecast_error": 0.3} for e in exps]}
    real = {"headline": {"completion_success": 1.0, "path_rmse_m": 1.0, "path_rmse_cv_m": 2.0},
            "experiments": exps,
            "paths": {f: {"n_samples": 10, "rmse": 1.0, "rmse_cv": 2.0, "dtw": 0.5, "dtw_cv": 0.7}
                      for f in sorted(ok["flight_id"].to_list())}}
    tables, figures = real_section(belief, real)
    claims = all_claims(ClaimInputs(belief=belief, real=real))
    # the per-file ingest report (reasons quote paths and cell contents) through the same table writer
    tables.append(Table("Ingested files", ["file", "experiment", "status", "reason"],
                        [[r.file, r.experiment_id, r.status, r.reason or ""] for r in report]))
    claims.append(Claim("A claim measured on a hostile flight", "—", f"flight {ok['flight_id'][0]}: 1 m", False))
    return tables, figures, claims


def test_the_hostile_names_really_reach_the_report(hostile_ingest):
    flights, report = hostile_ingest
    ok = flights.filter(pl.col("status") == "ok")
    assert ok.height == 2 and any(EVIL_FILE in f for f in ok["flight_id"].to_list())
    assert EVIL_FOLDER in ok["experiment_id"].to_list() and any(EVIL_DIR in e for e in ok["experiment_id"])
    assert any(r.status == "rejected" and "<img" in (r.reason or "") for r in report)   # cell quoted


def _tables(md: str) -> list[list[str]]:
    blocks, cur = [], []
    for line in md.split("\n") + [""]:
        if line.startswith("|"):
            cur.append(line)
        elif cur:
            blocks.append(cur)
            cur = []
    return blocks


def test_markdown_report_stays_inert(hostile_ingest, tmp_path):
    tables, figures, claims = _report_inputs(*hostile_ingest)
    md = write_report(tmp_path / "REPORT.md", INFO, tables, figures, claims).read_text()
    blocks = _tables(md)
    assert len(blocks) == len(tables) + 2                      # + the claims tables (the paper's, beyond it)
    for block in blocks:                                      # every row keeps the header's column count
        counts = {len(re.findall(r"(?<!\\)\|", row)) for row in block}
        assert len(counts) == 1, block
    n_rows = sum(len(b) - 2 for b in blocks)
    assert n_rows == sum(len(t.rows) for t in tables) + len(claims)   # no forged row, no row swallowed
    assert "forged" in md and "| forged |" not in md
    low = md.lower()
    assert "<script" not in low and "<img" not in low and "<b>" not in low
    assert "[x](javascript:" not in md and "[y](javascript:" not in md and "[z](javascript:" not in md
    assert re.search(r"(?<!\\)\]\((?!figures/)", md) is None     # the only live links are the figures
    assert r"\[x\](javascript:alert(1))" in md                # the name is shown, inert


class _Cells(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags, self.rows, self.attrs = [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.attrs += attrs
        if tag == "tr":
            self.rows.append(0)
        elif tag in ("td", "th"):
            self.rows[-1] += 1


def test_markdown_report_renders_without_markup(hostile_ingest, tmp_path):
    markdown_it = pytest.importorskip("markdown_it")
    tables, figures, claims = _report_inputs(*hostile_ingest)
    md = write_report(tmp_path / "REPORT.md", INFO, tables, figures, claims).read_text()
    out = markdown_it.MarkdownIt("commonmark", {"html": True}).enable(["table", "strikethrough"]).render(md)
    p = _Cells()
    p.feed(out)
    assert "script" not in p.tags and "b" not in p.tags and "s" not in p.tags and "a" not in p.tags
    assert sum(t == "img" for t in p.tags) == len(figures)
    assert all(v.startswith("figures/") for k, v in p.attrs if k == "src")
    assert not any(k.startswith("on") for k, _ in p.attrs)
    assert html.escape(EVIL_FILE, quote=False) in out          # shown as text


def _own_scripts(tmp_path) -> int:
    """The number of <script> elements of the page itself (its probe and its title check)."""
    return write_page(tmp_path / "empty.html", [], [], []).read_text().lower().count("<script")


def _links_are_ours(p) -> None:
    """Every attribute a link or image carries is the page's own: an anchor, a figure, a file under reports/."""
    assert not any(k.startswith("on") for k, _ in p.attrs)
    for k, v in p.attrs:
        if k in ("href", "src"):
            assert v.startswith(("#", "figures/", "eval/", "../data/", "timings/", "worldmodel.json")), v


def test_html_page_escapes_every_string(hostile_ingest, tmp_path):
    tables, figures, claims = _report_inputs(*hostile_ingest)
    page = write_page(tmp_path / "index.html", tables, figures, claims).read_text()
    low = page.lower()
    assert low.count("<script") == _own_scripts(tmp_path)     # the page's own scripts, nothing else
    assert low.count("<img") == len(figures) and "<b>" not in low
    assert html.escape(EVIL_FILE) in page
    p = _Cells()
    p.feed(page)
    assert "b" not in p.tags
    _links_are_ours(p)


def test_figure_attributes_are_escaped(tmp_path):
    fig = Figure('figures/a.png" onerror="alert(1)', 'T"><script>x</script>', "<b>c</b>")
    page = write_page(tmp_path / "index.html", [], [fig], []).read_text()
    p = _Cells()
    p.feed(page)
    assert not any(k.startswith("on") for k, _ in p.attrs) and "b" not in p.tags
    assert page.lower().count("<script") == _own_scripts(tmp_path)


def test_latency_page_escapes_planner_names(tmp_path):
    lat = {"a|b<i>_ms": 1.0, "by_n": {"label": "plan", "by_n": [{"N": 10, "x|<b>": 2.0}]}}
    md = write_latency_page(tmp_path / "latency.md", INFO, lat).read_text()
    assert "<b>" not in md and "<i>" not in md
    for block in _tables(md):
        assert len({len(re.findall(r"(?<!\\)\|", row)) for row in block}) == 1


def test_figure_titles_do_not_parse_mathtext(tmp_path):
    """A ``$`` in an experiment id is a dollar sign on the figure, not mathtext (which fails on ``\\foo{``)."""
    from pipeline.reports.real_figures import layout_figure, success_figure

    exp = r"usd$\foo{$lab"
    table = pl.DataFrame({"experiment_id": [exp], "division": [0.5], "route": [None], "motion": [1.0],
                          "completion": [1.0]}, schema_overrides={"route": pl.Float64})
    assert success_figure(table, tmp_path / "s.png").stat().st_size > 0
    pts = np.array([[1.0, 2.0], [3.0, 4.0]])
    assert layout_figure(np.zeros(3), pts, pts + 1, [[1, 2]], f"{exp}: moved", tmp_path / "l.png").exists()


# --- deserialisation ---------------------------------------------------------------------------------------

UNSAFE_MODULES = {"pickle", "cPickle", "_pickle", "dill", "cloudpickle", "shelve", "marshal", "jsonpickle"}
UNSAFE_YAML = {"load", "load_all", "unsafe_load", "unsafe_load_all", "full_load", "full_load_all", "Loader",
               "FullLoader", "UnsafeLoader", "CLoader", "CFullLoader", "CUnsafeLoader", "BaseLoader"}


def _sources():
    files = sorted((ROOT / "pipeline").rglob("*.py"))
    assert len(files) > 20
    return [(f.relative_to(ROOT).as_posix(), ast.parse(f.read_text(encoding="utf-8"))) for f in files]


def test_no_module_under_pipeline_uses_pickle():
    found = []
    for name, tree in _sources():
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found += [(name, node.lineno, a.name) for a in node.names if a.name.split(".")[0] in UNSAFE_MODULES]
            elif isinstance(node, ast.ImportFrom):
                mod = node.module or ""
                if mod.split(".")[0] in UNSAFE_MODULES or (
                        mod == "joblib" and any(a.name in ("load", "dump", "*") for a in node.names)):
                    found.append((name, node.lineno, mod))
            elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                if node.attr in ("read_pickle", "to_pickle") or (
                        node.value.id in ("joblib", "torch") and node.attr in ("load", "dump", "save")):
                    found.append((name, node.lineno, f"{node.value.id}.{node.attr}"))
            elif isinstance(node, ast.keyword) and node.arg == "allow_pickle" and not (
                    isinstance(node.value, ast.Constant) and node.value.value is False):
                found.append((name, node.lineno, "allow_pickle not False"))
    assert not found, found


def test_yaml_is_only_read_with_safe_load():
    found = []
    for name, tree in _sources():
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "yaml" \
                    and node.attr in UNSAFE_YAML:
                found.append((name, node.lineno, f"yaml.{node.attr}"))
            if isinstance(node, ast.ImportFrom) and node.module == "yaml":
                found += [(name, node.lineno, a.name) for a in node.names if a.name in UNSAFE_YAML | {"*"}]
    assert not found, found


def test_the_qlearning_model_is_stored_without_pickle(tmp_path):
    """The one model the grep for pickle pointed at: an .npz of plain arrays, read with allow_pickle=False."""
    from pipeline.io import read_npz, write_npz

    with pytest.raises(TypeError):
        write_npz(tmp_path / "m.npz", header=np.array([{"a": 1}], dtype=object))
    np.save(tmp_path / "o.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    import zipfile

    with zipfile.ZipFile(tmp_path / "evil.npz", "w") as z:
        z.write(tmp_path / "o.npy", "header.npy")
    with pytest.raises(ValueError):
        read_npz(tmp_path / "evil.npz")
