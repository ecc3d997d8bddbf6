"""Stage `report`: ``reports/REPORT.md`` and ``reports/index.html`` from the drawn simulated half
(reports/sections/sim.json, stage `report_sim`), the real-flight results and their figures (Figs. 19–25, drawn by
the real-flight stages) and the claims computed from reports/eval/*.json (:func:`pipeline.reports.build.assemble`).
It draws nothing: a dropped-in flight log re-runs this stage, not the simulated figures.

Reads  the deps dvc.yaml declares for it: reports/sections/sim.json, reports/eval/{headline,summary,compare,
       ablations,belief,real}.json and the real-flight figures
Writes its declared outs reports/REPORT.md, reports/index.html (byte-reproducible), and, untracked,
       reports/timings/latency.md (the measured latencies and the commit of this run) and reports/timings/run.js
       (the commit, for the page)
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from pipeline.io import write_text
from pipeline.reports.build import Results, SimSection, assemble, page_inputs
from pipeline.reports.page import RUN_JS, write_page
from pipeline.reports.report import input_hashes, run_info, write_latency_page, write_report
from pipeline.stages.common import TIMINGS, setup, stage_io


def main() -> None:
    p = setup("report", ("evaluate_sim",))
    io = stage_io("report")
    sec = SimSection.from_json(json.loads(io.dep("sections/sim.json").read_text()))
    js = {k: json.loads(io.dep(f"eval/{k}.json").read_text())
          for k in ("headline", "summary", "compare", "ablations", "belief", "real")}
    timed = {k: json.loads((TIMINGS / f).read_text()) if (TIMINGS / f).exists() else {}   # measured here, untracked;
             for k, f in (("latency", "latency.json"), ("ablations", "ablations.json"))}    # absent = not measured
    res = Results(**js, latency=timed["latency"])
    ev = p.evaluate_sim
    rep = assemble(sec, res, ev.filters)
    own = input_hashes(Path.cwd(), [d for d in io.deps if not d.startswith(("pipeline/", "reports/sections/"))])
    info = run_info(Path.cwd(), {**sec.inputs, **own})
    write_report(io.out("REPORT.md"), info, rep.tables, rep.figures, rep.claims)
    write_page(io.out("index.html"), rep.tables, rep.figures, rep.claims,
               page_inputs(info, sec, res, rep.claims, ev.planners, ev.filters))
    write_latency_page(TIMINGS / "latency.md", info, timed["latency"], timed["ablations"])
    write_text(f"window.__run = {json.dumps({'commit': info['commit']})};\n", TIMINGS / Path(RUN_JS).name)
    logging.info("report: %d figures, %d claims (%d did not hold)", len(rep.figures), len(rep.claims),
                 sum(1 for c in rep.claims if c.held is False))


if __name__ == "__main__":
    main()
