"""What a planner decides and what the simulator asks of it — one set of types for the proposed planner and every
baseline (DESIGN §5.3–§5.5).

- :class:`Decision`: the routes (one list of target ids per fleet UAV, depot implicit), the instance decided (with
  any inserted target), the planner's name and latency, and — for an inference planner — its abnormality per
  level (:class:`Delta`) and every candidate it scored (:class:`LevelRecord` per level). A baseline's Δ is NaN and
  its records empty. The proposed planner's :class:`~pipeline.inference.planner.PlanDecision` adds its words and
  scene.
- :class:`MotionChoice`: one motion-level decision (the letter executed and its Δ).
- :class:`OnlinePlanner`: ``plan``, ``on_new_target``, ``motion_step``, ``field_params`` and ``motion`` (the motion
  primitives that turn the executed letter into a command, or None) — everything
  :func:`pipeline.control.simulator.simulate` calls.
"""
from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    import polars as pl

    from pipeline.control.context import MotionContext
    from pipeline.scenarios import MissionInstance

__all__ = ["Delta", "LevelRecord", "Decision", "MotionChoice", "MotionPrimitives", "OnlinePlanner", "DELTA_LEVELS"]

DELTA_LEVELS = ("mission", "route", "motion")
_NAN = float("nan")


@dataclass(frozen=True)
class Delta(Mapping):
    """The abnormality Δ of a decision per level and their λ-weighted total (Eq. total_abnormality) [nats]; NaN
    where the planner does not score that level. A read-only mapping too: ``delta["route"]``."""

    mission: float = _NAN
    route: float = _NAN
    motion: float = _NAN
    total: float = _NAN

    def __getitem__(self, level: str) -> float:
        if level not in _DELTA_KEYS:
            raise KeyError(level)
        return getattr(self, level)

    def __iter__(self) -> Iterator[str]:
        return iter(_DELTA_KEYS)

    def __len__(self) -> int:
        return len(_DELTA_KEYS)


_DELTA_KEYS = (*DELTA_LEVELS, "total")


@dataclass(frozen=True, eq=False)
class LevelRecord:
    """Every candidate scored at one level of one decision. ``candidates`` (a polars DataFrame: candidate,
    word, J — the best-matching symbol's mismatch —, delta, surprise, score, cost, q_map — posterior mass of
    the most probable symbol —, q_novel — mass on ∅ —, selected, and level-specific columns) is what paper
    Fig. 4 draws. It is built on first access from ``columns`` (a DataFrame, a mapping of columns whose values
    may be zero-argument callables, or a list of such mappings concatenated in order): the decision itself
    never waits for its report table."""

    level: str
    columns: pl.DataFrame | Mapping[str, Any] | list[Mapping[str, Any]]
    delta: float
    surprise: float

    @property
    def candidates(self) -> pl.DataFrame:
        df = self.__dict__.get("_df")
        if df is None:
            df = _materialise(self.columns)
            object.__setattr__(self, "_df", df)
        return df


def _materialise(columns) -> pl.DataFrame:
    import polars as pl

    if isinstance(columns, pl.DataFrame):
        return columns
    parts = columns if isinstance(columns, list) else [columns]
    frames = [pl.DataFrame({k: (v() if callable(v) else v) for k, v in part.items()}) for part in parts]
    return pl.concat(frames, how="diagonal_relaxed") if frames else pl.DataFrame()


@dataclass(eq=False)
class Decision:
    routes: list[list[int]]          # one list of target ids per fleet UAV (empty = not flown); depot implicit
    instance: MissionInstance        # the instance decided (with any inserted target)
    latency_s: float
    planner: str
    delta: Delta = field(default_factory=Delta)
    records: dict[str, LevelRecord] = field(default_factory=dict)   # level -> every candidate it scored
    route_ids: np.ndarray | None = field(default=None, repr=False)  # world-model route word per UAV (motion priors)

    @property
    def n_used(self) -> int:
        return sum(1 for r in self.routes if r)


@dataclass(eq=False)
class MotionChoice:
    letter: int                    # world-model letter id
    word: str                      # the letter's word (GNG node index)
    command: np.ndarray            # (3,) commanded velocity at the current estimate
    speed: float
    gain: float
    delta: float
    surprise: float
    score: float
    cost: float
    observed: int                  # letter of the current observation
    table: dict | None = field(default=None, repr=False)     # candidates' columns (``record=True``)
    delta_min: float = _NAN        # least Δ over the candidates of this decision
    delta_max: float = _NAN        # largest (delta_max − delta_min: how much Δ discriminates here)


class MotionPrimitives(Protocol):
    """A motion level's primitives: the command of letter ``letter`` from the field's attraction and repulsion."""

    def command(self, letter: int, att: np.ndarray, rep: np.ndarray, par: np.ndarray) -> np.ndarray: ...


class OnlinePlanner(Protocol):
    """What the simulator needs from a planner (the online planner and every baseline implement it)."""

    motion: MotionPrimitives | None   # None: no motion level (the simulator flies its fallback control)

    def plan(self, instance: MissionInstance, rng: np.random.Generator | None = None) -> Decision: ...

    def on_new_target(self, decision: Decision, instance: MissionInstance, target_xyz,
                      visited: list[int] | None = None) -> Decision: ...

    def motion_step(self, ctx: MotionContext) -> MotionChoice | None: ...   # None: no motion level

    def field_params(self, instance: MissionInstance) -> np.ndarray: ...    # the field its primitives use
