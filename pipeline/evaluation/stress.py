"""Closed-loop stress cases (issue 24 §4): the world harder than the demonstrations. Each case is flown by the
proposed planner with each filter and by the expert's RF flight (the anchor: the GA–RF plan, or the case's fixed
routes, flown with the expert's field); every row reports minimum separation and clearance, violations, completion,
refusals and the filter's consistency (mean position NEES against its 95 % band over the fault-free ticks).

``tests/control/test_stress.py`` asserts each case's guarantee; ``benchmarks/stress.py`` prints the table."""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from pipeline.control.filters import FilterConfig
from pipeline.control.simulator import NewTarget, SensorFault, SimConfig, SimResult, simulate
from pipeline.scenarios import MissionInstance

__all__ = ["StressCase", "FixedRoutes", "cases", "run_case", "nees_band", "STRESS_COLUMNS"]

DEPOT = (500.0, 500.0, 200.0)


@dataclass(frozen=True, eq=False)
class StressCase:
    name: str
    instance: MissionInstance
    routes: tuple | None = None          # fixed routes (one tuple of target ids per UAV), else the planner plans
    events: tuple = ()                   # NewTarget and SensorFault events
    note: str = ""


class FixedRoutes:
    """A planner that flies given routes with another planner's motion level (or none: the simulator's fallback)."""

    def __init__(self, planner, routes: Sequence[Sequence[int]], motion: bool = True):
        self.planner, self.routes, self.use_motion = planner, [list(r) for r in routes], motion
        self.motion = planner.motion if motion else None

    def plan(self, instance, rng=None):
        d = self.planner.plan(instance, rng)
        d.routes = [list(r) for r in self.routes] + [[] for _ in range(instance.n_uavs - len(self.routes))]
        return d

    def on_new_target(self, decision, instance, xyz, visited=None):
        return self.planner.on_new_target(decision, instance, xyz, visited=visited)

    def motion_step(self, ctx):
        return self.planner.motion_step(ctx) if self.use_motion else None

    def field_params(self, instance):
        return self.planner.field_params(instance)


def _free_targets(rng, n, lo, hi, static, margin) -> np.ndarray:
    out = []
    while len(out) < n:
        p = rng.uniform(lo, hi, 2)
        if all(math.hypot(p[0] - o[0], p[1] - o[1]) > o[2] + margin for o in static):
            out.append(p)
    return np.array(out)


def _mission(seed: int, n: int, static=((700.0, 650.0, 45.0), (320.0, 380.0, 35.0)), **kw) -> MissionInstance:
    rng = np.random.default_rng(seed)
    static = np.array(static, dtype=float).reshape(-1, 3)
    xy = _free_targets(rng, n, 100.0, 900.0, static, 10.0 + 5.0)
    return MissionInstance(depot=DEPOT, targets=xy, static_obstacles=static, n_uavs=kw.pop("n_uavs", 4), **kw)


def cases() -> list[StressCase]:
    """The stress cases, each a scenario the demonstrations did not contain."""
    out = []
    rng = np.random.default_rng(24)
    dense = rng.uniform(20.0, 280.0, (50, 2))
    out.append(StressCase("dense traffic", MissionInstance(depot=(150.0, 150.0, 200.0), targets=dense, n_uavs=8,
                                                           area=(300.0, 300.0)),
                          note="8 UAVs available, 50 targets in a 300 x 300 m arena"))
    P = np.array([500.0, 760.0])
    ends = []
    for a in np.deg2rad([0.0, 45.0, 90.0, 135.0]):
        u = np.array([math.cos(a), math.sin(a)])
        ends += [P + 150.0 * u, P - 150.0 * u]
    out.append(StressCase("crossing of 4", MissionInstance(depot=DEPOT, targets=np.array(ends), n_uavs=4),
                          routes=((1, 2), (3, 4), (5, 6), (7, 8)),
                          note="4 UAVs whose second legs all pass through one point"))
    base = _mission(7, 20)
    out.append(StressCase("position dropouts", base,
                          events=(SensorFault("dropout", 30.0, 35.0), SensorFault("dropout", 90.0, 95.0)),
                          note="every UAV without measurements for 5 s, twice"))
    out.append(StressCase("stuck sensor", base, events=(SensorFault("stuck", 40.0, 50.0, uav=0),
                                                      SensorFault("stuck", 70.0, 80.0, uav=1)),
                          note="one UAV's position frozen for 10 s, then another's"))
    out.append(StressCase("Student-t noise, nu = 2", base, events=(SensorFault("heavy_tails", 0.0, math.inf, nu=2.0),),
                          note="measurement noise with no finite variance, the whole mission"))
    # a UAV flies depot -> (500, 900); a moving obstacle (r 15 m, 5 m/s) crosses its leg where it is at t = 14.3 s
    t_hit, v_o = 14.3, 5.0
    out.append(StressCase("moving obstacle on a collision course",
                          MissionInstance(depot=DEPOT, targets=np.array([[500.0, 900.0]]), n_uavs=1,
                                          dynamic_obstacles=np.array([[500.0 - v_o * t_hit, 700.0, 15.0, v_o, 0.0]])),
                          note="its path meets the UAV's at the UAV's closest approach"))
    inside = _mission(11, 12, static=((700.0, 500.0, 40.0),))
    out.append(StressCase("new target inside an inflated obstacle", inside,
                          events=(NewTarget(20.0, (700.0, 530.0, 200.0)),),
                          note="30 m from the centre of a 40 m obstacle (inflated: 50 m)"))
    return out


def nees_band(n: int, dim: int = 3, level: float = 0.95) -> tuple[float, float]:
    """The two-sided ``level`` band of the mean of ``n`` NEES values of dimension ``dim`` of a consistent filter
    (n · mean ~ chi²(dim · n); Bar-Shalom et al. 2001, §5.4)."""
    from scipy.stats import chi2

    if n == 0:
        return float("nan"), float("nan")
    a = (1.0 - level) / 2.0
    return float(chi2.ppf(a, dim * n) / n), float(chi2.ppf(1.0 - a, dim * n) / n)


STRESS_COLUMNS = ("case", "planner", "filter", "min_sep", "min_clear", "sep_violated", "obs_entered", "completed",
                  "refused", "makespan", "nees", "nees_lo", "nees_hi", "nees_ok")


def _row(case: StressCase, label: str, filt: str, res: SimResult) -> dict:
    inst = res.instance
    lo, hi = nees_band(res.nees_n)
    n_targets = inst.n_targets
    visited = sorted(t for v in res.visited for t in v)
    return {"case": case.name, "planner": label, "filter": filt, "min_sep": res.min_sep,
            "min_clear": res.min_obs_clear, "sep_violated": bool(res.min_sep < inst.d_min),
            "obs_entered": bool(res.min_obs_clear < inst.d_min_obs),
            "completed": not res.flagged and visited == list(range(1, n_targets + 1)),
            "refused": len(res.refused), "makespan": res.makespan, "nees": res.nees_mean, "nees_lo": lo,
            "nees_hi": hi, "nees_ok": bool(lo <= res.nees_mean <= hi) if res.nees_n else None}


def run_case(case: StressCase, proposed, anchor: Callable[[StressCase], object] | None, filter_config: FilterConfig,
             sim_config: SimConfig | None = None, filters: Sequence[str] = ("ekf", "pf"), seed: int = 0) -> list[dict]:
    """The case flown by ``proposed`` (an :class:`~pipeline.inference.Planner`) with each filter, and by
    ``anchor(case)`` (the expert's RF flight, a planner without a motion level; None: not flown) with the first
    filter; one row each (:data:`STRESS_COLUMNS`)."""
    sim_config = sim_config or SimConfig()
    rows = []
    planner = FixedRoutes(proposed, case.routes) if case.routes else proposed
    for filt in filters:
        fc = dataclasses.replace(filter_config, kind=filt)
        res = simulate(case.instance, planner, sim_config, fc, np.random.default_rng(seed), events=case.events)
        rows.append(_row(case, "proposed", filt, res))
    if anchor is None:
        return rows
    fc = dataclasses.replace(filter_config, kind=filters[0])
    res = simulate(case.instance, anchor(case), dataclasses.replace(sim_config, fallback="rf"), fc,
                   np.random.default_rng(seed), events=case.events)
    rows.append(_row(case, "ga_rf", filters[0], res))
    return rows
