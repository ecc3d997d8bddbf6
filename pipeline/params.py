"""The aggregate of every params.yaml section. Each section is a frozen dataclass owned by the
library module it configures; this file only registers them (one line per section)."""
from __future__ import annotations

import dataclasses
import importlib
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pipeline.config import build, load_yaml
from pipeline.errors import ConfigError

__all__ = ["SECTIONS", "Params", "load_params", "section_class", "sources"]

# section name -> "module:ClassName"
SECTIONS: dict[str, str] = {
    "vehicle": "pipeline.vehicle:VehicleConfig",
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


def sources(name: str) -> set[str]:
    """The other sections section ``name`` reads values from (its ``shared`` and ``default_from`` fields, nested
    sections included): a stage that loads ``name`` depends on them too (its dvc.yaml ``params`` list them)."""
    out: set[str] = set()
    todo = [section_class(name)]
    while todo:
        cls = todo.pop()
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            for k in ("shared", "default_from"):
                if f.metadata.get(k):
                    out.add(f.metadata[k].split(".")[0])
            if dataclasses.is_dataclass(hints[f.name]):
                todo.append(hints[f.name])
    return out - {name}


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
    def from_mapping(cls, data: Mapping[str, Any], sections: tuple[str, ...] | None = None) -> Params:
        unknown = sorted(set(data) - set(SECTIONS))
        if unknown:
            raise ConfigError(f"{unknown[0]}: unknown section (known: {', '.join(sorted(SECTIONS))})")
        wanted = tuple(SECTIONS) if sections is None else tuple(sections)
        wanted += tuple(sorted(set().union(*(sources(n) for n in wanted)) - set(wanted)))
        out = {}
        for name in wanted:
            if name not in data:
                raise ConfigError(f"{name}: missing section")
            out[name] = build(section_class(name), data[name], name, require_all=True, root=data)
        return cls(out)


def load_params(path: str | Path = "params.yaml", sections: tuple[str, ...] | None = None) -> Params:
    """Load and validate a params file. ``sections`` restricts which sections are built and validated
    (every top-level name must still be a known section)."""
    data = load_yaml(path)
    try:
        return Params.from_mapping(data, sections=sections)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None
