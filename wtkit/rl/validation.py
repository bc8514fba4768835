"""Validation during DQN training: the greedy policy on a fixed set of episodes, and best-model selection.

Every ``eval_every`` environment steps the greedy policy flies the same ``eval_episodes`` episodes of
its own seed stream (:data:`VALIDATION_SEED_BASE` + seed, which neither training nor the held-out
evaluation draws from). Each check is a row of ``validation.csv`` and ``eval/*`` scalars of the
logger; the policy with the highest success rate (ties: the higher mean return) is handed to the
run's ``on_best`` (which writes ``best_model.zip``). The checks are made by
:class:`wtkit.rl.callbacks.ValidationCallback`; this module holds the stream and the file.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from wtkit.fsio import atomic_write_text

VALIDATION_SEED_BASE = 500_000
"""Validation episodes (best-model selection) use stream VALIDATION_SEED_BASE + seed: neither
training nor the held-out evaluation draws from it."""
VALIDATION_HEADER = "timesteps,success_rate,mean_return,mean_length"
"""The first line of ``validation.csv``."""


def write_validation_csv(run_dir: Path, rows: Sequence[str]) -> Path:
    """Write ``run_dir/validation.csv`` atomically: :data:`VALIDATION_HEADER`, then ``rows``."""
    return atomic_write_text(run_dir / "validation.csv", "\n".join([VALIDATION_HEADER, *rows]) + "\n")
