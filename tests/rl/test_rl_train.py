"""DQN training: a 500-step oracle run saves, reloads and resumes; evaluation and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from wtkit.cli import app
from wtkit.rl.observation import OBS_DIM

SMALL = {"width": 160, "height": 120, "depth_width": 80, "depth_height": 60}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from wtkit.rl.train import TrainConfig, train_policy

    root = tmp_path_factory.mktemp("policy")
    cfg_path = root / "env.yaml"
    cfg_path.write_text(yaml.safe_dump(SMALL))
    cfg = TrainConfig(
        steps=500,
        perception="oracle",
        env_config=str(cfg_path),
        project=str(root / "runs"),
        name="t",
        checkpoint_every=200,
        eval_every=100,
        eval_episodes=1,
        trajectory_every=3,
    )
    calls = []
    result = train_policy(cfg, progress=lambda done, total, fps: calls.append((done, total)))
    return cfg, result, calls


def test_training_writes_a_loadable_run(run):
    from stable_baselines3 import DQN

    from wtkit.rl.policy_io import load_dqn, read_policy_file

    cfg, result, calls = run
    d = result.run_dir
    assert result.timesteps == 500 and result.model_path == d / "model.zip"
    assert calls[-1] == (500, 500)
    model = load_dqn(result.model_path)
    assert model.observation_space.shape == (OBS_DIM,)
    action, _ = model.predict(np.zeros(OBS_DIM, np.float32), deterministic=True)
    assert 0 <= int(action) < 7
    # still a stable-baselines3 zip (for tools that trust it), with the run's settings inside
    sb3 = DQN.load(str(result.model_path), device="cpu", custom_objects={"replay_buffer_class": None})
    assert sb3.exploration_final_eps == pytest.approx(0.01)
    inside = read_policy_file(result.model_path).wtkit
    assert inside["format"] == "wtkit-dqn" and inside["net_arch"] == [128, 128] and inside["n_actions"] == 7
    meta = json.loads((d / "env_config.json").read_text())
    assert meta["perception"] == "oracle" and meta["env_config"]["width"] == 160
    assert inside["run"] == meta
    lines = (d / "monitor.csv").read_text().splitlines()
    assert len(lines) > 2 and sum(int(ln.split(",")[1]) for ln in lines[2:]) <= 500
    assert (d / "trajectories.jsonl").is_file()
    # model.zip is the best validated policy; the last one is kept beside it
    assert (d / "best_model.zip").read_bytes() == result.model_path.read_bytes()
    assert (d / "last_model.zip").is_file()
    rows = (d / "validation.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,success_rate")
    assert [r.split(",")[0] for r in rows[1:]] == ["100", "200", "300", "400", "500"]
    # every checkpoint_every steps and at the end, each with its replay buffer (no pickle)
    assert sorted(p.name for p in (d / "checkpoints").iterdir()) == [
        "rl_model_200_steps.zip",
        "rl_model_400_steps.zip",
        "rl_model_500_steps.zip",
        "rl_model_replay_buffer_200_steps.npz",
        "rl_model_replay_buffer_400_steps.npz",
        "rl_model_replay_buffer_500_steps.npz",
    ]
    assert list((d / "tb").iterdir())
    for name in ("fig4_center_reward", "fig5_episode_length", "fig6_episode_reward", "fig7_trajectories"):
        assert (d / "plots" / f"{name}.png").stat().st_size > 1000


def _monitor_rows(path):
    """monitor.csv without its header and wall-clock column: (return, length, is_success) per episode."""
    rows = [ln.split(",") for ln in path.read_text().splitlines()[2:]]
    return [(r[0], r[1], r[3]) for r in rows]


def _same_policy(a, b):
    import torch

    from wtkit.rl.policy_io import read_policy_file

    fa, fb = read_policy_file(a, optimizer=True), read_policy_file(b, optimizer=True)
    assert fa.policy.keys() == fb.policy.keys()
    same = all(torch.equal(fa.policy[k], fb.policy[k]) for k in fa.policy)
    sa, sb = fa.optimizer["state"], fb.optimizer["state"]
    same = same and sa.keys() == sb.keys()
    return same and all(torch.equal(sa[i][k], sb[i][k]) for i in sa for k in ("exp_avg", "exp_avg_sq"))


def test_killed_run_resumes_exactly(run, tmp_path):
    """A run killed after a checkpoint and resumed writes what the uninterrupted run wrote."""
    from wtkit.config import replace
    from wtkit.rl.policy_io import read_policy_file
    from wtkit.rl.train import train_policy

    cfg, result, _ = run
    ref = result.run_dir
    again = replace(cfg, project=str(tmp_path), plots=False)

    class Killed(Exception):
        pass

    def kill(done, total, fps):
        if done == 330:  # after the 200-step checkpoint and the 300-step validation
            raise Killed

    with pytest.raises(Killed):
        train_policy(again, progress=kill)
    d = tmp_path / "t"
    assert latest_names(d) == ["rl_model_200_steps.zip"]
    assert [r.split(",")[0] for r in (d / "validation.csv").read_text().splitlines()[1:]] == ["100", "200", "300"]
    at_checkpoint = read_policy_file(d / "checkpoints/rl_model_200_steps.zip").wtkit["training"]["files"]
    for name in ("monitor.csv", "trajectories.jsonl"):  # episodes finished after the checkpoint
        assert (d / name).stat().st_size > at_checkpoint[name], name
    out = train_policy(replace(again, resume=True))
    assert out.timesteps == 500
    for name in ("validation.csv", "trajectories.jsonl"):
        assert (d / name).read_bytes() == (ref / name).read_bytes(), name
    assert _monitor_rows(d / "monitor.csv") == _monitor_rows(ref / "monitor.csv")
    for name in ("model.zip", "best_model.zip", "last_model.zip", "checkpoints/rl_model_500_steps.zip"):
        assert _same_policy(d / name, ref / name), name
    for step in (400, 500):
        buf = f"checkpoints/rl_model_replay_buffer_{step}_steps.npz"
        assert (d / buf).read_bytes() == (ref / buf).read_bytes(), buf
        mine = read_policy_file(d / f"checkpoints/rl_model_{step}_steps.zip").wtkit["training"]
        theirs = read_policy_file(ref / f"checkpoints/rl_model_{step}_steps.zip").wtkit["training"]
        clock = ("ep_info_buffer", "files")  # wall-clock times (monitor.csv's t column)
        assert {k: v for k, v in mine.items() if k not in clock} == {k: v for k, v in theirs.items() if k not in clock}
    meta, ref_meta = json.loads((d / "env_config.json").read_text()), json.loads((ref / "env_config.json").read_text())
    for key in ("project", "plots"):  # the only settings of this run that differ
        meta["train"].pop(key), ref_meta["train"].pop(key)
    assert meta == ref_meta
    assert json.loads((d / "summary.json").read_text())["episodes"] == out.episodes == result.episodes
    # a new total continues from the end
    more = train_policy(replace(again, steps=600, resume=True))
    assert more.timesteps == 600
    assert [r.split(",")[0] for r in (d / "validation.csv").read_text().splitlines()[1:]][-2:] == ["500", "600"]


def latest_names(run_dir):
    return sorted(p.name for p in (run_dir / "checkpoints").glob("rl_model_*_steps.zip"))


def test_resume_keeps_the_run_settings(run, tmp_path):
    import shutil

    from wtkit.config import replace
    from wtkit.errors import ConfigError
    from wtkit.rl.checkpoint import latest_checkpoint, resume_config
    from wtkit.rl.train import train_policy

    cfg, result, _ = run
    d = tmp_path / "t"
    shutil.copytree(result.run_dir, d)
    with pytest.raises(ConfigError, match="seed: 5 differs from the run's 0"):
        train_policy(replace(cfg, project=str(tmp_path), seed=5, resume=True))
    with pytest.raises(ConfigError, match="steps: .* is at 500 steps, beyond --steps 400"):
        train_policy(replace(cfg, project=str(tmp_path), steps=400, resume=True))
    # options left at their defaults take the run's values, steps too
    stored = json.loads((d / "env_config.json").read_text())["train"]
    defaults = replace(cfg, steps=15_000, checkpoint_every=2_500, eval_every=1_000)
    resumed = resume_config(defaults, stored, latest_checkpoint(d))
    assert (resumed.checkpoint_every, resumed.eval_every, resumed.steps) == (200, 100, 500)
    assert resume_config(replace(defaults, steps=900), stored, latest_checkpoint(d)).steps == 900


def test_init_from_copies_the_q_network(run, tmp_path):
    import dataclasses

    import torch

    from wtkit.config import replace
    from wtkit.errors import ConfigError
    from wtkit.rl.policy_io import read_policy_state
    from wtkit.rl.train import train_policy

    cfg, result, _ = run
    trained = result.run_dir / "last_model.zip"  # 250 steps of updates after learning_starts
    # fewer steps than learning_starts: no update, so the new run's network is the copied one
    warm = replace(cfg, steps=40, project=str(tmp_path), name="warm", init_from=str(trained),
                   exploration_initial_eps=0.1, eval_every=0, plots=False)
    out = train_policy(warm)
    src, dst = read_policy_state(trained), read_policy_state(out.model_path)
    assert src.keys() == dst.keys()
    for k in src:
        assert torch.equal(src[k], dst[k]), k
    cold = train_policy(dataclasses.replace(warm, name="cold", init_from=None))
    other = read_policy_state(cold.model_path)
    assert not all(torch.equal(src[k], other[k]) for k in src)
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ConfigError, match="init_from: .*bad.zip: not a policy zip"):
        train_policy(replace(warm, name="bad", init_from=str(bad)))
    assert not (tmp_path / "bad").exists()  # refused before the run folder was made
    with pytest.raises(ConfigError, match="init_from: .*file not found"):
        replace(warm, init_from=str(tmp_path / "missing.zip"))


def test_init_from_validates_the_starting_policy_first(run, tmp_path):
    import dataclasses

    from wtkit.config import replace
    from wtkit.rl.train import train_policy

    cfg, result, _ = run
    warm = replace(cfg, steps=40, project=str(tmp_path), name="warm", init_from=str(result.run_dir / "last_model.zip"),
                   exploration_initial_eps=0.1, eval_every=20, eval_episodes=1, plots=False)
    out = train_policy(warm)
    rows = (out.run_dir / "validation.csv").read_text().splitlines()[1:]
    assert [r.split(",")[0] for r in rows] == ["0", "20", "40"]
    # no update before learning_starts: every check scores the same, the first (step 0) is kept
    assert len({r.split(",", 1)[1] for r in rows}) == 1
    assert (out.run_dir / "best_model.zip").is_file()
    cold = train_policy(dataclasses.replace(warm, name="cold", init_from=None))
    assert [r.split(",")[0] for r in (cold.run_dir / "validation.csv").read_text().splitlines()[1:]] == ["20", "40"]


def test_evaluation_table_same_episodes_for_every_policy(run):
    from wtkit.rl.evaluate import EvalConfig, evaluate_policies

    _, result, _ = run
    out = evaluate_policies(EvalConfig(policy=str(result.model_path), episodes=2)).to_dict()
    names = [s["name"] for s in out["stats"]]
    assert names == ["dqn", "scripted", "random"]
    starts = {n: [ep["trajectory"][0] for ep in out["episodes"][n]] for n in names}
    assert starts["dqn"] == starts["scripted"] == starts["random"]
    for s in out["stats"]:
        assert s["episodes"] == 2 and 0.0 <= s["success_rate"] <= 1.0


def test_baselines_decide_from_the_observation():
    import gymnasium

    from wtkit.rl.baselines import FORWARD, HOVER, UP, YAW_LEFT, YAW_RIGHT, ConstantObservation, ScriptedPolicy
    from wtkit.rl.observation import OBSERVATION_FIELDS

    idx = {n: i for i, (n, _) in enumerate(OBSERVATION_FIELDS)}
    pol = ScriptedPolicy()
    obs = np.zeros(OBS_DIM, np.float32)
    assert pol(obs) == HOVER  # nothing detected
    obs[idx["detected"]] = 1.0
    obs[idx["distance"]] = 100.0 / 200.0
    obs[idx["time"]] = 0.1
    assert pol(obs) == FORWARD  # centred and far
    obs[idx["box_cx"]] = 0.5
    assert pol(obs) == YAW_RIGHT
    obs[idx["box_cx"]] = -0.5
    assert pol(obs) == FORWARD  # never undoes the previous correction at once
    assert pol(obs) == YAW_LEFT
    obs[idx["box_cx"]] = 0.0
    obs[idx["distance"]] = 20.0 / 200.0
    obs[idx["edge_found"]] = 1.0
    obs[idx["edge_my"]] = -0.8  # edge high in the image: climb
    assert pol(obs) == UP
    obs[idx["edge_my"]] = 0.0
    assert pol(obs) == HOVER  # at the stand-off with the edge centred
    env = ConstantObservation(gymnasium.make("CartPole-v1"))
    o, _ = env.reset(seed=0)
    o2, *_ = env.step(0)
    assert not o.any() and not o2.any() and o.shape == (4,)


def test_eval_policy_cli_writes_the_table_json(run, tmp_path):
    _, result, _ = run
    out = tmp_path / "eval.json"
    r = CliRunner().invoke(app, ["eval", "--policy", str(result.model_path), "--episodes", "1", "--json-out", str(out)])
    assert r.exit_code == 0, r.output
    assert "scripted" in r.output and "success" in r.output
    data = json.loads(out.read_text())
    assert [s["name"] for s in data["stats"]] == ["dqn", "scripted", "random"]
    assert data["perception"] == "oracle" and len(data["episodes"]["dqn"]) == 1


def test_eval_compare_policy_flies_the_same_episodes(run, tmp_path):
    _, result, _ = run
    out = tmp_path / "eval.json"
    model = str(result.model_path)
    args = ["eval", "--policy", model, "--compare-policy", model, "--episodes", "2", "--json-out", str(out)]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    data = json.loads(out.read_text())
    run_name = result.model_path.parent.name
    assert [s["name"] for s in data["stats"]] == ["dqn", run_name, "scripted", "random"]
    # the same deterministic model on the same episodes: identical flights
    assert data["episodes"][run_name] == data["episodes"]["dqn"]
    assert run_name in r.output


def test_eval_ensemble_of_one_model_twice_flies_as_the_model(run, tmp_path):
    _, result, _ = run
    out = tmp_path / "eval.json"
    model = str(result.model_path)
    args = ["eval", "--policy", model, "--compare-policy", model, "--ensemble", "--episodes", "2"]
    r = CliRunner().invoke(app, [*args, "--json-out", str(out)])
    assert r.exit_code == 0, r.output
    data = json.loads(out.read_text())
    assert [s["name"] for s in data["stats"]][:3] == ["dqn", result.model_path.parent.name, "ensemble_2"]
    # the mean of two identical Q-functions picks the same greedy actions
    assert data["episodes"]["ensemble_2"] == data["episodes"]["dqn"]
    # without policies to average: a one-line error, exit 2
    r = CliRunner().invoke(app, ["eval", "--policy", model, "--ensemble", "--episodes", "1"])
    assert r.exit_code == 2 and "--compare-policy" in r.output and len(r.output.strip().splitlines()) == 1


def test_ensemble_refuses_a_constant_observation_run(run, tmp_path):
    import shutil

    from wtkit.errors import ConfigError
    from wtkit.rl.evaluate import load_ensemble

    _, result, _ = run
    const = tmp_path / "const"
    const.mkdir()
    shutil.copy(result.model_path, const / "model.zip")
    meta = json.loads((result.run_dir / "env_config.json").read_text())
    (const / "env_config.json").write_text(json.dumps(meta | {"constant_obs": True}))
    with pytest.raises(ConfigError, match="constant-obs"):
        load_ensemble([result.model_path, const / "model.zip"])


def test_cli_errors_are_one_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no shipped detector here
    r = CliRunner().invoke(app, ["train-policy", "--perception", "yolo", "--project", str(tmp_path / "runs")])
    assert r.exit_code == 2
    assert "weights" in r.output and len(r.output.strip().splitlines()) == 1


def _snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def not_a_turbine_detector(tmp_path_factory):
    from wtkit.detect.model import YOLOv5
    from wtkit.detect.weights import save_checkpoint

    path = tmp_path_factory.mktemp("det") / "coco.pt"
    return save_checkpoint(path, YOLOv5("n", nc=2, names=["person", "car"]), names=["person", "car"], imgsz=320)


@pytest.mark.parametrize("resume", [False, True])
def test_refused_options_leave_an_existing_run_untouched(run, tmp_path, resume, not_a_turbine_detector):
    import shutil

    _, result, _ = run
    project = tmp_path / "runs"
    shutil.copytree(result.run_dir, project / "t")
    before = _snapshot(project / "t")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("width: [1, 2\n")
    cases = {
        "weights": ["--perception", "yolo", "--weights", str(bad)],
        "oracle with weights": ["--perception", "oracle", "--weights", str(bad)],
        "not a rotor detector": ["--perception", "yolo", "--weights", str(not_a_turbine_detector)],
        "device": ["--device", "cuda:99"],
        "config": ["--config", str(bad_yaml)],
        "init_from": ["--init-from", str(bad)],
    }
    for case, args in cases.items():
        cmd = ["train-policy", "--name", "t", "--project", str(project), "--steps", "600", *args]
        r = CliRunner().invoke(app, cmd + (["--resume"] if resume else []))
        assert r.exit_code == 2, (case, r.output)
        assert len(r.output.strip().splitlines()) == 1 and "Traceback" not in r.output, (case, r.output)
        assert _snapshot(project / "t") == before, case
    r = CliRunner().invoke(app, ["train-policy", "--name", "t", "--project", str(project), "--perception", "yolo",
                                 "--weights", str(not_a_turbine_detector)])
    assert "classes ['person', 'car'] have no rotor and no blade" in r.output


def test_unreadable_checkpoint_is_refused_untouched(run, tmp_path):
    import shutil

    _, result, _ = run
    project = tmp_path / "runs"
    shutil.copytree(result.run_dir, project / "t")
    (project / "t/checkpoints/rl_model_500_steps.zip").write_bytes(b"PK\x03\x04 truncated")
    before = _snapshot(project / "t")
    cmd = ["train-policy", "--name", "t", "--project", str(project), "--resume", "--steps", "600"]
    r = CliRunner().invoke(app, cmd)
    assert r.exit_code == 2 and "rl_model_500_steps.zip" in r.output and len(r.output.strip().splitlines()) == 1
    assert _snapshot(project / "t") == before


def test_monitor_files_are_where_resume_truncates_them(tmp_path):
    import gymnasium
    from stable_baselines3.common.monitor import Monitor

    from wtkit.rl.checkpoint import run_files

    for path in run_files(tmp_path, 3)[::2]:
        Monitor(gymnasium.make("CartPole-v1"), str(path)).close()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in run_files(tmp_path, 3)[::2])
