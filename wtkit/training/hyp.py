"""Training hyperparameters (:class:`Hyp`) and their YAML file.

The defaults live in ``wtkit/training/hyp_scratch_low.yaml``; they equal YOLOv5's low-augmentation
set (``hyp.scratch-low.yaml``), so a YOLOv5 hyperparameter file can be passed to ``--hyp`` as it
is. A file may give any subset of the keys; the others keep their defaults.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from wtkit.config import check_value, from_mapping, load_yaml_mapping
from wtkit.errors import ConfigError

DEFAULT_HYP_PATH = Path(__file__).with_name("hyp_scratch_low.yaml")


@dataclass(frozen=True)
class Hyp:
    """Optimiser, loss and augmentation hyperparameters (meanings in ``hyp_scratch_low.yaml``).

    Learning rates are per image-batch step of SGD; augmentation gains are fractions unless the
    name says degrees; probabilities are in 0..1.
    """

    lr0: float = 0.01
    lrf: float = 0.01
    momentum: float = 0.937
    weight_decay: float = 0.0005
    warmup_epochs: float = 3.0
    warmup_momentum: float = 0.8
    warmup_bias_lr: float = 0.1
    box: float = 0.05
    cls: float = 0.5
    cls_pw: float = 1.0
    obj: float = 1.0
    obj_pw: float = 1.0
    iou_t: float = 0.20
    anchor_t: float = 4.0
    fl_gamma: float = 0.0
    hsv_h: float = 0.015
    hsv_s: float = 0.7
    hsv_v: float = 0.4
    degrees: float = 0.0
    translate: float = 0.1
    scale: float = 0.5
    shear: float = 0.0
    perspective: float = 0.0
    flipud: float = 0.0
    fliplr: float = 0.5
    mosaic: float = 1.0
    mixup: float = 0.0
    copy_paste: float = 0.0
    blur: float = 0.01
    median_blur: float = 0.01
    to_gray: float = 0.01
    clahe: float = 0.01

    def __post_init__(self) -> None:
        check_value("lr0", self.lr0, lo=0.0)
        check_value("lrf", self.lrf, lo=0.0, hi=1.0)
        check_value("momentum", self.momentum, lo=0.0, hi=1.0)
        check_value("warmup_momentum", self.warmup_momentum, lo=0.0, hi=1.0)
        for name in ("weight_decay", "warmup_epochs", "warmup_bias_lr", "box", "cls", "obj", "cls_pw", "obj_pw",
                     "fl_gamma", "degrees", "shear"):
            check_value(name, getattr(self, name), lo=0.0)
        check_value("anchor_t", self.anchor_t, lo=1.0)
        for name in ("hsv_h", "hsv_s", "hsv_v", "translate", "flipud", "fliplr", "mosaic", "mixup", "blur",
                     "median_blur", "to_gray", "clahe"):
            check_value(name, getattr(self, name), lo=0.0, hi=1.0)
        check_value("scale", self.scale, lo=0.0, hi=0.95)
        check_value("perspective", self.perspective, lo=0.0, hi=0.001)
        if self.copy_paste != 0.0:
            raise ConfigError(f"copy_paste: {self.copy_paste:g} is not supported (needs segment labels; use 0)")

    def to_dict(self) -> dict[str, float]:
        """The hyperparameters as a plain mapping (for ``config.yaml`` and checkpoints)."""
        return dataclasses.asdict(self)


def load_hyp(path: str | Path | None = None) -> Hyp:
    """Read hyperparameters from ``path`` (a flat YAML mapping), or the defaults when ``None``.

    Raises:
        ConfigError: unreadable file, unknown key or out-of-range value (naming the file and key).
    """
    source = DEFAULT_HYP_PATH if path is None else Path(path)
    mapping = load_yaml_mapping(source)
    try:
        return from_mapping(Hyp, mapping)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
