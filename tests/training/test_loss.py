"""YOLOv5 loss pieces against hand-computed values: CIoU, target assignment, gains, totals."""

from __future__ import annotations

import math

import pytest
import torch

from wtkit.training.hyp import Hyp
from wtkit.training.loss import YoloLoss, bbox_ciou, build_targets, scaled_gains

# YOLOv5s default anchors in grid units (pixels / stride), P3, P4, P5.
ANCHORS = torch.tensor(
    [
        [[1.25, 1.625], [2.0, 3.75], [4.125, 2.875]],
        [[1.875, 3.8125], [3.875, 2.8125], [3.6875, 7.4375]],
        [[3.625, 2.8125], [4.875, 6.1875], [11.65625, 10.1875]],
    ]
)
SHAPES = [(40, 40), (20, 20), (10, 10)]  # 320 px input


def test_ciou_identical_boxes_is_one():
    b = torch.tensor([[3.0, 4.0, 2.0, 5.0]])
    assert bbox_ciou(b, b).item() == pytest.approx(1.0, abs=1e-6)


def test_ciou_shifted_square_by_hand():
    # two 2x2 squares shifted by 1 in x: IoU = 2 / 6, enclosing box 3x2 -> c^2 = 13, centre distance^2 = 1,
    # equal aspect ratios -> v = 0.  CIoU = 1/3 - 1/13.
    a = torch.tensor([[0.0, 0.0, 2.0, 2.0]])
    b = torch.tensor([[1.0, 0.0, 2.0, 2.0]])
    assert bbox_ciou(a, b).item() == pytest.approx(1 / 3 - 1 / 13, abs=1e-6)


def test_ciou_aspect_term_by_hand():
    # same centre, 2x2 vs 4x1: inter 2x1 = 2, union 4 + 4 - 2 = 6 -> IoU 1/3; enclosing 4x2 -> c^2 = 20, rho 0;
    # v = 4/pi^2 (atan(4) - atan(1))^2, alpha = v / (1 - IoU + v)
    a = torch.tensor([[0.0, 0.0, 2.0, 2.0]])
    b = torch.tensor([[0.0, 0.0, 4.0, 1.0]])
    iou = 1 / 3
    v = 4 / math.pi**2 * (math.atan(4.0) - math.atan(1.0)) ** 2
    expected = iou - v * v / (1 - iou + v)
    assert bbox_ciou(a, b).item() == pytest.approx(expected, abs=1e-5)


def test_build_targets_cells_and_anchors_by_hand():
    # one box centred at (0.31, 0.62) of size 0.1 x 0.1 in image 0, class 2
    t = torch.tensor([[0.0, 2.0, 0.31, 0.62, 0.1, 0.1]])
    p3, p4, p5 = build_targets(SHAPES, ANCHORS, t, anchor_t=4.0)
    # P3: centre (12.4, 24.8), size 4x4 grid units -> all 3 anchors within ratio 4;
    # x frac 0.4 < 0.5 -> left neighbour 11; y: 40 - 24.8 = 15.2, frac 0.2 < 0.5 -> lower neighbour 25
    cells = sorted(set(zip(p3.gx.tolist(), p3.gy.tolist(), strict=True)))
    assert cells == [(11, 24), (12, 24), (12, 25)]
    assert sorted(p3.anchor.tolist()) == [0, 0, 0, 1, 1, 1, 2, 2, 2]
    left = (p3.gx == 11).nonzero()[0, 0]
    assert p3.box[left].tolist() == pytest.approx([12.4 - 11, 24.8 - 24, 4.0, 4.0], abs=1e-5)
    assert set(p3.cls.tolist()) == {2} and set(p3.image.tolist()) == {0}
    # P4: centre (6.2, 12.4), size 2x2: all 3 anchors (7.4375 / 2 = 3.72 < 4); left 5 and upper 11 neighbours
    assert sorted(set(zip(p4.gx.tolist(), p4.gy.tolist(), strict=True))) == [(5, 12), (6, 11), (6, 12)]
    assert len(p4.anchor) == 9
    # P5: size 1x1: only anchor 0 (3.625 < 4; 4.875 and 11.66 are beyond the ratio 4)
    assert p5.anchor.tolist() == [0, 0, 0]
    assert p5.anchor_wh.tolist() == [[3.625, 2.8125]] * 3


def test_build_targets_none_and_clamped_edges():
    empty = build_targets(SHAPES, ANCHORS, torch.zeros((0, 6)))
    assert all(len(m.image) == 0 for m in empty)
    edge = build_targets(SHAPES, ANCHORS, torch.tensor([[1.0, 0.0, 0.999, 0.999, 0.1, 0.1]]))
    for m, (ny, nx) in zip(edge, SHAPES, strict=True):
        assert int(m.gx.max()) <= nx - 1 and int(m.gy.max()) <= ny - 1
        assert set(m.image.tolist()) == {1}


def test_scaled_gains_match_the_reference_rule():
    # the reference's numbers for nc=2 at 320 px: box 0.05, cls 0.0125, obj 0.25
    assert scaled_gains(Hyp(), nc=2, imgsz=320) == pytest.approx((0.05, 0.25, 0.0125))
    assert scaled_gains(Hyp(), nc=80, imgsz=640) == pytest.approx((0.05, 1.0, 0.5))


def _perfect_logits(matched, shape, nc):
    """Raw maps whose decoded boxes equal the matched targets, objectness and class logits large."""
    preds = []
    for m, (ny, nx) in zip(matched, shape, strict=True):
        p = torch.full((1, 3, ny, nx, 5 + nc), -12.0)
        for k in range(len(m.image)):
            rel, wh = m.box[k, :2], m.box[k, 2:]
            sxy = (rel + 0.5) / 2
            swh = torch.sqrt(wh / m.anchor_wh[k]) / 2
            idx = (m.image[k], m.anchor[k], m.gy[k], m.gx[k])
            p[idx][:2] = torch.logit(sxy)
            p[idx][2:4] = torch.logit(swh)
            p[idx][4] = 12.0
            p[idx][5 + int(m.cls[k])] = 12.0
        preds.append(p)
    return preds


def test_loss_small_for_perfect_predictions_and_scales_with_batch():
    nc = 3
    # a box whose 3 cells on each level have distinct slots (no two targets share a slot)
    t = torch.tensor([[0.0, 1.0, 0.5125, 0.5375, 0.2, 0.15]])
    loss_fn = YoloLoss(ANCHORS, nc, Hyp(), imgsz=320)
    matched = build_targets(SHAPES, ANCHORS, t)
    preds = _perfect_logits(matched, SHAPES, nc)
    loss, items = loss_fn(preds, t)
    assert items[0].item() == pytest.approx(0.0, abs=1e-5)  # CIoU == 1 at every matched slot
    assert items[2].item() < 1e-4  # confident correct class
    assert items[1].item() < 1e-3
    random_preds = [torch.randn(1, 3, ny, nx, 5 + nc) for ny, nx in SHAPES]
    bad, bad_items = loss_fn(random_preds, t)
    assert bad.item() > 100 * loss.item()
    assert bad.item() == pytest.approx(bad_items.sum().item())  # x batch size 1
    two = [torch.cat([p, p]) for p in random_preds]
    t2 = torch.cat([t, t.clone().index_fill_(1, torch.tensor([0]), 1.0)])
    loss2, items2 = loss_fn(two, t2)
    assert torch.allclose(items2, bad_items, atol=1e-6)
    assert loss2.item() == pytest.approx(2 * bad.item(), rel=1e-5)


def test_loss_without_targets_is_objectness_only_and_gradients_flow():
    preds = [torch.randn(2, 3, ny, nx, 8, requires_grad=True) for ny, nx in SHAPES]
    loss, items = YoloLoss(ANCHORS, 3, Hyp(), imgsz=320)(preds, torch.zeros((0, 6)))
    assert items[0] == 0 and items[2] == 0 and items[1] > 0
    loss.backward()
    assert all(torch.isfinite(p.grad).all() and p.grad[..., 4].abs().sum() > 0 for p in preds)
    assert all(p.grad[..., :4].abs().sum() == 0 for p in preds)


def test_single_class_has_no_class_loss():
    t = torch.tensor([[0.0, 0.0, 0.5, 0.5, 0.2, 0.2]])
    preds = [torch.randn(1, 3, ny, nx, 6) for ny, nx in SHAPES]
    _, items = YoloLoss(ANCHORS, 1, Hyp(), imgsz=320)(preds, t)
    assert items[2] == 0 and items[0] > 0
