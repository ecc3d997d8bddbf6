"""Stage `worldmodel`: dictionaries, reference distributions and transitions from the demonstrations.

Reads  data/scenarios/{missions,targets}.parquet, data/demos/plans/,
       data/symbols/segments_sim.parquet (motion letters of the `gng` stage)
Writes models/worldmodel/ (dictionaries.parquet, costs.parquet, matrices.npz, meta.json),
       reports/figures/worldmodel_{a,b,c,d}_*.png (paper Fig. 3), reports/metrics/worldmodel.json (headline),
       reports/worldmodel.json (every size, entropy and concentration)
"""
from __future__ import annotations

import logging

from pipeline.io import read_table, write_json
from pipeline.reports.figures import worldmodel_figures
from pipeline.stages.common import setup, stage_io
from pipeline.worldmodel import Demonstrations, WorldModel, headline, summary


def main() -> None:
    cfg = setup("worldmodel", ("worldmodel",)).worldmodel
    io = stage_io("worldmodel")
    demos = Demonstrations(missions=read_table(io.dep("missions.parquet"), "missions"),
                           targets=read_table(io.dep("targets.parquet"), "targets"),
                           plans=read_table(io.dep("demos/plans"), "plans"))
    # the letters are read in batches of whole missions (bounded memory at 100k demonstrations)
    wm = WorldModel.fit(demos, io.dep("segments_sim.parquet"), cfg)
    wm.save(io.out("models/worldmodel"))
    worldmodel_figures(wm, io.out("worldmodel_a_qused_given_nbucket.png").parent, cfg.fig_top_k)
    metrics = summary(wm)
    write_json(metrics, io.out("reports/worldmodel.json"))
    write_json(headline(metrics), io.out("metrics/worldmodel.json"))
    logging.info("dictionary sizes %s; %d missions, %d tours, %d legs", metrics["dictionary_sizes"],
                 metrics["n_missions"], metrics["n_tours"], metrics["n_legs"])


if __name__ == "__main__":
    main()
