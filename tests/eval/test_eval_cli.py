"""`wtkit eval --map` end to end on a tiny YOLO dataset written in tmp_path."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from wtkit.cli import app
from wtkit.data.yolo import load_data_yaml
from wtkit.eval import GroundTruth
from wtkit.eval.run import predict_split

runner = CliRunner()


def _dataset(root: Path, n: int = 4) -> Path:
    """``n`` 96x64 images with one rotor (class 0) each and a tower (class 1) in odd images."""
    rng = np.random.default_rng(0)
    for i in range(n):
        img = rng.integers(0, 255, (64, 96, 3), dtype=np.uint8)
        (root / "images" / "val").mkdir(parents=True, exist_ok=True)
        (root / "labels" / "val").mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(root / "images" / "val" / f"{i:06d}.jpg"), img)
        rows = ["0 0.5 0.5 0.25 0.5"] + (["1 0.2 0.7 0.1 0.4"] if i % 2 else [])
        (root / "labels" / "val" / f"{i:06d}.txt").write_text("\n".join(rows) + "\n")
    (root / "data.yaml").write_text(f"path: {root}\nval: images/val\nnames: [rotor, tower]\n")
    return root / "data.yaml"


def _predictions(path: Path, n: int = 4) -> Path:
    dets = []
    for i in range(n):
        dets.append({"image_id": f"{i:06d}", "category_id": 0, "bbox": [36, 16, 24, 32], "score": 0.9})
        dets.append({"image_id": i, "category_id": 1, "bbox": [70, 2, 20, 20], "score": 0.4})  # false positive
    path.write_text(json.dumps(dets))
    return path


def test_predictions_table_json_plots_and_saved_predictions(tmp_path: Path) -> None:
    data = _dataset(tmp_path / "ds")
    preds = _predictions(tmp_path / "p.json")
    out = tmp_path / "out"
    args = [
        "eval",
        "--map",
        "--data",
        str(data),
        "--predictions",
        str(preds),
        "--json-out",
        str(out / "m.json"),
        "--plots",
        str(out / "plots"),
        "--save-predictions",
        str(out / "saved.json"),
    ]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    for text in ("Class", "Instances", "mAP50-95", "rotor", "tower", "Average Precision  (AP) @[ IoU=0.50:0.95"):
        assert text in result.output
    report = json.loads((out / "m.json").read_text())
    assert report["protocol"] == "coco+yolo" and report["images"] == 4 and report["instances"] == 6
    assert report["coco"]["per_class"]["rotor"]["map"] == pytest.approx(1.0)
    assert report["coco"]["per_class"]["tower"] == {"map": 0.0, "map50": 0.0}
    assert report["coco"]["map"] == pytest.approx(0.5)
    assert report["yolo"]["per_class"]["rotor"]["map50"] == pytest.approx(0.995)
    for name in ("pr_curve", "f1_curve", "confusion_matrix", "examples"):
        img = cv2.imread(str(out / "plots" / f"{name}.png"))
        assert img is not None and min(img.shape[:2]) > 300, name
    saved = json.loads((out / "saved.json").read_text())
    # numeric stems: the integer ids of gen-data's instances files, as YOLOv5's --save-json writes them
    assert len(saved) == 8 and {d["image_id"] for d in saved} == {0, 1, 2, 3}
    # the saved predictions re-score to the same numbers
    again = runner.invoke(
        app,
        [
            "eval",
            "--map",
            "--data",
            str(data),
            "--predictions",
            str(out / "saved.json"),
            "--json-out",
            str(out / "m2.json"),
        ],
    )
    assert again.exit_code == 0, again.output
    r2 = json.loads((out / "m2.json").read_text())
    assert r2["coco"] == report["coco"] and r2["yolo"] == report["yolo"]


def _error_line(result) -> str:
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1, result.output
    return lines[0]


def test_cli_errors_are_one_line_exit_2(tmp_path: Path) -> None:
    data = _dataset(tmp_path / "ds")
    preds = _predictions(tmp_path / "p.json")
    base = ["eval", "--map", "--data", str(data)]
    assert "choose what to evaluate: --map" in _error_line(runner.invoke(app, ["eval", "--data", str(data)]))
    assert "--data: required" in _error_line(runner.invoke(app, ["eval", "--map", "--predictions", str(preds)]))
    assert "exactly one of --weights" in _error_line(runner.invoke(app, base))
    line = _error_line(runner.invoke(app, [*base, "--predictions", str(preds), "--weights", "x.pt"]))
    assert "exactly one of --weights" in line
    assert "split 'test' is not defined" in _error_line(
        runner.invoke(app, [*base, "--predictions", str(preds), "--split", "test"])
    )
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps([{"image_id": "000000", "category_id": 5, "bbox": [0, 0, 1, 1], "score": 1}]))
    assert "category_id 5 out of range" in _error_line(runner.invoke(app, [*base, "--predictions", str(bad)]))
    extra = tmp_path / "extra.json"
    extra.write_text(json.dumps([{"image_id": "zzz", "category_id": 0, "bbox": [0, 0, 1, 1], "score": 1}]))
    line = _error_line(runner.invoke(app, [*base, "--predictions", str(extra), "--strict"]))
    assert "1 prediction(s) for images not in the split" in line
    (tmp_path / "ds" / "labels" / "val" / "000002.txt").write_text("0 0.5 0.5 0.2 0.2\n0 0.5 0.5 0.2\n")
    line = _error_line(runner.invoke(app, [*base, "--predictions", str(preds)]))
    assert "labels/val/000002.txt:2: expected 5 values" in line


class _FakeDetector:
    """Stands in for wtkit.detect.Detector: one box per image (letterbox pixels), records batch shapes."""

    imgsz, stride = 96, 32

    def __init__(self) -> None:
        self.calls: list[tuple[int, ...]] = []

    def predict_tensor(self, batch):
        import torch

        self.calls.append(tuple(batch.shape))
        return [torch.tensor([[52.0, 32.0, 76.0, 64.0, 0.8, 0.0]]) for _ in range(batch.shape[0])]


def test_predict_split_streams_in_val_py_batches(tmp_path: Path) -> None:
    gt = GroundTruth.from_dataset(load_data_yaml(_dataset(tmp_path, n=5)), "val")
    det = _FakeDetector()
    seen = []
    preds = predict_split(det, gt, batch=2, progress=lambda d, t: seen.append((d, t)))
    # 96x64 images at 96: val.py's shape ceil([64/96 * 96/32, 96/32] + 0.5) * 32 = 96 x 128, padded 16 px each side
    assert det.calls == [(2, 3, 96, 128), (2, 3, 96, 128), (1, 3, 96, 128)]
    assert seen == [(2, 5), (4, 5), (5, 5)]
    np.testing.assert_array_equal(preds.offsets, [0, 1, 2, 3, 4, 5])
    np.testing.assert_allclose(preds.boxes, [[36, 16, 60, 48]] * 5)


@pytest.mark.slow
def test_weights_end_to_end_with_a_tiny_checkpoint(tmp_path: Path) -> None:
    torch = pytest.importorskip("torch")
    from wtkit.detect.model import YOLOv5
    from wtkit.detect.weights import save_checkpoint

    torch.manual_seed(0)
    ckpt = save_checkpoint(
        tmp_path / "tiny.pt", YOLOv5("n", nc=2, names=["rotor", "tower"]), names=["rotor", "tower"], imgsz=64
    )
    data = _dataset(tmp_path / "ds", n=3)
    out = tmp_path / "out"
    result = runner.invoke(
        app,
        [
            "eval",
            "--map",
            "--data",
            str(data),
            "--weights",
            str(ckpt),
            "--imgsz",
            "64",
            "--batch",
            "2",
            "--device",
            "cpu",
            "--json-out",
            str(out / "m.json"),
            "--save-predictions",
            str(out / "p.json"),
        ],
    )
    assert result.exit_code == 0, result.output
    report = json.loads((out / "m.json").read_text())
    assert report["images"] == 3 and report["run"]["device"] == "cpu"
    saved = json.loads((out / "p.json").read_text())
    assert len(saved) == report["predictions"] and all(d["category_id"] in (0, 1) for d in saved)
    again = runner.invoke(
        app,
        [
            "eval",
            "--map",
            "--data",
            str(data),
            "--predictions",
            str(out / "p.json"),
            "--json-out",
            str(out / "m2.json"),
        ],
    )
    assert again.exit_code == 0, again.output
    rescored = json.loads((out / "m2.json").read_text())
    for proto, key in (("yolo", "map"), ("yolo", "map50"), ("yolo", "precision"), ("coco", "map"), ("coco", "ar100")):
        assert rescored[proto][key] == pytest.approx(report[proto][key], abs=1e-12), (proto, key)


@pytest.fixture(scope="module")
def rendered_wide(tmp_path_factory) -> Path:
    """4 rendered 16:9 images (192x108) and one portrait crop without a label file (mixed aspect ratios)."""
    from wtkit.data.genconfig import load_gen_config
    from wtkit.data.generate import generate_dataset

    root = tmp_path_factory.mktemp("wide")
    cfg = load_gen_config(None, {"num_images": 4, "seed": 2, "resolution": (192, 108), "splits": (0.0, 1.0, 0.0),
                                 "scene": {"camera": {"rotor_px": [40.0, 90.0]}}})
    generate_dataset(cfg, root / "ds", workers=1)
    img = cv2.imread(str(root / "ds" / "images" / "val" / "000000.jpg"))
    # "0" sorts first by name, last by aspect ratio
    cv2.imwrite(str(root / "ds" / "images" / "val" / "0.jpg"), cv2.resize(img[:, 40:112], (60, 96)))
    return root / "ds" / "data.yaml"


def test_eval_weights_reproduces_the_training_validation(rendered_wide: Path, tmp_path: Path) -> None:
    """eval --map --weights scores what the trainer's validation (val.py's rect batches) scores."""
    torch = pytest.importorskip("torch")
    from wtkit.data.yolo import list_images
    from wtkit.detect import Detector
    from wtkit.detect.settings import DetectorSettings
    from wtkit.eval.run import VAL_CONF, VAL_IOU, MapEvalConfig, run_map_eval
    from wtkit.training.dataset import YoloDataset, make_loader
    from wtkit.training.validate import validate

    weights = Path(__file__).resolve().parents[2] / "weights" / "wtkit-yolov5s-turbine.pt"
    spec = load_data_yaml(rendered_wide)
    settings = DetectorSettings(str(weights), imgsz=160, conf=VAL_CONF, iou=VAL_IOU, device="cpu")
    report = run_map_eval(MapEvalConfig(data=rendered_wide, split="val", detector=settings, batch=4,
                                        save_predictions=tmp_path / "p.json"))
    # the trainer's validation path: rect dataset (batch of the loader), loader, validate()
    model = Detector(str(weights), imgsz=160, device="cpu").model  # loaded as eval loads it
    images = list_images(spec, "val")
    val_ds = YoloDataset(images, spec.nc, 160, augment=False, rect=True, batch_size=4, stride=32, workers=1)
    assert sorted({tuple(s) for s in val_ds.shapes.tolist()}) == [(128, 192), (192, 128)]  # val.py: ceil(x + 0.5)
    out = validate(model, make_loader(val_ds, 4, 0), spec.names, torch.device("cpu"),
                   gt=GroundTruth.from_dataset(spec, "val"))
    ours, theirs = report.result, out.result
    assert ours.predictions == theirs.predictions > 20
    for a, b in ((ours.yolo.map50, theirs.yolo.map50), (ours.yolo.map, theirs.yolo.map),
                 (ours.yolo.precision, theirs.yolo.precision), (ours.yolo.recall, theirs.yolo.recall),
                 (ours.coco.map, theirs.coco.map), (ours.coco.ar100, theirs.coco.ar100)):
        assert a == pytest.approx(b, abs=1e-6)
    assert 0.2 < ours.yolo.map50 <= 1.0


def test_weights_refuse_a_truncated_image_before_inference(tmp_path: Path) -> None:
    torch = pytest.importorskip("torch")
    from wtkit.detect.model import YOLOv5
    from wtkit.detect.weights import save_checkpoint

    torch.manual_seed(0)
    ckpt = save_checkpoint(tmp_path / "tiny.pt", YOLOv5("n", nc=2, names=["rotor", "tower"]), names=["rotor", "tower"],
                           imgsz=64)
    data = _dataset(tmp_path / "ds", n=3)
    cut = tmp_path / "ds" / "images" / "val" / "000001.jpg"
    cut.write_bytes(cut.read_bytes()[:600])  # OpenCV's imread would decode it with grey rows
    out = tmp_path / "out" / "p.json"
    args = ["eval", "--map", "--data", str(data), "--weights", str(ckpt), "--imgsz", "64", "--device", "cpu",
            "--save-predictions", str(out)]
    line = _error_line(runner.invoke(app, args))
    assert f"{cut}: truncated JPEG (no end-of-image marker)" in line
    assert not out.exists()


def test_plot_data_is_computed_from_the_scores(tmp_path: Path) -> None:
    from wtkit.eval import Predictions, evaluate
    from wtkit.eval.plots import dataset_confusion_matrix, example_images, f1_curves, pr_curves

    spec = load_data_yaml(_dataset(tmp_path / "ds"))
    gt = GroundTruth.from_dataset(spec, "val")
    preds = Predictions.from_coco_json(_predictions(tmp_path / "p.json"), gt, spec.nc)
    result = evaluate(gt, preds, spec.names)
    # every rotor found; the towers of images 1 and 3 missed; one spurious tower per image
    np.testing.assert_array_equal(dataset_confusion_matrix(gt, preds, 2), [[4, 0, 0], [0, 0, 4], [0, 2, 0]])
    pr = pr_curves(result)
    assert pr.names == ("rotor", "tower") and pr.map50 == result.yolo.map50
    assert pr.ap50 == (result.yolo.per_class[0].map50, result.yolo.per_class[1].map50)
    np.testing.assert_array_equal(pr.mean_precision, pr.precision.mean(0))
    f1 = f1_curves(result)
    assert f1.best_conf == result.yolo.best_conf and f1.best_f1 == result.yolo.f1
    assert f1.marker_f1 == f1.mean_f1[int(np.argmin(np.abs(f1.confidence - f1.best_conf)))]
    examples = example_images(gt, preds)
    assert [e.title for e in examples] == ["000000", "000001", "000002", "000003"]
    assert [len(e.gt_classes) for e in examples] == [1, 2, 1, 2] and all(len(e.conf) == 2 for e in examples)
    no_files = GroundTruth.from_arrays([("a", 10, 10, np.zeros((0, 4)), np.zeros(0))])
    assert example_images(no_files, Predictions.from_list(no_files, [(np.zeros((0, 4)), [], [])])) == []


def test_the_plots_draw_plain_arrays(tmp_path: Path) -> None:
    from wtkit.viz.eval_plots import (
        F1Curves,
        PrCurves,
        plot_confusion_matrix,
        plot_examples,
        plot_f1_curve,
        plot_pr_curves,
    )

    grid = np.linspace(0, 1, 11)
    curve = np.stack([1 - grid, grid])
    written = [
        plot_pr_curves(PrCurves(grid, curve, ("a", "b"), (0.5, 0.25), curve.mean(0), 0.375), tmp_path / "pr.png"),
        plot_pr_curves(PrCurves(grid, np.zeros((0, 11)), (), (), None, 0.0), tmp_path / "pr0.png"),
        plot_f1_curve(F1Curves(grid, curve, ("a", "b"), curve.mean(0), 0.4, 0.5, 0.5), tmp_path / "f1.png"),
        plot_confusion_matrix(np.array([[3, 0], [1, 0]]), ["a"], tmp_path / "cm.png"),
    ]
    for path in written:
        img = cv2.imread(str(path))
        assert img is not None and min(img.shape[:2]) > 300, path.name
    with pytest.raises(ValueError, match="no example"):
        plot_examples([], ["a"], tmp_path / "ex.png")
