"""DQN training of the inspection policy with stable-baselines3 (``wtkit train-policy``).

Defaults follow the authors' setup (train_freq 4, learning_starts 250, buffer 100 000,
max_grad_norm 10, Huber loss, epsilon 1.0 -> 0.01 at 50 % of 15 000 steps) except where a small
state observation allows better, each noted on its field. A run is planned (every input checked,
nothing written), built (environments, DQN, restored from a checkpoint or started from another
policy's network: :mod:`wtkit.rl.train_setup`), trained (with the callbacks of
:mod:`wtkit.rl.callbacks`) and saved. The run folder ``<project>/<name>/`` receives ``model.zip``,
``env_config.json``, ``monitor.csv``, ``trajectories.jsonl``, ``summary.json`` (timesteps, wall
time), TensorBoard logs under ``tb/``, checkpoints under ``checkpoints/`` (the whole training state,
for an exact ``resume``: :mod:`wtkit.rl.checkpoint`), ``validation.csv`` and ``best_model.zip``
(:mod:`wtkit.rl.validation`) and the plots of :mod:`wtkit.viz.rl_plots`. Policy files are written as
stable-baselines3 zips with a ``wtkit.json`` member and read back through :mod:`wtkit.rl.policy_io`,
which unpickles nothing.
"""

from __future__ import annotations

import functools
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from wtkit.config import check_device, check_value
from wtkit.errors import ConfigError
from wtkit.fsio import atomic_write_bytes, atomic_write_json, check_run_name, next_run_dir
from wtkit.rl.checkpoint import restore_training_state
from wtkit.rl.vec import env_workers, grouped_inspection_envs
from wtkit.rl.weights import detector_weights

if TYPE_CHECKING:
    from wtkit.rl.train_setup import RunPlan

log = logging.getLogger(__name__)

MAX_TRAIN_SEED = 100_000
"""Training seed bases stay below this (evaluation uses 1 000 000 and up, validation 500 000 and up)."""
ENVS_PER_CORE = 4
"""``n_envs`` is refused above this many training environments per CPU core (``os.cpu_count()``):
each one is a process stepping physics, rendering and, with yolo perception, a detector."""
ENV_MEMORY_MB = {"oracle": 700, "yolo": 950}
"""Resident memory of one environment process, in MiB (measured: 663 with oracle perception, 898 with
yolo perception and the shipped yolov5s, at the default 320 x 240 with torch and stable-baselines3
imported). With ``n_envs`` > 1, the ``n_envs`` subprocesses and the trainer (holding the validation
environment) must fit the memory available (``MemAvailable`` of ``/proc/meminfo``)."""
EXTRA_ENV_MEMORY_MB = 150
"""Memory of each further environment in a worker process (its pybullet world and scene), MiB."""


def _mem_available_mb() -> float | None:
    """``MemAvailable`` of ``/proc/meminfo`` in MiB; None where it cannot be read (not Linux)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) / 1024
    except (OSError, ValueError, IndexError, UnicodeDecodeError):
        return None
    return None


def check_n_envs(n_envs: int, perception: str) -> None:
    """Refuse more training environments than this machine can run: more than :data:`ENVS_PER_CORE`
    per CPU core, or (with ``n_envs`` > 1) more than the available memory holds: the training and the
    validation environments run in :func:`env_workers` processes each, at :data:`ENV_MEMORY_MB` per
    process plus :data:`EXTRA_ENV_MEMORY_MB` per further environment in it; the memory check is
    skipped where it is unknown."""
    if n_envs <= 1:
        return
    cores = os.cpu_count() or 1
    if n_envs > ENVS_PER_CORE * cores:
        raise ConfigError(
            f"n_envs: {n_envs} is more than this machine runs (at most {ENVS_PER_CORE * cores}: "
            f"{ENVS_PER_CORE} per CPU core, {cores} cores)"
        )
    available = _mem_available_mb()
    each = ENV_MEMORY_MB.get(perception, max(ENV_MEMORY_MB.values()))
    processes = 2 * env_workers(n_envs) + 1
    need = processes * each + 2 * max(0, n_envs - env_workers(n_envs)) * EXTRA_ENV_MEMORY_MB
    if available is not None and need > available:
        raise ConfigError(
            f"n_envs: {n_envs} environments with {perception} perception need about {need / 1024:.1f} GiB "
            f"({processes} processes), this machine has {available / 1024:.1f} GiB available"
        )


@dataclass(frozen=True)
class TrainConfig:
    """One ``train-policy`` run."""

    steps: int = 15_000
    perception: Literal["oracle", "yolo"] = "yolo"
    """yolo: the detector in the loop (``weights``); oracle: the ablation whose rotor box comes from the
    segmentation mask (no detector)."""
    weights: str | None = None
    """Detector checkpoint for perception=yolo; None: the shipped detector
    (:data:`wtkit.rl.weights.SHIPPED_DETECTOR`, from the current folder; a resumed run keeps its own)."""
    n_envs: int = 0
    """Training environments; 0: 8 with yolo perception, 1 with oracle. More than one run in
    ``min(n_envs, cores)`` worker processes, each batching its environments' detector
    (:class:`~wtkit.rl.vec.GroupedVecEnv`); at most what :func:`check_n_envs` allows.
    ``train_freq`` and ``gradient_steps`` count transitions, whatever ``n_envs``."""
    seed: int = 0
    env_config: str | None = None
    """EnvConfig YAML (None: defaults)."""
    project: str = "runs/policy"
    name: str | None = None
    """Run folder name; None picks the next free exp, exp2, ..."""
    device: str = "auto"
    resume: bool = False
    """Continue exactly from the newest checkpoint of the run folder, with the run's own settings
    (:func:`train_policy`)."""
    constant_obs: bool = False
    """Feed the DQN zeros instead of the observation (the authors' code's behaviour, for comparison)."""
    init_from: str | None = None
    """A train-policy ``model.zip`` whose Q-network starts this run (for example an oracle-perception
    policy trained further with yolo perception); only its network weights are read (no pickled
    objects), the schedule, replay buffer and exploration of this run start fresh."""
    learning_rate: float = 5e-4
    """Authors: 2.5e-4. Doubled: 15 000 steps are few and the small MLP trains stably at 5e-4."""
    buffer_size: int = 100_000
    learning_starts: int = 250
    batch_size: int = 64
    """Authors: 8. 64 transitions of a 32-float state cost little and give far less noisy updates."""
    train_freq: int = 4
    gradient_steps: int = 16
    """Updates per ``train_freq`` transitions (authors: 1; the choice: docs/policy-results.md, "DQN settings")."""
    n_steps: int = 3
    """Authors: 1. Three-step returns carry the progress and pose rewards back faster."""
    target_update_interval: int = 250
    """Authors: 10 000 (the target net was copied once in 15 000 steps). 250 lets values propagate."""
    exploration_fraction: float = 0.5
    exploration_initial_eps: float = 1.0
    exploration_final_eps: float = 0.01
    gamma: float = 0.97
    """Authors: 0.99. 30-step episodes: an horizon of ~30 steps (1 / (1 - 0.97)) matches them."""
    max_grad_norm: float = 10.0
    net_arch: tuple[int, ...] = (128, 128)
    """SB3 default (64, 64); the observation is 32 numbers, a wider MLP is still tiny."""
    checkpoint_every: int = 2_500
    """Checkpoint the training state every N steps (at the first rollout boundary after each multiple)
    and at the end."""
    eval_every: int = 1_000
    """Validate the greedy policy every N steps (0: never); model.zip is the best validated policy
    (the highest validation success rate, ties broken by mean return)."""
    eval_episodes: int = 20
    """Validation episodes per check (their own seed stream); the best success rate is kept."""
    trajectory_every: int = 100
    """Record the path of every N-th episode (paper Fig. 7)."""
    torch_threads: int = 1
    """Threads of the DQN's MLP (1 is ~10x faster than 2 on a busy 2-core machine)."""
    detector_threads: int = 0
    """Torch threads of the detector in each environment (0: the env config's ``detector_threads``)."""
    plots: bool = True

    def __post_init__(self) -> None:
        check_value("steps", self.steps, 1)
        check_value("n_envs", self.n_envs, 0, 64)
        if self.n_envs == 0 and not self.resume:  # a resumed run keeps its own
            object.__setattr__(self, "n_envs", 8 if self.perception == "yolo" else 1)
        check_value("seed", self.seed, 0, MAX_TRAIN_SEED - 1)
        check_device("device", self.device)
        if self.perception not in ("oracle", "yolo"):
            raise ConfigError(f"perception: expected 'oracle' or 'yolo', got {self.perception!r}")
        if self.perception == "yolo" and self.weights is None and not self.resume:
            object.__setattr__(self, "weights", detector_weights(None))
        if self.weights is not None and not Path(self.weights).is_file():
            raise ConfigError(f"weights: {self.weights}: file not found")
        if self.env_config is not None and not Path(self.env_config).is_file():
            raise ConfigError(f"config: {self.env_config}: file not found")
        if self.init_from is not None and not Path(self.init_from).is_file():
            raise ConfigError(f"init_from: {self.init_from}: file not found")
        check_value("exploration_initial_eps", self.exploration_initial_eps, 0.0, 1.0)
        check_value("exploration_final_eps", self.exploration_final_eps, 0.0, 1.0)
        check_value("exploration_fraction", self.exploration_fraction, 0.0, 1.0)
        check_n_envs(self.n_envs, self.perception)


@dataclass(frozen=True)
class TrainResult:
    """What a finished run produced."""

    run_dir: Path
    model_path: Path
    timesteps: int
    wall_s: float
    steps_per_s: float
    episodes: int
    ep_rew_mean: float | None
    ep_len_mean: float | None
    plots: tuple[Path, ...]


def run_dir_for(project: Path, name: str | None) -> Path:
    """``project/name`` (a plain folder name) or the next free ``exp``, ``exp2``, ... when name is None."""
    if name is not None:
        return project / check_run_name(name)
    return next_run_dir(project, "exp")


def train_policy(cfg: TrainConfig, progress: Callable[[int, int, float], None] | None = None) -> TrainResult:
    """Train a DQN on ``wtkit/TurbineInspection-v0`` and write the run folder.

    Everything is checked before the run folder is touched (the config, detector weights, device,
    ``init_from``, and for ``resume`` the checkpoint, its replay buffer and the run's files). A resumed
    run takes its settings from the checkpoint (``steps``, ``device``, ``plots`` and the thread counts
    may change) and continues exactly: its files and final policy are those of an uninterrupted run.

    The steps: plan (:func:`~wtkit.rl.train_setup.plan_run`: check, write nothing), set up (the run
    folder's first writes, the environments, the DQN), learn, save the models, finish (plots and
    ``summary.json``).

    Args:
        cfg: the run.
        progress: called after every environment step with (timesteps, total, steps/s).
    """
    import torch

    from wtkit.rl.train_setup import plan_run

    torch.set_num_threads(cfg.torch_threads)
    plan = plan_run(cfg, run_dir_for(Path(cfg.project), cfg.name))
    venv = None
    try:
        venv, model = _setup(plan)
        n0 = model.num_timesteps
        wall = _learn(model, plan, progress)
        model_path = _save_models(model, plan)
    finally:
        if venv is not None:
            venv.close()
        plan.probe_env.close()
    return _finish(plan, model, model_path, wall, model.num_timesteps - n0)


def _setup(plan: RunPlan) -> tuple[Any, Any]:
    """The run folder's first writes, then the training environments and the DQN on them, put back at
    the checkpoint of a resumed run or started from ``init_from``'s network; returns (venv, model)."""
    from wtkit.rl.policy_io import load_policy_state
    from wtkit.rl.train_setup import build_model, make_venv, start_outputs

    cfg, ckpt = plan.cfg, plan.resume
    start_outputs(plan)
    venv = make_venv(plan)
    try:
        model = build_model(cfg, venv, plan.device, plan.run_dir)
        if ckpt is not None:
            restore_training_state(model, venv, ckpt)
            log.info("resuming %s at %d steps", ckpt.path, model.num_timesteps)
        elif plan.init_state is not None:
            load_policy_state(model, plan.init_state, f"init_from: {cfg.init_from}")
    except BaseException:
        venv.close()
        raise
    return venv, model


def _learn(model: Any, plan: RunPlan, progress: Callable[[int, int, float], None] | None) -> float:
    """Train ``model`` up to ``steps`` with the run's callbacks; return the wall time of it (s)."""
    from stable_baselines3.common.callbacks import CallbackList

    from wtkit.rl.callbacks import CheckpointCallback, ProgressCallback, ValidationCallback

    cfg, run_dir, ckpt = plan.cfg, plan.run_dir, plan.resume
    validation = None
    val_venv = None
    if cfg.eval_every > 0:
        restored = ckpt.state.get("validation") if ckpt is not None else None
        save_best = functools.partial(_save_model, path=run_dir / "best_model.zip", run_meta=plan.run_meta)
        val_env = plan.probe_env
        if cfg.n_envs > 1 and cfg.eval_every <= cfg.steps:  # validation episodes several at a time
            n_val = min(cfg.n_envs, cfg.eval_episodes)
            val_env = val_venv = grouped_inspection_envs(n_val, cfg.perception, cfg.weights, plan.env_cfg)
        validation = ValidationCallback(cfg, val_env, run_dir, save_best, restored)
    callbacks = [validation] if validation is not None else []
    if progress is not None:
        callbacks.append(ProgressCallback(progress, cfg.steps))
    callbacks.append(CheckpointCallback(cfg, run_dir, plan.run_meta, validation, ckpt))  # last: sets the RNGs
    remaining = cfg.steps - model.num_timesteps
    t0 = time.perf_counter()
    try:
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=CallbackList(callbacks),
                tb_log_name="dqn",
                reset_num_timesteps=ckpt is None,
                log_interval=4,
            )
    finally:
        if val_venv is not None:
            val_venv.close()
    return time.perf_counter() - t0


def _save_model(model: Any, path: Path, run_meta: dict[str, Any]) -> bytes:
    """Write an SB3 model's zip (with ``wtkit.json``) atomically to ``path``; return its bytes."""
    from wtkit.rl.policy_io import policy_meta, policy_zip_bytes

    data = policy_zip_bytes(model, policy_meta(model, run_meta))
    atomic_write_bytes(path, data)
    return data


def _save_models(model: Any, plan: RunPlan) -> Path:
    """``last_model.zip`` (the model as trained) and ``model.zip`` (the best validated one, else the last)."""
    run_dir = plan.run_dir
    last = _save_model(model, run_dir / "last_model.zip", plan.run_meta)
    best = run_dir / "best_model.zip"
    return atomic_write_bytes(run_dir / "model.zip", best.read_bytes() if best.is_file() else last)


def _finish(plan: RunPlan, model: Any, model_path: Path, wall: float, done: int) -> TrainResult:
    """Plots and ``summary.json`` of a trained run (``done``: the steps this call trained)."""
    cfg, run_dir, ckpt = plan.cfg, plan.run_dir, plan.resume
    rew = [e["r"] for e in model.ep_info_buffer]
    lens = [e["l"] for e in model.ep_info_buffer]
    plots: tuple[Path, ...] = ()
    if cfg.plots:
        from wtkit.rl.reward import center_grid
        from wtkit.viz.rl_plots import plot_training_run

        env_cfg = plan.env_cfg
        grid = center_grid(env_cfg.width, env_cfg.height, env_cfg.reward.region)
        plots = tuple(plot_training_run(run_dir, env_cfg, grid))
    episodes = _count_episodes(run_dir)
    atomic_write_json(
        run_dir / "summary.json",
        {
            "timesteps": int(model.num_timesteps),
            "episodes": episodes,
            "wall_s": round(wall, 2),
            "steps_per_s": round(done / wall, 2) if wall > 0 else None,
            "ep_rew_mean_last100": float(sum(rew) / len(rew)) if rew else None,
            "ep_len_mean_last100": float(sum(lens) / len(lens)) if lens else None,
            "resumed_from": str(ckpt.path) if ckpt is not None else None,
        },
    )
    return TrainResult(
        run_dir=run_dir,
        model_path=model_path,
        timesteps=int(model.num_timesteps),
        wall_s=wall,
        steps_per_s=done / wall if wall > 0 else 0.0,
        episodes=episodes,
        ep_rew_mean=float(sum(rew) / len(rew)) if rew else None,
        ep_len_mean=float(sum(lens) / len(lens)) if lens else None,
        plots=plots,
    )


def _count_episodes(run_dir: Path) -> int:
    """Episodes recorded in the run's monitor files."""
    n = 0
    for f in run_dir.glob("monitor*.csv"):
        lines = f.read_text(encoding="utf-8").splitlines()
        n += max(0, len(lines) - 2)
    return n
