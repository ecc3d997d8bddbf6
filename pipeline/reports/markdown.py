"""The one Markdown escaper of the reports: every string that comes from data (log file names, flight and
experiment ids, manifest names, the cells of the ingest report) goes through :func:`md_escape` before it
reaches Markdown (reports/REPORT.md, reports/timings/latency.md). The HTML page uses ``html.escape``.

Kept out of :mod:`pipeline.reports.common` on purpose: that module is a dependency of the `expert`,
`belief_correction` and `success_rate` stages, this one only of `report` (dvc.yaml: ``pipeline/reports``)."""
from __future__ import annotations

import re

__all__ = ["md_escape", "Markdown"]


class Markdown(str):
    """A string that already is Markdown, written by code (e.g. ``"**no**"``, a claim with ``T[ℓ_t]`` in it):
    :func:`md_escape` returns it unchanged. Never wrap a string that contains data."""


_MD_BACKSLASH = frozenset("\\`*[]!|~$")   # CommonMark-escapable punctuation that could start markup here
_MD_ENTITY = {"<": "&lt;", ">": "&gt;", "&": "&amp;"}  # entities: raw HTML/autolinks in every renderer
_MD_BREAK = re.compile(r"\r\n|[\x00-\x1f\x7f-\x9f\u2028\u2029]")  # line breaks and control characters


def md_escape(text) -> str:
    """``text`` (any value, str()-ed) as inert inline Markdown that stays one table cell on one line: ``\\``,
    backticks, ``*``, ``[``, ``]``, ``!``, ``|``, ``~`` (strikethrough) and ``$`` (math) are backslash-escaped,
    ``<`` (unless followed by a space, ``=`` or a digit: ``a < b`` can open no tag), ``>`` and ``&`` become
    entities (no raw HTML, no autolink, no entity trickery), ``_`` is escaped
    unless it sits between two letters/digits (``my_flight`` cannot open emphasis and stays as is), a leading
    ``#`` is escaped, and newlines/control characters become one space. Plain names (letters, digits, ``.``,
    ``/``, ``-``, inner ``_``, spaces, parentheses) come back unchanged. A :class:`Markdown` string is
    returned as is."""
    if isinstance(text, Markdown):
        return text
    s = _MD_BREAK.sub(" ", str(text))
    out = []
    for i, ch in enumerate(s):
        if ch in _MD_BACKSLASH:
            out.append("\\" + ch)
        elif ch in _MD_ENTITY and not (ch == "<" and i + 1 < len(s) and (s[i + 1] in " =" or s[i + 1].isdigit())):
            out.append(_MD_ENTITY[ch])
        elif ch == "_" and not (0 < i < len(s) - 1 and s[i - 1].isalnum() and s[i + 1].isalnum()):
            out.append("\\_")
        else:
            out.append(ch)
    if s.lstrip(" ").startswith("#"):
        j = len(s) - len(s.lstrip(" "))
        out[j] = "\\#"
    return "".join(out)
