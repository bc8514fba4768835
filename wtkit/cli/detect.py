"""`wtkit detect`: run a YOLOv5 checkpoint on images, a folder, a glob or a video."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from wtkit.cli._app import app, console, handles_errors


@app.command("detect")
@handles_errors
def detect(
    source: Annotated[
        str, typer.Argument(metavar="SOURCE", help="Image, folder, glob pattern (quote it) or video file.")
    ],
    weights: Annotated[
        str,
        typer.Option("--weights", "-w", help="Checkpoint path, hub name (yolov5n … yolov5x), URL or .onnx export."),
    ],
    imgsz: Annotated[int, typer.Option("--imgsz", help="Inference size in pixels (multiple of 32).")] = 640,
    conf: Annotated[float, typer.Option("--conf", help="Confidence threshold.")] = 0.25,
    iou: Annotated[float, typer.Option("--iou", help="NMS IoU threshold.")] = 0.45,
    max_det: Annotated[int, typer.Option("--max-det", help="Maximum detections per image.")] = 300,
    device: Annotated[str, typer.Option("--device", help="auto, cpu, cuda or cuda:N.")] = "auto",
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder \\[default: runs/detect/exp, exp2, …].", file_okay=False)
    ] = None,
    save_txt: Annotated[bool, typer.Option("--save-txt", help="Write YOLO txt predictions to OUT/labels/.")] = False,
    save_conf: Annotated[bool, typer.Option("--save-conf", help="Add the confidence to each txt row.")] = False,
    save_json: Annotated[bool, typer.Option("--save-json", help="Write COCO results OUT/predictions.json.")] = False,
    nosave: Annotated[bool, typer.Option("--nosave", help="Do not write annotated images/videos.")] = False,
    batch: Annotated[int, typer.Option("--batch", "--batch-size", help="Images per forward pass.")] = 8,
    weights_dir: Annotated[
        Path | None,
        typer.Option("--weights-dir", help="Cache for hub downloads \\[default: $WTKIT_WEIGHTS_DIR or torch.hub's]."),
    ] = None,
    compile: Annotated[
        bool,
        typer.Option("--compile", help="torch.compile the model: ~20 s at start, faster per image (large jobs)."),
    ] = False,
) -> None:
    """Detect turbine parts (or any trained classes) and draw the boxes."""
    from wtkit.detect.run import DetectConfig, run_detect
    from wtkit.detect.settings import DetectorSettings
    from wtkit.errors import ConfigError
    from wtkit.fsio import check_writable

    if not source.strip():
        raise ConfigError("SOURCE: empty (expected an image, a folder, a glob pattern or a video file)")
    check_writable(out if out is not None else Path("runs") / "detect", is_dir=True, field="--out")
    if weights_dir is not None:
        check_writable(weights_dir, is_dir=True, field="--weights-dir")
    cfg = DetectConfig(
        source=source,
        detector=DetectorSettings(weights, imgsz=imgsz, conf=conf, iou=iou, max_det=max_det, device=device,
                                  compile=compile),
        out=str(out) if out is not None else None,
        save_images=not nosave,
        save_txt=save_txt,
        save_conf=save_conf,
        save_json=save_json,
        batch=batch,
        weights_dir=str(weights_dir) if weights_dir is not None else None,
    )
    bar = Progress(TextColumn("detect"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=console)
    task = bar.add_task("images", total=None)

    def progress(done: int, total: int) -> None:
        if not bar.live.is_started:
            bar.start()
        bar.update(task, completed=done, total=total)

    try:
        summary = run_detect(cfg, progress=progress)
    finally:
        if bar.live.is_started:
            bar.stop()
    rate = summary.images / summary.seconds if summary.seconds > 0 else 0.0
    console.print(
        f"{summary.images} images, {summary.detections} detections in {summary.seconds:.1f} s "
        f"({rate:.1f} img/s); skipped {summary.skipped} unreadable; results in {summary.out_dir}",
        highlight=False,
        soft_wrap=True,
    )
    if summary.per_class:
        table = Table(title="detections per class", title_justify="left")
        table.add_column("class")
        table.add_column("count", justify="right")
        for name, count in summary.per_class.items():
            table.add_row(name, str(count))
        console.print(table)
