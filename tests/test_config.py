"""Tests of the shared config helpers (wtkit.config)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from wtkit.config import (
    check_device,
    check_range,
    check_value,
    dump_yaml,
    from_mapping,
    load_yaml_mapping,
    replace,
    to_mapping,
)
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


def test_load_yaml_refuses_bytes_that_are_not_utf8(tmp_path) -> None:
    latin1 = tmp_path / "latin1.yaml"
    latin1.write_bytes("name: café\n".encode("latin-1"))
    expected = r"^.*latin1\.yaml: not UTF-8 text \(byte 0xe9 at offset 9\); save it as UTF-8$"
    with pytest.raises(ConfigError, match=expected):
        load_yaml_mapping(latin1)
    with pytest.raises(ConfigError, match=r"^.*: is a folder, expected a YAML file$"):
        load_yaml_mapping(tmp_path)


def test_check_value_messages() -> None:
    expected = r"^num_images: 100000000000 is above 10000000 \(expected a value <= 10000000\)$"
    with pytest.raises(ConfigError, match=expected):
        check_value("num_images", 100_000_000_000, 1, 10_000_000)
    with pytest.raises(ConfigError, match=r"^conf: 2 is above 1 \(expected a value <= 1\)$"):
        check_value("conf", 2.0, 0.0, 1.0)
    cases = ((0.0, 1.0, "a number >= 0 and <= 1"), (1, None, "a number >= 1"), (None, None, "a number"))
    for lo, hi, expected in cases:
        with pytest.raises(ConfigError, match=rf"^eps: nan is not a number \(expected {expected}\)$"):
            check_value("eps", float("nan"), lo, hi)


def test_check_device_spelling() -> None:
    for ok in ("auto", "cpu", "cuda", "cuda:0", "cuda:12"):
        assert check_device("device", ok) == ok
    for bad in ("", "tpu", "gpu", "CUDA", "cuda:", "cuda:-1", "cuda:x", "cpu ", 0, None):
        with pytest.raises(ConfigError, match=r"^device: .* is not a device \(expected auto, cpu, cuda or cuda:N\)$"):
            check_device("device", bad)


def test_replace_validates() -> None:
    cfg = Outer()
    assert replace(cfg, count=7, name=None) == Outer(count=7)
    with pytest.raises(ConfigError, match="^count: expected an integer"):
        replace(cfg, count="x")
