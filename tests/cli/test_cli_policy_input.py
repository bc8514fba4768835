"""Policy commands: yolo perception by default, the env's gymnasium registration, and bad input refused in one line.

Bad input (a policy zip of another observation or action space, a detector without rotor and blade
classes, more environments than the machine runs) exits with code 2 and one ``error:`` line, before
anything is written.
"""

from __future__ import annotations

import inspect
import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import gymnasium
import pytest
from cli_checks import one_error_line as _one_error_line
from cli_checks import run as _run
from policy_zips import SMALL, run_folder, sb3_zip

import wtkit.rl.train
from wtkit.errors import ConfigError
from wtkit.rl import ENV_ID
from wtkit.rl.weights import SHIPPED_DETECTOR

ROOT = Path(__file__).resolve().parents[2]


def _snapshot(folder: Path) -> dict[Path, bytes]:
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _existing_run(tmp_path: Path) -> tuple[Path, dict[Path, bytes]]:
    """A project with a run folder ``x`` already in it (which a refused command must leave as it was)."""
    project = tmp_path / "runs"
    (project / "x").mkdir(parents=True)
    (project / "x" / "model.zip").write_bytes(b"an earlier run's policy")
    (project / "x" / "summary.json").write_text('{"timesteps": 10}')
    return project, _snapshot(project)


def _with_run_record(path: Path, run: dict) -> Path:
    """Add the ``wtkit.json`` member train-policy writes (the run's settings) to a stable-baselines3 zip."""
    with zipfile.ZipFile(path, "a") as zf:
        zf.writestr("wtkit.json", json.dumps({"format": "wtkit-dqn", "run": run}))
    return path


@pytest.fixture(scope="module")
def no_blade(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A detector with rotor and tower classes only."""
    import torch

    from wtkit.detect.model import YOLOv5
    from wtkit.detect.weights import save_checkpoint

    torch.manual_seed(0)
    model = YOLOv5("n", nc=2, names=["rotor", "tower"]).eval()
    return save_checkpoint(tmp_path_factory.mktemp("w") / "no_blade.pt", model, names=model.names, imgsz=64,
                           half=False)


# -- yolo perception by default ---------------------------------------------------------------------


def test_yolo_with_the_shipped_detector_is_the_default(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from wtkit.rl.env import TurbineInspectionEnv
    from wtkit.rl.train import TrainConfig

    monkeypatch.chdir(ROOT)
    assert inspect.signature(TurbineInspectionEnv).parameters["perception"].default == "yolo"
    cfg = TrainConfig()
    assert (cfg.perception, cfg.weights) == ("yolo", SHIPPED_DETECTOR)
    assert TrainConfig(perception="oracle").weights is None  # the ablation runs no detector
    seen = []

    def capture(cfg, progress=None):
        seen.append(cfg)
        raise ConfigError("stop here")

    monkeypatch.setattr(wtkit.rl.train, "train_policy", capture)
    _one_error_line(_run("train-policy", "--project", tmp_path / "runs"), "stop here")
    assert (seen[0].perception, seen[0].weights) == ("yolo", SHIPPED_DETECTOR)
    env = gymnasium.make(ENV_ID, config=SMALL)
    try:
        assert env.unwrapped.perception == "yolo" and {"rotor", "blade"} <= set(env.unwrapped.detector.names)
    finally:
        env.close()


def test_a_missing_shipped_detector_is_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from wtkit.rl.train import TrainConfig

    monkeypatch.chdir(tmp_path)  # a folder without weights/
    project = tmp_path / "runs"
    _one_error_line(_run("train-policy", "--steps", "8", "--project", project), SHIPPED_DETECTOR, "--weights PATH")
    assert not project.exists()
    with pytest.raises(ConfigError, match=r"^weights: weights/wtkit-yolov5s-turbine.pt not found .*weights=PATH"):
        gymnasium.make(ENV_ID, config=SMALL)
    assert TrainConfig(perception="oracle").perception == "oracle"  # the ablation needs no detector
    policy = run_folder(tmp_path, "oracle-run")
    report = tmp_path / "eval.json"
    _one_error_line(_run("eval", "--policy", policy, "--perception", "yolo", "--json-out", report), SHIPPED_DETECTOR)
    assert not report.exists()


def test_resume_takes_the_runs_perception_without_the_shipped_detector(tmp_path: Path,
                                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    from wtkit.config import to_mapping
    from wtkit.rl.checkpoint import resume_config
    from wtkit.rl.train import TrainConfig

    monkeypatch.chdir(tmp_path)
    given = TrainConfig(resume=True, name="r", project=str(tmp_path / "runs"))  # the command line's defaults
    assert given.weights is None  # not resolved: the run has its own
    stored = to_mapping(TrainConfig(perception="oracle", name="r"))
    merged = resume_config(given, stored, tmp_path / "runs" / "r" / "checkpoints" / "rl_model_8_steps.zip")
    assert (merged.perception, merged.weights) == ("oracle", None)


# -- gymnasium registration -----------------------------------------------------------------------------


def _fresh_python(code: str, cwd: Path) -> str:
    """Run ``code`` in a new interpreter started in ``cwd``; its stdout."""
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          cwd=cwd, timeout=120, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


HEAVY = ("torch", "pybullet", "stable_baselines3", "wtkit.rl.env")


def test_the_env_plugin_registers_without_heavy_imports(tmp_path: Path) -> None:
    """The ``gymnasium.envs`` entry point, called as gymnasium < 1.0 calls plugins on ``import gymnasium``."""
    out = _fresh_python(f"""
        import sys
        from importlib.metadata import entry_points

        import gymnasium
        from gymnasium.envs.registration import namespace, registry

        heavy = {HEAVY!r}
        assert not [m for m in heavy if m in sys.modules], [m for m in heavy if m in sys.modules]
        if int(gymnasium.__version__.split(".")[0]) < 1:  # the plugin ran on import
            assert {ENV_ID!r} in registry
        plugins = [ep for ep in entry_points(group="gymnasium.envs") if ep.name == "wtkit"]
        assert [ep.value for ep in plugins] == ["wtkit.rl:register_envs"], plugins
        with namespace(plugins[0].name):
            plugins[0].load()()
        assert {ENV_ID!r} in registry
        assert not [m for m in heavy if m in sys.modules], [m for m in heavy if m in sys.modules]
        env = gymnasium.make({ENV_ID!r}, perception="oracle", config={SMALL!r})
        obs, _ = env.reset(seed=0)
        env.close()
        print(obs.shape)
    """, tmp_path)
    assert out.strip() == "(32,)"


def test_make_with_the_module_prefix_in_a_fresh_interpreter(tmp_path: Path) -> None:
    out = _fresh_python(f"""
        import gymnasium

        env = gymnasium.make("wtkit.rl:{ENV_ID}", perception="oracle", config={SMALL!r})
        obs, _ = env.reset(seed=0)
        env.close()
        print(obs.shape, type(env.unwrapped).__name__)
    """, tmp_path)
    assert out.strip() == "(32,) TurbineInspectionEnv"


# -- policy zips of another observation or action space -------------------------------------------------


def test_eval_refuses_compare_and_constant_policies_of_other_spaces(tmp_path: Path) -> None:
    policy = run_folder(tmp_path, "main")
    obs = sb3_zip(tmp_path / "obs31" / "model.zip", obs_dim=31)
    act = sb3_zip(tmp_path / "act6" / "model.zip", n=6)
    report = tmp_path / "eval.json"
    common = ("eval", "--policy", policy, "--episodes", "1", "--json-out", report)
    _one_error_line(_run(*common, "--compare-policy", obs), str(obs), "observation shape (31,)", "(32,)")
    _one_error_line(_run(*common, "--compare-policy", act), str(act), "6 actions", "7")
    _one_error_line(_run(*common, "--constant-policy", obs), str(obs), "observation shape (31,)")
    assert not report.exists()


def test_eval_refuses_a_policy_of_another_action_set(tmp_path: Path) -> None:
    policy = run_folder(tmp_path, "main")
    other = run_folder(tmp_path, "translate")
    (other.parent / "env_config.json").write_text(
        json.dumps({"perception": "oracle", "env_config": {**SMALL, "actions": "translate"}})
    )
    report = tmp_path / "eval.json"
    for option in ("--compare-policy", "--constant-policy"):
        _one_error_line(
            _run("eval", "--policy", policy, option, other, "--episodes", "1", "--json-out", report),
            str(other), "'translate' action set", "'authors'",
        )
    assert not report.exists()


def test_init_from_refuses_a_policy_of_another_space_or_action_set(tmp_path: Path) -> None:
    project, before = _existing_run(tmp_path)
    obs = sb3_zip(tmp_path / "obs31.zip", obs_dim=31)
    act = sb3_zip(tmp_path / "act6.zip", n=6)
    translate = _with_run_record(sb3_zip(tmp_path / "translate.zip"), {"env_config": {"actions": "translate"}})
    common = ("train-policy", "--perception", "oracle", "--steps", "8", "--project", project, "--name", "x")
    _one_error_line(_run(*common, "--init-from", obs), "init_from", str(obs), "observation shape (31,)")
    _one_error_line(_run(*common, "--init-from", act), "init_from", str(act), "6 actions")
    _one_error_line(_run(*common, "--init-from", translate), "init_from", str(translate), "'translate' action set")
    assert _snapshot(project) == before


# -- detectors without the rotor and blade classes ----------------------------------------------------------


def test_a_detector_without_a_blade_class_is_refused(tmp_path: Path, no_blade: Path) -> None:
    project, before = _existing_run(tmp_path)
    _one_error_line(
        _run("train-policy", "--steps", "8", "--weights", no_blade, "--project", project, "--name", "x"),
        str(no_blade), "['rotor', 'tower']", "no blade",
    )
    assert _snapshot(project) == before
    policy = run_folder(tmp_path, "main")
    report = tmp_path / "eval.json"
    _one_error_line(
        _run("eval", "--policy", policy, "--perception", "yolo", "--weights", no_blade, "--json-out", report),
        str(no_blade), "['rotor', 'tower']", "no blade",
    )
    assert not report.exists()
    with pytest.raises(ConfigError, match=r"\['rotor', 'tower'\].*blade"):
        gymnasium.make(ENV_ID, weights=no_blade, config={**SMALL, "detector_imgsz": 64})


def test_check_classes_names_every_missing_class() -> None:
    from wtkit.rl.weights import check_classes

    check_classes(["rotor", "blade", "tower"], "w.pt")
    check_classes(["tower", "blade", "rotor"], "w.pt")  # perception looks them up by name
    with pytest.raises(ConfigError, match=r"^weights: w.pt: classes \['person', 'car'\] have no rotor and no blade "):
        check_classes(["person", "car"], "w.pt")
    with pytest.raises(ConfigError, match=r"classes \[\] have no rotor and no blade"):
        check_classes(None, "w.pt")


# -- --n-envs that does not fit the machine ---------------------------------------------------------------


def test_n_envs_above_four_per_core_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from wtkit.rl.train import TrainConfig

    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setattr(wtkit.rl.train, "_mem_available_mb", lambda: 1e9)
    assert TrainConfig(perception="oracle", n_envs=8).n_envs == 8
    with pytest.raises(ConfigError, match=r"^n_envs: 9 is more than this machine runs \(at most 8: 4 per CPU core, 2"):
        TrainConfig(perception="oracle", n_envs=9)
    project, before = _existing_run(tmp_path)
    _one_error_line(
        _run("train-policy", "--perception", "oracle", "--n-envs", "9", "--steps", "8", "--project", project,
             "--name", "x"),
        "n_envs", "9", "at most 8",
    )
    assert _snapshot(project) == before


def test_n_envs_that_do_not_fit_the_memory_are_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    from wtkit.rl.train import ENV_MEMORY_MB, TrainConfig

    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setattr(wtkit.rl.train, "_mem_available_mb", lambda: 4500.0)
    # training and validation environments in 2 workers each, plus the trainer: 5 processes
    assert 5 * ENV_MEMORY_MB["oracle"] + 2 * 2 * 150 <= 4500 < 5 * ENV_MEMORY_MB["yolo"]
    TrainConfig(perception="oracle", n_envs=4)
    with pytest.raises(ConfigError, match=r"^n_envs: 8 environments with oracle perception need about 5\.2 GiB "
                                          r"\(5 processes\), this machine has 4\.4 GiB available"):
        TrainConfig(perception="oracle", n_envs=8)
    with pytest.raises(ConfigError, match=r"^n_envs: 2 environments with yolo .* 4\.4 GiB available"):
        TrainConfig(perception="yolo", weights=str(ROOT / SHIPPED_DETECTOR), n_envs=2)
    TrainConfig(perception="oracle", n_envs=1)  # one environment runs in the trainer's process
    monkeypatch.setattr(wtkit.rl.train, "_mem_available_mb", lambda: None)  # unknown: not checked
    TrainConfig(perception="oracle", n_envs=8)


def test_available_memory_is_read_on_linux() -> None:
    from wtkit.rl.train import _mem_available_mb

    if not Path("/proc/meminfo").is_file():
        assert _mem_available_mb() is None
    else:
        assert _mem_available_mb() > 0
