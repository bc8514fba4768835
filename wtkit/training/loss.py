"""The YOLOv5 training loss: CIoU box loss, IoU-target objectness BCE and class BCE.

Target assignment follows YOLOv5: a ground-truth box is matched to every anchor whose width and
height ratios to the box are all below ``anchor_t`` (on every level), and to its own grid cell plus
the two neighbouring cells nearest to its centre (one horizontal, one vertical), so one box trains
up to 3 cells per matched anchor.

Coordinate frames: targets are ``[image, class, cx, cy, w, h]`` normalised to the input image;
inside the loss every level works in its own grid units (cell size = the level's stride).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from wtkit.training.hyp import Hyp

#: Objectness loss weights of the P3, P4, P5 levels.
LAYER_BALANCE: tuple[float, ...] = (4.0, 1.0, 0.4)

# Cell offsets, in units of the 0.5 neighbourhood threshold: own cell, left, up, right, down.
_OFFSETS = ((0, 0), (1, 0), (0, 1), (-1, 0), (0, -1))


def bbox_ciou(box1: torch.Tensor, box2: torch.Tensor, eps: float = 1e-7) -> torch.Tensor:
    """Complete IoU of paired boxes in ``cx, cy, w, h`` (any common unit).

    CIoU = IoU - d²/c² - α·v, with d the centre distance, c the diagonal of the smallest enclosing
    box, v = 4/π²·(atan(w2/h2) - atan(w1/h1))² and α = v / (1 - IoU + v), α without gradient.

    Args:
        box1: [n, 4] predicted boxes.
        box2: [n, 4] target boxes.

    Returns:
        [n] CIoU values in (-1.5, 1].
    """
    (x1, y1, w1, h1), (x2, y2, w2, h2) = box1.unbind(-1), box2.unbind(-1)
    h1, h2 = h1 + eps, h2 + eps
    l1, r1, t1, b1 = x1 - w1 / 2, x1 + w1 / 2, y1 - h1 / 2, y1 + h1 / 2
    l2, r2, t2, b2 = x2 - w2 / 2, x2 + w2 / 2, y2 - h2 / 2, y2 + h2 / 2
    inter = (torch.minimum(r1, r2) - torch.maximum(l1, l2)).clamp(0) * (
        torch.minimum(b1, b2) - torch.maximum(t1, t2)
    ).clamp(0)
    union = w1 * h1 + w2 * h2 - inter + eps
    iou = inter / union
    cw = torch.maximum(r1, r2) - torch.minimum(l1, l2)
    ch = torch.maximum(b1, b2) - torch.minimum(t1, t2)
    c2 = cw**2 + ch**2 + eps
    rho2 = (x2 - x1) ** 2 + (y2 - y1) ** 2
    v = (4 / math.pi**2) * (torch.atan(w2 / h2) - torch.atan(w1 / h1)) ** 2
    with torch.no_grad():
        alpha = v / (v - iou + (1 + eps))
    return iou - (rho2 / c2 + v * alpha)


def scaled_gains(hyp: Hyp, nc: int, imgsz: int, nl: int = 3) -> tuple[float, float, float]:
    """Loss gains (box, obj, cls) rescaled for the class count, image size and number of levels.

    The hyperparameter file's gains are tuned for 80 classes, 640 px and 3 levels.
    """
    layers = 3 / nl
    return hyp.box * layers, hyp.obj * (imgsz / 640) ** 2 * layers, hyp.cls * nc / 80 * layers


@dataclass(frozen=True)
class Targets:
    """The predictions-to-targets match of one level (n matched pairs).

    Attributes:
        image, anchor, gy, gx: [n] long indices into the level's (B, na, ny, nx) grid.
        box: [n, 4] target ``cx, cy, w, h`` in grid units, cx/cy relative to the cell's corner.
        anchor_wh: [n, 2] the matched anchor's size in grid units.
        cls: [n] long class ids.
    """

    image: torch.Tensor
    anchor: torch.Tensor
    gy: torch.Tensor
    gx: torch.Tensor
    box: torch.Tensor
    anchor_wh: torch.Tensor
    cls: torch.Tensor


def build_targets(
    shapes: list[tuple[int, int]], anchors: torch.Tensor, targets: torch.Tensor, anchor_t: float = 4.0
) -> list[Targets]:
    """Assign ground-truth boxes to (anchor, cell) slots on every level.

    Args:
        shapes: (ny, nx) grid size per level.
        anchors: [nl, na, 2] anchor sizes in grid units of their level.
        targets: [nt, 6] ``image, class, cx, cy, w, h`` (box normalised to the input image).
        anchor_t: a box matches an anchor when max(w/aw, aw/w, h/ah, ah/h) < anchor_t.

    Returns:
        One :class:`Targets` per level.
    """
    device = targets.device
    offsets = torch.tensor(_OFFSETS, device=device, dtype=torch.float32) * 0.5  # [5, 2] (x, y)
    out = []
    for (ny, nx), anc in zip(shapes, anchors, strict=True):
        scale = torch.tensor([nx, ny, nx, ny], device=device, dtype=torch.float32)
        box = targets[:, 2:6] * scale  # [nt, 4] grid units
        ratio = box[None, :, 2:4] / anc[:, None, :]  # [na, nt, 2]
        ok = torch.maximum(ratio, 1 / ratio).amax(2) < anchor_t  # [na, nt]
        a_idx, t_idx = ok.nonzero(as_tuple=True)
        box, tgt = box[t_idx], targets[t_idx]
        gxy = box[:, :2]
        inv = torch.tensor([nx, ny], device=device, dtype=torch.float32) - gxy
        near_lo = (gxy % 1 < 0.5) & (gxy > 1)  # left (x) / up (y) neighbour
        near_hi = (inv % 1 < 0.5) & (inv > 1)  # right (x) / down (y) neighbour
        use = torch.stack(
            [torch.ones_like(near_lo[:, 0]), near_lo[:, 0], near_lo[:, 1], near_hi[:, 0], near_hi[:, 1]]
        )  # [5, m]
        o_idx, m_idx = use.nonzero(as_tuple=True)
        gxy_m = gxy[m_idx]
        cell = (gxy_m - offsets[o_idx]).long()
        gx = cell[:, 0].clamp_(0, nx - 1)
        gy = cell[:, 1].clamp_(0, ny - 1)
        rel = gxy_m - torch.stack([gx, gy], 1).to(gxy_m.dtype)
        out.append(
            Targets(
                image=tgt[m_idx, 0].long(),
                anchor=a_idx[m_idx],
                gy=gy,
                gx=gx,
                box=torch.cat([rel, box[m_idx, 2:4]], 1),
                anchor_wh=anc[a_idx[m_idx]],
                cls=tgt[m_idx, 1].long(),
            )
        )
    return out


class FocalLoss(nn.Module):
    """Focal modulation of a mean BCE-with-logits loss (used when ``fl_gamma > 0``)."""

    def __init__(self, bce: nn.BCEWithLogitsLoss, gamma: float, alpha: float = 0.25) -> None:
        super().__init__()
        self.bce = nn.BCEWithLogitsLoss(pos_weight=bce.pos_weight, reduction="none")
        self.gamma, self.alpha = gamma, alpha

    def forward(self, pred: torch.Tensor, true: torch.Tensor) -> torch.Tensor:
        loss = self.bce(pred, true)
        p = torch.sigmoid(pred)
        p_t = true * p + (1 - true) * (1 - p)
        alpha_t = true * self.alpha + (1 - true) * (1 - self.alpha)
        return (loss * alpha_t * (1.0 - p_t) ** self.gamma).mean()


class YoloLoss:
    """Callable computing the training loss of a YOLOv5 model's raw outputs.

    Args:
        anchors: [nl, na, 2] anchors in grid units (the Detect layer's ``anchors`` buffer).
        nc: number of classes.
        hyp: hyperparameters (``box``, ``obj``, ``cls``, ``*_pw``, ``anchor_t``, ``fl_gamma``).
        imgsz: training image size, for rescaling the gains (:func:`scaled_gains`).
        label_smoothing: ε; class targets become 1 - ε/2 and ε/2.
    """

    def __init__(self, anchors: torch.Tensor, nc: int, hyp: Hyp, imgsz: int = 640, label_smoothing: float = 0.0):
        self.anchors = anchors.detach().clone().float()
        self.nl, self.na = self.anchors.shape[:2]
        self.nc = nc
        self.anchor_t = hyp.anchor_t
        self.box_gain, self.obj_gain, self.cls_gain = scaled_gains(hyp, nc, imgsz, self.nl)
        device = self.anchors.device
        self.bce_cls = nn.BCEWithLogitsLoss(pos_weight=torch.tensor([hyp.cls_pw], device=device))
        self.bce_obj = nn.BCEWithLogitsLoss(pos_weight=torch.tensor([hyp.obj_pw], device=device))
        if hyp.fl_gamma > 0:
            self.bce_cls = FocalLoss(self.bce_cls, hyp.fl_gamma)
            self.bce_obj = FocalLoss(self.bce_obj, hyp.fl_gamma)
        self.cls_pos, self.cls_neg = 1.0 - 0.5 * label_smoothing, 0.5 * label_smoothing
        self.balance = LAYER_BALANCE if self.nl == 3 else (4.0, 1.0, 0.25, 0.06, 0.02)[: self.nl]

    def to(self, device: torch.device | str) -> YoloLoss:
        """Move the anchors and criteria to ``device``."""
        self.anchors = self.anchors.to(device)
        for crit in (self.bce_cls, self.bce_obj):
            crit.to(device)
        return self

    def __call__(self, preds: list[torch.Tensor], targets: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Loss of one batch.

        Args:
            preds: per level, raw logits [B, na, ny, nx, 5 + nc] (channels x, y, w, h, obj, classes).
            targets: [nt, 6] ``image, class, cx, cy, w, h`` normalised.

        Returns:
            ``(loss, items)``: the total loss (scalar, multiplied by the batch size, as SGD's
            learning rates expect) and the detached [3] (box, obj, cls) components after gains.
        """
        device = preds[0].device
        targets = targets.to(device=device, dtype=torch.float32)
        anchors = self.anchors.to(device)
        shapes = [(int(p.shape[2]), int(p.shape[3])) for p in preds]
        matched = build_targets(shapes, anchors, targets, self.anchor_t)
        lbox = torch.zeros((), device=device)
        lobj = torch.zeros((), device=device)
        lcls = torch.zeros((), device=device)
        for level, (pi, t) in enumerate(zip(preds, matched, strict=True)):
            pi = pi.float()
            tobj = torch.zeros(pi.shape[:4], device=device)
            n = t.image.shape[0]
            if n:
                ps = pi[t.image, t.anchor, t.gy, t.gx]  # [n, 5 + nc]
                pxy = ps[:, :2].sigmoid() * 2 - 0.5
                pwh = (ps[:, 2:4].sigmoid() * 2) ** 2 * t.anchor_wh
                iou = bbox_ciou(torch.cat([pxy, pwh], 1), t.box)
                lbox = lbox + (1.0 - iou).mean()
                tobj[t.image, t.anchor, t.gy, t.gx] = iou.detach().clamp(0).to(tobj.dtype)
                if self.nc > 1:
                    tcls = torch.full_like(ps[:, 5:], self.cls_neg)
                    tcls[torch.arange(n, device=device), t.cls] = self.cls_pos
                    lcls = lcls + self.bce_cls(ps[:, 5:], tcls)
            lobj = lobj + self.bce_obj(pi[..., 4], tobj) * self.balance[level]
        lbox = lbox * self.box_gain
        lobj = lobj * self.obj_gain
        lcls = lcls * self.cls_gain
        bs = preds[0].shape[0]
        return (lbox + lobj + lcls) * bs, torch.stack([lbox, lobj, lcls]).detach()
