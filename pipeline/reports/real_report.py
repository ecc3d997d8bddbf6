"""The real-flight section of the report: tables, figure captions and claims written from the metrics of the
stages `belief_correction` and `success_rate` (never by hand)."""
from __future__ import annotations

from pipeline.reports.report import Figure, Table, fmt

__all__ = ["real_section"]

LEVELS = ("division", "route", "motion", "completion")
_SOURCE = {"manifest": "manifest", "mission": "the log's mission", "dwell": "dwell detection", "none": "none"}


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.0f} %"


def _fig20_caption(b: dict) -> str:
    if b.get("n_experiments_truth"):
        return (f"The first windows of a flight with a ground truth, every letter scored against the truth (the "
                f"letter of the noise-free flight, {b.get('n_windows_truth')} windows in "
                f"{b.get('n_experiments_truth')} synthetic experiments): observed letter "
                f"{_pct(b.get('truth_observed_error'))} wrong, prior {_pct(b.get('truth_prior_error'))}, forecast "
                f"{_pct(b.get('truth_forecast_error'))}, corrected belief {_pct(b.get('truth_corrected_error'))} "
                f"(offline Viterbi path: {_pct(b.get('truth_decoded_error'))}). Paper: the posterior corrects the "
                "prior's symbolic predictions.")
    return (f"The first windows of the longest flight: the prior ({_pct(b.get('prior_error'))} wrong over all "
            f"experiments) and the forecast ({_pct(b.get('forecast_error'))}) against the observed letter. No log has "
            "a ground truth, so the corrected belief, which has seen its window, is not scored. Paper: the posterior "
            "corrects the prior's symbolic predictions.")


def real_section(belief_details: dict, real_details: dict) -> tuple[list[Table], list[Figure]]:
    """(tables, figures) of the real-flight validation, from reports/eval/{belief,real}.json (its claims:
    :mod:`pipeline.evaluation.claims`)."""
    belief, real = belief_details.get("headline", {}), real_details.get("headline", {})
    exps = real_details.get("experiments", [])
    synth = sum(1 for e in exps if e.get("synthetic"))
    where = (f"{len(exps)} experiments ({synth} synthetic pilot_sim, {len(exps) - synth} from data/raw/flights/)"
             if exps else "no experiments")
    real_rows, synth_rows = [], []
    for e in exps:
        levels = [_pct(e.get(k)) for k in LEVELS]
        if e.get("synthetic"):
            synth_rows.append([e["experiment_id"], e["targets"], str(e["n_targets"]), fmt(e.get("scale"), 1), *levels,
                               _pct(e.get("unseen_completion"))])
        else:
            real_rows.append([e["experiment_id"], e.get("formats") or "–", str(e.get("n_flights", "–")),
                              fmt(e.get("duration_s"), 0), _SOURCE.get(e["targets"], e["targets"]), str(e["n_targets"]),
                              levels[0], levels[1], _pct(e.get("route_flown")), *levels[2:],
                              _pct(e.get("unseen_completion"))])
    brows = []
    for e in belief_details.get("experiments", []):
        t = e.get("n_truth") or 0
        brows.append([e["experiment_id"], str(e["n_windows"]), str(t), _pct(e.get("prior_error")),
                      _pct(e.get("forecast_error")),
                      *(_pct(e.get(f"truth_{c}_error")) if t else "no truth"
                        for c in ("observed", "prior", "forecast", "corrected"))])
    tables = [Table("Real flights (logs dropped into data/raw/flights/): success rates per experiment",
                    ["experiment", "format", "vehicles", "duration [s]", "targets from", "N", "division",
                     "route vs planned order", "route vs flown order", "motion", "completion",
                     "unseen layout completed"], real_rows or [["none", "–", "0", "–", "–", "0"] + ["n/a"] * 6],
                    note=f"{where}. Real experiments are reported apart from the synthetic ones. Targets from the "
                         "manifest, from the log's own uploaded mission (MAVLink: its waypoints and their order), or "
                         "detected from dwells; \"route vs planned order\" compares the planner's order with the "
                         "pilots' (manifest) or the uploaded mission's, \"vs flown order\" with the order the vehicles "
                         "actually visited the targets. n/a = the log lacks what the level needs (e.g. no allocation "
                         "to compare the division with). reports/eval/real.json."),
              Table("Synthetic pilot_sim experiments: success rates per experiment",
                    ["experiment", "targets", "N", "scale", "division", "route", "motion", "completion",
                     "unseen layout completed"], synth_rows or [["none", "–", "0", "–"] + ["n/a"] * 5],
                    note="SYNTHETIC human-piloted flights (stage pilot_sim): the default input when no real log is "
                         "dropped in; the pilots claim targets as they fly (a rule the planner does not use). The "
                         "`dvc metrics` row (reports/metrics/real.json) pools every experiment."),
              Table("Belief correction per experiment: letter error rates",
                    ["experiment", "windows", "with truth", "prior vs observed", "forecast vs observed",
                     "observed vs truth", "prior vs truth", "forecast vs truth", "corrected vs truth"], brows,
                    note="The prior and the forecast are made before window t is seen, so they are scored against "
                         "the observed letter on every log. The corrected belief has seen window t: it is scored only "
                         "against a ground truth it did not see — the letter of the noise-free flight, which only the "
                         "synthetic pilot_sim experiments have; on real logs it cannot be scored. "
                         f"Protocol: {belief_details.get('protocol', '—')} (an experiment is never scored with "
                         "statistics learned on itself); reports/eval/belief.json.")]
    paths = real_details.get("paths", {})
    if paths:
        tables.append(Table("Local path prediction per flight",
                            ["flight", "samples", "RMSE [m]", "RMSE const. vel. [m]", "DTW [m]", "DTW const. vel. [m]"],
                            [[f, str(s["n_samples"]), fmt(s["rmse"], 2), fmt(s["rmse_cv"], 2), fmt(s["dtw"], 2),
                              fmt(s["dtw_cv"], 2)] for f, s in paths.items()],
                            note="one window (2 s) ahead from the flown position; DTW per sample"))
    figures = [
        Figure("figures/fig19_velocity_transitions.png", "Fig. 19 — real-flight velocity-letter transitions",
               f"Bigram matrix of the {belief.get('n_letters', '—')} real motion letters over every flight (rows: "
               "letter at t, labelled by the letter's prototype). Paper: the combined velocity-cluster transition "
               "matrix."),
        Figure("figures/fig20_belief_errors.png", "Fig. 20 — label errors before convergence",
               _fig20_caption(belief)),
        Figure("figures/fig21_belief_trajectory.png", "Fig. 21 — observed vs predicted trajectory",
               "The flown 3-D trajectory and the path predicted window by window from the forecast letters; circled: "
               + ("the windows whose observed letter was wrong and the corrected belief right (against the ground "
                  "truth)." if belief.get("n_experiments_truth") else
                  "the windows where the forecast was right and the prior wrong (no ground truth).")),
        Figure("figures/fig22_belief_labels.png", "Fig. 22 — original, corrected, predicted and prior labels",
               "Letter strips of one experiment" + (" with its ground truth on top" if belief.get("n_experiments_truth")
                                                    else "") +
               f". Forecast (predicted before the window) error {_pct(belief.get('forecast_error'))} vs prior "
               f"{_pct(belief.get('prior_error'))}, both against the observed letter."),
        Figure("figures/fig23_unseen_layout.png", "Fig. 23 — an unseen target layout",
               f"The experiment's targets moved (red arrows) in the model frame and the planner's routes on the "
               f"moved layout; completed in {_pct(real.get('unseen_completion'))} of the experiments."),
        Figure("figures/fig24_path_prediction.png", "Fig. 24 — local path prediction",
               f"Flown (human) vs predicted paths: RMSE {fmt(real.get('path_rmse_m'), 2)} m, DTW "
               f"{fmt(real.get('path_dtw_m'), 2)} m; constant-velocity anchor {fmt(real.get('path_rmse_cv_m'), 2)} m "
               f"/ {fmt(real.get('path_dtw_cv_m'), 2)} m."),
        Figure("figures/fig25_success_rates.png", "Fig. 25 — success rates",
               "Per experiment at the four levels: " + ", ".join(f"{k} {_pct(real.get(f'{k}_success'))}"
                                                                 for k in LEVELS) + " (means over applicable)."),
    ]
    return tables, figures
