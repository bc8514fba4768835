"""Setting up a training run: processes and seeds, the model, the data, the run folder, resume.

The pieces :class:`~wtkit.training.engine._Trainer` is built from, in the order it calls them (the
order matters: the model's random initialisation follows the seeding).
"""

from __future__ import annotations

import os
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from wtkit.config import from_mapping, load_yaml_mapping
from wtkit.data.yolo import DataSpec, list_images, load_data_yaml
from wtkit.detect.model import SIZES, YOLOv5
from wtkit.errors import ConfigError, WeightsError
from wtkit.fsio import next_run_dir
from wtkit.training.config import TrainConfig
from wtkit.training.dataset import YoloDataset, batches_per_epoch, make_loader, require_labels
from wtkit.training.ema import unwrap
from wtkit.training.hyp import Hyp

# -- processes, seeds and the model ---------------------------------------------------------------


def dist_env() -> tuple[int, int, int]:
    """(rank, world_size, local_rank) from the torchrun environment (0, 1, 0 without it)."""
    return int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1)), int(os.environ.get("LOCAL_RANK", 0))


def seed_everything(seed: int) -> None:
    """Seed Python, NumPy and torch (all devices)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def parse_cfg(cfg: str | None) -> tuple[str | None, int | None]:
    """(size letter or None, nc or None) of ``--cfg``: a size name or a model YAML file.

    Raises:
        ConfigError: neither a known size nor a readable model YAML.
    """
    if cfg is None:
        return None, None
    stem = Path(cfg).name.lower().removesuffix(".yaml").removesuffix(".yml")
    letter = stem.removeprefix("yolov5")
    path = Path(cfg)
    if not path.is_file():
        if letter in SIZES:
            return letter, None
        raise ConfigError(f"--cfg {cfg!r}: expected a model size (yolov5n/s/m/l/x) or a model YAML file")
    mapping = load_yaml_mapping(path)
    nc = mapping.get("nc")
    if nc is not None and (isinstance(nc, bool) or not isinstance(nc, int) or nc < 1):
        raise ConfigError(f"{path}: nc must be a positive integer, got {nc!r}")
    size = mapping.get("size")
    if size is None and "depth_multiple" in mapping and "width_multiple" in mapping:
        mult = (float(mapping["depth_multiple"]), float(mapping["width_multiple"]))
        size = next((k for k, v in SIZES.items() if v == mult), None)
        if size is None:
            raise ConfigError(f"{path}: depth/width multiples {mult} match no YOLOv5 size")
    size = size or (letter if letter in SIZES else None)
    if size not in SIZES:
        raise ConfigError(f"{path}: model size {size!r} unknown (expected one of {', '.join(SIZES)})")
    return str(size), nc


def find_last_checkpoint(project: str | Path) -> Path:
    """The most recently written ``*/weights/last.pt`` under ``project`` (for ``--resume``)."""
    found = sorted(Path(project).glob("*/weights/last.pt"), key=lambda p: p.stat().st_mtime)
    if not found:
        raise ConfigError(f"--resume: no {project}/*/weights/last.pt to resume")
    return found[-1]


def frozen_prefixes(n: int) -> tuple[str, ...]:
    """State-dict prefixes of the frozen layers ``model.0.`` … ``model.{n-1}.``."""
    return tuple(f"model.{i}." for i in range(n))


def set_train_mode(model: nn.Module, prefixes: tuple[str, ...]) -> None:
    """``model.train()``, then BatchNorm layers under ``prefixes`` back to eval (fixed statistics)."""
    model.train()
    if not prefixes:
        return
    for name, module in unwrap(model).named_modules():
        if isinstance(module, nn.modules.batchnorm._BatchNorm) and f"{name}.".startswith(prefixes):
            module.eval()


def build_model(config: TrainConfig, names: tuple[str, ...], data_yaml: str | Path) -> tuple[YOLOv5, str]:
    """The model to train and a line describing where its weights came from.

    Raises:
        ConfigError: ``--cfg`` names a class count other than the dataset's.
        WeightsError: unknown hub name, missing or corrupt weights file.
    """
    from wtkit.detect.weights import load_checkpoint, resolve_weights, transfer_state_dict

    nc = len(names)
    cfg_size, cfg_nc = parse_cfg(config.cfg)
    if cfg_nc is not None and cfg_nc != nc:
        raise ConfigError(f"--cfg {config.cfg}: nc {cfg_nc} does not match the {nc} classes of {data_yaml}")
    if config.weights == "scratch":
        size = cfg_size or "s"
        return YOLOv5(size, nc=nc, names=list(names)), f"yolov5{size} from scratch"
    path = resolve_weights(config.weights)
    ckpt = load_checkpoint(path)
    size = cfg_size or str(ckpt["size"])
    model = YOLOv5(size, nc=nc, names=list(names))
    loaded, skipped = transfer_state_dict(model, ckpt["model"])
    if loaded == 0:
        raise WeightsError(f"{path}: no tensor matches yolov5{size} (is it a YOLOv5 v6+ detection model?)")
    total = loaded + skipped
    return model, f"yolov5{size} from {path} ({loaded}/{total} tensors transferred)"


# -- resume -------------------------------------------------------------------------------------


def load_resume(config: TrainConfig, epochs: int | None) -> tuple[TrainConfig, dict]:
    """The configuration and checkpoint of the run ``config.resume`` names (``device`` and ``workers``
    from ``config``; ``epochs``, when given, a new schedule length).

    Raises:
        ConfigError: no such checkpoint, no training state in it, or all its epochs are done.
    """
    from wtkit.detect.weights import load_checkpoint

    path = find_last_checkpoint(config.project) if config.resume == "latest" else Path(config.resume)
    if not path.is_file():
        raise ConfigError(f"--resume: {path} not found")
    ckpt = load_checkpoint(path)
    if "train_state" not in ckpt or not isinstance(ckpt.get("args"), dict):
        raise ConfigError(f"--resume: {path} holds no training state (the run finished, or it is not a last.pt)")
    args = {k: v for k, v in ckpt["args"].items() if k != "hyperparameters"}
    args.update(resume=str(path), device=config.device, workers=config.workers)
    if epochs is not None:  # a new schedule length: the LR decay is re-planned to end at it
        args["epochs"] = epochs
    if int(ckpt["epoch"]) >= int(args["epochs"]):
        raise ConfigError(f"--resume: {path} already completed {ckpt['epoch']} of {args['epochs']} epochs "
                          "(pass a larger --epochs to train on)")
    return from_mapping(TrainConfig, args), ckpt


def resumed_hyp(ckpt: dict) -> Hyp:
    """The hyperparameters a checkpoint was trained with."""
    return from_mapping(Hyp, ckpt["args"]["hyperparameters"])


def resumed_model(ckpt: dict, names: tuple[str, ...]) -> YOLOv5:
    """The model of a ``last.pt`` with its training weights (not the EMA)."""
    model = YOLOv5(str(ckpt["size"]), nc=len(names), names=list(names))
    model.load_state_dict(ckpt["train_state"]["model"])
    return model


def rng_state() -> dict[str, Any]:
    """The Python, NumPy, torch and CUDA generators' states (plain tensors and numbers, for a checkpoint)."""
    np_state = np.random.get_state()
    return {
        "python": random.getstate(),
        "numpy": {"keys": torch.from_numpy(np_state[1].astype(np.int64)), "pos": int(np_state[2]),
                  "has_gauss": int(np_state[3]), "gauss": float(np_state[4])},
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
    }


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore what :func:`rng_state` saved."""
    random.setstate(tuple(v if not isinstance(v, list) else tuple(v) for v in state["python"]))
    n = state["numpy"]
    np.random.set_state(("MT19937", n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"], n["gauss"]))
    torch.set_rng_state(state["torch"])
    if state["cuda"] and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])

# -- data ---------------------------------------------------------------------------------------


def split_images(config: TrainConfig, rank: int = 0) -> tuple[DataSpec, list[Path], list[Path]]:
    """(the dataset, train images, val images) of ``config.data``; only rank 0 lists the val images.

    Raises:
        ConfigError, DataError: a bad ``data.yaml``, a missing ``train`` or ``val`` key, an empty split.
    """
    spec = load_data_yaml(config.data)
    for split in ("train", "val"):
        if split not in spec.splits:
            raise ConfigError(f"{spec.yaml_path}: missing key '{split}'")
    train_images = list_images(spec, "train")
    val_images = list_images(spec, "val") if rank == 0 else []
    return spec, train_images, val_images


@dataclass
class TrainData:
    """The datasets and loaders of a run (validation: rank 0 only, ``None`` elsewhere)."""

    train_ds: YoloDataset
    train_loader: torch.utils.data.DataLoader
    batches: int
    """Training batches per epoch of one process."""
    val_ds: YoloDataset | None
    val_loader: torch.utils.data.DataLoader | None


def build_data(
    config: TrainConfig, hyp: Hyp, nc: int, images: tuple[list[Path], list[Path]], stride: int, rank: int = 0,
    world: int = 1,
) -> TrainData:
    """Scan the splits and build the augmenting training loader and the rect validation loader.

    Raises:
        DataError: no usable image, or not one training image with a label file (nothing written yet).
    """
    c = config
    train_images, val_images = images
    batch_rank = c.batch // world
    train_ds = YoloDataset(train_images, nc, c.imgsz, hyp, augment=True, stride=stride, seed=c.seed, cache=c.cache,
                           workers=max(c.workers, 1))
    require_labels(train_ds.scan, "train")  # a missing labels/ folder: refused before anything is written
    train_loader = make_loader(train_ds, batch_rank, c.workers, shuffle=True, seed=c.seed, rank=rank,
                               world_size=world)
    batches = batches_per_epoch(len(train_ds), batch_rank, world)
    val_ds = val_loader = None
    if rank == 0:
        val_ds = YoloDataset(val_images, nc, c.imgsz, hyp, augment=False, rect=True, batch_size=batch_rank * 2,
                             stride=stride, workers=max(c.workers, 1))
        val_loader = make_loader(val_ds, batch_rank * 2, c.workers)
    return TrainData(train_ds, train_loader, batches, val_ds, val_loader)


# -- the run folder -----------------------------------------------------------------------------


def new_run_dir(config: TrainConfig, rank: int = 0, world: int = 1) -> Path:
    """``project/name`` (or the next free ``name2``, …), chosen by rank 0 and shared with the others."""
    run_dir = next_run_dir(config.project, config.name, config.exist_ok) if rank == 0 else None
    if world > 1:
        box = [str(run_dir) if run_dir else None]
        torch.distributed.broadcast_object_list(box, src=0)
        run_dir = Path(box[0])
    return Path(run_dir)
