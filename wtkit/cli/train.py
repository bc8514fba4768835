"""`wtkit train-detector`: train or fine-tune the YOLOv5 turbine detector."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from wtkit.cli._app import app, console, handles_errors
from wtkit.errors import ConfigError


class Cache(str, Enum):
    ram = "ram"
    disk = "disk"


@app.command("train-detector")
@handles_errors
def train_detector(
    data: Annotated[
        Path | None, typer.Option("--data", help="Dataset data.yaml (YOLOv5 format, train and val splits).")
    ] = None,
    weights: Annotated[
        str, typer.Option(help="Initial weights: hub name (yolov5s), checkpoint path, or 'scratch'.")
    ] = "yolov5s",
    cfg: Annotated[
        str | None, typer.Option(help="Model size (yolov5n/s/m/l/x) or model YAML (default: from the weights).")
    ] = None,
    hyp: Annotated[Path | None, typer.Option(help="Hyperparameter YAML (default: the YOLOv5 hyp.scratch-low values).")]
    = None,
    epochs: Annotated[
        int | None, typer.Option(help="Training epochs (default: 50; with --resume: the run's, or a new total).")
    ] = None,
    imgsz: Annotated[int, typer.Option("--imgsz", "--img", help="Train/val image size in pixels (multiple of 32).")]
    = 640,
    batch: Annotated[int, typer.Option("--batch", "--batch-size", help="Images per batch (all processes).")] = 16,
    freeze: Annotated[int, typer.Option(help="Freeze layers 0..N-1 (10 = backbone; 0 = none).")] = 10,
    device: Annotated[str, typer.Option(help="auto, cpu, cuda or cuda:N.")] = "auto",
    workers: Annotated[int, typer.Option(help="DataLoader workers per process.")] = 2,
    project: Annotated[Path, typer.Option(help="Folder of runs.")] = Path("runs/detect"),
    name: Annotated[str, typer.Option(help="Run name (a number is appended if it exists).")] = "exp",
    exist_ok: Annotated[bool, typer.Option("--exist-ok", help="Reuse PROJECT/NAME if it exists.")] = False,
    resume: Annotated[
        bool,
        typer.Option("--resume", help="Resume the run of PATH (a last.pt) or, without PATH, the newest under PROJECT."),
    ] = False,
    patience: Annotated[int, typer.Option(help="Stop after N epochs without improvement (0 = never).")] = 20,
    seed: Annotated[int, typer.Option(help="Global seed.")] = 0,
    cache: Annotated[Cache | None, typer.Option(help="Cache resized training images in 'ram' or on 'disk'.")] = None,
    close_mosaic: Annotated[int, typer.Option(help="Turn mosaic off for the last N epochs.")] = 10,
    cos_lr: Annotated[bool, typer.Option("--cos-lr", help="Cosine instead of linear LR decay.")] = False,
    plots: Annotated[bool, typer.Option(help="Write plots.")] = True,
    path: Annotated[Path | None, typer.Argument(help="With --resume: the last.pt to resume.", show_default=False)]
    = None,
) -> None:
    """Train a YOLOv5 detector (transfer learning with a frozen backbone by default)."""
    from wtkit.fsio import check_writable
    from wtkit.training.config import TrainConfig
    from wtkit.training.engine import TrainProgress
    from wtkit.training.engine import train as run
    from wtkit.training.setup import dist_env

    if path is not None and not resume:
        raise ConfigError(f"unexpected argument {path} (to resume a run: --resume {path})")
    if data is None and not resume:
        raise ConfigError("--data: missing (the dataset's data.yaml)")
    if seed < 0:
        raise ConfigError(f"--seed: {seed} is below 0 (expected a value >= 0)")
    if name.strip() in ("", ".", ".."):
        raise ConfigError(f"--name: {name!r} is not a run name (expected a folder name like exp)")
    if path is not None:  # the run folder of PATH (RUN/weights/last.pt)
        check_writable(path.resolve().parent.parent, is_dir=True, field="--resume")
    else:
        check_writable(project, is_dir=True, field="--project")
    config = TrainConfig(
        data=str(data or ""), weights=weights, cfg=cfg, hyp=str(hyp) if hyp else None,
        epochs=50 if epochs is None else epochs, imgsz=imgsz,
        batch=batch, freeze=freeze, device=device, workers=workers, project=str(project), name=name,
        exist_ok=exist_ok, resume=(str(path) if path else "latest") if resume else None, patience=patience,
        seed=seed, cache=cache.value if cache else None,
        close_mosaic=close_mosaic, cos_lr=cos_lr, plots=plots,
    )
    rank = dist_env()[0]
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[info]}"),
               TimeElapsedColumn())
    with Progress(*columns, console=console, transient=True, disable=rank != 0) as bar:
        task = bar.add_task("starting", total=None, info="")

        def on_progress(p: TrainProgress) -> None:
            if p.phase == "train":
                info = "loss box {:.4f} obj {:.4f} cls {:.4f}".format(*p.losses)
                bar.update(task, description=f"epoch {p.epoch}/{p.epochs}", completed=p.batch, total=p.batches,
                           info=info)
            elif p.phase == "val":
                bar.update(task, description=f"val {p.epoch}/{p.epochs}", completed=p.batch, total=p.batches, info="")
            else:
                m = p.metrics or {}
                bar.console.print(f"epoch {p.epoch}/{p.epochs}  mAP50 {m.get('map50', 0):.3f}  "
                                  f"mAP50-95 {m.get('map50_95', 0):.3f}  P {m.get('precision', 0):.3f}  "
                                  f"R {m.get('recall', 0):.3f}")

        result = run(config, progress=on_progress, resume_epochs=epochs if resume else None)
    if rank != 0:
        return
    table = Table(title=f"train-detector: {result.run_dir}", show_header=True)
    for col in ("class", "P", "R", "mAP50", "mAP50-95"):
        table.add_column(col, justify="right" if col != "class" else "left")
    m = result.metrics
    table.add_row("all", *(f"{m.get(k, 0):.3f}" for k in ("precision", "recall", "map50", "map50_95")))
    for cls_name, cm in result.per_class.items():
        table.add_row(cls_name, *(f"{cm[k]:.3f}" for k in ("precision", "recall", "map50", "map")))
    console.print(table)
    stop = " (early stop)" if result.stopped_early else ""
    console.print(f"{result.epochs_completed} epochs{stop} in {result.seconds:.0f}s; best epoch {result.best_epoch}; "
                  f"weights: {result.best}")
    from wtkit.training.dataset import issue_lines

    for split, issues in result.data_issues.items():  # unreadable images left out, images without labels
        for line in issue_lines(split, issues):
            console.print(line, style="yellow", highlight=False, soft_wrap=True)
