"""Online active inference over the world model: beliefs, KL abnormality, the level decisions and the
:class:`Planner` (DESIGN §5.3)."""
from pipeline.control.context import MotionContext
from pipeline.control.decision import Decision, Delta, LevelRecord, MotionChoice
from pipeline.inference.config import MissionLevelConfig, MotionLevelConfig, PlannerConfig, RouteLevelConfig
from pipeline.inference.planner import PlanDecision, Planner

__all__ = ["Planner", "PlannerConfig", "Decision", "PlanDecision", "Delta", "LevelRecord", "MissionLevelConfig",
           "RouteLevelConfig", "MotionLevelConfig", "MotionContext", "MotionChoice"]
