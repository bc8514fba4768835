"""Pure label functions: mask → boxes, fractions, filters, YOLO normalisation, split assignment, COCO."""

from __future__ import annotations

import numpy as np
import pytest

from wtkit.data.coco import coco_instances
from wtkit.data.labels import (
    keep_box,
    parse_yolo_line,
    part_stats,
    truncation,
    visibility,
    visible_box,
    yolo_line,
)
from wtkit.data.splits import assign_splits, split_counts
from wtkit.detect.boxes import box_to_yolo, yolo_to_box


def _mask() -> np.ndarray:
    seg = np.full((12, 20), -1, np.int32)
    seg[2:5, 10:20] = 3  # rows 2..4, columns 10..19 (touches the right border)
    seg[7, 1] = 5  # a single pixel
    seg[8:12, 0:3] = 7  # bottom-left corner block
    return seg


def test_visible_box_is_half_open_extent_of_pixels() -> None:
    stats = part_stats(_mask())
    assert visible_box(stats, [3]) == ((10, 2, 20, 5), 30)
    assert visible_box(stats, [5]) == ((1, 7, 2, 8), 1)
    assert visible_box(stats, [7]) == ((0, 8, 3, 12), 12)


def test_union_of_parts_and_absent_parts() -> None:
    stats = part_stats(_mask())
    assert visible_box(stats, [3, 5]) == ((1, 2, 20, 8), 31)
    assert visible_box(stats, [3, 5, 7, 99]) == ((0, 2, 20, 12), 43)
    assert visible_box(stats, [99]) == (None, 0)
    assert visible_box(stats, []) == (None, 0)


def test_empty_mask() -> None:
    stats = part_stats(np.full((4, 6), -1, np.int32))
    assert visible_box(stats, [0]) == (None, 0)


@pytest.mark.parametrize("offset", [0, 1 << 24])
def test_part_stats_agrees_with_isin_reference(offset: int) -> None:
    rng = np.random.default_rng(0)
    seg = rng.integers(-1, 9, size=(37, 53)).astype(np.int64)
    seg[seg >= 0] += offset  # large ids (pybullet's object + link encoding) take the sorting path
    stats = part_stats(seg)
    for parts in ([0], [2, 5], [1, 3, 4, 8], [7]):
        ids = [p + offset for p in parts]
        mask = np.isin(seg, ids)
        ys, xs = np.nonzero(mask)
        expected = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
        assert visible_box(stats, ids) == (expected, int(mask.sum()))


def test_visibility_and_truncation_fractions() -> None:
    assert visibility(25, 100) == 0.25
    assert visibility(0, 0) == 0.0
    assert visibility(101, 100) == 1.0  # rasterisation differences never exceed 1
    assert truncation(60, 80) == pytest.approx(0.25)
    assert truncation(80, 80) == 0.0
    assert truncation(0, 0) == 1.0


def test_keep_box_filters() -> None:
    box = (10, 10, 14, 30)  # 4 wide, 20 tall
    assert keep_box(box, 50, 1.0, min_pixels=20, min_box_side=2, min_visibility=0.0)
    assert not keep_box(box, 19, 1.0, min_pixels=20, min_box_side=2, min_visibility=0.0)
    assert not keep_box(box, 50, 1.0, min_pixels=20, min_box_side=5, min_visibility=0.0)
    assert not keep_box(box, 50, 0.2, min_pixels=20, min_box_side=2, min_visibility=0.25)
    assert not keep_box(None, 0, 0.0, min_pixels=1, min_box_side=1, min_visibility=0.0)


def test_yolo_line_hand_computed() -> None:
    # columns 10..19 and rows 2..4 of a 20x12 image
    assert yolo_line(1, (10, 2, 20, 5), 20, 12) == "1 0.750000 0.291667 0.500000 0.250000"
    assert box_to_yolo((0, 0, 640, 480), 640, 480) == (0.5, 0.5, 1.0, 1.0)


def test_yolo_round_trip_within_rounding() -> None:
    rng = np.random.default_rng(1)
    w, h = 640, 480
    for _ in range(200):
        x1, x2 = sorted(rng.integers(0, w + 1, 2))
        y1, y2 = sorted(rng.integers(0, h + 1, 2))
        cls, cxcywh = parse_yolo_line(yolo_line(2, (x1, y1, x2, y2), w, h))
        assert cls == 2
        back = yolo_to_box(cxcywh, w, h)
        np.testing.assert_allclose(back, (x1, y1, x2, y2), atol=1e-6 * max(w, h))
        assert np.round(back).astype(int).tolist() == [x1, y1, x2, y2]


def test_parse_yolo_line_rejects_wrong_arity() -> None:
    with pytest.raises(ValueError, match="expected 5 values"):
        parse_yolo_line("0 0.5 0.5 0.1")


@pytest.mark.parametrize(
    ("n", "fractions", "expected"),
    [
        (10, (0.8, 0.1, 0.1), (8, 1, 1)),
        (12, (0.8, 0.1, 0.1), (10, 1, 1)),  # 9.6, 1.2, 1.2 → largest remainder to train
        (7, (0.5, 0.5, 0.0), (4, 3, 0)),  # tie on .5 goes to the earlier split
        (2000, (0.8, 0.1, 0.1), (1600, 200, 200)),
        (3, (1 / 3, 1 / 3, 1 / 3), (1, 1, 1)),
        (0, (0.8, 0.1, 0.1), (0, 0, 0)),
    ],
)
def test_split_counts_exact(n: int, fractions: tuple[float, float, float], expected: tuple[int, ...]) -> None:
    assert split_counts(n, fractions) == expected


def test_assign_splits_deterministic_exact_and_seed_dependent() -> None:
    a = assign_splits(0, 100, (0.8, 0.1, 0.1))
    assert a.shape == (100,)
    assert np.bincount(a, minlength=3).tolist() == [80, 10, 10]
    np.testing.assert_array_equal(a, assign_splits(0, 100, (0.8, 0.1, 0.1)))
    assert not np.array_equal(a, assign_splits(1, 100, (0.8, 0.1, 0.1)))
    assert set(np.flatnonzero(a != 0)) != set(range(80, 100))  # shuffled, not the last 20 indices


def test_coco_instances_ids_bbox_area_and_empty_images() -> None:
    def rec(stem: str, instances: list[dict]) -> dict:
        return {"stem": stem, "file": f"images/val/{stem}.jpg", "width": 20, "height": 12, "instances": instances}

    records = [
        rec("000003", [{"class_id": 2, "box": [0, 8, 3, 12], "labelled": True}]),
        rec(
            "000001",
            [
                {"class_id": 0, "box": [10, 2, 20, 5], "labelled": True},
                {"class_id": 1, "box": [1, 7, 2, 8], "labelled": False},
            ],
        ),
        rec("000002", []),
    ]
    coco = coco_instances(records, ("rotor", "blade", "tower"))
    assert [(i["id"], i["file_name"], i["width"], i["height"]) for i in coco["images"]] == [
        (1, "000001.jpg", 20, 12),
        (2, "000002.jpg", 20, 12),
        (3, "000003.jpg", 20, 12),
    ]
    anns = [(a["id"], a["image_id"], a["category_id"], a["bbox"], a["area"], a["iscrowd"]) for a in coco["annotations"]]
    assert anns == [(1, 1, 0, [10, 2, 10, 3], 30, 0), (2, 3, 2, [0, 8, 3, 4], 12, 0)]
    assert [(c["id"], c["name"]) for c in coco["categories"]] == [(0, "rotor"), (1, "blade"), (2, "tower")]
