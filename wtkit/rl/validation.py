"""Validation during DQN training: the greedy policy on a fixed set of episodes, and best-model selection.

Every ``eval_every`` environment steps the greedy policy flies the same ``eval_episodes`` episodes of
its own seed stream (:data:`VALIDATION_SEED_BASE` + seed, which neither training nor the held-out
evaluation draws from). Each check is a row of ``validation.csv`` and ``eval/*`` scalars of the
logger; the policy with the highest success rate (ties: the higher mean return) is handed to the
run's ``on_best`` (which writes ``best_model.zip``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wtkit.fsio import atomic_write_text

if TYPE_CHECKING:
    from wtkit.rl.train import TrainConfig

VALIDATION_SEED_BASE = 500_000
"""Validation episodes (best-model selection) use stream VALIDATION_SEED_BASE + seed: neither
training nor the held-out evaluation draws from it."""
VALIDATION_HEADER = "timesteps,success_rate,mean_return,mean_length"
"""The first line of ``validation.csv``."""


def write_validation_csv(run_dir: Path, rows: Sequence[str]) -> Path:
    """Write ``run_dir/validation.csv`` atomically: :data:`VALIDATION_HEADER`, then ``rows``."""
    return atomic_write_text(run_dir / "validation.csv", "\n".join([VALIDATION_HEADER, *rows]) + "\n")


def validation_callback(cfg: TrainConfig, env: Any, run_dir: Path, on_best: Callable[[Any], object],
                        restored: dict[str, Any] | None = None) -> Any:
    """A stable-baselines3 callback validating the greedy policy every ``cfg.eval_every`` steps.

    Args:
        cfg: the run (``eval_every``, ``eval_episodes``, ``seed``, ``n_envs``, ``constant_obs``,
            ``init_from``).
        env: the environment the validation episodes are flown in (not a training one), or a
            vector env of such environments (flown several episodes at a time, the same episodes).
        run_dir: where ``validation.csv`` is written after every check.
        on_best: called with the model whenever a check beats every earlier one.
        restored: for a resumed run, the record at its checkpoint (``state()`` of the callback then:
            ``{"rows": [...], "best": [success_rate, mean_return] | None}``).

    The schedule counts environment steps, so it goes on unchanged after a resume.
    """
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecEnv

    from wtkit.rl.evaluate import run_episodes, run_vec_policy_episodes, summarise

    every = max(1, cfg.eval_every // cfg.n_envs)

    class _Validation(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.best: list[float] | None = None
            self.rows: list[str] = []
            if restored is not None:
                self.rows += [str(r) for r in restored["rows"]]
                self.best = None if restored["best"] is None else [float(v) for v in restored["best"]]

        def state(self) -> dict[str, Any]:
            """The validation record so far (stored in checkpoints)."""
            return {"rows": list(self.rows), "best": self.best}

        def _policy(self, obs: np.ndarray) -> int:
            x = np.zeros_like(obs) if cfg.constant_obs else obs
            return int(self.model.predict(x, deterministic=True)[0])

        def _on_training_start(self) -> None:
            # A run started from another policy's network validates that policy first, so that
            # model.zip is never worse on validation than the policy the run started from.
            if cfg.init_from is not None and self.model.num_timesteps == 0:
                self._check()

        def _on_step(self) -> bool:
            if (self.model.num_timesteps // cfg.n_envs) % every == 0:
                self._check()
            return True

        def _batch_policy(self, obs: np.ndarray) -> np.ndarray:
            x = np.zeros_like(obs) if cfg.constant_obs else obs
            return self.model.predict(x, deterministic=True)[0]

        def _check(self) -> None:
            if isinstance(env, VecEnv):
                stream = VALIDATION_SEED_BASE + cfg.seed
                results = run_vec_policy_episodes(env, self._batch_policy, cfg.eval_episodes, stream)
            else:
                results = run_episodes(env, self._policy, cfg.eval_episodes, cfg.seed, seed_base=VALIDATION_SEED_BASE)
            stats = summarise("val", results)
            self.logger.record("eval/success_rate", stats.success_rate)
            self.logger.record("eval/mean_reward", stats.mean_return)
            self.logger.record("eval/mean_ep_length", stats.mean_length)
            self.rows.append(
                f"{self.num_timesteps},{stats.success_rate:.4f},{stats.mean_return:.4f},{stats.mean_length:.2f}"
            )
            write_validation_csv(run_dir, self.rows)
            score = [stats.success_rate, stats.mean_return]
            if self.best is None or score > self.best:
                self.best = score
                on_best(self.model)

    return _Validation()
