"""Config sections of the flight-log stages: ``ingest`` (canonicalisation, visits) and ``pilot_sim``."""
from __future__ import annotations

from dataclasses import dataclass

from pipeline.config import check, param
from pipeline.errors import ConfigError

__all__ = ["CanonConfig", "VisitConfig", "IngestConfig", "PilotSimConfig"]


@dataclass(frozen=True)
class CanonConfig:
    """How a raw log becomes canonical ``samples``."""

    rate_hz: float = param(10.0, gt=0, le=1000, doc="fixed resampling rate [Hz]")
    gap_s: float = param(1.0, gt=0, doc="raw gaps longer than this stay gaps (samples valid=false) [s]")
    smooth_s: float = param(0.5, gt=0, doc="window of the smoothed-difference velocity (Savitzky-Golay) [s]")
    max_backwards_fraction: float = param(0.01, ge=0, le=1, doc="more backwards timestamps than this is an error")
    max_gap_s: float = param(86400.0, gt=0, doc="a timestamp this far after the previous one is an error (a "
                             "corrupted stamp would otherwise make an absurdly long grid) [s]")
    max_speed: float = param(150.0, gt=0, doc="a row whose position jumps faster than this from the last kept row, "
                             "or whose logged velocity exceeds it, is dropped as implausible [m/s]")
    mcap_topic: str | None = param(None, doc="ROS 2 topic to read (null = auto, odometry preferred)")
    min_tracked_fraction: float = param(0.2, ge=0, le=1, doc="a pose table with fewer tracked rows than this "
                                                             "fraction (the rest dropouts) is rejected")

    def __post_init__(self):
        check(self)


@dataclass(frozen=True)
class VisitConfig:
    """Target visits: arrival within a radius of manifest targets, else dwell detection + clustering."""

    visit_radius: float = param(0.5, gt=0, doc="a UAV visits a target when within this horizontal radius [m]")
    v_dwell: float = param(0.2, gt=0, doc="dwell = horizontal speed below this [m/s]")
    t_dwell: float = param(2.0, gt=0, doc="... for at least this long [s]")
    cluster_radius: float = param(1.0, gt=0, doc="dwell points closer than this are one target [m]")
    depot_radius: float = param(1.0, ge=0, doc="dwells within this radius of the take-off point are the depot [m]")
    mission_radius: float = param(5.0, gt=0, doc="a waypoint of the log's own mission counts as visited within this "
                                                 "radius when the log does not say when it was flown [m]")

    def __post_init__(self):
        check(self)


@dataclass(frozen=True)
class IngestConfig:
    """params.yaml section ``ingest``: the batch options, and the canonicalisation and visit sub-sections."""

    strict: bool = param(False, doc="fail the stage on the first rejected file (default: list it and go on)")
    include_pilot_sim: bool = param(True, doc="also ingest the synthetic pilot_sim experiments")
    cache_dir: str | None = param(None, doc="per-file cache of canonicalised flights (null = none): a log whose "
                                  "content, origin and canon parameters are unchanged is not read again")
    canon: CanonConfig = param(CanonConfig(), doc="how a raw log becomes canonical samples")
    visits: VisitConfig = param(VisitConfig(), doc="target visits and dwell detection")

    def __post_init__(self):
        check(self)


@dataclass(frozen=True)
class PilotSimConfig:
    """params.yaml section ``pilot_sim``: synthetic human-piloted indoor flights (labelled synthetic)."""

    seed: int = param(31, ge=0, doc="root seed")
    n_experiments: int = param(3, ge=1, doc="number of experiments")
    n_uavs: int = param(2, ge=1, doc="UAVs per experiment")
    n_targets: int = param(10, ge=1, doc="fixed targets in the arena (same in every experiment)")
    n_visited: int = param(6, ge=1, doc="targets visited per experiment")
    arena_w: float = param(6.0, gt=0, doc="arena width (east) [m]")
    arena_h: float = param(6.0, gt=0, doc="arena depth (north) [m]")
    altitude: float = param(3.5, gt=0, doc="flight height above take-off [m] (paper: 10-15 ft indoors)")
    cruise_speed: float = param(0.5, gt=0, doc="mean pilot cruise speed [m/s]")
    rate_hz: float = param(10.0, gt=0, doc="log rate [Hz] (DJI logs: 10 Hz)")
    hover_min_s: float = param(2.5, gt=0, doc="minimum hover at a target [s]")
    hover_max_s: float = param(5.0, gt=0, doc="maximum hover at a target [s]")
    pos_noise: float = param(0.01, ge=0, doc="VIO position noise std [m]")
    drift: float = param(0.003, ge=0, doc="VIO drift random walk [m / sqrt(s)]")
    heading_wobble_deg: float = param(4.0, ge=0, doc="heading wobble std [deg]")
    vel_noise: float = param(0.02, ge=0, doc="std of the white noise on the logged velocity [m/s]")
    p_not_nearest: float = param(0.15, ge=0, le=1, doc="chance a pilot claims its second-nearest unclaimed target "
                                                        "instead of the nearest (an occasional crossing)")
    p_detour: float = param(0.3, ge=0, le=1, doc="chance a leg is flown through a lateral detour point")
    detour_m: float = param(0.4, ge=0, doc="largest lateral offset of a detour point from the leg's midpoint [m]")
    no_fix_s: float = param(1.5, ge=0, doc="initial seconds logged without a position fix (lat = lon = 0)")
    origin_lat: float = param(44.4027, ge=-90, le=90, doc="geodetic origin of the arena [deg]")
    origin_lon: float = param(8.9605, ge=-180, le=180, doc="geodetic origin of the arena [deg]")
    origin_alt: float = param(30.0, doc="altitude of the arena floor [m]")
    units: str = param("mixed", choices=("imperial", "metric", "mixed"), doc="CSV header units (mixed: alternate)")

    def __post_init__(self):
        check(self)
        if self.n_visited > self.n_targets:
            raise ConfigError(f"n_visited: got {self.n_visited}, expected <= n_targets ({self.n_targets})")
        if self.n_visited < self.n_uavs:
            raise ConfigError(f"n_visited: got {self.n_visited}, expected >= n_uavs ({self.n_uavs})")
        if self.hover_max_s < self.hover_min_s:
            raise ConfigError(f"hover_max_s: got {self.hover_max_s}, expected >= hover_min_s")
