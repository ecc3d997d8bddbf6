"""The aggregate of every params.yaml section. Each section is a frozen dataclass owned by the
library module it configures; this file only registers them (one line per section)."""
from __future__ import annotations

import importlib
from typing import Any, Mapping

from pipeline.config import build
from pipeline.errors import ConfigError

# section name -> "module:ClassName"
SECTIONS: dict[str, str] = {
    "scenarios": "pipeline.scenarios:ScenarioConfig",
    "expert": "pipeline.expert.stage_config:ExpertStageConfig",
    "pilot_sim": "pipeline.flightlogs.config:PilotSimConfig",
    "ingest": "pipeline.flightlogs.config:IngestConfig",
    "gng": "pipeline.symbols.gng:GNGConfig",
    "features": "pipeline.symbols.features:FeatureConfig",
    "worldmodel": "pipeline.worldmodel.config:WorldModelConfig",
    "planner": "pipeline.inference.config:PlannerConfig",
    "simulation": "pipeline.control.simulator:SimConfig",
    "qlearning": "pipeline.baselines.qlearning:QLearningConfig",
    "evaluate_sim": "pipeline.evaluation.simulated:EvaluationConfig",
    "ablations": "pipeline.evaluation.ablations:AblationConfig",
    "belief_correction": "pipeline.evaluation.belief_correction:BeliefConfig",
    "success_rate": "pipeline.evaluation.success:SuccessConfig",
}


def section_class(name: str) -> type:
    mod, cls = SECTIONS[name].split(":")
    return getattr(importlib.import_module(mod), cls)


class Params:
    """Validated parameters; sections are attributes (``params.scenarios.n_train``)."""

    def __init__(self, sections: dict[str, Any]):
        self._sections = dict(sections)

    def __getattr__(self, name: str) -> Any:
        try:
            return self.__dict__["_sections"][name]
        except KeyError:
            raise AttributeError(f"params section {name!r} not loaded") from None

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], sections: tuple[str, ...] | None = None) -> "Params":
        unknown = sorted(set(data) - set(SECTIONS))
        if unknown:
            raise ConfigError(f"{unknown[0]}: unknown section (known: {', '.join(sorted(SECTIONS))})")
        wanted = tuple(SECTIONS) if sections is None else sections
        out = {}
        for name in wanted:
            if name not in data:
                raise ConfigError(f"{name}: missing section")
            out[name] = build(section_class(name), data[name], name, require_all=True)
        return cls(out)
