"""Motion features of demonstration legs and of real flights -> the ``segments`` table (DESIGN §4, §5.2).

Simulated legs (:func:`sim_features`): every leg of every expert UAV trajectory is cut into windows of
``window_s`` seconds counted from the leg's first sample (window ``k`` holds the samples with
``k·w <= t - t_leg0 < (k+1)·w``), and each window gets φ = [v, ψ̇, κ, ρ, d_obs_min, d_uav_min]:

- ``v``: mean speed ``|(vx, vy, vz)|`` of the window's samples [m/s];
- ``psi_dot``: signed course rate [rad/s], ``Σ Δψ_i / Σ Δt_i`` over the window's samples, where
  ``Δψ_i`` is the wrapped change of the course ``ψ = atan2(vy, vx)`` since the UAV's previous sample
  (so the turn at a waypoint is counted in the first window of the next leg); ``Δψ_i = 0`` when either
  sample is slower than ``v_eps`` (the course of a hovering UAV is undefined);
- ``kappa``: path curvature ``|ψ̇| / max(v, v_eps)`` [1/m];
- ``rho``: repulsive ratio of the segment, the paper's Eq. (repulsive_ratio)
  ``∫ U_rep dt / ∫ (U_att + U_rep) dt`` over the window, from the potentials the expert records at every
  sample; the expert samples each UAV on a uniform grid, so the rectangle rule makes it
  ``Σ U_rep / Σ (U_att + U_rep)`` over the window's samples (0 where both integrals are 0). It is *not*
  the mean of the per-sample ratios, which weights a sample far from everything (both potentials
  small) as much as one in a strong field;
- ``d_obs_min``: minimum over the window of the distance to the nearest obstacle *boundary*
  (``|p - c(t)| - r``, dynamic obstacles at ``c(t) = c + v_obs·t`` with ``t`` the trajectory's mission
  time), clipped above at ``d_clip_obs`` (the influence distance d0);
- ``d_uav_min``: minimum over the window of the distance to the nearest other UAV of the same mission
  and planner at the sample's time (the other UAV's position linearly interpolated between its own
  samples — launches are staggered, so the UAVs' sample grids differ; a UAV counts between its first
  and last sample), clipped above at ``d_clip_uav``; windows with no other UAV airborne get ``d_clip_uav``.

Real flights (:func:`flight_features`): windows of ``real_window_s`` seconds from the first valid
sample of every flight, features ``v`` = mean horizontal speed, ``v_z`` = mean vertical speed and
``psi_dot`` = course rate as above (consecutive *valid* samples only, speed threshold ``real_v_eps``);
``leg`` is 0 and the other
features are null.

Everything is vectorised over whole tables (numpy on sorted columns, polars group-bys); the only loops
are over fixed-size chunks of rows.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import polars as pl

from pipeline.config import check, param
from pipeline.geometry import clearance
from pipeline.reduce import group_reduce, same_group
from pipeline.schemas import polars_schema

__all__ = ["FeatureConfig", "sim_features", "flight_features", "empty_segments", "SIM_FEATURES",
           "REAL_FEATURES"]

SIM_FEATURES = ("v", "psi_dot", "kappa", "rho", "d_obs_min", "d_uav_min")
REAL_FEATURES = ("v", "v_z", "psi_dot")

_SEG_SCHEMA = polars_schema("segments")   # pipeline/schemas.py


@dataclass(frozen=True)
class FeatureConfig:
    """Windowing and feature definitions of the ``features`` stage."""

    window_s: float = param(2.0, gt=0, doc="window length w of simulated legs [s]")
    real_window_s: float = param(2.0, gt=0, doc="window length of real flights [s]")
    d_clip_obs: float | None = param(None, gt=0, doc="obstacle distance clip [m]; null = the RF influence "
                                     "distance, scenarios.d_min_obs + expert.planner.d0_obs")
    d_clip_uav: float | None = param(None, gt=0, doc="UAV distance clip [m]; null = the RF influence distance, "
                                     "scenarios.d_min + expert.planner.d0_uav")
    v_eps: float = param(0.5, gt=0, doc="below this speed the course is undefined (no heading change) [m/s]")
    real_v_eps: float = param(0.1, gt=0, doc="the same for real flights (indoor pilots fly at ~0.5 m/s) [m/s]")
    planner: str = param("expert", doc="planner whose trajectories are featurised")
    split: str = param("train", doc="mission split featurised by the stage (GNG and world model learn from it)")
    chunk_rows: int = param(1_000_000, ge=1000, doc="rows processed at once for distances (memory bound)")

    def __post_init__(self):
        check(self)

    def resolved(self, scenarios=None, expert=None) -> FeatureConfig:
        """The clips that are null derived from a :class:`ScenarioConfig` and an :class:`ExpertConfig` (the
        default ones when not given), so they follow the expert's influence distances."""
        if self.d_clip_obs is not None and self.d_clip_uav is not None:
            return self
        from pipeline.expert.config import ExpertConfig
        from pipeline.scenarios import ScenarioConfig

        sc, ex = scenarios or ScenarioConfig(), expert or ExpertConfig()
        return dataclasses.replace(
            self, d_clip_obs=self.d_clip_obs if self.d_clip_obs is not None else sc.d_min_obs + ex.d0_obs,
            d_clip_uav=self.d_clip_uav if self.d_clip_uav is not None else sc.d_min + ex.d0_uav)


def empty_segments() -> pl.DataFrame:
    """An empty table with the ``segments`` columns."""
    return pl.DataFrame(schema=_SEG_SCHEMA)


# --------------------------------------------------------------------------------------------- helpers
def _wrap(a: np.ndarray) -> np.ndarray:
    return np.mod(a + np.pi, 2 * np.pi) - np.pi


def _course_increments(t, vx, vy, prev_ok: np.ndarray, v_eps: float):
    """Per-sample Δt and wrapped Δψ since the previous sample (NaN where ``prev_ok`` is False)."""
    psi = np.arctan2(vy, vx)
    vh = np.hypot(vx, vy)
    dt = np.full(len(t), np.nan)
    dpsi = np.full(len(t), np.nan)
    dt[1:] = t[1:] - t[:-1]
    dpsi[1:] = _wrap(psi[1:] - psi[:-1])
    slow = np.zeros(len(t), dtype=bool)
    slow[1:] = (vh[1:] < v_eps) | (vh[:-1] < v_eps)
    dpsi[slow] = 0.0
    dt[~prev_ok] = np.nan
    dpsi[~prev_ok] = np.nan
    return dt, dpsi


def _obstacle_distance(mission: np.ndarray, t: np.ndarray, x: np.ndarray, y: np.ndarray,
                       obstacles: pl.DataFrame, chunk: int) -> np.ndarray:
    """Distance of every sample to the nearest obstacle boundary of its mission (+inf if none)."""
    out = np.full(len(t), np.inf)
    if obstacles.height == 0 or len(t) == 0:
        return out
    obs = obstacles.sort("mission_id", "obstacle_id")
    mids, starts, counts = np.unique(obs["mission_id"].to_numpy(), return_index=True, return_counts=True)
    width = int(counts.max())
    slot = np.arange(obs.height) - np.repeat(starts, counts)
    row = np.repeat(np.arange(len(mids)), counts)
    pad = np.full((len(mids) + 1, width, 5), np.nan)        # last row: missions without obstacles
    for j, c in enumerate(("cx", "cy", "r", "vx", "vy")):
        pad[row, slot, j] = obs[c].to_numpy()
    idx = np.searchsorted(mids, mission)
    idx = np.where((idx < len(mids)) & (mids[np.minimum(idx, len(mids) - 1)] == mission), idx, len(mids))
    step = max(1, chunk // width)
    for a in range(0, len(t), step):
        b = min(a + step, len(t))
        o = pad[idx[a:b]]                                     # (n, width, 5)
        tt = t[a:b, None]
        cx, cy = o[..., 0] + o[..., 3] * tt, o[..., 1] + o[..., 4] * tt
        d = clearance(x[a:b, None], y[a:b, None], cx, cy, o[..., 2])
        d = np.where(np.isnan(d), np.inf, d)
        out[a:b] = d.min(axis=1)
    return out


def _uav_distance(m: np.ndarray, u: np.ndarray, t: np.ndarray, xyz: np.ndarray, chunk: int) -> np.ndarray:
    """Distance of every sample to the nearest other UAV of the same mission at the sample's time.

    Rows must be sorted by (m, u, t). The other UAVs' positions are linearly interpolated at ``t``
    (UAVs launch staggered, so their sample grids differ); a UAV counts only while its trajectory is
    defined (first to last sample). +inf when no other UAV is airborne."""
    n = len(t)
    out = np.full(n, np.inf)
    if n == 0:
        return out
    new = ~same_group(m, u)
    gstart = np.flatnonzero(new)
    gend = np.r_[gstart[1:], n]                       # exclusive
    gid = np.cumsum(new) - 1
    gm = m[gstart]
    # pairs (a, b) of different UAVs of one mission, sorted by a
    mstart = np.flatnonzero(np.r_[True, gm[1:] != gm[:-1]])
    msize = np.diff(np.r_[mstart, len(gm)])
    k = msize[np.searchsorted(mstart, np.arange(len(gm)), side="right") - 1]     # UAVs in a's mission
    first = mstart[np.searchsorted(mstart, np.arange(len(gm)), side="right") - 1]
    npairs = k - 1
    if npairs.sum() == 0:
        return out
    pa = np.repeat(np.arange(len(gm)), npairs)
    j = np.arange(len(pa)) - np.repeat(np.cumsum(npairs) - npairs, npairs)
    pb = first[pa] + j
    pb = pb + (pb >= pa)                               # skip b == a
    pstart = np.cumsum(npairs) - npairs
    span = float(t.max() - t.min()) + 1.0
    key = gid * span + (t - t.min())                   # sorted: groups in order, t increasing within
    per_sample = npairs[gid]
    bounds = np.r_[0, np.cumsum(per_sample)]
    step = max(1, chunk)
    i0 = 0
    while i0 < n:
        i1 = int(np.searchsorted(bounds, bounds[i0] + step, side="right")) - 1
        i1 = min(max(i1, i0 + 1), n)
        rows = np.repeat(np.arange(i0, i1), per_sample[i0:i1])
        if len(rows):
            jj = np.arange(len(rows)) - np.repeat(bounds[i0:i1] - bounds[i0], per_sample[i0:i1])
            b = pb[pstart[gid[rows]] + jj]
            tq = t[rows]
            lo_b, hi_b = gstart[b], gend[b] - 1
            alive = (tq >= t[lo_b]) & (tq <= t[hi_b])
            idx = np.searchsorted(key, b * span + (tq - t.min()), side="right") - 1
            lo = np.clip(idx, lo_b, hi_b)
            hi = np.minimum(lo + 1, hi_b)
            dt = t[hi] - t[lo]
            w = np.divide(tq - t[lo], dt, out=np.zeros(len(rows)), where=dt > 0)
            pos = xyz[lo] + w[:, None] * (xyz[hi] - xyz[lo])
            d = np.sqrt(((xyz[rows] - pos) ** 2).sum(axis=1))
            d[~alive] = np.inf
            has = per_sample[i0:i1] > 0
            starts = (bounds[i0:i1] - bounds[i0])[has]
            out[np.arange(i0, i1)[has]] = np.minimum.reduceat(d, starts)
        i0 = i1
    return out


def _finish(df: pl.DataFrame) -> pl.DataFrame:
    for c, dt in _SEG_SCHEMA.items():
        if c not in df.columns:
            df = df.with_columns(pl.lit(None, dtype=dt).alias(c))
    return df.select([pl.col(c).cast(dt) for c, dt in _SEG_SCHEMA.items()])


def _windows(df: pl.DataFrame, keys: list[str], aggs: dict[str, tuple[str, str]]) -> pl.DataFrame:
    """Window aggregation incl. the course rate Σ Δψ / Σ Δt over increments with a previous sample."""
    ok = pl.col("dt").is_not_nan()
    df = df.with_columns(dt_ok=pl.when(ok).then(pl.col("dt")).otherwise(0.0),
                         dpsi_ok=pl.when(ok).then(pl.col("dpsi")).otherwise(0.0))
    agg = group_reduce(df, keys, {"t0": ("t", "min"), "t1": ("t", "max"), **aggs, "_dt": ("dt_ok", "sum"),
                                  "_dpsi": ("dpsi_ok", "sum")})
    return agg.with_columns(psi_dot=pl.when(pl.col("_dt") > 0).then(pl.col("_dpsi") / pl.col("_dt")).otherwise(0.0)
                            ).drop("_dt", "_dpsi")


# --------------------------------------------------------------------------------------------- sim
def sim_features(trajectories: pl.DataFrame, missions: pl.DataFrame, obstacles: pl.DataFrame,
                 config: FeatureConfig = FeatureConfig()) -> pl.DataFrame:
    """Segments (``source = "sim"``) of the ``config.planner`` trajectories of the given missions.

    ``trajectories``, ``missions``, ``obstacles``: tables of DESIGN §4 (only missions listed in
    ``missions`` are featurised — pass the training split to build the world model's inputs).
    Returns the ``segments`` columns (``letter`` null, ``v_z`` null), sorted by mission, UAV, leg, window.
    Null distance clips are derived with :meth:`FeatureConfig.resolved` (default scenario and expert configs).
    """
    config = config.resolved()
    keep = missions.select(pl.col("mission_id").cast(pl.Int64)).unique()
    tr = (trajectories.filter(pl.col("planner") == config.planner)
          .with_columns(pl.col("mission_id").cast(pl.Int64))
          .join(keep, on="mission_id", how="semi")
          .sort("mission_id", "uav_id", "t"))
    if tr.height == 0:
        return _finish(empty_segments())
    m, u = tr["mission_id"].to_numpy(), tr["uav_id"].to_numpy()
    t, x, y, z = (tr[c].to_numpy().astype(np.float64) for c in ("t", "x", "y", "z"))
    vx, vy, vz = (tr[c].to_numpy().astype(np.float64) for c in ("vx", "vy", "vz"))
    dt, dpsi = _course_increments(t, vx, vy, same_group(m, u), config.v_eps)
    ua, ur = tr["u_att"].to_numpy(), tr["u_rep"].to_numpy()
    obstacles = obstacles.with_columns(pl.col("mission_id").cast(pl.Int64)).join(keep, on="mission_id", how="semi")
    d_obs = _obstacle_distance(m, t, x, y, obstacles, config.chunk_rows)
    d_uav = _uav_distance(m, u, t, np.column_stack([x, y, z]), config.chunk_rows)
    samples = tr.select("mission_id", "uav_id", "leg", "t").with_columns(
        speed=pl.Series(np.sqrt(vx ** 2 + vy ** 2 + vz ** 2)), dt=pl.Series(dt), dpsi=pl.Series(dpsi),
        u_rep=pl.Series(ur, dtype=pl.Float64), u_tot=pl.Series(ua + ur, dtype=pl.Float64),
        d_obs=pl.Series(np.minimum(d_obs, config.d_clip_obs)),
        d_uav=pl.Series(np.minimum(d_uav, config.d_clip_uav)),
    )
    leg_key = ["mission_id", "uav_id", "leg"]
    samples = samples.with_columns(
        window=((pl.col("t") - pl.col("t").min().over(leg_key)) / config.window_s + 1e-9).floor().cast(pl.Int32))
    seg = (_windows(samples, [*leg_key, "window"], {"v": ("speed", "mean"), "_u_rep": ("u_rep", "sum"),
                                                     "_u_tot": ("u_tot", "sum"), "d_obs_min": ("d_obs", "min"),
                                                     "d_uav_min": ("d_uav", "min")})
           # Eq. (repulsive_ratio): a ratio of integrals over the segment (uniform grid: of sums)
           .with_columns(rho=pl.when(pl.col("_u_tot") > 0).then(pl.col("_u_rep") / pl.col("_u_tot")).otherwise(0.0))
           .drop("_u_rep", "_u_tot")
           .with_columns(kappa=pl.col("psi_dot").abs() / pl.max_horizontal(pl.col("v"), pl.lit(config.v_eps)))
           .sort(*leg_key, "window")
           .with_columns(source=pl.lit("sim"), mission_or_flight_id=pl.col("mission_id").cast(pl.Utf8)))
    return _finish(seg)


# --------------------------------------------------------------------------------------------- real
def flight_features(samples: pl.DataFrame | None, config: FeatureConfig = FeatureConfig(),
                    flights: pl.DataFrame | None = None) -> pl.DataFrame:
    """Segments (``source = "real"``) of resampled flight samples: v (= v_h), v_z, psi_dot per window.

    ``samples``: the ``samples`` table (may be None or empty -> an empty segments table). ``flights``:
    optional ``flights`` table giving each flight's ``uav_id`` (0 when absent or null).
    """
    if samples is None or samples.height == 0:
        return _finish(empty_segments())
    s = samples.sort("flight_id", "t")
    f = s["flight_id"].to_numpy()
    t = s["t"].to_numpy().astype(np.float64)
    vel = [s[c].to_numpy().astype(np.float64) for c in ("vx", "vy", "vz")]  # nulls become NaN
    ok = s["valid"].to_numpy().astype(bool) & np.all(np.isfinite(np.column_stack(vel)), axis=1) & np.isfinite(t)
    prev_ok = same_group(f)
    prev_ok[1:] &= ok[1:] & ok[:-1]
    vx, vy, vz = (np.where(ok, v, 0.0) for v in vel)
    dt, dpsi = _course_increments(t, vx, vy, prev_ok, config.real_v_eps)
    df = (pl.DataFrame({"flight_id": s["flight_id"], "t": t, "v": np.hypot(vx, vy), "v_z": vz, "dt": dt,
                        "dpsi": dpsi})
          .filter(pl.Series(ok)))
    if df.height == 0:
        return _finish(empty_segments())
    df = df.with_columns(
        window=((pl.col("t") - pl.col("t").min().over("flight_id")) / config.real_window_s + 1e-9)
        .floor().cast(pl.Int32))
    seg = _windows(df, ["flight_id", "window"], {"v": ("v", "mean"), "v_z": ("v_z", "mean")})
    uav = pl.lit(0, dtype=pl.Int32).alias("uav_id")
    if flights is not None and flights.height:
        ids = (flights.select("flight_id", pl.col("uav_id").cast(pl.Int32).alias("_uav"))
               .unique("flight_id", keep="first", maintain_order=True))
        seg = seg.join(ids, on="flight_id", how="left", maintain_order="left")
        uav = pl.col("_uav").fill_null(0).alias("uav_id")
    seg = seg.with_columns(uav, source=pl.lit("real"), mission_or_flight_id=pl.col("flight_id"),
                           leg=pl.lit(0, dtype=pl.Int32))
    return _finish(seg)
