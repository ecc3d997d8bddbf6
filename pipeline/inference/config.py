"""params.yaml section ``planner``: the online active-inference planner (DESIGN §5.3–§5.4)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from pipeline.config import check, param
from pipeline.control.filters import FilterConfig

__all__ = ["PlannerConfig", "MissionLevelConfig", "RouteLevelConfig", "MotionLevelConfig", "FilterConfig"]

Rule = Literal["free_energy", "delta"]


@dataclass(frozen=True)
class MissionLevelConfig:
    beta: float = param(12.0, gt=0, doc="likelihood precision β_Msn of softmax(−β J)")
    kappa: float = param(2.0, ge=0, doc="weight κ of the relative cost excess in J_Msn")
    kappa_plan: float = param(100.0, ge=0, doc="weight of the mission cost's relative excess over the cheapest "
                                             "candidate's in the swarm-size J (0 = off)")
    tau: float = param(0.5, ge=0, doc="mismatch J(∅) of the novelty symbol (1 = a word sharing no letter)")
    delta_tie: float = param(0.05, ge=0, doc="tie tolerance [nats]: candidates within δ of the best score are ranked "
                                             "by cost")
    q_top: int = param(2, ge=1, doc="swarm sizes tried: the most probable under P(Q_used | N bucket)")
    q_min_prob: float = param(0.05, ge=0, le=1, doc="... with at least this probability (the most probable always)")
    n_phrases: int = param(8, ge=0, doc="most probable mission phrases of the context turned into allocations")
    n_covers: int = param(8, ge=0, doc="allocations built greedily from the most probable mission words")
    rotations: bool = param(True, doc="also rotate every phrase/cover allocation by whole sectors")
    n_sweeps: int = param(8, ge=0, doc="angular sweep partitions (equal target counts) with different start angles")
    w_dist: float = param(1.0, ge=0, doc="ω_d: weight of the tour length J_dist [per m]")
    w_bal: float = param(0.15, ge=0, default_from="expert.planner.mu_bal",
                         doc="ω_b: weight of the workload term J_bal = W²/l_ref (null: the expert's mu_bal)")
    w_safe: float = param(10.0, ge=0, default_from="expert.planner.mu_obs",
                          doc="ω_s: weight of J_safe = tour length inside inflated obstacles (null: the expert's "
                              "mu_obs)")
    w_launch: float = param(100.0, ge=0, default_from="expert.planner.mu_launch",
                            doc="cost of each UAV flown in the tie-break cost [m] (null: the expert's mu_launch)")
    l_ref: float = param(1000.0, gt=0, default_from="expert.planner.l_ref",
                         doc="reference length of J_bal [m] (null: the expert's l_ref)")
    service_s: float = param(8.0, ge=0, shared="vehicle.service_s",
                             doc="hover time per target in the workload W = L + v·service·n [s]")

    def __post_init__(self):
        check(self)


@dataclass(frozen=True)
class RouteLevelConfig:
    beta: float = param(3.0, gt=0, doc="likelihood precision β_Rte")
    kappa: float = param(20.0, ge=0, doc="weight κ of the relative cost excess in J_Rte")
    tau: float = param(1.0, ge=0, doc="mismatch J(∅) of the novelty symbol (1 = the largest edit distance)")
    delta_tie: float = param(0.05, ge=0, doc="tie tolerance [nats]: candidates within δ of the best score are ranked "
                                             "by cost")
    n_words: int = param(20, ge=0, doc="most probable route words of the mission word turned into orders")
    generic: bool = param(True, doc="also score the nearest-neighbour and angular-sweep (cw, ccw) orders")
    polish: bool = param(True, doc="2-opt polish of the chosen order proposed as one more candidate, flown only if "
                                   "the rule prefers it (an ablation: reported both ways)")
    w_len: float = param(1.0, ge=0, doc="ω_L: weight of the route length [per m]")
    w_obs: float = param(10.0, ge=0, default_from="expert.planner.mu_obs",
                         doc="route length inside obstacles inflated by d_min_obs counts (1 + w_obs) times (null: "
                             "the expert's mu_obs)")
    w_turn: float = param(20.0, ge=0, doc="ω_T: weight of J_turn = Σ|heading change| at targets [m per rad]")
    w_cross: float = param(100.0, ge=0, doc="ω_C: weight of J_cross = crossings (self and with other UAVs) [m each]")
    cost_reference: Literal["instance", "expert"] = param(
        "instance", doc="ĉ: the expert's typical cost scaled so the cheapest candidate is typical (instance), or "
                        "unscaled (expert)")

    def __post_init__(self):
        check(self)


@dataclass(frozen=True)
class MotionLevelConfig:
    enabled: bool = param(True, doc="motion level on (off: track the nominal leg at cruise speed, no avoidance)")
    beta: float = param(6.0, gt=0, doc="likelihood precision β_Mot")
    kappa: float = param(40.0, ge=0, doc="weight κ of the relative cost excess in J_Mot")
    tau: float = param(1.5, ge=0, doc="mismatch J(∅) of the novelty symbol")
    delta_tie: float = param(0.05, ge=0, doc="tie tolerance [nats]: candidates within δ of the best score are ranked "
                                             "by cost")
    top_k: int = param(8, ge=1, doc="motion letters scored per tick: the most probable under the prior")
    period_s: float = param(1.0, gt=0, doc="a motion decision every this many seconds")
    horizon_s: float = param(3.0, gt=0, doc="one-step-ahead prediction horizon of a candidate letter [s]")
    w_track: float = param(1.0, ge=0, doc="ω_x: weight of ‖x̂ − x_ref‖² [per m²]")
    track_typical_m: float = param(15.0, gt=0, doc="ĉ: the tracking error regarded as typical of every letter [m]")
    w_obs: float = param(400.0, ge=0, doc="ω_o: weight of J_obs (squared clearance intrusion, per m²)")
    w_uav: float = param(400.0, ge=0, doc="ω_u: weight of J_uav (squared separation intrusion, per m²)")
    k_sigma: float = param(2.0, ge=0, doc="predicted distances are reduced by k_σ predicted position std "
                                          "(Eq. predicted_collision)")
    buffer: float = param(10.0, ge=0, doc="extra margin beyond d_min / d_min_obs that counts as intrusion [m]")
    g_max: float = param(2.0, gt=0,
                         doc="largest repulsion gain: letters' gains follow the rank of their mean ρ, 0 … g_max")
    v_min: float = param(2.0, ge=0, doc="slowest commanded speed of a letter [m/s]")
    command_speed: Literal["cruise", "letter"] = param(
        "cruise", doc="a letter commands the expert's field at cruise speed (cruise) or at the letter's observed mean "
                      "speed (letter: counts the taper and the acceleration limit twice; issue 24 §3)")
    shield: bool = param(True, doc="safety shield on every command (pipeline.control.shield): the approach speed "
                                   "towards each obstacle and UAV is limited to what stops within the gap")
    shield_brake: float = param(2.0, gt=0, doc="shield: braking deceleration assumed [m/s²] (below a_max: slack "
                                               "for the lag, the noise and the acceleration limit)")
    shield_margin: float = param(2.0, ge=0, doc="shield: margin beyond d_min / d_min_obs [m]")
    shield_k_sigma: float = param(3.0, ge=0, doc="shield: the gap is also reduced by k position std of each "
                                                 "estimate")

    def __post_init__(self):
        check(self)


@dataclass(frozen=True)
class PlannerConfig:
    rule: Rule = param("delta", doc="selection score: delta = the paper's argmin Δ (default); free_energy = Δ + "
                                    "surprise")
    lambda_mission: float = param(1.0, ge=0, doc="λ_Msn of the total abnormality")
    lambda_route: float = param(1.0, ge=0, doc="λ_Rte")
    lambda_motion: float = param(1.0, ge=0, doc="λ_Mot")
    mission: MissionLevelConfig = field(default_factory=MissionLevelConfig)
    route: RouteLevelConfig = field(default_factory=RouteLevelConfig)
    motion: MotionLevelConfig = field(default_factory=MotionLevelConfig)
    filter: FilterConfig = field(default_factory=FilterConfig)

    def __post_init__(self):
        check(self)

    def rule_text(self) -> str:
        """What selection this config applies, for captions and tables (computed, never written by hand)."""
        ties = (self.mission.delta_tie, self.route.delta_tie, self.motion.delta_tie)
        rule = "argmin Δ (the paper's rule)" if self.rule == "delta" else "argmin Δ + surprise (free energy)"
        same = len(set(ties)) == 1
        tie = (f"tie tolerance {ties[0]:g} nats" if same else
               "tie bands " + " / ".join(f"{t:g}" for t in ties) + " nats (mission / route / motion)")
        tie += ", ties broken by cost"
        wide = max(ties) > 0.05
        return (f"{rule}, {tie}" + (" (a band wider than 0.05 nats is a second, cost-based selection rule)"
                                     if wide else "")
                + ("; 2-opt polish proposed as one more route candidate" if self.route.polish else "; no polish"))

    @property
    def lambdas(self) -> dict[str, float]:
        return {"mission": self.lambda_mission, "route": self.lambda_route, "motion": self.lambda_motion}
