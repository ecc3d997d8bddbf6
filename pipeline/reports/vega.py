"""The one JavaScript library of the interactive charts, offline: Vega, Vega-Lite and Vega-Embed bundled by the
``vl-convert-python`` package (installed by ``make venv``; no CDN at view time), cached on disk per
vl-convert version, and the ``dvc plots show`` HTML template that inlines it (``.dvc/plots_template.html``,
configured in ``.dvc/config`` as ``plots.html_template``; written by ``make venv``).

``python -m pipeline.reports.vega [TEMPLATE]`` writes the DVC template (default: ``.dvc/plots_template.html``).
"""

from __future__ import annotations

import sys
from functools import lru_cache
from importlib import metadata
from pathlib import Path

from pipeline.io import write_text

__all__ = ["bundle", "bundle_version", "page_vl", "script", "dvc_template", "DVC_TEMPLATE", "PROBE_SCRIPT",
           "COUNT_SCRIPT"]

DVC_TEMPLATE = Path(".dvc/plots_template.html")
CACHE = Path(".cache/vega")
# DVC's templates are Vega-Lite 5 specs ("$schema": .../vega-lite/v5.json); the page's charts are Altair's
# (Vega-Lite 6): each gets the bundle of its own Vega-Lite version
DVC_VL = "5.21"

# first in <head>: records every resource (script, image, stylesheet) that failed to load
PROBE_SCRIPT = """<script>
window.__failed = [];
window.addEventListener("error", function (e) {
  var t = e.target; if (t && t !== window && (t.src || t.href)) window.__failed.push(t.src || t.href);
}, true);
</script>"""

# reports in the page title, after every chart has rendered (or failed): "ok N charts" / "error: ..." — what
# the headless-browser tests read (a chart = one rendered <canvas> or <svg> under a .vega-embed element)
COUNT_SCRIPT = """<script>
window.onerror = function (m) { document.title = "error: " + m; };
window.addEventListener("load", function () {
  setTimeout(function () {
    if (document.title.indexOf("error") === 0) return;
    if (window.__failed && window.__failed.length) { document.title = "failed: " + window.__failed.join(","); return; }
    var embeds = document.querySelectorAll(".vega-embed");
    var drawn = Array.prototype.filter.call(embeds, function (e) { return e.querySelector("canvas, svg"); });
    var imgs = Array.prototype.filter.call(document.images,
                                           function (i) { return !i.complete || i.naturalWidth === 0; });
    document.title = imgs.length ? "missing: " + imgs.map(function (i) { return i.getAttribute("src"); }).join(",")
      : (drawn.length < embeds.length ? "undrawn: " + (embeds.length - drawn.length) + " of " + embeds.length
         : "ok " + drawn.length + " charts " + document.images.length + " images");
  }, 500);
});
</script>"""


def bundle_version() -> str:
    return metadata.version("vl-convert-python")


def page_vl() -> str:
    """The Vega-Lite version of Altair's specs (``v6.4.1`` → ``6.4``)."""
    import altair

    return ".".join(altair.SCHEMA_VERSION.lstrip("v").split(".")[:2])


@lru_cache(maxsize=4)
def bundle(vl_version: str = DVC_VL) -> str:
    """Vega + Vega-Lite ``vl_version`` + Vega-Embed as one classic script that sets ``window.vegaEmbed``
    (≈ 0.9 MB); built once per vl-convert and Vega-Lite version (≈ 3 s) and kept under ``.cache/vega/``
    (byte-identical rebuilds)."""
    cached = CACHE / f"vega-bundle-{bundle_version()}-vl{vl_version}.js"
    if cached.is_file():
        return cached.read_text(encoding="utf-8")
    import vl_convert

    js = vl_convert.javascript_bundle(vl_version=vl_version)
    cached.parent.mkdir(parents=True, exist_ok=True)
    write_text(js, cached)
    return js


def script(js: str) -> str:
    return "<script>" + js.replace("</script", "<\\/script") + "</script>"


def dvc_template(path: str | Path = DVC_TEMPLATE) -> Path:
    """The HTML template of ``dvc plots show``/``diff``: the bundle inlined, DVC's ``{plot_divs}`` and no
    ``{scripts}`` placeholder (DVC would put its CDN script tags there)."""
    page = f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>DVC plots</title>
{PROBE_SCRIPT}
<style>body{{font-family:sans-serif;margin:1em}} table{{border-spacing:15px}}
div[id]{{display:inline-block;vertical-align:top;margin:0.5em}}</style>
{script(bundle(DVC_VL))}
</head>
<body>
<h1>Flying by Inference — <code>dvc plots</code> (offline)</h1>
{{plot_divs}}
{COUNT_SCRIPT}
</body>
</html>
"""
    return write_text(page, path)


if __name__ == "__main__":
    print(dvc_template(sys.argv[1] if len(sys.argv) > 1 else DVC_TEMPLATE))
