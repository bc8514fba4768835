"""Hand-computed cases for both evaluation protocols, and agreement with pycocotools."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest

from wtkit.eval import GroundTruth, Predictions, evaluate
from wtkit.eval.coco_protocol import coco_datasets
from wtkit.eval.yolo_protocol import (
    IOU_THRESHOLDS,
    ap_per_class,
    box_iou,
    compute_ap,
    confusion_matrix,
    match_dataset,
    match_detections,
    smooth,
)

NAMES = ("rotor", "tower", "blade")


def _gt(*images: tuple[str, list[list[float]], list[int]]) -> GroundTruth:
    return GroundTruth.from_arrays(
        (s, 640, 480, np.array(b, float).reshape(-1, 4), np.array(c, int)) for s, b, c in images
    )


def _preds(gt: GroundTruth, per_image: dict[str, list[tuple[list[float], float, int]]]) -> Predictions:
    return Predictions.from_arrays(
        gt,
        {
            s: (
                np.array([d[0] for d in dets], float).reshape(-1, 4),
                np.array([d[1] for d in dets]),
                np.array([d[2] for d in dets]),
            )
            for s, dets in per_image.items()
        },
    )


BOX = [100.0, 100.0, 200.0, 180.0]  # 100 x 80 px: a "large" COCO object (area 8000 > 96²? no: medium)
FAR = [400.0, 300.0, 450.0, 350.0]


# --- pure YOLOv5-protocol functions -----------------------------------------------------------


def test_box_iou_hand_values() -> None:
    a = np.array([[0, 0, 10, 10]])
    b = np.array([[5, 0, 15, 10], [0, 0, 10, 10], [20, 20, 30, 30], [0, 0, 0, 0]])
    np.testing.assert_allclose(box_iou(a, b), [[50 / 150, 1.0, 0.0, 0.0]])


def test_compute_ap_interp_hand_values() -> None:
    # recall 0.5 at precision 1: the ramp to (1, 0) credits 0.25 beyond the max recall
    ap, _, _ = compute_ap(np.array([0.5]), np.array([1.0]))
    assert ap == pytest.approx(0.75, abs=1e-12)
    # a perfect detector: 1 everywhere except the final sentinel point -> 1 - 0.01/2
    ap, _, _ = compute_ap(np.array([1.0]), np.array([1.0]))
    assert ap == pytest.approx(0.995, abs=1e-12)
    # a false positive ranked above the only true positive: recall [0, 1], precision [0, 0.5];
    # envelope 0.5 on [0, 1) and 0 at recall 1 -> 0.5 - 0.01 * 0.5 / 2
    ap, _, _ = compute_ap(np.array([0.0, 1.0]), np.array([0.0, 0.5]))
    assert ap == pytest.approx(0.4975, abs=1e-12)


def test_smooth_is_a_101_wide_box_filter_for_1000_points() -> None:
    y = np.zeros(1000)
    y[500] = 101.0
    s = smooth(y, 0.1)
    assert s.shape == (1000,)
    np.testing.assert_allclose(s[450:551], 1.0)
    assert s[449] == 0 and s[551] == 0
    np.testing.assert_allclose(smooth(np.arange(1000.0), 0.1)[0], np.mean(np.r_[np.zeros(50), np.arange(51.0)]))


def test_match_detections_yolov5_rules() -> None:
    gt = np.array([[0, 0, 10, 10], [20, 0, 30, 10]], float)
    gt_cls = np.array([0, 0])
    # det 0 and det 1 both overlap label 0; det 1 has the higher IoU but det 0 the higher confidence
    dets = np.array([[0, 0, 10, 8], [0, 0, 10, 10], [20, 0, 30, 10], [20, 0, 30, 10]], float)
    det_cls = np.array([0, 0, 1, 0])
    tp = match_detections(gt, gt_cls, dets, det_cls)
    assert tp.shape == (4, 10)
    # label 0: pairs (det0, 0.8), (det1, 1.0) -> each det keeps its pair, label keeps lowest det index
    assert tp[0, :7].all() and not tp[0, 7:].any()  # IoU 0.8 passes 0.50..0.80
    assert not tp[1, :7].any() and tp[1, 7:].all()  # at t > 0.8 only det1 remains for label 0
    assert not tp[2].any()  # wrong class
    assert tp[3].all()


def test_match_detections_one_detection_two_labels_keeps_best_iou() -> None:
    gt = np.array([[0, 0, 10, 10], [2, 0, 12, 10]], float)
    dets = np.array([[2, 0, 12, 10]], float)
    tp = match_detections(gt, np.array([0, 0]), dets, np.array([0]))
    assert tp.all()  # matched to label 1 (IoU 1)


def test_match_dataset_equals_per_image_matching() -> None:
    rng = np.random.default_rng(0)
    gi, gb, gc, di, db, dc, expected = [], [], [], [], [], [], []
    for img in range(40):
        n, m = rng.integers(0, 6), rng.integers(0, 12)
        b = rng.uniform(0, 80, (n, 2))
        g = np.concatenate([b, b + rng.uniform(5, 30, (n, 2))], 1)
        src = rng.integers(0, max(n, 1), m)
        d = (g[src] if n else rng.uniform(0, 80, (m, 4))) + rng.normal(0, 2, (m, 4))
        g_cls, d_cls = rng.integers(0, 3, n), rng.integers(0, 3, m)
        expected.append(match_detections(g, g_cls, d, d_cls))
        gi += [img] * n
        di += [img] * m
        gb.append(g)
        gc.append(g_cls)
        db.append(d)
        dc.append(d_cls)
    got = match_dataset(
        np.array(gi), np.concatenate(gb), np.concatenate(gc), np.array(di), np.concatenate(db), np.concatenate(dc)
    )
    np.testing.assert_array_equal(got, np.concatenate(expected))


def _literal_matching(label, det, iou, n_det, thresholds):
    """The matching exactly as described, threshold by threshold (a slow reference)."""
    correct = np.zeros((n_det, len(thresholds)), bool)
    for j, t in enumerate(thresholds):
        pairs = sorted(((-v, d, lb) for lb, d, v in zip(label, det, iou, strict=True) if v >= t))
        best_per_det = {}
        for _neg, d, lb in pairs:  # IoU descending: the first pair of a detection is its best
            best_per_det.setdefault(d, lb)
        taken = set()
        for d in sorted(best_per_det):  # detection order: a label keeps its lowest detection index
            if best_per_det[d] not in taken:
                taken.add(best_per_det[d])
                correct[d, j] = True
    return correct


@pytest.mark.parametrize("seed", range(5))
def test_match_pairs_equals_the_literal_algorithm(seed: int) -> None:
    from wtkit.eval.yolo_protocol import match_pairs

    rng = np.random.default_rng(seed)
    n_lab, n_det = 15, 30
    all_pairs = [(lb, d) for lb in range(n_lab) for d in range(n_det)]
    pick = rng.choice(len(all_pairs), 120, replace=False)
    label = np.array([all_pairs[k][0] for k in pick])
    det = np.array([all_pairs[k][1] for k in pick])
    iou = np.round(rng.uniform(0.45, 1.0, len(pick)), 2)  # coarse values: many ties
    np.testing.assert_array_equal(
        match_pairs(label, det, iou, n_det), _literal_matching(label, det, iou, n_det, IOU_THRESHOLDS)
    )


def test_ap_per_class_ignores_classes_without_labels_and_zeroes_classes_without_predictions() -> None:
    tp = np.ones((2, 10), bool)
    s = ap_per_class(tp, np.array([0.9, 0.8]), np.array([0, 2]), np.array([0, 1]))
    np.testing.assert_array_equal(s.classes, [0, 1])
    assert s.ap[0, 0] == pytest.approx(0.995)
    assert (s.ap[1] == 0).all()  # class 1: labels, no predictions
    assert s.precision[0] == pytest.approx(1.0) and s.recall[0] == pytest.approx(1.0, abs=1e-12)


def test_confusion_matrix_hand_case() -> None:
    gt = np.array([[0, 0, 10, 10], [50, 50, 60, 60], [100, 100, 110, 110]], float)
    gt_cls = np.array([0, 1, 1])
    dets = np.array([[0, 0, 10, 10], [50, 50, 60, 60], [200, 200, 210, 210], [100, 100, 110, 110]], float)
    conf = np.array([0.9, 0.8, 0.7, 0.1])  # the last is below conf 0.25
    det_cls = np.array([0, 0, 1, 1])
    m = confusion_matrix(gt, gt_cls, dets, conf, det_cls, nc=2)
    expected = np.zeros((3, 3), int)
    expected[0, 0] = 1  # correct
    expected[0, 1] = 1  # tower predicted as rotor
    expected[2, 1] = 1  # missed tower (its detection was below conf)
    expected[1, 2] = 1  # detection with no label
    np.testing.assert_array_equal(m, expected)


# --- both protocols through evaluate() -------------------------------------------------------


def test_perfect_predictions() -> None:
    gt = _gt(("a", [BOX, FAR], [0, 1]), ("b", [BOX], [0]))
    preds = _preds(gt, {"a": [(BOX, 0.9, 0), (FAR, 0.8, 1)], "b": [(BOX, 0.7, 0)]})
    r = evaluate(gt, preds, NAMES)
    assert r.coco.map == pytest.approx(1.0) and r.coco.map50 == 1.0 and r.coco.ar100 == 1.0
    assert r.coco.per_class_map[:2] == (1.0, 1.0)
    assert r.coco.per_class_map[2] is None  # no ground truth: absent, not 0
    assert r.yolo.map50 == pytest.approx(0.995) and r.yolo.map == pytest.approx(0.995)
    assert r.yolo.precision == pytest.approx(1.0) and r.yolo.recall == pytest.approx(1.0, abs=1e-9)
    assert set(r.yolo.per_class) == {0, 1}
    assert r.fitness == pytest.approx(0.1 * r.yolo.map50 + 0.9 * r.yolo.map)
    assert r.images == 2 and r.instances == 3
    assert r.images_per_class == (2, 1, 0) and r.instances_per_class == (2, 1, 0)


def test_false_positive_ranked_above_the_only_true_positive() -> None:
    gt = _gt(("a", [BOX], [0]))
    preds = _preds(gt, {"a": [(FAR, 0.9, 0), (BOX, 0.8, 0)]})
    r = evaluate(gt, preds, NAMES)
    # COCO: precision 0.5 at recall 1, envelope 0.5 at all 101 recall thresholds
    assert r.coco.map == pytest.approx(0.5) and r.coco.map50 == pytest.approx(0.5)
    # YOLOv5 interp: 0.5 on [0, 1), 0 at recall 1 -> 0.4975
    assert r.yolo.map50 == pytest.approx(0.4975) and r.yolo.map == pytest.approx(0.4975)


def test_image_without_ground_truth_makes_false_positives() -> None:
    gt = _gt(("a", [BOX], [0]), ("b", [], []))
    preds = _preds(gt, {"a": [(BOX, 0.5, 0)], "b": [(BOX, 0.9, 0)]})
    r = evaluate(gt, preds, NAMES)
    assert r.coco.map == pytest.approx(0.5)
    assert r.yolo.map50 == pytest.approx(0.4975)
    assert r.images == 2 and r.images_per_class[0] == 1


def test_max_dets_applies_per_image_and_class() -> None:
    far = [[300.0 + i, 300.0, 310.0 + i, 310.0] for i in range(100)]
    gt = _gt(("a", [BOX], [0]))
    # 100 higher-scored class-0 false positives push the true positive out of COCO's top 100
    preds = _preds(gt, {"a": [(f, 0.9 - i * 1e-3, 0) for i, f in enumerate(far)] + [(BOX, 0.1, 0)]})
    r = evaluate(gt, preds, NAMES)
    assert r.coco.map == 0.0
    assert r.yolo.map50 > 0  # YOLOv5's protocol has no per-image cap
    # half of them class 1: only 50 class-0 detections precede it -> precision 1/51 at recall 1
    preds = _preds(gt, {"a": [(f, 0.9 - i * 1e-3, i % 2) for i, f in enumerate(far)] + [(BOX, 0.1, 0)]})
    r = evaluate(gt, preds, NAMES)
    assert r.coco.per_class_map[0] == pytest.approx(1 / 51)
    assert r.coco.map == pytest.approx(1 / 51)  # class 1 has no ground truth: not in the mean


def test_empty_predictions_give_zeros() -> None:
    gt = _gt(("a", [BOX], [0]), ("b", [FAR], [1]))
    r = evaluate(gt, _preds(gt, {}), NAMES)
    assert r.coco.map == 0.0 and r.coco.map50 == 0.0 and r.coco.ar100 == 0.0
    assert r.yolo.map == 0.0 and r.yolo.precision == 0.0 and r.yolo.recall == 0.0
    assert r.to_json()["coco"]["per_class"]["blade"] == {"map": None, "map50": None}


def test_to_json_schema() -> None:
    gt = _gt(("a", [BOX], [0]))
    j = evaluate(gt, _preds(gt, {"a": [(BOX, 0.9, 0)]}), NAMES).to_json()
    assert j["protocol"] == "coco+yolo" and j["images"] == 1 and j["instances"] == 1
    assert set(j["coco"]) >= {"map", "map50", "map75", "map_small", "map_medium", "map_large", "ar1", "ar10", "ar100"}
    assert set(j["coco"]["per_class"]) == set(NAMES)
    assert set(j["yolo"]) >= {"precision", "recall", "map50", "map", "per_class"}
    assert set(j["yolo"]["per_class"]) == {"rotor"}
    assert set(j["yolo"]["per_class"]["rotor"]) == {"precision", "recall", "map50", "map"}
    assert all(isinstance(v, float) for k, v in j["coco"].items() if k != "per_class")


# --- agreement with pycocotools -----------------------------------------------------------------


def _random_case(seed: int) -> tuple[GroundTruth, Predictions]:
    rng = np.random.default_rng(seed)
    images = []
    per_image = {}
    for i in range(25):
        n = int(rng.integers(0, 8))
        wh = rng.uniform(4, 150, (n, 2))
        xy = rng.uniform(0, 400, (n, 2))
        boxes = np.concatenate([xy, xy + wh], 1)
        cls = rng.integers(0, 3, n)
        images.append((f"img{i:03d}", 640, 480, boxes, cls))
        m = int(rng.integers(0, 30))
        src = rng.integers(0, max(n, 1), m)
        d = (boxes[src] if n else rng.uniform(0, 400, (m, 4))) + rng.normal(0, 4, (m, 4))
        d[:, 2:] = np.maximum(d[:, 2:], d[:, :2] + 1)
        score = np.round(rng.random(m), 1)  # many ties
        dc = np.where(rng.random(m) < 0.8, cls[src] if n else 0, rng.integers(0, 3, m))
        per_image[f"img{i:03d}"] = (d, score, dc)
    gt = GroundTruth.from_arrays(images)
    return gt, Predictions.from_arrays(gt, per_image)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_agrees_with_pycocotools(seed: int) -> None:
    pycoco = pytest.importorskip("pycocotools.coco")
    pyeval = pytest.importorskip("pycocotools.cocoeval")
    gt, preds = _random_case(seed)
    r = evaluate(gt, preds, NAMES)
    gt_data, dt_data = coco_datasets(gt, preds, NAMES)
    results = [{k: a[k] for k in ("image_id", "category_id", "bbox", "score")} for a in dt_data["annotations"]]
    with contextlib.redirect_stdout(io.StringIO()):
        cg = pycoco.COCO()
        cg.dataset = gt_data
        cg.createIndex()
        cd = cg.loadRes(results)
        ev = pyeval.COCOeval(cg, cd, "bbox")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    ours = [
        r.coco.map,
        r.coco.map50,
        r.coco.map75,
        r.coco.map_small,
        r.coco.map_medium,
        r.coco.map_large,
        r.coco.ar1,
        r.coco.ar10,
        r.coco.ar100,
    ]
    np.testing.assert_allclose(ours, ev.stats[:9], atol=1e-12)
    prec = ev.eval["precision"][:, :, :, 0, -1]
    for k in range(3):
        pk = prec[:, :, k]
        expected = pk[pk > -1].mean() if (pk > -1).any() else None
        assert r.coco.per_class_map[k] == pytest.approx(expected, abs=1e-12)


def test_iou_thresholds_are_exact() -> None:
    np.testing.assert_allclose(IOU_THRESHOLDS, [0.5 + 0.05 * i for i in range(10)], atol=1e-15)


def test_32px_box_read_back_from_yolo_labels_is_small_as_its_exact_pixel_box(tmp_path) -> None:
    import cv2

    from wtkit.data.labels import yolo_line
    from wtkit.data.yolo import load_data_yaml

    (tmp_path / "images").mkdir()
    (tmp_path / "labels").mkdir()
    cv2.imwrite(str(tmp_path / "images" / "a.png"), np.zeros((300, 300, 3), np.uint8))
    box = (10, 10, 42, 42)  # 32 x 32 pixels: area 32² exactly, COCO "small" (and "medium": both ranges are closed)
    (tmp_path / "labels" / "a.txt").write_text(yolo_line(0, box, 300, 300) + "\n")  # 0.106667 wide: 32.0001 px
    (tmp_path / "data.yaml").write_text("val: images\nnames: [rotor, tower, blade]\n")
    gt = GroundTruth.from_dataset(load_data_yaml(tmp_path / "data.yaml"), "val")
    preds = Predictions.from_arrays(gt, {"a": (np.array([box], float), np.array([0.9]), np.array([0]))})
    gt_data, _ = coco_datasets(gt, preds, NAMES)
    assert gt_data["annotations"][0]["area"] == 1024.0
    r = evaluate(gt, preds, NAMES)
    assert r.coco.map_small == pytest.approx(1.0) and r.coco.map_medium == pytest.approx(1.0)
    assert r.coco.map_large == -1


def test_one_box_iou_for_detection_and_evaluation() -> None:
    import wtkit.detect.boxes
    import wtkit.eval.yolo_protocol

    assert wtkit.eval.yolo_protocol.box_iou is wtkit.detect.boxes.box_iou
