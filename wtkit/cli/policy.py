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

