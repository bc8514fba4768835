"""YOLOv5 (v6.0+ layout) written out as explicit PyTorch modules.

The network keeps the official layer structure and ``state_dict`` key names
(``model.<i>.conv.weight``, ``model.24.anchors``, ...), so official YOLOv5 v6/v7 checkpoints
load with ``strict=True``. ``YOLOv5.model`` is an ``nn.ModuleList`` of 25 entries whose index is
the official ``model.<i>.`` prefix; the forward pass is written out with named tensors.

Tensor conventions: images are ``[B, 3, H, W]`` float in 0..1 (RGB), H and W multiples of 32.
Raw head maps are ``[B, na, ny, nx, 5 + nc]`` logits with the channel layout
``[x, y, w, h, obj, cls0, cls1, ...]``. Decoded predictions are ``[B, N, 5 + nc]``: box centre
and size (xywh) in input pixels, then objectness and class probabilities.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from wtkit.errors import ConfigError

#: (depth_multiple, width_multiple) per model size.
SIZES: dict[str, tuple[float, float]] = {
    "n": (0.33, 0.25),
    "s": (0.33, 0.50),
    "m": (0.67, 0.75),
    "l": (1.00, 1.00),
    "x": (1.33, 1.25),
}

#: Default anchors in pixels (w, h) for P3/8, P4/16, P5/32.
DEFAULT_ANCHORS: tuple[tuple[tuple[float, float], ...], ...] = (
    ((10, 13), (16, 30), (33, 23)),
    ((30, 61), (62, 45), (59, 119)),
    ((116, 90), (156, 198), (373, 326)),
)
STRIDES: tuple[float, float, float] = (8.0, 16.0, 32.0)

BN_EPS = 1e-3
BN_MOMENTUM = 0.03


def scale_width(channels: int, width_multiple: float, divisor: int = 8) -> int:
    """Channel count scaled by the width multiple and rounded up to a multiple of ``divisor``."""
    return int(math.ceil(channels * width_multiple / divisor) * divisor)


def scale_depth(repeats: int, depth_multiple: float) -> int:
    """Number of bottlenecks scaled by the depth multiple (at least 1)."""
    return max(round(repeats * depth_multiple), 1) if repeats > 1 else repeats


class Conv(nn.Module):
    """Conv2d (no bias) → BatchNorm2d → SiLU. After :meth:`fuse` the BN is folded into the conv.

    Args:
        c1: Input channels.
        c2: Output channels.
        k: Kernel size.
        s: Stride.
        p: Padding; ``k // 2`` when None.
    """

    def __init__(self, c1: int, c2: int, k: int = 1, s: int = 1, p: int | None = None) -> None:
        super().__init__()
        self.conv = nn.Conv2d(c1, c2, k, s, k // 2 if p is None else p, bias=False)
        self.bn: nn.Module = nn.BatchNorm2d(c2, eps=BN_EPS, momentum=BN_MOMENTUM)
        self.act = nn.SiLU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.bn(self.conv(x)))

    @torch.no_grad()
    def fuse(self) -> None:
        """Fold the BatchNorm (running statistics) into the conv weights and bias, in float64."""
        bn = self.bn
        if not isinstance(bn, nn.BatchNorm2d):
            return  # already fused
        conv = self.conv
        w = conv.weight.double()
        scale = bn.weight.double() / torch.sqrt(bn.running_var.double() + bn.eps)
        fused = nn.Conv2d(
            conv.in_channels,
            conv.out_channels,
            conv.kernel_size,
            conv.stride,
            conv.padding,
            groups=conv.groups,
            bias=True,
        ).to(device=w.device, dtype=conv.weight.dtype)
        fused.weight.copy_(w * scale.view(-1, 1, 1, 1))
        fused.bias.copy_(bn.bias.double() - bn.running_mean.double() * scale)
        fused.weight.requires_grad_(False)
        fused.bias.requires_grad_(False)
        self.conv = fused
        self.bn = nn.Identity()


class Bottleneck(nn.Module):
    """1×1 conv to ``int(c2 * e)`` channels, 3×3 conv to ``c2``; residual add iff shortcut and c1 == c2."""

    def __init__(self, c1: int, c2: int, shortcut: bool = True, e: float = 0.5) -> None:
        super().__init__()
        hidden = int(c2 * e)
        self.cv1 = Conv(c1, hidden, 1, 1)
        self.cv2 = Conv(hidden, c2, 3, 1)
        self.add = shortcut and c1 == c2

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.cv2(self.cv1(x))
        return x + y if self.add else y


class C3(nn.Module):
    """CSP block with 3 convs: ``cv3(cat[m(cv1(x)), cv2(x)])``, hidden width ``int(c2 * 0.5)``.

    Args:
        c1: Input channels.
        c2: Output channels.
        n: Number of bottlenecks in ``m``.
        shortcut: Residual connections inside the bottlenecks.
    """

    def __init__(self, c1: int, c2: int, n: int = 1, shortcut: bool = True) -> None:
        super().__init__()
        hidden = int(c2 * 0.5)
        self.cv1 = Conv(c1, hidden, 1, 1)
        self.cv2 = Conv(c1, hidden, 1, 1)
        self.cv3 = Conv(2 * hidden, c2, 1, 1)
        self.m = nn.Sequential(*(Bottleneck(hidden, hidden, shortcut, e=1.0) for _ in range(n)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.cv3(torch.cat((self.m(self.cv1(x)), self.cv2(x)), 1))


class SPPF(nn.Module):
    """Spatial pyramid pooling (fast): three chained 5×5 max-pools, concatenated with the input."""

    def __init__(self, c1: int, c2: int, k: int = 5) -> None:
        super().__init__()
        hidden = c1 // 2
        self.cv1 = Conv(c1, hidden, 1, 1)
        self.cv2 = Conv(hidden * 4, c2, 1, 1)
        self.m = nn.MaxPool2d(kernel_size=k, stride=1, padding=k // 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.cv1(x)
        p1 = self.m(x)
        p2 = self.m(p1)
        p3 = self.m(p2)
        return self.cv2(torch.cat((x, p1, p2, p3), 1))


class Concat(nn.Module):
    """Parameter-free slot: concatenate a list of tensors along the channel dimension."""

    def __init__(self, dim: int = 1) -> None:
        super().__init__()
        self.d = dim

    def forward(self, xs: list[torch.Tensor]) -> torch.Tensor:
        return torch.cat(xs, self.d)


class Detect(nn.Module):
    """Detection head: one 1×1 conv per level to ``na * (5 + nc)`` channels, plus anchor decoding.

    Attributes:
        anchors: Buffer ``[nl, na, 2]`` of anchor (w, h) in grid units of each level (pixels / stride).
        stride: Python floats (8, 16, 32), the stride of each level in input pixels.
        m: The three output convs (with bias), keys ``model.24.m.{0,1,2}``.

    In training mode :meth:`forward` returns the raw maps; in eval mode ``(decoded, raw)``.
    """

    def __init__(
        self,
        nc: int,
        channels: tuple[int, int, int],
        anchors: tuple[tuple[tuple[float, float], ...], ...] = DEFAULT_ANCHORS,
        strides: tuple[float, float, float] = STRIDES,
    ) -> None:
        super().__init__()
        self.nc = nc
        self.no = nc + 5
        self.nl = len(anchors)
        self.na = len(anchors[0])
        self.stride = tuple(float(s) for s in strides)
        grid_anchors = torch.tensor(anchors, dtype=torch.float32) / torch.tensor(self.stride).view(-1, 1, 1)
        self.register_buffer("anchors", grid_anchors)  # [nl, na, 2] grid units
        self.m = nn.ModuleList(nn.Conv2d(c, self.no * self.na, 1) for c in channels)

    @torch.no_grad()
    def initialize_biases(self) -> None:
        """Objectness and class priors on the conv biases (about 8 objects per 640² image, p(cls) 0.6/nc)."""
        for conv, s in zip(self.m, self.stride, strict=True):
            b = conv.bias.view(self.na, self.no)
            b[:, 4] += math.log(8 / (640 / s) ** 2)
            b[:, 5:] += math.log(0.6 / (self.nc - 0.99999))

    def _grid(self, level: int, ny: int, nx: int, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Cell offsets ``[1, na, ny, nx, 2]`` (index − 0.5) and anchors in pixels ``[1, na, 1, 1, 2]``.

        Rebuilt on every call (microseconds), so no state goes stale when shapes or anchors change.
        """
        ys = torch.arange(ny, device=x.device, dtype=x.dtype)
        xs = torch.arange(nx, device=x.device, dtype=x.dtype)
        gy, gx = torch.meshgrid(ys, xs, indexing="ij")
        grid = (torch.stack((gx, gy), 2) - 0.5).view(1, 1, ny, nx, 2).expand(1, self.na, ny, nx, 2)
        anchor_px = (self.anchors[level] * self.stride[level]).to(x.dtype).view(1, self.na, 1, 1, 2)
        return grid, anchor_px

    def forward(
        self, feats: list[torch.Tensor]
    ) -> list[torch.Tensor] | tuple[torch.Tensor, list[torch.Tensor]]:
        """Apply the head to ``[p3, p4, p5]``.

        Returns:
            Training mode: list of 3 raw maps ``[B, na, ny, nx, no]`` (logits).
            Eval mode: ``(decoded [B, N, no], raw maps)``, decoded as xy = (2σ − 0.5 + cell)·stride,
            wh = (2σ)²·anchor, objectness and classes as sigmoids; N = na·Σ ny·nx, levels P3, P4, P5.
        """
        raw: list[torch.Tensor] = []
        for conv, f in zip(self.m, feats, strict=True):
            bs, _, ny, nx = f.shape
            y = conv(f).view(bs, self.na, self.no, ny, nx).permute(0, 1, 3, 4, 2).contiguous()
            raw.append(y)
        if self.training:
            return raw
        decoded = []
        for level, y in enumerate(raw):
            bs, _, ny, nx, _ = y.shape
            grid, anchor_px = self._grid(level, ny, nx, y)
            s = y.sigmoid()
            xy = (s[..., :2] * 2 + grid) * self.stride[level]
            wh = (s[..., 2:4] * 2) ** 2 * anchor_px
            decoded.append(torch.cat((xy, wh, s[..., 4:]), -1).view(bs, -1, self.no))
        return torch.cat(decoded, 1), raw


class YOLOv5(nn.Module):
    """YOLOv5 v6.0+ detector (sizes n/s/m/l/x) with the official ``state_dict`` layout.

    Args:
        size: One of ``n``, ``s``, ``m``, ``l``, ``x``.
        nc: Number of classes.
        names: Optional class names (length ``nc``); defaults to ``"0"``, ``"1"``, ...

    Attributes:
        model: ``nn.ModuleList`` of 25 layers; the index is the official ``model.<i>.`` prefix.
            Slots 11 and 15 (``nn.Upsample``) and 12, 16, 19, 22 (:class:`Concat`) have no parameters.
        stride: ``tensor([8., 16., 32.])``, the output strides of P3, P4, P5.
        names: Class names, index = class id.
        imgsz: Training image size from the checkpoint, or None.
    """

    def __init__(
        self, size: str = "s", nc: int = 80, names: list[str] | tuple[str, ...] | None = None
    ) -> None:
        super().__init__()
        if size not in SIZES:
            raise ConfigError(f"model size: got {size!r}, expected one of {', '.join(SIZES)}")
        if not isinstance(nc, int) or nc < 1:
            raise ConfigError(f"nc: got {nc!r}, expected an integer >= 1")
        if names is not None and len(names) != nc:
            raise ConfigError(f"names: got {len(names)} names for nc={nc}")
        self.size = size
        self.nc = nc
        self.names = [str(n) for n in names] if names is not None else [str(i) for i in range(nc)]
        self.imgsz: int | None = None  # image size the weights were trained at, when known
        gd, gw = SIZES[size]

        def w(c: int) -> int:
            return scale_width(c, gw)

        def d(n: int) -> int:
            return scale_depth(n, gd)

        layers: list[nn.Module] = [
            Conv(3, w(64), 6, 2, 2),  # 0  P1/2
            Conv(w(64), w(128), 3, 2),  # 1  P2/4
            C3(w(128), w(128), d(3)),  # 2
            Conv(w(128), w(256), 3, 2),  # 3  P3/8
            C3(w(256), w(256), d(6)),  # 4  -> c4 (skip to 16)
            Conv(w(256), w(512), 3, 2),  # 5  P4/16
            C3(w(512), w(512), d(9)),  # 6  -> c6 (skip to 12)
            Conv(w(512), w(1024), 3, 2),  # 7  P5/32
            C3(w(1024), w(1024), d(3)),  # 8
            SPPF(w(1024), w(1024), 5),  # 9
            Conv(w(1024), w(512), 1, 1),  # 10 -> h10 (skip to 22)
            nn.Upsample(scale_factor=2.0, mode="nearest"),  # 11
            Concat(1),  # 12 [11, 6]
            C3(w(1024), w(512), d(3), shortcut=False),  # 13
            Conv(w(512), w(256), 1, 1),  # 14 -> h14 (skip to 19)
            nn.Upsample(scale_factor=2.0, mode="nearest"),  # 15
            Concat(1),  # 16 [15, 4]
            C3(w(512), w(256), d(3), shortcut=False),  # 17 P3 out
            Conv(w(256), w(256), 3, 2),  # 18
            Concat(1),  # 19 [18, 14]
            C3(w(512), w(512), d(3), shortcut=False),  # 20 P4 out
            Conv(w(512), w(512), 3, 2),  # 21
            Concat(1),  # 22 [21, 10]
            C3(w(1024), w(1024), d(3), shortcut=False),  # 23 P5 out
            Detect(nc, (w(256), w(512), w(1024))),  # 24
        ]
        self.model = nn.ModuleList(layers)
        self.stride = torch.tensor(STRIDES)
        self.detect.initialize_biases()

    @property
    def backbone(self) -> nn.ModuleList:
        """Layers 0–9 (a view; not registered twice)."""
        return self.model[:10]

    @property
    def head(self) -> nn.ModuleList:
        """Layers 10–23, the FPN/PAN neck before the detection head (a view)."""
        return self.model[10:24]

    @property
    def detect(self) -> Detect:
        """The detection head, layer 24."""
        return self.model[24]  # type: ignore[return-value]

    @property
    def anchors(self) -> torch.Tensor:
        """Anchors ``[3, 3, 2]`` in grid units (the ``model.24.anchors`` buffer)."""
        return self.detect.anchors

    def forward(self, x: torch.Tensor) -> list[torch.Tensor] | tuple[torch.Tensor, list[torch.Tensor]]:
        """Run the network on ``x`` ``[B, 3, H, W]`` (H, W multiples of 32).

        Returns:
            Training mode: the 3 raw maps ``[B, 3, H/s, W/s, 5 + nc]`` for s = 8, 16, 32.
            Eval mode: ``(decoded [B, N, 5 + nc], raw maps)``; see :meth:`Detect.forward`.
        """
        if x.ndim != 4 or x.shape[2] % 32 or x.shape[3] % 32:
            raise ValueError(f"expected input [B, 3, H, W] with H, W multiples of 32, got {tuple(x.shape)}")
        m = self.model
        x = m[1](m[0](x))
        x = m[2](x)
        c4 = m[4](m[3](x))  # P3/8 backbone features
        c6 = m[6](m[5](c4))  # P4/16 backbone features
        x = m[9](m[8](m[7](c6)))  # P5/32 after SPPF
        h10 = m[10](x)
        x = m[13](m[12]([m[11](h10), c6]))
        h14 = m[14](x)
        p3 = m[17](m[16]([m[15](h14), c4]))
        p4 = m[20](m[19]([m[18](p3), h14]))
        p5 = m[23](m[22]([m[21](p4), h10]))
        return m[24]([p3, p4, p5])

    def fuse(self) -> YOLOv5:
        """Fold every BatchNorm into its conv for inference (in place); returns ``self``."""
        for module in self.modules():
            if isinstance(module, Conv):
                module.fuse()
        return self

    @torch.no_grad()
    def calibrate_batchnorm(self, images: torch.Tensor) -> YOLOv5:
        """Set every BatchNorm's running statistics to those of one batch (in place); returns ``self``
        in eval mode. A randomly initialised network calibrated so gives outputs that depend on the
        image, as a trained one does (benchmarks and tests of untrained models)."""
        bns = [m for m in self.modules() if isinstance(m, nn.BatchNorm2d)]
        for bn in bns:
            bn.momentum = 1.0
        self.train()
        self(images)
        for bn in bns:
            bn.momentum = BN_MOMENTUM
        return self.eval()

    @property
    def is_fused(self) -> bool:
        """True once :meth:`fuse` has folded the BatchNorms."""
        return not any(isinstance(mod, nn.BatchNorm2d) for mod in self.modules())

    def num_params(self) -> int:
        """Total number of parameter elements."""
        return sum(p.numel() for p in self.parameters())


def size_from_state_dict(state_dict: dict[str, torch.Tensor]) -> str:
    """Model size (n/s/m/l/x) from the first conv's output channels of a YOLOv5 v6+ state_dict.

    Raises:
        ValueError: The keys are not those of a YOLOv5 v6+ P5 model.
    """
    w0 = state_dict.get("model.0.conv.weight")
    if w0 is None or w0.ndim != 4 or "model.24.anchors" not in state_dict or "model.25.anchors" in state_dict:
        raise ValueError("not a YOLOv5 v6+ (P5, 25-layer) state_dict: expected model.0.conv.weight … model.24.*")
    by_width = {scale_width(64, gw): size for size, (_, gw) in SIZES.items()}
    size = by_width.get(int(w0.shape[0]))
    if size is None:
        raise ValueError(f"unknown YOLOv5 width: model.0 has {w0.shape[0]} output channels")
    return size


def nc_from_state_dict(state_dict: dict[str, torch.Tensor]) -> int:
    """Number of classes from the head conv's output channels (``na * (5 + nc)``)."""
    anchors = state_dict["model.24.anchors"]
    na = int(anchors.shape[1])
    return int(state_dict["model.24.m.0.weight"].shape[0]) // na - 5
