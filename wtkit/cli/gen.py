"""`wtkit gen-data`: render a labelled synthetic turbine dataset (YOLOv5 layout + COCO + manifest)."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, ProgressColumn, Task, TextColumn, TimeElapsedColumn
from rich.table import Table
from rich.text import Text

from wtkit.cli._app import app, console, handles_errors
from wtkit.errors import ConfigError

if TYPE_CHECKING:
    from wtkit.data.generate import GenSummary


class ImageFormat(str, Enum):
    jpg = "jpg"
    png = "png"


class _RateColumn(ProgressColumn):
    """Images per second of the running task."""

    def render(self, task: Task) -> Text:
        speed = task.finished_speed or task.speed
        return Text(f"{speed:5.1f} img/s" if speed else "  ... img/s", style="progress.data.speed")


@app.command("gen-data")
@handles_errors
def gen_data(
    out: Annotated[
        Path, typer.Option("--out", help="Dataset folder (created; must be empty unless --resume/--overwrite).")
    ],
    num_images: Annotated[int | None, typer.Option(help="Total number of images (default 100).")] = None,
    seed: Annotated[
        int | None, typer.Option(help="Global seed; image i uses default_rng((seed, i)) (default 0).")
    ] = None,
    workers: Annotated[int, typer.Option(help="Rendering processes.")] = 1,
    resolution: Annotated[str | None, typer.Option(help="Image size WIDTHxHEIGHT (default 640x480).")] = None,
    splits: Annotated[str | None, typer.Option(help="train,val,test fractions (default 0.8,0.1,0.1).")] = None,
    config: Annotated[
        Path | None,
        typer.Option(help="YAML: a DIR/config.yaml or a scene-ranges file (flags override it).", dir_okay=False),
    ] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue an interrupted run in DIR (or start it).")] = False,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Delete what gen-data wrote in DIR first.")] = False,
    shard: Annotated[str | None, typer.Option(help="I/N: make only images with index % N == I.")] = None,
    image_format: Annotated[ImageFormat | None, typer.Option(help="Image file format (default jpg).")] = None,
    min_pixels: Annotated[int | None, typer.Option(help="Fewest visible pixels of a label (default 20).")] = None,
    save_depth: Annotated[bool, typer.Option("--save-depth", help="Also write depth PNGs (uint16 cm).")] = False,
    save_masks: Annotated[bool, typer.Option("--save-masks", help="Also write part-id mask PNGs.")] = False,
) -> None:
    """Render a labelled synthetic dataset of wind turbines at sea and on land."""
    from wtkit.data.genconfig import load_gen_config, parse_resolution, parse_shard, parse_splits
    from wtkit.data.generate import generate_dataset, stored_config_path

    if resume and overwrite:
        raise ConfigError("--resume and --overwrite: choose one (--resume continues DIR, --overwrite replaces it)")
    overrides = {
        "num_images": num_images,
        "seed": seed,
        "resolution": parse_resolution(resolution) if resolution is not None else None,
        "splits": parse_splits(splits) if splits is not None else None,
        "image_format": image_format.value if image_format is not None else None,
        "min_pixels": min_pixels,
        "save_depth": True if save_depth else None,
        "save_masks": True if save_masks else None,
    }
    shard_in = parse_shard(shard) if shard is not None else (0, 1)
    base = config if config is not None else (stored_config_path(out) if resume else None)
    cfg = load_gen_config(base, overrides)
    mode = "resume" if resume else "overwrite" if overwrite else "new"
    columns = (TextColumn("gen-data"), BarColumn(), MofNCompleteColumn(), _RateColumn(), TimeElapsedColumn())
    bar = Progress(*columns, console=console)
    task = bar.add_task("images", total=None)

    def progress(done: int, total: int) -> None:
        if not bar.live.is_started:  # shown once the output folder passed its checks
            bar.start()
        bar.update(task, completed=done, total=total)

    try:
        summary = generate_dataset(cfg, out, workers=workers, shard=shard_in, mode=mode, progress=progress)
    finally:
        if bar.live.is_started:
            bar.stop()
    _print_summary(summary)


def _print_summary(summary: GenSummary) -> None:
    """Closing summary: counts per split and class, box sizes, time."""
    shard = "" if summary.shard == (0, 1) else f" (shard {summary.shard[0]}/{summary.shard[1]})"
    if not summary.generated:
        console.print(f"nothing to render{shard}: all {summary.skipped} images already present", highlight=False)
    else:
        console.print(
            f"rendered {summary.generated} images{shard} in {summary.seconds:.1f} s "
            f"({summary.images_per_s:.1f} img/s), {summary.labels} labels, skipped {summary.skipped} already present; "
            f"{summary.cpu_ms_per_image:.0f} ms CPU per image, peak worker memory {summary.peak_worker_rss_mb:.0f} MiB",
            highlight=False,
            soft_wrap=True,
        )
    if not summary.complete:
        console.print(
            f"{summary.missing} of {summary.num_images} images are still missing (other shards); the dataset is "
            "finalised by the run that completes it, or by --resume",
            highlight=False,
            soft_wrap=True,
        )
        return
    stats = summary.stats
    names = list(stats["box_size_px"])
    counts = Table(title="images and labelled instances", title_justify="left")
    for col in ("split", "images", "background", *names):
        counts.add_column(col, justify="left" if col == "split" else "right")
    for split, entry in stats["splits"].items():
        counts.add_row(
            split, str(entry["images"]), str(entry["background_images"]), *(str(entry["instances"][n]) for n in names)
        )
    console.print(counts)
    sizes = Table(title="box size sqrt(w*h) in pixels; COCO small < 32 <= medium < 96 <= large", title_justify="left")
    keys = ("count", "p5", "p25", "p50", "p75", "p95", "small", "medium", "large")
    for col in ("class", *keys):
        sizes.add_column(col, justify="left" if col == "class" else "right", no_wrap=True)
    for name, entry in stats["box_size_px"].items():
        sizes.add_row(name, *(f"{entry[k]:.0f}" if k in entry else "-" for k in keys))
    console.print(sizes)
    console.print(
        f"dataset: {summary.out / 'data.yaml'}   preview: {summary.out / 'preview.jpg'}",
        highlight=False,
        soft_wrap=True,
    )
