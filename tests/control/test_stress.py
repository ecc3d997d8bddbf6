"""Issue 24 §4: every stress case's guarantee, for the proposed planner with each filter (benchmarks/stress.py prints
the whole table, with the expert's RF flight as the anchor): no separation violation, no inflated obstacle entered,
every target visited and every UAV home; a new target inside an inflated obstacle is refused with a typed error."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.control.simulator import SensorFault, SimConfig, simulate
from pipeline.errors import UnreachableTargetError
from pipeline.evaluation.stress import FixedRoutes, cases, nees_band, run_case
from pipeline.inference import Planner

CASES = {c.name: c for c in cases()}


@pytest.fixture(scope="module")
def planner(small_wm):
    return Planner(small_wm)


@pytest.mark.parametrize("name", list(CASES))
def test_the_proposed_planner_keeps_every_guarantee_under_stress(planner, name):
    case = CASES[name]
    rows = run_case(case, planner, None, planner.config.filter)      # the anchor: in benchmarks/stress.py
    assert [r["filter"] for r in rows] == ["ekf", "pf"]
    for r in rows:
        print(f"{name} / {r['filter']}: min sep {r['min_sep']:.1f} m, min clearance {r['min_clear']:.1f} m, "
              f"makespan {r['makespan']:.0f} s, NEES {r['nees']:.2f} in [{r['nees_lo']:.2f}, {r['nees_hi']:.2f}]")
        assert not r["sep_violated"] and not r["obs_entered"], r
        assert r["completed"], r
        assert r["refused"] == (1 if name == "new target inside an inflated obstacle" else 0)


def test_the_new_target_inside_an_obstacle_is_a_typed_refusal():
    case = CASES["new target inside an inflated obstacle"]
    with pytest.raises(UnreachableTargetError, match=r"within static obstacle 0 inflated by d_min_obs=10 m"):
        case.instance.add_target(case.events[0].xyz)
    case.instance.add_target((700.0, 560.0, 200.0))        # 60 m from the centre: outside the inflated 50 m


def test_the_moving_obstacle_is_on_a_collision_course(planner):
    """The case is what it says: flown without any avoidance (straight pursuit), the UAV runs into the obstacle."""
    case = CASES["moving obstacle on a collision course"]
    res = simulate(case.instance, FixedRoutes(planner, [[1]], motion=False), SimConfig(fallback="pursuit"),
                   planner.config.filter, np.random.default_rng(0))
    assert res.min_obs_clear < 0.0


def test_faults_change_what_the_filter_sees(planner):
    """A dropout leaves the filter predicting (its position error grows), a stuck sensor freezes the measurement:
    the faults are applied, not ignored; and a fault-free flight's NEES is counted on every update."""
    case = CASES["position dropouts"]
    fc = planner.config.filter
    clean = simulate(case.instance, planner, SimConfig(), fc, np.random.default_rng(0))
    drop = simulate(case.instance, planner, SimConfig(), fc, np.random.default_rng(0),
                    events=(SensorFault("dropout", 0.0, 1e9),))
    assert drop.rmse_est > 3 * clean.rmse_est and drop.nees_n == 0 and np.isnan(drop.nees_mean)
    assert clean.nees_n > 100 and np.isfinite(clean.nees_mean)
    lo, hi = nees_band(clean.nees_n)
    assert lo < 3.0 < hi


def test_nees_band_is_the_chi_square_band():
    from scipy.stats import chi2

    lo, hi = nees_band(10)
    assert lo == pytest.approx(chi2.ppf(0.025, 30) / 10) and hi == pytest.approx(chi2.ppf(0.975, 30) / 10)
