"""Letterbox, box mapping, NMS, the Detector and `wtkit detect`."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from conftest import calibrated_yolo
from typer.testing import CliRunner

from wtkit.cli import app
from wtkit.detect import Detector, letterbox, nms, save_checkpoint, scale_boxes
from wtkit.detect.boxes import box_iou, letterbox_target, xywh2xyxy, xyxy2xywh
from wtkit.detect.infer import Detections, to_rgb
from wtkit.detect.model import YOLOv5
from wtkit.errors import ConfigError, DataError

# ----------------------------------------------------------------------------- letterbox


@pytest.mark.parametrize(
    ("shape", "imgsz", "resized", "new_shape", "pad"),
    [
        ((240, 320), 320, (240, 320), (256, 320), (0, 8)),  # 16 px of padding split 8 / 8
        ((100, 50), 160, (160, 80), (160, 96), (8, 0)),  # upscaled ×1.6
        ((480, 640), 320, (240, 320), (256, 320), (0, 8)),
        ((333, 500), 320, (213, 320), (224, 320), (0, 5)),  # 11 px: 5 top, 6 bottom
    ],
)
def test_letterbox_shapes(shape, imgsz, resized, new_shape, pad) -> None:
    img = np.full((*shape, 3), 7, np.uint8)
    out, info = letterbox(img, imgsz, stride=32)
    assert out.shape == (*new_shape, 3)
    assert info.resized == resized and info.new_shape == new_shape and info.pad == pad
    left, top = pad
    assert (out[:top] == 114).all() and (out[top + resized[0]:] == 114).all()
    assert (out[:, :left] == 114).all() and (out[:, left + resized[1]:] == 114).all()
    assert (out[top:top + resized[0], left:left + resized[1]] == 7).all()


def test_letterbox_fixed_target_and_batch_target() -> None:
    assert letterbox_target([(240, 320), (120, 320)], 320) == (256, 320)
    assert letterbox_target([(240, 320), (100, 50)], 320) == (320, 320)  # the second fits as 320×160
    assert letterbox_target([(240, 320)], 320, auto=False) == (320, 320)
    out, info = letterbox(np.zeros((240, 320, 3), np.uint8), 320, target=(320, 320))
    assert out.shape == (320, 320, 3) and info.pad == (0, 40)


def test_letterbox_then_scale_back_round_trips() -> None:
    shape = (333, 500)
    _, info = letterbox(np.zeros((*shape, 3), np.uint8), 320)
    boxes = np.array([[10.0, 20.0, 110.0, 220.0], [0.0, 0.0, 500.0, 333.0], [250.5, 100.25, 260.0, 101.0]])
    rx, ry = info.ratio
    boxed = boxes.copy()
    boxed[:, [0, 2]] = boxes[:, [0, 2]] * rx + info.pad[0]
    boxed[:, [1, 3]] = boxes[:, [1, 3]] * ry + info.pad[1]
    np.testing.assert_allclose(scale_boxes(boxed, info), boxes, atol=1e-9)
    back = scale_boxes(torch.tensor(boxed), info)
    np.testing.assert_allclose(back.numpy(), boxes, atol=1e-9)
    # outside the content is clipped to the image
    clipped = scale_boxes(np.array([[-50.0, -50.0, 1000.0, 1000.0]]), info)
    np.testing.assert_allclose(clipped, [[0, 0, 500, 333]])


def test_box_conversions_and_iou() -> None:
    xywh = np.array([[50.0, 40.0, 20.0, 10.0]])
    np.testing.assert_allclose(xywh2xyxy(xywh), [[40, 35, 60, 45]])
    np.testing.assert_allclose(xyxy2xywh(xywh2xyxy(xywh)), xywh)
    torch.testing.assert_close(xywh2xyxy(torch.tensor(xywh)), torch.tensor([[40.0, 35, 60, 45]], dtype=torch.float64))
    # two 10×10 squares overlapping by 5×10: IoU = 50 / 150
    np.testing.assert_allclose(box_iou(np.array([[0, 0, 10, 10]]), np.array([[5, 0, 15, 10]])), [[1 / 3]])


# ----------------------------------------------------------------------------- NMS


def _row(cx, cy, w, h, obj, *cls):
    return [cx, cy, w, h, obj, *cls]


def test_nms_hand_made_case() -> None:
    pred = torch.tensor(
        [
            [
                _row(50, 50, 20, 20, 0.9, 0.9, 0.1),  # A: class 0, conf 0.81
                _row(52, 50, 20, 20, 0.8, 0.9, 0.1),  # B: overlaps A (IoU 0.82), class 0, conf 0.72 → suppressed
                _row(52, 50, 20, 20, 0.8, 0.1, 0.7),  # C: same place, class 1, conf 0.56 → kept (other class)
                _row(150, 50, 20, 20, 0.2, 1.0, 1.0),  # D: objectness 0.2 <= 0.25 → not a candidate
                _row(150, 150, 10, 10, 0.5, 0.4, 0.3),  # E: conf 0.2 <= 0.25 → dropped
            ]
        ]
    )
    (out,) = nms(pred, conf_thres=0.25, iou_thres=0.45)
    expect = torch.tensor([[40, 40, 60, 60, 0.81, 0], [42, 40, 62, 60, 0.56, 1]])
    torch.testing.assert_close(out, expect)
    (agnostic,) = nms(pred, 0.25, 0.45, agnostic=True)
    torch.testing.assert_close(agnostic, expect[:1])
    (multi,) = nms(pred, 0.25, 0.45, multi_label=True)  # A as class 1 (0.09) stays below the threshold
    torch.testing.assert_close(multi, expect)
    (low,) = nms(pred, 0.05, 0.45, multi_label=True)  # now A-class-1 (0.09) and E both classes appear
    assert low.shape[0] == 6 and torch.all(low[:-1, 4] >= low[1:, 4])
    (only1,) = nms(pred, 0.25, 0.45, classes=[1])
    torch.testing.assert_close(only1, expect[1:])
    (top1,) = nms(pred, 0.25, 0.45, max_det=1)
    torch.testing.assert_close(top1, expect[:1])


def test_nms_batch_and_empty() -> None:
    pred = torch.zeros(3, 10, 7)
    pred[1, 0] = torch.tensor(_row(10, 10, 4, 4, 0.9, 0.9, 0.0))
    out = nms(pred)
    assert [o.shape for o in out] == [(0, 6), (1, 6), (0, 6)]
    with pytest.raises(ConfigError, match="conf_thres"):
        nms(pred, conf_thres=1.5)


# ----------------------------------------------------------------------------- Detector


@pytest.fixture(scope="module")
def tiny_model() -> YOLOv5:
    """A random model with calibrated BatchNorm statistics, so its outputs depend on the image."""
    return calibrated_yolo("n", 2, ["blade", "hub"], head_scale=0.2)


@pytest.fixture(scope="module")
def tiny_ckpt(tiny_model: YOLOv5, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("w") / "tiny.pt"
    return save_checkpoint(path, tiny_model, names=tiny_model.names, imgsz=96, half=False)


def _image(h: int, w: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng([seed, h, w])
    img = np.zeros((h, w, 3), np.uint8)
    img[:] = rng.integers(0, 255, 3, dtype=np.uint8)
    cv2.rectangle(img, (w // 4, h // 4), (w // 2, h // 2), (255, 255, 255), -1)
    return img


def test_input_formats_normalise_to_the_same_rgb() -> None:
    gray = np.arange(12, dtype=np.uint8).reshape(3, 4) * 20
    assert to_rgb(gray).shape == (3, 4, 3) and (to_rgb(gray)[..., 1] == gray).all()
    assert (to_rgb(gray[..., None]) == to_rgb(gray)).all()
    bgr = _image(8, 6)
    rgb = bgr[..., ::-1]
    assert (to_rgb(bgr, "bgr") == rgb).all() and (to_rgb(rgb, "rgb") == rgb).all()
    bgra = np.dstack([bgr, np.full(bgr.shape[:2], 9, np.uint8)])
    assert (to_rgb(bgra) == rgb).all()
    wide = bgr.astype(np.uint16) * 257  # 16-bit with the same content
    np.testing.assert_allclose(to_rgb(wide), rgb / 255.0, atol=1e-6)
    with pytest.raises(DataError, match="dtype"):
        to_rgb(bgr.astype(np.int32))
    with pytest.raises(DataError, match="channels"):
        to_rgb(np.zeros((4, 4, 2), np.uint8))


def test_detector_matches_the_manual_pipeline(tiny_ckpt: Path, tiny_model: YOLOv5) -> None:
    det = Detector(tiny_ckpt, imgsz=96, conf=0.3, device="cpu")
    img = _image(60, 90)
    (res,) = det.predict(img)
    boxed, info = letterbox(img[..., ::-1].copy(), 96)
    x = torch.from_numpy(boxed).permute(2, 0, 1)[None].float() / 255
    with torch.no_grad():
        (ref,) = nms(tiny_model(x)[0], 0.3, 0.45)
    assert len(res) == ref.shape[0] > 0
    np.testing.assert_allclose(res.xyxy, scale_boxes(ref[:, :4], info).numpy(), atol=1e-3)
    np.testing.assert_allclose(res.conf, ref[:, 4].numpy(), atol=1e-5)
    assert res.cls.dtype == np.int64 and res.xyxy.dtype == np.float32 and res.image_shape == (60, 90)
    assert (res.xyxy[:, [0, 2]] <= 90).all() and (res.xyxy[:, [1, 3]] <= 60).all() and (res.xyxy >= 0).all()
    assert set(res.class_names) <= {"blade", "hub"}


def test_compiled_detector_matches_eager(tiny_ckpt: Path) -> None:
    eager = Detector(tiny_ckpt, imgsz=96, conf=0.3, device="cpu")
    fast = Detector(tiny_ckpt, imgsz=96, conf=0.3, device="cpu", compile=True)
    img = _image(60, 90)
    (ref,), (got,) = eager.predict(img), fast.predict(img)
    assert fast.compiled, "torch.compile fell back to eager on this machine"
    assert len(got) == len(ref) > 0
    np.testing.assert_allclose(got.xyxy, ref.xyxy, atol=1e-2)
    np.testing.assert_allclose(got.conf, ref.conf, atol=1e-4)


def test_failed_compilation_warns_and_runs_eagerly(
    tiny_ckpt: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    def broken_compile(model, **kwargs):
        def run(x):
            raise RuntimeError("no C++ compiler found\nmore detail")

        return run

    monkeypatch.setattr(torch, "compile", broken_compile)
    det = Detector(tiny_ckpt, imgsz=96, conf=0.3, device="cpu", compile=True)
    ref = Detector(tiny_ckpt, imgsz=96, conf=0.3, device="cpu")
    img = _image(60, 90)
    with caplog.at_level("WARNING"):
        (got,) = det.predict(img)
    assert not det.compiled
    assert "torch.compile failed (no C++ compiler found); running the detector eagerly" in caplog.text
    np.testing.assert_allclose(got.xyxy, ref.predict(img)[0].xyxy, atol=1e-5)
    with pytest.raises(ConfigError, match="compile: needs weights the Detector loads itself"):
        Detector(YOLOv5("n", nc=2), compile=True)


def test_detector_batches_and_formats_agree(tiny_ckpt: Path) -> None:
    det = Detector(tiny_ckpt, imgsz=96, conf=0.3, device="cpu")
    a, b, c = _image(60, 90, 1), _image(60, 90, 2), _image(90, 40, 3)
    single = [det.predict(a)[0], det.predict(b)[0]]
    batched = det.predict([a, b], batch_size=2)
    for s, m in zip(single, batched, strict=True):
        assert len(s) == len(m) > 0
        np.testing.assert_allclose(s.xyxy, m.xyxy, atol=1e-2)
        np.testing.assert_allclose(s.conf, m.conf, atol=1e-4)
    mixed = det.predict([a, c], batch_size=2)  # different shapes share one padded batch shape
    assert [r.image_shape for r in mixed] == [(60, 90), (90, 40)]
    assert (mixed[1].xyxy[:, [0, 2]] <= 40).all() and (mixed[1].xyxy[:, [1, 3]] <= 90).all()
    rgb = det.predict(a[..., ::-1].copy(), channels="rgb")[0]
    np.testing.assert_allclose(rgb.xyxy, single[0].xyxy, atol=1e-4)
    bgra = det.predict(np.dstack([a, np.zeros(a.shape[:2], np.uint8)]))[0]
    np.testing.assert_allclose(bgra.xyxy, single[0].xyxy, atol=1e-4)


def test_detector_reads_files_and_restores_train_mode(tiny_model: YOLOv5, tmp_path: Path) -> None:
    path = tmp_path / "gray16.png"
    cv2.imwrite(str(path), (cv2.cvtColor(_image(64, 64), cv2.COLOR_BGR2GRAY).astype(np.uint16) * 257))
    tiny_model.train()
    try:
        stats = tiny_model.model[0].bn.running_mean.clone()
        det = Detector(tiny_model, imgsz=64, conf=0.3)
        (res,) = det.predict([path])
        assert tiny_model.training and torch.equal(stats, tiny_model.model[0].bn.running_mean)
        assert res.source == str(path) and res.image_shape == (64, 64)
    finally:
        tiny_model.eval()
    with pytest.raises(DataError, match="nope.png"):
        det.predict(tmp_path / "nope.png")


def test_detections_exports() -> None:
    d = Detections(
        xyxy=np.array([[10, 20, 30, 60]], np.float32), conf=np.array([0.5], np.float32),
        cls=np.array([1]), names=("blade", "hub"), image_shape=(100, 200),
    )
    assert d.to_coco("img7") == [{"image_id": "img7", "category_id": 1, "bbox": [10.0, 20.0, 20.0, 40.0],
                                  "score": 0.5}]
    assert d.to_yolo_lines() == ["1 0.100000 0.400000 0.100000 0.400000"]
    assert d.class_names == ["hub"] and len(d) == 1


def test_detector_rejects_bad_settings(tiny_model: YOLOv5) -> None:
    with pytest.raises(ConfigError, match="conf"):
        Detector(tiny_model, conf=2.0)
    assert Detector(tiny_model, imgsz=100).imgsz == 128  # rounded up to the stride


# ----------------------------------------------------------------------------- CLI


def test_cli_detect_folder_with_bad_file(tiny_ckpt: Path, tmp_path: Path) -> None:
    src = tmp_path / "imgs"
    src.mkdir()
    cv2.imwrite(str(src / "a.jpg"), _image(60, 90, 3))
    cv2.imwrite(str(src / "b.png"), _image(70, 50, 4))
    (src / "broken.jpg").write_bytes(b"not an image")
    (src / "notes.txt").write_text("ignored")
    out = tmp_path / "out"
    result = CliRunner().invoke(
        app, ["detect", str(src), "--weights", str(tiny_ckpt), "--imgsz", "96", "--conf", "0.3", "--out", str(out),
              "--save-txt", "--save-json", "--device", "cpu"],
    )
    assert result.exit_code == 0, result.output
    assert "2 images" in result.output and "skipped 1" in result.output
    assert sorted(p.name for p in out.iterdir()) == ["a.jpg", "b.png", "labels", "predictions.json"]
    assert cv2.imread(str(out / "a.jpg")).shape == (60, 90, 3)
    rows = json.loads((out / "predictions.json").read_text())
    assert {r["image_id"] for r in rows} == {"a", "b"} and all(len(r["bbox"]) == 4 for r in rows)
    txt = (out / "labels" / "a.txt").read_text().splitlines()
    assert len(txt) == sum(r["image_id"] == "a" for r in rows) > 0
    assert all(len(line.split()) == 5 and 0 <= float(line.split()[1]) <= 1 for line in txt)


def test_cli_detect_video(tiny_ckpt: Path, tmp_path: Path) -> None:
    video = tmp_path / "clip.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 5, (64, 48))
    for i in range(3):
        writer.write(_image(48, 64, i))
    writer.release()
    out = tmp_path / "out"
    result = CliRunner().invoke(
        app, ["detect", str(video), "-w", str(tiny_ckpt), "--imgsz", "64", "--conf", "0.3", "--out", str(out),
              "--save-json"],
    )
    assert result.exit_code == 0, result.output
    assert (out / "clip.mp4").is_file()
    cap = cv2.VideoCapture(str(out / "clip.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 3
    cap.release()
    ids = {r["image_id"] for r in json.loads((out / "predictions.json").read_text())}
    assert ids <= {"clip_0", "clip_1", "clip_2"}


def test_cli_detect_errors_are_one_line(tmp_path: Path) -> None:
    img = tmp_path / "a.png"
    cv2.imwrite(str(img), _image(32, 32))
    result = CliRunner().invoke(app, ["detect", str(img), "--weights", str(tmp_path / "missing.pt")])
    assert result.exit_code == 2 and "missing.pt" in result.output
    result = CliRunner().invoke(app, ["detect", str(tmp_path / "none*"), "--weights", "x.pt"])
    assert result.exit_code == 2 and "source" in result.output
    result = CliRunner().invoke(app, ["detect", str(img), "--weights", "x.pt", "--conf", "3"])
    assert result.exit_code == 2 and "conf" in result.output
