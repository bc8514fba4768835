"""Policy files read without running code: DQN ``.zip`` files (checkpoints: :mod:`wtkit.rl.checkpoint_io`).

A stable-baselines3 zip holds ``policy.pth`` and ``policy.optimizer.pth`` (torch state dicts), ``data``
(JSON; every field that is not plain JSON is a cloudpickle string under ``":serialized:"``, beside
readable copies of some of its attributes) and two version files. stable-baselines3's own ``load``
unpickles those strings, so a crafted file runs whatever it carries. Here:

- tensors are read with ``torch.load(weights_only=True)`` (plain tensors and containers only);
- ``data`` is parsed as JSON and its ``":serialized:"`` strings are dropped unread; only readable
  values are used (observation shape, number of actions, ``net_arch``);
- the network is built by wtkit (an ``MlpPolicy`` DQN with the file's ``net_arch``) for the
  environment's observation and action spaces, which the file must match;
- files written by wtkit carry a ``wtkit.json`` member (the run's settings, and in a checkpoint the
  training state, read by :mod:`wtkit.rl.checkpoint_io` with the ``.npz`` replay buffer beside it).

The zips wtkit writes stay stable-baselines3 zips (``DQN.load`` reads them where the file is trusted).
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import gymnasium
import numpy as np

from wtkit.errors import WeightsError

WTKIT_MEMBER = "wtkit.json"
"""wtkit's own metadata inside a policy zip (plain JSON)."""
POLICY_FORMAT = "wtkit-dqn"
FORMAT_VERSION = 1
N_ACTIONS = 7
"""``Discrete(7)``: the action space of ``wtkit/TurbineInspection-v0``."""
MAX_JSON_BYTES = 16 << 20
"""Largest ``data`` / ``wtkit.json`` member read (ours are a few kB)."""
MAX_TENSOR_BYTES = 1 << 30
"""Largest ``.pth`` member read (a 2 x 128 MLP with its optimizer state is under 1 MB)."""
_GLOBAL_IN_MESSAGE = re.compile(r"GLOBAL ([\w.]+)")
_LAYER_KEY = re.compile(r"(q_net|q_net_target)\.q_net\.(\d+)\.(weight|bias)")


@dataclass(frozen=True)
class PolicyFile:
    """What a policy zip holds, read without unpickling anything."""

    name: str
    """The file (or ``file:member``) named in errors."""
    policy: dict[str, Any]
    """``policy.pth``: the DQN policy's state dict (``q_net.*`` and ``q_net_target.*`` tensors)."""
    optimizer: dict[str, Any] | None
    """``policy.optimizer.pth`` (Adam state) when asked for."""
    data: dict[str, Any]
    """The readable fields of ``data`` (``":serialized:"`` strings removed)."""
    wtkit: dict[str, Any]
    """The ``wtkit.json`` member; empty for zips written by stable-baselines3 alone."""
    obs_shape: tuple[int, ...]
    n_actions: int
    net_arch: tuple[int, ...]
    members: dict[str, bytes] = field(default_factory=dict)
    """Raw bytes of the other members asked for (e.g. a checkpoint's ``best_model.zip``)."""

    @property
    def run_meta(self) -> dict[str, Any]:
        """The run's ``env_config.json`` content as stored in the zip (empty when absent)."""
        run = self.wtkit.get("run")
        return dict(run) if isinstance(run, Mapping) else {}


def env_spaces() -> tuple[Any, Any]:
    """The observation and action spaces of ``wtkit/TurbineInspection-v0`` (without building it)."""
    from wtkit.rl.observation import OBS_DIM

    return gymnasium.spaces.Box(-1.0, 1.0, (OBS_DIM,), dtype=np.float32), gymnasium.spaces.Discrete(N_ACTIONS)


# -- reading ------------------------------------------------------------------------------------


def _strip_serialized(value: Any) -> Any:
    """JSON with every ``":serialized:"`` string removed (never decoded)."""
    if isinstance(value, dict):
        return {k: _strip_serialized(v) for k, v in value.items() if k != ":serialized:"}
    if isinstance(value, list):
        return [_strip_serialized(v) for v in value]
    return value


def _member(zf: zipfile.ZipFile, member: str, name: str, limit: int) -> bytes:
    try:
        info = zf.getinfo(member)
    except KeyError:
        raise WeightsError(f"{name}: no {member} in the zip (not a stable-baselines3 DQN policy file)") from None
    if info.file_size > limit:
        raise WeightsError(f"{name}: {member} is {info.file_size} bytes, more than the {limit} read for it")
    try:
        return zf.read(member)
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, RuntimeError, NotImplementedError) as exc:
        raise WeightsError(f"{name}: cannot read {member} ({exc})") from None


def _json_member(zf: zipfile.ZipFile, member: str, name: str) -> dict[str, Any]:
    raw = _member(zf, member, name, MAX_JSON_BYTES)
    try:
        obj = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise WeightsError(f"{name}: {member} is not JSON ({str(exc).splitlines()[0]})") from None
    if not isinstance(obj, dict):
        raise WeightsError(f"{name}: {member} holds a JSON {type(obj).__name__}, expected an object")
    return _strip_serialized(obj)


def load_tensors(raw: bytes | IO[bytes], name: str) -> Any:
    """``torch.load(weights_only=True)`` on CPU; a refused pickle is a one-line :class:`WeightsError`."""
    import torch

    try:
        return torch.load(io.BytesIO(raw) if isinstance(raw, bytes) else raw, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - UnpicklingError, RuntimeError (bad archive), EOFError, ...
        text = str(exc)
        found = _GLOBAL_IN_MESSAGE.search(text)
        if found:
            raise WeightsError(
                f"{name}: refusing to load, it asks to unpickle {found.group(1)} (only plain tensors are read)"
            ) from None
        first = text.split("WeightsUnpickler error:", 1)[-1].strip().splitlines()
        raise WeightsError(f"{name}: not a plain tensor file ({first[0] if first else type(exc).__name__})") from None


def _mlp_layout(state: Mapping[str, Any], name: str) -> tuple[int, tuple[int, ...], int]:
    """(observation size, hidden sizes, actions) of a DQN MlpPolicy state dict, checked for consistency."""
    import torch

    layers: dict[str, dict[int, dict[str, tuple[int, ...]]]] = {"q_net": {}, "q_net_target": {}}
    for key, value in state.items():
        m = _LAYER_KEY.fullmatch(str(key))
        if m is None or not isinstance(value, torch.Tensor):
            what = type(value).__name__ if m is not None else repr(key)
            raise WeightsError(f"{name}: policy.pth holds {what}, not the tensors of a DQN MlpPolicy")
        layers[m.group(1)].setdefault(int(m.group(2)), {})[m.group(3)] = tuple(value.shape)
    nets = []
    for net, by_index in layers.items():
        if sorted(by_index) != list(range(0, 2 * len(by_index), 2)):  # Linear layers at 0, 2, ... (ReLU between)
            raise WeightsError(f"{name}: policy.pth layers {net}.q_net.{sorted(by_index)} are not a DQN MlpPolicy's")
        dims = []
        for i in sorted(by_index):
            w, b = by_index[i].get("weight"), by_index[i].get("bias")
            if w is None or b is None or len(w) != 2 or b != (w[0],) or (dims and dims[-1][0] != w[1]):
                raise WeightsError(f"{name}: policy.pth layer {net}.q_net.{i} has shapes {by_index[i]}, not an MLP")
            dims.append(w)
        if not dims:
            raise WeightsError(f"{name}: policy.pth holds no {net} (not a DQN policy)")
        nets.append(dims)
    if nets[0] != nets[1]:
        raise WeightsError(f"{name}: policy.pth: the target network's shapes differ from the Q-network's")
    dims = nets[0]
    return dims[0][1], tuple(d[0] for d in dims[:-1]), dims[-1][0]


def _int_field(value: Any) -> int | None:
    try:
        return int(value)
    except (TypeError, ValueError):
        return None


def _read_zip(zf: zipfile.ZipFile, name: str, optimizer: bool, members: tuple[str, ...]) -> PolicyFile:
    names = set(zf.namelist())
    data = _json_member(zf, "data", name) if "data" in names else {}
    meta = _json_member(zf, WTKIT_MEMBER, name) if WTKIT_MEMBER in names else {}
    state = load_tensors(_member(zf, "policy.pth", name, MAX_TENSOR_BYTES), f"{name}: policy.pth")
    if not isinstance(state, Mapping):
        raise WeightsError(f"{name}: policy.pth holds {type(state).__name__!r}, expected a state dict of tensors")
    obs_dim, net_arch, n_actions = _mlp_layout(state, name)
    kwargs = data.get("policy_kwargs", {})
    if not isinstance(kwargs, dict) or ":type:" in kwargs or set(kwargs) - {"net_arch"}:
        keys = sorted(k for k in kwargs if not k.startswith(":")) if isinstance(kwargs, dict) else kwargs
        raise WeightsError(f"{name}: policy_kwargs {keys} are not read by wtkit (it builds MlpPolicy from net_arch)")
    if "net_arch" in kwargs and kwargs["net_arch"] != list(net_arch):
        raise WeightsError(
            f"{name}: policy_kwargs net_arch {kwargs['net_arch']} differs from policy.pth's {list(net_arch)}"
        )
    # the spaces the file declares (readable fields of data; wtkit.json for our files) must match its tensors
    space = data.get("observation_space")
    declared = meta.get("observation_shape", space.get("_shape") if isinstance(space, dict) else None)
    if declared is not None and list(declared) != [obs_dim]:
        raise WeightsError(
            f"{name}: declares observation shape {tuple(declared)} but its network takes {obs_dim} inputs"
        )
    act = data.get("action_space")
    n_declared = _int_field(meta.get("n_actions", act.get("n") if isinstance(act, dict) else None))
    if n_declared is not None and n_declared != n_actions:
        raise WeightsError(f"{name}: declares {n_declared} actions but its network has {n_actions} outputs")
    opt = None
    if optimizer:
        opt = load_tensors(_member(zf, "policy.optimizer.pth", name, MAX_TENSOR_BYTES), f"{name}: policy.optimizer.pth")
        if not isinstance(opt, Mapping) or not {"state", "param_groups"} <= set(opt):
            raise WeightsError(f"{name}: policy.optimizer.pth is not an optimizer state dict")
        opt = dict(opt)
    extra = {m: _member(zf, m, name, MAX_TENSOR_BYTES) for m in members if m in names}
    return PolicyFile(
        name=name,
        policy=dict(state),
        optimizer=opt,
        data=data,
        wtkit=meta,
        obs_shape=(obs_dim,),
        n_actions=n_actions,
        net_arch=net_arch,
        members=extra,
    )


def read_policy_file(
    source: str | Path | bytes, *, name: str | None = None, optimizer: bool = False, members: tuple[str, ...] = ()
) -> PolicyFile:
    """Read a DQN policy zip (a path or its bytes) without executing anything in it.

    Args:
        source: the zip's path, or its bytes.
        name: how errors name the file (default: the path).
        optimizer: also read ``policy.optimizer.pth``.
        members: further members to return raw (absent ones are left out).

    Raises:
        WeightsError: one line naming the file: missing, not a zip, a member that is not plain
            tensors / JSON, or a network that is not a DQN MlpPolicy.
    """
    label = name or str(source if not isinstance(source, bytes) else "<bytes>")
    if not isinstance(source, bytes):
        path = Path(source)
        if not path.is_file():
            raise WeightsError(f"{path}: policy file not found (expected a train-policy model.zip)")
    try:
        zf = zipfile.ZipFile(io.BytesIO(source) if isinstance(source, bytes) else source)
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        raise WeightsError(f"{label}: not a policy zip ({exc})") from None
    with zf:
        return _read_zip(zf, label, optimizer, members)


def read_policy_state(path: str | Path) -> dict[str, Any]:
    """The ``policy.pth`` state dict of a policy zip (plain tensors; nothing is unpickled)."""
    return read_policy_file(path).policy


def check_spaces(pf: PolicyFile, observation_space: Any, action_space: Any) -> None:
    """Refuse a policy whose observation shape or number of actions differs from the environment's."""
    obs = tuple(observation_space.shape)
    n = _int_field(getattr(action_space, "n", None))
    if pf.obs_shape != obs:
        raise WeightsError(f"{pf.name}: observation shape {pf.obs_shape} does not match the environment's {obs}")
    if pf.n_actions != n:
        raise WeightsError(f"{pf.name}: {pf.n_actions} actions do not match the environment's {n}")


def check_action_set(name: str | Path, run_meta: Mapping[str, Any], actions: str) -> None:
    """Refuse a policy trained with another action set than the environment's ``actions``.

    Both sets are ``Discrete(7)`` (``authors``: forward, backward, yaws, up, down, hover;
    ``translate``: world-frame moves), so the spaces match while every output means another move.
    ``run_meta`` is the policy's run record (``env_config.json``); without an ``env_config`` in it
    the set is unknown and the policy is let through.
    """
    env_cfg = run_meta.get("env_config")
    if not isinstance(env_cfg, Mapping):
        return
    theirs = env_cfg.get("actions", "authors")
    if theirs != actions:
        raise WeightsError(
            f"{name}: trained with the {theirs!r} action set, this environment flies {actions!r} "
            "(the same 7 outputs would mean other moves)"
        )


class _SpacesOnly(gymnasium.Env):
    """Only the spaces of an environment: enough to build a DQN that predicts (it cannot step)."""

    def __init__(self, observation_space: Any, action_space: Any) -> None:
        self.observation_space = observation_space
        self.action_space = action_space

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> Any:
        raise RuntimeError("a policy loaded for prediction has no environment to reset")

    def step(self, action: Any) -> Any:
        raise RuntimeError("a policy loaded for prediction has no environment to step")


def load_policy_state(model: Any, state: Mapping[str, Any], name: str) -> None:
    """Copy a ``policy.pth`` state dict into ``model.policy`` (strict: same keys and shapes)."""
    own = model.policy.state_dict()
    bad = sorted(k for k in own if k not in state or tuple(state[k].shape) != tuple(own[k].shape))
    extra = sorted(k for k in state if k not in own)
    if bad or extra:
        k = (bad or extra)[0]
        found = tuple(state[k].shape) if k in state else "nothing"
        expected = tuple(own[k].shape) if k in own else "nothing"
        raise WeightsError(f"{name}: does not fit this network ({k}: expected {expected}, found {found})")
    model.policy.load_state_dict(dict(state))


def load_dqn(path: str | Path, env: Any = None, device: str = "cpu") -> Any:
    """A stable-baselines3 ``DQN`` (MlpPolicy) with the weights of a policy zip, for prediction.

    Nothing in the file is unpickled (see the module docstring). The observation and action spaces
    are those of ``env`` (a gymnasium env or VecEnv) or, without one, of
    ``wtkit/TurbineInspection-v0``; the file must match them.

    Raises:
        WeightsError: one line naming the file and what is wrong with it.
    """
    return dqn_from_file(read_policy_file(path), env, device)


def dqn_from_file(pf: PolicyFile, env: Any = None, device: str = "cpu") -> Any:
    """:func:`load_dqn` for a file already read. The model's replay buffer holds one transition: it
    predicts, it is not meant to train (:mod:`wtkit.rl.train` builds its own DQN)."""
    from stable_baselines3 import DQN

    obs_space, act_space = (env.observation_space, env.action_space) if env is not None else env_spaces()
    check_spaces(pf, obs_space, act_space)
    model = DQN(
        "MlpPolicy",
        env if env is not None else _SpacesOnly(obs_space, act_space),
        buffer_size=1,
        learning_starts=0,
        policy_kwargs={"net_arch": list(pf.net_arch)},
        device=device,
        verbose=0,
    )
    load_policy_state(model, pf.policy, pf.name)
    model.policy.set_training_mode(False)
    return model


# -- writing ------------------------------------------------------------------------------------


def policy_zip_bytes(model: Any, meta: Mapping[str, Any], members: Mapping[str, bytes] | None = None) -> bytes:
    """stable-baselines3's zip of ``model`` with ``wtkit.json`` (``meta``) and further raw members added."""
    buf = io.BytesIO()
    model.save(buf)
    with zipfile.ZipFile(buf, mode="a", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(WTKIT_MEMBER, json.dumps(dict(meta), indent=1))
        for name, raw in (members or {}).items():
            zf.writestr(name, raw, compress_type=zipfile.ZIP_STORED)
    return buf.getvalue()


def policy_meta(model: Any, run: Mapping[str, Any] | None = None, fmt: str = POLICY_FORMAT) -> dict[str, Any]:
    """The ``wtkit.json`` of a policy zip: format, spaces, network and (optionally) the run's settings."""
    from wtkit import __version__

    net_arch = [int(v) for v in model.policy.net_arch]
    return {
        "format": fmt,
        "format_version": FORMAT_VERSION,
        "wtkit_version": __version__,
        "algorithm": "DQN",
        "policy": "MlpPolicy",
        "observation_shape": [int(v) for v in model.observation_space.shape],
        "n_actions": int(model.action_space.n),
        "net_arch": net_arch,
        "num_timesteps": int(model.num_timesteps),
        "run": dict(run) if run is not None else None,
    }


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file (read in 1 MiB blocks)."""
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


__all__ = [
    "POLICY_FORMAT",
    "WTKIT_MEMBER",
    "check_action_set",
    "check_spaces",
    "dqn_from_file",
    "env_spaces",
    "file_sha256",
    "load_dqn",
    "load_policy_state",
    "load_tensors",
    "policy_meta",
    "policy_zip_bytes",
    "PolicyFile",
    "read_policy_file",
    "read_policy_state",
]
