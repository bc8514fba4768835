"""Atomic writes leave either the old file or the new one, never a partial file."""

from __future__ import annotations

import json
import os

import pytest

import wtkit.fsio as fsio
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


def test_atomic_write_has_plain_open_permissions(tmp_path) -> None:
    plain = tmp_path / "plain.bin"
    plain.write_bytes(b"x")
    target = atomic_write_bytes(tmp_path / "atomic.bin", b"x" * 100_000)
    assert target.read_bytes() == b"x" * 100_000
    assert os.stat(target).st_mode == os.stat(plain).st_mode


def test_stale_temp_name_falls_back(tmp_path, monkeypatch) -> None:
    # a temporary file left by an earlier process with this pid and counter value
    monkeypatch.setattr(fsio, "_TMP_COUNTER", iter([7, 8]))
    stale = tmp_path / f".f.bin.{os.getpid()}-7.tmp"
    stale.write_bytes(b"stale")
    atomic_write_bytes(tmp_path / "f.bin", b"new")
    assert (tmp_path / "f.bin").read_bytes() == b"new"
    assert stale.read_bytes() == b"stale"  # left for the caller's clean-up, not overwritten
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["f.bin", stale.name])
