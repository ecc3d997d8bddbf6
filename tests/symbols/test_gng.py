"""GrowingNeuralGas: acceptance (blobs, ring, determinism, numba == numpy), Fritzke steps on crafted states,
the scikit-learn estimator contract and .npz storage."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from sklearn.metrics import adjusted_rand_score

from pipeline.errors import ConfigError, SchemaError
from pipeline.symbols import GNGConfig, GrowingNeuralGas, load_gng, save_gng
from pipeline.symbols._gng_kernels import gng_pass
from pipeline.symbols.gng import SKLEARN_EXPECTED_FAILED_CHECKS as EXPECTED_FAILED_CHECKS
from pipeline.symbols.gng import quantisation_error
from tests.symbols.gng_reference import gng_pass_reference


def blobs(n_per=400, seed=0, dim=2, sep=10.0):
    rng = np.random.default_rng(seed)
    centres = np.zeros((3, dim))
    centres[1, 0] = sep
    centres[2, 1] = sep
    y = np.repeat(np.arange(3), n_per)
    X = centres[y] + rng.normal(0.0, 1.0, (3 * n_per, dim))
    perm = rng.permutation(len(y))
    return X[perm], y[perm], centres


def ring(n=1500, seed=0, noise=0.02):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, 2 * np.pi, n)
    r = 1.0 + rng.normal(0.0, noise, n)
    return np.c_[r * np.cos(theta), r * np.sin(theta)]


# ------------------------------------------------------------------------------------------------ acceptance
@pytest.mark.parametrize("refine", [0, 10])  # Fritzke alone, and with the batch refinement
def test_three_blobs_nodes_in_every_blob_and_components_match_blobs(refine):
    X, y, centres = blobs()
    gng = GrowingNeuralGas(max_nodes=24, refine=refine, random_state=3).fit(X)
    assert gng.n_nodes_ == 24
    # every blob holds nodes: nodes within 3 sigma of each blob centre
    d_nodes = np.linalg.norm(gng.cluster_centers_[:, None, :] - centres[None], axis=2)
    per_blob = (d_nodes < 3.0).sum(axis=0)
    assert np.all(per_blob >= 3), per_blob
    labels = gng.predict(X)
    # label-free mapping: the connected component of the predicted node (the topology found the blobs)
    comp = gng.connected_components()
    assert adjusted_rand_score(y, comp[labels]) >= 0.95
    # supervised mapping: each node -> majority blob of its samples
    majority = np.array([np.bincount(y[labels == j], minlength=3).argmax() if np.any(labels == j) else -1
                         for j in range(gng.n_nodes_)])
    assert adjusted_rand_score(y, majority[labels]) >= 0.95
    # and the raw node labels are a refinement of the blobs: every node's samples come from one blob
    purity = sum(np.bincount(y[labels == j]).max() for j in np.unique(labels)) / len(y)
    assert purity >= 0.99


@pytest.mark.parametrize("refine", [0, 10])
def test_ring_edge_graph_is_one_cycle(refine):
    X = ring()
    gng = GrowingNeuralGas(max_nodes=20, refine=refine, random_state=1).fit(X)
    n = gng.n_nodes_
    assert n == 20
    deg = gng.adjacency().sum(axis=1)
    assert np.all(deg == 2), deg
    assert len(gng.edges_) == n
    ncomp, _ = connected_components(csr_matrix(gng.adjacency()), directed=False)
    assert ncomp == 1
    # the cycle goes around the ring: consecutive nodes along it have increasing angle (one winding)
    ang = np.arctan2(gng.cluster_centers_[:, 1], gng.cluster_centers_[:, 0])
    adj = gng.adjacency()
    path, prev = [0], -1
    while len(path) < n:
        nxt = [j for j in np.flatnonzero(adj[path[-1]]) if j != prev][0]
        prev = path[-1]
        path.append(nxt)
    steps = np.angle(np.exp(1j * np.diff(ang[path + [0]])))
    assert abs(abs(steps.sum()) - 2 * np.pi) < 1e-6


def test_same_random_state_same_result_and_different_state_differs():
    X, _, _ = blobs(n_per=200, seed=4)
    a = GrowingNeuralGas(max_nodes=15, random_state=11).fit(X)
    b = GrowingNeuralGas(max_nodes=15, random_state=11).fit(X)
    c = GrowingNeuralGas(max_nodes=15, random_state=12).fit(X)
    np.testing.assert_array_equal(a.cluster_centers_, b.cluster_centers_)
    np.testing.assert_array_equal(a.edges_, b.edges_)
    np.testing.assert_array_equal(a.labels_, b.labels_)
    np.testing.assert_array_equal(a.node_error_, b.node_error_)
    assert not np.array_equal(a.cluster_centers_, c.cluster_centers_)
    # a Generator is accepted as random_state and gives the same stream as its seed
    d = GrowingNeuralGas(max_nodes=15, random_state=np.random.default_rng(11)).fit(X)
    e = GrowingNeuralGas(max_nodes=15, random_state=np.random.default_rng(11)).fit(X)
    np.testing.assert_array_equal(d.cluster_centers_, e.cluster_centers_)


def _copy(model):
    return model._nodes.copy(), model._error.copy(), model._ages.copy(), model._state.copy()


def test_numba_and_numpy_fit_agree():
    X, _, _ = blobs(n_per=150, seed=5, dim=3, sep=6.0)
    # refine=0: compare the online kernels themselves (a batch refinement could hide a difference)
    kw = dict(max_nodes=14, lam=25, a_max=8, passes=3, refine=0, random_state=2)  # small a_max: removals happen
    fast = GrowingNeuralGas(**kw).fit(X)
    ref = GrowingNeuralGas(**kw)._fit(X, kernel=gng_pass_reference)
    assert fast.n_nodes_ == ref.n_nodes_
    assert fast.n_signals_ == ref.n_signals_
    np.testing.assert_array_equal(fast.edges_, ref.edges_)
    np.testing.assert_array_equal(fast.edge_ages_, ref.edge_ages_)
    np.testing.assert_allclose(fast.cluster_centers_, ref.cluster_centers_, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.node_error_, ref.node_error_, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(fast.labels_, ref.labels_)


def test_numba_and_numpy_pass_agree_through_removals():
    # a_max = 2 on separated blobs: edges die, nodes are removed and re-inserted. The numba kernel runs whole
    # passes; the reference runs signal by signal (constant rates, so chunking changes nothing), which also
    # lets the test see the node count drop.
    X, _, _ = blobs(n_per=100, seed=6, sep=8.0)
    model = GrowingNeuralGas(max_nodes=12, lam=10, a_max=2, random_state=0)
    model._start(np.ascontiguousarray(X))
    fast, ref = _copy(model), _copy(model)
    args = (12, 10, 0.05, 0.05, 0.006, 0.006, 2, 0.5, 0.995, True)
    drops = 0
    for p in range(3):
        order = np.random.default_rng(p).permutation(len(X))
        t_fast = gng_pass(X, order, *fast, *args)
        t_ref = 0.0
        for i in range(len(order)):
            before = int(ref[3][0])
            t_ref += gng_pass_reference(X, order[i:i + 1], *ref, *args)
            drops += int(ref[3][0]) < before
        assert t_fast == pytest.approx(t_ref, rel=1e-9)
        for a, b in zip(fast, ref):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    assert drops > 0



def test_numba_pass_equals_the_reference_on_exact_ties_across_gather_chunks():
    """Duplicate rows and duplicate nodes on a coarse grid make exact distance ties for the winner and the second
    winner (first index wins); 3,000 signals cross the kernel's 1,024-signal gather chunks. Bit for bit."""
    rng = np.random.default_rng(11)
    X = np.ascontiguousarray(np.round(rng.normal(size=(3000, 3)), 0))   # ~60 distinct points, many duplicates
    model = GrowingNeuralGas(max_nodes=10, lam=50, a_max=5, random_state=3)
    model._start(X)
    model._nodes[1] = model._nodes[0]                                      # two equal nodes: a tie on every signal
    fast, ref = _copy(model), _copy(model)
    order = np.random.default_rng(4).permutation(len(X))
    args = (10, 50, 0.3, 0.05, 0.01, 0.002, 5, 0.5, 0.995, True)
    t_fast = gng_pass(X, order, *fast, *args)
    t_ref = gng_pass_reference(X, order, *ref, *args)
    assert t_fast == t_ref
    for a, b in zip(fast, ref):
        np.testing.assert_array_equal(a, b)
    assert int(fast[3][0]) == 10


# ------------------------------------------------------------------------------------- Fritzke steps by hand
def _state(nodes, edges, max_nodes=6, errors=None):
    n, dim = nodes.shape
    w = np.zeros((max_nodes, dim))
    w[:n] = nodes
    e = np.zeros(max_nodes)
    if errors is not None:
        e[:n] = errors
    ages = np.full((max_nodes, max_nodes), -1, dtype=np.int64)
    for i, j, a in edges:
        ages[i, j] = ages[j, i] = a
    return w, e, ages, np.array([n, 0], dtype=np.int64)


@pytest.mark.parametrize("kernel", [gng_pass, gng_pass_reference])
def test_step_adapts_winner_and_neighbours_and_ages_edges(kernel):
    nodes = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    w, e, ages, st = _state(nodes, [(0, 2, 4)])
    x = np.array([[0.2, 0.0]])
    kernel(x, np.array([0]), w, e, ages, st, 6, 1000, 0.5, 0.5, 0.1, 0.1, 50, 0.5, 1.0, True)
    np.testing.assert_allclose(w[0], [0.1, 0.0])          # winner moved by eps_b
    np.testing.assert_allclose(w[2], [0.02, 0.9])         # topological neighbour moved by eps_n
    np.testing.assert_allclose(w[1], [1.0, 0.0])          # second winner, not yet a neighbour: unmoved
    assert ages[0, 2] == ages[2, 0] == 5                   # aged
    assert ages[0, 1] == ages[1, 0] == 0                   # edge s1-s2 created
    assert e[0] == pytest.approx(0.04)                    # squared distance accumulated


@pytest.mark.parametrize("kernel", [gng_pass, gng_pass_reference])
def test_exact_ties_go_to_the_lower_index_for_winner_and_second_winner(kernel):
    # nodes 1, 2, 4 sit on the same point: the winner is 1, the second winner 2 (not 4); node 3 is farther
    nodes = np.array([[5.0, 5.0], [1.0, 0.0], [1.0, 0.0], [0.0, 3.0], [1.0, 0.0]])
    w, e, ages, st = _state(nodes, [])
    kernel(np.array([[0.0, 0.0]]), np.array([0]), w, e, ages, st, 6, 1000, 0.5, 0.5, 0.0, 0.0, 50, 0.5, 1.0, True)
    np.testing.assert_allclose(w[1], [0.5, 0.0])          # the winner moved
    np.testing.assert_allclose(w[[2, 4]], [[1.0, 0.0], [1.0, 0.0]])
    assert ages[1, 2] == ages[2, 1] == 0                   # edge winner - second winner
    assert (ages[[0, 3, 4]] < 0).all() and (ages[1, [0, 3, 4]] < 0).all()


@pytest.mark.parametrize("kernel", [gng_pass, gng_pass_reference])
def test_old_edge_removed_and_isolated_node_removed_with_last_moved_in(kernel):
    # 0 - 1 (fresh), 0 - 2 (at a_max: dies after ageing), 2 has no other edge; node 3 (last) linked to 1
    nodes = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 3.0], [2.0, 0.0]])
    w, e, ages, st = _state(nodes, [(0, 1, 0), (0, 2, 5), (1, 3, 1)], errors=[1.0, 2.0, 3.0, 4.0])
    kernel(np.array([[0.1, 0.0]]), np.array([0]), w, e, ages, st, 6, 1000, 0.0001, 0.0001, 0.0, 0.0, 5, 0.5,
           1.0, True)
    assert st[0] == 3
    np.testing.assert_allclose(w[2], [2.0, 0.0])          # former node 3 now at index 2
    assert e[2] == 4.0 and e[3] == 0.0
    assert ages[1, 2] == ages[2, 1] == 1                   # its edge moved with it
    assert ages[0, 2] == -1 and np.all(ages[3] == -1) and np.all(ages[:, 3] == -1)
    assert ages[0, 1] == 0


@pytest.mark.parametrize("kernel", [gng_pass, gng_pass_reference])
def test_insertion_between_highest_error_node_and_its_worst_neighbour(kernel):
    nodes = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0], [10.0, 10.0]])
    # node 1 has the largest error; its neighbours are 0 (error 2) and 2 (error 3) -> insert between 1 and 2
    w, e, ages, st = _state(nodes, [(0, 1, 0), (1, 2, 0), (0, 3, 0)], errors=[2.0, 8.0, 3.0, 1.0])
    kernel(np.array([[10.0, 10.0]]), np.array([0]), w, e, ages, st, 6, 1, 0.0, 0.0, 0.0, 0.0, 50, 0.5, 0.9, True)
    # signal hit node 3 exactly (zero error added), then insertion (lam = 1), then decay d = 0.9
    assert st[0] == 5 and st[1] == 1
    np.testing.assert_allclose(w[4], [2.0, 2.0])
    assert ages[1, 2] == -1 and ages[1, 4] == 0 and ages[2, 4] == 0
    np.testing.assert_allclose(e[:5], np.array([2.0, 4.0, 1.5, 1.0, 4.0]) * 0.9)


def test_no_insertion_at_max_nodes_and_growth_every_lambda():
    X = ring(n=500, seed=2)
    g = GrowingNeuralGas(max_nodes=5, lam=50, passes=0, max_epochs=1, random_state=0).fit(X)
    assert g.n_nodes_ == 5  # 500 signals / lam 50 = 10 insertions available, capped at 5
    g = GrowingNeuralGas(max_nodes=50, lam=100, passes=0, max_epochs=1, random_state=0, a_max=10_000).fit(X)
    assert g.n_nodes_ == 2 + 500 // 100  # no removal possible with a huge a_max


def test_tolerance_stops_early():
    X, _, _ = blobs(n_per=200, seed=1)
    full = GrowingNeuralGas(max_nodes=30, random_state=0).fit(X)
    early = GrowingNeuralGas(max_nodes=30, random_state=0, tol=5.0).fit(X)
    assert early.converged_ and early.n_iter_ < full.n_iter_
    assert early.n_nodes_ < full.n_nodes_


def heavy_tailed(n=20_000, seed=0):
    """Like the demonstration features: a dense core, duplicated clipped values and rare far outliers."""
    rng = np.random.default_rng(seed)
    X = rng.normal(0.0, 1.0, (n, 4))
    X[:, 3] = np.minimum(X[:, 3], 0.5)  # clipped distance-like column
    far = rng.random(n) < 0.003
    X[far] += rng.standard_t(1.5, (far.sum(), 4)) * 15.0
    return X


def test_refinement_never_increases_the_quantisation_error_and_rebuilds_hebbian_edges():
    from pipeline.symbols._gng_kernels import two_nearest

    X = heavy_tailed()
    pure = GrowingNeuralGas(max_nodes=25, refine=0, random_state=0).fit(X)
    lloyd = GrowingNeuralGas(max_nodes=25, utility_moves=0, random_state=0).fit(X)
    full = GrowingNeuralGas(max_nodes=25, random_state=0).fit(X)
    assert pure.n_refine_ == 0 and lloyd.n_refine_ > 0
    assert full.quantisation_error_ <= lloyd.quantisation_error_ <= pure.quantisation_error_
    assert full.quantisation_error_ < 0.9 * pure.quantisation_error_  # the tails get nodes
    assert np.all(full.node_count_ > 0)
    # edges = the (nearest, second nearest) pairs of the training samples, age 0
    s1, s2, _, _ = two_nearest(np.ascontiguousarray(X), full.cluster_centers_)
    expect = np.unique(np.c_[np.minimum(s1, s2), np.maximum(s1, s2)], axis=0)
    np.testing.assert_array_equal(full.edges_, expect)
    assert np.all(full.edge_ages_ == 0)
    # labels and error come from the refinement's last two-nearest search: exactly a fresh nearest-node search
    from pipeline.symbols._gng_kernels import nearest_node

    for g in (full, lloyd):
        lab, d2 = nearest_node(np.ascontiguousarray(X), g.cluster_centers_)
        np.testing.assert_array_equal(g.labels_, lab)
        assert g.quantisation_error_ == float(d2.mean())


def test_refined_fit_is_close_to_kmeans_on_heavy_tails():
    from sklearn.cluster import KMeans

    X = heavy_tailed(seed=1)
    g = GrowingNeuralGas(max_nodes=30, random_state=0).fit(X)
    km = KMeans(30, random_state=0).fit(X)
    assert g.quantisation_error_ <= 1.05 * km.inertia_ / len(X)


def test_annealed_fit_is_close_to_kmeans():
    from sklearn.cluster import KMeans

    X, _, _ = blobs(n_per=700, seed=8, dim=4, sep=4.0)
    g = GrowingNeuralGas(max_nodes=20, random_state=0).fit(X)
    km = KMeans(20, random_state=0, n_init=1).fit(X)
    assert g.quantisation_error_ <= 1.05 * km.inertia_ / len(X)
    assert quantisation_error(X, g.cluster_centers_) == pytest.approx(g.quantisation_error_)


# ------------------------------------------------------------------------------------------ estimator API
def test_predict_transform_score_and_node_statistics_are_consistent():
    X, _, _ = blobs(n_per=150, seed=3, dim=3)
    g = GrowingNeuralGas(max_nodes=10, random_state=0).fit(X)
    D = g.transform(X)
    assert D.shape == (len(X), g.n_nodes_)
    np.testing.assert_array_equal(D.argmin(axis=1), g.predict(X))
    np.testing.assert_array_equal(g.labels_, g.predict(X))
    assert g.score(X) == pytest.approx(-np.mean(D.min(axis=1) ** 2))
    assert g.score(X) == pytest.approx(-g.quantisation_error_)
    assert g.node_count_.sum() == len(X)
    for j in range(g.n_nodes_):
        pts = X[g.labels_ == j]
        assert g.node_count_[j] == len(pts)
        if len(pts) >= 2:
            np.testing.assert_allclose(g.node_mean_[j], pts.mean(axis=0))
            np.testing.assert_allclose(g.node_cov_[j], np.cov(pts.T, bias=True), atol=1e-12)
    assert g.edges_.shape[1] == 2 and np.all(g.edges_[:, 0] < g.edges_[:, 1])
    assert g.node_error_.shape == (g.n_nodes_,)
    assert list(g.get_feature_names_out()) == [f"growingneuralgas{i}" for i in range(g.n_nodes_)]


def test_standardize_stores_training_statistics():
    rng = np.random.default_rng(0)
    X = rng.normal([100.0, -5.0, 0.0], [20.0, 0.1, 1.0], (600, 3))
    X[:, 2] = 7.0  # constant column: scale 1, not a division by zero
    g = GrowingNeuralGas(max_nodes=8, standardize=True, random_state=0).fit(X)
    np.testing.assert_allclose(g.feature_mean_, X.mean(axis=0))
    np.testing.assert_allclose(g.feature_scale_, [X[:, 0].std(), X[:, 1].std(), 1.0])
    Z = g.to_model_space(X)
    np.testing.assert_allclose(Z[:, :2].std(axis=0), 1.0)
    raw = GrowingNeuralGas(max_nodes=8, random_state=0).fit(Z)
    np.testing.assert_allclose(raw.cluster_centers_, g.cluster_centers_, atol=1e-12)
    np.testing.assert_array_equal(g.predict(X[:50]), raw.predict(Z[:50]))


def test_partial_fit_grows_and_continues():
    X = ring(n=400, seed=3)
    g = GrowingNeuralGas(max_nodes=12, lam=100, random_state=0)
    g.partial_fit(X[:200])
    assert g.n_nodes_ == 4 and g.n_signals_ == 200
    g.partial_fit(X[200:])
    assert g.n_nodes_ == 6 and g.n_signals_ == 400 and g.n_iter_ == 2
    with pytest.raises(ValueError, match="features"):
        g.partial_fit(np.zeros((5, 3)))
    g.set_params(max_nodes=30)
    with pytest.raises(ValueError, match="started with"):
        g.partial_fit(X)


def test_invalid_inputs_and_params():
    with pytest.raises(ValueError, match="1 sample"):
        GrowingNeuralGas().fit(np.zeros((1, 2)))
    with pytest.raises(ValueError, match="NaN|infinity"):
        GrowingNeuralGas().fit(np.array([[0.0, np.nan], [1.0, 2.0]]))
    with pytest.raises(ValueError, match="'max_nodes' parameter of GrowingNeuralGas .* Got 1"):
        GrowingNeuralGas(max_nodes=1).fit(np.zeros((5, 2)))
    with pytest.raises(ValueError, match="anneal"):
        GrowingNeuralGas(anneal=0.0).fit(np.zeros((5, 2)))


@pytest.mark.parametrize("params", [{}, {"max_nodes": 10, "random_state": 0, "standardize": True}])
def test_sklearn_check_estimator(params):
    from sklearn.utils.estimator_checks import check_estimator

    results = check_estimator(GrowingNeuralGas(**params),
                              expected_failed_checks=EXPECTED_FAILED_CHECKS, on_fail=None, on_skip=None)
    failed = [(r["check_name"], repr(r["exception"])) for r in results if r["status"] == "failed"]
    assert not failed
    xfailed = {r["check_name"] for r in results if r["status"] == "xfail"}
    assert xfailed <= set(EXPECTED_FAILED_CHECKS)
    if not params:  # with the defaults the listed checks really fail (the list is not a blanket skip)
        assert xfailed == set(EXPECTED_FAILED_CHECKS)
    assert sum(r["status"] == "passed" for r in results) >= 40


# ------------------------------------------------------------------------------------------------ storage
def test_npz_round_trip_is_equal_and_continues_identically(tmp_path):
    X, _, _ = blobs(n_per=150, seed=9, dim=3)
    g = GrowingNeuralGas(max_nodes=12, standardize=True, random_state=5).fit(X)
    path = save_gng(g, tmp_path / "m.npz", feature_names=["a", "b", "c"])
    with np.load(path, allow_pickle=False) as z:  # readable without pickle
        assert "cluster_centers_" in z.files
    h = load_gng(path)
    assert h.get_params() == g.get_params()
    assert h.feature_names_ == ("a", "b", "c")
    for name in ("cluster_centers_", "edges_", "edge_ages_", "node_error_", "node_count_", "node_mean_",
                 "node_cov_", "labels_", "feature_mean_", "feature_scale_"):
        np.testing.assert_array_equal(getattr(h, name), getattr(g, name), err_msg=name)
    for name in ("n_nodes_", "n_signals_", "n_iter_", "quantisation_error_", "converged_", "n_features_in_"):
        assert getattr(h, name) == getattr(g, name), name
    np.testing.assert_array_equal(h.predict(X), g.predict(X))
    np.testing.assert_array_equal(h.transform(X), g.transform(X))
    g.partial_fit(X)
    h.partial_fit(X)
    np.testing.assert_array_equal(h.cluster_centers_, g.cluster_centers_)
    # saving twice gives the same bytes
    a = save_gng(g, tmp_path / "a.npz").read_bytes()
    b = save_gng(g, tmp_path / "b.npz").read_bytes()
    assert a == b


def test_npz_unfitted_and_bad_files(tmp_path):
    from sklearn.exceptions import NotFittedError

    path = save_gng(GrowingNeuralGas(max_nodes=7), tmp_path / "u.npz")
    u = load_gng(path)
    assert u.max_nodes == 7 and u.random_state is None
    with pytest.raises(NotFittedError):
        u.predict(np.zeros((3, 2)))
    with pytest.raises(SchemaError, match="dvc repro gng"):
        load_gng(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", format=np.array("something-else"))
    with pytest.raises(SchemaError, match="something-else"):
        load_gng(tmp_path / "other.npz")


def test_config_validation_and_estimator_factory():
    cfg = GNGConfig()
    sim, real = cfg.estimator("sim"), cfg.estimator("real")
    assert sim.max_nodes == cfg.max_nodes and real.max_nodes == cfg.max_nodes_real
    assert sim.standardize and sim.random_state == cfg.random_state
    with pytest.raises(ConfigError, match="eps_b"):
        GNGConfig(eps_b=0.0)
    with pytest.raises(ConfigError, match="source"):
        cfg.estimator("other")


def test_bounded_lloyd_assignment_is_the_full_search():
    """Hamerly bounds carried across Lloyd iterations skip rows, never change a label or a distance (ties and
    duplicate rows included)."""
    from pipeline.symbols._gng_kernels import assign_and_sum, nearest_node

    rng = np.random.default_rng(5)
    X = np.round(rng.normal(size=(3000, 3)), 1)        # coarse grid: many exact ties and duplicate rows
    C = X[rng.choice(len(X), 25, replace=False)].copy()
    labels, upper, lower = np.zeros(len(X), np.int64), np.empty(len(X)), np.empty(len(X))
    prev = C.copy()
    for it in range(12):
        before = labels.copy()
        d2, sums, counts, changed = assign_and_sum(X, C, prev, labels, upper, lower, it == 0)
        ref_idx, ref_d2 = nearest_node(X, C)
        np.testing.assert_array_equal(labels, ref_idx)
        assert changed == np.count_nonzero(ref_idx != before)
        np.testing.assert_array_equal(d2, ref_d2)
        np.testing.assert_array_equal(counts, np.bincount(ref_idx, minlength=len(C)))
        np.testing.assert_allclose(sums, np.stack([X[ref_idx == j].sum(0) for j in range(len(C))]), atol=1e-9)
        prev = C.copy()
        moved = rng.random(len(C)) < 0.5
        C[moved] += rng.normal(0, 0.05 if it % 3 else 0.5, (moved.sum(), 3))  # small and large moves
        if it == 6:
            C[3] = C[4]                                  # two nodes on top of each other


def test_two_nearest_is_the_brute_force_ranking_with_ties_to_the_lower_index():
    """The vectorised (select-based) second-best scan equals ranking the exact distance matrix, ties to the
    lower index, on a grid with many exact ties, duplicate nodes and a row count that is not a block multiple."""
    from pipeline.symbols._gng_kernels import squared_distances, two_nearest

    rng = np.random.default_rng(11)
    X = np.round(rng.normal(size=(1000, 3)), 1)
    C = X[rng.choice(len(X), 20, replace=False)].copy()
    C[7] = C[2]                                          # duplicate node: an exact tie for every row
    D = squared_distances(X, C)
    order = np.argsort(D, axis=1, kind="stable")         # ties keep the lower index first
    s1, s2, d1, d2 = two_nearest(X, C)
    np.testing.assert_array_equal(s1, order[:, 0])
    np.testing.assert_array_equal(s2, order[:, 1])
    np.testing.assert_array_equal(d1, D[np.arange(len(X)), order[:, 0]])
    np.testing.assert_array_equal(d2, D[np.arange(len(X)), order[:, 1]])


@pytest.mark.parametrize("k", [1, 5, 64, 400, 2000])
def test_largest_first_is_the_stable_descending_order_of_the_positive_values(k):
    from pipeline.symbols.gng import _largest_first

    rng = np.random.default_rng(k)
    v = np.round(rng.exponential(size=1000), 1)          # many ties
    v[rng.random(1000) < 0.2] = 0.0                      # zeros are never picked
    ref = np.argsort(-v, kind="stable")
    ref = ref[v[ref] > 0][:k]
    np.testing.assert_array_equal(_largest_first(v, k), ref)


def test_models_do_not_depend_on_the_number_of_numba_threads():
    """issue 11 §2: the prange kernels (assignments, per-row distances) give the same model on 1 and 2 threads."""
    import numba

    rng = np.random.default_rng(4)
    X = np.concatenate([rng.normal(c, 0.3, (4000, 3)) for c in (-2.0, 0.0, 2.5)])
    n0 = numba.get_num_threads()
    fits = []
    try:
        for k in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
            numba.set_num_threads(k)
            g = GrowingNeuralGas(max_nodes=20, random_state=3).fit(X)
            fits.append((g.cluster_centers_.tobytes(), g.edges_.tobytes(), g.labels_.tobytes(), g.node_cov_.tobytes()))
    finally:
        numba.set_num_threads(n0)
    assert len(set(fits)) == 1


def test_benchmark_real_log_input_is_the_windows_of_the_shared_real_logs(shared_data):
    """benchmarks/bench_gng.py's 3-D real input: v, v_z, psi_dot windows of ../shared/data/real's logs (read with
    read_log, windowed by flight_features), resampled to the requested rows; None for a folder without logs."""
    from benchmarks.bench_gng import real_log_features

    X, how = real_log_features(shared_data / "real", 5000, np.random.default_rng(0))
    assert X.shape == (5000, 3) and np.isfinite(X).all()
    assert "dji_air2s_airdata.csv" in how and ".mcap" in how and "RESAMPLED WITH REPLACEMENT" in how
    assert 300 < len(np.unique(X, axis=0)) < 5000          # hundreds of distinct real windows, duplicated
    assert real_log_features(shared_data / "no such folder", 10, np.random.default_rng(0)) is None
