"""Export a train-policy DQN's Q-network to ONNX (observation -> Q-values) for the drone.

The graph is the stable-baselines3 ``MlpPolicy`` Q-network of ``model.zip``: input ``obs``
``[B, obs_dim]`` float32 (the environment's observation vector, :mod:`wtkit.rl.observation`),
output ``q_values`` ``[B, n_actions]``; the greedy action is ``argmax(q_values)``. The batch axis is
dynamic. ``metadata_props`` (plain JSON values) describe the observation space (shape, dtype,
bounds, field names) and the action space (``n``, action names), the run's ``constant_obs`` and
perception, and its environment config when ``env_config.json`` lies beside the zip; a policy
trained with ``--constant-obs`` expects zeros in.

The zip is read without executing code, through :func:`wtkit.rl.policy_io.read_policy_file`: the
weights with ``torch.load(weights_only=True)``, the spaces and ``policy_kwargs`` from the plain-JSON
fields of its ``data`` entry (the pickled ``:serialized:`` fields are never read).
"""

from __future__ import annotations

import json
import logging
import os
import re
import time
from pathlib import Path
from typing import Any

from wtkit.detect.export import (
    DEFAULT_OPSET,
    ExportResult,
    check_opset,
    check_out_path,
    import_onnx,
    session_from_bytes,
    trace_to_onnx,
    with_metadata,
)
from wtkit.detect.onnx_backend import POLICY_FORMAT
from wtkit.errors import WeightsError
from wtkit.rl import ENV_ID

log = logging.getLogger(__name__)

_QNET_KEY = re.compile(r"^q_net\.q_net\.(\d+)\.(weight|bias)$")


def _bound(field: Any, fallback: Any) -> float | list[float] | None:
    """A Box bound from gymnasium's JSON text (``low_repr`` or the array's str), a scalar when uniform."""
    for text in (field, fallback):
        if not isinstance(text, str):
            continue
        try:
            values = [float(v) for v in text.replace("[", " ").replace("]", " ").split()]
        except ValueError:
            continue
        if values:
            return values[0] if len(set(values)) == 1 else values
    return None


def q_network(state: dict[str, Any], path: Path) -> Any:
    """``nn.Sequential`` of Linear/ReLU layers holding the ``q_net.q_net.*`` weights of a DQN MlpPolicy."""
    import torch
    from torch import nn

    layers: dict[int, dict[str, Any]] = {}
    for key, value in state.items():
        m = _QNET_KEY.match(key)
        if m:
            layers.setdefault(int(m.group(1)), {})[m.group(2)] = value
    extractor = [k for k in state if k.startswith("q_net.features_extractor.")]
    if not layers or extractor:
        raise WeightsError(f"{path}: not a DQN MlpPolicy Q-network (q_net.q_net.* weights with a flatten "
                           "feature extractor)")
    indices = sorted(layers)
    if indices != list(range(0, 2 * len(indices), 2)):
        raise WeightsError(f"{path}: unexpected Q-network layers {indices} (expected Linear layers 0, 2, 4, ...)")
    modules: list[nn.Module] = []
    prev = None
    for i in indices:
        w, b = layers[i].get("weight"), layers[i].get("bias")
        if w is None or b is None or w.ndim != 2 or b.shape != w.shape[:1] or (prev is not None and w.shape[1] != prev):
            raise WeightsError(f"{path}: Q-network layer {i} has inconsistent shapes")
        if modules:
            modules.append(nn.ReLU())
        linear = nn.Linear(int(w.shape[1]), int(w.shape[0]))
        with torch.no_grad():
            linear.weight.copy_(w.float())
            linear.bias.copy_(b.float())
        modules.append(linear)
        prev = int(w.shape[0])
    return nn.Sequential(*modules).eval()


def _run_meta(path: Path, stored: dict[str, Any]) -> dict[str, Any]:
    """The run's settings: stored in the zip by train-policy, else its ``env_config.json`` beside it."""
    if stored:
        return stored
    meta_path = path.parent / "env_config.json"
    if not meta_path.is_file():
        return {}
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise WeightsError(f"{meta_path}: not readable JSON ({exc})") from None
    return meta if isinstance(meta, dict) else {}


def export_policy_onnx(
    policy: str | os.PathLike,
    out: str | os.PathLike | None = None,
    *,
    opset: int = DEFAULT_OPSET,
) -> ExportResult:
    """Write the Q-network of a train-policy ``model.zip`` as ONNX.

    Args:
        policy: The ``model.zip`` (``best_model.zip``, a checkpoint zip) of a train-policy run.
        out: Output ``.onnx`` file; default: the zip's path with the suffix ``.onnx``.
        opset: ONNX opset.

    Raises:
        ConfigError: onnx/onnxruntime missing, a bad ``opset``/``out``.
        WeightsError: The zip is not a readable DQN MlpPolicy (refused without executing code).
    """
    import numpy as np
    import torch

    from wtkit import __version__
    from wtkit.fsio import atomic_write_bytes

    t0 = time.perf_counter()
    onnx, ort = import_onnx()
    check_opset(opset)
    path = Path(policy)
    out_path = check_out_path(Path(out) if out is not None else path.with_suffix(".onnx"), path)
    from wtkit.rl.policy_io import read_policy_file

    pf = read_policy_file(path)  # refuses pickles, foreign policy_kwargs, spaces that do not fit the tensors
    obs_space, act_space = (pf.data.get(k) for k in ("observation_space", "action_space"))
    obs_space = obs_space if isinstance(obs_space, dict) else {}
    act_space = act_space if isinstance(act_space, dict) else {}
    for space, kind in ((obs_space, "Box"), (act_space, "Discrete")):
        if ":type:" in space and kind not in str(space[":type:"]):
            raise WeightsError(f"{path}: expected a {kind} space, the file declares {space[':type:']}")
    net = q_network(pf.policy, path)
    obs_dim, n_actions = int(net[0].in_features), int(net[-1].out_features)
    run = _run_meta(path, pf.run_meta)
    env_cfg = run.get("env_config") if isinstance(run.get("env_config"), dict) else {}
    from wtkit.rl.observation import OBS_DIM, OBSERVATION_FIELDS

    fields = [name for name, _ in OBSERVATION_FIELDS] if obs_dim == OBS_DIM else None
    action_names = None
    if n_actions == 7:
        from wtkit.rl.env import action_names as _action_names

        action_names = _action_names(str(env_cfg.get("actions", "authors")))
    low = _bound(obs_space.get("low_repr"), obs_space.get("low"))
    high = _bound(obs_space.get("high_repr"), obs_space.get("high"))
    if fields is not None and low is None and high is None:  # the environment's Box(-1, 1)
        low, high = -1.0, 1.0
    observation = {"type": "Box", "shape": [obs_dim], "dtype": str(obs_space.get("dtype", "float32")),
                   "low": low, "high": high, "fields": fields}
    start = str(act_space.get("start", "0"))
    action = {"type": "Discrete", "n": n_actions, "start": int(start) if start.isdigit() else 0,
              "names": action_names}
    metadata = {
        "format": POLICY_FORMAT,
        "format_version": "1",
        "observation_space": json.dumps(observation),
        "action_space": json.dumps(action),
        "net_arch": json.dumps([int(m.out_features) for m in net if isinstance(m, torch.nn.Linear)][:-1]),
        "constant_obs": json.dumps(bool(run.get("constant_obs", False))),
        "perception": json.dumps(run.get("perception")),
        "env_id": json.dumps(run.get("env_id", ENV_ID)),
        "env_config": json.dumps(env_cfg or None),
        "input": "obs [B, obs_dim] float32 observation vector",
        "output": "q_values [B, n_actions] float32; greedy action = argmax",
        "wtkit_version": __version__,
    }
    example = torch.zeros(1, obs_dim)
    raw = trace_to_onnx(net, example, opset=opset, input_names=["obs"], output_names=["q_values"],
                        dynamic_axes={"obs": {0: "batch"}, "q_values": {0: "batch"}})
    raw = with_metadata(onnx, raw, metadata)
    session = session_from_bytes(ort, raw, torch.get_num_threads())
    obs = np.random.default_rng(0).uniform(-1.0, 1.0, (16, obs_dim)).astype(np.float32)
    with torch.inference_mode():
        ref = net(torch.from_numpy(obs)).numpy()
    got = session.run(None, {"obs": obs})[0]
    max_diff = float(np.abs(got - ref).max())
    atomic_write_bytes(out_path, raw)
    log.info("exported the Q-network of %s to %s (max |diff| %.3g)", path, out_path, max_diff)
    return ExportResult(
        path=out_path,
        input_shape=tuple(d if isinstance(d, int) else str(d) for d in session.get_inputs()[0].shape),
        output_shape=tuple(d if isinstance(d, int) else str(d) for d in session.get_outputs()[0].shape),
        metadata=metadata,
        max_abs_diff=max_diff,
        diffs={"q_values": max_diff},
        seconds=time.perf_counter() - t0,
        bytes=len(raw),
    )


__all__ = ["export_policy_onnx", "q_network"]
