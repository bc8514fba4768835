"""`wtkit import-masks`: photographs + semantic masks (WTA layout) -> a wtkit dataset."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from wtkit.cli._app import app, console, handles_errors

if TYPE_CHECKING:
    from wtkit.data.real import ImportSummary


@app.command("import-masks")
@handles_errors
def import_masks_command(
    images: Annotated[Path, typer.Option("--images", help="Folder of photographs.")],
    masks: Annotated[
        Path, typer.Option("--masks", help="Folder of semantic masks named like the photographs (<stem>.png).")
    ],
    out: Annotated[Path, typer.Option("--out", help="Dataset folder to create (empty or absent).")],
    split: Annotated[
        str | None,
        typer.Option(help="Split of the images not held out (default val; train when a site is held out)."),
    ] = None,
    val_site: Annotated[str | None, typer.Option(help="Site whose photographs form the val split.")] = None,
    test_site: Annotated[str | None, typer.Option(help="Site whose photographs form the test split.")] = None,
    site_pattern: Annotated[
        str, typer.Option(help="Regular expression; its first group in the file stem is the site.")
    ] = r"^([^_]+)_",
    link: Annotated[
        bool, typer.Option("--link", help="Symlink the photographs instead of copying them.")
    ] = False,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace what an earlier import-masks wrote in --out.")
    ] = False,
    workers: Annotated[int, typer.Option(help="Processes separating masks in parallel.")] = 1,
    blade_value: Annotated[int, typer.Option(help="Mask value of blade pixels.")] = 1,
    tower_value: Annotated[int, typer.Option(help="Mask value of tower pixels (tower, nacelle, hub).")] = 2,
    min_pixels: Annotated[int, typer.Option(help="Smallest blade or tower component kept (px).")] = 20,
) -> None:
    """Turn photographs and their semantic masks into a dataset with rotor, blade and tower boxes."""
    from wtkit.data.masks import SeparationConfig
    from wtkit.data.real import ImportConfig, import_masks

    cfg = ImportConfig(
        images=images,
        masks=masks,
        out=out,
        split=split,
        val_site=val_site,
        test_site=test_site,
        site_pattern=site_pattern,
        link=link,
        overwrite=overwrite,
        workers=workers,
        separation=SeparationConfig(blade_value=blade_value, tower_value=tower_value, min_pixels=min_pixels),
    )
    columns = (TextColumn("import-masks"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    bar = Progress(*columns, console=console, transient=True)
    task = bar.add_task("photographs", total=None)

    def progress(done: int, total: int) -> None:
        if not bar.live.is_started:
            bar.start()
        bar.update(task, completed=done, total=total)

    try:
        summary = import_masks(cfg, progress=progress)
    finally:
        if bar.live.is_started:
            bar.stop()
    _print_summary(summary)


def _print_summary(summary: ImportSummary) -> None:
    stats = summary.stats
    names = list(stats["box_size_px"])
    table = Table(title="photographs and instances", title_justify="left")
    for col in ("", "images", *names):
        table.add_column(col, justify="left" if not col else "right")
    for split, entry in stats["splits"].items():
        if entry["images"]:
            table.add_row(split, str(entry["images"]), *(str(entry["instances"][n]) for n in names))
    for site, entry in stats["sites"].items():
        table.add_row(f"site {site}", str(entry["images"]), *(str(entry["instances"][n]) for n in names))
    console.print(table)
    console.print(
        f"imported {stats['num_images']} photographs in {summary.seconds:.1f} s; look at {summary.preview}, "
        f"then use {summary.data_yaml}",
        highlight=False,
        soft_wrap=True,
    )
