"""Typed, user-facing errors. Each says which file, which row or key, what was found and what was expected."""
from __future__ import annotations


class PipelineError(Exception):
    """Base class of every user-facing error of the pipeline."""


class ConfigError(PipelineError, ValueError):
    """A parameter file or config object has an unknown, missing, ill-typed or out-of-range key."""


class SchemaError(PipelineError, ValueError):
    """A table does not match its declared schema (or has an unknown schema version)."""


class FlightLogError(PipelineError, ValueError):
    """A flight log cannot be read or canonicalised. Message names the file and the row/column."""


class ManifestError(PipelineError, ValueError):
    """An experiment manifest is malformed, escapes its folder or names a missing file."""


class UnreachableTargetError(PipelineError, ValueError):
    """A new target lies where no UAV may fly (inside a static obstacle inflated by d_min_obs): refused."""


class MissionFileError(PipelineError, ValueError):
    """A mission file (JSON/YAML: depot, targets, obstacles) is malformed; names the file and the key."""


_CONTROL = {c: f"\\x{c:02x}" for c in (*range(0x00, 0x09), *range(0x0b, 0x20), 0x7f, *range(0x80, 0xa0))}


def printable(text) -> str:
    """``text`` safe to print on a terminal: control characters (ANSI escape sequences, carriage returns, ...)
    that a log file's name or cells could carry are shown as ``\\xNN`` instead of being sent to the terminal."""
    return str(text).translate(_CONTROL)
