"""A ``train-policy`` run before it learns: its plan, its first writes, its environments and its DQN.

:func:`plan_run` reads and checks everything the run needs (the config, a checkpoint to resume, the
detector weights, the device, ``init_from``, an environment built with the run's settings) and
writes nothing; :func:`start_outputs` then makes the run folder's first writes, :func:`make_venv`
builds the training environments and :func:`build_model` the seeded DQN.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wtkit.config import to_mapping
from wtkit.errors import ConfigError, WtkitError
from wtkit.fsio import atomic_write_json
from wtkit.rl import ENV_ID
from wtkit.rl.checkpoint import (
    EpisodeLog,
    check_run_files,
    check_training_state,
    latest_checkpoint,
    monitor_path,
    resume_config,
    rewind_run_files,
    trajectory_path,
)
from wtkit.rl.config import load_env_config
from wtkit.rl.vec import env_workers
from wtkit.rl.weights import check_detector

if TYPE_CHECKING:
    from wtkit.rl.train import TrainConfig


@dataclass
class RunPlan:
    """A run checked and ready to start: nothing of it has been written yet."""

    cfg: TrainConfig
    env_cfg: Any
    run_dir: Path
    device: str
    run_meta: dict[str, Any]
    probe_env: Any
    """An environment built with the run's settings (the validation env; it proves the settings work)."""
    resume: Any = None
    """The :class:`~wtkit.rl.checkpoint_io.Checkpoint` to continue from."""
    init_state: dict[str, Any] | None = None
    """``policy.pth`` of ``init_from``."""


def plan_run(cfg: TrainConfig, run_dir: Path) -> RunPlan:
    """Read and check everything a run in ``run_dir`` needs (config, checkpoint, weights, device,
    init_from, env); nothing is written."""
    import gymnasium

    import wtkit.rl  # noqa: F401  (registers the env)
    from wtkit.detect.weights import select_device
    from wtkit.rl.checkpoint_io import read_checkpoint
    from wtkit.rl.policy_io import check_action_set, check_spaces, env_spaces, read_policy_file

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
        run_meta = _run_record(cfg, env_cfg)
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
    return RunPlan(cfg, env_cfg, run_dir, device, run_meta, probe, ckpt, init.policy if init else None)


def _run_record(cfg: TrainConfig, env_cfg: Any) -> dict[str, Any]:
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


def start_outputs(plan: RunPlan) -> None:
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


def build_model(cfg: TrainConfig, venv: Any, device: str, run_dir: Path) -> Any:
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


def make_venv(plan: RunPlan) -> Any:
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
