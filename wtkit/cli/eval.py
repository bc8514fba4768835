"""`wtkit eval`: `--map`, COCO and YOLOv5 mAP of a detector or a predictions file on a dataset split;
`--policy`, a DQN policy against other policies and baselines on held-out episodes.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from wtkit.cli._app import app, console, handles_errors
from wtkit.errors import ConfigError

if TYPE_CHECKING:
    from wtkit.eval.metrics import EvalResult
    from wtkit.eval.run import MapEvalConfig
    from wtkit.rl.evaluate import EvalConfig, PolicyEvalReport


@app.command("eval")
@handles_errors
def eval_command(
    map_mode: Annotated[
        bool, typer.Option("--map", help="Score detections: COCO mAP (headline) and the YOLOv5 val.py protocol.")
    ] = False,
    data: Annotated[
        Path | None,
        typer.Option(
            "--data", help="YOLOv5 data.yaml of the dataset, or a COCO instances .json.", exists=True, dir_okay=False
        ),
    ] = None,
    split: Annotated[str, typer.Option("--split", help="Split to score: train, val or test.")] = "val",
    weights: Annotated[
        str | None,
        typer.Option(
            "--weights",
            "-w",
            help="Detector checkpoint, hub name or URL to run on the split (--map), or the detector in the loop of "
            "yolo perception (--policy; default: the run's, else the shipped weights/wtkit-yolov5s-turbine.pt).",
        ),
    ] = None,
    predictions: Annotated[
        Path | None,
        typer.Option("--predictions", help="COCO-results JSON to score (no detector).", exists=True, dir_okay=False),
    ] = None,
    imgsz: Annotated[int, typer.Option("--imgsz", help="Inference size in pixels (--weights).")] = 640,
    conf: Annotated[float, typer.Option("--conf", help="NMS confidence threshold (--weights).")] = 0.001,
    iou: Annotated[float, typer.Option("--iou", help="NMS IoU threshold (--weights).")] = 0.6,
    max_det: Annotated[int, typer.Option("--max-det", help="Most detections per image (--weights).")] = 300,
    batch: Annotated[int, typer.Option("--batch", help="Images per forward pass (--weights).")] = 16,
    device: Annotated[str, typer.Option("--device", help="auto, cpu, cuda or cuda:N (--weights).")] = "auto",
    strict: Annotated[
        bool, typer.Option("--strict", help="Refuse predictions for images not in the split (default: drop them).")
    ] = False,
    json_out: Annotated[
        Path | None, typer.Option("--json-out", help="Write the metrics report as JSON.", dir_okay=False)
    ] = None,
    plots: Annotated[
        Path | None, typer.Option("--plots", help="Folder for PR/F1 curves, confusion matrix, examples.")
    ] = None,
    save_predictions: Annotated[
        Path | None,
        typer.Option("--save-predictions", help="Write the predictions as COCO-results JSON.", dir_okay=False),
    ] = None,
    error_figures: Annotated[
        Path | None,
        typer.Option(
            "--error-figures",
            help="Folder for false_positives.png, misses.png and (--example) examples.png: small PNGs of the "
            "most confident false positives and largest misses.",
        ),
    ] = None,
    example: Annotated[
        list[str] | None,
        typer.Option(
            "--example", help="Image id (file stem) drawn in --error-figures' examples.png (repeatable, in order)."
        ),
    ] = None,
    policy: Annotated[
        Path | None,
        typer.Option(
            "--policy", help="Evaluate a train-policy model.zip against baselines.", exists=True, dir_okay=False
        ),
    ] = None,
    episodes: Annotated[int, typer.Option("--episodes", help="Held-out episodes per policy (--policy).")] = 100,
    perception: Annotated[
        str | None,
        typer.Option(
            "--perception",
            help="yolo (the detector in the loop) or oracle (the ablation that reads the rotor box from the "
            "segmentation mask) (--policy; default: the run's).",
        ),
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="Held-out episode stream (--policy).")] = 0,
    constant_policy: Annotated[
        Path | None,
        typer.Option(
            "--constant-policy", help="A --constant-obs DQN model.zip to add to the table (--policy).", exists=True,
            dir_okay=False,
        ),
    ] = None,
    compare_policy: Annotated[
        list[Path] | None,
        typer.Option(
            "--compare-policy",
            help="Another train-policy model.zip flown in the same environment and episodes, named by its run "
            "folder (--policy; repeatable).",
            exists=True,
            dir_okay=False,
        ),
    ] = None,
    ensemble: Annotated[
        bool,
        typer.Option(
            "--ensemble",
            help="Also fly the greedy policy on the mean Q-values of --policy and every --compare-policy (--policy).",
        ),
    ] = False,
    video: Annotated[
        Path | None,
        typer.Option(
            "--video",
            help="Folder for videos of the first --video-episodes episodes of the DQN: camera with the rotor box "
            "and leading edge beside a top view of the path (--policy).",
        ),
    ] = None,
    video_episodes: Annotated[
        int, typer.Option("--video-episodes", help="Episodes filmed with --video (from the first).")
    ] = 3,
    video_format: Annotated[str, typer.Option("--video-format", help="mp4 or gif (--video).")] = "mp4",
    n_envs: Annotated[
        int,
        typer.Option(
            "--n-envs",
            help="Environments flying the episodes at once (--policy; worker processes that batch the detector); "
            "0: 8 with yolo perception, 1 with oracle; the episodes and results are the same.",
        ),
    ] = 0,
) -> None:
    """Evaluate detections on a labelled dataset split ([bold]--map[/]) or a DQN policy ([bold]--policy[/])."""
    from wtkit.fsio import check_writable

    for option, path, is_dir in (
        ("--json-out", json_out, False),
        ("--plots", plots, True),
        ("--save-predictions", save_predictions, False),
        ("--error-figures", error_figures, True),
        ("--video", video, True),
    ):
        if path is not None:  # refused now, not after the inference or the episodes
            check_writable(path, is_dir=is_dir, field=option)
    if policy is not None:
        from wtkit.rl.evaluate import EvalConfig

        if perception is not None and perception not in ("oracle", "yolo"):
            raise typer.BadParameter(f"expected oracle or yolo, got {perception!r}", param_hint="--perception")
        _run_policy(
            EvalConfig(
                policy=str(policy),
                episodes=episodes,
                perception=perception,
                weights=weights,
                seed=seed,
                constant_policy=str(constant_policy) if constant_policy else None,
                compare_policies=tuple(str(q) for q in compare_policy or ()),
                ensemble=ensemble,
                device="cpu" if device == "auto" else _resolved_device(device),
                video_dir=str(video) if video is not None else None,
                video_episodes=video_episodes,
                video_format=video_format,
                n_envs=n_envs,
            ),
            json_out,
            plots,
        )
        return
    # One command, one mode flag per kind of evaluation; a policy mode adds its own option and branch.
    if not map_mode:
        raise ConfigError("choose what to evaluate: --map (detections on a dataset split) or --policy (a DQN policy)")
    if data is None:
        raise ConfigError("--data: required with --map (the dataset's data.yaml)")
    from wtkit.detect.settings import DetectorSettings
    from wtkit.eval.run import MapEvalConfig

    # checked in both modes, so a bad --conf is refused with --predictions too
    detector = DetectorSettings(weights or "", imgsz=imgsz, conf=conf, iou=iou, max_det=max_det, device=device)
    _run_map(
        MapEvalConfig(
            data=data,
            split=split,
            detector=detector if weights is not None else None,
            predictions=predictions,
            batch=batch,
            strict=strict,
            json_out=json_out,
            plots=plots,
            save_predictions=save_predictions,
            error_figures=error_figures,
            examples=tuple(example or ()),
        )
    )


def _run_map(cfg: MapEvalConfig) -> None:
    """``--map``: one library call with a progress bar, then the YOLOv5-style table and COCO lines."""
    from wtkit.eval.run import run_map_eval

    bar = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    )
    tasks: dict[str, int] = {}

    def progress(stage: str, done: int, total: int) -> None:
        if not bar.live.is_started:
            bar.start()
        if stage not in tasks:
            tasks[stage] = bar.add_task(stage, total=total)
        bar.update(tasks[stage], completed=done, total=total)

    try:
        report = run_map_eval(cfg, progress=progress)
    finally:
        if bar.live.is_started:
            bar.stop()
    _print_result(report.result)
    where = f" on {report.device}" if report.device else ""
    console.print(f"scored {report.result.predictions} predictions in {report.seconds:.2f} s{where}", highlight=False)
    for path in report.written:
        console.print(f"wrote {path}", highlight=False)


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


def _print_result(r: EvalResult) -> None:
    y = r.yolo
    table = Table(title="YOLOv5 protocol (val.py matching, 101-point interp AP)", title_justify="left")
    for col in ("Class", "Images", "Instances", "P", "R", "mAP50", "mAP50-95"):
        table.add_column(col, justify="left" if col == "Class" else "right")
    table.add_row(
        "all",
        str(r.images),
        str(r.instances),
        _fmt(y.precision),
        _fmt(y.recall),
        _fmt(y.map50),
        _fmt(y.map),
        style="bold",
    )
    for k, name in enumerate(r.names):
        m = y.per_class.get(k)
        cells = (m.precision, m.recall, m.map50, m.map) if m else (None, None, None, None)
        table.add_row(name, str(r.images_per_class[k]), str(r.instances_per_class[k]), *map(_fmt, cells))
    console.print(table)
    console.print("COCO protocol (faster-coco-eval COCOeval, bbox):", style="bold")
    for line in r.coco.summary:
        console.print(f"  {line}", highlight=False)
    c = r.coco
    console.print(
        f"COCO mAP@[.5:.95] {c.map:.3f}  mAP@.5 {c.map50:.3f}  |  YOLOv5 mAP50-95 {y.map:.3f}  "
        f"mAP50 {y.map50:.3f}  fitness {r.fitness:.3f}",
        highlight=False,
    )
    if r.dropped:
        console.print(f"{r.dropped} predictions for images not in the split were dropped", style="yellow")


def _resolved_device(device: str) -> str:
    """``--device`` through the one resolver: an unknown name or a missing GPU is one line."""
    from wtkit.config import check_device
    from wtkit.detect.weights import select_device

    return str(select_device(check_device("device", device)))


def _run_policy(cfg: EvalConfig, json_out: Path | None, plots: Path | None) -> None:
    """``--policy``: the DQN against other DQNs, the constant-observation DQN, scripted and random."""
    from wtkit.fsio import atomic_write_json
    from wtkit.rl.evaluate import evaluate_policies

    columns = (TextColumn("{task.description}", markup=False), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=console, transient=True) as bar:
        tasks: dict[str, int] = {}

        def on_progress(name: str, done: int, total: int) -> None:
            if name not in tasks:
                tasks[name] = bar.add_task(name, total=total)
            bar.update(tasks[name], completed=done)

        report = evaluate_policies(cfg, progress=on_progress)
    _print_policies(report, cfg.episodes)
    if json_out is not None:
        atomic_write_json(json_out, report.to_dict())
        console.print(f"wrote {json_out}", highlight=False)
    if plots is not None:
        from wtkit.viz.rl_plots import plot_evaluation

        for path in plot_evaluation(report.to_dict(), plots):
            console.print(f"wrote {path}", highlight=False)
    for path in report.videos:
        console.print(f"wrote {path}", highlight=False)


def _print_policies(report: PolicyEvalReport, episodes: int) -> None:
    table = Table(
        title=f"{episodes} held-out episodes, perception={report.perception}, seed={report.seed}",
        title_justify="left",
    )
    width = max(len(s.name) for s in report.stats)
    table.add_column("policy", justify="left", no_wrap=True, min_width=width)  # names in full, other cells wrap
    for col in ("success", "95 % interval", "return", "length", "dist. err (m)", "collisions", "target lost"):
        table.add_column(col, justify="right")
    for s in report.stats:
        table.add_row(
            s.name,
            f"{100 * s.success_rate:.0f} %",
            "{:.0f}-{:.0f} %".format(*(100 * v for v in s.success_ci95)),
            f"{s.mean_return:.1f} ± {s.std_return:.1f}",
            f"{s.mean_length:.1f}",
            f"{s.mean_distance_error_m:.1f}",
            str(s.collisions),
            str(s.target_losses),
        )
    console.print(table)
