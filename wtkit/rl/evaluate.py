"""Evaluate policies on held-out start poses: success, return, length, distance error, failures.

Seeds: training streams use seed bases below :data:`EVAL_SEED_BASE`; evaluation episode k uses
the stream ``EVAL_SEED_BASE + seed`` (episode k of it, ``default_rng([base, k])``), a range no
training run draws from. Every policy in one table sees the same episodes.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wtkit.config import check_device, check_value
from wtkit.errors import ConfigError
from wtkit.rl import ENV_ID
from wtkit.rl.baselines import ConstantObservation, Policy, RandomPolicy, ScriptedPolicy
from wtkit.rl.config import EnvConfig, load_env_config
from wtkit.rl.report import (  # noqa: F401  (re-exported: the evaluation API)
    EpisodeResult,
    PolicyEvalReport,
    PolicyEvaluation,
    PolicyStats,
    _result,
    episode_result,
    summarise,
    wilson_interval,
)

log = logging.getLogger(__name__)

EVAL_SEED_BASE = 1_000_000


def run_vec_policy_episodes(
    venv: Any,
    policy: Any,
    episodes: int,
    stream: int,
    progress: Callable[[int, int], None] | None = None,
) -> list[EpisodeResult]:
    """:func:`run_episodes` in a vector env (:func:`wtkit.rl.vec.run_vec_episodes`: same episodes,
    several at a time); ``policy`` is a batch policy or one policy per environment."""
    from wtkit.rl.vec import run_vec_episodes

    got: dict[int, EpisodeResult] = {}

    def on_episode(k: int, infos: list[dict[str, Any]], ret: float) -> None:
        got[k] = episode_result(infos, ret)
        if progress is not None:
            progress(len(got), episodes)

    run_vec_episodes(venv, policy, episodes, stream, on_episode)
    return [got[k] for k in range(episodes)]


def run_episodes(
    env: Any,
    policy: Policy,
    episodes: int,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
    seed_base: int = EVAL_SEED_BASE,
    on_step: Callable[[int, int | None, float, dict[str, Any], bool], None] | None = None,
) -> list[EpisodeResult]:
    """Run ``episodes`` episodes of ``policy`` on ``env`` from the seed stream ``seed_base + seed``
    (by default the held-out evaluation streams).

    ``on_step(episode, action, reward, info, done)``, when given, is called after each reset
    (``action`` None, ``reward`` 0) and after each step, e.g. to film the episode (:func:`video_recorder`).
    """
    results = []
    obs, info = env.reset(seed=seed_base + seed)
    for k in range(episodes):
        if k > 0:
            obs, info = env.reset()
        if on_step is not None:
            on_step(k, None, 0.0, info, False)
        traj = [info["position"].tolist()]
        hub = info["hub"].tolist()
        ret, length = 0.0, 0
        while True:
            action = policy(obs)
            obs, r, terminated, truncated, info = env.step(action)
            ret += float(r)
            length += 1
            traj.append(info["position"].tolist())
            if on_step is not None:
                on_step(k, int(action), float(r), info, bool(terminated or truncated))
            if terminated or truncated:
                break
        results.append(_result(info, ret, length, traj, hub))
        if progress is not None:
            progress(k + 1, episodes)
    return results


def video_recorder(
    env: Any, folder: str | Path, name: str, episodes: int, fmt: str = "mp4", written: list[Path] | None = None
) -> Callable[[int, int | None, float, dict[str, Any], bool], None]:
    """An ``on_step`` for :func:`run_episodes` that films its first ``episodes`` episodes.

    ``env`` must render (``render_mode="rgb_array"``); episode k becomes ``folder/<name>_ep<k>.<fmt>``
    (:mod:`wtkit.viz.video`), written when the episode ends; each path is appended to ``written``.
    """
    from wtkit.rl.env import action_names
    from wtkit.viz.video import EpisodeVideo, TurbinePlan, episode_outcome, write_video

    cfg: EnvConfig = env.unwrapped.cfg
    names = action_names(cfg.actions)
    film: dict[int, EpisodeVideo] = {}

    def on_step(k: int, action: int | None, reward: float, info: dict[str, Any], done: bool) -> None:
        if k >= episodes:
            return
        if action is None:
            turbine = env.unwrapped.main_turbine  # the episode's main turbine (as TrajectoryRecorder reads it)
            plan = TurbinePlan.of(info["hub"], turbine.rotor_axis, turbine.rotor_radius_m, cfg.standoff_range_m)
            film[k] = EpisodeVideo(plan, cfg.max_steps, region=cfg.reward.region)
        film[k].add(env.render(), info, None if action is None else names[action], reward)
        if done:
            path = write_video(Path(folder) / f"{name}_ep{k:03d}.{fmt}", film.pop(k).frames(episode_outcome(info)))
            if written is not None:
                written.append(path)

    return on_step


def _load_dqn(model_path: str | Path, device: str) -> tuple[Any, dict[str, Any]]:
    """A train-policy ``model.zip`` as a stable-baselines3 DQN, and its run's settings.

    The zip is read by :func:`wtkit.rl.policy_io.read_policy_file` (weights as plain tensors, metadata as
    JSON: nothing in it is unpickled). The run's settings come from the ``env_config.json`` beside
    the file or, without one, from the copy the zip carries.
    """
    from wtkit.rl.policy_io import dqn_from_file, read_policy_file

    model_path = Path(model_path)
    pf = read_policy_file(model_path)
    meta_path = model_path.parent / "env_config.json"
    meta: dict[str, Any] = pf.run_meta
    if meta_path.is_file():
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise ConfigError(f"{meta_path}: not a readable run record ({str(exc).splitlines()[0]})") from None
        if not isinstance(meta, dict):
            raise ConfigError(f"{meta_path}: holds a JSON {type(meta).__name__}, expected an object")
    return dqn_from_file(pf, device=device), meta


def load_policy_run(model_path: str | Path, device: str = "cpu") -> tuple[Policy, dict[str, Any]]:
    """A deterministic policy from a ``train-policy`` model and the run's ``env_config.json``.

    Returns:
        (policy, run_meta) where run_meta holds ``env_config``, ``perception``, ``constant_obs``.
    """
    model, meta = _load_dqn(model_path, device)
    return _greedy_policy(model, meta), meta


def _greedy_policy(model: Any, meta: dict[str, Any]) -> Policy:
    """The deterministic policy of a loaded DQN (zeros in, for a ``--constant-obs`` run)."""
    constant = bool(meta.get("constant_obs", False))

    def policy(obs: np.ndarray) -> int:
        x = np.zeros_like(obs) if constant else obs
        action, _ = model.predict(x, deterministic=True)
        return int(action)

    return policy


def load_ensemble(model_paths: Sequence[str | Path], device: str = "cpu") -> Policy:
    """The greedy policy on the mean Q-values of several train-policy DQNs (e.g. training seeds).

    Seeds of the same recipe tend to fail in different episodes; acting on their mean Q-values
    corrects most of those errors. Every model must observe the perception (no ``--constant-obs``
    run) with the same observation and action spaces.
    """
    return _mean_q_policy([(path, *_load_dqn(path, device)) for path in model_paths])


def _mean_q_policy(loaded: Sequence[tuple[str | Path, Any, dict[str, Any]]]) -> Policy:
    """:func:`load_ensemble` on DQNs already loaded: (path, model, run meta) each."""
    import torch

    models: list[Any] = []
    for path, model, meta in loaded:
        if meta.get("constant_obs", False):
            raise ConfigError(f"ensemble: {path} is a --constant-obs run (it does not observe the perception)")
        if models and (
            model.observation_space.shape != models[0].observation_space.shape
            or model.action_space.n != models[0].action_space.n
        ):
            raise ConfigError(
                f"ensemble: {path} has observation {model.observation_space.shape} and {model.action_space.n} "
                f"actions, expected {models[0].observation_space.shape} and {models[0].action_space.n}"
            )
        models.append(model)
    if len(models) < 2:
        raise ConfigError(f"ensemble: needs at least 2 models, got {len(models)}")

    def policy(obs: np.ndarray) -> int:
        with torch.no_grad():
            q = sum(m.q_net(m.policy.obs_to_tensor(obs)[0]) for m in models)
        return int(q.argmax(dim=1)[0])

    return policy


@dataclass(frozen=True)
class EvalConfig:
    """What ``wtkit eval --policy`` compares."""

    policy: str
    """Path of the DQN ``model.zip``."""
    episodes: int = 100
    perception: str | None = None
    """yolo (the detector in the loop) | oracle (the ablation that reads the segmentation mask); None uses
    the run's perception (oracle for a zip without a run record)."""
    weights: str | None = None
    """Detector weights for yolo (None uses the run's, else the shipped detector)."""
    seed: int = 0
    constant_policy: str | None = None
    """Optional constant-observation DQN ``model.zip`` to include in the table."""
    compare_policies: tuple[str, ...] = ()
    """Further DQN ``model.zip`` files (e.g. one trained with the other perception) flown in the same
    environment and episodes; each is named by its run folder."""
    ensemble: bool = False
    """Also fly the ensemble of ``policy`` and every compare policy (the greedy action on their mean
    Q-values, :func:`load_ensemble`), named ``ensemble_<n>``."""
    baselines: bool = True
    """Include the random policy and the scripted controller."""
    device: str = "cpu"
    video_dir: str | None = None
    """Folder for videos of the first ``video_episodes`` episodes of the ``dqn`` policy (None: no videos)."""
    video_episodes: int = 3
    video_format: str = "mp4"
    """mp4 or gif."""
    n_envs: int = 0
    """Environments flying the episodes at once (:func:`run_vec_policy_episodes`, worker processes
    that batch their detector); 0: 8 with yolo perception, 1 with oracle; with videos, 1."""

    def __post_init__(self) -> None:
        check_value("episodes", self.episodes, lo=1)
        check_value("n_envs", self.n_envs, 0, 64)
        check_value("seed", self.seed, lo=0)
        check_device("device", self.device)
        check_value("video_episodes", self.video_episodes, lo=1)
        from wtkit.viz.video import VIDEO_FORMATS

        if self.video_format not in VIDEO_FORMATS:
            raise ConfigError(
                f"video_format: {self.video_format!r} is not a video format (expected {' or '.join(VIDEO_FORMATS)})"
            )
        if self.ensemble and not self.compare_policies:
            raise ConfigError("ensemble: needs policies to average (at least one --compare-policy besides --policy)")


def evaluate_policies(cfg: EvalConfig, progress: Callable[[str, int, int], None] | None = None) -> PolicyEvalReport:
    """Evaluate the DQN (and baselines) on the same held-out episodes.

    Returns:
        The :class:`PolicyEvalReport`: per policy its :class:`PolicyStats` and episodes, and (with
        ``video_dir``) the videos written; ``to_dict()`` gives the JSON report.
    """
    import gymnasium

    import wtkit.rl  # noqa: F401  (registers the env)

    if cfg.video_dir is not None:
        from wtkit.viz.video import check_video_format

        check_video_format(cfg.video_format)  # an encoder that is missing is refused before the episodes
    model, meta = _load_dqn(cfg.policy, cfg.device)
    env_cfg: EnvConfig = load_env_config(meta.get("env_config"))
    perception = cfg.perception or meta.get("perception", "oracle")  # a run without a record: the old default
    weights = cfg.weights or meta.get("weights")
    if perception == "yolo":
        from wtkit.rl.weights import check_detector, detector_weights

        weights = detector_weights(weights)  # None: the shipped detector
        if Path(weights).is_file():  # a hub name is checked by the environment once it is loaded
            check_detector(weights)
    from wtkit.rl.policy_io import check_action_set
    loaded = [(cfg.policy, model, meta)]
    policies: list[tuple[str, Policy]] = [("dqn", _greedy_policy(model, meta))]
    for path in cfg.compare_policies:
        other, other_meta = _load_dqn(path, cfg.device)
        check_action_set(path, other_meta, env_cfg.actions)
        loaded.append((path, other, other_meta))
        name = Path(path).resolve().parent.name
        taken = {n for n, _ in policies}
        if name in taken or name in ("dqn_constant_obs", "scripted", "random"):
            name = f"{name}_{len(policies)}"
        policies.append((name, _greedy_policy(other, other_meta)))
    if cfg.ensemble:
        # the same loaded networks as the single policies above (each model.zip is read once)
        policies.append((f"ensemble_{len(loaded)}", _mean_q_policy(loaded)))
    if cfg.constant_policy is not None:
        const, const_meta = load_policy_run(cfg.constant_policy, cfg.device)
        check_action_set(cfg.constant_policy, const_meta, env_cfg.actions)
        policies.append(("dqn_constant_obs", const))
    if cfg.baselines:
        policies.append(
            (
                "scripted",
                ScriptedPolicy(
                    env_cfg.width,
                    env_cfg.height,
                    env_cfg.fov_deg,
                    env_cfg.step_m,
                    env_cfg.yaw_step_deg,
                    env_cfg.max_depth_m,
                ),
            )
        )
        policies.append(("random", RandomPolicy(seed=cfg.seed)))
    n_envs = cfg.n_envs or (8 if perception == "yolo" else 1)
    if cfg.video_dir is None and n_envs > 1:
        return _evaluate_vec(cfg, policies, n_envs, perception, weights, env_cfg, progress)
    render_mode = None if cfg.video_dir is None else "rgb_array"  # oracle perception renders an extra image
    env = gymnasium.make(
        ENV_ID, perception=perception, weights=weights, config=env_cfg, render_mode=render_mode
    )
    rows: list[PolicyEvaluation] = []
    videos: list[Path] = []
    try:
        for name, pol in policies:
            cb = None if progress is None else (lambda i, n, _name=name: progress(_name, i, n))
            film = None
            if cfg.video_dir is not None and name == "dqn":
                film = video_recorder(env, cfg.video_dir, name, cfg.video_episodes, cfg.video_format, videos)
            rows.append(_evaluation(name, run_episodes(env, pol, cfg.episodes, cfg.seed, cb, on_step=film)))
    finally:
        env.close()
    return PolicyEvalReport(perception, cfg.seed, tuple(rows), env_cfg, tuple(videos))


def _evaluation(name: str, results: list[EpisodeResult]) -> PolicyEvaluation:
    """One policy's episodes and their summary (logged)."""
    stats = summarise(name, results)
    log.info("%s: success %.2f, return %.1f", name, stats.success_rate, stats.mean_return)
    return PolicyEvaluation(stats, tuple(results))


def _evaluate_vec(
    cfg: EvalConfig,
    policies: list[tuple[str, Policy]],
    n_envs: int,
    perception: str,
    weights: Any,
    env_cfg: EnvConfig,
    progress: Callable[[str, int, int], None] | None,
) -> PolicyEvalReport:
    """:func:`evaluate_policies`' episodes flown ``n_envs`` at a time (the same episodes)."""
    import copy

    from wtkit.rl.vec import grouped_inspection_envs

    venv = grouped_inspection_envs(min(n_envs, cfg.episodes), perception, weights, env_cfg)
    rows: list[PolicyEvaluation] = []
    try:
        for name, pol in policies:
            cb = None if progress is None else (lambda i, n, _name=name: progress(_name, i, n))
            # the scripted controller keeps state within an episode: one per environment
            per_env = [copy.deepcopy(pol) if isinstance(pol, ScriptedPolicy) else pol for _ in range(venv.num_envs)]
            results = run_vec_policy_episodes(venv, per_env, cfg.episodes, EVAL_SEED_BASE + cfg.seed, cb)
            rows.append(_evaluation(name, results))
    finally:
        venv.close()
    return PolicyEvalReport(perception, cfg.seed, tuple(rows), env_cfg)


__all__ = [
    "EVAL_SEED_BASE",
    "EpisodeResult",
    "EvalConfig",
    "PolicyEvalReport",
    "PolicyEvaluation",
    "PolicyStats",
    "ConstantObservation",
    "evaluate_policies",
    "load_ensemble",
    "load_policy_run",
    "run_episodes",
    "summarise",
    "video_recorder",
]
