"""DQN training of the inspection policy with stable-baselines3 (``wtkit train-policy``).

Defaults follow the authors' setup (train_freq 4, learning_starts 250, buffer 100 000,
max_grad_norm 10, Huber loss, epsilon 1.0 -> 0.01 at 50 % of 15 000 steps) except where a small
state observation allows better, each noted on its field. A run is planned (every input checked,
nothing written), built (environments, DQN, restored from a checkpoint or started from another
policy's network), trained and saved. The run folder ``<project>/<name>/`` receives ``model.zip``,
``env_config.json``, ``monitor.csv``, ``trajectories.jsonl``, ``summary.json`` (timesteps, wall
time), TensorBoard logs under ``tb/``, checkpoints under ``checkpoints/`` (the whole training state,
for an exact ``resume``: :mod:`wtkit.rl.checkpoint`), ``validation.csv`` and ``best_model.zip``
(:mod:`wtkit.rl.validation`) and the plots of :mod:`wtkit.viz.rl_plots`. Policy files are written as
stable-baselines3 zips with a ``wtkit.json`` member and read back through :mod:`wtkit.rl.policy_io`,
which unpickles nothing.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import os
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from wtkit.config import check_device, check_value, to_mapping
from wtkit.errors import ConfigError, WtkitError
from wtkit.fsio import atomic_write_bytes, atomic_write_json
from wtkit.rl import ENV_ID
from wtkit.rl.checkpoint import (
    EpisodeLog,
    check_run_files,
    check_training_state,
    checkpoint_callback,
    latest_checkpoint,
    monitor_path,
    restore_training_state,
    resume_config,
    rewind_run_files,
    trajectory_path,
)
from wtkit.rl.config import load_env_config
from wtkit.rl.validation import validation_callback
from wtkit.rl.vec import env_workers, grouped_inspection_envs
from wtkit.rl.weights import check_detector, detector_weights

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


def next_run_dir(project: Path, name: str | None) -> Path:
    """``project/name`` or the next free ``exp``, ``exp2``, ... when name is None."""
    if name is not None:
        if not re.fullmatch(r"[\w.-]+", name) or name in (".", ".."):
            raise ConfigError(
                f"name: {name!r} (expected letters, digits, '_', '-' or '.', not a folder name like '..')"
            )
        return project / name
    k = 1
    while (project / ("exp" if k == 1 else f"exp{k}")).exists():
        k += 1
    return project / ("exp" if k == 1 else f"exp{k}")


def _env_factory(rank: int, cfg: TrainConfig, env_cfg: Any, run_dir: Path) -> Callable[[], Any]:
    """Environment ``rank`` of the run: the env, its trajectory recorder and Monitor, and (outermost)
    the :class:`~wtkit.rl.checkpoint.EpisodeLog` that lets a checkpoint restore its episode."""

    def make(detector: Any = None) -> Any:
        import gymnasium
        from stable_baselines3.common.monitor import Monitor

        import wtkit.rl  # noqa: F401  (registers the env)
        from wtkit.rl.baselines import ConstantObservation
        from wtkit.rl.recording import TrajectoryRecorder

        if cfg.detector_threads:
            env_cfg_here = dataclasses.replace(env_cfg, detector_threads=cfg.detector_threads)
        else:
            env_cfg_here = env_cfg
        env = gymnasium.make(
            ENV_ID,
            perception=cfg.perception,
            weights=cfg.weights,
            config=env_cfg_here,
            detector=detector,
        )
        env = TrajectoryRecorder(env, trajectory_path(run_dir, rank), cfg.trajectory_every)
        env = Monitor(
            env,
            str(monitor_path(run_dir, rank)),
            info_keywords=("is_success",),
            override_existing=not cfg.resume,
        )
        if cfg.constant_obs:
            env = ConstantObservation(env)
        return EpisodeLog(env)

    return make


def _run_meta(cfg: TrainConfig, env_cfg: Any) -> dict[str, Any]:
    """The run's ``env_config.json`` (also stored in every policy zip and checkpoint of the run)."""
    from wtkit import __version__

    return {
        "env_id": ENV_ID,
        "wtkit_version": __version__,
        "perception": cfg.perception,
        "weights": cfg.weights,
        "constant_obs": cfg.constant_obs,
        "env_config": to_mapping(env_cfg),
        "train": to_mapping(cfg),
    }


def _save_model(model: Any, path: Path, run_meta: dict[str, Any]) -> bytes:
    """Write an SB3 model's zip (with ``wtkit.json``) atomically to ``path``; return its bytes."""
    from wtkit.rl.policy_io import policy_meta, policy_zip_bytes

    data = policy_zip_bytes(model, policy_meta(model, run_meta))
    atomic_write_bytes(path, data)
    return data


# -- the plan: everything checked before the run folder is touched ----------------------------------


@dataclass
class _Plan:
    """A run checked and ready to start: nothing of it has been written yet."""

    cfg: TrainConfig
    env_cfg: Any
    run_dir: Path
    device: str
    run_meta: dict[str, Any]
    probe_env: Any
    """An environment built with the run's settings (the validation env; it proves the settings work)."""
    resume: Any = None
    """The :class:`~wtkit.rl.policy_io.Checkpoint` to continue from."""
    init_state: dict[str, Any] | None = None
    """``policy.pth`` of ``init_from``."""


def _plan(cfg: TrainConfig) -> _Plan:
    """Read and check everything a run needs (config, checkpoint, weights, device, init_from, env)."""
    import gymnasium

    import wtkit.rl  # noqa: F401  (registers the env)
    from wtkit.detect.weights import select_device
    from wtkit.rl.policy_io import check_action_set, check_spaces, env_spaces, read_checkpoint, read_policy_file

    run_dir = next_run_dir(Path(cfg.project), cfg.name)
    ckpt = None
    if cfg.resume:
        path = latest_checkpoint(run_dir)
        if path is None:
            raise ConfigError(f"resume: no checkpoint in {run_dir / 'checkpoints'} (nothing to resume)")
        ckpt = read_checkpoint(path)
        cfg = resume_config(cfg, ckpt.run["train"], path)
        env_cfg = load_env_config(ckpt.run.get("env_config"))
        done = int(ckpt.state.get("num_timesteps", 0))
        if done > cfg.steps:
            raise ConfigError(f"steps: {path} is at {done} steps, beyond --steps {cfg.steps} (pass a larger --steps)")
        run_meta = dict(ckpt.run)
        run_meta["train"] = {**run_meta["train"], "steps": cfg.steps}
    else:
        env_cfg = load_env_config(cfg.env_config)
        run_meta = _run_meta(cfg, env_cfg)
    device = str(select_device(cfg.device))
    if cfg.weights is not None:
        check_detector(cfg.weights)  # readable, with the rotor and blade classes yolo perception reads
    init = None
    if cfg.init_from is not None and ckpt is None:
        try:
            init = read_policy_file(cfg.init_from)
            check_spaces(init, *env_spaces())  # before an environment is built for it
            check_action_set(init.name, init.run_meta, env_cfg.actions)
        except WtkitError as exc:
            raise ConfigError(f"init_from: {exc}") from None
    probe = gymnasium.make(ENV_ID, perception=cfg.perception, weights=cfg.weights, config=env_cfg)
    try:
        for what, pf in (("init_from", init), ("resume", ckpt.policy if ckpt else None)):
            if pf is None:
                continue
            try:
                check_spaces(pf, probe.observation_space, probe.action_space)
            except WtkitError as exc:
                raise ConfigError(f"{what}: {exc}") from None
            if pf.net_arch != tuple(cfg.net_arch):
                raise ConfigError(
                    f"{what}: {pf.name} does not fit this run's network (hidden layers {list(pf.net_arch)}, "
                    f"expected {list(cfg.net_arch)})"
                )
        if ckpt is not None:
            check_training_state(ckpt, cfg)
            check_run_files(ckpt, run_dir, cfg.n_envs)
    except BaseException:
        probe.close()
        raise
    return _Plan(cfg, env_cfg, run_dir, device, run_meta, probe, ckpt, init.policy if init else None)


def _progress_callback(progress: Callable[[int, int, float], None], total: int) -> Any:
    """A callback reporting (timesteps, total, steps/s of this call) after every environment step."""
    from stable_baselines3.common.callbacks import BaseCallback

    class _Progress(BaseCallback):
        def _on_training_start(self) -> None:
            self._t0 = time.perf_counter()
            self._n0 = self.num_timesteps

        def _on_step(self) -> bool:
            dt = max(time.perf_counter() - self._t0, 1e-9)
            progress(self.num_timesteps, total, (self.num_timesteps - self._n0) / dt)
            return True

    return _Progress()


# -- the run ----------------------------------------------------------------------------------------


def _start_outputs(plan: _Plan) -> None:
    """The first writes of a run: a fresh run clears what an earlier run of the same name left; a
    resumed one cuts its files back to the checkpoint (:func:`~wtkit.rl.checkpoint.rewind_run_files`)."""
    cfg, run_dir, ckpt = plan.cfg, plan.run_dir, plan.resume
    run_dir.mkdir(parents=True, exist_ok=True)
    from wtkit.fsio import remove_stale_temps

    remove_stale_temps(run_dir, recursive=True)  # left by a run killed while saving
    if ckpt is None:
        stale = [*run_dir.glob("monitor*.csv"), *run_dir.glob("trajectories*.jsonl")]
        stale += [run_dir / "best_model.zip", run_dir / "validation.csv"]
        stale += [p for p in (run_dir / "checkpoints").glob("rl_model_*_steps.*")]
        for path in stale:
            path.unlink(missing_ok=True)
    else:
        rewind_run_files(ckpt, run_dir, cfg.n_envs)
    atomic_write_json(run_dir / "env_config.json", plan.run_meta)


def _build_model(cfg: TrainConfig, venv: Any, device: str, run_dir: Path) -> Any:
    """The run's stable-baselines3 DQN (seeded with ``cfg.seed``) on ``venv``.

    stable-baselines3 counts ``train_freq`` in vector steps (``n_envs`` transitions each) and runs
    ``gradient_steps`` per round; the run's values count transitions, so the updates per transition
    (the replay ratio) stay those of one environment.
    """
    from stable_baselines3 import DQN

    train_freq, gradient_steps = sb3_schedule(cfg.train_freq, cfg.gradient_steps, cfg.n_envs)

    return DQN(
        "MlpPolicy",
        venv,
        learning_rate=cfg.learning_rate,
        buffer_size=cfg.buffer_size,
        learning_starts=cfg.learning_starts,
        batch_size=cfg.batch_size,
        train_freq=train_freq,
        gradient_steps=gradient_steps,
        target_update_interval=cfg.target_update_interval,
        exploration_fraction=cfg.exploration_fraction,
        exploration_initial_eps=cfg.exploration_initial_eps,
        exploration_final_eps=cfg.exploration_final_eps,
        gamma=cfg.gamma,
        n_steps=cfg.n_steps,
        max_grad_norm=cfg.max_grad_norm,
        policy_kwargs={"net_arch": list(cfg.net_arch)},
        tensorboard_log=str(run_dir / "tb"),
        seed=cfg.seed,
        device=device,
        verbose=0,
    )


def sb3_schedule(train_freq: int, gradient_steps: int, n_envs: int) -> tuple[int, int]:
    """stable-baselines3's (train_freq in vector steps, gradient_steps) for ``gradient_steps`` updates
    per ``train_freq`` transitions with ``n_envs`` environments."""
    freq = max(1, train_freq // n_envs)
    return freq, max(1, round(gradient_steps * freq * n_envs / train_freq))


def _make_venv(plan: _Plan) -> Any:
    """The run's training environments: in this process for one, else in worker processes that
    batch their environments' perception (:class:`~wtkit.rl.vec.GroupedVecEnv`)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from wtkit.rl.vec import GroupedVecEnv

    cfg = plan.cfg
    factories = [_env_factory(i, cfg, plan.env_cfg, plan.run_dir) for i in range(cfg.n_envs)]
    if len(factories) == 1:
        return DummyVecEnv(factories)
    make_detector = None
    if cfg.perception == "yolo":
        from wtkit.rl.env import make_detector as _make_detector

        make_detector = functools.partial(_make_detector, cfg.weights, plan.env_cfg)
    return GroupedVecEnv(factories, env_workers(len(factories)), make_detector, threads=1)


def _learn(model: Any, plan: _Plan, progress: Callable[[int, int, float], None] | None) -> float:
    """Train ``model`` up to ``steps`` with the run's callbacks; return the wall time of it (s)."""
    from stable_baselines3.common.callbacks import CallbackList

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
        validation = validation_callback(cfg, val_env, run_dir, save_best, restored)
    callbacks = [validation] if validation is not None else []
    if progress is not None:
        callbacks.append(_progress_callback(progress, cfg.steps))
    callbacks.append(checkpoint_callback(cfg, run_dir, plan.run_meta, validation, ckpt))  # last: sets the RNGs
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


def train_policy(cfg: TrainConfig, progress: Callable[[int, int, float], None] | None = None) -> TrainResult:
    """Train a DQN on ``wtkit/TurbineInspection-v0`` and write the run folder.

    Everything is checked before the run folder is touched (the config, detector weights, device,
    ``init_from``, and for ``resume`` the checkpoint, its replay buffer and the run's files). A resumed
    run takes its settings from the checkpoint (``steps``, ``device``, ``plots`` and the thread counts
    may change) and continues exactly: its files and final policy are those of an uninterrupted run.

    Args:
        cfg: the run.
        progress: called after every environment step with (timesteps, total, steps/s).
    """
    import torch

    from wtkit.rl.policy_io import load_policy_state

    torch.set_num_threads(cfg.torch_threads)
    plan = _plan(cfg)
    cfg, run_dir, ckpt = plan.cfg, plan.run_dir, plan.resume
    venv = None
    try:
        _start_outputs(plan)
        venv = _make_venv(plan)
        model = _build_model(cfg, venv, plan.device, run_dir)
        if ckpt is not None:
            restore_training_state(model, venv, ckpt)
            log.info("resuming %s at %d steps", ckpt.path, model.num_timesteps)
        elif plan.init_state is not None:
            load_policy_state(model, plan.init_state, f"init_from: {cfg.init_from}")
        n0 = model.num_timesteps
        wall = _learn(model, plan, progress)
        last = _save_model(model, run_dir / "last_model.zip", plan.run_meta)
        best = run_dir / "best_model.zip"
        model_path = atomic_write_bytes(run_dir / "model.zip", best.read_bytes() if best.is_file() else last)
    finally:
        if venv is not None:
            venv.close()
        plan.probe_env.close()
    return _finish(plan, model, model_path, wall, model.num_timesteps - n0)


def _finish(plan: _Plan, model: Any, model_path: Path, wall: float, done: int) -> TrainResult:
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
