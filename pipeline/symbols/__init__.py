"""Symbols of the world model: motion features, GNG motion letters, spatial letters and the
mission / route / motion words (DESIGN §5.2). Names are imported lazily, so that importing one
submodule does not pull in numba through the GNG."""
from __future__ import annotations

import importlib

_EXPORTS = {
    "GNGConfig": "gng", "GrowingNeuralGas": "gng", "load_gng": "gng", "save_gng": "gng",
    "FeatureConfig": "features", "sim_features": "features", "flight_features": "features",
    "SIM_FEATURES": "features", "REAL_FEATURES": "features",
    "SpatialGrid": "spatial", "mission_word": "mission", "mission_phrase": "mission", "context_key": "mission",
    "route_word": "route", "rotation_sense": "route", "motion_word": "motion",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"pipeline.symbols.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'pipeline.symbols' has no attribute {name!r}")
