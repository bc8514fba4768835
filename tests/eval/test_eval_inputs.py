"""Ground truth from a YOLO dataset and predictions from COCO-results JSON (ids, bad input)."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import cv2
import numpy as np
import pytest

from wtkit.data.yolo import load_data_yaml
from wtkit.errors import DataError
from wtkit.eval import GroundTruth, Predictions, evaluate

NAMES = ("rotor", "tower")


def make_dataset(root: Path, stems: tuple[str, ...] = ("000003", "000010", "000001")) -> Path:
    """Three 64x48 images; 000003 has two boxes, 000010 one, 000001 has no label file."""
    labels = {
        "000003": "0 0.5 0.5 0.5 0.5\n1 0.25 0.25 0.25 0.25\n",
        "000010": "1 0.5 0.5 1.0 1.0\n",
    }
    for s in stems:
        (root / "images" / "val").mkdir(parents=True, exist_ok=True)
        (root / "labels" / "val").mkdir(parents=True, exist_ok=True)
        assert cv2.imwrite(str(root / "images" / "val" / f"{s}.png"), np.zeros((48, 64, 3), np.uint8))
        if s in labels:
            (root / "labels" / "val" / f"{s}.txt").write_text(labels[s])
    (root / "data.yaml").write_text("path: .\nval: images/val\nnames: {0: rotor, 1: tower}\n")
    return root / "data.yaml"


def _write(path: Path, obj: object) -> Path:
    path.write_text(json.dumps(obj))
    return path


def test_ground_truth_from_dataset(tmp_path: Path) -> None:
    gt = GroundTruth.from_dataset(load_data_yaml(make_dataset(tmp_path)), "val")
    assert gt.stems == ("000001", "000003", "000010")
    np.testing.assert_array_equal(gt.sizes, [[64, 48]] * 3)
    np.testing.assert_array_equal(gt.offsets, [0, 0, 2, 3])
    boxes, classes = gt.image(1)
    np.testing.assert_allclose(boxes, [[16, 12, 48, 36], [8, 6, 24, 18]])
    np.testing.assert_array_equal(classes, [0, 1])
    np.testing.assert_allclose(gt.image(2)[0], [[0, 0, 64, 48]])
    assert gt.paths[0].name == "000001.png" and gt.num_instances == 3


def test_repeated_stems_across_folders_get_path_ids(tmp_path: Path) -> None:
    yaml_file = make_dataset(tmp_path)
    sub = tmp_path / "images" / "val" / "sub"
    sub.mkdir()
    cv2.imwrite(str(sub / "000003.jpg"), np.zeros((8, 8, 3), np.uint8))
    gt = GroundTruth.from_dataset(load_data_yaml(yaml_file), "val")
    assert gt.stems == (
        "images/val/000001",
        "images/val/000003",
        "images/val/000010",
        "images/val/sub/000003",
    )
    np.testing.assert_array_equal(gt.sizes[-1], [8, 8])
    assert gt.num_instances == 3  # the extra image has no label file


def test_a_folder_listed_twice_counts_once(tmp_path: Path) -> None:
    yaml_file = make_dataset(tmp_path)
    once = GroundTruth.from_dataset(load_data_yaml(yaml_file), "val")
    text = yaml_file.read_text().replace("val: images/val", "val: [images/val, images/val]")
    assert text != yaml_file.read_text()
    yaml_file.write_text(text)
    twice = GroundTruth.from_dataset(load_data_yaml(yaml_file), "val")
    assert twice.stems == once.stems == ("000001", "000003", "000010")


def test_int_and_string_ids_give_the_same_result(tmp_path: Path) -> None:
    gt = GroundTruth.from_dataset(load_data_yaml(make_dataset(tmp_path)), "val")
    dets = [
        ([16, 12, 32, 24], 0.9, 0, "000003"),
        ([8, 6, 16, 12], 0.8, 1, "000003"),
        ([0, 0, 64, 48], 0.3, 1, "000010"),
    ]
    as_str = [{"image_id": s, "category_id": c, "bbox": b, "score": sc} for b, sc, c, s in dets]
    as_int = [{**d, "image_id": int(d["image_id"])} for d in as_str]  # YOLOv5 writes numeric stems as ints
    a = Predictions.from_coco_json(_write(tmp_path / "a.json", as_str), gt, 2)
    b = Predictions.from_coco_json(_write(tmp_path / "b.json", as_int), gt, 2)
    for x, y in ((a.boxes, b.boxes), (a.conf, b.conf), (a.classes, b.classes), (a.offsets, b.offsets)):
        np.testing.assert_array_equal(x, y)
    assert evaluate(gt, a, NAMES).to_json() == evaluate(gt, b, NAMES).to_json()
    assert evaluate(gt, a, NAMES).coco.map == pytest.approx(1.0)


def test_int_id_prefers_the_exact_stem() -> None:
    gt = GroundTruth.from_arrays([("7", 10, 10, [[0, 0, 5, 5]], [0]), ("007", 10, 10, [[0, 0, 5, 5]], [1])])
    p = Predictions.from_coco_results([{"image_id": 7, "category_id": 0, "bbox": [0, 0, 5, 5], "score": 1}], gt, 2)
    assert p.image(gt.index()["7"])[0].shape == (1, 4)
    assert p.image(gt.index()["007"])[0].shape == (0, 4)


def test_predictions_sorted_by_score_and_xywh_converted() -> None:
    gt = GroundTruth.from_arrays([("a", 100, 100, [], []), ("b", 100, 100, [], [])])
    data = [
        {"image_id": "b", "category_id": 1, "bbox": [1, 2, 3, 4], "score": 0.2},
        {"image_id": "a", "category_id": 0, "bbox": [10, 20, 30, 40], "score": 0.1},
        {"image_id": "b", "category_id": 0, "bbox": [5, 5, 1, 1], "score": 0.7},
    ]
    p = Predictions.from_coco_results(data, gt, 2)
    np.testing.assert_array_equal(p.offsets, [0, 1, 3])
    np.testing.assert_allclose(p.image(0)[0], [[10, 20, 40, 60]])
    np.testing.assert_allclose(p.image(1)[1], [0.7, 0.2])
    # round trip through the exchange format
    back = Predictions.from_coco_results(p.to_coco_results(gt), gt, 2)
    np.testing.assert_allclose(back.boxes, p.boxes)
    assert back.to_coco_results(gt)[0] == {"image_id": "a", "category_id": 0, "bbox": [10, 20, 30, 40], "score": 0.1}


def test_unknown_images_are_dropped_with_a_warning_and_not_counted(tmp_path: Path, caplog) -> None:
    gt = GroundTruth.from_dataset(load_data_yaml(make_dataset(tmp_path)), "val")
    good = [{"image_id": "000003", "category_id": 0, "bbox": [16, 12, 32, 24], "score": 0.5}]
    extra = [{"image_id": "elsewhere", "category_id": 0, "bbox": [0, 0, 9, 9], "score": 0.99}] * 3
    logger = logging.getLogger("wtkit")  # the CLI stops "wtkit" propagating to the root logger
    logger.addHandler(caplog.handler)
    try:
        with caplog.at_level(logging.WARNING, logger="wtkit"):
            p = Predictions.from_coco_json(_write(tmp_path / "p.json", good + extra), gt, 2)
    finally:
        logger.removeHandler(caplog.handler)
    assert p.dropped == 3 and p.num_predictions == 1
    assert "3 prediction(s) for images not in the split" in caplog.text
    r_dropped = evaluate(gt, p, NAMES)
    r_clean = evaluate(gt, Predictions.from_coco_results(good, gt, 2), NAMES)
    assert r_dropped.coco.map == r_clean.coco.map and r_dropped.yolo.map == r_clean.yolo.map
    assert r_dropped.to_json()["dropped_predictions"] == 3
    with pytest.raises(DataError, match=r"p.json: 3 prediction\(s\) for images not in the split"):
        Predictions.from_coco_json(tmp_path / "p.json", gt, 2, strict=True)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"a": 1}, "expected a JSON list of detections, got dict"),
        ([{"image_id": "x", "category_id": 0, "bbox": [0, 0, 1, 1]}], "entry 0: missing key 'score'"),
        (
            [{"image_id": "x", "category_id": 0, "bbox": [0, 0, 1], "score": 1}],
            r"entry 0: 'bbox' must be \[x, y, w, h\]",
        ),
        (
            [{"image_id": "x", "category_id": 2, "bbox": [0, 0, 1, 1], "score": 1}],
            "entry 0: category_id 2 out of range",
        ),
        ([{"image_id": "x", "category_id": -1, "bbox": [0, 0, 1, 1], "score": 1}], "category_id -1 out of range"),
        ([{"image_id": "x", "category_id": 0.5, "bbox": [0, 0, 1, 1], "score": 1}], "category_id 0.5 out of range"),
        ([{"image_id": "x", "category_id": 0, "bbox": [0, 0, -1, 1], "score": 1}], "width and height must be >= 0"),
        (
            [{"image_id": None, "category_id": 0, "bbox": [0, 0, 1, 1], "score": 1}],
            "image_id must be an image file stem",
        ),
        ([{"image_id": "x", "category_id": 0, "bbox": [0, 0, 1, 1], "score": float("nan")}], "non-finite"),
        ([3], "entry 0: expected an object"),
        ([{"image_id": "x", "category_id": "0", "bbox": [0, 0, 1, 1], "score": 1}], "category_id must be a class"),
        ([{"image_id": "x", "category_id": 0, "bbox": [0, 0, 1, 1], "score": "1"}], "'score' must be a number"),
        ([{"image_id": ["x"], "category_id": 0, "bbox": [0, 0, 1, 1], "score": 1}], "image_id must be an image"),
        ([{"image_id": True, "category_id": 0, "bbox": [0, 0, 1, 1], "score": 1}], "image_id must be an image"),
    ],
)
def test_bad_predictions_raise_data_error(data: object, message: str) -> None:
    gt = GroundTruth.from_arrays([("x", 10, 10, [], [])])
    with pytest.raises(DataError, match=message):
        Predictions.from_coco_results(data, gt, 2, source="p.json")


def test_unreadable_json(tmp_path: Path) -> None:
    gt = GroundTruth.from_arrays([("x", 10, 10, [], [])])
    (tmp_path / "bad.json").write_text("[{")
    with pytest.raises(DataError, match="bad.json: not a valid JSON file"):
        Predictions.from_coco_json(tmp_path / "bad.json", gt, 2)
    with pytest.raises(DataError, match="predictions file not found"):
        Predictions.from_coco_json(tmp_path / "none.json", gt, 2)


def test_empty_prediction_list(tmp_path: Path) -> None:
    gt = GroundTruth.from_dataset(load_data_yaml(make_dataset(tmp_path)), "val")
    p = Predictions.from_coco_json(_write(tmp_path / "e.json", []), gt, 2)
    r = evaluate(gt, p, NAMES)
    assert p.num_predictions == 0 and r.coco.map == 0.0 and r.yolo.map50 == 0.0
