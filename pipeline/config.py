"""params.yaml -> frozen, validated dataclasses.

Library config classes (``ScenarioConfig``, ``ExpertConfig`` ...) live next to the code that uses them
and declare their fields with :func:`param`, which carries the range/choices used for validation.
This module holds the generic machinery (:func:`build`, :func:`check`, :func:`load_yaml`, :func:`merge`); the
aggregate :class:`~pipeline.params.Params` that stages load with :func:`pipeline.params.load_params` is one floor
up, in :mod:`pipeline.params` (it imports every section's module; this one imports none).

Rules (enforced, each violation raises :class:`ConfigError` naming the dotted key):
- an unknown key, a missing key (when loading a params file every key is required), a value of the
  wrong type (``bool`` is not an ``int``; an ``int`` is accepted for a ``float``), a value out of range
  or not among the allowed choices.
"""
from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, get_args, get_origin, get_type_hints

import yaml

from pipeline.errors import ConfigError

__all__ = ["ConfigError", "param", "build", "check", "load_yaml", "merge"]

_MISSING = dataclasses.MISSING


def param(default: Any = _MISSING, *, ge=None, gt=None, le=None, lt=None, choices=None, doc: str = "",
          shared: str | None = None, default_from: str | None = None):
    """A dataclass field with validation metadata.

    ``shared="vehicle.service_s"``: in a params file the value is declared once, at that dotted key, and this key
    must not be written (:func:`build` with ``root`` fills it in). ``default_from="expert.planner.mu_obs"``: a
    null (or absent) value in a params file takes that key's value; a number keeps its own. Without a params file
    (the dataclass built in code) both keep the field's own default."""
    meta = {"ge": ge, "gt": gt, "le": le, "lt": lt, "choices": choices, "doc": doc, "shared": shared,
            "default_from": default_from}
    if isinstance(default, (list, dict, set)):
        raise TypeError("use a tuple default, dataclasses must stay frozen/hashable")
    return dataclasses.field(default=default, metadata=meta)


def _type_name(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in get_args(tp))
    if origin is tuple:
        args = get_args(tp)
        return f"list of {_type_name(args[0])}" if args else "list"
    if tp is type(None):
        return "null"
    return getattr(tp, "__name__", str(tp))


def _coerce(value: Any, tp: Any, key: str, root: Mapping[str, Any] | None = None) -> Any:
    origin = get_origin(tp)
    if origin is Literal:
        if value not in get_args(tp):
            raise ConfigError(f"{key}: got {value!r}, expected {_type_name(tp)}")
        return value
    if origin in (typing.Union, types.UnionType):
        args = get_args(tp)
        if value is None:
            if type(None) in args:
                return None
            raise ConfigError(f"{key}: got null, expected {_type_name(tp)}")
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, key, root)
            except ConfigError:  # try the next alternative
                pass
        raise ConfigError(f"{key}: got {value!r}, expected {_type_name(tp)}")
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: got {value!r}, expected {_type_name(tp)}")
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{key}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"{key}: got {len(value)} values, expected {len(args)}")
        return tuple(_coerce(v, a, f"{key}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError(f"{key}: got {value!r}, expected a mapping for section {tp.__name__}")
        return build(tp, value, key, require_all=True, root=root)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: got {value!r}, expected bool (true/false)")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: got {value!r}, expected int")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key}: got {value!r}, expected float")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: got {value!r}, expected str")
        return value
    raise ConfigError(f"{key}: unsupported config type {tp!r}")


def _check_range(value: Any, meta: Mapping, key: str) -> None:
    if value is None:
        return
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(f"{key}: got {value!r}, expected one of {list(choices)}")
    vals = value if isinstance(value, tuple) else (value,)
    for v in vals:
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            continue
        if v != v:  # NaN
            raise ConfigError(f"{key}: got NaN, expected a number")
        if meta.get("ge") is not None and not v >= meta["ge"]:
            raise ConfigError(f"{key}: got {v!r}, expected >= {meta['ge']}")
        if meta.get("gt") is not None and not v > meta["gt"]:
            raise ConfigError(f"{key}: got {v!r}, expected > {meta['gt']}")
        if meta.get("le") is not None and not v <= meta["le"]:
            raise ConfigError(f"{key}: got {v!r}, expected <= {meta['le']}")
        if meta.get("lt") is not None and not v < meta["lt"]:
            raise ConfigError(f"{key}: got {v!r}, expected < {meta['lt']}")


def lookup(root: Mapping[str, Any], dotted: str) -> Any:
    """The value at a dotted key of a params mapping (ConfigError when a part is missing)."""
    node: Any = root
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise ConfigError(f"{dotted}: missing key (another key is declared as it)")
        node = node[part]
    return node


def build(cls: type, data: Mapping[str, Any], where: str = "", *, require_all: bool = True,
          root: Mapping[str, Any] | None = None):
    """Build dataclass ``cls`` from a mapping, validating every key (dotted names in errors). ``root``: the whole
    params mapping, which ``shared`` and ``default_from`` fields (:func:`param`) read."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where or cls.__name__}: expected a mapping, got {type(data).__name__}")
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    prefix = f"{where}." if where else ""
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{prefix}{unknown[0]}: unknown key (known keys: {', '.join(sorted(fields))})")
    kwargs = {}
    for name, f in fields.items():
        key = prefix + name
        shared, default_from = f.metadata.get("shared"), f.metadata.get("default_from")
        if root is not None and shared:
            if name in data:
                raise ConfigError(f"{key}: declared once, at {shared} (remove it here)")
            kwargs[name] = _coerce(lookup(root, shared), hints[name], f"{key} (= {shared})")
            continue
        if root is not None and default_from and data.get(name) is None:
            kwargs[name] = _coerce(lookup(root, default_from), hints[name], f"{key} (= {default_from})")
            continue
        if name not in data:
            if require_all or (f.default is _MISSING and f.default_factory is _MISSING):
                raise ConfigError(f"{key}: missing key (expected {_type_name(hints[name])})")
            continue
        kwargs[name] = _coerce(data[name], hints[name], key, root)
    obj = cls.__new__(cls)
    try:
        cls.__init__(obj, **kwargs)
    except ConfigError as e:
        raise ConfigError(f"{prefix}{e}") from None
    return obj


def check(obj: Any) -> None:
    """Validate a constructed config dataclass (call from ``__post_init__``)."""
    hints = get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        tp = hints[f.name]
        coerced = _coerce(value, tp, f.name)
        if coerced is not value and not dataclasses.is_dataclass(tp):
            object.__setattr__(obj, f.name, coerced)
        _check_range(coerced, f.metadata, f.name)


_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)   # libyaml's parser: ~10x faster, the same safe types


def safe_yaml(text: str):
    """``yaml.safe_load`` with libyaml's parser when PyYAML has it (the constructor, and so every value, is the
    same): dvc.yaml and params.yaml are parsed by every stage process."""
    loader = _YAML_LOADER(text)         # what yaml.safe_load does, with the C parser
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def load_yaml(path: str | Path) -> dict:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ConfigError(f"{path}: cannot read parameter file ({e.strerror})") from None
    try:
        data = safe_yaml(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: malformed YAML ({e})") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at top level, got {type(data).__name__}")
    return data


def merge(base: Mapping, override: Mapping, where: str = "") -> dict:
    """Deep-merge ``override`` into ``base``; an override key absent from base is an error."""
    out = dict(base)
    for k, v in override.items():
        key = f"{where}.{k}" if where else str(k)
        if k not in base:
            raise ConfigError(f"{key}: unknown key in profile override")
        if isinstance(v, Mapping) and isinstance(base[k], Mapping):
            out[k] = merge(base[k], v, key)
        else:
            out[k] = v
    return out
