"""Typed configuration helpers shared by every stage.

Configs are frozen dataclasses with typed defaults. A YAML file is a mapping onto the fields
(nested dataclass fields take nested mappings). Unknown keys and bad values raise
:class:`~wtkit.errors.ConfigError` with a message that names the field and what is expected.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

from wtkit.errors import ConfigError

T = TypeVar("T")


def load_yaml_mapping(path: str | Path) -> dict[str, Any]:
    """Read a YAML file that must hold a mapping (an empty file is an empty mapping)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a folder, expected a YAML file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}); save it as UTF-8"
        ) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path}{where}: invalid YAML ({getattr(exc, 'problem', exc)})") from None
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: expected a mapping of config keys, got {type(data).__name__}")
    return dict(data)


def _coerce(value: Any, tp: Any, field: str) -> Any:
    """Coerce a YAML value to the annotated type (ints to floats, lists to tuples, nested dataclasses)."""
    origin = typing.get_origin(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg, field)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if errors else f"{field}: invalid value {value!r}")
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError(f"{field}: expected a mapping, got {value!r}")
        return from_mapping(tp, value, prefix=f"{field}.")
    if origin is typing.Literal:
        choices = typing.get_args(tp)
        if value not in choices:
            raise ConfigError(f"{field}: expected one of {', '.join(map(repr, choices))}, got {value!r}")
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{field}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{field}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{field}: expected a list of {len(args)} values, got {list(value)!r}")
        return tuple(_coerce(v, a, f"{field}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
    if origin in (list, dict) or tp in (list, dict):
        want = origin or tp
        if not isinstance(value, want):
            raise ConfigError(f"{field}: expected a {want.__name__}, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{field}: expected a number, got {value!r}")
        if not math.isfinite(float(value)):
            raise ConfigError(f"{field}: expected a finite number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"{field}: expected an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{field}: expected true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{field}: expected a string, got {value!r}")
        return value
    return value


def from_mapping(cls: type[T], mapping: Mapping[str, Any], prefix: str = "") -> T:
    """Build the frozen dataclass ``cls`` from ``mapping``; unknown keys are errors.

    Args:
        cls: a dataclass type whose fields have type annotations.
        mapping: values by field name; missing fields keep their defaults.
        prefix: prepended to field names in error messages (for nested configs).
    """
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = [k for k in mapping if k not in fields]
    if unknown:
        raise ConfigError(
            f"{prefix}{unknown[0]}: unknown config key (expected one of: {', '.join(sorted(fields))})"
        )
    kwargs = {k: _coerce(v, hints[k], f"{prefix}{k}") for k, v in mapping.items()}
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        if prefix and not str(exc).startswith(prefix):
            raise ConfigError(f"{prefix}{exc}") from None
        raise


def replace(obj: T, **changes: Any) -> T:
    """``dataclasses.replace`` that coerces and validates the changed fields like ``from_mapping``."""
    merged = {**to_mapping(obj, shallow=True), **{k: v for k, v in changes.items() if v is not None}}
    return from_mapping(type(obj), merged)


def to_mapping(obj: Any, shallow: bool = False) -> Any:
    """Turn a (nested) config dataclass into plain YAML/JSON-friendly data (tuples become lists)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        if shallow:
            return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj) if f.init}
        return {f.name: to_mapping(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
    if isinstance(obj, (list, tuple)):
        return [to_mapping(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_mapping(v) for k, v in obj.items()}
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dump_yaml(obj: Any) -> str:
    """YAML text of a config (dataclass or mapping), keys in declaration order."""
    return yaml.safe_dump(to_mapping(obj), sort_keys=False, default_flow_style=None)


def check_range(field: str, value: tuple[float, float], lo: float | None = None, hi: float | None = None) -> None:
    """Validate a ``(min, max)`` range: min <= max and both inside ``[lo, hi]`` when given."""
    vmin, vmax = value
    if vmin > vmax:
        raise ConfigError(f"{field}: min {vmin:g} > max {vmax:g} (expected [min, max] with min <= max)")
    if lo is not None and vmin < lo:
        raise ConfigError(f"{field}: {vmin:g} is below {lo:g} (expected values >= {lo:g})")
    if hi is not None and vmax > hi:
        raise ConfigError(f"{field}: {vmax:g} is above {hi:g} (expected values <= {hi:g})")


def _num(value: float) -> str:
    """A number as a message shows it: integers in full (``100000000000``), floats with ``:g``."""
    return str(value) if isinstance(value, int) else f"{value:g}"


def check_value(field: str, value: float, lo: float | None = None, hi: float | None = None) -> None:
    """Validate a scalar inside ``[lo, hi]`` (either bound optional); NaN is never inside."""
    if isinstance(value, float) and math.isnan(value):
        bounds = [f">= {_num(lo)}"] if lo is not None else []
        bounds += [f"<= {_num(hi)}"] if hi is not None else []
        expected = " ".join(["a number", " and ".join(bounds)]) if bounds else "a number"
        raise ConfigError(f"{field}: nan is not a number (expected {expected})")
    if lo is not None and value < lo:
        raise ConfigError(f"{field}: {_num(value)} is below {_num(lo)} (expected a value >= {_num(lo)})")
    if hi is not None and value > hi:
        raise ConfigError(f"{field}: {_num(value)} is above {_num(hi)} (expected a value <= {_num(hi)})")


DEVICES = "auto, cpu, cuda or cuda:N"
"""The device names every command and config accepts (``--device``)."""

_DEVICE_RE = re.compile(r"auto|cpu|cuda(:\d+)?")


def check_device(field: str, value: object) -> str:
    """Validate the spelling of a device name (``auto``, ``cpu``, ``cuda``, ``cuda:N``); CUDA is not queried.

    :func:`wtkit.detect.weights.select_device` resolves a checked name to a ``torch.device``.

    Returns:
        ``value`` unchanged.
    """
    if not isinstance(value, str) or not _DEVICE_RE.fullmatch(value):
        raise ConfigError(f"{field}: {value!r} is not a device (expected {DEVICES})")
    return value
