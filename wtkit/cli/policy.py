"""`wtkit train-policy`: train the DQN inspection policy on ``wtkit/TurbineInspection-v0``."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from wtkit.cli._app import app, console, handles_errors


class PerceptionMode(str, Enum):
    oracle = "oracle"
    yolo = "yolo"


@app.command("train-policy")
@handles_errors
def train_policy(
    steps: Annotated[
        int, typer.Option(help="Environment steps to train for (with --resume: the run's, or a new total).")
    ] = 15_000,
    perception: Annotated[
        PerceptionMode,
        typer.Option(
            help="yolo: the rotor and blade boxes from the detector (--weights) on the camera image; oracle: the "
            "ablation that reads the rotor box from the segmentation mask (no detector)."
        ),
    ] = PerceptionMode.yolo,
    weights: Annotated[
        Path | None,
        typer.Option(
            exists=True,
            dir_okay=False,
            help="Detector checkpoint for --perception yolo, with rotor and blade classes (default: the shipped "
            "weights/wtkit-yolov5s-turbine.pt, from the current folder).",
        ),
    ] = None,
    n_envs: Annotated[
        int,
        typer.Option(
            "--n-envs",
            help="Training environments; 0: 8 with yolo perception, 1 with oracle. More than one run in one "
            "worker process per CPU core, each batching its environments' detector; at most 4 per core.",
        ),
    ] = 0,
    seed: Annotated[int, typer.Option(help="Seed of the DQN and of the training episode streams (< 100000).")] = 0,
    config: Annotated[
        Path | None, typer.Option("--config", exists=True, dir_okay=False, help="Environment config YAML (EnvConfig).")
    ] = None,
    project: Annotated[Path, typer.Option(help="Folder of policy runs.")] = Path("runs/policy"),
    name: Annotated[str | None, typer.Option(help="Run name (default: the next free exp, exp2, ...).")] = None,
    device: Annotated[str, typer.Option(help="auto, cpu or cuda for the DQN.")] = "auto",
    resume: Annotated[
        bool,
        typer.Option(
            "--resume",
            help="Continue PROJECT/NAME exactly from its newest checkpoint, with the run's own settings "
            "(--steps, --device and --plots may change).",
        ),
    ] = False,
    constant_obs: Annotated[
        bool, typer.Option("--constant-obs", help="Feed the DQN zeros (the authors' code's behaviour, for comparison).")
    ] = False,
    init_from: Annotated[
        Path | None,
        typer.Option(
            "--init-from",
            exists=True,
            dir_okay=False,
            help="Start from the Q-network of this model.zip (the same observation, actions and network; e.g. an "
            "oracle-perception policy, trained further with yolo).",
        ),
    ] = None,
    initial_eps: Annotated[
        float, typer.Option("--initial-eps", help="Exploration epsilon at step 0 (decays to 0.01 at half the steps).")
    ] = 1.0,
    plots: Annotated[bool, typer.Option(help="Write the paper's figures (4-7) for this run.")] = True,
) -> None:
    """Train a stable-baselines3 DQN (MlpPolicy) that observes the detector's output."""
    from wtkit.rl.train import TrainConfig
    from wtkit.rl.train import train_policy as run

    if resume and name is None:
        raise typer.BadParameter("--resume needs --name (the run to continue)", param_hint="--resume")
    from wtkit.fsio import check_writable

    check_writable(project / name if name else project, is_dir=True, field="--project")
    cfg = TrainConfig(
        steps=steps,
        perception=perception.value,
        weights=str(weights) if weights else None,
        n_envs=n_envs,
        seed=seed,
        env_config=str(config) if config else None,
        project=str(project),
        name=name,
        device=device,
        resume=resume,
        constant_obs=constant_obs,
        init_from=str(init_from) if init_from else None,
        exploration_initial_eps=initial_eps,
        plots=plots,
    )
    columns = (
        TextColumn("[bold]train-policy[/]"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[fps]:.0f} steps/s"),
        TimeElapsedColumn(),
    )
    with Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task("train", total=steps, fps=0.0)

        def on_progress(done: int, total: int, fps: float) -> None:
            bar.update(task, completed=done, total=total, fps=fps)

        result = run(cfg, progress=on_progress)
    table = Table(title=f"DQN run {result.run_dir}", show_header=False)
    table.add_row("timesteps", str(result.timesteps))
    table.add_row("episodes", str(result.episodes))
    table.add_row("wall time", f"{result.wall_s:.0f} s ({result.steps_per_s:.0f} steps/s)")
    if result.ep_rew_mean is not None:
        table.add_row("mean reward (last 100 ep.)", f"{result.ep_rew_mean:.1f}")
        table.add_row("mean length (last 100 ep.)", f"{result.ep_len_mean:.1f}")
    table.add_row("model", str(result.model_path))
    for p in result.plots:
        table.add_row("plot", str(p))
    console.print(table)


def _resolved_device(device: str) -> str:
    """``--device`` through the one resolver: an unknown name or a missing GPU is one line."""
    from wtkit.config import check_device
    from wtkit.detect.weights import select_device

    return str(select_device(check_device("device", device)))


def eval_policy_command(
    policy: Path,
    episodes: int,
    perception: str | None,
    weights: str | None,
    seed: int,
    constant_policy: Path | None,
    json_out: Path | None,
    plots: Path | None,
    device: str,
    compare_policies: list[Path] | tuple[Path, ...] = (),
    ensemble: bool = False,
    video: Path | None = None,
    video_episodes: int = 3,
    video_format: str = "mp4",
    n_envs: int = 0,
) -> None:
    """The ``wtkit eval --policy`` mode: DQN vs other DQNs, the constant-observation DQN, scripted and random."""
    from wtkit.fsio import atomic_write_json
    from wtkit.rl.evaluate import EvalConfig, evaluate_policies

    if perception is not None and perception not in ("oracle", "yolo"):
        raise typer.BadParameter(f"expected oracle or yolo, got {perception!r}", param_hint="--perception")
    cfg = EvalConfig(
        policy=str(policy),
        episodes=episodes,
        perception=perception,
        weights=weights,
        seed=seed,
        constant_policy=str(constant_policy) if constant_policy else None,
        compare_policies=tuple(str(q) for q in compare_policies),
        ensemble=ensemble,
        device="cpu" if device == "auto" else _resolved_device(device),
        video_dir=str(video) if video is not None else None,
        video_episodes=video_episodes,
        video_format=video_format,
        n_envs=n_envs,
    )
    columns = (TextColumn("{task.description}", markup=False), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=console, transient=True) as bar:
        tasks: dict[str, int] = {}

        def on_progress(name: str, done: int, total: int) -> None:
            if name not in tasks:
                tasks[name] = bar.add_task(name, total=total)
            bar.update(tasks[name], completed=done)

        result = evaluate_policies(cfg, progress=on_progress)
    table = Table(
        title=f"{episodes} held-out episodes, perception={result['perception']}, seed={seed}", title_justify="left"
    )
    width = max(len(s["name"]) for s in result["stats"])
    table.add_column("policy", justify="left", no_wrap=True, min_width=width)  # names in full, other cells wrap
    for col in ("success", "95 % interval", "return", "length", "dist. err (m)", "collisions", "target lost"):
        table.add_column(col, justify="right")
    for s in result["stats"]:
        table.add_row(
            s["name"],
            f"{100 * s['success_rate']:.0f} %",
            "{:.0f}-{:.0f} %".format(*(100 * v for v in s["success_ci95"])),
            f"{s['mean_return']:.1f} ± {s['std_return']:.1f}",
            f"{s['mean_length']:.1f}",
            f"{s['mean_distance_error_m']:.1f}",
            str(s["collisions"]),
            str(s["target_losses"]),
        )
    console.print(table)
    if json_out is not None:
        atomic_write_json(
            json_out,
            {k: v for k, v in result.items() if k not in ("episodes", "videos")} | {"episodes": result["episodes"]},
        )
        console.print(f"wrote {json_out}", highlight=False)
    if plots is not None:
        from wtkit.viz.rl_plots import plot_evaluation

        for path in plot_evaluation(result, plots):
            console.print(f"wrote {path}", highlight=False)
    for path in result.get("videos", ()):
        console.print(f"wrote {path}", highlight=False)
