"""DetectorSettings: the detector's inference settings, checked once, and the Detector built from them."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest
from conftest import calibrated_yolo

from wtkit.detect import Detector, save_checkpoint
from wtkit.detect.settings import DetectorSettings
from wtkit.errors import ConfigError


def test_defaults_are_the_detectors_and_bad_values_are_named() -> None:
    params = inspect.signature(Detector.__init__).parameters
    s = DetectorSettings("w.pt")
    for name in ("imgsz", "conf", "iou", "max_det", "device", "compile"):
        assert getattr(s, name) == params[name].default, name
    assert DetectorSettings(Path("a") / "w.pt").weights == str(Path("a") / "w.pt")
    for kwargs, field in (({"imgsz": 16}, "imgsz"), ({"conf": 1.5}, "conf"), ({"iou": -0.1}, "iou"),
                          ({"max_det": 0}, "max_det"), ({"device": "tpu"}, "device"), ({"threads": 0}, "threads")):
        with pytest.raises(ConfigError, match=field):
            DetectorSettings("w.pt", **kwargs)


def test_build_makes_the_detector_of_the_settings(tmp_path: Path) -> None:
    model = calibrated_yolo("n", 2, ["rotor", "blade"], head_scale=0.2)
    ckpt = save_checkpoint(tmp_path / "w.pt", model, names=model.names, imgsz=96, half=False)
    det = DetectorSettings(str(ckpt), imgsz=100, conf=0.3, iou=0.5, max_det=7, device="cpu").build(multi_label=True)
    assert (det.imgsz, det.conf, det.iou, det.max_det, det.multi_label) == (128, 0.3, 0.5, 7, True)
    assert str(det.device) == "cpu" and list(det.names) == ["rotor", "blade"]


def test_detect_eval_and_environment_hold_the_settings() -> None:
    from wtkit.detect.run import DetectConfig
    from wtkit.eval.run import MapEvalConfig
    from wtkit.rl.config import EnvConfig

    s = DetectorSettings("w.pt", imgsz=320)
    assert DetectConfig(source="x.jpg", detector=s).detector is s
    assert MapEvalConfig(data=Path("d.yaml"), detector=s).detector is s
    env = EnvConfig(detector_imgsz=256, detector_conf=0.3, track_conf=0.1, detector_device="cpu")
    got = env.detector_settings("w.pt")
    assert (got.weights, got.imgsz, got.conf, got.device) == ("w.pt", 256, 0.1, "cpu")  # the tracker's confidence
    assert EnvConfig(track_target=False, detector_conf=0.3).detector_settings("w.pt").conf == 0.3
