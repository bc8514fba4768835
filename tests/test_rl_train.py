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
        env_config=str(cfg_path),
        project=str(root / "runs"),
        name="t",
        checkpoint_every=250,
        eval_every=250,
        eval_episodes=1,
    )
    calls = []
    result = train_policy(cfg, progress=lambda done, total, fps: calls.append((done, total)))
    return cfg, result, calls


def test_training_writes_a_loadable_run(run):
    from stable_baselines3 import DQN

    cfg, result, calls = run
    d = result.run_dir
    assert result.timesteps == 500 and result.model_path == d / "model.zip"
    assert calls[-1] == (500, 500)
    model = DQN.load(str(result.model_path), device="cpu", custom_objects={"replay_buffer_class": None})
    assert model.observation_space.shape == (OBS_DIM,)
    assert model.exploration_final_eps == pytest.approx(0.01)
    action, _ = model.predict(np.zeros(OBS_DIM, np.float32), deterministic=True)
    assert 0 <= int(action) < 7
    meta = json.loads((d / "env_config.json").read_text())
    assert meta["perception"] == "oracle" and meta["env_config"]["width"] == 160
    lines = (d / "monitor.csv").read_text().splitlines()
    assert len(lines) > 2 and sum(int(ln.split(",")[1]) for ln in lines[2:]) <= 500
    assert (d / "trajectories.jsonl").is_file()
    # model.zip is the best validated policy; the last one is kept beside it
    assert (d / "best_model.zip").read_bytes() == result.model_path.read_bytes()
    assert (d / "last_model.zip").is_file()
    rows = (d / "validation.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,success_rate") and [r.split(",")[0] for r in rows[1:]] == ["250", "500"]
    assert sorted(p.name for p in (d / "checkpoints").glob("rl_model_*_steps.zip")) == [
        "rl_model_250_steps.zip",
        "rl_model_500_steps.zip",
    ]
    assert list((d / "tb").iterdir())
    for name in ("fig4_center_reward", "fig5_episode_length", "fig6_episode_reward", "fig7_trajectories"):
        assert (d / "plots" / f"{name}.png").stat().st_size > 1000


def test_resume_continues_from_the_checkpoint(run):
    from wtkit.config import replace
    from wtkit.rl.train import train_policy

    cfg, result, _ = run
    d = result.run_dir
    # the validation record goes on: rows up to the checkpoint (500) are kept, later ones dropped,
    # and best_model.zip is only replaced by a policy that beats every row so far
    rows = (d / "validation.csv").read_text().splitlines()
    rows[1] = "250,1.0000,1000000.0,10.00"
    (d / "validation.csv").write_text("\n".join([*rows, "600,0.0000,0.0,30.00"]) + "\n")
    best = (d / "best_model.zip").read_bytes()
    more = train_policy(replace(cfg, steps=750, resume=True, plots=False))
    assert 750 <= more.timesteps < 754 and more.run_dir == d  # DQN collects train_freq steps at a time
    kept = (d / "validation.csv").read_text().splitlines()
    assert kept[1] == "250,1.0000,1000000.0,10.00" and kept[2] == rows[2]
    assert [r.split(",")[0] for r in kept[1:]] == ["250", "500", "750"]
    assert (d / "best_model.zip").read_bytes() == best == more.model_path.read_bytes()


def test_init_from_copies_the_q_network(run, tmp_path):
    import dataclasses

    import torch
    from stable_baselines3.common.save_util import load_from_zip_file

    from wtkit.config import replace
    from wtkit.errors import ConfigError
    from wtkit.rl.train import train_policy

    cfg, result, _ = run
    trained = result.run_dir / "last_model.zip"  # 250 steps of updates after learning_starts
    # fewer steps than learning_starts: no update, so the new run's network is the copied one
    warm = replace(cfg, steps=40, project=str(tmp_path), name="warm", init_from=str(trained),
                   exploration_initial_eps=0.1, eval_every=0, plots=False)
    out = train_policy(warm)
    _, src, _ = load_from_zip_file(str(trained), device="cpu", load_data=False)
    _, dst, _ = load_from_zip_file(str(out.model_path), device="cpu", load_data=False)
    assert src["policy"].keys() == dst["policy"].keys()
    for k in src["policy"]:
        assert torch.equal(src["policy"][k], dst["policy"][k]), k
    cold = train_policy(dataclasses.replace(warm, name="cold", init_from=None))
    _, other, _ = load_from_zip_file(str(cold.model_path), device="cpu", load_data=False)
    assert not all(torch.equal(src["policy"][k], other["policy"][k]) for k in src["policy"])
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ConfigError, match="init_from: cannot read"):
        train_policy(replace(warm, name="bad", init_from=str(bad)))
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
    out = evaluate_policies(EvalConfig(policy=str(result.model_path), episodes=2))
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


def test_cli_errors_are_one_line(tmp_path):
    r = CliRunner().invoke(app, ["train-policy", "--perception", "yolo", "--project", str(tmp_path)])
    assert r.exit_code == 2
    assert "weights" in r.output
