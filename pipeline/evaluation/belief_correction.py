"""Belief correction on real-flight motion-letter sequences (DESIGN §5.6; paper: *Belief Correction on
Real-Flight Trajectory Clusters*).

The hidden states of an HMM are the real-flight motion letters (the nodes of the GNG on real velocity
features). Emissions are Gaussian, one per letter, with the mean and covariance of that letter's windows
(standardised feature space); transitions are the letter-bigram counts of the flights, Dirichlet-smoothed.
For every window t of a flight (predicting t from what was known at t-1):

- ``prior``     = argmax_j T[ℓ_{t-1}, j]        — the world model's one-step prediction from the last letter;
- ``forecast``  = argmax_j (α_{t-1} T)_j         — the forward filter's one-step prediction (no peeking);
- ``corrected`` = argmax_j α_t,  α_t ∝ (α_{t-1} T) ⊙ b(y_t)  — the belief corrected by the observation y_t;
- ``decoded``   = hmmlearn's Viterbi path of the whole sequence — an offline reference, not an online one.

What each is scored against (DESIGN §5.6): the corrected belief α_t has seen window t, so scoring it against
``ℓ_t`` (the GNG letter of that same noisy window) is low by construction and is not done. Where a ground truth
exists — ``truth``, the GNG letter of the window computed from the noise-free flown state that ``pilot_sim``
writes (:func:`truth_letters`) — the observed letter, the prior, the forecast and the corrected belief are all
scored against it, and "correction lowers the error" means the corrected belief is closer to the truth than the
observed letter. Without a truth (every real log) only the predictions made before window t is seen — the prior
and the forecast — are scored, against the observed ``ℓ_t``; the corrected belief cannot be scored there.
The forward filter is causal
(filtered, not smoothed: a smoothed posterior is not online); its log-likelihood equals hmmlearn's
``GaussianHMM.score`` on the same model (tested). Evaluation never scores an experiment with statistics
learned on that experiment: ``protocol = "loeo"`` (leave one experiment out) or ``"chronological"`` (only
experiments that started earlier). Dictionaries and matrices stay fixed while an experiment is scored
(the paper's posterior correction); ``online_update = True`` adds each observed transition to the counts
as it happens (an online Dirichlet update, the ablation), carried to the experiments scored after it in
chronological order.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import polars as pl

from pipeline.config import check, param
from pipeline.schemas import polars_schema

__all__ = ["BeliefConfig", "BeliefResult", "correct_flights", "headline", "transition_counts", "transition_matrix",
           "letter_emissions", "log_emission",
           "forward_filter", "gaussian_hmm", "step_matrices", "correct_sequence", "stationary", "sequences",
           "evaluate_experiments", "window_positions", "BELIEF_COLUMNS", "experiment_summary",
           "chronological_order", "truth_letters", "with_truth", "LETTERS"]

LETTERS = ("observed", "prior", "forecast", "corrected", "decoded")   # the letter columns of the belief table

LOG_2PI = np.log(2.0 * np.pi)


@dataclass(frozen=True)
class BeliefConfig:
    """params.yaml section ``belief_correction``."""

    alpha: float = param(0.5, gt=0, doc="Dirichlet pseudo-count added to every letter bigram count")
    protocol: Literal["loeo", "chronological"] = param(
        "loeo", choices=("loeo", "chronological"),
        doc="statistics for an experiment: every other experiment (loeo) or the earlier ones (chronological)")
    online_update: bool = param(False, doc="add each observed transition to the counts while scoring (ablation)")
    cov_shrink: float = param(5.0, ge=0, doc="pseudo-windows of the pooled covariance in each letter's covariance")
    cov_reg: float = param(1e-3, gt=0, doc="added to the diagonal of every emission covariance (standardised)")

    def __post_init__(self):
        check(self)


# ------------------------------------------------------------------------------------------- model parts
def sequences(segments: pl.DataFrame) -> list[pl.DataFrame]:
    """Letter sequences of a `segments` table: one per flight and run of consecutive windows (a gap in the
    window index, e.g. a rejected stretch, starts a new sequence), ordered by time."""
    if segments.height == 0:
        return []
    df = (segments.sort("mission_or_flight_id", "window")
          .with_columns(run=(pl.col("window").diff().over("mission_or_flight_id").fill_null(1) != 1)
                        .cum_sum().over("mission_or_flight_id")))
    return [g for _, g in df.group_by(["mission_or_flight_id", "run"], maintain_order=True)]


def transition_counts(letter_seqs: Sequence[np.ndarray], k: int) -> np.ndarray:
    """(k, k) bigram counts n[i, j] = #(ℓ_{t-1} = i, ℓ_t = j) over the sequences."""
    n = np.zeros((k, k))
    for s in letter_seqs:
        s = np.asarray(s, dtype=np.int64)
        if len(s) > 1:
            np.add.at(n, (s[:-1], s[1:]), 1.0)
    return n


def transition_matrix(counts: np.ndarray, alpha: float) -> np.ndarray:
    """T[i, j] = (n_ij + α) / (n_i + α k): every row a distribution, unseen letters uniform."""
    c = counts + alpha
    return c / c.sum(axis=1, keepdims=True)


def letter_emissions(Z: np.ndarray, labels: np.ndarray, centers: np.ndarray, shrink: float,
                     reg: float) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian emission per letter in model space: the mean of the letter's windows (the GNG node when it has
    none) and their covariance shrunk towards the pooled within-letter covariance (the pooled one when the
    letter has no windows),
    Σ_k = (n_k S_k + κ S_pool) / (n_k + κ) + reg I. Returns means (k, d) and covariances (k, d, d)."""
    k, d = centers.shape
    means = centers.astype(np.float64).copy()
    scatter = np.zeros((k, d, d))
    count = np.bincount(labels, minlength=k).astype(np.float64) if len(labels) else np.zeros(k)
    for j in np.flatnonzero(count):            # a loop over letters, not windows
        block = Z[labels == j]
        means[j] = block.mean(axis=0)
        c = block - means[j]
        scatter[j] = c.T @ c
    pooled = scatter.sum(axis=0) / max(count.sum(), 1.0)
    if not np.any(pooled):
        pooled = np.eye(d)
    covs = np.empty((k, d, d))
    for j in range(k):
        shrunk = (scatter[j] + shrink * pooled) / (count[j] + shrink) if count[j] + shrink > 0 else pooled
        covs[j] = (shrunk if count[j] else pooled) + reg * np.eye(d)
    return means, covs


def log_emission(Z: np.ndarray, means: np.ndarray, covs: np.ndarray) -> np.ndarray:
    """log N(z_t; μ_k, Σ_k) for every window and letter: (n, k)."""
    n, d = Z.shape
    out = np.empty((n, len(means)))
    for j in range(len(means)):                 # letters
        L = np.linalg.cholesky(covs[j])
        sol = np.linalg.solve(L, (Z - means[j]).T)
        out[:, j] = -0.5 * (np.sum(sol * sol, axis=0) + d * LOG_2PI) - np.sum(np.log(np.diag(L)))
    return out


def forward_filter(log_b: np.ndarray, T: np.ndarray | Sequence[np.ndarray], pi: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, float]:
    """Causal forward filter (normalised α recursion).

    α_1 ∝ π ⊙ b(y_1);  α_t ∝ (α_{t-1} T_t) ⊙ b(y_t). ``T`` is one matrix or one per step (T_t used for the
    transition into t; entry 0 unused). Returns the filtered posteriors α (n, k), the one-step predictive
    distributions p_t = α_{t-1} T_t (n, k; p_1 = π) and log p(y_1..n) = Σ_t log Σ_j p_t,j b_j(y_t)."""
    n, k = log_b.shape
    alpha = np.empty((n, k))
    pred = np.empty((n, k))
    loglik = 0.0
    prev = None
    for t in range(n):                           # windows of one sequence (tens to hundreds)
        pred[t] = pi if prev is None else prev @ (T if isinstance(T, np.ndarray) else T[t])
        m = log_b[t].max()
        w = pred[t] * np.exp(log_b[t] - m)
        c = w.sum()
        loglik += np.log(c) + m
        prev = alpha[t] = w / c
    return alpha, pred, float(loglik)


def gaussian_hmm(means: np.ndarray, covs: np.ndarray, T: np.ndarray, pi: np.ndarray):
    """An hmmlearn ``GaussianHMM`` holding exactly this model (for ``score``, ``decode`` and sampling)."""
    from hmmlearn.hmm import GaussianHMM

    model = GaussianHMM(n_components=len(means), covariance_type="full", init_params="", params="")
    model.startprob_ = pi
    model.transmat_ = T
    model.means_ = means
    model.covars_ = covs
    return model


def step_matrices(letters: np.ndarray, counts: np.ndarray, config: BeliefConfig) -> tuple[list, np.ndarray]:
    """The transition matrix T_t used for the step into window t (entry 0 unused) and the final counts.
    Fixed (the default): one matrix. Online: T_t holds every transition observed before t."""
    n = len(letters)
    if not config.online_update:
        return [transition_matrix(counts, config.alpha)] * n, counts
    c = counts.copy()
    Ts: list = [None]
    for t in range(1, n):
        if t >= 2:
            c[letters[t - 2], letters[t - 1]] += 1.0
        Ts.append(transition_matrix(c, config.alpha))
    if n >= 2:
        c[letters[n - 2], letters[n - 1]] += 1.0
    return Ts, c


def correct_sequence(Z: np.ndarray, letters: np.ndarray, counts: np.ndarray, means: np.ndarray, covs: np.ndarray,
                     config: BeliefConfig) -> dict:
    """Prior, forecast and corrected letters of one sequence (module docstring), its log-likelihood and the
    counts after it (grown by its transitions when ``cfg.online_update``; the caller's array is untouched).
    Window 0 has no prediction (-1); the initial belief is the stationary distribution of T."""
    n = len(letters)
    Ts, after = step_matrices(letters, counts, config)
    pi = stationary(Ts[1] if n > 1 else transition_matrix(counts, config.alpha))
    alpha, pred, loglik = forward_filter(log_emission(Z, means, covs), Ts, pi)
    prior = np.full(n, -1, np.int64)
    for t in range(1, n):
        prior[t] = int(np.argmax(Ts[t][letters[t - 1]]))
    forecast = pred.argmax(axis=1)
    forecast[0] = -1
    # offline reference (not online: it sees the whole sequence): hmmlearn's Viterbi path under the matrix the
    # sequence started with
    _, decoded = gaussian_hmm(means, covs, Ts[1] if n > 1 else transition_matrix(counts, config.alpha), pi).decode(
        Z, algorithm="viterbi")
    return {"prior": prior, "forecast": forecast, "corrected": alpha.argmax(axis=1), "decoded": decoded,
            "loglik": loglik, "counts": after, "posterior": alpha, "predictive": pred}


def stationary(T: np.ndarray) -> np.ndarray:
    """The stationary distribution of T (the filter's initial belief before any observation)."""
    w, v = np.linalg.eig(T.T)
    p = np.abs(np.real(v[:, np.argmin(np.abs(w - 1.0))]))
    return p / p.sum()


# ------------------------------------------------------------------------------------------- evaluation
def evaluate_experiments(segments: pl.DataFrame, Z: np.ndarray, centers: np.ndarray, order: Sequence[str],
                         config: BeliefConfig, samples: pl.DataFrame | None = None) -> pl.DataFrame:
    """Score every experiment's sequences with statistics learned on other experiments only.

    ``segments`` are the lettered real windows with an ``experiment_id`` column, ``Z`` their features in the
    GNG's model space (row-aligned), ``centers`` the GNG nodes, ``order`` the experiments in chronological
    order, ``samples`` (optional) the flights' samples for the windows' positions. Returns one row per window
    (:data:`BELIEF_COLUMNS`), sorted by experiment, flight and window."""
    k = len(centers)
    seg = segments.with_columns(_row=pl.int_range(pl.len()))
    exp_of = dict(zip(seg["mission_or_flight_id"], seg["experiment_id"]))
    seqs = sequences(seg)
    by_exp: dict[str, list[pl.DataFrame]] = {}
    for s in seqs:
        by_exp.setdefault(exp_of[s["mission_or_flight_id"][0]], []).append(s)
    carried = np.zeros((k, k))                      # online increments of experiments already scored
    rows = []
    for i, exp in enumerate(order):
        if exp not in by_exp:
            continue
        train = [e for e in (order if config.protocol == "loeo" else order[:i]) if e != exp and e in by_exp]
        train_seqs = [s for e in train for s in by_exp[e]]
        counts = transition_counts([s["letter"].to_numpy() for s in train_seqs], k)
        if config.online_update and config.protocol == "chronological":
            counts = counts + carried
        idx = np.concatenate([s["_row"].to_numpy() for s in train_seqs]) if train_seqs else np.zeros(0, np.int64)
        means, covs = letter_emissions(Z[idx], segments["letter"].to_numpy()[idx], centers, config.cov_shrink,
                                       config.cov_reg)
        for s in by_exp[exp]:
            letters = s["letter"].to_numpy().astype(np.int64)
            res = correct_sequence(Z[s["_row"].to_numpy()], letters, counts, means, covs, config)
            if config.online_update:
                carried += res["counts"] - counts
            rows.append(pl.DataFrame({
                "experiment_id": exp, "flight_id": s["mission_or_flight_id"], "uav_id": s["uav_id"],
                "window": s["window"], "t0": s["t0"], "t1": s["t1"], "observed": letters.astype(np.int32),
                "prior": res["prior"].astype(np.int32), "forecast": res["forecast"].astype(np.int32),
                "corrected": res["corrected"].astype(np.int32), "decoded": res["decoded"].astype(np.int32),
                "truth": pl.Series([None] * len(letters), dtype=pl.Int32),
                "loglik": np.full(len(letters), res["loglik"] / len(letters)),
                "n_train_windows": np.full(len(letters), len(idx), np.int64)}))
    if not rows:
        return pl.DataFrame(schema=BELIEF_COLUMNS)
    out = pl.concat(rows)
    if samples is not None:
        out = window_positions(out, samples)
    else:
        out = out.with_columns(*(pl.lit(None, dtype=pl.Float64).alias(c) for c in ("x", "y", "z")))
    return out.select(list(BELIEF_COLUMNS)).cast(BELIEF_COLUMNS)


def window_positions(table: pl.DataFrame, samples: pl.DataFrame) -> pl.DataFrame:
    """``table`` with x, y, z = the position at each window's first sample (``t0`` is that sample's time, so an
    exact join; where the corrections are)."""
    at = samples.select("flight_id", pl.col("t").alias("t0"), "x", "y", "z").unique(["flight_id", "t0"], keep="first")
    return table.join(at, on=["flight_id", "t0"], how="left").sort("experiment_id", "flight_id", "window")


BELIEF_COLUMNS = polars_schema("belief")   # declared once, in pipeline/schemas.py


def experiment_summary(table: pl.DataFrame) -> pl.DataFrame:
    """Per experiment, over the windows that have a prediction (t >= 1 of a run):

    - ``prior_error``, ``forecast_error``: the predictions made before window t is seen, against the observed
      letter ℓ_t (defined for every log);
    - ``truth_<letter>_error`` for observed, prior, forecast, corrected and decoded: against the ground truth,
      over the windows that have one (null when the experiment has none — every real log);
    - ``n_truth`` windows with a truth, ``n_corrections`` (observed letter wrong, corrected right, against the
      truth), the mean log-likelihood per window and the training windows used."""
    scored = table.filter(pl.col("prior") >= 0)
    truth = pl.col("truth").is_not_null()

    def vs_truth(c):
        return pl.when(truth.sum() > 0).then((pl.col(c) != pl.col("truth")).filter(truth).mean()).otherwise(None)

    return (scored.group_by("experiment_id", maintain_order=True)
            .agg(n_windows=pl.len(),
                 prior_error=(pl.col("prior") != pl.col("observed")).mean(),
                 forecast_error=(pl.col("forecast") != pl.col("observed")).mean(),
                 n_truth=truth.sum().cast(pl.Int64),
                 **{f"truth_{c}_error": vs_truth(c) for c in LETTERS},
                 n_corrections=(truth & (pl.col("observed") != pl.col("truth"))
                                & (pl.col("corrected") == pl.col("truth"))).sum().cast(pl.Int64),
                 loglik_per_window=pl.col("loglik").mean(),
                 n_train_windows=pl.col("n_train_windows").first())
            .sort("experiment_id"))


def truth_letters(segments: pl.DataFrame, samples: pl.DataFrame, flights: pl.DataFrame, truth: pl.DataFrame,
                  model, feature_config) -> pl.DataFrame:
    """The ground-truth letter of every window of the flights that have a truth: each logged sample's velocity
    replaced by the noise-free one (``truth``: the ``pilot_truth`` table, matched by experiment, UAV and the
    nearest log time within half a sample), windowed exactly as the observed samples
    (:func:`pipeline.symbols.features.flight_features` with the same ``feature_config``; a sample without an
    observed velocity stays without one, so the windows coincide), then lettered by the same GNG ``model``.
    Returns (flight_id, window, truth) for the windows whose every sample had a truth."""
    from pipeline.symbols.features import REAL_FEATURES, flight_features

    empty = pl.DataFrame(schema={"flight_id": pl.Utf8, "window": pl.Int32, "truth": pl.Int32})
    if truth is None or truth.height == 0 or segments.height == 0:
        return empty
    ids = flights.select("flight_id", "experiment_id", pl.col("uav_id").cast(pl.Int32))
    tr = (truth.join(ids, on=["experiment_id", "uav_id"], how="inner")
          .select("flight_id", pl.col("t").alias("t_truth"), pl.col("vx").alias("tvx"), pl.col("vy").alias("tvy"),
                  pl.col("vz").alias("tvz"))
          .sort("flight_id", "t_truth"))
    if tr.height == 0:
        return empty
    s = samples.join(tr.select("flight_id").unique(), on="flight_id", how="semi").sort("flight_id", "t")
    dt = float(np.median(np.diff(s["t"].to_numpy()[:2]))) if s.height > 1 else 0.1
    j = s.join_asof(tr, left_on="t", right_on="t_truth", by="flight_id", strategy="nearest",
                    tolerance=max(dt, 1e-6) / 2, check_sortedness=False)   # both sorted above
    missing = j["tvx"].is_null()
    j = j.with_columns(*(pl.when(pl.col(c).is_null()).then(None).otherwise(pl.col(f"t{c}")).alias(c)
                         for c in ("vx", "vy", "vz")),
                       valid=pl.col("valid") & ~missing)
    win = flight_features(j.select(samples.columns), feature_config, flights)
    if win.height == 0:
        return empty
    # a window is kept only where the observed window has the same samples (no sample lost for want of a truth)
    lost = (j.filter(missing).select("flight_id", "t"))
    out = win.select(pl.col("mission_or_flight_id").alias("flight_id"), "window", "t0", "t1",
                     truth=pl.Series(model.predict(win.select(REAL_FEATURES).to_numpy()).astype(np.int32)))
    if lost.height:
        bad = (out.join(lost, on="flight_id", how="inner")
               .filter((pl.col("t") >= pl.col("t0")) & (pl.col("t") <= pl.col("t1")))
               .select("flight_id", "window").unique())
        out = out.join(bad, on=["flight_id", "window"], how="anti")
    obs = segments.select(pl.col("mission_or_flight_id").alias("flight_id"), "window", pl.col("t0").alias("_t0"))
    return (out.join(obs, on=["flight_id", "window"], how="inner")
            .filter(pl.col("t0") == pl.col("_t0"))           # the same window of the same samples
            .select("flight_id", "window", "truth").sort("flight_id", "window"))


def with_truth(table: pl.DataFrame, truth: pl.DataFrame) -> pl.DataFrame:
    """The belief table with its ``truth`` column filled from :func:`truth_letters` (null where none)."""
    if truth.height == 0:
        return table
    return (table.drop("truth").join(truth, on=["flight_id", "window"], how="left", maintain_order="left")
            .select(list(BELIEF_COLUMNS)).cast(BELIEF_COLUMNS))


def chronological_order(flights: pl.DataFrame) -> list[str]:
    """Experiments by their first flight's start time (UTC; experiments without one last), then by id."""
    first = (flights.group_by("experiment_id")
             .agg(pl.col("t0_utc").drop_nulls().min().alias("t0"))
             .sort(pl.col("t0").is_null(), "t0", "experiment_id"))
    return first["experiment_id"].to_list()


def _pooled(summary: pl.DataFrame, col: str) -> float | None:
    n = summary["n_windows"].sum()
    return round(float((summary[col] * summary["n_windows"]).sum() / n), 4) if n else None


def _rate(df: pl.DataFrame, col: str, ref: str = "observed") -> float | None:
    scored = df.filter((pl.col("prior") >= 0) & pl.col(ref).is_not_null())
    return round(float((scored[col] != scored[ref]).mean()), 4) if scored.height else None


def headline(table: pl.DataFrame, summary: pl.DataFrame, ablation: pl.DataFrame, k: int) -> dict:
    """The pooled numbers of the report: predictions (prior, forecast) against the observed letter on every
    experiment; every letter against the truth where there is one (the corrected belief only there)."""
    truth = summary.filter(pl.col("n_truth") > 0)
    better = truth.filter(pl.col("truth_corrected_error") < pl.col("truth_observed_error")).height
    out = {"n_experiments": summary.height, "n_windows": int(summary["n_windows"].sum()), "n_letters": k,
           "n_experiments_truth": truth.height, "n_windows_truth": int(truth["n_truth"].sum()) if truth.height else 0,
           "prior_error": _rate(table, "prior"), "forecast_error": _rate(table, "forecast"),
           **{f"truth_{c}_error": _rate(table, c, "truth") for c in LETTERS},
           "corrected_better_share": round(better / truth.height, 4) if truth.height else None,
           "forecast_better_share": round(summary.filter(pl.col("forecast_error") < pl.col("prior_error")).height
                                          / summary.height, 4) if summary.height else None,
           "loglik_per_window": round(float(table["loglik"].mean()), 4),
           "forecast_error_ablation": _pooled(ablation, "forecast_error")}
    if truth.height:
        out["truth_corrected_error_ablation"] = _pooled_truth(ablation, "truth_corrected_error")
    return out


def _pooled_truth(summary: pl.DataFrame, col: str) -> float | None:
    s = summary.filter(pl.col("n_truth") > 0)
    n = s["n_truth"].sum()
    return round(float((s[col] * s["n_truth"]).sum() / n), 4) if n else None


@dataclass(frozen=True)
class BeliefResult:
    """What the stage writes: the per-window table, the per-experiment summary, the online-update ablation's
    summary and the pooled headline (:func:`headline`)."""

    order: list[str]          # the experiments in chronological order (the leave-one-out protocol's)
    table: pl.DataFrame
    summary: pl.DataFrame
    ablation: pl.DataFrame
    headline: dict


def correct_flights(seg: pl.DataFrame, flights: pl.DataFrame, samples: pl.DataFrame, model, truth: pl.DataFrame | None,
                    config: BeliefConfig, features) -> BeliefResult:
    """Belief correction of every experiment's lettered windows (``seg`` joined to its experiments) under the
    fitted real GNG ``model``, then scored: the ground truth (synthetic pilots only; ``truth`` is their noise-free
    flights) is joined after the correction, so the filter never sees it. Also the online-update ablation."""
    from pipeline.symbols.features import REAL_FEATURES

    order = chronological_order(flights)
    Z = model.to_model_space(seg.select(REAL_FEATURES).to_numpy())
    centers = model.cluster_centers_
    letters = truth_letters(seg, samples, flights, truth, model, features)
    table = with_truth(evaluate_experiments(seg, Z, centers, order, config, samples), letters)
    summary = experiment_summary(table)
    ablation = experiment_summary(with_truth(evaluate_experiments(
        seg, Z, centers, order, dataclasses.replace(config, online_update=not config.online_update)), letters))
    return BeliefResult(order, table, summary, ablation, headline(table, summary, ablation, int(len(centers))))
