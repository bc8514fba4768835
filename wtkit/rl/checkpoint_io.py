"""Training checkpoints and replay buffers read without running code (``train-policy --resume``).

A checkpoint ``rl_model_<N>_steps.zip`` is a policy zip (read by
:func:`wtkit.rl.policy_io.read_policy_file`, optimizer state included) whose ``wtkit.json`` has the
format ``wtkit-dqn-checkpoint`` and the training state (plain JSON), and whose ``best_model.zip``
member is the run's best model at that step. Its replay buffer ``rl_model_replay_buffer_<N>_steps.npz``
beside it is written by :func:`save_replay_buffer` and read with ``allow_pickle=False``. What the
training state holds, and how a run is put back to it: :mod:`wtkit.rl.checkpoint`.
"""

from __future__ import annotations

import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from wtkit.errors import WeightsError
from wtkit.rl.policy_io import PolicyFile, file_sha256, read_policy_file

BEST_MEMBER = "best_model.zip"
"""Inside a checkpoint: the run's best_model.zip at that step (restored on resume)."""
CHECKPOINT_FORMAT = "wtkit-dqn-checkpoint"
REPLAY_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


@dataclass(frozen=True)
class Checkpoint:
    """A ``train-policy`` checkpoint, read and checked without unpickling anything."""

    path: Path
    policy: PolicyFile
    """The zip (with its optimizer state and, when the run had one, its best model at that step)."""
    state: dict[str, Any]
    """The ``training`` section of its ``wtkit.json``: counters, RNG states, episodes in progress, ..."""
    run: dict[str, Any]
    """The run's ``env_config.json`` content at that step."""
    replay: dict[str, Any]
    """The replay buffer's arrays (``REPLAY_FIELDS``) and ``pos``, ``full``, ``buffer_size``, ``n_envs``."""
    best_model: bytes | None
    """The run's ``best_model.zip`` at that step (already checked to be a readable policy)."""


def save_replay_buffer(buffer: Any, fh: IO[bytes]) -> None:
    """Write the filled part of a stable-baselines3 ``ReplayBuffer`` as ``.npz`` (no pickled objects)."""
    n = buffer.buffer_size if buffer.full else buffer.pos
    arrays = {k: np.ascontiguousarray(getattr(buffer, k)[:n]) for k in REPLAY_FIELDS}
    np.savez(
        fh,
        pos=np.int64(buffer.pos),
        full=np.bool_(buffer.full),
        buffer_size=np.int64(buffer.buffer_size),
        n_envs=np.int64(buffer.n_envs),
        **arrays,
    )


def replay_buffer_path(checkpoint: Path) -> Path:
    """The ``.npz`` replay buffer beside a ``rl_model_<N>_steps.zip`` checkpoint."""
    return checkpoint.with_name(checkpoint.name.replace("rl_model_", "rl_model_replay_buffer_")).with_suffix(".npz")


def read_replay_buffer(path: str | Path) -> dict[str, Any]:
    """The arrays of a :func:`save_replay_buffer` file, read with ``allow_pickle=False`` and checked for consistency.

    Raises:
        WeightsError: a pickle, not an ``.npz``, missing or inconsistent arrays.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            if not isinstance(npz, np.lib.npyio.NpzFile):
                raise WeightsError(f"{path}: a single array, expected a replay-buffer .npz")
            missing = [k for k in ("pos", "full", "buffer_size", "n_envs", *REPLAY_FIELDS) if k not in npz.files]
            if missing:
                raise WeightsError(f"{path}: no {missing[0]!r} array (not a wtkit replay buffer)")
            out: dict[str, Any] = {k: npz[k] for k in REPLAY_FIELDS}
            out.update(pos=int(npz["pos"]), full=bool(npz["full"]))
            out.update(buffer_size=int(npz["buffer_size"]), n_envs=int(npz["n_envs"]))
    except WeightsError:
        raise
    except FileNotFoundError:
        raise WeightsError(f"{path}: replay buffer not found") from None
    except ValueError as exc:
        if "pickle" in str(exc):
            raise WeightsError(
                f"{path}: holds pickled data, which wtkit does not load (expected .npz arrays)"
            ) from None
        raise WeightsError(f"{path}: not a replay-buffer .npz ({exc})") from None
    except (OSError, EOFError, zipfile.BadZipFile, zlib.error, TypeError) as exc:
        raise WeightsError(f"{path}: cannot read the replay buffer ({exc})") from None
    size, pos, full = out["buffer_size"], out["pos"], out["full"]
    n = size if full else pos
    if not 0 <= pos < size or out["n_envs"] < 1:
        raise WeightsError(f"{path}: position {pos} outside the buffer of {size}")
    lengths = {k: out[k].shape[:2] for k in REPLAY_FIELDS}
    if any(s != (n, out["n_envs"]) for s in lengths.values()):
        raise WeightsError(f"{path}: arrays of {lengths}, expected {n} x {out['n_envs']} transitions each")
    return out


def fill_replay_buffer(buffer: Any, replay: Mapping[str, Any], name: str) -> None:
    """Copy :func:`read_replay_buffer` arrays into a freshly built stable-baselines3 ``ReplayBuffer``."""
    check_replay_fits(buffer.buffer_size, buffer.n_envs, {k: getattr(buffer, k) for k in REPLAY_FIELDS}, replay, name)
    n = replay["buffer_size"] if replay["full"] else replay["pos"]
    for k in REPLAY_FIELDS:
        getattr(buffer, k)[:n] = replay[k]
    buffer.pos, buffer.full = replay["pos"], replay["full"]


def check_replay_fits(size: int, n_envs: int, own: Mapping[str, Any], replay: Mapping[str, Any], name: str) -> None:
    """Refuse replay arrays whose buffer size, environments, dtypes or shapes differ from ``own``'s."""
    if (replay["buffer_size"], replay["n_envs"]) != (size, n_envs):
        raise WeightsError(
            f"{name}: a buffer of {replay['buffer_size']} x {replay['n_envs']} environments, "
            f"this run's holds {size} x {n_envs}"
        )
    for k in REPLAY_FIELDS:
        arr, ref = replay[k], own[k]
        if arr.dtype != ref.dtype or arr.shape[2:] != ref.shape[2:]:
            raise WeightsError(
                f"{name}: {k} is {arr.dtype}{list(arr.shape[2:])}, expected {ref.dtype}{list(ref.shape[2:])}"
            )


def read_checkpoint(path: str | Path) -> Checkpoint:
    """Read a ``train-policy`` checkpoint zip and its replay buffer; nothing in them is unpickled.

    Raises:
        WeightsError: unreadable or crafted files, a checkpoint written by stable-baselines3's own
            ``CheckpointCallback`` (its state is pickled), or a replay buffer that does not belong to it.
    """
    path = Path(path)
    pf = read_policy_file(path, optimizer=True, members=(BEST_MEMBER,))
    meta = pf.wtkit
    if meta.get("format") != CHECKPOINT_FORMAT or not isinstance(meta.get("training"), dict):
        raise WeightsError(
            f"{path}: holds no wtkit training state (a checkpoint of an older wtkit or of stable-baselines3, whose "
            "state is pickled and is not loaded); start a new run, or start one from it with --init-from"
        )
    if not isinstance(meta.get("run"), dict) or not isinstance(meta["run"].get("train"), dict):
        raise WeightsError(f"{path}: wtkit.json has no run settings")
    state = meta["training"]
    buf = replay_buffer_path(path)
    recorded = state.get("replay_buffer", {})
    if not buf.is_file():
        old = buf.with_suffix(".pkl")
        hint = f" ({old.name} is a pickle, which wtkit does not load)" if old.is_file() else ""
        raise WeightsError(f"{path}: its replay buffer {buf.name} is missing{hint}")
    if isinstance(recorded, dict) and recorded.get("sha256") not in (None, file_sha256(buf)):
        raise WeightsError(f"{buf}: does not belong to {path.name} (its SHA-256 differs from the recorded one)")
    replay = read_replay_buffer(buf)
    best = pf.members.get(BEST_MEMBER)
    if best is not None:
        read_policy_file(best, name=f"{path}:{BEST_MEMBER}")
    return Checkpoint(path=path, policy=pf, state=state, run=dict(meta["run"]), replay=replay, best_model=best)


__all__ = [
    "BEST_MEMBER",
    "CHECKPOINT_FORMAT",
    "REPLAY_FIELDS",
    "Checkpoint",
    "check_replay_fits",
    "fill_replay_buffer",
    "read_checkpoint",
    "read_replay_buffer",
    "replay_buffer_path",
    "save_replay_buffer",
]
