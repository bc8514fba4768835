"""Episode videos of ``wtkit eval --policy --video``: frames, files, and unchanged evaluation results."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from cli_checks import never as _never
from cli_checks import one_error_line as _one_error_line
from cli_checks import run as _run

from wtkit.errors import ConfigError
from wtkit.viz import video, video_files
from wtkit.viz.video import EpisodeVideo, TurbinePlan, episode_outcome, frame_size, hold_frames, write_video

TINY = {"width": 96, "height": 72, "depth_width": 48, "depth_height": 36, "max_steps": 4}


def _mp4_frames(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened(), path
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return frames


@pytest.fixture(scope="module")
def tiny_policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An untrained DQN ``model.zip`` with the run record of a tiny oracle environment (4 steps)."""
    import gymnasium
    from gymnasium import spaces
    from stable_baselines3 import DQN

    from wtkit.rl.observation import OBS_DIM

    class Spaces(gymnasium.Env):
        observation_space = spaces.Box(-1.0, 1.0, (OBS_DIM,), dtype=np.float32)
        action_space = spaces.Discrete(7)

    model = DQN("MlpPolicy", Spaces(), policy_kwargs={"net_arch": [16]}, seed=0, buffer_size=1, device="cpu")
    run = tmp_path_factory.mktemp("run")
    model.save(run / "model.zip")
    record = {"perception": "oracle", "constant_obs": False, "env_config": TINY}
    (run / "env_config.json").write_text(json.dumps(record))
    return run / "model.zip"


@pytest.fixture(scope="module")
def tiny_env():
    import gymnasium

    import wtkit.rl  # noqa: F401

    env = gymnasium.make("wtkit/TurbineInspection-v0", perception="oracle", config=TINY, render_mode="rgb_array")
    yield env
    env.close()


def _synthetic_video(steps: int = 3) -> EpisodeVideo:
    plan = TurbinePlan.of((0.0, 0.0, 100.0), (1.0, 0.0, 0.1), 40.0, (12.0, 30.0))
    film = EpisodeVideo(plan, max_steps=4, region=0.42)
    for k in range(steps + 1):
        info = {"step": k, "position": np.array([80.0 - 10 * k, 5.0, 100.0]), "yaw": np.pi, "distance_m": 80.0 - 10 * k,
                "box": (10.0, 10.0, 50.0, 40.0), "edge": (20.0, 20.0, 40.0, 30.0), "at_inspection_pose": False}
        film.add(np.zeros((72, 96, 3), np.uint8), info, None if k == 0 else "forward", 0.0 if k == 0 else 0.5)
    return film


# ------------------------------------------------------------------------------------------- frames
def test_frames_show_the_camera_box_and_the_outcome_on_the_last_frame() -> None:
    film = _synthetic_video(3)
    frames = film.frames("collision")
    w, h = frame_size(96, 72)
    assert len(frames) == 4 and all(f.shape == (h, w, 3) and f.dtype == np.uint8 for f in frames)
    # the camera (96x72) is scaled 5x to the 360 px panel: the box (10, 10, 50, 40) is drawn at (50, 50, 250, 200)
    top_edge = frames[1][50, 60:240]
    assert (top_edge[:, 1] > 150).mean() > 0.9 and (top_edge[:, 0] < 120).mean() > 0.9  # green
    assert frames[1][120, 400].max() < 60  # inside the panel, away from the drawings: the black camera image
    # only the last frame carries the outcome; without it, it is the plain frame
    assert not np.array_equal(frames[-1], film.frames(None)[-1])
    assert np.array_equal(frames[-2], film.frames(None)[-2])
    assert [s.ret for s in film.steps] == pytest.approx([0.0, 0.5, 1.0, 1.5])


def test_episode_outcome() -> None:
    assert episode_outcome({"is_success": True, "collided": False}) == "success"
    assert episode_outcome({"is_success": False, "collided": True, "lost_target": True}) == "collision"
    assert episode_outcome({"is_success": False, "collided": False, "lost_target": True}) == "lost"
    assert episode_outcome({"is_success": False, "collided": False, "lost_target": False}) == "step cap"


# ------------------------------------------------------------------------------------------ writers
def test_mp4_holds_the_last_frame_and_reads_back(tmp_path: Path) -> None:
    frames = _synthetic_video(2).frames("success")
    path = write_video(tmp_path / "v" / "ep.mp4", frames, fps=2.0, hold_s=1.0)
    got = _mp4_frames(path)
    assert len(got) == len(frames) + hold_frames(2.0, 1.0) == 3 + 2
    assert got[0].shape == frames[0].shape
    assert [p.name for p in path.parent.iterdir()] == ["ep.mp4"]  # no temporary left


def test_gif_holds_the_last_frame(tmp_path: Path) -> None:
    from PIL import Image

    frames = _synthetic_video(2).frames("lost")
    path = write_video(tmp_path / "ep.gif", frames, fps=2.0, hold_s=1.0)
    with Image.open(path) as im:
        assert im.n_frames == 3 and im.size == frame_size(96, 72)
        durations = []
        for k in range(im.n_frames):
            im.seek(k)
            durations.append(im.info["duration"])
    assert durations == [500, 500, 1500]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "ep.mp4"
    path.write_bytes(b"old")

    def broken(tmp, frames, fps):
        Path(tmp).write_bytes(b"half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(video_files, "_encode_mp4", broken)
    with pytest.raises(OSError, match="No space"):
        write_video(path, _synthetic_video(1).frames())
    assert path.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["ep.mp4"]


def test_unknown_or_unavailable_formats_are_refused(monkeypatch) -> None:
    with pytest.raises(ConfigError, match=r"^video_format: 'avi' is not a video format \(expected mp4 or gif\)$"):
        video.check_video_format("avi")
    monkeypatch.setattr(video_files, "_mp4_works", lambda: False)
    with pytest.raises(ConfigError, match="cannot write MP4.*use gif"):
        video.check_video_format("mp4")
    assert video.check_video_format("gif") == "gif"


# ------------------------------------------------------------------------------------- evaluation
def test_run_episodes_reports_every_step(tiny_env) -> None:
    from wtkit.rl.baselines import RandomPolicy
    from wtkit.rl.evaluate import run_episodes

    calls = []
    results = run_episodes(tiny_env, RandomPolicy(seed=0), 2, on_step=lambda *a: calls.append(a))
    for k, r in enumerate(results):
        mine = [c for c in calls if c[0] == k]
        assert len(mine) == r.length + 1
        assert mine[0][1] is None and mine[0][2] == 0.0 and all(c[1] is not None for c in mine[1:])
        assert [c[4] for c in mine] == [False] * r.length + [True]
        assert sum(c[2] for c in mine) == pytest.approx(r.ret)


def test_policy_report_to_dict_is_the_json_report() -> None:
    from dataclasses import asdict

    from wtkit.config import to_mapping
    from wtkit.rl.config import EnvConfig
    from wtkit.rl.evaluate import EpisodeResult, PolicyEvalReport, PolicyEvaluation, summarise

    def episode(success: bool) -> EpisodeResult:
        return EpisodeResult(success, 1.5, 3, 10.0, 2.0, False, not success, [[0.0, 0.0, 5.0]] * 4, [9.0, 0.0, 60.0])

    runs = [("dqn", [episode(True), episode(False)]), ("random", [episode(False)])]
    report = PolicyEvalReport(
        perception="oracle",
        seed=7,
        policies=tuple(PolicyEvaluation(summarise(name, eps), tuple(eps)) for name, eps in runs),
        env_config=EnvConfig(),
        videos=(Path("v") / "dqn_ep000.mp4",),
    )
    out = report.to_dict()
    assert list(out) == ["perception", "seed", "stats", "env_config", "episodes"]  # no videos
    assert out["perception"] == "oracle" and out["seed"] == 7 and out["env_config"] == to_mapping(EnvConfig())
    assert [s["name"] for s in out["stats"]] == ["dqn", "random"] and out["stats"][0]["success_rate"] == 0.5
    assert out["stats"][0] == asdict(report.stats[0]) and list(out["episodes"]) == ["dqn", "random"]
    assert out["episodes"]["dqn"] == [asdict(episode(True)), asdict(episode(False))]
    assert report.policy("random").stats.episodes == 1
    with pytest.raises(KeyError):
        report.policy("scripted")
    json.dumps(out)  # JSON as it is


def test_evaluate_writes_one_video_per_filmed_episode(tiny_policy: Path, tmp_path: Path, monkeypatch) -> None:
    import gymnasium

    from wtkit.rl.evaluate import EvalConfig, evaluate_policies

    modes = []
    make = gymnasium.make
    monkeypatch.setattr(gymnasium, "make", lambda *a, **kw: modes.append(kw.get("render_mode")) or make(*a, **kw))
    plain = evaluate_policies(EvalConfig(policy=str(tiny_policy), episodes=3, baselines=False))
    cfg = EvalConfig(policy=str(tiny_policy), episodes=3, baselines=False, video_dir=str(tmp_path / "v"),
                     video_episodes=2)
    filmed = evaluate_policies(cfg)
    assert modes == [None, "rgb_array"]  # the env renders only when videos are asked for
    assert filmed.policies == plain.policies and filmed.to_dict() == plain.to_dict()
    assert plain.videos == ()
    paths = list(filmed.videos)
    assert [p.name for p in paths] == ["dqn_ep000.mp4", "dqn_ep001.mp4"]
    assert sorted(p.name for p in (tmp_path / "v").iterdir()) == ["dqn_ep000.mp4", "dqn_ep001.mp4"]
    w, h = frame_size(TINY["width"], TINY["height"])
    for path, episode in zip(paths, filmed.policy("dqn").episodes, strict=False):
        frames = _mp4_frames(path)
        assert len(frames) == episode.length + 1 + hold_frames()  # the start, each step, the held last frame
        assert frames[0].shape == (h, w, 3)


def test_eval_cli_video_leaves_the_results_unchanged(tiny_policy: Path, tmp_path: Path) -> None:
    base = ["eval", "--policy", tiny_policy, "--episodes", "2"]
    plain, filmed = tmp_path / "plain.json", tmp_path / "filmed.json"
    assert _run(*base, "--json-out", plain).exit_code == 0
    out = tmp_path / "videos"
    r = _run(*base, "--json-out", filmed, "--video", out, "--video-episodes", "1", "--video-format", "gif")
    assert r.exit_code == 0, r.output
    assert json.loads(filmed.read_text()) == json.loads(plain.read_text())
    assert [p.name for p in out.iterdir()] == ["dqn_ep000.gif"]
    assert f"wrote {out / 'dqn_ep000.gif'}" in r.output.replace("\n", "")


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (("--video-episodes", "0"), ("video_episodes", "0", ">= 1")),
        (("--video-episodes", "-2"), ("video_episodes", "-2", ">= 1")),
        (("--video-format", "avi"), ("video_format", "'avi'", "mp4 or gif")),
    ],
)
def test_eval_cli_refuses_bad_video_values(tmp_path: Path, monkeypatch, args: tuple[str, ...], needles) -> None:
    import wtkit.rl.evaluate

    monkeypatch.setattr(wtkit.rl.evaluate, "evaluate_policies", _never("evaluate_policies"))
    policy = tmp_path / "model.zip"
    policy.write_bytes(b"never read")
    out = tmp_path / "videos"
    _one_error_line(_run("eval", "--policy", policy, "--video", out, *args), *needles)
    assert not out.exists()


def test_eval_cli_refuses_a_video_folder_under_a_file(tmp_path: Path, monkeypatch) -> None:
    import wtkit.rl.evaluate

    monkeypatch.setattr(wtkit.rl.evaluate, "evaluate_policies", _never("evaluate_policies"))
    policy = tmp_path / "model.zip"
    policy.write_bytes(b"never read")
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    _one_error_line(_run("eval", "--policy", policy, "--video", a_file / "v"), "--video", "a_file")


def test_eval_cli_refuses_mp4_without_an_encoder_before_the_episodes(tmp_path: Path, monkeypatch) -> None:
    import wtkit.rl.evaluate

    monkeypatch.setattr(video_files, "_mp4_works", lambda: False)
    monkeypatch.setattr(wtkit.rl.evaluate, "_load_dqn", _never("_load_dqn"))
    policy = tmp_path / "model.zip"
    policy.write_bytes(b"never read")
    _one_error_line(_run("eval", "--policy", policy, "--video", tmp_path / "v"), "video_format", "use gif")
