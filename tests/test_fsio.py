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


def _dead_pid() -> int:
    """The id of a process that has exited (and been reaped)."""
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_remove_stale_temps_keeps_live_writers(tmp_path) -> None:
    import subprocess
    import sys
    import time

    from wtkit.fsio import atomic_open, remove_stale_temps

    weights = tmp_path / "weights"
    weights.mkdir()
    dead = weights / f".last.pt.{_dead_pid()}-3.tmp"  # a writer killed while saving last.pt
    mine_left = tmp_path / f".results.csv.{os.getpid()}-999999.tmp"  # this pid, not being written
    old_fallback = weights / ".best.pt.k2j3x9_q.tmp"
    new_fallback = weights / ".best.pt.a1b2c3d4.tmp"
    other = [tmp_path / "notes.tmp", tmp_path / ".hidden", weights / "last.pt"]
    for p in (dead, mine_left, old_fallback, new_fallback, *other):
        p.write_bytes(b"x" * 10)
    old = time.time() - 2 * fsio.STALE_TEMP_AGE_S
    os.utime(old_fallback, (old, old))
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live = weights / f".last.pt.{sleeper.pid}-0.tmp"  # another process writing right now
        live.write_bytes(b"partial")
        assert remove_stale_temps(weights) == sorted([dead, old_fallback])  # not recursive: top folder only
        assert mine_left.exists()
        with atomic_open(tmp_path / "weights" / "f.bin") as fh:  # this process writing a temporary now
            fh.write(b"abc")
            writing = [p for p in weights.iterdir() if p.name.startswith(".f.bin.")]
            assert len(writing) == 1
            assert remove_stale_temps(tmp_path, recursive=True) == [mine_left]
            assert writing[0].exists()
        assert (weights / "f.bin").read_bytes() == b"abc"
        assert live.read_bytes() == b"partial" and new_fallback.exists()
        assert all(p.exists() for p in other)
    finally:
        sleeper.kill()
        sleeper.wait()
    assert remove_stale_temps(weights) == [live]  # its writer is gone now
    assert remove_stale_temps(tmp_path / "missing") == []


def test_train_detector_removes_stale_temps_of_its_run_folder(tmp_path) -> None:
    import cv2
    import numpy as np

    from wtkit.training.config import TrainConfig
    from wtkit.training.engine import _Trainer

    for i in range(4):
        img = tmp_path / "ds" / "images" / "train" / f"{i}.jpg"
        img.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(img), np.random.default_rng(i).integers(0, 255, (48, 64, 3), dtype=np.uint8))
        lbl = tmp_path / "ds" / "labels" / "train" / f"{i}.txt"
        lbl.parent.mkdir(parents=True, exist_ok=True)
        lbl.write_text("0 0.5 0.5 0.3 0.3\n")
    (tmp_path / "data.yaml").write_text(f"path: {tmp_path / 'ds'}\ntrain: images/train\nval: images/train\n"
                                        "names: [rotor]\n")
    weights = tmp_path / "runs" / "t" / "weights"
    weights.mkdir(parents=True)
    stale = weights / f".last.pt.{_dead_pid()}-0.tmp"  # 36 MB in real life: a kill -9 while saving last.pt
    stale.write_bytes(b"partial checkpoint")
    cfg = TrainConfig(data=str(tmp_path / "data.yaml"), weights="scratch", cfg="yolov5n", epochs=1, imgsz=64, batch=2,
                      freeze=0, device="cpu", workers=0, project=str(tmp_path / "runs"), name="t", exist_ok=True,
                      plots=False, tensorboard=False)
    trainer = _Trainer(cfg, None)
    assert trainer.run_dir == tmp_path / "runs" / "t" and not stale.exists()


def test_train_policy_removes_stale_temps_of_its_run_folder(tmp_path, monkeypatch) -> None:
    from wtkit.rl.train import TrainConfig, train_policy

    run = tmp_path / "runs" / "p"
    (run / "checkpoints").mkdir(parents=True)
    stale = run / "checkpoints" / f".rl_model_250_steps.zip.{_dead_pid()}-1.tmp"
    stale.write_bytes(b"partial")
    cleaned = []

    class Stop(Exception):
        pass

    def spy(folder, recursive=False, **kw):
        cleaned.append(fsio_remove(folder, recursive=recursive, **kw))
        raise Stop  # the run itself is not needed

    fsio_remove = fsio.remove_stale_temps
    monkeypatch.setattr(fsio, "remove_stale_temps", spy)
    with pytest.raises(Stop):
        train_policy(TrainConfig(steps=10, perception="oracle", project=str(tmp_path / "runs"), name="p"))
    assert cleaned == [[stale]] and not stale.exists()


def test_next_run_dir_numbers_after_existing_runs(tmp_path):
    from wtkit.fsio import next_run_dir

    assert next_run_dir(tmp_path, "exp") == tmp_path / "exp"
    (tmp_path / "exp").mkdir()
    assert next_run_dir(tmp_path, "exp") == tmp_path / "exp2"
    assert next_run_dir(tmp_path, "exp", exist_ok=True) == tmp_path / "exp"
    (tmp_path / "exp2").mkdir()
    (tmp_path / "exp4").mkdir()
    assert next_run_dir(tmp_path, "exp") == tmp_path / "exp3"
    assert not (tmp_path / "exp3").exists()  # nothing is created


def test_check_run_name_refuses_paths(tmp_path):
    import pytest

    from wtkit.errors import ConfigError
    from wtkit.fsio import check_run_name

    assert check_run_name("a.b-c_1") == "a.b-c_1"
    for bad in ("..", ".", "a/b", "", "x y"):
        with pytest.raises(ConfigError, match="name:"):
            check_run_name(bad)
