"""Concentration of the learned distributions (the paper calls the matrices "sparse and concentrated").

For each reference distribution and each transition matrix:

- ``size``: dictionary size(s) including ∅;
- ``entropy_bits``: entropy of the smoothed reference distribution, or for a matrix the conditional
  entropy ``H(dst | src) = Σ_s p̂(s) H(T[s, :])`` with ``p̂(s)`` the empirical share of source s;
- ``top10_mass``: probability mass held by the top ``ceil(10 % · K)`` symbols (smoothed; for a matrix
  the count-weighted mean over observed source rows of each row's top-10 % mass);
- ``top10_count_share``: the same on the *raw* counts (for a matrix: count-weighted mean over observed
  rows of the share of the row's counts in its top ``ceil(10 % · K_dst)`` destinations) — the
  smoothing-free version;
- ``nonzero_fraction`` (matrices): fraction of (src, dst) cells with a nonzero count.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["entropy_bits", "top_share", "summary", "headline", "coverage"]


def entropy_bits(p: np.ndarray) -> np.ndarray:
    p = np.asarray(p, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(p > 0, -p * np.log2(p), 0.0)
    return t.sum(axis=-1)


def top_share(p: np.ndarray, frac: float = 0.1) -> np.ndarray:
    """Mass of the largest ``ceil(frac · K)`` entries along the last axis (over the total)."""
    p = np.asarray(p, dtype=np.float64)
    k = max(1, math.ceil(frac * p.shape[-1]))
    tot = p.sum(axis=-1)
    top = -np.sort(-p, axis=-1)[..., :k].sum(axis=-1)
    return np.divide(top, tot, out=np.zeros_like(tot), where=tot > 0)


def _matrix_summary(wm, src: str, dst: str) -> dict:
    """Computed row by row from the sparse counts (the dense matrix can be ~0.2 GB at paper scale)."""
    c = wm.counts(src, dst)
    alpha, K = wm.alpha, c.shape[1]
    k = max(1, math.ceil(0.1 * K))
    rows = np.asarray(c.sum(axis=1)).ravel().astype(np.float64)
    total = rows.sum()
    h = np.zeros(len(rows))
    top_s = np.zeros(len(rows))
    top_r = np.zeros(len(rows))
    for r in np.flatnonzero(rows > 0):
        v = np.sort(c.data[c.indptr[r]:c.indptr[r + 1]].astype(np.float64))[::-1]
        z = rows[r] + alpha * K
        p = (v + alpha) / z
        h[r] = float(-(p * np.log2(p)).sum() - (K - len(v)) * (alpha / z) * math.log2(alpha / z))
        top_s[r] = (v[:k].sum() + k * alpha) / z
        top_r[r] = v[:k].sum() / rows[r]
    w = rows / total if total else rows
    return {
        "size": [int(c.shape[0]), int(K)],
        "n": int(total),
        "entropy_bits": float((w * h).sum()),
        "top10_mass": float((w * top_s).sum()),
        "top10_count_share": float((w * top_r).sum()),
        "nonzero_fraction": float(c.nnz / (c.shape[0] * K)) if c.shape[0] * K else 0.0,
    }


def summary(wm) -> dict:
    """Metrics of a fitted :class:`~pipeline.worldmodel.WorldModel` (JSON-serialisable)."""
    ref = {}
    for lvl in wm.levels():
        p, c = wm.p_ref(lvl), wm.counts(lvl)
        ref[lvl] = {"size": int(len(p)), "n": int(c.sum()), "entropy_bits": float(entropy_bits(p)),
                    "top10_mass": float(top_share(p)), "top10_count_share": float(top_share(c))}
    from pipeline.worldmodel.model import PAIRS

    mats = {f"{s}->{d}": _matrix_summary(wm, s, d) for s, d in PAIRS}
    return {"alpha": wm.alpha, "dictionary_sizes": {k: v["size"] for k, v in ref.items()},
            "reference": ref, "transitions": mats, "n_missions": wm.meta.get("n_missions"),
            "n_tours": wm.meta.get("n_tours"), "n_legs": wm.meta.get("n_legs")}


def coverage(wm, held_out) -> dict[str, float]:
    """Held-out coverage: the share of a held-out split's symbol occurrences (``held_out``: the
    :class:`~pipeline.worldmodel.demos.SymbolTables` of e.g. the expert's test missions) whose word is in
    the model's dictionary, per level, and for the transitions the share whose (parent, child) pair was
    demonstrated (route given its mission word, motion given its route word)."""
    t, m, g = held_out.tours, held_out.missions, held_out.legs
    out: dict[str, float] = {}

    def share(level: str, words) -> float:
        words = list(words)
        return float(np.mean([wm.symbol_id(level, w) != 0 for w in words])) if words else float("nan")

    def pair_share(src: str, dst: str, sw, dw) -> float:
        C = wm.counts(src, dst)
        pairs = [(wm.symbol_id(src, a), wm.symbol_id(dst, b)) for a, b in zip(sw, dw)]
        return float(np.mean([bool(i and j and C[i, j] > 0) for i, j in pairs])) if pairs else float("nan")

    out["context"] = share("context", m["context"])
    out["phrase"] = share("phrase", m["phrase"])
    out["mission"] = share("mission", t["mission_word"])
    out["route"] = share("route", t["route_word"])
    out["route_given_mission"] = pair_share("mission", "route", t["mission_word"], t["route_word"])
    if g.height:
        out["motion"] = share("motion", g["motion_word"])
        out["motion_given_route"] = pair_share("route", "motion", g["route_word"], g["motion_word"])
        lc = held_out.letters   # one row per letter with its window count
        known = np.array([wm.symbol_id("letter", int(x)) != 0 for x in lc["letter"].to_list()], dtype=bool)
        n = int(lc["count"].sum())
        out["letter"] = float(lc["count"].to_numpy()[known].sum() / n) if n else float("nan")
    return out


def headline(details: dict) -> dict:
    """The few world-model numbers ``dvc metrics show`` lists (the rest stays in the details file): the
    route and motion dictionary sizes and how concentrated T_Msn→Rte is (raw-count top-10 % share)."""
    t = details["transitions"]["mission->route"]
    return {"route_words": details["dictionary_sizes"]["route"], "motion_words": details["dictionary_sizes"]["motion"],
            "route_given_mission_top10": round(float(t["top10_count_share"]), 4)}
