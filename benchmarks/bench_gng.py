"""GrowingNeuralGas vs scikit-learn KMeans, 60 nodes / clusters, on two inputs of 100,000 standardised rows:
100k x 6 demonstration motion features (data/features/sim.parquet) and 100k x 3 real-flight velocity windows
(v, v_z, psi_dot of data/features/real.parquet, resampled with replacement when the flights have fewer windows --
said so in the output).

    python benchmarks/bench_gng.py               # both inputs, from the pipeline's feature tables
    python benchmarks/bench_gng.py --synthetic   # Gaussian-mixture stand-in for the 6-D case (labelled as such)

Reports the quantisation error (mean squared distance of the samples to their nearest node / centre, the
same function for both) and the fit time of both, as ratios GNG / KMeans measured in this run; GNG runs
with the params.yaml defaults (online GNG + batch refinement), and the online GNG alone (refine=0) is
printed for context.
Targets: quantisation error ratio <= 1.05 and GNG fit time <= KMeans' (issue 10), on each input. The numba kernel is compiled (or loaded from the
cache) by a warm-up fit before timing; fit times are the best of --repeat runs. Exit status 1 if a target
is missed, 2 if the features are missing.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.symbols import GrowingNeuralGas  # noqa: E402
from pipeline.symbols.gng import GNGConfig, quantisation_error  # noqa: E402

SIM_COLUMNS = ["v", "psi_dot", "kappa", "rho", "d_obs_min", "d_uav_min"]
REAL_COLUMNS = ["v", "v_z", "psi_dot"]


def demonstration_features(path: Path, rows: int, rng: np.random.Generator,
                           columns=SIM_COLUMNS) -> tuple[np.ndarray, str]:
    from pipeline.io import read_table

    X = read_table(path, "segments").select(columns).drop_nulls().to_numpy().astype(np.float64)
    if len(X) >= rows:
        idx = rng.choice(len(X), size=rows, replace=False)
        how = f"{rows} rows drawn without replacement from {len(X)} windows of {path}"
    else:
        idx = rng.choice(len(X), size=rows, replace=True)
        how = (f"ONLY {len(X)} windows in {path}: RESAMPLED WITH REPLACEMENT to {rows} rows "
               "(duplicated rows; quantisation errors are optimistic for both methods)")
    return X[idx], how


def synthetic_features(rows: int, rng: np.random.Generator) -> tuple[np.ndarray, str]:
    k = 12
    centres = rng.normal(0.0, 3.0, (k, 6))
    scales = rng.uniform(0.3, 1.5, (k, 6))
    lab = rng.integers(0, k, rows)
    X = centres[lab] + rng.normal(0.0, 1.0, (rows, 6)) * scales[lab]
    X[:, 4:] = np.minimum(X[:, 4:], np.quantile(X[:, 4:], 0.7, axis=0))  # clipped distances, like d_obs/d_uav
    return X, f"SYNTHETIC STAND-IN: {rows} rows from a {k}-component anisotropic Gaussian mixture in 6-D " \
              "(last two columns clipped like the distance features) - NOT the demonstrations"


def best_time(fn, repeat: int):
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--synthetic", action="store_true", help="use a Gaussian-mixture stand-in")
    ap.add_argument("--features", default=str(ROOT / "data/features/sim.parquet"))
    ap.add_argument("--real-features", default=str(ROOT / "data/features/real.parquet"))
    ap.add_argument("--rows", type=int, default=100_000)
    ap.add_argument("--nodes", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=3, help="timed fits per method (best is reported)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    from sklearn.cluster import KMeans

    cases = []
    rng = np.random.default_rng(args.seed)
    if args.synthetic:
        cases.append(("6-D", *synthetic_features(args.rows, rng)))
    else:
        for label, path, cols in (("6-D demonstrations", Path(args.features), SIM_COLUMNS),
                                  ("3-D real velocity", Path(args.real_features), REAL_COLUMNS)):
            if not path.exists():
                print(f"bench_gng: {path} does not exist. Build the features first with `dvc repro`, or run "
                      "with --synthetic for a Gaussian-mixture stand-in.", file=sys.stderr)
                return 2
            cases.append((label, *demonstration_features(path, args.rows, rng, cols)))
    cfg = GNGConfig()
    t = time.perf_counter()
    GrowingNeuralGas(max_nodes=4, passes=1, random_state=0).fit(cases[0][1][:500])
    warm = time.perf_counter() - t
    threads = os.environ.get("OMP_NUM_THREADS", f"default ({os.cpu_count()} cores)")
    print("== bench_gng: GrowingNeuralGas vs sklearn KMeans")
    print(f"numba warm-up {warm:.2f} s; KMeans OpenMP threads: {threads}; fit times are the best of {args.repeat}, "
          "GNG and KMeans alternating")
    ok = True
    for label, X, how in cases:
        std = X.std(axis=0)
        std[~(std > 0)] = 1.0
        X = np.ascontiguousarray((X - X.mean(axis=0)) / std)

        def gng(**over):
            kw = dict(max_nodes=args.nodes, lam=cfg.lam, eps_b=cfg.eps_b, eps_n=cfg.eps_n, a_max=cfg.a_max,
                      alpha=cfg.alpha, d=cfg.d, passes=cfg.passes, max_epochs=cfg.max_epochs, tol=cfg.tol,
                      anneal=cfg.anneal, refine=cfg.refine, utility_moves=cfg.utility_moves, random_state=args.seed)
            return GrowingNeuralGas(**{**kw, **over}).fit(X)

        def kmeans():
            return KMeans(n_clusters=args.nodes, random_state=args.seed).fit(X)

        t_gng = t_km = np.inf
        for _ in range(args.repeat):  # alternate, so both see the same machine load
            a, g = best_time(gng, 1)
            b, km = best_time(kmeans, 1)
            t_gng, t_km = min(t_gng, a), min(t_km, b)
        qe_gng = quantisation_error(X, g.cluster_centers_)
        qe_km = quantisation_error(X, km.cluster_centers_)
        print(f"-- {label}: {how}")
        print(f"   {X.shape[0]} x {X.shape[1]}, standardised; GNG {g.n_nodes_} nodes, {g.n_iter_} online passes, "
              f"{g.n_refine_} Lloyd iterations; KMeans k-means++, n_init={km._n_init}, {km.n_iter_} iterations")
        print(f"   quant. err : GNG {qe_gng:.5f}  KMeans {qe_km:.5f}  ratio GNG/KMeans {qe_gng / qe_km:.3f}  "
              f"(target <= 1.050)")
        print(f"   fit time   : GNG {t_gng:.3f} s  KMeans {t_km:.3f} s  ratio GNG/KMeans {t_gng / t_km:.2f}  "
              f"(target <= 1.00)")
        ok_qe, ok_t = qe_gng / qe_km <= 1.05, t_gng <= t_km
        print(f"   result     : quantisation error {'PASS' if ok_qe else 'FAIL'}, fit time {'PASS' if ok_t else 'FAIL'}")
        ok = ok and ok_qe and ok_t
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
