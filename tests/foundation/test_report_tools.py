"""The offline Vega bundle, the `dvc plots show`/`diff` template built on it, and `flyinf report`."""
from __future__ import annotations

import configparser
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.cli import main
from pipeline.reports import vega
from tests.browser import look, not_blank

ROOT = Path(__file__).resolve().parents[2]
DVC = str(Path(sys.executable).parent / "dvc")


def test_the_project_config_points_dvc_plots_at_the_offline_template():
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / ".dvc/config")
    assert (ROOT / ".dvc" / cfg["plots"]["html_template"]).resolve() == (ROOT / vega.DVC_TEMPLATE).resolve()


def test_the_template_inlines_the_bundle_and_has_no_cdn(tmp_path):
    page = vega.dvc_template(tmp_path / "t.html").read_text()
    assert "{plot_divs}" in page and "{scripts}" not in page      # DVC puts its CDN <script> tags at {scripts}
    assert "window.vegaEmbed=" in page and 'src="http' not in page and "jsdelivr" not in page
    assert vega.bundle() == vega.bundle()                         # cached: one bundle per vl-convert version


def _git(repo, *a):
    subprocess.run(["git", *a], cwd=repo, check=True, capture_output=True,
                   env={"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
                        "GIT_COMMITTER_EMAIL": "t@t", "PATH": "/usr/bin:/bin"})


def test_dvc_plots_show_and_diff_draw_every_plot_offline(tmp_path):
    repo = tmp_path / "r"
    repo.mkdir()
    _git(repo, "init", "-q")
    subprocess.run([DVC, "init", "-q"], cwd=repo, check=True)
    vega.dvc_template(repo / ".dvc/plots_template.html")
    subprocess.run([DVC, "config", "plots.html_template", "plots_template.html"], cwd=repo, check=True)
    (repo / "dvc.yaml").write_text("plots:\n- by_n:\n    template: linear\n    x: N\n    y:\n      p.csv: [a, b]\n"
                                   "- p.csv:\n    x: N\n    y: a\n")
    (repo / "p.csv").write_text("N,a,b\n10,1,2\n20,2,3\n30,3,3.5\n")
    _git(repo, "add", "-A")
    _git(repo, "commit", "-qm", "one")
    (repo / "p.csv").write_text("N,a,b\n10,1.5,2\n20,2.5,3\n30,2,3.5\n")
    for args, out in ((["show"], "show"), (["diff", "HEAD"], "diff")):
        subprocess.run([DVC, "plots", *args, "-o", out], cwd=repo, check=True, capture_output=True)
        html = (repo / out / "index.html").read_text()
        assert "jsdelivr" not in html and "cdn." not in html
        title, _, shot = look(repo / out / "index.html", tmp_path / out, 1200, 900)
        assert title == "ok 2 charts 0 images", f"{out}: {title}"
        assert not_blank(shot) > 0.02


def test_flyinf_report_prints_the_page_and_opens_it(tmp_path, capsys, monkeypatch):
    assert main(["report", "--root", str(tmp_path)]) == 1
    assert "no results page yet" in capsys.readouterr().err
    page = tmp_path / "reports/index.html"
    page.parent.mkdir()
    page.write_text("<html></html>")
    opened = []
    monkeypatch.setattr("webbrowser.open", lambda uri: opened.append(uri) or True)
    assert main(["report", "--root", str(tmp_path)]) == 0 and not opened
    assert str(page.resolve()) in capsys.readouterr().out
    assert main(["report", "--root", str(tmp_path), "--open"]) == 0
    assert opened == [page.resolve().as_uri()]


@pytest.mark.parametrize("bad", ['<script src="https://cdn.jsdelivr.net/npm/vega@5"></script>'])
def test_the_probe_reports_a_failed_request(tmp_path, bad):
    p = tmp_path / "bad.html"
    p.write_text(f"<html><head><title>x</title>{vega.PROBE_SCRIPT}{bad}</head><body>hi{vega.COUNT_SCRIPT}</body></html>")
    title, _, _ = look(p, tmp_path, 400, 300)
    assert title.startswith("failed: https://cdn.jsdelivr.net")
