"""What a policy evaluation reports: per-episode results, per-policy statistics with Wilson
intervals, and the typed report of ``eval --policy`` (its ``to_dict()`` is the JSON report)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wtkit.rl.config import EnvConfig


@dataclass(frozen=True)
class EpisodeResult:
    """One evaluation episode."""

    success: bool
    ret: float
    length: int
    final_distance_m: float
    distance_error_m: float
    collided: bool
    lost_target: bool
    trajectory: list[list[float]] = field(default_factory=list)
    """(steps + 1, 3) world positions (m)."""
    hub: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class PolicyStats:
    """Aggregates of one policy over the evaluation episodes."""

    name: str
    episodes: int
    success_rate: float
    mean_return: float
    std_return: float
    mean_length: float
    mean_distance_error_m: float
    collisions: int
    target_losses: int
    success_ci95: tuple[float, float] = (0.0, 1.0)
    """Wilson 95 % interval of the success rate over these episodes."""


@dataclass(frozen=True)
class PolicyEvaluation:
    """One policy of an evaluation: its row of the table and its episodes."""

    stats: PolicyStats
    episodes: tuple[EpisodeResult, ...]
    """The episodes in order (episode k of every policy starts from the same pose)."""

    @property
    def name(self) -> str:
        return self.stats.name


@dataclass(frozen=True)
class PolicyEvalReport:
    """Outcome of :func:`evaluate_policies` (``wtkit eval --policy``).

    Attributes:
        perception: the perception the policies flew with (``yolo`` or ``oracle``).
        seed: the held-out episode stream.
        policies: one per policy, in the table's order.
        env_config: the environment every policy flew in.
        videos: the videos written (the first episodes of ``dqn``; empty without ``video_dir``).
    """

    perception: str
    seed: int
    policies: tuple[PolicyEvaluation, ...]
    env_config: EnvConfig
    videos: tuple[Path, ...] = ()

    @property
    def stats(self) -> tuple[PolicyStats, ...]:
        """The rows of the table, one per policy."""
        return tuple(p.stats for p in self.policies)

    def policy(self, name: str) -> PolicyEvaluation:
        """The policy called ``name``.

        Raises:
            KeyError: no policy has that name.
        """
        for p in self.policies:
            if p.name == name:
                return p
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """The ``--json-out`` report: ``perception``, ``seed``, ``stats`` (a :class:`PolicyStats` dict per
        policy), ``env_config`` and ``episodes`` (per policy name, an :class:`EpisodeResult` dict per episode)."""
        from wtkit.config import to_mapping

        return {
            "perception": self.perception,
            "seed": self.seed,
            "stats": [asdict(p.stats) for p in self.policies],
            "env_config": to_mapping(self.env_config),
            "episodes": {p.name: [asdict(r) for r in p.episodes] for p in self.policies},
        }


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a success rate (``z`` = 1.96: 95 %); (0, 1) for no episodes."""
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (float(max(0.0, centre - half)), float(min(1.0, centre + half)))


def summarise(name: str, results: list[EpisodeResult]) -> PolicyStats:
    """Aggregate per-episode results into :class:`PolicyStats`."""
    rets = np.array([r.ret for r in results], dtype=np.float64)
    return PolicyStats(
        name=name,
        episodes=len(results),
        success_rate=float(np.mean([r.success for r in results])) if results else 0.0,
        mean_return=float(rets.mean()) if results else 0.0,
        std_return=float(rets.std()) if results else 0.0,
        mean_length=float(np.mean([r.length for r in results])) if results else 0.0,
        mean_distance_error_m=float(np.mean([r.distance_error_m for r in results])) if results else 0.0,
        collisions=int(sum(r.collided for r in results)),
        target_losses=int(sum(r.lost_target for r in results)),
        success_ci95=wilson_interval(sum(bool(r.success) for r in results), len(results)),
    )


def _result(info: dict[str, Any], ret: float, length: int, traj: list[list[float]], hub: list[float]) -> EpisodeResult:
    """An episode's result from its last step's ``info``."""
    return EpisodeResult(
        success=bool(info.get("is_success", False)),
        ret=ret,
        length=length,
        final_distance_m=float(info["distance_m"]),
        distance_error_m=float(info["distance_error_m"]),
        collided=bool(info["collided"]),
        lost_target=bool(info["lost_target"]),
        trajectory=traj,
        hub=hub,
    )


def episode_result(infos: Sequence[dict[str, Any]], ret: float) -> EpisodeResult:
    """An episode's result from its reset info followed by every step's info (and its return)."""
    return _result(infos[-1], ret, len(infos) - 1, [i["position"].tolist() for i in infos], infos[0]["hub"].tolist())
