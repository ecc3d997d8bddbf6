"""Configuration of the offline GA–RF expert (every field has a default)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pipeline.config import check, param


@dataclass(frozen=True)
class ExpertConfig:
    # --- objective -----------------------------------------------------------------------------------
    objective: Literal["paper", "minsum", "minmax"] = param("paper", doc="objective mode (DESIGN §5.1)")
    capacity: int | None = param(None, ge=1, doc="minsum: max targets per UAV (null = unlimited)")
    n_uavs: int | None = param(None, ge=1, doc="fleet size override (null = the instance's n_uavs)")
    mu_bal: float = param(0.15, ge=0, doc="paper: weight of the workload-balance term sum(W_q^2)/l_ref")
    l_ref: float = param(1000.0, gt=0, doc="paper: reference route length of the balance term [m]")
    service_s: float = param(8.0, ge=0, shared="vehicle.service_s",
                             doc="hover time at each target [s] (workload and RF simulator)")
    mu_launch: float = param(100.0, ge=0, doc="paper: cost of launching one more UAV [m]")
    mu_obs: float = param(10.0, ge=0, doc="weight of leg length inside inflated obstacles [m/m]")
    mu_uav: float = param(50.0, ge=0, doc="RF: weight of J_uav (squared intrusion, ordered pairs, m^2 s)")
    mu_obs_rf: float = param(50.0, ge=0, doc="RF: weight of J_obs (squared obstacle-clearance intrusion, m^2 s)")
    # --- genetic algorithm ------------------------------------------------------------------------------
    pop_size: int = param(16, ge=4, doc="population size")
    n_offspring: int = param(8, ge=1, doc="children per generation")
    generations: int = param(200, ge=1, doc="maximum generations")
    patience: int = param(10, ge=1, doc="stop after this many generations without improvement")
    time_budget_s: float = param(10.0, gt=0, doc="wall-clock cap of the GA per instance [s]")
    tournament: int = param(2, ge=2, doc="tournament size")
    p_mutation: float = param(0.3, ge=0, le=1, doc="probability of mutating a child")
    p_ls: float = param(1.0, ge=0, le=1, doc="probability of educating a child with local search")
    n_elite: int = param(4, ge=1, doc="elite kept and polished by local search every generation")
    # --- repulsive-force simulator ----------------------------------------------------------------------
    rf: bool = param(True, doc="fly the best elite plans with the RF simulator and select jointly")
    repair: bool = param(True, doc="repair-or-reject: an unsafe chosen RF flight (separation below d_min, an "
                         "inflated obstacle entered, a UAV unfinished) is flown again under the repair ladder; "
                         "rejected when no flight is safe")
    rf_k: int = param(3, ge=1, doc="number of distinct elite plans flown by the RF simulator")
    dt: float = param(0.25, gt=0, doc="RF integration step [s]")
    k_att: float = param(1.0, gt=0, doc="attractive gain")
    d_sat: float = param(15.0, gt=0, doc="attractive potential is conic beyond this distance [m]")
    eta_obs: float = param(2000.0, ge=0, doc="repulsive gain of obstacles")
    eta_uav: float = param(4000.0, ge=0, doc="repulsive gain of other UAVs")
    d0_obs: float = param(40.0, gt=0, doc="influence distance of obstacles beyond their safety margin [m]")
    d0_uav: float = param(40.0, gt=0, doc="influence distance of other UAVs beyond d_min [m]")
    k_tan: float = param(0.6, ge=0, doc="tangential (right-hand) share of the repulsive push")
    v_max_factor: float = param(1.2, ge=1, doc="speed limit as a multiple of the cruise speed")
    a_max: float = param(4.0, gt=0, shared="vehicle.a_max", doc="acceleration limit [m/s^2]")
    wp_radius: float = param(3.0, gt=0, shared="vehicle.wp_radius", doc="a waypoint is reached within this radius [m]")
    depot_radius: float = param(30.0, ge=0, doc="UAV-UAV repulsion is off within this radius of the depot [m]")
    t_max_factor: float = param(3.0, ge=1, shared="vehicle.t_max_factor",
                                doc="a UAV not done after this multiple of its nominal time is flagged")
    t_horizon: float = param(6.0, gt=0, doc="predictive avoidance horizon [s]")
    k_pred: float = param(1.0, ge=0, doc="predictive side-step speed as a multiple of the cruise speed")
    d_buffer: float = param(15.0, ge=0, doc="predictive avoidance keeps this buffer beyond d_min / d_min_obs [m]")
    goal_relief: float = param(30.0, gt=0, doc="obstacle repulsion scaled by min(1, d_goal / goal_relief) [m]")
    rf_noise: float = param(0.0, ge=0, doc="std of white velocity noise in the RF simulator [m/s] (0 = deterministic)")
    granular: int = param(12, ge=1, doc="local search: neighbourhood size (k nearest targets)")

    def __post_init__(self):
        check(self)
