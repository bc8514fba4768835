"""The stable-baselines3 callbacks of a ``train-policy`` run: validation, progress and checkpoints.

:class:`ValidationCallback` flies the greedy policy on the validation episodes every ``eval_every``
steps (:mod:`wtkit.rl.validation`), :class:`ProgressCallback` reports the step count, and
:class:`CheckpointCallback` writes the checkpoints that resume a run exactly
(:mod:`wtkit.rl.checkpoint`). Importing this module imports stable-baselines3 (and torch):
:mod:`wtkit.rl.train` imports it when a run starts learning.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv

from wtkit.fsio import atomic_open, atomic_write_bytes
from wtkit.rl.checkpoint import set_rng_state, training_state
from wtkit.rl.checkpoint_io import BEST_MEMBER, CHECKPOINT_FORMAT, save_replay_buffer
from wtkit.rl.evaluate import run_episodes, run_vec_policy_episodes, summarise
from wtkit.rl.policy_io import file_sha256, policy_meta, policy_zip_bytes
from wtkit.rl.validation import VALIDATION_SEED_BASE, write_validation_csv

if TYPE_CHECKING:
    from wtkit.rl.checkpoint_io import Checkpoint
    from wtkit.rl.train import TrainConfig

log = logging.getLogger(__name__)


class ValidationCallback(BaseCallback):
    """Validates the greedy policy every ``cfg.eval_every`` steps; hands the best one to ``on_best``.

    Args:
        cfg: the run (``eval_every``, ``eval_episodes``, ``seed``, ``n_envs``, ``constant_obs``,
            ``init_from``).
        env: the environment the validation episodes are flown in (not a training one), or a
            vector env of such environments (flown several episodes at a time, the same episodes).
        run_dir: where ``validation.csv`` is written after every check.
        on_best: called with the model whenever a check beats every earlier one.
        restored: for a resumed run, the record at its checkpoint (:meth:`state` then:
            ``{"rows": [...], "best": [success_rate, mean_return] | None}``).

    The schedule counts environment steps, so it goes on unchanged after a resume.
    """

    def __init__(self, cfg: TrainConfig, env: Any, run_dir: Path, on_best: Callable[[Any], object],
                 restored: dict[str, Any] | None = None) -> None:
        super().__init__()
        self.cfg, self.val_env, self.run_dir, self.on_best = cfg, env, run_dir, on_best
        self.every = max(1, cfg.eval_every // cfg.n_envs)
        self.best: list[float] | None = None
        self.rows: list[str] = []
        if restored is not None:
            self.rows += [str(r) for r in restored["rows"]]
            self.best = None if restored["best"] is None else [float(v) for v in restored["best"]]

    def state(self) -> dict[str, Any]:
        """The validation record so far (stored in checkpoints)."""
        return {"rows": list(self.rows), "best": self.best}

    def _policy(self, obs: np.ndarray) -> int:
        x = np.zeros_like(obs) if self.cfg.constant_obs else obs
        return int(self.model.predict(x, deterministic=True)[0])

    def _batch_policy(self, obs: np.ndarray) -> np.ndarray:
        x = np.zeros_like(obs) if self.cfg.constant_obs else obs
        return self.model.predict(x, deterministic=True)[0]

    def _on_training_start(self) -> None:
        # A run started from another policy's network validates that policy first, so that
        # model.zip is never worse on validation than the policy the run started from.
        if self.cfg.init_from is not None and self.model.num_timesteps == 0:
            self._check()

    def _on_step(self) -> bool:
        if (self.model.num_timesteps // self.cfg.n_envs) % self.every == 0:
            self._check()
        return True

    def _check(self) -> None:
        cfg = self.cfg
        if isinstance(self.val_env, VecEnv):
            stream = VALIDATION_SEED_BASE + cfg.seed
            results = run_vec_policy_episodes(self.val_env, self._batch_policy, cfg.eval_episodes, stream)
        else:
            results = run_episodes(
                self.val_env, self._policy, cfg.eval_episodes, cfg.seed, seed_base=VALIDATION_SEED_BASE
            )
        stats = summarise("val", results)
        self.logger.record("eval/success_rate", stats.success_rate)
        self.logger.record("eval/mean_reward", stats.mean_return)
        self.logger.record("eval/mean_ep_length", stats.mean_length)
        self.rows.append(
            f"{self.num_timesteps},{stats.success_rate:.4f},{stats.mean_return:.4f},{stats.mean_length:.2f}"
        )
        write_validation_csv(self.run_dir, self.rows)
        score = [stats.success_rate, stats.mean_return]
        if self.best is None or score > self.best:
            self.best = score
            self.on_best(self.model)


class ProgressCallback(BaseCallback):
    """Calls ``progress(timesteps, total, steps/s of this call)`` after every environment step."""

    def __init__(self, progress: Callable[[int, int, float], None], total: int) -> None:
        super().__init__()
        self.progress, self.total = progress, total

    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()
        self._n0 = self.num_timesteps

    def _on_step(self) -> bool:
        dt = max(time.perf_counter() - self._t0, 1e-9)
        self.progress(self.num_timesteps, self.total, (self.num_timesteps - self._n0) / dt)
        return True


class CheckpointCallback(BaseCallback):
    """Writes checkpoints every ``cfg.checkpoint_every`` steps and at the end.

    Each is ``checkpoints/rl_model_<N>_steps.zip`` (the model, ``wtkit.json`` with ``run_meta`` and the
    training state, and the best model so far) with ``rl_model_replay_buffer_<N>_steps.npz``. A
    checkpoint is taken between two rollouts (after the updates that follow one), where the whole
    state is consistent, so ``<N>`` is the first multiple of ``train_freq`` steps at or after each
    multiple of ``checkpoint_every``. For a resumed run (``ckpt``) it also sets the random generators
    back when training starts, so it must come last in the callback list.

    Args:
        cfg: the run (``checkpoint_every``, ``n_envs``).
        run_dir: the run folder (checkpoints go to its ``checkpoints/``).
        run_meta: the run's ``env_config.json`` content, stored in every checkpoint.
        validation: the run's :class:`ValidationCallback` (its record is stored), or None.
        ckpt: the checkpoint a resumed run continues from, or None.
    """

    def __init__(self, cfg: TrainConfig, run_dir: Path, run_meta: dict[str, Any],
                 validation: ValidationCallback | None, ckpt: Checkpoint | None) -> None:
        super().__init__()
        self.cfg, self.run_dir, self.run_meta, self.validation, self.ckpt = cfg, run_dir, run_meta, validation, ckpt
        self.every = max(1, cfg.checkpoint_every)
        self.folder = run_dir / "checkpoints"

    def _on_training_start(self) -> None:
        self._saved = self.num_timesteps
        self._next = (self.num_timesteps // self.every + 1) * self.every
        if self.ckpt is not None:
            set_rng_state(self.ckpt.state["rng"], self.model.action_space.np_random)

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self._next:
            self._save()

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        if self.num_timesteps > self._saved:
            self._save()

    def _save(self) -> None:
        t, run_dir = self.num_timesteps, self.run_dir
        buf = self.folder / f"rl_model_replay_buffer_{t}_steps.npz"
        with atomic_open(buf) as fh:
            save_replay_buffer(self.model.replay_buffer, fh)
        state = training_state(self.model, self.training_env, self.validation, run_dir, self.cfg.n_envs)
        state["replay_buffer"] = {"file": buf.name, "sha256": file_sha256(buf)}
        meta = policy_meta(self.model, self.run_meta, CHECKPOINT_FORMAT) | {"training": state}
        best = run_dir / "best_model.zip"
        members = {BEST_MEMBER: best.read_bytes()} if best.is_file() else {}
        atomic_write_bytes(self.folder / f"rl_model_{t}_steps.zip", policy_zip_bytes(self.model, meta, members))
        self._saved = t
        self._next = (t // self.every + 1) * self.every
        log.info("checkpoint at %d steps", t)


__all__ = ["CheckpointCallback", "ProgressCallback", "ValidationCallback"]
