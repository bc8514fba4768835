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


def test_the_real_tuned_detector_learned_the_photographs(tmp_path: Path):
    """The real-tuned detector was trained on WTA photographs, the demo's four among them: on those it
    scores well above the synthetic-only detector it started from (a wrong or stale file would not)."""
    pytest.importorskip("torch")
    from wtkit.data.real import ImportConfig, import_masks
    from wtkit.detect.settings import DetectorSettings
    from wtkit.eval.run import MapEvalConfig, run_map_eval

    demo = REPO_ROOT / "data" / "real-demo"
    import_masks(ImportConfig(images=demo / "images", masks=demo / "masks", out=tmp_path / "real"))
    scores = {}
    for name in ("wtkit-yolov5s-turbine", "wtkit-yolov5s-turbine-wta"):
        settings = DetectorSettings(str(REPO_ROOT / "weights" / f"{name}.pt"), imgsz=640, conf=0.001, iou=0.6,
                                    device="cpu")
        report = run_map_eval(MapEvalConfig(data=tmp_path / "real" / "data.yaml", split="val", detector=settings,
                                            batch=4))
        scores[name] = report.result.yolo.map50
    assert scores["wtkit-yolov5s-turbine-wta"] > scores["wtkit-yolov5s-turbine"] + 0.1
