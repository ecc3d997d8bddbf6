"""Stages `gng_sim` and `gng_real`: motion letters. One GrowingNeuralGas on the simulated motion features, one
on the real-flight velocity features (each standardised with its own training statistics, stored in the
model), and the letter of every window.

    python -m pipeline.stages.gng sim|real
Reads  data/features/<source>.parquet (segments, letter null)
Memory is bounded: the fit takes a uniform sample of ``gng.max_fit_samples`` windows when there are more
(every window when there are fewer, as in the default run), and the letters are predicted a batch at a time.
Writes models/gng/<source>.npz, data/symbols/segments_<source>.parquet (letter = node index),
       reports/gng_<source>.json (every number of the fit)
No real flights (an empty or one-window real table): the real model is written unfitted (``fitted = False``
in the .npz), its segments table keeps a null letter and the summary says ``fitted: false``.
"""
from __future__ import annotations

import logging
import sys

from pipeline.batches import TableWriter, row_batches
from pipeline.io import write_json
from pipeline.stages.common import setup, source_arg, stage_io
from pipeline.symbols.features import REAL_FEATURES, SIM_FEATURES
from pipeline.symbols.gng import add_letters, fit_letters, save_gng

FEATURES_OF = {"sim": SIM_FEATURES, "real": REAL_FEATURES}   # feature columns each model is fitted on



def main(source: str = "sim") -> None:
    cfg = setup(f"gng_{source}", ("gng",)).gng
    io = stage_io(f"gng_{source}")
    path = io.dep(f"features/{source}.parquet")
    columns = FEATURES_OF[source]
    # fitted on at most max_fit_samples windows; then every window is lettered, a batch at a time
    model, summary = fit_letters(path, columns, cfg.estimator(source), max_samples=cfg.max_fit_samples)
    save_gng(model, io.out(f"gng/{source}.npz"), feature_names=columns)
    with TableWriter(io.out(f"segments_{source}.parquet"), "segments") as out:
        for batch in row_batches(path, "segments"):
            out.write(add_letters(batch, columns, model, where=path, start=out.n_rows))
    write_json(summary, io.out(f"gng_{source}.json"))
    if summary["fitted"]:
        logging.info("%s: %d windows (fitted on %d) -> %d nodes, %d edges, quantisation error %.4f (standardised)",
                     source, summary["n_samples"], summary["fit_samples"], summary["nodes"], summary["edges"],
                     summary["quantisation_error"])
    else:
        logging.warning("%s: %d windows, fewer than 2: model left unfitted, letters null", source,
                        summary["n_samples"])


if __name__ == "__main__":
    main(source_arg(sys.argv))
