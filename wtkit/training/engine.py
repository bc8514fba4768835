"""Detector training: :func:`train` with YOLOv5's loss, optimiser, schedule and data.

One call trains a :class:`~wtkit.detect.model.YOLOv5` on any YOLOv5-format dataset and writes
``<project>/<name>/``: ``weights/last.pt`` and ``weights/best.pt`` (our checkpoint format, atomic
writes), ``results.csv``, ``config.yaml``, plots and TensorBoard scalars.

Differences from the reference on purpose (see ``docs/training.md``): BatchNorm layers of frozen
layers stay in eval mode, so their running statistics do not drift; leftover accumulated gradients
are applied at the end of every epoch, so an epoch is a self-contained unit and ``resume`` after a
kill reproduces an uninterrupted run.

Several processes (``torchrun --nproc_per_node N``) train with DistributedDataParallel: gloo on
CPU, nccl on CUDA; only rank 0 validates, logs and saves.

The settings are :class:`~wtkit.training.config.TrainConfig`; the model, data, run folder and
resume are set up by :mod:`wtkit.training.setup`; this module is the loop.
"""

from __future__ import annotations

import csv
import io
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from wtkit.config import dump_yaml, to_mapping
from wtkit.detect.model import YOLOv5
from wtkit.detect.weights import select_device  # the one device resolver (detect, eval, the env)
from wtkit.errors import ConfigError, WtkitError
from wtkit.fsio import atomic_write_text, remove_stale_temps
from wtkit.training.config import TrainConfig
from wtkit.training.dataset import issue_lines
from wtkit.training.ema import ModelEMA
from wtkit.training.hyp import load_hyp
from wtkit.training.loss import YoloLoss
from wtkit.training.optim import accumulate_steps, apply_warmup, build_optimizer, lr_lambda, warmup_iterations
from wtkit.training.setup import (
    build_data,
    build_model,
    dist_env,
    frozen_prefixes,
    load_resume,
    new_run_dir,
    resumed_hyp,
    resumed_model,
    rng_state,
    seed_everything,
    set_rng_state,
    set_train_mode,
    split_images,
)

logger = logging.getLogger(__name__)

CLIP_NORM = 10.0
"""Gradient-norm clipping threshold."""


class NonFiniteLossError(WtkitError):
    """The training loss became NaN or infinite; training stopped, the last checkpoint is kept."""


@dataclass(frozen=True)
class TrainProgress:
    """A progress event: ``phase`` is ``train`` (after a batch), ``val`` (after a validation batch)
    or ``epoch`` (after an epoch was validated and saved). Epochs count from 1."""

    phase: str
    epoch: int
    epochs: int
    batch: int
    batches: int
    losses: tuple[float, float, float] | None = None
    metrics: dict[str, float] | None = None


@dataclass
class TrainResult:
    """What a finished (or early-stopped) run produced."""

    run_dir: Path
    best: Path
    last: Path
    epochs_completed: int
    best_epoch: int
    best_fitness: float
    metrics: dict[str, float]
    per_class: dict[str, dict[str, float]]
    seconds: float
    stopped_early: bool
    rank: int = 0
    world_size: int = 1
    history: list[dict[str, float]] = field(default_factory=list)
    data_issues: dict[str, dict] = field(default_factory=dict)
    """Per split (``train``, ``val``): :meth:`~wtkit.training.dataset.ScanResult.issues` (unreadable images
    left out, images without a label file), with the first few file names."""


ProgressFn = Callable[[TrainProgress], None]

# -- the trainer ------------------------------------------------------------------------------------

RESULT_COLUMNS = (
    "epoch", "train/box_loss", "train/obj_loss", "train/cls_loss", "metrics/precision", "metrics/recall",
    "metrics/mAP_0.5", "metrics/mAP_0.5:0.95", "val/box_loss", "val/obj_loss", "val/cls_loss", "x/lr0",
    "x/lr1", "x/lr2", "time/epoch_s", "time/train_img_per_s",
)


class _Trainer:
    """Holds one run's objects; :meth:`run` is the epoch loop."""

    def __init__(self, config: TrainConfig, progress: ProgressFn | None, resume_epochs: int | None = None) -> None:
        self.t_start = time.perf_counter()
        self.rank, self.world, self.local_rank = dist_env()
        self.progress = progress if self.rank == 0 else None
        resume_ckpt = None
        if config.resume is not None:
            config, resume_ckpt = load_resume(config, resume_epochs)
        self.config = c = config
        if c.batch % self.world:
            raise ConfigError(f"batch: {c.batch} is not divisible by the {self.world} processes")
        self.device = select_device(c.device, self.local_rank)
        if self.world > 1 and not torch.distributed.is_initialized():
            backend = "nccl" if self.device.type == "cuda" else "gloo"
            if self.device.type == "cuda":
                torch.cuda.set_device(self.device)
            torch.distributed.init_process_group(backend=backend)
        seed_everything(c.seed + self.rank)
        self.hyp = resumed_hyp(resume_ckpt) if resume_ckpt else load_hyp(c.hyp)

        spec, train_images, val_images = split_images(c, self.rank)
        self.names = spec.names
        if resume_ckpt is not None:
            self.model = resumed_model(resume_ckpt, self.names)
            self.source = f"resumed from {c.resume}"
        else:
            self.model, self.source = build_model(c, self.names, spec.yaml_path)
        self.model.to(self.device)
        # NHWC on CPU: oneDNN's convolutions (forward and backward) measured 1.25-1.5x faster per iteration
        self.channels_last = self.device.type == "cpu"
        if self.channels_last:
            self.model.to(memory_format=torch.channels_last)
        from wtkit.detect.weights import freeze

        self.frozen = freeze(self.model, c.freeze) if c.freeze else []
        self.prefixes = frozen_prefixes(c.freeze)
        skip = frozenset(k for k in self.model.state_dict() if self.prefixes and k.startswith(self.prefixes))

        data = build_data(c, self.hyp, len(self.names), (train_images, val_images), int(max(self.model.stride)),
                          self.rank, self.world)
        self.train_ds, self.train_loader, self.nb = data.train_ds, data.train_loader, data.batches
        self.val_ds, self.val_loader = data.val_ds, data.val_loader

        self.loss_fn = YoloLoss(self.model.anchors, len(self.names), self.hyp, c.imgsz, c.label_smoothing)
        self.optimizer = build_optimizer(self.model, self.hyp, c.batch, c.optimizer)
        self.lf = lr_lambda(c.epochs, self.hyp.lrf, c.cos_lr)
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(self.optimizer, lr_lambda=self.lf)
        self.amp = self.device.type == "cuda"
        self.scaler = torch.amp.GradScaler("cuda", enabled=self.amp)
        self.ema = ModelEMA(self.model, skip=skip) if self.rank == 0 else None
        self.start_epoch, self.best_fitness, self.best_epoch = 0, -1.0, 0
        self.history: list[dict[str, float]] = []
        self.nw = warmup_iterations(self.hyp, self.nb)
        if resume_ckpt is not None:
            self._restore(resume_ckpt)
        if self.world > 1:
            self.ddp = nn.parallel.DistributedDataParallel(
                self.model, device_ids=[self.device.index] if self.device.type == "cuda" else None
            )
        else:
            self.ddp = self.model

        self.run_dir = Path(c.resume).resolve().parent.parent if resume_ckpt else new_run_dir(c, self.rank, self.world)
        self.weights_dir = self.run_dir / "weights"
        self.last, self.best = self.weights_dir / "last.pt", self.weights_dir / "best.pt"
        self.writer = None
        if self.rank == 0:
            self._start_outputs(resume_ckpt is not None)

    def _restore(self, ckpt: dict) -> None:
        st = ckpt["train_state"]
        self.optimizer.load_state_dict(st["optimizer"])
        self.scheduler.load_state_dict(st["scheduler"])
        if st.get("scaler"):
            self.scaler.load_state_dict(st["scaler"])
        if self.ema is not None:
            self.ema.ema.load_state_dict({k: v.to(torch.float32) if v.is_floating_point() else v
                                          for k, v in ckpt["model"].items()})
            self.ema.ema.to(self.device)
            self.ema.updates = int(st["ema_updates"])
        self.start_epoch = int(ckpt["epoch"])
        self.best_fitness, self.best_epoch = float(st["best_fitness"]), int(st["best_epoch"])
        self.history = [dict(r) for r in st["history"]]
        set_rng_state(st["rng"])
        logger.info("resuming at epoch %d/%d", self.start_epoch + 1, self.config.epochs)

    def _start_outputs(self, resumed: bool) -> None:
        remove_stale_temps(self.run_dir, recursive=True)  # left by a run killed while saving
        self.weights_dir.mkdir(parents=True, exist_ok=True)
        resolved = {**to_mapping(self.config), "hyperparameters": self.hyp.to_dict()}
        atomic_write_text(self.run_dir / "config.yaml", dump_yaml(resolved))
        if self.config.tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(log_dir=str(self.run_dir))
        if self.config.plots and not resumed:
            from wtkit.viz.train_plots import plot_labels

            plot_labels(self.train_ds.labels, self.names, self.run_dir / "labels.jpg")
        logger.info("%s; %d train / %d val images; freeze %d (%d tensors); run dir %s", self.source,
                    len(self.train_ds), len(self.val_ds or []), self.config.freeze, len(self.frozen), self.run_dir)
        logger.info("train data: %s", self.train_ds.scan.summary())
        for line in (line for split, issues in self.data_issues().items() for line in issue_lines(split, issues)):
            logger.warning("%s", line)

    def data_issues(self) -> dict[str, dict]:
        """Unreadable images and images without labels, per split (see :class:`TrainResult`)."""
        splits = {"train": self.train_ds, "val": self.val_ds}
        return {split: ds.scan.issues() for split, ds in splits.items() if ds is not None}

    # -- epoch ------------------------------------------------------------------------------------

    def train_one_epoch(self, epoch: int) -> tuple[np.ndarray, float, float]:
        """One pass over the training data. Returns (mean box/obj/cls losses [3], seconds, images/s)."""
        c, hyp = self.config, self.hyp
        t0 = time.perf_counter()
        mosaic = epoch < c.epochs - c.close_mosaic
        self.train_ds.set_epoch(epoch, mosaic)
        self.train_loader.sampler.set_epoch(epoch)
        set_train_mode(self.ddp, self.prefixes)
        accumulate = accumulate_steps(c.batch)
        last_step = epoch * self.nb - 1
        mean = torch.zeros(3)
        seen = 0
        self.optimizer.zero_grad(set_to_none=True)
        ni = epoch * self.nb - 1
        for i, (images, targets, _infos) in enumerate(self.train_loader):
            ni = i + self.nb * epoch
            x = images.to(self.device, non_blocking=True).float() / 255
            if self.channels_last:
                x = x.contiguous(memory_format=torch.channels_last)
            if ni <= self.nw:
                accumulate = apply_warmup(self.optimizer, hyp, ni, self.nw, self.lf(epoch), c.batch)
            with torch.autocast(self.device.type, enabled=self.amp):
                preds = self.ddp(x)
                loss, items = self.loss_fn(preds, targets.to(self.device))
            if self.world > 1:
                loss = loss * self.world
            self._check_finite(loss, epoch, i)
            self.scaler.scale(loss).backward()
            if ni - last_step >= accumulate:
                self._step()
                last_step = ni
            mean = (mean * i + items.cpu()) / (i + 1)
            seen += images.shape[0]
            if self.rank == 0 and (i + 1) % max(self.nb // 10, 1) == 0 and i + 1 < self.nb:
                elapsed = time.perf_counter() - t0
                logger.info("epoch %d/%d batch %d/%d: loss %.4f %.4f %.4f (%.1f img/s)", epoch + 1, c.epochs, i + 1,
                            self.nb, *mean.tolist(), seen * self.world / max(elapsed, 1e-9))
            if self.progress is not None:
                self.progress(TrainProgress("train", epoch + 1, c.epochs, i + 1, self.nb, tuple(mean.tolist())))
        if ni > last_step:  # apply gradients still accumulated at the end of the epoch
            self._step()
        seconds = time.perf_counter() - t0
        return mean.numpy(), seconds, seen * self.world / max(seconds, 1e-9)

    def _step(self) -> None:
        self.scaler.unscale_(self.optimizer)
        nn.utils.clip_grad_norm_(self.model.parameters(), max_norm=CLIP_NORM)
        self.scaler.step(self.optimizer)
        self.scaler.update()
        self.optimizer.zero_grad(set_to_none=True)
        if self.ema is not None:
            self.ema.update(self.model)

    def _check_finite(self, loss: torch.Tensor, epoch: int, batch: int) -> None:
        ok = torch.isfinite(loss.detach()).float()
        if self.world > 1:
            torch.distributed.all_reduce(ok, op=torch.distributed.ReduceOp.MIN)
        if ok.item() < 1:
            kept = f"the last good checkpoint is {self.last}" if self.last.exists() else "no checkpoint was written yet"
            raise NonFiniteLossError(
                f"non-finite training loss ({loss.item():g}) at epoch {epoch + 1}, batch {batch + 1}: training "
                f"stopped; {kept} (try a lower lr0 in --hyp)"
            )

    def validate(self, epoch: int):
        """Validate the EMA model (rank 0)."""
        from wtkit.training.validate import validate

        def on_batch(b: int, n: int) -> None:
            if self.progress is not None:
                self.progress(TrainProgress("val", epoch + 1, self.config.epochs, b, n))

        return validate(self.ema.ema, self.val_loader, self.names, self.device, loss_fn=self.loss_fn,
                        conf=self.config.val_conf, iou=self.config.val_iou, progress=on_batch)

    def save(self, epoch: int, improved: bool, metrics: dict[str, float]) -> None:
        """Write last.pt (with the training state) and, when the fitness improved, best.pt."""
        from wtkit.detect.weights import save_checkpoint

        args = {**to_mapping(self.config), "hyperparameters": self.hyp.to_dict()}
        train_state = {
            "model": {k: v.detach().cpu().contiguous().clone() for k, v in self.model.state_dict().items()},
            "optimizer": self.optimizer.state_dict(),
            "scheduler": self.scheduler.state_dict(),
            "scaler": self.scaler.state_dict() if self.amp else {},
            "ema_updates": self.ema.updates,
            "best_fitness": self.best_fitness,
            "best_epoch": self.best_epoch,
            "history": self.history,
            "rng": rng_state(),
        }
        common = {"names": self.names, "imgsz": self.config.imgsz, "args": args, "metrics": metrics,
                  "epoch": epoch + 1}
        save_checkpoint(self.last, self.ema.ema, half=False, extra={"train_state": train_state}, **common)
        if improved:
            save_checkpoint(self.best, self.ema.ema, half=True, **common)

    def _log_epoch(self, row: dict[str, float], val) -> None:
        self.history.append(row)
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=RESULT_COLUMNS, lineterminator="\n")
        w.writeheader()
        for r in self.history:
            w.writerow({k: (f"{r[k]:.6g}" if k != "epoch" else int(r[k])) for k in RESULT_COLUMNS})
        atomic_write_text(self.run_dir / "results.csv", buf.getvalue())
        if self.writer is not None:
            for k in RESULT_COLUMNS[1:]:
                self.writer.add_scalar(k, row[k], int(row["epoch"]))
            self.writer.flush()
        if self.config.plots:
            from wtkit.viz.train_plots import plot_batch, plot_results

            plot_results(self.history, self.run_dir / "results.png")
            if val.first_batch is not None:
                images, dets = val.first_batch
                plot_batch(images, None, self.names, self.run_dir / "val_batch0_pred.jpg", preds=dets)

    def _plot_first_batch(self) -> None:
        from wtkit.training.dataset import collate
        from wtkit.viz.train_plots import plot_batch

        self.train_ds.set_epoch(self.start_epoch, self.start_epoch < self.config.epochs - self.config.close_mosaic)
        n = min(16, len(self.train_ds))
        images, targets, _ = collate([self.train_ds[i] for i in range(n)])
        plot_batch(images, targets, self.names, self.run_dir / "train_batch0.jpg")

    # -- loop -------------------------------------------------------------------------------------

    def run(self) -> TrainResult:
        c = self.config
        stopped_early = False
        if self.rank == 0 and c.plots and self.start_epoch == 0:
            self._plot_first_batch()
        epoch = self.start_epoch - 1
        for epoch in range(self.start_epoch, c.epochs):
            losses, seconds, img_s = self.train_one_epoch(epoch)
            lrs = [g["lr"] for g in self.optimizer.param_groups]
            self.scheduler.step()
            stop = False
            if self.rank == 0:
                val = self.validate(epoch)
                m = val.metrics
                improved = m["fitness"] > self.best_fitness
                if improved:
                    self.best_fitness, self.best_epoch = m["fitness"], epoch + 1
                vl = val.loss if val.loss is not None else np.zeros(3)
                row = {
                    "epoch": epoch + 1, "train/box_loss": float(losses[0]), "train/obj_loss": float(losses[1]),
                    "train/cls_loss": float(losses[2]), "metrics/precision": m["precision"],
                    "metrics/recall": m["recall"], "metrics/mAP_0.5": m["map50"],
                    "metrics/mAP_0.5:0.95": m["map50_95"], "val/box_loss": float(vl[0]),
                    "val/obj_loss": float(vl[1]), "val/cls_loss": float(vl[2]), "x/lr0": lrs[0], "x/lr1": lrs[1],
                    "x/lr2": lrs[2], "time/epoch_s": seconds, "time/train_img_per_s": img_s,
                }
                self._log_epoch(row, val)
                per_class = val.result.to_json()["yolo"]["per_class"]
                self.save(epoch, improved, {**m, "per_class": per_class})
                logger.info("epoch %d/%d: loss %.4f %.4f %.4f, P %.3f R %.3f mAP50 %.3f mAP50-95 %.3f "
                            "(%.1fs, %.1f img/s)", epoch + 1, c.epochs, *losses, m["precision"], m["recall"],
                            m["map50"], m["map50_95"], seconds, img_s)
                stop = bool(c.patience) and (epoch + 1 - self.best_epoch) >= c.patience
                if self.progress is not None:
                    self.progress(TrainProgress("epoch", epoch + 1, c.epochs, self.nb, self.nb,
                                                tuple(float(v) for v in losses), m))
            if self.world > 1:
                box = [stop]
                torch.distributed.broadcast_object_list(box, src=0)
                stop = bool(box[0])
            if stop:
                stopped_early = True
                logger.info("early stop: no improvement for %d epochs (best epoch %d)", c.patience, self.best_epoch)
                break
        return self._finish(epoch + 1, stopped_early)

    def _finish(self, epochs_done: int, stopped_early: bool) -> TrainResult:
        from wtkit.detect.weights import load_checkpoint, save_checkpoint

        metrics: dict[str, float] = {}
        per_class: dict[str, dict[str, float]] = {}
        if self.rank == 0:
            if self.writer is not None:
                self.writer.close()
            ckpt = load_checkpoint(self.last)  # strip: keep the EMA weights (fp16), drop the training state
            final = YOLOv5(str(ckpt["size"]), nc=len(self.names), names=list(self.names))
            final.load_state_dict(ckpt["model"])
            save_checkpoint(self.last, final, names=self.names, imgsz=self.config.imgsz, args=ckpt["args"],
                            metrics=ckpt["metrics"], epoch=ckpt["epoch"], half=True)
            best_metrics = dict(load_checkpoint(self.best).get("metrics") or {})
            per_class = best_metrics.pop("per_class", {})
            metrics = {k: float(v) for k, v in best_metrics.items()}
        if self.world > 1:
            torch.distributed.barrier()
        return TrainResult(
            run_dir=self.run_dir, best=self.best, last=self.last, epochs_completed=epochs_done,
            best_epoch=self.best_epoch, best_fitness=self.best_fitness, metrics=metrics, per_class=per_class,
            seconds=time.perf_counter() - self.t_start, stopped_early=stopped_early, rank=self.rank,
            world_size=self.world, history=list(self.history), data_issues=self.data_issues(),
        )


def train(config: TrainConfig, progress: ProgressFn | None = None, resume_epochs: int | None = None) -> TrainResult:
    """Train (or resume) a YOLOv5 detector; see the module docstring for outputs.

    Args:
        config: the run's settings.
        progress: called on rank 0 after every batch, validation batch and epoch.
        resume_epochs: with ``config.resume``, train to this many epochs instead of the checkpoint's
            (the linear/cosine LR decay then ends at the new length).

    Raises:
        ConfigError, DataError, WeightsError: bad data.yaml, split, ``--cfg``, hyperparameters or
            weights (nothing is written then).
        NonFiniteLossError: the loss became NaN/inf; the last completed epoch's ``last.pt`` remains.
    """
    trainer = _Trainer(config, progress, resume_epochs)
    try:
        return trainer.run()
    finally:
        if trainer.writer is not None:
            trainer.writer.close()
