"""Policy files are read without running code: crafted zips, checkpoints and replay buffers.

Each crafted file carries a pickle that, when unpickled, creates a marker file (``open(marker, "w")``);
the tests check that stable-baselines3's own loader runs it (the file is live) and that wtkit never does.
"""

from __future__ import annotations

import base64
import contextlib
import hashlib
import io
import json
import pickle
import shutil
import zipfile

import numpy as np
import pytest
import torch
import yaml
from policy_zips import SMALL, run_folder, sb3_zip
from typer.testing import CliRunner

from wtkit.cli import app
from wtkit.errors import WeightsError
from wtkit.rl.observation import OBS_DIM


class _Payload:
    """Unpickles as ``open(marker, "w")``: the file appears when (and only when) the pickle is loaded."""

    def __init__(self, marker) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _replace_member(path, member, raw: bytes) -> None:
    with zipfile.ZipFile(path) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    members[member] = raw
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)


def _with_evil_data(path, marker) -> None:
    """Put the payload in the zip's ``data``, where stable-baselines3 keeps its cloudpickled fields."""
    with zipfile.ZipFile(path) as zf:
        data = json.loads(zf.read("data"))
    payload = base64.b64encode(pickle.dumps(_Payload(marker))).decode()
    for key in ("policy_class", "observation_space", "ep_info_buffer"):
        if isinstance(data.get(key), dict):
            data[key][":serialized:"] = payload
    _replace_member(path, "data", json.dumps(data).encode())


def _with_evil_policy(path, marker) -> None:
    """Make ``policy.pth`` a pickle of an object (not plain tensors)."""
    buf = io.BytesIO()
    torch.save({"q_net.q_net.0.weight": _Payload(marker)}, buf)
    _replace_member(path, "policy.pth", buf.getvalue())


def test_zips_written_by_stable_baselines3_load_with_the_same_q_values(tmp_path):
    from stable_baselines3 import DQN

    from wtkit.rl.policy_io import load_dqn, read_policy_file

    path = sb3_zip(tmp_path / "old" / "model.zip")
    pf = read_policy_file(path)
    assert (pf.obs_shape, pf.n_actions, pf.net_arch, pf.wtkit) == ((OBS_DIM,), 7, (128, 128), {})
    trusted = DQN.load(str(path), device="cpu", custom_objects={"replay_buffer_class": None})
    safe = load_dqn(path)
    obs = np.random.default_rng(0).uniform(-1, 1, (500, OBS_DIM)).astype(np.float32)
    with torch.no_grad():
        assert torch.equal(trusted.q_net(torch.as_tensor(obs)), safe.q_net(torch.as_tensor(obs)))
    assert (trusted.predict(obs, deterministic=True)[0] == safe.predict(obs, deterministic=True)[0]).all()


def test_env_spaces_are_the_environments():
    from wtkit.rl.env import TurbineInspectionEnv
    from wtkit.rl.policy_io import env_spaces

    env = TurbineInspectionEnv(perception="oracle", config=SMALL)
    try:
        assert env_spaces() == (env.observation_space, env.action_space)
    finally:
        env.close()


def test_a_payload_in_data_never_runs(tmp_path):
    from stable_baselines3 import DQN

    from wtkit.rl.policy_io import load_dqn

    marker = tmp_path / "ran"
    path = run_folder(tmp_path)
    clean = load_dqn(path)
    _with_evil_data(path, marker)
    with contextlib.suppress(Exception):
        DQN.load(str(path), device="cpu")
    assert marker.exists()  # the crafted file is live: stable-baselines3's own load runs it
    marker.unlink()
    model = load_dqn(path)
    obs = np.random.default_rng(1).uniform(-1, 1, (50, OBS_DIM)).astype(np.float32)
    assert (model.predict(obs, deterministic=True)[0] == clean.predict(obs, deterministic=True)[0]).all()
    r = CliRunner().invoke(app, ["eval", "--policy", str(path), "--compare-policy", str(path), "--episodes", "1"])
    assert r.exit_code == 0, r.output
    assert not marker.exists()


def test_a_pickle_in_policy_pth_is_refused_in_one_line(tmp_path):
    from wtkit.rl.policy_io import load_dqn

    marker = tmp_path / "ran"
    path = run_folder(tmp_path)
    _with_evil_policy(path, marker)
    with pytest.raises(WeightsError, match=r"policy.pth: refusing to load, it asks to unpickle (builtins|io).open"):
        load_dqn(path)
    for args in (["eval", "--policy", str(path), "--episodes", "1"],
                 ["train-policy", "--init-from", str(path), "--project", str(tmp_path / "runs"), "--name", "x"]):
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 2, r.output
        assert len(r.output.strip().splitlines()) == 1 and str(path) in r.output and "Traceback" not in r.output
    assert not marker.exists()
    assert not (tmp_path / "runs" / "x").exists()


def test_files_that_do_not_fit_the_environment_are_refused(tmp_path):
    from wtkit.rl.policy_io import load_dqn, read_policy_file

    with pytest.raises(WeightsError, match=r"observation shape \(31,\) does not match the environment's \(32,\)"):
        load_dqn(sb3_zip(tmp_path / "obs.zip", obs_dim=31))
    with pytest.raises(WeightsError, match="6 actions do not match the environment's 7"):
        load_dqn(sb3_zip(tmp_path / "act.zip", n=6))
    with pytest.raises(WeightsError, match=r"policy_kwargs \['activation_fn', 'net_arch'\] are not read"):
        read_policy_file(sb3_zip(tmp_path / "tanh.zip", activation_fn=torch.nn.Tanh))
    # declared spaces that contradict the tensors
    path = sb3_zip(tmp_path / "lie.zip")
    with zipfile.ZipFile(path) as zf:
        data = json.loads(zf.read("data"))
    data["action_space"]["n"] = "9"
    _replace_member(path, "data", json.dumps(data).encode())
    with pytest.raises(WeightsError, match="declares 9 actions but its network has 7 outputs"):
        read_policy_file(path)
    buf = io.BytesIO()
    torch.save(5, buf)
    _replace_member(path, "policy.pth", buf.getvalue())
    with pytest.raises(WeightsError, match="policy.pth holds 'int', expected a state dict"):
        read_policy_file(path)
    r = CliRunner().invoke(app, ["eval", "--policy", str(tmp_path / "obs.zip"), "--episodes", "1"])
    assert r.exit_code == 2 and "observation shape" in r.output and len(r.output.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def checkpointed(tmp_path_factory):
    """An 8-step train-policy run: one checkpoint (at the end) with its replay buffer."""
    root = tmp_path_factory.mktemp("ckpt")
    (root / "env.yaml").write_text(yaml.safe_dump(SMALL))
    args = ["train-policy", "--steps", "8", "--perception", "oracle", "--config", str(root / "env.yaml"),
            "--project", str(root / "runs"), "--name", "r", "--no-plots"]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    return root / "runs"


def _resume(project, tmp_path, steps="12"):
    here = tmp_path / "runs"
    shutil.copytree(project, here)
    return here, ["train-policy", "--resume", "--name", "r", "--project", str(here), "--steps", steps, "--no-plots"]


def _snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_resume_never_runs_a_payload_in_the_checkpoint_zip(checkpointed, tmp_path):
    marker = tmp_path / "ran"
    here, args = _resume(checkpointed, tmp_path)
    _with_evil_data(here / "r/checkpoints/rl_model_8_steps.zip", marker)
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    assert not marker.exists()
    assert (here / "r/checkpoints/rl_model_12_steps.zip").is_file()


@pytest.mark.parametrize("crafted", ["pickled_buffer", "old_pickle_buffer", "evil_policy"])
def test_resume_refuses_pickles_in_one_line(checkpointed, tmp_path, crafted):
    marker = tmp_path / "ran"
    here, args = _resume(checkpointed, tmp_path)
    ckpt = here / "r/checkpoints"
    if crafted == "pickled_buffer":  # with the checkpoint's record of it changed to match
        raw = pickle.dumps(_Payload(marker))
        (ckpt / "rl_model_replay_buffer_8_steps.npz").write_bytes(raw)
        with zipfile.ZipFile(ckpt / "rl_model_8_steps.zip") as zf:
            meta = json.loads(zf.read("wtkit.json"))
        meta["training"]["replay_buffer"]["sha256"] = hashlib.sha256(raw).hexdigest()
        _replace_member(ckpt / "rl_model_8_steps.zip", "wtkit.json", json.dumps(meta).encode())
        expected = "holds pickled data, which wtkit does not load"
    elif crafted == "old_pickle_buffer":  # the format of stable-baselines3's save_replay_buffer
        (ckpt / "rl_model_replay_buffer_8_steps.npz").rename(ckpt / "rl_model_replay_buffer_8_steps.pkl")
        expected = "rl_model_replay_buffer_8_steps.pkl is a pickle, which wtkit does not load"
    else:
        _with_evil_policy(ckpt / "rl_model_8_steps.zip", marker)
        expected = "policy.pth: refusing to load, it asks to unpickle"
    before = _snapshot(here)
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 2, r.output
    assert expected in r.output and len(r.output.strip().splitlines()) == 1, r.output
    assert not marker.exists()
    assert _snapshot(here) == before


def test_a_replay_buffer_of_object_arrays_is_refused(tmp_path):
    from wtkit.rl.checkpoint_io import read_replay_buffer

    path = tmp_path / "buf.npz"
    arrays = {k: np.zeros((1, 1), np.float32) for k in ("next_observations", "actions", "rewards", "dones", "timeouts")}
    arrays["observations"] = np.array([[_Payload(tmp_path / "ran")]], dtype=object)
    np.savez(path, pos=np.int64(1), full=np.bool_(False), buffer_size=np.int64(4), n_envs=np.int64(1), **arrays)
    with pytest.raises(WeightsError, match="holds pickled data"):
        read_replay_buffer(path)
    assert not (tmp_path / "ran").exists()
