"""GrowingNeuralGas vs scikit-learn KMeans, 60 nodes / clusters, on inputs of 100,000 standardised rows:

* 100k x 6 demonstration motion features (data/features/sim.parquet);
* 100k x 3 real-flight velocity windows (v, v_z, psi_dot) of the real logs in ../shared/data/real (the DJI
  Air 2S AirData export and the ROS 2 MCAP, read with ``read_log`` and windowed by ``flight_features`` with the
  params.yaml ``ingest.canon`` and ``features`` settings); skipped, and said so, when that folder is absent;
* 100k x 3 velocity windows of data/features/real.parquet, the default run's flights: pilot_sim's
  **synthetic** indoor flights.

The flights have far fewer windows than 100k: their windows are resampled with replacement (said so in the
output; duplicated rows make both methods' errors optimistic and let KMeans converge in a few iterations).

    python benchmarks/bench_gng.py               # every input, from the pipeline's feature tables
    python benchmarks/bench_gng.py --synthetic   # Gaussian-mixture stand-in for the 6-D case (labelled as such)

Reports the quantisation error (mean squared distance of the samples to their nearest node / centre, the
same function for both) and the fit time of both, as ratios GNG / KMeans measured in this run; GNG runs
with the params.yaml defaults (online GNG + batch refinement).
Targets: quantisation error ratio <= 1.05 and GNG fit time <= KMeans' (issue 10), on each input. The numba
kernel is compiled (or loaded from the cache) by a warm-up fit before timing; fit times are the best of
--repeat runs, GNG and KMeans alternating. Exit status 1 if a target is missed, 2 if the features are missing.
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
REAL_LOGS = ROOT.parent / "shared" / "data" / "real"


def resampled(X: np.ndarray, rows: int, rng: np.random.Generator, what: str) -> tuple[np.ndarray, str]:
    if len(X) >= rows:
        idx = rng.choice(len(X), size=rows, replace=False)
        return X[idx], f"{rows} rows drawn without replacement from {len(X)} windows of {what}"
    idx = rng.choice(len(X), size=rows, replace=True)
    return X[idx], (f"ONLY {len(X)} windows ({len(np.unique(X, axis=0))} distinct) in {what}: RESAMPLED WITH "
                    f"REPLACEMENT to {rows} rows (duplicated rows; quantisation errors are optimistic for both)")


def real_log_features(folder: Path, rows: int, rng: np.random.Generator) -> tuple[np.ndarray, str] | None:
    """v, v_z, psi_dot windows of every real log in ``folder`` (``read_log`` + ``flight_features``)."""
    import polars as pl

    from pipeline.flightlogs import read_log
    from pipeline.params import load_params
    from pipeline.symbols.features import flight_features

    logs = sorted(p for p in folder.glob("*") if p.suffix.lower() in (".csv", ".mcap")) if folder.is_dir() else []
    if not logs:
        return None
    params = load_params(ROOT / "params.yaml", sections=("ingest", "features"))
    samples = pl.concat([read_log(p, config=params.ingest.canon).samples for p in logs])
    X = flight_features(samples, params.features).select(REAL_COLUMNS).drop_nulls().to_numpy().astype(np.float64)
    return resampled(X, rows, rng, f"the {len(logs)} real logs of {folder} ({', '.join(p.name for p in logs)})")


def demonstration_features(path: Path, rows: int, rng: np.random.Generator,
                           columns=SIM_COLUMNS) -> tuple[np.ndarray, str]:
    from pipeline.io import read_table

    X = read_table(path, "segments").select(columns).drop_nulls().to_numpy().astype(np.float64)
    return resampled(X, rows, rng, str(path))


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
    ap.add_argument("--real-logs", default=str(REAL_LOGS), help="folder of real flight logs (3-D input)")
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
        for path in (Path(args.features), Path(args.real_features)):
            if not path.exists():
                print(f"bench_gng: {path} does not exist. Build the features first with `dvc repro`, or run "
                      "with --synthetic for a Gaussian-mixture stand-in.", file=sys.stderr)
                return 2
        # one draw per input, each from its own generator of --seed (an input's rows do not depend on the others)
        cases.append(("6-D demonstrations", *demonstration_features(Path(args.features), args.rows, rng, SIM_COLUMNS)))
        real = real_log_features(Path(args.real_logs), args.rows, np.random.default_rng([args.seed, 1]))
        if real is None:
            print(f"-- 3-D real flight logs: SKIPPED, no .csv/.mcap logs in {args.real_logs}")
        else:
            cases.append(("3-D real flight logs", *real))
        cases.append(("3-D pilot_sim flights (synthetic)", *demonstration_features(
            Path(args.real_features), args.rows, np.random.default_rng([args.seed, 2]), REAL_COLUMNS)))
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

        def gng(X=X, **over):
            kw = dict(max_nodes=args.nodes, lam=cfg.lam, eps_b=cfg.eps_b, eps_n=cfg.eps_n, a_max=cfg.a_max,
                      alpha=cfg.alpha, d=cfg.d, passes=cfg.passes, max_epochs=cfg.max_epochs, tol=cfg.tol,
                      anneal=cfg.anneal, refine=cfg.refine, utility_moves=cfg.utility_moves, random_state=args.seed)
            return GrowingNeuralGas(**{**kw, **over}).fit(X)

        def kmeans(X=X):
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
        print(f"   result     : quantisation error {'PASS' if ok_qe else 'FAIL'}, "
              f"fit time {'PASS' if ok_t else 'FAIL'}")
        ok = ok and ok_qe and ok_t
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
