"""Read-only, array views of a :class:`~pipeline.worldmodel.WorldModel` for online inference.

- Mission words as letter bitmasks (Jaccard distance in a few integer operations).
- Route words as padded letter-id arrays plus a rotation-sense code (normalised edit distance in numba).
- The *parent-conditioned dictionary* of a level: the children observed under one parent (the nonzero
  entries of one sparse row of the world model) plus the novelty symbol ∅, with the world model's
  smoothed probabilities restricted to them and renormalised:

      p_ref(w) ∝ (n_sw + α) / (n_s + α K)   for each observed child w,    p_ref(∅) ∝ α / (n_s + α K)

  Words never seen under the parent are left out. At the route level they are structurally impossible:
  a route word's letters are its mission word's letters, so every route word a UAV with mission word m
  can fly is either a child of m or not in the dictionary at all (∅). Lumping their smoothed mass
  (α (K − k_s), about 52 pseudo-counts at paper scale) into ∅ instead made ∅ the most probable symbol
  of every sparse row, so a candidate matching nothing the expert did looked *normal* — measured: the
  chosen route orders were 18 % costlier than the best candidate. Context rows are dense (≥ 1,000 tours,
  α K = 10), where the difference is below 1 %.
- Back-off: a parent never seen in the demonstrations has an empty row (only ∅, so every candidate
  would get Δ = 0 — the degenerate case of an uninformative prior). A mission word's route children are
  then taken from the nearest known mission word (highest Jaccard similarity, then highest count); any
  other parent (a context no expert flew) backs off to the level's marginal counts (parent id 0).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from pipeline.symbols.route import SENSES, parse_route_word
from pipeline.symbols.spatial import letter_label, parse_letter
from pipeline.worldmodel import NOVELTY_ID, WorldModel

__all__ = ["Lexicon", "Support", "jaccard_matrix", "edit_distance_matrix", "SENSE_CODE"]

SENSE_CODE = {s: i for i, s in enumerate(SENSES)}


@dataclass(frozen=True)
class Support:
    """One parent-conditioned dictionary: ``ids[j]`` is the world-model id of column ``j + 1``; column 0 is ∅."""

    parent: int             # world-model id of the parent actually used (after back-off)
    requested: int          # the parent asked for (0 = ∅ / unseen)
    ids: np.ndarray         # (k,) child ids
    log_p: np.ndarray       # (k + 1,) log p_ref, column 0 = ∅ (lumped unseen mass)
    n: int                  # occurrences of the parent in the demonstrations


@njit(cache=True)
def _popcount64(x):
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return (x * np.uint64(0x0101010101010101)) >> np.uint64(56)


@njit(cache=True)
def jaccard_matrix(a, b):
    """Jaccard distance 1 − |a ∩ b| / |a ∪ b| between bitmask sets a (n,) and b (k,) -> (n, k)."""
    out = np.empty((a.shape[0], b.shape[0]))
    for i in range(a.shape[0]):
        for j in range(b.shape[0]):
            u = _popcount64(a[i] | b[j])
            out[i, j] = 0.0 if u == 0 else 1.0 - _popcount64(a[i] & b[j]) / u
    return out


@njit(cache=True)
def _lev(a, la, b, lb, row):
    for j in range(lb + 1):
        row[j] = j
    for i in range(1, la + 1):
        prev = row[0]
        row[0] = i
        for j in range(1, lb + 1):
            cur = row[j]
            cost = 0 if a[i - 1] == b[j - 1] else 1
            v = prev + cost
            if row[j] + 1 < v:
                v = row[j] + 1
            if row[j - 1] + 1 < v:
                v = row[j - 1] + 1
            row[j] = v
            prev = cur
    return row[lb]


@njit(cache=True)
def _lev_bits(peq, la, b, lb):
    """Levenshtein distance of a pattern (its per-letter position masks ``peq``, length ``la`` <= 64) and ``b``:
    Myers' bit-parallel algorithm in Hyyrö's form for whole strings, one column of the DP table per 64-bit step
    (equal to :func:`_lev`; a test checks them against each other)."""
    if la == 0:
        return lb
    one = np.uint64(1)
    full = ~np.uint64(0) if la == 64 else (one << np.uint64(la)) - one
    top = one << np.uint64(la - 1)
    pv = full
    mv = np.uint64(0)
    score = la
    for j in range(lb):
        eq = peq[b[j]]
        xv = eq | mv
        xh = ((((eq & pv) + pv) & full) ^ pv) | eq
        ph = (mv | ~(xh | pv)) & full
        mh = pv & xh
        if ph & top:
            score += 1
        elif mh & top:
            score -= 1
        ph = ((ph << one) | one) & full
        mh = (mh << one) & full
        pv = (mh | ~(xv | ph)) & full
        mv = ph & xv
    return score


@njit(cache=True)
def edit_distance_matrix(a, la, sa, b, lb, sb):
    """Normalised edit distance of route words: Levenshtein over the letter sequences with the rotation
    sense as one more token, divided by the longer length (+1 for the sense) -> values in [0, 1].
    ``a`` (n, La) padded letter ids (< 64) with lengths ``la`` and sense codes ``sa``; ``b`` likewise (k, Lb)."""
    n, k = a.shape[0], b.shape[0]
    out = np.empty((n, k))
    row = np.empty(max(a.shape[1], b.shape[1]) + 2, np.int64)
    peq = np.zeros(64, np.uint64)
    for i in range(n):
        bits = la[i] <= 64
        if bits:
            peq[:] = 0
            for t in range(la[i]):
                peq[a[i, t]] |= np.uint64(1) << np.uint64(t)
        for j in range(k):
            lev = _lev_bits(peq, la[i], b[j], lb[j]) if bits else _lev(a[i], la[i], b[j], lb[j], row)
            d = lev + (0 if sa[i] == sb[j] else 1)
            out[i, j] = d / (max(la[i], lb[j]) + 1.0)
    return out


class Lexicon:
    """Array views of one world model (built once per :class:`~pipeline.inference.Planner`)."""

    def __init__(self, wm: WorldModel):
        self.wm = wm
        self.grid = wm.config.grid()
        self.k_theta = int(self.grid.k_theta)
        self.n_letters = int(self.grid.n_letters)
        if self.n_letters > 64:
            raise ValueError(f"online inference supports at most 64 spatial letters (bitmasks), got "
                             f"{self.n_letters} = k_theta {self.k_theta} x k_r {self.grid.k_r}")
        self.alpha = wm.alpha
        self.labels = [letter_label(i, self.k_theta) for i in range(self.n_letters)]
        # mission words -> bitmasks (∅ = 0)
        mw = wm.dictionary("mission")["word"].to_list()
        self.mission_mask = np.array([0] + [self.mask_of_labels(w.split("+")) for w in mw[1:]], dtype=np.uint64)
        self.mission_count = wm.counts("mission").astype(np.float64)
        self._mask_id = {int(m): i for i, m in enumerate(self.mission_mask) if i}
        self._mask_word: dict[int, str] = {}
        # route words -> padded letter arrays + sense
        rw = wm.dictionary("route")["word"].to_list()
        seqs = [[]] + [[parse_letter(s, self.k_theta) for s in parse_route_word(w)[0]] for w in rw[1:]]
        width = max(len(s) for s in seqs) if len(seqs) > 1 else 1
        self.route_seq = np.full((len(seqs), max(width, 1)), -1, dtype=np.int64)
        for i, s in enumerate(seqs):
            self.route_seq[i, : len(s)] = s
        self.route_len = np.array([len(s) for s in seqs], dtype=np.int64)
        self.route_sense = np.array([0] + [SENSE_CODE[parse_route_word(w)[1]] for w in rw[1:]], dtype=np.int64)
        self.route_words = rw
        self.q_values = np.array([0] + [int(w) for w in wm.dictionary("q_used")["word"].to_list()[1:]])
        self._supports: dict[tuple[str, str, int], Support] = {}
        self._phrase: dict[int, np.ndarray] = {}
        self._ranked: dict[tuple[str, str, int], np.ndarray] = {}
        self._stats = {lvl: self._stat_arrays(lvl) for lvl in ("mission", "route", "motion", "letter")}

    # ----------------------------------------------------------------------------------------- words
    def mask_of_labels(self, labels) -> int:
        m = 0
        for lab in labels:
            m |= 1 << parse_letter(lab, self.k_theta)
        return m

    @staticmethod
    def mask_of_letters(letters) -> int:
        m = 0
        for a in letters:
            m |= 1 << int(a)
        return m

    def mission_word(self, mask: int) -> str:
        mask = int(mask)
        w = self._mask_word.get(mask)
        if w is None:
            w = "+".join(self.labels[i] for i in range(self.n_letters) if (mask >> i) & 1)
            if len(self._mask_word) < 100_000:
                self._mask_word[mask] = w
        return w

    def route_word(self, seq, sense: int) -> str:
        labels = self.labels
        return "-".join([labels[s] for s in np.asarray(seq).tolist()]) + ":" + SENSES[int(sense)]

    def mission_id(self, mask: int) -> int:
        """World-model id of the mission word with these letters (0 = ∅ / never demonstrated)."""
        return self._mask_id.get(int(mask), NOVELTY_ID)

    def phrase_masks(self, phrase_id: int) -> np.ndarray:
        """Letter bitmasks of the mission words of one phrase (cached)."""
        hit = self._phrase.get(phrase_id)
        if hit is None:
            words = self.wm.word("phrase", phrase_id).split("|")
            hit = np.array([self.mask_of_labels(w.split("+")) for w in words], dtype=np.uint64)
            self._phrase[phrase_id] = hit
        return hit

    def ranked_masks(self, src: str, dst: str, parent: int) -> np.ndarray:
        """Mission-word masks of a parent's children, most probable first (cached)."""
        key = (src, dst, int(parent))
        hit = self._ranked.get(key)
        if hit is None:
            sup = self.support(src, dst, parent)
            hit = self.mission_mask[sup.ids[np.argsort(-sup.log_p[1:], kind="stable")]]
            self._ranked[key] = hit
        return hit

    # ----------------------------------------------------------------------------------------- supports
    def support(self, src: str, dst: str, parent: int) -> Support:
        """Parent-conditioned dictionary of ``dst`` under the world-model id ``parent`` of ``src`` (cached:
        a support is immutable)."""
        key = (src, dst, int(parent))
        hit = self._supports.get(key)
        if hit is None:
            hit = self._support(src, dst, int(parent))
            if len(self._supports) > 200_000:
                self._supports.clear()
            self._supports[key] = hit
        return hit

    def _support(self, src: str, dst: str, parent: int) -> Support:
        C = self.wm.counts(src, dst)
        requested = int(parent)
        used = requested
        if src == "mission" and self._row_total(C, used) == 0:
            used = self.nearest_mission(self.mission_mask[used] if used else 0, exclude_empty=C)
        lo, hi = C.indptr[used], C.indptr[used + 1]
        ids = C.indices[lo:hi].astype(np.int64)
        cnt = C.data[lo:hi].astype(np.float64)
        if len(ids) == 0 and src != "mission":
            # a parent never demonstrated (e.g. a context (N bucket, Q) no expert flew): back off to the
            # level's marginal counts rather than a row that is all ∅ (which makes every candidate normal)
            marg = self.wm.counts(dst).astype(np.float64)
            ids = np.flatnonzero(marg > 0).astype(np.int64)
            cnt = marg[ids]
            used = 0
        n = float(cnt.sum())
        K = C.shape[1]
        p = np.empty(len(ids) + 1)
        p[0] = self.alpha / (n + self.alpha * K)            # the world model's p(∅) under this parent
        p[1:] = (cnt + self.alpha) / (n + self.alpha * K)
        return Support(parent=used, requested=requested, ids=ids, log_p=np.log(p / p.sum()), n=int(n))

    @staticmethod
    def _row_total(C, i: int) -> float:
        return float(C.data[C.indptr[i]:C.indptr[i + 1]].sum())

    def nearest_mission(self, mask, exclude_empty=None) -> int:
        """Known mission word most similar to ``mask`` (Jaccard, then count) that has children in
        ``exclude_empty`` (a pair-count matrix) when given."""
        d = jaccard_matrix(np.array([int(mask)], dtype=np.uint64), self.mission_mask)[0]
        d[0] = np.inf
        if exclude_empty is not None:
            totals = np.diff(exclude_empty.indptr)
            d[totals == 0] = np.inf
        order = np.lexsort((-self.mission_count, d))
        return int(order[0])

    # ----------------------------------------------------------------------------------------- costs
    def _stat_arrays(self, level: str) -> dict[str, np.ndarray]:
        """Per-symbol mean of every cost statistic of a level (NaN where a symbol has none)."""
        cs = self.wm.cost_stats(level)
        K = self.wm.size(level)
        out: dict[str, np.ndarray] = {}
        for stat in cs["stat"].unique().sort().to_list():
            sub = cs.filter(cs["stat"] == stat)
            a = np.full(K, np.nan)
            a[sub["id"].to_numpy()] = sub["mean"].to_numpy()
            out[stat] = a
            s = np.full(K, np.nan)
            s[sub["id"].to_numpy()] = sub["std"].to_numpy()
            out[stat + "__std"] = s
        return out

    def stat(self, level: str, name: str) -> np.ndarray:
        try:
            return self._stats[level][name]
        except KeyError:
            raise KeyError(f"world model has no {level!r} cost statistic {name!r}; rebuild it with "
                           "`dvc repro worldmodel`") from None
