"""Stage `ingest`: flight logs in data/raw/flights/ and the pilot_sim output -> flights, samples, visits tables
and reports/ingest.json (per file: status, format, rows, reason). A bad file is listed, not fatal, unless
``ingest.strict``."""
from __future__ import annotations

import logging
import sys
from pathlib import Path

from pipeline.errors import PipelineError, printable
from pipeline.flightlogs.ingest import output_paths, run_ingest
from pipeline.stages.common import progress_disabled, setup, stage_io


def main() -> None:
    cfg = setup("ingest", ("ingest",)).ingest
    io = stage_io("ingest")
    sources = [(io.dep("raw/flights"), "")] + \
        ([(io.dep("interim/pilot_sim"), "pilot_sim/")] if cfg.include_pilot_sim else [])
    try:
        outs = {n: io.out(f"flights/{p.name}") for n, p in output_paths("").items()}
        res = run_ingest(sources, outs, io.out("ingest.json"), cfg,
                         base=Path.cwd(), progress=not progress_disabled())
    except PipelineError as e:  # only with ingest.strict: true
        logging.error("ingest.strict is true and a file was rejected: %s", printable(e))
        sys.exit(1)
    ok = [r for r in res.report if r.status == "ok"]
    for r in res.report:
        if r.status != "ok":
            logging.warning("rejected %s: %s", printable(r.file), printable(r.reason))
    logging.info("%d files ingested, %d rejected; %d samples", len(ok), res.n_rejected, res.n_samples)


if __name__ == "__main__":
    main()
