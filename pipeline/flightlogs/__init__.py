"""Flight-log ingestion: readers per format, canonicalisation, manifests, visits / dwell detection.

    from pipeline.flightlogs import read_log, FlightLogError
    flight = read_log("data/raw/flights/exp1/uav1.csv")      # format detected from content
    flight.samples   # polars DataFrame, canonical `samples` schema (SI, local ENU, fixed rate)
    flight.meta      # FlightMeta: format, n_raw_rows, n_invalid_rows, duration_s, origin, warnings, extra
"""
from pipeline.errors import FlightLogError, ManifestError
from pipeline.flightlogs.canon import canonicalise
from pipeline.flightlogs.config import CanonConfig, IngestConfig, PilotSimConfig, VisitConfig
from pipeline.flightlogs.core import Flight, FlightMeta, RawLog
from pipeline.flightlogs.detect import FORMATS, detect_format
from pipeline.flightlogs.readers import read_log, read_raw

__all__ = ["read_log", "read_raw", "detect_format", "canonicalise", "Flight", "FlightMeta", "RawLog",
           "FlightLogError",
           "ManifestError", "CanonConfig", "VisitConfig", "IngestConfig", "PilotSimConfig", "FORMATS"]
