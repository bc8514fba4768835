"""DQN training of the inspection policy with stable-baselines3 (``wtkit train-policy``).

Defaults follow the authors' setup (train_freq 4, learning_starts 250, buffer 100 000,
max_grad_norm 10, Huber loss, epsilon 1.0 -> 0.01 at 50 % of 15 000 steps) except where a small
state observation allows better, each noted on its field. The run folder ``<project>/<name>/``
receives ``model.zip``, ``env_config.json``, ``monitor.csv``, ``trajectories.jsonl``,
``summary.json`` (timesteps, wall time), TensorBoard logs under ``tb/``, checkpoints under
``checkpoints/`` (with the replay buffer, for ``resume``) and the plots of
:mod:`wtkit.viz.rl_plots`.
"""

from __future__ import annotations

import dataclasses
import io
import logging
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from wtkit.config import check_value, to_mapping
from wtkit.errors import ConfigError
from wtkit.fsio import atomic_write_bytes, atomic_write_json
from wtkit.rl.config import load_env_config

log = logging.getLogger(__name__)

MAX_TRAIN_SEED = 100_000
"""Training seed bases stay below this (evaluation uses 1 000 000 and up)."""
VALIDATION_SEED_BASE = 500_000
"""Validation episodes (best-model selection) use stream VALIDATION_SEED_BASE + seed: neither
training nor the held-out evaluation draws from it."""


@dataclass(frozen=True)
class TrainConfig:
    """One ``train-policy`` run."""

    steps: int = 15_000
    perception: Literal["oracle", "yolo"] = "oracle"
    weights: str | None = None
    """Detector checkpoint for perception=yolo."""
    n_envs: int = 1
    """Parallel environments (SubprocVecEnv when > 1)."""
    seed: int = 0
    env_config: str | None = None
    """EnvConfig YAML (None: defaults)."""
    project: str = "runs/policy"
    name: str | None = None
    """Run folder name; None picks the next free exp, exp2, ..."""
    device: str = "auto"
    resume: bool = False
    """Continue from the newest checkpoint of the run folder."""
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
    """Authors: 1. Sixteen updates per four steps (replay ratio 4): 15 000 steps are few, updates of the
    small MLP are cheap. With 8, 1 of 3 seeds still hovered short of the rotor after 15 000 steps."""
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
        check_value("n_envs", self.n_envs, 1, 64)
        check_value("seed", self.seed, 0, MAX_TRAIN_SEED - 1)
        if self.perception not in ("oracle", "yolo"):
            raise ConfigError(f"perception: expected 'oracle' or 'yolo', got {self.perception!r}")
        if self.perception == "yolo" and not self.weights:
            raise ConfigError("weights: --perception yolo needs detector weights (--weights PATH)")
        if self.weights is not None and not Path(self.weights).is_file():
            raise ConfigError(f"weights: {self.weights}: file not found")
        if self.env_config is not None and not Path(self.env_config).is_file():
            raise ConfigError(f"config: {self.env_config}: file not found")
        if self.init_from is not None and not Path(self.init_from).is_file():
            raise ConfigError(f"init_from: {self.init_from}: file not found")
        check_value("exploration_initial_eps", self.exploration_initial_eps, 0.0, 1.0)
        check_value("exploration_final_eps", self.exploration_final_eps, 0.0, 1.0)
        check_value("exploration_fraction", self.exploration_fraction, 0.0, 1.0)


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
        if not re.fullmatch(r"[\w.-]+", name):
            raise ConfigError(f"name: {name!r} (expected letters, digits, '_', '-' or '.')")
        return project / name
    k = 1
    while (project / ("exp" if k == 1 else f"exp{k}")).exists():
        k += 1
    return project / ("exp" if k == 1 else f"exp{k}")


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The checkpoint with the most steps in ``run_dir/checkpoints``, or None."""
    ckpts = list((run_dir / "checkpoints").glob("rl_model_*_steps.zip"))
    if not ckpts:
        return None
    return max(ckpts, key=lambda p: int(re.findall(r"_(\d+)_steps", p.name)[0]))


def _env_factory(rank: int, cfg: TrainConfig, env_cfg: Any, run_dir: Path) -> Callable[[], Any]:
    def make() -> Any:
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
            "wtkit/TurbineInspection-v0", perception=cfg.perception, weights=cfg.weights, config=env_cfg_here
        )
        suffix = "" if rank == 0 else f"_{rank}"
        env = TrajectoryRecorder(env, run_dir / f"trajectories{suffix}.jsonl", cfg.trajectory_every)
        env = Monitor(
            env,
            str(run_dir / f"monitor{suffix}.csv"),
            info_keywords=("is_success",),
            override_existing=not cfg.resume,
        )
        if cfg.constant_obs:
            env = ConstantObservation(env)
        return env

    return make


def _save_model(model: Any, path: Path) -> bytes:
    """Write an SB3 model's zip atomically to ``path``; return its bytes."""
    buf = io.BytesIO()
    model.save(buf)
    atomic_write_bytes(path, buf.getvalue())
    return buf.getvalue()


def _validation_callback(cfg: TrainConfig, env_cfg: Any, run_dir: Path) -> Any:
    """Every ``eval_every`` steps: the greedy policy on the same ``eval_episodes`` validation episodes.

    Rows go to ``validation.csv`` (timesteps, success_rate, mean_return, mean_length) and to the
    logger (``eval/*``); ``best_model.zip`` keeps the policy with the highest success rate (ties:
    the higher mean return).
    """
    import gymnasium
    import numpy as np
    from stable_baselines3.common.callbacks import BaseCallback

    import wtkit.rl  # noqa: F401
    from wtkit.fsio import atomic_write_text
    from wtkit.rl.evaluate import run_episodes, summarise

    env = gymnasium.make("wtkit/TurbineInspection-v0", perception=cfg.perception, weights=cfg.weights, config=env_cfg)

    class _Validation(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.best: tuple[float, float] | None = None
            self.rows = ["timesteps,success_rate,mean_return,mean_length"]

        def _policy(self, obs: np.ndarray) -> int:
            x = np.zeros_like(obs) if cfg.constant_obs else obs
            return int(self.model.predict(x, deterministic=True)[0])

        def _on_training_start(self) -> None:
            start = self.model.num_timesteps
            if cfg.resume:
                self._restore(start)
            # A run started from another policy's network validates that policy first, so that
            # model.zip is never worse on validation than the policy the run started from.
            if cfg.init_from is not None and start == 0:
                self._check()

        def _restore(self, start: int) -> None:
            """Continue the validation record of a resumed run.

            Rows up to the checkpoint are kept (later ones are measured again); the best score is
            taken over every row, as best_model.zip holds the best policy validated so far.
            """
            path = run_dir / "validation.csv"
            if not path.is_file() or not (run_dir / "best_model.zip").is_file():
                return
            for line in path.read_text().splitlines()[1:]:
                try:
                    t, success, ret = (float(v) for v in line.split(",")[:3])
                except ValueError:
                    continue
                if t <= start:
                    self.rows.append(line)
                if self.best is None or (success, ret) > self.best:
                    self.best = (success, ret)

        def _on_step(self) -> bool:
            if self.n_calls % max(1, cfg.eval_every // cfg.n_envs) == 0:
                self._check()
            return True

        def _check(self) -> None:
            stats = summarise(
                "val", run_episodes(env, self._policy, cfg.eval_episodes, cfg.seed, seed_base=VALIDATION_SEED_BASE)
            )
            self.logger.record("eval/success_rate", stats.success_rate)
            self.logger.record("eval/mean_reward", stats.mean_return)
            self.logger.record("eval/mean_ep_length", stats.mean_length)
            self.rows.append(
                f"{self.num_timesteps},{stats.success_rate:.4f},{stats.mean_return:.4f},{stats.mean_length:.2f}"
            )
            atomic_write_text(run_dir / "validation.csv", "\n".join(self.rows) + "\n")
            score = (stats.success_rate, stats.mean_return)
            if self.best is None or score > self.best:
                self.best = score
                _save_model(self.model, run_dir / "best_model.zip")

        def _on_training_end(self) -> None:
            env.close()

    return _Validation()


def _progress_callback(progress: Callable[[int, int, float], None], total: int) -> Any:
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


def _load_q_network(model: Any, path: str, device: str) -> None:
    """Copy the Q-network (and its target) of the model.zip ``path`` into ``model``.

    Only the archive's ``policy.pth`` is read, with ``torch.load(weights_only=True)``.
    """
    from stable_baselines3.common.save_util import load_from_zip_file

    try:
        _, params, _ = load_from_zip_file(path, device=device, load_data=False)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"init_from: cannot read {path} as a train-policy model.zip ({exc})") from None
    state = params.get("policy")
    if state is None:
        raise ConfigError(f"init_from: {path} holds no policy weights (policy.pth)")
    own = model.policy.state_dict()
    bad = sorted(k for k in own if k not in state or tuple(state[k].shape) != tuple(own[k].shape))
    if bad:
        raise ConfigError(
            f"init_from: {path} does not fit this run's network ({bad[0]}: expected "
            f"{tuple(own[bad[0]].shape)}, found {tuple(state[bad[0]].shape) if bad[0] in state else 'nothing'})"
        )
    model.policy.load_state_dict({k: state[k] for k in own})


def train_policy(cfg: TrainConfig, progress: Callable[[int, int, float], None] | None = None) -> TrainResult:
    """Train a DQN on ``wtkit/TurbineInspection-v0`` and write the run folder.

    Args:
        cfg: the run.
        progress: called after every environment step with (timesteps, total, steps/s).
    """
    import torch
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    torch.set_num_threads(cfg.torch_threads)
    env_cfg = load_env_config(cfg.env_config)
    project = Path(cfg.project)
    run_dir = next_run_dir(project, cfg.name)
    ckpt = latest_checkpoint(run_dir) if cfg.resume else None
    if cfg.resume and ckpt is None:
        raise ConfigError(f"resume: no checkpoint in {run_dir / 'checkpoints'} (nothing to resume)")
    run_dir.mkdir(parents=True, exist_ok=True)
    if not cfg.resume:
        stale_files = [run_dir / "best_model.zip", run_dir / "validation.csv"]
        for stale in [*run_dir.glob("monitor*.csv"), *run_dir.glob("trajectories*.jsonl"), *stale_files]:
            stale.unlink(missing_ok=True)
    from wtkit import __version__

    atomic_write_json(
        run_dir / "env_config.json",
        {
            "env_id": "wtkit/TurbineInspection-v0",
            "wtkit_version": __version__,
            "perception": cfg.perception,
            "weights": cfg.weights,
            "constant_obs": cfg.constant_obs,
            "env_config": to_mapping(env_cfg),
            "train": to_mapping(cfg),
        },
    )
    factories = [_env_factory(i, cfg, env_cfg, run_dir) for i in range(cfg.n_envs)]
    venv = SubprocVecEnv(factories, start_method="spawn") if cfg.n_envs > 1 else DummyVecEnv(factories)
    device = cfg.device
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    try:
        if ckpt is not None:
            model = DQN.load(
                str(ckpt),
                env=venv,
                device=device,
                tensorboard_log=str(run_dir / "tb"),
                custom_objects={"replay_buffer_class": None},  # rebuilt from n_steps, no spurious warning
            )
            buf = ckpt.with_name(ckpt.name.replace("rl_model_", "rl_model_replay_buffer_").replace(".zip", ".pkl"))
            if buf.is_file():
                model.load_replay_buffer(str(buf))
            venv.seed(cfg.seed + model.num_timesteps)
            log.info("resuming %s at %d steps", ckpt, model.num_timesteps)
        else:
            model = DQN(
                "MlpPolicy",
                venv,
                learning_rate=cfg.learning_rate,
                buffer_size=cfg.buffer_size,
                learning_starts=cfg.learning_starts,
                batch_size=cfg.batch_size,
                train_freq=cfg.train_freq,
                gradient_steps=cfg.gradient_steps,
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
            if cfg.init_from is not None:
                _load_q_network(model, cfg.init_from, device)
        callbacks = [
            CheckpointCallback(
                save_freq=max(1, cfg.checkpoint_every // cfg.n_envs),
                save_path=str(run_dir / "checkpoints"),
                save_replay_buffer=True,
            )
        ]
        if cfg.eval_every > 0:
            callbacks.append(_validation_callback(cfg, env_cfg, run_dir))
        if progress is not None:
            callbacks.append(_progress_callback(progress, cfg.steps))
        remaining = cfg.steps - model.num_timesteps
        t0 = time.perf_counter()
        n0 = model.num_timesteps
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=CallbackList(callbacks),
                tb_log_name="dqn",
                reset_num_timesteps=ckpt is None,
                log_interval=4,
            )
        wall = time.perf_counter() - t0
        last = _save_model(model, run_dir / "last_model.zip")
        best = run_dir / "best_model.zip"
        chosen = best.read_bytes() if best.is_file() else last
        model_path = atomic_write_bytes(run_dir / "model.zip", chosen)
        rew = [e["r"] for e in model.ep_info_buffer]
        lens = [e["l"] for e in model.ep_info_buffer]
    finally:
        venv.close()
    plots: tuple[Path, ...] = ()
    if cfg.plots:
        from wtkit.viz.rl_plots import plot_training_run

        plots = tuple(plot_training_run(run_dir, env_cfg))
    episodes = _count_episodes(run_dir)
    done = model.num_timesteps - n0
    atomic_write_json(
        run_dir / "summary.json",
        {
            "timesteps": int(model.num_timesteps),
            "episodes": episodes,
            "wall_s": round(wall, 2),
            "steps_per_s": round(done / wall, 2) if wall > 0 else None,
            "ep_rew_mean_last100": float(sum(rew) / len(rew)) if rew else None,
            "ep_len_mean_last100": float(sum(lens) / len(lens)) if lens else None,
            "resumed_from": str(ckpt) if ckpt is not None else None,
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
    n = 0
    for f in run_dir.glob("monitor*.csv"):
        lines = f.read_text(encoding="utf-8").splitlines()
        n += max(0, len(lines) - 2)
    return n
