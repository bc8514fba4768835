"""Checkpoints of a policy run and its exact resume.

A checkpoint ``checkpoints/rl_model_<N>_steps.zip`` is a policy zip whose ``wtkit.json`` holds, under
``training``, what continues the run exactly from step N: the step, update and episode counters,
epsilon, the last observations, every random generator, each environment's episode cursor and the
actions of its episode in progress, the validation record and the sizes of the files the
environments append to. The replay buffer is ``rl_model_replay_buffer_<N>_steps.npz`` beside it
(read and written by :mod:`wtkit.rl.checkpoint_io`, no pickle), and the run's ``best_model.zip`` at
step N is a member of the zip.

This module gathers the training state that :class:`wtkit.rl.callbacks.CheckpointCallback` writes
(:func:`training_state`), checks a checkpoint before a resumed run writes anything
(:func:`check_training_state`, :func:`check_run_files`), cuts the run folder back to it
(:func:`rewind_run_files`) and puts a freshly built model and its environments back where it was
taken (:func:`restore_training_state`, with :class:`EpisodeLog` replaying each episode in progress).
"""

from __future__ import annotations

import base64
import dataclasses
import logging
import os
import random
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium
import numpy as np

from wtkit.config import from_mapping, to_mapping
from wtkit.errors import ConfigError, WeightsError
from wtkit.fsio import atomic_write_bytes
from wtkit.rl.checkpoint_io import check_replay_fits, fill_replay_buffer, replay_buffer_path
from wtkit.rl.policy_io import env_spaces, load_policy_state
from wtkit.rl.recording import TrajectoryRecorder
from wtkit.rl.validation import write_validation_csv

if TYPE_CHECKING:
    from wtkit.rl.checkpoint_io import Checkpoint
    from wtkit.rl.train import TrainConfig

log = logging.getLogger(__name__)

_CHECKPOINT = re.compile(r"rl_model_(\d+)_steps\.zip")


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The checkpoint with the most steps in ``run_dir/checkpoints``, or None."""
    found = [(int(m.group(1)), p) for p in (run_dir / "checkpoints").glob("rl_model_*_steps.zip")
             if (m := _CHECKPOINT.fullmatch(p.name))]
    return max(found)[1] if found else None


# -- the settings of a resumed run -------------------------------------------------------------------

_RESUME_FREE = ("device", "resume", "plots", "torch_threads", "detector_threads", "project", "name")
"""Options a resumed run takes from the command line; the others come from the checkpoint."""


def _same_setting(name: str, a: Any, b: Any) -> bool:
    """Whether two values of option ``name`` are the same setting (paths compared resolved)."""
    if name in ("weights", "env_config", "init_from") and a is not None and b is not None:
        return Path(a).resolve() == Path(b).resolve()
    return to_mapping(a) == to_mapping(b)


def resume_config(cfg: TrainConfig, stored: dict[str, Any], ckpt: Path) -> TrainConfig:
    """The configuration of a resumed run: the checkpoint's, with the options a resume may change.

    ``stored`` is the ``train`` mapping of the checkpoint's run settings, ``ckpt`` its path.

    An option left at its default takes the run's value (``steps`` too: the run's total); one given
    with another value than the run's is refused, except ``steps`` (a new total) and
    :data:`_RESUME_FREE`.
    """
    fields = {f.name: f for f in dataclasses.fields(type(cfg))}
    unknown = sorted(set(stored) - set(fields))
    if unknown:
        raise ConfigError(f"resume: {ckpt}: unknown setting {unknown[0]!r} (written by another wtkit version)")
    merged: dict[str, Any] = {}
    for name, f in fields.items():
        given, default = getattr(cfg, name), f.default
        run = stored.get(name, default)
        if name in _RESUME_FREE:
            merged[name] = given
        elif name == "steps":
            merged[name] = run if given == default else given
        elif _same_setting(name, given, default) or _same_setting(name, given, run):
            merged[name] = run
        else:
            raise ConfigError(
                f"{name}: {given!r} differs from the run's {run!r} (--resume continues {ckpt.parent.parent.name} "
                "with its own settings; leave the option out)"
            )
    # read when the run started, not needed to continue it: a file gone since is no reason to refuse
    for name in ("env_config", "init_from"):
        if merged[name] is not None and not Path(merged[name]).is_file():
            merged[name] = None
    return from_mapping(type(cfg), merged)


# -- the files the training environments append to ---------------------------------------------------


def monitor_path(run_dir: Path, rank: int) -> Path:
    """Environment ``rank``'s ``Monitor`` file (stable-baselines3 appends ``.monitor.csv`` to names
    that do not end with it, hence ``monitor_1.csv.monitor.csv``)."""
    return run_dir / ("monitor.csv" if rank == 0 else f"monitor_{rank}.csv.monitor.csv")


def trajectory_path(run_dir: Path, rank: int) -> Path:
    """Environment ``rank``'s :class:`~wtkit.rl.recording.TrajectoryRecorder` file."""
    return run_dir / ("trajectories.jsonl" if rank == 0 else f"trajectories_{rank}.jsonl")


def run_files(run_dir: Path, n_envs: int) -> list[Path]:
    """The files the training environments append to (cut back to a checkpoint on resume)."""
    out = []
    for rank in range(n_envs):
        out += [monitor_path(run_dir, rank), trajectory_path(run_dir, rank)]
    return out


def check_run_files(ckpt: Checkpoint, run_dir: Path, n_envs: int) -> None:
    """Refuse a resume whose appended files are shorter than when the checkpoint was written."""
    sizes = ckpt.state["files"]
    for path in run_files(run_dir, n_envs):
        size = sizes.get(path.name, 0)
        have = path.stat().st_size if path.is_file() else 0
        if have < size:
            raise ConfigError(
                f"resume: {path} holds {have} bytes, fewer than the {size} it held at {ckpt.path.name} (changed since)"
            )


def rewind_run_files(ckpt: Checkpoint, run_dir: Path, n_envs: int) -> None:
    """Put the run folder's outputs back as they were at ``ckpt``.

    The appended files are truncated to their sizes then (removed when created after it);
    ``validation.csv`` and ``best_model.zip`` are rewritten from the checkpoint's record (removed when
    it has none). Rows and episodes recorded after the checkpoint are then recorded again, identically.
    """
    sizes = ckpt.state.get("files", {})
    for path in run_files(run_dir, n_envs):
        if path.name not in sizes:  # created after the checkpoint
            path.unlink(missing_ok=True)
        elif path.is_file():
            os.truncate(path, int(sizes[path.name]))
    record = ckpt.state.get("validation") or {"rows": [], "best": None}
    validation, best = run_dir / "validation.csv", run_dir / "best_model.zip"
    if record["rows"]:
        write_validation_csv(run_dir, record["rows"])
    else:
        validation.unlink(missing_ok=True)
    if ckpt.best_model is not None:
        atomic_write_bytes(best, ckpt.best_model)
    else:
        best.unlink(missing_ok=True)


# -- the episode in progress -------------------------------------------------------------------------


class EpisodeLog(gymnasium.Wrapper):
    """The outermost wrapper of a training env: lets a checkpoint restore the episode in progress.

    It remembers the episode's seed cursor (``info["episode_seed"]``) and the actions taken since its
    reset. An episode is a function of its cursor and actions, so a resumed run rebuilds it by
    resetting to the same cursor and replaying the actions through every wrapper (Monitor and the
    trajectory recorder included): the environment, its rewards so far and the recorded path are then
    those of the checkpoint.
    """

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self._cursor: list[int] = []
        self._actions: list[int] = []

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        obs, info = self.env.reset(**kwargs)
        self._cursor = [int(v) for v in info["episode_seed"]]
        self._actions = []
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        self._actions.append(int(action))
        return self.env.step(action)

    def episode_state(self) -> dict[str, Any]:
        """The episode in progress: its stream, index and actions so far (plain JSON)."""
        return {"seed_base": self._cursor[0], "episode": self._cursor[1], "actions": list(self._actions)}

    def restore_episode(self, state: dict[str, Any]) -> Any:
        """Start the episode of ``state`` again and replay its actions; return the last observation.

        Raises:
            WeightsError: the environment did not start that episode, or it ended during the replay.
        """
        base, episode = int(state["seed_base"]), int(state["episode"])
        self.env.unwrapped.seek_episode(base, episode)
        inner = self.env
        while isinstance(inner, gymnasium.Wrapper):
            if isinstance(inner, TrajectoryRecorder):
                inner.seek_episode(episode)  # its index of this env's episodes
            inner = inner.env
        obs, info = self.reset()
        if self._cursor != [base, episode]:
            raise WeightsError(f"resume: the environment started episode {self._cursor}, not {[base, episode]}")
        for action in state["actions"]:
            obs, _, terminated, truncated, _ = self.step(action)
            if terminated or truncated:
                raise WeightsError(f"resume: episode {[base, episode]} ended while its actions were replayed")
        return obs


# -- random generators -------------------------------------------------------------------------------


def _encode_bytes(raw: bytes) -> str:
    return base64.b64encode(raw).decode("ascii")


def _decode_bytes(text: str) -> bytes:
    return base64.b64decode(text.encode("ascii"), validate=True)


def _rng_state(model: Any) -> dict[str, Any]:
    """Every generator the training loop draws from: python, numpy (replay sampling, exploration),
    torch (CPU and CUDA) and the action space's (random actions)."""
    import torch

    version, internal, gauss = random.getstate()
    _, keys, pos, has_gauss, cached = np.random.get_state()
    cuda = []
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        cuda = [_encode_bytes(s.numpy().tobytes()) for s in torch.cuda.get_rng_state_all()]
    return {
        "python": [version, list(internal), gauss],
        "numpy": {"keys": keys.tolist(), "pos": int(pos), "has_gauss": int(has_gauss), "gauss": float(cached)},
        "torch": _encode_bytes(torch.get_rng_state().numpy().tobytes()),
        "cuda": cuda,
        "action_space": model.action_space.np_random.bit_generator.state,
    }


def _rng_state_loads(state: dict[str, Any]) -> bool:
    """True when :func:`set_rng_state` accepts ``state`` (tried, then the generators are put back)."""
    import torch

    saved = random.getstate(), np.random.get_state(), torch.get_rng_state()
    try:
        set_rng_state(state, np.random.Generator(np.random.PCG64()), cuda=False)
    except (KeyError, TypeError, ValueError, RuntimeError, OverflowError):
        return False
    finally:
        random.setstate(saved[0])
        np.random.set_state(saved[1])
        torch.set_rng_state(saved[2])
    return True


def set_rng_state(state: dict[str, Any], action_rng: np.random.Generator, cuda: bool = True) -> None:
    """Set the generators of :func:`_rng_state` (``action_rng``: the action space's) back to ``state``."""
    import torch

    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
    n = state["numpy"]
    np.random.set_state(("MT19937", np.asarray(n["keys"], dtype=np.uint32), n["pos"], n["has_gauss"], n["gauss"]))
    torch.set_rng_state(torch.frombuffer(bytearray(_decode_bytes(state["torch"])), dtype=torch.uint8))
    devices = [torch.frombuffer(bytearray(_decode_bytes(s)), dtype=torch.uint8) for s in state["cuda"]]
    if cuda and devices and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(devices)
    action_rng.bit_generator.state = state["action_space"]


# -- the training state ------------------------------------------------------------------------------


def _state_is_well_formed(st: dict[str, Any], n_envs: int, obs_shape: tuple[int, ...]) -> bool:
    """True when every field of a checkpoint's training state has the type and size it must have."""
    import torch

    try:
        n = len(st["envs"])
        last_obs = np.asarray(st["last_obs"], dtype=np.float32)
        ok = n == n_envs and last_obs.shape == (n, *obs_shape)
        ok = ok and len(st["last_episode_starts"]) == n
        ok = ok and all(isinstance(a, int) for e in st["envs"] for a in e["actions"])
        ok = ok and all(isinstance(e["seed_base"], int) and isinstance(e["episode"], int) for e in st["envs"])
        ok = ok and all(isinstance(st[k], float) for k in ("exploration_rate", "progress_remaining"))
        ok = ok and all({"r", "l", "t"} <= set(e) for e in st["ep_info_buffer"])
        ok = ok and isinstance(st["ep_success_buffer"], list)
        for key in ("num_timesteps", "n_calls", "n_updates", "episode_num"):
            ok = ok and isinstance(st[key], int) and st[key] >= 0
        ok = ok and len(_decode_bytes(st["rng"]["torch"])) == torch.get_rng_state().numel()
        ok = ok and len(st["rng"]["numpy"]["keys"]) == 624
        ok = ok and isinstance(st["files"], dict) and all(isinstance(v, int) for v in st["files"].values())
        val = st["validation"]
        ok = ok and (val is None or all(isinstance(r, str) for r in val["rows"]))
        ok = ok and (val is None or val["best"] is None or [float(v) for v in val["best"]] == val["best"])
        return ok and _rng_state_loads(st["rng"])
    except (KeyError, TypeError, ValueError, AttributeError, IndexError):
        return False


def check_training_state(ckpt: Checkpoint, cfg: TrainConfig) -> None:
    """Refuse a checkpoint whose training state does not fit the run (before anything is written).

    Raises:
        WeightsError: a malformed training state, one written for another number of environments,
            an optimizer state that does not fit the network, or a replay buffer that does not fit.
    """
    from stable_baselines3.dqn.policies import DQNPolicy

    name = ckpt.path
    if not _state_is_well_formed(ckpt.state, cfg.n_envs, ckpt.policy.obs_shape):
        raise WeightsError(f"{name}: its training state is malformed or written for another number of environments")
    obs_space, act_space = env_spaces()
    policy = DQNPolicy(obs_space, act_space, lambda _: cfg.learning_rate, net_arch=list(cfg.net_arch))
    try:
        policy.load_state_dict(ckpt.policy.policy)
        policy.optimizer.load_state_dict(ckpt.policy.optimizer)
    except (RuntimeError, ValueError, KeyError, TypeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise WeightsError(f"{name}: its optimizer state does not fit the network ({first})") from None
    size = max(cfg.buffer_size // cfg.n_envs, 1)
    own = {
        "observations": np.zeros((1, cfg.n_envs, *obs_space.shape), obs_space.dtype),
        "next_observations": np.zeros((1, cfg.n_envs, *obs_space.shape), obs_space.dtype),
        "actions": np.zeros((1, cfg.n_envs, 1), np.int64),
        "rewards": np.zeros((1, cfg.n_envs), np.float32),
        "dones": np.zeros((1, cfg.n_envs), np.float32),
        "timeouts": np.zeros((1, cfg.n_envs), np.float32),
    }
    check_replay_fits(size, cfg.n_envs, own, ckpt.replay, str(ckpt.path))


def training_state(model: Any, venv: Any, validation: Any, run_dir: Path, n_envs: int) -> dict[str, Any]:
    """What continues the run exactly from here (taken between two rollouts, after the last update).

    Args:
        model: the DQN.
        venv: its vectorised environments (each wrapped by :class:`EpisodeLog`).
        validation: the validation callback (None without validation).
        run_dir: the run folder.
        n_envs: the number of environments.
    """
    return {
        "num_timesteps": int(model.num_timesteps),
        "n_calls": int(model._n_calls),
        "n_updates": int(model._n_updates),
        "episode_num": int(model._episode_num),
        "exploration_rate": float(model.exploration_rate),
        "progress_remaining": float(model._current_progress_remaining),
        "last_obs": np.asarray(model._last_obs, dtype=np.float32).tolist(),
        "last_episode_starts": [bool(v) for v in model._last_episode_starts],
        "ep_info_buffer": [{k: float(v) for k, v in e.items()} for e in model.ep_info_buffer],
        "ep_success_buffer": [bool(v) for v in model.ep_success_buffer],
        "rng": _rng_state(model),
        "envs": venv.env_method("episode_state"),
        "files": {p.name: p.stat().st_size for p in run_files(run_dir, n_envs) if p.is_file()},
        "validation": validation.state() if validation is not None else None,
    }


def restore_training_state(model: Any, venv: Any, ckpt: Checkpoint) -> None:
    """Put a freshly built model and its environments back where the checkpoint was taken.

    The random generators apart: :class:`~wtkit.rl.callbacks.CheckpointCallback` sets them when
    training starts, after everything that is built has drawn from them.
    """
    from collections import deque

    st = ckpt.state
    load_policy_state(model, ckpt.policy.policy, str(ckpt.path))
    model.policy.optimizer.load_state_dict(ckpt.policy.optimizer)
    fill_replay_buffer(model.replay_buffer, ckpt.replay, str(replay_buffer_path(ckpt.path)))
    model.num_timesteps = st["num_timesteps"]
    model._n_calls, model._n_updates, model._episode_num = st["n_calls"], st["n_updates"], st["episode_num"]
    model.exploration_rate = st["exploration_rate"]
    model._current_progress_remaining = st["progress_remaining"]
    model.ep_info_buffer = deque(({**e, "l": int(e["l"])} for e in st["ep_info_buffer"]),
                                 maxlen=model._stats_window_size)
    model.ep_success_buffer = deque(st["ep_success_buffer"], maxlen=model._stats_window_size)
    last_obs = np.asarray(st["last_obs"], dtype=np.float32)
    for rank, env_state in enumerate(st["envs"]):
        obs = venv.env_method("restore_episode", env_state, indices=[rank])[0]
        if not np.array_equal(np.asarray(obs, dtype=np.float32), last_obs[rank]):
            log.warning("resume: environment %d replayed its episode to another observation than the checkpoint's "
                        "(the resumed run will not be bit-identical to an uninterrupted one)", rank)
    model._last_obs = last_obs
    model._last_episode_starts = np.asarray(st["last_episode_starts"], dtype=bool)
