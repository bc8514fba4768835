"""Tests of the shared config helpers (wtkit.config)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from wtkit.config import check_range, dump_yaml, from_mapping, load_yaml_mapping, replace, to_mapping
from wtkit.errors import ConfigError


@dataclass(frozen=True)
class Inner:
    size: tuple[float, float] = (1.0, 2.0)

    def __post_init__(self) -> None:
        check_range("size", self.size, lo=0.0)


@dataclass(frozen=True)
class Outer:
    name: str = "a"
    count: int = 3
    mode: Literal["x", "y"] = "x"
    inner: Inner = field(default_factory=Inner)


def test_from_mapping_coerces_and_nests() -> None:
    cfg = from_mapping(Outer, {"count": 5.0, "inner": {"size": [0, 4]}})
    assert cfg == Outer(count=5, inner=Inner(size=(0.0, 4.0)))
    assert isinstance(cfg.inner.size[0], float)


def test_unknown_key_names_field_and_choices() -> None:
    expected = r"^colour: unknown config key \(expected one of: count, inner, mode, name\)$"
    with pytest.raises(ConfigError, match=expected):
        from_mapping(Outer, {"colour": 1})
    with pytest.raises(ConfigError, match=r"^inner\.sise: unknown config key"):
        from_mapping(Outer, {"inner": {"sise": [1, 2]}})


def test_bad_values_name_the_field() -> None:
    with pytest.raises(ConfigError, match=r"^count: expected an integer, got 'many'$"):
        from_mapping(Outer, {"count": "many"})
    with pytest.raises(ConfigError, match=r"^mode: expected one of 'x', 'y', got 'z'$"):
        from_mapping(Outer, {"mode": "z"})
    with pytest.raises(ConfigError, match=r"^inner\.size: min 5 > max 1 \(expected \[min, max\] with min <= max\)$"):
        from_mapping(Outer, {"inner": {"size": [5, 1]}})
    with pytest.raises(ConfigError, match=r"^inner\.size: -1 is below 0"):
        from_mapping(Outer, {"inner": {"size": [-1, 1]}})


def test_yaml_round_trip(tmp_path) -> None:
    cfg = Outer(name="b", inner=Inner(size=(0.5, 0.75)))
    path = tmp_path / "c.yaml"
    path.write_text(dump_yaml(cfg))
    assert from_mapping(Outer, load_yaml_mapping(path)) == cfg
    assert to_mapping(cfg)["inner"] == {"size": [0.5, 0.75]}


def test_load_yaml_errors(tmp_path) -> None:
    with pytest.raises(ConfigError, match="file not found"):
        load_yaml_mapping(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: expected a mapping of config keys, got list"):
        load_yaml_mapping(bad)
    broken = tmp_path / "broken.yaml"
    broken.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match=r"broken\.yaml:\d+: invalid YAML"):
        load_yaml_mapping(broken)


def test_replace_validates() -> None:
    cfg = Outer()
    assert replace(cfg, count=7, name=None) == Outer(count=7)
    with pytest.raises(ConfigError, match="^count: expected an integer"):
        replace(cfg, count="x")
