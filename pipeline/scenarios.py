"""Mission scenarios: the multi-UAV mission instance, random generators and a TSPLIB reader."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl

from pipeline.config import check, param
from pipeline.errors import UnreachableTargetError

__all__ = ["MissionInstance", "ScenarioConfig", "generate_missions", "read_tsplib", "read_mission_file",
           "missions_to_tables", "missions_from_tables"]


@dataclass(frozen=True)
class ScenarioConfig:
    """Distribution of random missions (paper scale by default)."""

    n_train: int = param(5000, ge=0, doc="number of training missions (expert demonstrations)")
    n_test: int = param(1000, ge=0, doc="number of test missions")
    seed_train: int = param(1, ge=0, doc="seed of the training split")
    seed_test: int = param(2, ge=0, doc="seed of the test split (independent of training)")
    n_min: int = param(10, ge=1, doc="minimum number of targets")
    n_max: int = param(50, ge=1, doc="maximum number of targets")
    area_w: float = param(1000.0, gt=0, doc="area width [m]")
    area_h: float = param(1000.0, gt=0, doc="area height [m]")
    altitude: float = param(200.0, ge=0, doc="flight altitude [m]")
    depot_x: float = param(500.0, doc="depot east coordinate [m]")
    depot_y: float = param(500.0, doc="depot north coordinate [m]")
    n_uavs: int = param(8, ge=1, doc="fleet size available (the expert chooses how many fly)")
    n_static_min: int = param(2, ge=0, doc="minimum number of static obstacles")
    n_static_max: int = param(5, ge=0, doc="maximum number of static obstacles")
    static_r_min: float = param(20.0, gt=0, doc="minimum static obstacle radius [m]")
    static_r_max: float = param(60.0, gt=0, doc="maximum static obstacle radius [m]")
    n_dynamic_min: int = param(0, ge=0, doc="minimum number of dynamic obstacles")
    n_dynamic_max: int = param(2, ge=0, doc="maximum number of dynamic obstacles")
    dynamic_r: float = param(15.0, gt=0, doc="dynamic obstacle radius [m]")
    dynamic_speed: float = param(3.0, ge=0, doc="dynamic obstacle speed [m/s]")
    d_min: float = param(20.0, gt=0, doc="minimum separation between UAVs [m]")
    d_min_obs: float = param(10.0, ge=0, doc="minimum clearance to obstacle boundaries [m]")
    cruise_speed: float = param(15.0, gt=0, doc="UAV cruise speed [m/s]")
    target_clearance: float = param(5.0, ge=0, doc="targets keep this margin beyond d_min_obs from obstacles [m]")

    def __post_init__(self):
        check(self)
        from pipeline.errors import ConfigError

        if self.n_max < self.n_min:
            raise ConfigError(f"n_max: got {self.n_max}, expected >= n_min ({self.n_min})")
        if self.n_static_max < self.n_static_min:
            raise ConfigError(f"n_static_max: got {self.n_static_max}, expected >= n_static_min")
        if self.n_dynamic_max < self.n_dynamic_min:
            raise ConfigError(f"n_dynamic_max: got {self.n_dynamic_max}, expected >= n_dynamic_min")
        if self.static_r_max < self.static_r_min:
            raise ConfigError(f"static_r_max: got {self.static_r_max}, expected >= static_r_min")


@dataclass(frozen=True, eq=False)
class MissionInstance:
    """One multi-UAV mission: a depot, N targets, obstacles and fleet/safety parameters.

    Coordinates are metres in a local East-North-Up frame. Targets are numbered 1..N in the order
    of ``targets``; id 0 is the depot.
    """

    depot: np.ndarray                      # (3,)
    targets: np.ndarray                    # (N, 3)
    static_obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))   # (S, 3): cx, cy, r
    dynamic_obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))  # (D, 5): cx, cy, r, vx, vy
    n_uavs: int = 1
    area: tuple[float, float] = (1000.0, 1000.0)
    d_min: float = 20.0
    d_min_obs: float = 10.0
    cruise_speed: float = 15.0
    altitude: float = 200.0
    mission_id: int = 0
    seed: int = 0
    name: str = ""

    def __post_init__(self):
        depot = np.asarray(self.depot, dtype=np.float64).reshape(-1)
        if depot.size == 2:
            depot = np.array([depot[0], depot[1], self.altitude])
        targets = np.asarray(self.targets, dtype=np.float64)
        if targets.ndim == 1 and targets.size == 0:
            targets = targets.reshape(0, 3)
        if targets.ndim != 2 or targets.shape[1] not in (2, 3):
            raise ValueError(f"targets: expected an (N, 3) array, got shape {targets.shape}")
        if targets.shape[1] == 2:
            targets = np.column_stack([targets, np.full(len(targets), self.altitude)])
        so = np.asarray(self.static_obstacles, dtype=np.float64).reshape(-1, 3)
        do = np.asarray(self.dynamic_obstacles, dtype=np.float64).reshape(-1, 5)
        for name, arr in (("depot", depot), ("targets", targets), ("static_obstacles", so),
                          ("dynamic_obstacles", do)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name}: contains NaN or infinite values")
        if len(so) and np.any(so[:, 2] <= 0):
            raise ValueError("static_obstacles: radius must be > 0")
        if len(do) and np.any(do[:, 2] <= 0):
            raise ValueError("dynamic_obstacles: radius must be > 0")
        if int(self.n_uavs) < 1:
            raise ValueError(f"n_uavs: got {self.n_uavs}, expected >= 1")
        if not self.cruise_speed > 0:
            raise ValueError(f"cruise_speed: got {self.cruise_speed}, expected > 0")
        for k, v in (("depot", depot), ("targets", targets), ("static_obstacles", so), ("dynamic_obstacles", do)):
            v.setflags(write=False)
            object.__setattr__(self, k, v)
        object.__setattr__(self, "n_uavs", int(self.n_uavs))
        object.__setattr__(self, "area", (float(self.area[0]), float(self.area[1])))

    @property
    def n_targets(self) -> int:
        return int(self.targets.shape[0])

    @property
    def nodes(self) -> np.ndarray:
        """(N+1, 3) array: depot first, then targets 1..N."""
        return np.vstack([self.depot[None, :], self.targets])

    def distance_matrix(self) -> np.ndarray:
        """Unrounded Euclidean distances in the horizontal plane between nodes (depot = 0)."""
        xy = self.nodes[:, :2]
        diff = xy[:, None, :] - xy[None, :, :]
        return np.sqrt((diff ** 2).sum(-1))

    def add_target(self, xyz) -> MissionInstance:
        """This instance with one more target (id N+1) at ``xyz`` ((x, y) at the altitude, or (x, y, z)).
        Only the new point is validated (the rest already was): the new-target path stays fast."""
        p = np.asarray(xyz, dtype=np.float64).reshape(-1)
        if p.size == 2:
            p = np.r_[p, self.altitude]
        if p.size != 3 or not all(math.isfinite(v) for v in p.tolist()):
            raise ValueError(f"new target: expected finite (x, y) or (x, y, z), got {xyz!r}")
        so = self.static_obstacles
        for o in range(len(so)):
            d = math.hypot(p[0] - so[o, 0], p[1] - so[o, 1])
            if d < so[o, 2] + self.d_min_obs:
                raise UnreachableTargetError(
                    f"new target at ({p[0]:.1f}, {p[1]:.1f}) lies within static obstacle {o} inflated by d_min_obs="
                    f"{self.d_min_obs:g} m (distance to its centre {d:.1f} m, radius {so[o, 2]:.1f} m): refused, "
                    "no UAV may fly there")
        out = object.__new__(MissionInstance)
        out.__dict__.update(self.__dict__)
        t = np.concatenate((self.targets, p[None, :]))
        t.setflags(write=False)
        object.__setattr__(out, "targets", t)
        return out

    def replace(self, **kw) -> MissionInstance:
        import dataclasses

        return dataclasses.replace(self, **kw)


def _draw_obstacles(config: ScenarioConfig, rng: np.random.Generator, depot: np.ndarray):
    w, h = config.area_w, config.area_h
    n_s = int(rng.integers(config.n_static_min, config.n_static_max + 1))
    static = []
    tries = 0
    while len(static) < n_s and tries < 1000:
        tries += 1
        r = rng.uniform(config.static_r_min, config.static_r_max)
        c = rng.uniform([r, r], [w - r, h - r])
        # keep the depot free and obstacles apart so that flying around them is possible
        if np.hypot(*(c - depot[:2])) < r + config.d_min_obs + 3 * config.d_min:
            continue
        if any(np.hypot(*(c - o[:2])) < r + o[2] + 2 * config.d_min_obs + config.d_min for o in static):
            continue
        static.append((c[0], c[1], r))
    n_d = int(rng.integers(config.n_dynamic_min, config.n_dynamic_max + 1))
    dynamic = []
    for _ in range(n_d):
        # start away from the depot (the take-off pad), as static obstacles do
        while True:
            c = rng.uniform([0, 0], [w, h])
            if np.hypot(*(c - depot[:2])) >= config.dynamic_r + config.d_min_obs + 3 * config.d_min:
                break
        ang = rng.uniform(0, 2 * np.pi)
        dynamic.append((c[0], c[1], config.dynamic_r, config.dynamic_speed * np.cos(ang),
                        config.dynamic_speed * np.sin(ang)))
    return np.array(static, dtype=np.float64).reshape(-1, 3), np.array(dynamic, dtype=np.float64).reshape(-1, 5)


def _draw_targets(config: ScenarioConfig, rng: np.random.Generator, n: int, static: np.ndarray, depot: np.ndarray):
    out = np.empty((0, 2))
    margin = config.d_min_obs + config.target_clearance
    while len(out) < n:
        cand = rng.uniform([0, 0], [config.area_w, config.area_h], size=(2 * n + 8, 2))
        ok = np.ones(len(cand), dtype=bool)
        if len(static):
            d = np.hypot(cand[:, None, 0] - static[None, :, 0], cand[:, None, 1] - static[None, :, 1])
            ok &= np.all(d > static[None, :, 2] + margin, axis=1)
        ok &= np.hypot(cand[:, 0] - depot[0], cand[:, 1] - depot[1]) > 1.0
        out = np.vstack([out, cand[ok]])
    out = out[:n]
    return np.column_stack([out, np.full(n, config.altitude)])


def generate_missions(config: ScenarioConfig, rng: np.random.Generator, n: int | None = None,
                      id_offset: int = 0) -> list[MissionInstance]:
    """Draw ``n`` random missions (default ``config.n_train``).

    Each mission gets its own child seed drawn from ``rng``, so mission *i* is reproducible alone
    (``MissionInstance.seed``) and the list does not depend on how it is later split across workers.
    """
    n = config.n_train if n is None else n
    seeds = rng.integers(0, 2**31 - 1, size=n)
    depot = np.array([config.depot_x, config.depot_y, config.altitude])
    missions = []
    for i, s in enumerate(seeds):
        r = np.random.default_rng(int(s))
        n_t = int(r.integers(config.n_min, config.n_max + 1))
        static, dynamic = _draw_obstacles(config, r, depot)
        targets = _draw_targets(config, r, n_t, static, depot)
        missions.append(MissionInstance(
            depot=depot, targets=targets, static_obstacles=static, dynamic_obstacles=dynamic,
            n_uavs=config.n_uavs, area=(config.area_w, config.area_h), d_min=config.d_min,
            d_min_obs=config.d_min_obs, cruise_speed=config.cruise_speed, altitude=config.altitude,
            mission_id=id_offset + i, seed=int(s)))
    return missions


def read_tsplib(path: str | Path, n_uavs: int, altitude: float = 0.0, cruise_speed: float = 15.0) -> MissionInstance:
    """Read a TSPLIB ``EUC_2D`` instance; node 1 is the depot, the rest are targets (unrounded distances)."""
    path = Path(path)
    lines = path.read_text().splitlines()
    header: dict[str, str] = {}
    coords: list[tuple[float, float]] = []
    in_coords = False
    for ln, line in enumerate(lines, 1):
        s = line.strip()
        if not s:
            continue
        if s.upper().startswith("EOF"):
            break
        if s.upper().startswith("NODE_COORD_SECTION"):
            in_coords = True
            continue
        if not in_coords:
            if ":" in s:
                k, v = s.split(":", 1)
                header[k.strip().upper()] = v.strip()
            continue
        parts = s.split()
        if len(parts) < 3:
            raise ValueError(f"{path}:{ln}: expected 'id x y', got {s!r}")
        try:
            coords.append((float(parts[1]), float(parts[2])))
        except ValueError:
            raise ValueError(f"{path}:{ln}: non-numeric coordinate in {s!r}") from None
    etype = header.get("EDGE_WEIGHT_TYPE", "")
    if etype != "EUC_2D":
        raise ValueError(f"{path}: EDGE_WEIGHT_TYPE {etype!r} not supported (expected EUC_2D)")
    dim = int(header.get("DIMENSION", len(coords)))
    if len(coords) != dim or dim < 2:
        raise ValueError(f"{path}: DIMENSION {dim} but {len(coords)} coordinates")
    xy = np.array(coords)
    lo, hi = xy.min(0), xy.max(0)
    return MissionInstance(
        depot=np.array([xy[0, 0], xy[0, 1], altitude]), targets=np.column_stack([xy[1:], np.full(dim - 1, altitude)]),
        n_uavs=n_uavs, area=(float(hi[0] - lo[0]) or 1.0, float(hi[1] - lo[1]) or 1.0),
        cruise_speed=cruise_speed, altitude=altitude, name=header.get("NAME", path.stem))


# --------------------------------------------------------------------------------------------- tables
def missions_to_tables(missions: list[MissionInstance], split: str) -> dict[str, pl.DataFrame]:
    """The ``missions``, ``targets`` and ``obstacles`` tables (DESIGN §4) of a list of missions."""
    m_rows = {k: [] for k in ("mission_id", "split", "depot_x", "depot_y", "depot_z", "area_w", "area_h",
                              "n_targets", "n_uavs_available", "d_min", "d_min_obs", "cruise_speed",
                              "altitude", "seed")}
    t_cols = {k: [] for k in ("mission_id", "target_id", "x", "y", "z")}
    o_cols = {k: [] for k in ("mission_id", "obstacle_id", "kind", "cx", "cy", "r", "vx", "vy")}
    for m in missions:
        for k, v in (("mission_id", m.mission_id), ("split", split), ("depot_x", m.depot[0]),
                     ("depot_y", m.depot[1]), ("depot_z", m.depot[2]), ("area_w", m.area[0]),
                     ("area_h", m.area[1]), ("n_targets", m.n_targets), ("n_uavs_available", m.n_uavs),
                     ("d_min", m.d_min), ("d_min_obs", m.d_min_obs), ("cruise_speed", m.cruise_speed),
                     ("altitude", m.altitude), ("seed", m.seed)):
            m_rows[k].append(v)
        n = m.n_targets
        t_cols["mission_id"].append(np.full(n, m.mission_id, dtype=np.int64))
        t_cols["target_id"].append(np.arange(1, n + 1, dtype=np.int32))
        for j, k in enumerate("xyz"):
            t_cols[k].append(m.targets[:, j])
        ns, nd = len(m.static_obstacles), len(m.dynamic_obstacles)
        o_cols["mission_id"].append(np.full(ns + nd, m.mission_id, dtype=np.int64))
        o_cols["obstacle_id"].append(np.arange(ns + nd, dtype=np.int32))
        o_cols["kind"].extend(["static"] * ns + ["dynamic"] * nd)
        for j, k in enumerate(("cx", "cy", "r")):
            o_cols[k].append(np.concatenate([m.static_obstacles[:, j], m.dynamic_obstacles[:, j]]))
        o_cols["vx"].append(np.concatenate([np.zeros(ns), m.dynamic_obstacles[:, 3]]))
        o_cols["vy"].append(np.concatenate([np.zeros(ns), m.dynamic_obstacles[:, 4]]))
    cat = lambda xs, dt: np.concatenate(xs).astype(dt) if xs else np.zeros(0, dt)  # noqa: E731
    missions_df = pl.DataFrame(m_rows, schema={
        "mission_id": pl.Int64, "split": pl.Utf8, "depot_x": pl.Float64, "depot_y": pl.Float64,
        "depot_z": pl.Float64, "area_w": pl.Float64, "area_h": pl.Float64, "n_targets": pl.Int32,
        "n_uavs_available": pl.Int32, "d_min": pl.Float64, "d_min_obs": pl.Float64,
        "cruise_speed": pl.Float64, "altitude": pl.Float64, "seed": pl.Int64})
    targets_df = pl.DataFrame({"mission_id": cat(t_cols["mission_id"], np.int64),
                               "target_id": cat(t_cols["target_id"], np.int32),
                               **{k: cat(t_cols[k], np.float64) for k in "xyz"}})
    obstacles_df = pl.DataFrame({"mission_id": cat(o_cols["mission_id"], np.int64),
                                 "obstacle_id": cat(o_cols["obstacle_id"], np.int32),
                                 "kind": pl.Series(o_cols["kind"], dtype=pl.Utf8),
                                 **{k: cat(o_cols[k], np.float64) for k in ("cx", "cy", "r", "vx", "vy")}})
    return {"missions": missions_df, "targets": targets_df, "obstacles": obstacles_df}


def missions_from_tables(missions: pl.DataFrame, targets: pl.DataFrame, obstacles: pl.DataFrame,
                         split: str | None = None) -> list[MissionInstance]:
    """Inverse of :func:`missions_to_tables` (vectorised grouping, one MissionInstance per row)."""
    if split is not None:
        missions = missions.filter(pl.col("split") == split)
    ids = missions["mission_id"].to_numpy()
    tg = targets.filter(pl.col("mission_id").is_in(ids)).sort(["mission_id", "target_id"])
    ob = obstacles.filter(pl.col("mission_id").is_in(ids)).sort(["mission_id", "obstacle_id"])
    t_ids = tg["mission_id"].to_numpy()
    t_xyz = tg.select("x", "y", "z").to_numpy()
    o_ids = ob["mission_id"].to_numpy()
    o_arr = ob.select("cx", "cy", "r", "vx", "vy").to_numpy()
    o_static = (ob["kind"] == "static").to_numpy()
    out = []
    for row in missions.iter_rows(named=True):
        mid = row["mission_id"]
        a, b = np.searchsorted(t_ids, mid), np.searchsorted(t_ids, mid, side="right")
        c, d = np.searchsorted(o_ids, mid), np.searchsorted(o_ids, mid, side="right")
        oa, os_ = o_arr[c:d], o_static[c:d]
        out.append(MissionInstance(
            depot=np.array([row["depot_x"], row["depot_y"], row["depot_z"]]), targets=t_xyz[a:b],
            static_obstacles=oa[os_][:, :3], dynamic_obstacles=oa[~os_], n_uavs=row["n_uavs_available"],
            area=(row["area_w"], row["area_h"]), d_min=row["d_min"], d_min_obs=row["d_min_obs"],
            cruise_speed=row["cruise_speed"], altitude=row["altitude"], mission_id=mid, seed=row["seed"]))
    return out


def n_bucket(n_targets: int | np.ndarray, edges=(10, 20, 30, 40, 50)):
    """Bucket of N used across the project: nearest of the paper's sizes 10, 20, ..., 50."""
    if isinstance(n_targets, (int, np.integer)):        # the online planner's scalar path: no array round trip
        n = int(n_targets)
        return int(min(edges, key=lambda v: abs(n - v)))  # the first of equally near sizes, as argmin
    e = np.asarray(edges)
    n = np.asarray(n_targets)
    idx = np.abs(n[..., None] - e).argmin(-1)
    return e[idx] if n.ndim else int(e[idx])



# --------------------------------------------------------------------------------------------- mission files
_MISSION_KEYS = {"depot", "targets", "static_obstacles", "dynamic_obstacles", "n_uavs", "area", "d_min", "d_min_obs",
                 "cruise_speed", "altitude", "name"}


def _points(value, key: str, width: tuple[int, ...], path: Path, names: tuple[str, ...]) -> np.ndarray:
    from pipeline.errors import MissionFileError

    if value is None:
        return np.zeros((0, max(width)))
    if not isinstance(value, list):
        raise MissionFileError(f"{path}: {key}: expected a list, got {type(value).__name__}")
    rows = []
    for i, item in enumerate(value):
        if isinstance(item, dict):
            miss = [n for n in names[: min(width)] if n not in item]
            if miss:
                raise MissionFileError(f"{path}: {key}[{i}]: missing {miss[0]!r} (expected keys {', '.join(names)})")
            item = [item[n] for n in names if n in item]
        if not isinstance(item, (list, tuple)) or len(item) not in width:
            raise MissionFileError(f"{path}: {key}[{i}]: expected {' or '.join(map(str, width))} numbers, got {item!r}")
        try:
            row = [float(v) for v in item]
        except (TypeError, ValueError):
            raise MissionFileError(f"{path}: {key}[{i}]: non-numeric value in {item!r}") from None
        if not all(np.isfinite(row)):
            raise MissionFileError(f"{path}: {key}[{i}]: NaN or infinite value in {item!r}")
        rows.append(row)
    return rows


def read_mission_file(path: str | Path) -> MissionInstance:
    """A mission from JSON or YAML: ``depot`` [x, y(, z)], ``targets`` (list of [x, y(, z)] or {x, y, z}),
    optional ``static_obstacles`` ([cx, cy, r]), ``dynamic_obstacles`` ([cx, cy, r, vx, vy]), ``n_uavs``
    (default 8), ``area``, ``d_min``, ``d_min_obs``, ``cruise_speed``, ``altitude`` (defaults of the
    scenario generator), ``name``. Coordinates are metres in a local ENU frame (the planner's world model
    is learned on a 1000 m arena about the depot). Errors are :class:`MissionFileError` naming the key."""
    import json

    import yaml

    from pipeline.errors import MissionFileError

    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise MissionFileError(f"{path}: cannot read mission file ({e.strerror})") from None
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as e:
        kind = "JSON" if path.suffix.lower() == ".json" else "YAML"
        raise MissionFileError(f"{path}: malformed {kind} ({e})") from None
    if not isinstance(data, dict):
        raise MissionFileError(f"{path}: expected a mapping with depot and targets, got {type(data).__name__}")
    unknown = sorted(set(data) - _MISSION_KEYS)
    if unknown:
        raise MissionFileError(f"{path}: {unknown[0]}: unknown key (known: {', '.join(sorted(_MISSION_KEYS))})")
    for k in ("depot", "targets"):
        if k not in data:
            raise MissionFileError(f"{path}: {k}: missing key")
    cfg = ScenarioConfig()
    scalars = {}
    for k, default in (("n_uavs", 8), ("d_min", cfg.d_min), ("d_min_obs", cfg.d_min_obs),
                       ("cruise_speed", cfg.cruise_speed), ("altitude", cfg.altitude)):
        v = data.get(k, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise MissionFileError(f"{path}: {k}: expected a number, got {v!r}")
        scalars[k] = v
    alt = float(scalars["altitude"])
    depot = _points([data["depot"]], "depot", (2, 3), path, ("x", "y", "z"))[0]
    targets = _points(data["targets"], "targets", (2, 3), path, ("x", "y", "z"))
    if not targets:
        raise MissionFileError(f"{path}: targets: expected at least one target")
    tg = np.array([t if len(t) == 3 else [t[0], t[1], alt] for t in targets])
    so = _points(data.get("static_obstacles"), "static_obstacles", (3,), path, ("cx", "cy", "r"))
    do = _points(data.get("dynamic_obstacles"), "dynamic_obstacles", (5,), path, ("cx", "cy", "r", "vx", "vy"))
    area = data.get("area", [cfg.area_w, cfg.area_h])
    try:
        return MissionInstance(depot=np.array(depot if len(depot) == 3 else [*depot, alt]), targets=tg,
                               static_obstacles=np.array(so).reshape(-1, 3),
                               dynamic_obstacles=np.array(do).reshape(-1, 5),
                               n_uavs=int(scalars["n_uavs"]), area=tuple(area), d_min=float(scalars["d_min"]),
                               d_min_obs=float(scalars["d_min_obs"]), cruise_speed=float(scalars["cruise_speed"]),
                               altitude=alt, name=str(data.get("name", path.stem)))
    except (ValueError, TypeError) as e:
        raise MissionFileError(f"{path}: {e}") from None
