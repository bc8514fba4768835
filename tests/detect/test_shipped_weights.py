"""The detectors shipped in weights/ load without executing code and name no path of the machine they were made on."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import REPO_ROOT

WEIGHTS = sorted((REPO_ROOT / "weights").glob("*.pt"))


def _strings(value):
    if isinstance(value, str):
        yield value
    elif isinstance(value, dict):
        for v in value.values():
            yield from _strings(v)
    elif isinstance(value, list | tuple):
        for v in value:
            yield from _strings(v)


def test_the_default_detector_ships():
    assert REPO_ROOT / "weights" / "wtkit-yolov5s-turbine.pt" in WEIGHTS


@pytest.mark.parametrize("path", WEIGHTS, ids=lambda p: p.name)
def test_shipped_detector_metadata(path: Path):
    pytest.importorskip("torch")
    from wtkit.detect.weights import load_checkpoint

    ckpt = load_checkpoint(path)
    assert ckpt["names"] == ["rotor", "blade", "tower"]
    assert ckpt["size"] == "s"
    strings = list(_strings({k: v for k, v in ckpt.items() if k != "model"}))
    assert strings, "the checkpoint records its training arguments"
    absolute = [s for s in strings if s.startswith(("/", "~")) or (len(s) > 2 and s[1] == ":" and s[2] in "\\/")]
    assert not absolute, f"{path.name}: machine paths in the metadata: {absolute}"
