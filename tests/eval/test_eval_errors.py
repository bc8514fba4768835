"""The detector's mistakes worth a look (wtkit.eval.errors) and `wtkit eval --map --error-figures`.

Boxes are hand-made, so every IoU is known: a 10x10 label at the origin and a 10x10 prediction
shifted by 8 px overlap at IoU 20 / 180 = 0.111, shifted by 9 px at 10 / 190 = 0.053.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from wtkit.cli import app
from wtkit.eval import GroundTruth, Predictions
from wtkit.eval.errors import (
    FalsePositive,
    Miss,
    false_positives,
    misses,
    worst_false_positives,
    worst_misses,
    worst_per_image,
)

runner = CliRunner()


def _case() -> tuple[GroundTruth, Predictions]:
    gt = GroundTruth.from_arrays(
        [
            ("a", 100, 100, [[0, 0, 10, 10], [50, 50, 90, 90]], [0, 1]),
            ("b", 100, 100, np.zeros((0, 4)), []),
            ("c", 100, 100, [[0, 0, 50, 100], [60, 0, 70, 10]], [2, 2]),
        ]
    )
    preds = Predictions.from_arrays(
        gt,
        {
            "a": (
                [[8, 0, 18, 10], [9, 0, 19, 10], [60, 0, 70, 10], [30, 30, 40, 40], [50, 50, 90, 90]],
                [0.9, 0.6, 0.7, 0.2, 0.5],
                [2, 0, 1, 0, 1],
            ),
            "b": ([[10, 10, 20, 20]], [0.3], [0]),
            "c": ([[0, 0, 50, 100]], [0.9], [0]),  # the tower's box, predicted as a rotor
        },
    )
    return gt, preds


def test_false_positives_are_confident_predictions_overlapping_no_label() -> None:
    gt, preds = _case()
    # a: 0.9 overlaps a label (of another class) at IoU 0.11; 0.6 (IoU 0.05) and 0.7 (IoU 0) are
    # background, 0.7 the more confident; 0.2 is under the confidence. b: no labels at all.
    # c: the only prediction lies on a label (wrong class: a miss, not a false positive).
    assert false_positives(gt, preds) == [
        FalsePositive(0, (60.0, 0.0, 70.0, 10.0), 1, 0.7),
        FalsePositive(1, (10.0, 10.0, 20.0, 20.0), 0, 0.3),
    ]
    assert false_positives(gt, preds, conf=0.8) == []  # only the overlapping 0.9 is left
    fps = false_positives(gt, preds, max_iou=0.12)  # now 0.9 (IoU 0.11) counts as background
    assert [(t.image, t.score) for t in fps] == [(0, 0.9), (1, 0.3)]


def test_misses_are_labels_no_confident_prediction_of_their_class_covers() -> None:
    gt, preds = _case()
    got = misses(gt, preds)
    # a: the rotor label's only rotor prediction is at IoU 10 / 190; the blade is predicted exactly.
    # c: the tower is predicted with the wrong class (best IoU 0), the small tower not at all.
    assert [(m.image, m.box, m.class_id, m.area) for m in got] == [
        (0, (0.0, 0.0, 10.0, 10.0), 0, 100.0),
        (2, (0.0, 0.0, 50.0, 100.0), 2, 5000.0),
        (2, (60.0, 0.0, 70.0, 10.0), 2, 100.0),
    ]
    assert got[0].best_iou == pytest.approx(10 / 190) and got[1].best_iou == 0.0 and got[2].best_iou == 0.0
    assert len(misses(gt, preds, conf=0.55)) == 4  # the exact blade prediction (0.5) no longer counts
    assert len(misses(gt, preds, min_iou=0.05)) == 2  # IoU 0.053 now covers the rotor


def test_worst_keeps_one_per_image_worst_first() -> None:
    gt, preds = _case()
    assert [(m.image, m.area) for m in worst_misses(gt, preds)] == [(2, 5000.0), (0, 100.0)]
    assert [(t.image, t.score) for t in worst_false_positives(gt, preds)] == [(0, 0.7), (1, 0.3)]
    assert [t.image for t in worst_false_positives(gt, preds, count=1)] == [0]
    box = (0.0, 0.0, 1.0, 1.0)
    tied = [Miss(2, box, 0, 5.0, 0.0), Miss(0, box, 0, 5.0, 0.0), Miss(2, box, 1, 9.0, 0.0), Miss(1, box, 0, 1.0, 0.0)]
    assert worst_per_image(tied, key=lambda m: m.area, count=3) == [tied[2], tied[1], tied[3]]  # ties: given order


# ---------------------------------------------------------------------------------------------
# wtkit eval --map --error-figures


def _photos(root: Path) -> tuple[Path, Path]:
    """Two 160x120 photographs, a rotor labelled in each; predictions with a false positive in
    img0 and the rotor of img1 missed."""
    (root / "images" / "val").mkdir(parents=True)
    (root / "labels" / "val").mkdir(parents=True)
    for stem in ("img0", "img1"):
        cv2.imwrite(str(root / "images" / "val" / f"{stem}.jpg"), np.full((120, 160, 3), 90, np.uint8))
        (root / "labels" / "val" / f"{stem}.txt").write_text("0 0.25 0.25 0.25 0.25\n")  # x 20..60, y 15..45
    (root / "data.yaml").write_text("val: images/val\nnames: [rotor, blade, tower]\n")
    preds = [
        {"image_id": "img0", "category_id": 0, "bbox": [20, 15, 40, 30], "score": 0.9},
        {"image_id": "img0", "category_id": 1, "bbox": [100, 60, 40, 40], "score": 0.8},  # background
        {"image_id": "img1", "category_id": 0, "bbox": [100, 60, 40, 40], "score": 0.1},  # under 0.25
    ]
    (root / "p.json").write_text(json.dumps(preds))
    return root / "data.yaml", root / "p.json"


def _yellow(path: Path) -> np.ndarray:
    img = cv2.imread(str(path))
    assert img is not None, path
    return np.argwhere((np.abs(img.astype(int) - (0, 255, 255)) <= 8).all(axis=2))


def test_error_figures_show_the_false_positive_and_the_miss(tmp_path: Path) -> None:
    data, preds = _photos(tmp_path / "ds")
    out = tmp_path / "figs"
    args = ["eval", "--map", "--data", str(data), "--predictions", str(preds), "--error-figures", str(out)]
    res = runner.invoke(app, [*args, "--example", "img1", "--example", "img0"])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.iterdir()) == ["examples.png", "false_positives.png", "misses.png"]
    # one photograph each at 320 px (scale 2) under a 16 px caption; the yellow box (2 px thick,
    # so 1 px outside) where it belongs
    fp = _yellow(out / "false_positives.png")
    assert fp[:, 1].min() == 200 - 1 and fp[:, 0].min() == 16 + 120 - 1  # the false positive at x 100, y 60
    miss = _yellow(out / "misses.png")
    assert miss[:, 1].min() == 40 - 1 and miss[:, 0].min() == 16 + 30 - 1  # the missed rotor at x 20, y 15
    examples = cv2.imread(str(out / "examples.png"))
    assert examples.shape == (2 * (16 + 240) + 2, 2 * 320 + 2, 3)  # two images, truth | predictions


def test_error_figures_refuse_an_unknown_example_before_writing(tmp_path: Path) -> None:
    data, preds = _photos(tmp_path / "ds")
    args = ["eval", "--map", "--data", str(data), "--predictions", str(preds)]
    res = runner.invoke(app, [*args, "--error-figures", str(tmp_path / "f"), "--example", "img9",
                              "--save-predictions", str(tmp_path / "s.json")])
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1, res.output
    assert "--example: 'img9' is not an image of the split" in lines[0]
    assert not (tmp_path / "f").exists() and not (tmp_path / "s.json").exists()
    res = runner.invoke(app, [*args, "--example", "img0"])
    assert res.exit_code == 2 and "--example: needs --error-figures" in res.output
    res = runner.invoke(app, [*args, "--example", "img0", "--plots", str(tmp_path / "p"),
                              "--error-figures", str(tmp_path / "p")])
    assert res.exit_code == 2 and "both write examples.png" in res.output


def test_error_figures_under_a_file_is_refused_first(tmp_path: Path) -> None:
    data, preds = _photos(tmp_path / "ds")
    a_file = tmp_path / "a_file"
    a_file.write_text("a regular file\n")
    res = runner.invoke(app, ["eval", "--map", "--data", str(data), "--predictions", str(preds),
                              "--error-figures", str(a_file / "figs")])
    assert res.exit_code == 2 and "--error-figures" in res.output and "is a file, not a folder" in res.output
