"""Growing Neural Gas (Fritzke 1995) as a scikit-learn estimator, its params section and `.npz` storage.

>>> from pipeline.symbols import GrowingNeuralGas
>>> gng = GrowingNeuralGas(max_nodes=20, random_state=0).fit(X)      # doctest: +SKIP
>>> letters = gng.predict(X_new)                                     # index of the nearest node

Training (``fit``): two nodes at distinct random samples, then passes over the data in a random order
(one ``numpy.random.Generator`` stream derived from ``random_state``) with Fritzke's adaptation, edge
ageing, removal and insertion (kernel in :mod:`pipeline.symbols._gng_kernels`). The network grows by one
node every ``lam`` signals until ``max_nodes``; then ``passes`` fine-tuning passes follow, during which
``eps_b`` and ``eps_n`` decay geometrically to ``anneal`` times their value (``anneal=1`` keeps Fritzke's
constant rates). Training also stops after ``max_epochs`` passes, or as soon as the quantisation error
measured online over a pass is ``<= tol`` (``tol=0`` disables that criterion).

Refinement (``refine`` > 0, an extension; ``refine=0`` is Fritzke's algorithm alone): the online network
is polished in batch — Lloyd iterations, then LBG-U utility moves (Fritzke 1997) that carry the least
useful nodes to the worst-quantised samples — and its edges are rebuilt by competitive Hebbian learning
over the training data. On heavy-tailed motion features online GNG leaves rare, far windows to nodes that
never reach them (quantisation error ~1.35x KMeans); the refinement closes that gap (see docs/design.md).

With ``standardize=True`` the estimator first standardises its input with the mean and standard
deviation of the first training data (kept as ``feature_mean_`` / ``feature_scale_`` and saved in the
``.npz``); every method then accepts raw features, and all fitted geometry (``cluster_centers_``,
``node_mean_``, ``node_cov_``, distances returned by ``transform``, ``score``) lives in the standardised
space. :meth:`GrowingNeuralGas.to_model_space` applies the stored scaling.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from numbers import Integral, Real
from pathlib import Path

import numpy as np
import polars as pl
from sklearn.base import BaseEstimator, ClassNamePrefixFeaturesOutMixin, ClusterMixin, TransformerMixin
from sklearn.utils._param_validation import Interval
from sklearn.utils.validation import check_is_fitted, validate_data

from pipeline.config import check, param
from pipeline.errors import ConfigError, SchemaError
from pipeline.io import read_npz, write_npz
from pipeline.schemas import schema
from pipeline.symbols._gng_kernels import assign_and_sum, gng_pass, nearest_node, squared_distances, two_nearest

__all__ = ["GNGConfig", "GrowingNeuralGas", "save_gng", "load_gng", "quantisation_error", "fit_letters", "fit_sample",
           "add_letters", "SKLEARN_EXPECTED_FAILED_CHECKS"]

NPZ_FORMAT = "flyinf-gng-1"

# scikit-learn estimator checks that cannot apply to a growing vector quantiser (check name -> reason); the
# test suite runs `check_estimator` with exactly this list and requires every other check to pass.
SKLEARN_EXPECTED_FAILED_CHECKS = {
    "check_clustering": "max_nodes is an upper bound reached by growth, not a number of clusters, and labels "
                        "are node indices: with the default max_nodes=60 on the check's 50 samples nearly every "
                        "sample gets its own node, so 'ARI with the 3 blobs > 0.4' fails; and with refine=0 a "
                        "node can win no sample, so 'every label 0..max(labels_) holds a sample' need not hold. "
                        "Blob recovery is tested through the node graph's connected components instead "
                        "(tests/symbols/test_gng.py)",
}

_LLOYD_RTOL = 1e-3  # refinement: Lloyd stops once an iteration gains less than this fraction of the error

# The estimator's hyper-parameters, declared once, the scikit-learn way: ``GrowingNeuralGas`` validates with them
# (``_validate_params``), ``GNGConfig`` derives its params.yaml ranges from them, ``save_gng``/``load_gng`` store
# exactly these keys.
PARAMETER_CONSTRAINTS: dict[str, list] = {
    "max_nodes": [Interval(Integral, 2, None, closed="left")],
    "lam": [Interval(Integral, 1, None, closed="left")],
    "eps_b": [Interval(Real, 0, 1, closed="right")],
    "eps_n": [Interval(Real, 0, 1, closed="both")],
    "a_max": [Interval(Integral, 1, None, closed="left")],
    "alpha": [Interval(Real, 0, 1, closed="right")],
    "d": [Interval(Real, 0, 1, closed="right")],
    "passes": [Interval(Integral, 0, None, closed="left")],
    "max_epochs": [Interval(Integral, 1, None, closed="left")],
    "tol": [Interval(Real, 0, None, closed="left")],
    "anneal": [Interval(Real, 0, 1, closed="right")],
    "refine": [Interval(Integral, 0, None, closed="left")],
    "utility_moves": [Interval(Integral, 0, None, closed="left")],
    "standardize": ["boolean"],
    "random_state": ["random_state", np.random.Generator],
}
_HYPER = tuple(PARAMETER_CONSTRAINTS)


def _hyper(name: str, default, doc: str, like: str | None = None):
    """A GNGConfig field whose range is the estimator's constraint on ``like`` (default: ``name``)."""
    iv = PARAMETER_CONSTRAINTS[like or name][0]
    lo_key = "ge" if iv.closed in ("left", "both") else "gt"
    hi_key = "le" if iv.closed in ("right", "both") else "lt"
    return param(default, doc=doc, **{lo_key: iv.left, **({hi_key: iv.right} if iv.right is not None else {})})


@dataclass(frozen=True)
class GNGConfig:
    """params.yaml section ``gng``: one GNG on simulated motion features, one on real-flight features."""

    max_nodes: int = _hyper("max_nodes", 60, "simulated motion features: maximum number of nodes (motion letters)")
    max_nodes_real: int = _hyper("max_nodes_real", 16, "real-flight velocity features: maximum number of nodes",
                                 like="max_nodes")
    lam: int = _hyper("lam", 100, "λ: insert a node every lam signals while below max_nodes")
    eps_b: float = _hyper("eps_b", 0.2, "ε_b: winner learning rate")
    eps_n: float = _hyper("eps_n", 0.006, "ε_n: learning rate of the winner's topological neighbours")
    a_max: int = _hyper("a_max", 50, "edges of the winner older than a_max signals are removed")
    alpha: float = _hyper("alpha", 0.5, "α: error decay of q and f on insertion")
    d: float = _hyper("d", 0.995, "global error decay: every error is multiplied by d each signal")
    passes: int = _hyper("passes", 3, "fine-tuning passes over the data once max_nodes is reached")
    max_epochs: int = _hyper("max_epochs", 200, "hard cap on passes over the data (growth + fine-tuning)")
    tol: float = _hyper("tol", 0.0, "stop when a pass's online quantisation error is <= tol (0 = off)")
    anneal: float = _hyper("anneal", 0.02, "ε_b, ε_n decay to this fraction over the fine-tuning passes")
    refine: int = _hyper("refine", 15, "batch (Lloyd) iterations after the online passes; 0 = pure Fritzke")
    utility_moves: int = _hyper("utility_moves", 30, "LBG-U rounds moving low-utility nodes (needs refine > 0)")
    random_state: int = param(0, ge=0, doc="seed of the sample order and initial nodes")
    max_fit_samples: int = param(2_000_000, ge=2, doc="the fit's windows: a uniform sample of this many when the "
                                 "table has more (bounded memory); the letters of every window are predicted")

    def __post_init__(self):
        check(self)

    def estimator(self, source: str = "sim") -> GrowingNeuralGas:
        """A standardising :class:`GrowingNeuralGas` for ``source`` ('sim' or 'real')."""
        if source not in ("sim", "real"):
            raise ConfigError(f"gng: source {source!r}, expected 'sim' or 'real'")
        kw = {k: getattr(self, k) for k in _HYPER if hasattr(self, k)}
        kw["max_nodes"] = self.max_nodes if source == "sim" else self.max_nodes_real
        return GrowingNeuralGas(**kw, standardize=True)


def quantisation_error(X: np.ndarray, centers: np.ndarray) -> float:
    """Mean squared Euclidean distance of the rows of ``X`` to their nearest centre."""
    _, d2 = nearest_node(np.ascontiguousarray(X, dtype=np.float64), np.ascontiguousarray(centers, dtype=np.float64))
    return float(d2.mean())


def _largest_first(values: np.ndarray, k: int) -> np.ndarray:
    """Indices of the (at most) ``k`` largest positive ``values``, largest first, ties by index: the first
    ``k`` of ``np.argsort(-values, kind="stable")`` restricted to values > 0, without sorting all of them."""
    pos = np.flatnonzero(values > 0)
    if pos.size > k:
        v = values[pos]
        pos = pos[v >= np.partition(v, pos.size - k)[pos.size - k]]  # every value >= the k-th largest
    return pos[np.argsort(-values[pos], kind="stable")][:k]


def _seed_from(random_state) -> int:
    if isinstance(random_state, np.random.RandomState):
        return int(random_state.randint(0, 2**31 - 1))
    return int(np.random.default_rng(random_state).integers(0, 2**63 - 1))


class GrowingNeuralGas(ClassNamePrefixFeaturesOutMixin, TransformerMixin, ClusterMixin, BaseEstimator):
    """Growing Neural Gas vector quantiser with a learned topology (Fritzke 1995).

    Parameters
    ----------
    max_nodes : growth stops at this many nodes.
    lam : λ, a node is inserted every ``lam`` signals (global signal counter, also across ``partial_fit``).
    eps_b, eps_n : learning rates of the winner and of its topological neighbours.
    a_max : maximum edge age; older edges are removed, then nodes left without edges.
    alpha : error decay of the two nodes between which a node is inserted.
    d : every node's error is multiplied by ``d`` after each signal (Fritzke's d = 0.995).
    passes : fine-tuning passes once ``max_nodes`` is reached (``fit`` only).
    max_epochs : maximum number of passes of ``fit``.
    tol : ``fit`` stops once a pass's online quantisation error is ``<= tol``; 0 disables.
    anneal : learning rates decay geometrically to ``anneal`` x their value over the fine-tuning passes.
    refine : after the online passes of ``fit``, at most ``refine`` batch iterations: every node moves to the
        mean of the samples it wins (Lloyd), a node that wins none moves onto the worst-quantised sample;
        the edges are then rebuilt by competitive Hebbian learning (the GNG edge rule s1-s2 applied once to
        every sample, age 0). ``refine=0`` is Fritzke's algorithm alone.
    utility_moves : rounds of LBG-U utility moves within the refinement (see ``_refine``); 0 = Lloyd only.
    standardize : standardise inputs with the first training data's mean/std (stored, see module doc).
    random_state : int, ``numpy.random.Generator``, ``RandomState`` or None.

    Fitted attributes
    -----------------
    cluster_centers_ (n_nodes_, n_features), edges_ (n_edges, 2) with i < j sorted, edge_ages_, n_nodes_,
    node_error_ (Fritzke's accumulated error), and over the training data of the last ``fit``/``partial_fit``
    call: labels_, node_count_, node_mean_, node_cov_ (maximum-likelihood covariance, zeros for nodes with
    fewer than 2 samples; mean = the node for empty nodes), quantisation_error_; n_iter_ (passes),
    n_signals_, feature_mean_, feature_scale_.
    """

    _parameter_constraints: dict = PARAMETER_CONSTRAINTS

    def __init__(self, max_nodes=60, lam=100, eps_b=0.2, eps_n=0.006, a_max=50, alpha=0.5, d=0.995, passes=3,
                 max_epochs=200, tol=0.0, anneal=0.02, refine=15, utility_moves=30, standardize=False,
                 random_state=None):
        self.max_nodes = max_nodes
        self.lam = lam
        self.eps_b = eps_b
        self.eps_n = eps_n
        self.a_max = a_max
        self.alpha = alpha
        self.d = d
        self.passes = passes
        self.max_epochs = max_epochs
        self.tol = tol
        self.anneal = anneal
        self.refine = refine
        self.utility_moves = utility_moves
        self.standardize = standardize
        self.random_state = random_state

    # -------------------------------------------------------------------------------------------- training
    def _start(self, X: np.ndarray) -> np.ndarray:
        """Scaling, seed and the two initial nodes from the first training data; returns X in model space."""
        self._validate_params()          # scikit-learn, from _parameter_constraints
        if self.standardize:
            mean = X.mean(axis=0)
            scale = X.std(axis=0)
            scale[~(scale > 0)] = 1.0
        else:
            mean, scale = np.zeros(X.shape[1]), np.ones(X.shape[1])
        self.feature_mean_, self.feature_scale_ = mean, scale
        Z = self._scaled(X)
        self._seed = _seed_from(self.random_state)
        self._passes_done = 0
        m, dim = Z.shape
        self._nodes = np.zeros((self.max_nodes, dim))
        self._error = np.zeros(self.max_nodes)
        self._ages = np.full((self.max_nodes, self.max_nodes), -1, dtype=np.int64)
        self._state = np.array([2, 0], dtype=np.int64)
        first = np.random.default_rng([self._seed, 0]).choice(m, size=2, replace=False)
        self._nodes[:2] = Z[first]
        return Z

    def _pass(self, Z: np.ndarray, factor0: float, factor1: float, kernel=gng_pass) -> float:
        if self._ages.shape[0] != self.max_nodes:  # the kernel indexes the state arrays without bounds checks
            raise ValueError(f"GrowingNeuralGas: max_nodes={self.max_nodes!r} differs from the {self._ages.shape[0]} "
                             "the network was started with; call fit to start again")
        order = np.random.default_rng([self._seed, 1 + self._passes_done]).permutation(Z.shape[0])
        total = kernel(Z, order, self._nodes, self._error, self._ages, self._state, int(self.max_nodes),
                       int(self.lam), float(self.eps_b * factor0), float(self.eps_b * factor1),
                       float(self.eps_n * factor0), float(self.eps_n * factor1), int(self.a_max), float(self.alpha),
                       float(self.d), True)
        self._passes_done += 1
        return float(total) / Z.shape[0]

    def _fit(self, X, kernel=gng_pass):
        """The fit with ``kernel`` as the inner pass (tests pass the numpy oracle)."""
        X = validate_data(self, X, dtype=np.float64, ensure_min_samples=2, order="C")
        Z = self._start(X)
        grown_at = None
        n_iter = 0
        by_tol = False
        for epoch in range(self.max_epochs):
            if grown_at is None and self._state[0] >= self.max_nodes:
                grown_at = epoch
            f0 = f1 = 1.0
            if grown_at is not None:
                k = epoch - grown_at
                if k >= self.passes:
                    break
                f0 = self.anneal ** (k / self.passes)
                f1 = self.anneal ** ((k + 1) / self.passes)
            qe = self._pass(Z, f0, f1, kernel)
            n_iter += 1
            if self.tol > 0 and qe <= self.tol:
                by_tol = True
                break
        if grown_at is None and self._state[0] >= self.max_nodes:
            grown_at = n_iter
        # converged: stopped by the tolerance, or grown to max_nodes and all fine-tuning passes done
        self.converged_ = by_tol or (grown_at is not None and n_iter - grown_at >= self.passes)
        self.n_refine_, nearest = self._refine(Z) if self.refine else (0, None)
        self.n_iter_ = n_iter
        self._finish(Z, nearest)
        return self

    def _refine(self, Z: np.ndarray) -> tuple[int, tuple]:
        """Batch refinement after the online passes (``refine`` > 0); returns the Lloyd iterations run
        and (nearest node, squared distance) of every sample for the final nodes.

        1. Lloyd: every node moves to the mean of the samples it wins, at most ``refine`` iterations, until
           the assignment is stable or an iteration gains less than ``_LLOYD_RTOL`` of the error; a node that
           wins no sample is moved onto the worst-quantised sample.
        2. Utility moves (LBG-U, Fritzke 1997): up to ``utility_moves`` rounds, each moving the ``k`` nodes of
           lowest utility U_j = sum over the samples j wins of (d_second^2 - d_first^2) — the error increase
           if j were removed — into the ``k`` cells of highest error (halfway from that node to its worst
           sample, i.e. splitting the cell), then Lloyd again; a round is kept
           only if the quantisation error decreased, otherwise it is undone and ``k`` halves (stop at 0);
           ``k`` starts at max(1, n_nodes // 15).
        3. Edges are rebuilt by competitive Hebbian learning: the GNG edge rule (nearest - second nearest)
           applied once to every sample, age 0.
        The quantisation error never increases through these steps."""
        n = int(self._state[0])
        C, sse, total = self._lloyd(Z, self._nodes[:n].copy())
        k = max(1, n // 15)
        near = None   # two_nearest(Z, C) of the current C: kept through a rejected round, where C does not change
        for _ in range(self.utility_moves):
            if k == 0 or n < 3:
                break
            near = near or two_nearest(Z, C)
            s1, _, d1, d2 = near
            utility = np.bincount(s1, weights=d2 - d1, minlength=n)
            err = np.bincount(s1, weights=d1, minlength=n)
            trial = C.copy()
            low = np.argsort(utility, kind="stable")[:k]
            donors = [h for h in np.argsort(-err, kind="stable") if h not in set(low.tolist())][:k]
            for j, h in zip(low, donors):
                members = np.flatnonzero(s1 == h)
                if len(members) == 0:
                    continue
                far = members[np.argmax(d1[members])]
                trial[j] = 0.5 * (C[h] + Z[far])   # split the highest-error cell towards its worst sample
            # the bounds start from C's exact first/second distances (only the moved nodes drift): no full search
            trial, sse_t, its = self._lloyd(Z, trial, start=(s1, d1, d2, C))
            total += its
            if sse_t < sse:
                C, sse, near = trial, sse_t, None
            else:
                k //= 2
        self._nodes[:n] = C
        s1, s2, d1, _ = near or two_nearest(Z, C)
        seen = np.zeros(n * n, dtype=bool)
        seen[np.minimum(s1, s2) * n + np.maximum(s1, s2)] = True
        pairs = np.flatnonzero(seen)   # the distinct pairs, ascending
        self._ages[:n, :n] = -1
        self._ages[pairs // n, pairs % n] = 0
        self._ages[pairs % n, pairs // n] = 0
        return total, (s1, d1)   # (s1, d1) = nearest_node(Z, C): the same distances and tie rule

    def _lloyd(self, Z: np.ndarray, C: np.ndarray, start=None) -> tuple[np.ndarray, float, int]:
        """At most ``refine`` Lloyd iterations from ``C`` (updated in place), stopping once the assignment is
        stable or an iteration improves the quantisation error by less than ``_LLOYD_RTOL``; a node that wins no
        sample is moved onto the worst-quantised sample. Returns (C, SSE of C, iterations). The assignment
        carries Hamerly bounds from one iteration to the next (exact: the same labels as a full search); ``start``
        = (nearest, d_nearest^2, d_second^2, nodes) of every sample for some ``nodes`` seeds them, so the first
        iteration searches only the samples the move from ``nodes`` to ``C`` may have changed."""
        stable_test = False   # the previous iteration moved the nodes to their means (no relocation)
        last = np.inf
        m = Z.shape[0]
        if start is None:
            labels = np.zeros(m, np.int64)
            upper, lower = np.empty(m), np.empty(m)
            C_prev = C.copy()
            first = True
        else:
            labels, upper, lower, C_prev = start[0].copy(), np.sqrt(start[1]), np.sqrt(start[2]), start[3].copy()
            first = False
        for it in range(1, self.refine + 1):
            d2, sums, count, changed = assign_and_sum(Z, C, C_prev, labels, upper, lower, first)
            first = False
            sse = float(d2.sum())
            empty = np.flatnonzero(count == 0)
            if empty.size:
                C_prev = C.copy()
                if self._relocate(Z, C, d2, empty):
                    stable_test, last = False, np.inf
                    continue
            if stable_test and (changed == 0 or sse > (1.0 - _LLOYD_RTOL) * last):
                return C, sse, it
            stable_test, last = True, sse
            full = count > 0
            C_prev = C.copy()
            C[full] = sums[full] / count[full, None]
        return C, float(nearest_node(Z, C)[1].sum()), self.refine

    @staticmethod
    def _relocate(Z: np.ndarray, C: np.ndarray, d2: np.ndarray, empty: np.ndarray) -> bool:
        """Move the empty nodes onto the worst-quantised samples, distinct in value; False if none is left."""
        far = _largest_first(d2, 64 * len(empty))
        if far.size == 0:
            return False
        _, first = np.unique(Z[far], axis=0, return_index=True)
        picks = far[np.sort(first)][: len(empty)]
        C[empty[: len(picks)]] = Z[picks]
        return True

    def fit(self, X, y=None):
        """Train a new network on ``X`` (n_samples, n_features); ``y`` is ignored."""
        return self._fit(X)

    def partial_fit(self, X, y=None):
        """One pass over ``X`` at the constant rates ``eps_b``, ``eps_n`` (growth continues while below
        ``max_nodes``). The first call initialises the network (and the scaling, when standardising)."""
        first = not hasattr(self, "_state")
        X = validate_data(self, X, dtype=np.float64, ensure_min_samples=2 if first else 1, order="C", reset=first)
        if first:
            Z = self._start(X)
            self.n_iter_ = 0
            self.n_refine_ = 0
            self.converged_ = False
        else:
            Z = self._scaled(X)
        self._pass(Z, 1.0, 1.0)
        self.n_iter_ += 1
        self._finish(Z)
        return self

    def _finish(self, Z: np.ndarray, nearest: tuple | None = None) -> None:
        """Fitted attributes from the network; ``nearest`` = (nearest node, squared distance) of every row of
        ``Z`` for these nodes when the caller already has it (the refinement does)."""
        n = int(self._state[0])
        self.n_nodes_ = n
        self._n_features_out = n
        self.n_signals_ = int(self._state[1])
        self.cluster_centers_ = self._nodes[:n].copy()
        self.node_error_ = self._error[:n].copy()
        iu, ju = np.nonzero(np.triu(self._ages[:n, :n] >= 0, k=1))
        self.edges_ = np.stack([iu, ju], axis=1).astype(np.int64)
        self.edge_ages_ = self._ages[iu, ju].copy()
        labels, d2 = nearest if nearest is not None else nearest_node(Z, self.cluster_centers_)
        self.labels_ = labels
        self.quantisation_error_ = float(d2.mean())
        self._node_stats(Z, labels)

    def _node_stats(self, Z: np.ndarray, labels: np.ndarray) -> None:
        n, dim = self.n_nodes_, Z.shape[1]
        count = np.bincount(labels, minlength=n).astype(np.int64)
        mean = self.cluster_centers_.copy()
        cov = np.zeros((n, dim, dim))
        # stable, so the same permutation with any algorithm: 16-bit labels take numpy's radix sort
        order = np.argsort(labels.astype(np.int16) if n <= np.iinfo(np.int16).max else labels, kind="stable")
        bounds = np.concatenate([[0], np.cumsum(count)])
        for j in np.flatnonzero(count):  # loop over nodes, not samples
            block = Z[order[bounds[j]:bounds[j + 1]]]
            mean[j] = block.mean(axis=0)
            if count[j] >= 2:
                c = block - mean[j]
                cov[j] = c.T @ c / count[j]
        self.node_count_, self.node_mean_, self.node_cov_ = count, mean, cov

    # ------------------------------------------------------------------------------------------- inference
    def _scaled(self, X: np.ndarray) -> np.ndarray:
        Z = np.subtract(X, self.feature_mean_, dtype=np.float64, order="C")  # a new array, scaled in place
        return np.divide(Z, self.feature_scale_, out=Z)

    def to_model_space(self, X) -> np.ndarray:
        """``X`` standardised with the stored training statistics (identity when ``standardize=False``)."""
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False, order="C")
        return self._scaled(X)

    def predict(self, X) -> np.ndarray:
        """Index of the nearest node (the letter) of every sample."""
        return nearest_node(self.to_model_space(X), self.cluster_centers_)[0]

    def transform(self, X) -> np.ndarray:
        """Euclidean distances (n_samples, n_nodes_) to every node, in model space."""
        return np.sqrt(squared_distances(self.to_model_space(X), self.cluster_centers_))

    def score(self, X, y=None) -> float:
        """Negative quantisation error (mean squared distance to the nearest node) of ``X``."""
        return -float(nearest_node(self.to_model_space(X), self.cluster_centers_)[1].mean())

    def adjacency(self) -> np.ndarray:
        """Boolean (n_nodes_, n_nodes_) adjacency matrix of the node graph."""
        check_is_fitted(self)
        a = np.zeros((self.n_nodes_, self.n_nodes_), dtype=bool)
        a[self.edges_[:, 0], self.edges_[:, 1]] = True
        return a | a.T

    def connected_components(self) -> np.ndarray:
        """Component index of every node of the edge graph (components numbered by their lowest node)."""
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import connected_components

        return connected_components(csr_matrix(self.adjacency()), directed=False)[1].astype(np.int64)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.non_deterministic = False
        return tags


# ------------------------------------------------------------------------------------------- segments table
def _feature_block(segments: pl.DataFrame, columns: list[str], where, start: int = 0) -> np.ndarray:
    """``segments[columns]`` as a float64 array; a missing column, a null or a non-finite feature raises
    :class:`SchemaError` naming ``where``, the column and the row (``start`` = the table row of the frame's first)."""
    missing = [c for c in columns if c not in segments.columns]
    if missing:
        raise SchemaError(f"{where}: missing feature column {missing[0]!r} (expected {columns})")
    for c in columns:
        if segments[c].null_count():
            row = start + int(segments[c].is_null().arg_max())
            raise SchemaError(f"{where}: feature {c!r} is null at row {row}; expected a finite number (rebuild "
                              "with `dvc repro features_sim features_real`)")
    if not segments.height:
        return np.zeros((0, len(columns)))
    X = segments.select(columns).to_numpy().astype(np.float64, copy=False)
    bad = ~np.isfinite(X)
    if bad.any():
        row, col = map(int, np.argwhere(bad)[0])
        raise SchemaError(f"{where}: feature {columns[col]!r} is {float(X[row, col])} at row {start + row}; expected "
                          "a finite number (rebuild with `dvc repro features_sim features_real`)")
    return X


def fit_sample(segments: pl.DataFrame | str | Path, columns: Sequence[str], max_samples: int | None = None,
               random_state=0, where=None, batch_rows: int | None = None) -> tuple[np.ndarray, int]:
    """The training array of ``segments[columns]`` and the table's number of rows. ``segments``: a DataFrame,
    or the path of a segments Parquet table, read a batch at a time (:func:`pipeline.batches.row_batches`).

    Every row is checked (:func:`_feature_block`). With more than ``max_samples`` rows, ``max_samples`` of them
    are drawn uniformly without replacement and kept in table order: each batch's share is hypergeometric
    given what is left, so memory holds one batch and the sample. Otherwise every row is kept, in order,
    and no random number is drawn."""
    columns = list(columns)
    if isinstance(segments, pl.DataFrame):
        n, batches, where = segments.height, [segments], where or "segments"
    else:
        from pipeline.batches import BATCH_ROWS, n_rows, row_batches

        n, where = n_rows(segments, "segments"), where or segments
        batches = row_batches(segments, "segments", [c for c in columns if c in schema("segments").names],
                              batch_rows or BATCH_ROWS)
    k = n if max_samples is None else min(n, int(max_samples))
    rng = np.random.default_rng(np.random.SeedSequence(_seed_from(random_state), spawn_key=(0,))) if k < n else None
    X = np.empty((k, len(columns)))
    start = filled = 0
    for df in batches:
        block = _feature_block(df, columns, where, start)
        if rng is not None:
            left, need = n - start, k - filled
            take = rng.hypergeometric(len(block), left - len(block), need) if left > len(block) else need
            block = block[np.sort(rng.choice(len(block), size=take, replace=False))]
        X[filled:filled + len(block)] = block
        filled += len(block)
        start += df.height
    if start != n or filled != k:
        raise SchemaError(f"{where}: {start} rows read, {n} expected (the table changed while it was read)")
    return X, n


def fit_letters(segments: pl.DataFrame | str | Path, columns: Sequence[str], model: GrowingNeuralGas,
                where=None, max_samples: int | None = None) -> tuple[GrowingNeuralGas, dict]:
    """Fit ``model`` on ``segments[columns]`` (a DataFrame or a segments Parquet path; at most ``max_samples``
    windows, drawn by :func:`fit_sample` with the model's ``random_state``). Returns (model, summary).

    With fewer than 2 windows (e.g. no real flights) nothing is fitted: the model is returned unfitted and
    the summary says ``fitted: false``. A null or non-finite feature raises :class:`SchemaError` naming
    ``where``, the column and the row. :func:`add_letters` then labels the windows."""
    X, n = fit_sample(segments, columns, max_samples, model.random_state, where)
    summary = {"features": list(columns), "n_samples": int(n), "fit_samples": int(len(X)), "fitted": False,
               "nodes": 0, "edges": 0, "quantisation_error": None, "n_iter": 0, "converged": False,
               "max_nodes": int(model.max_nodes)}
    if len(X) < 2:
        return model, summary
    model.fit(X)
    summary.update(fitted=True, nodes=int(model.n_nodes_), edges=int(len(model.edges_)),
                   quantisation_error=float(model.quantisation_error_), n_iter=int(model.n_iter_),
                   converged=bool(model.converged_))
    return model, summary


def add_letters(segments: pl.DataFrame, columns: Sequence[str], model: GrowingNeuralGas, where="segments",
                start: int = 0) -> pl.DataFrame:
    """``segments`` with ``letter`` = the nearest node of every window (null when ``model`` is unfitted);
    a batch of a larger table gives ``start``, its first row's index, for the error messages. On the
    training windows this is ``model.labels_`` (the assignment is row by row)."""
    if not hasattr(model, "_state"):
        return segments.with_columns(pl.lit(None, dtype=pl.Int32).alias("letter"))
    X = _feature_block(segments, list(columns), where, start)
    letters = model.predict(X).astype(np.int32) if len(X) else np.zeros(0, dtype=np.int32)
    return segments.with_columns(pl.Series("letter", letters, dtype=pl.Int32))


# ---------------------------------------------------------------------------------------------------- storage
_FITTED_ARRAYS = ("feature_mean_", "feature_scale_", "cluster_centers_", "node_error_", "edges_", "edge_ages_",
                  "labels_", "node_count_", "node_mean_", "node_cov_")
_FITTED_SCALARS = ("n_nodes_", "n_signals_", "n_iter_", "n_refine_", "quantisation_error_", "converged_",
                   "n_features_in_")
_STATE = ("_nodes", "_error", "_ages", "_state")


def save_gng(model: GrowingNeuralGas, path: str | Path, feature_names: Sequence[str] | None = None) -> Path:
    """Write ``model`` (hyper-parameters, fitted attributes and the training state needed by ``partial_fit``)
    to ``path`` as ``.npz`` without pickled objects. An unfitted model is written with ``fitted = False``."""
    rs = model.random_state
    if rs is not None and not isinstance(rs, (int, np.integer)):
        rs = None  # a Generator/RandomState is not stored; the seed actually used is (``seed``)
    arrays = {"format": np.array(NPZ_FORMAT), "fitted": np.array(hasattr(model, "_state"))}
    for name in _HYPER:
        value = rs if name == "random_state" else getattr(model, name)
        arrays[f"param_{name}"] = np.array(-1 if value is None else value)
    arrays["param_random_state_is_none"] = np.array(rs is None)
    if feature_names is not None:
        arrays["feature_names"] = np.array([str(f) for f in feature_names], dtype=str)
    if hasattr(model, "_state"):
        for name in _FITTED_ARRAYS + _FITTED_SCALARS + _STATE:
            arrays[name.lstrip("_")] = np.asarray(getattr(model, name))
        arrays["seed"] = np.array(model._seed, dtype=np.int64)
        arrays["passes_done"] = np.array(model._passes_done, dtype=np.int64)
    return write_npz(path, **arrays)


def load_gng(path: str | Path) -> GrowingNeuralGas:
    """Read a model written by :func:`save_gng` (``allow_pickle=False``). A fitted model gets back every
    fitted attribute, so ``predict`` gives the same letters and ``partial_fit`` continues the same stream;
    ``feature_names_`` holds the stored feature names (or None)."""
    path = Path(path)
    if not path.exists():
        raise SchemaError(f"{path}: GNG model not found; build it with `dvc repro gng_sim gng_real`")
    try:
        z = read_npz(path)
    except (OSError, ValueError) as e:
        raise SchemaError(f"{path}: not a readable .npz GNG model ({e})") from None
    fmt = str(z.get("format", np.array("?")))
    if fmt != NPZ_FORMAT:
        raise SchemaError(f"{path}: model format {fmt!r}, this code reads {NPZ_FORMAT!r}; rebuild it with "
                          "`dvc repro gng_sim gng_real`")
    kwargs = {}
    for name in _HYPER:
        v = z[f"param_{name}"].item()
        kwargs[name] = v
    kwargs["random_state"] = None if bool(z["param_random_state_is_none"]) else int(kwargs["random_state"])
    model = GrowingNeuralGas(**kwargs)
    if bool(z["fitted"]):
        for name in _FITTED_ARRAYS + _STATE:
            setattr(model, name, z[name.lstrip("_")].copy())
        for name in _FITTED_SCALARS:
            v = z[name].item()
            setattr(model, name, v)
        model._n_features_out = model.n_nodes_
        model._seed = int(z["seed"])
        model._passes_done = int(z["passes_done"])
        model.feature_names_ = tuple(z["feature_names"].tolist()) if "feature_names" in z else None
    return model
