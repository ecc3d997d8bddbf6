"""Helpers shared by the stage modules (the only place that knows about params.yaml and logging)."""
from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

from pipeline.errors import ConfigError
from pipeline.params import load_params
from pipeline.stages.dvcfile import DVC_FILE, StageIO, missing_params, stage_io

__all__ = ["PARAMS_FILE", "TIMINGS", "setup", "stage_io", "StageIO", "progress_disabled", "source_arg"]

PARAMS_FILE = "params.yaml"  # the one source of knobs DVC tracks (tests may point it elsewhere)
# Wall-clock measurements (solve and decision latencies) vary run to run, so they are not stage outputs: a stage
# that measures writes them here, untracked by DVC and git, and every declared output stays byte-reproducible
# (a fresh `dvc repro` of committed code leaves the tree clean). Readers treat a missing file as "not measured".
TIMINGS = Path("reports/timings")


def setup(stage: str, sections: tuple[str, ...]):
    """Configure logging and load the stage's params sections (after checking that its dvc.yaml entry tracks
    them: :func:`missing_params`)."""
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s {stage} %(levelname)s %(message)s",
                        stream=sys.stderr)
    missing = missing_params(stage, sections)
    if missing:
        raise ConfigError(f"{DVC_FILE}: stage {stage!r} reads params section(s) {', '.join(missing)} that its "
                          "`params:` do not list (a change there would not re-run it)")
    return load_params(PARAMS_FILE, sections=sections)


def progress_disabled() -> bool:
    """tqdm bars off when not a terminal or when CI is set."""
    return bool(os.environ.get("CI")) or not sys.stderr.isatty()


def source_arg(argv: list[str]) -> str:
    """The ``sim`` / ``real`` argument of a stage split by side (``python -m pipeline.stages.gng real``)."""
    if len(argv) != 2 or argv[1] not in ("sim", "real"):
        raise SystemExit(f"usage: python -m {argv[0]} sim|real")
    return argv[1]
