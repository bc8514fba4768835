"""Atomic writes leave either the old file or the new one, never a partial file."""

from __future__ import annotations

import json

import pytest

from wtkit.fsio import atomic_write_bytes, atomic_write_json, is_temp_file


def test_atomic_write_creates_parents_and_replaces(tmp_path) -> None:
    target = tmp_path / "a" / "b" / "f.json"
    atomic_write_json(target, {"x": 1})
    atomic_write_json(target, {"x": 2})
    assert json.loads(target.read_text()) == {"x": 2}
    assert [p.name for p in target.parent.iterdir()] == ["f.json"]


def test_failed_write_keeps_old_file_and_no_temp(tmp_path) -> None:
    target = tmp_path / "f.bin"
    atomic_write_bytes(target, b"old")

    with pytest.raises(TypeError):
        atomic_write_bytes(target, 12345)  # type: ignore[arg-type]
    assert target.read_bytes() == b"old"
    assert not any(is_temp_file(p) for p in tmp_path.iterdir())
