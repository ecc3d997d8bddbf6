"""The UAV as every floor flies it: the expert's RF simulator, the proposed planner's workload, the closed-loop
simulator. Declared once (params.yaml section ``vehicle``); the config classes that need a value declare the field
with ``param(..., shared="vehicle.<name>")`` and :mod:`pipeline.params` fills it in."""
from __future__ import annotations

from dataclasses import dataclass

from pipeline.config import check, param

__all__ = ["VehicleConfig"]


@dataclass(frozen=True)
class VehicleConfig:
    service_s: float = param(8.0, ge=0, doc="hover time at each target [s] (the workload W = L + v·service·n, and "
                                            "the hover of every simulator)")
    a_max: float = param(4.0, gt=0, doc="acceleration limit [m/s²]")
    wp_radius: float = param(3.0, gt=0, doc="a waypoint is reached within this radius [m]")
    t_max_factor: float = param(3.0, ge=1, doc="a UAV not done after this multiple of its nominal time is flagged")

    def __post_init__(self):
        check(self)
