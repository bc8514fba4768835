"""Bad input on the command line: one line naming the value, exit code 2, no traceback, nothing written."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from cli_checks import never as _never
from cli_checks import one_error_line as _one_error_line
from cli_checks import run as _run

from wtkit.cli._app import fail
from wtkit.errors import ConfigError

NOT_UTF8 = b"num_images: 3\n# caf\xe9 (latin-1)\n"


@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from wtkit.detect.model import YOLOv5
    from wtkit.detect.weights import save_checkpoint

    torch.manual_seed(0)
    model = YOLOv5("n", nc=2, names=["rotor", "tower"]).eval()
    return save_checkpoint(tmp_path_factory.mktemp("w") / "tiny.pt", model, names=model.names, imgsz=64, half=False)


def _dataset(root: Path, n: int = 2) -> Path:
    """A two-class YOLO dataset of ``n`` 64x64 images in train and val."""
    for split in ("train", "val"):
        (root / "images" / split).mkdir(parents=True)
        (root / "labels" / split).mkdir(parents=True)
        for i in range(n):
            cv2.imwrite(str(root / "images" / split / f"{i}.jpg"), np.full((64, 64, 3), 40 * i, np.uint8))
            (root / "labels" / split / f"{i}.txt").write_text("0 0.5 0.5 0.25 0.25\n")
    (root / "data.yaml").write_text(f"path: {root}\ntrain: images/train\nval: images/val\nnames: [rotor, tower]\n")
    return root / "data.yaml"


@pytest.fixture
def image(tmp_path: Path) -> Path:
    path = tmp_path / "img.jpg"
    cv2.imwrite(str(path), np.zeros((64, 64, 3), np.uint8))
    return path


# -- files that are not UTF-8 ---------------------------------------------------------------------


def test_gen_data_config_not_utf8(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(NOT_UTF8)
    out = tmp_path / "ds"
    _one_error_line(_run("gen-data", "--out", out, "--config", bad), "bad.yaml", "not UTF-8")
    assert not out.exists()


def test_train_policy_config_not_utf8(tmp_path: Path) -> None:
    bad = tmp_path / "env.yaml"
    bad.write_bytes(b"max_steps: 10\n# \xff\xfe\n")
    project = tmp_path / "runs"
    _one_error_line(_run("train-policy", "--config", bad, "--project", project), "env.yaml", "not UTF-8")
    assert not project.exists()


def test_eval_data_yaml_not_utf8(tmp_path: Path) -> None:
    bad = tmp_path / "data.yaml"
    bad.write_bytes(b"names: [rotor]\nval: images/\xe9t\xe9\n")
    preds = tmp_path / "p.json"
    preds.write_text("[]")
    _one_error_line(_run("eval", "--map", "--data", bad, "--predictions", preds), "data.yaml", "not UTF-8")


def test_train_detector_data_yaml_not_utf8(tmp_path: Path) -> None:
    bad = tmp_path / "data.yaml"
    bad.write_bytes(b"names: [rotor]\ntrain: \xe9\n")
    project = tmp_path / "runs"
    line = _one_error_line(
        _run("train-detector", "--data", bad, "--weights", "scratch", "--device", "cpu", "--project", project),
        "data.yaml",
        "not UTF-8",
    )
    assert "0xe9" in line
    assert not project.exists()


def test_eval_image_list_not_utf8(tmp_path: Path) -> None:
    (tmp_path / "list.txt").write_bytes(b"images/caf\xe9.jpg\n")
    (tmp_path / "data.yaml").write_text(f"path: {tmp_path}\nval: list.txt\nnames: [rotor]\n")
    preds = tmp_path / "p.json"
    preds.write_text("[]")
    line = _one_error_line(
        _run("eval", "--map", "--data", tmp_path / "data.yaml", "--predictions", preds), "list.txt", "not UTF-8"
    )
    assert "0xe9" in line


# -- rich markup characters in values and messages ---------------------------------------------------


def test_markup_in_a_value_is_shown_literally(tmp_path: Path) -> None:
    _one_error_line(_run("gen-data", "--out", tmp_path / "ds", "--resolution", "[/x]"), "--resolution", "'[/x]'")


def test_markup_in_weights_is_shown_literally(image: Path, tmp_path: Path) -> None:
    _one_error_line(
        _run("detect", image, "--weights", "[/bold]x.pt", "--out", tmp_path / "out", "--device", "cpu"),
        "'[/bold]x.pt'",
    )
    assert not (tmp_path / "out").exists()


def test_bracketed_text_in_a_message_is_kept(tmp_path: Path) -> None:
    scene = tmp_path / "scene.yaml"
    scene.write_text("turbine:\n  scale: [1.2, 0.9]\n")
    _one_error_line(_run("gen-data", "--out", tmp_path / "ds", "--config", scene), "turbine.scale", "[min, max]")


def test_fail_prints_the_message_as_plain_text(capsys: pytest.CaptureFixture[str]) -> None:
    exit_ = fail("value '[/x]' and [bold]b[/bold], expected [min, max]\\ or C:\\[x]")
    assert exit_.exit_code == 2
    err = capsys.readouterr().err
    assert err.strip() == "error: value '[/x]' and [bold]b[/bold], expected [min, max]\\ or C:\\[x]"


def test_markup_in_a_class_name_is_printed_in_the_table(tmp_path: Path) -> None:
    data = _dataset(tmp_path / "ds")
    data.write_text(data.read_text().replace("[rotor, tower]", "['[/x]', '[red]t']"))
    preds = tmp_path / "p.json"
    preds.write_text("[]")
    result = _run("eval", "--map", "--data", data, "--predictions", preds)
    assert result.exit_code == 0, result.output
    assert "[/x]" in result.output and "[red]t" in result.output


# -- a dataset too large to hold ---------------------------------------------------------------------


def test_gen_data_refuses_an_absurd_image_count(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    _one_error_line(
        _run("gen-data", "--out", out, "--num-images", "100000000000"), "num_images", "100000000000", "10000000"
    )
    assert not out.exists()


# -- devices: one resolver -----------------------------------------------------------------------


@pytest.fixture
def no_cuda(monkeypatch: pytest.MonkeyPatch) -> None:
    """A machine without a GPU, wherever the tests run."""
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)


def test_detect_cuda_without_gpu(no_cuda: None, tiny_ckpt: Path, image: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    _one_error_line(
        _run("detect", image, "--weights", tiny_ckpt, "--device", "cuda", "--out", out),
        "device", "'cuda'", "CUDA is not available",
    )
    assert not out.exists()


def test_eval_map_cuda_without_gpu(no_cuda: None, tiny_ckpt: Path, tmp_path: Path) -> None:
    data = _dataset(tmp_path / "ds")
    report = tmp_path / "m.json"
    _one_error_line(
        _run("eval", "--map", "--data", data, "--weights", tiny_ckpt, "--device", "cuda:1", "--json-out", report),
        "device", "'cuda:1'", "CUDA is not available",
    )
    assert not report.exists()


def test_train_detector_cuda_without_gpu(no_cuda: None, tiny_ckpt: Path, tmp_path: Path) -> None:
    data = _dataset(tmp_path / "ds")
    project = tmp_path / "runs"
    _one_error_line(
        _run("train-detector", "--data", data, "--weights", tiny_ckpt, "--device", "cuda", "--imgsz", "64",
             "--workers", "0", "--project", project),
        "device", "CUDA is not available",
    )
    assert not project.exists()


@pytest.mark.parametrize("device", ["tpu", "cuda"])
def test_train_policy_bad_device(no_cuda: None, tmp_path: Path, device: str) -> None:
    project = tmp_path / "runs"
    _one_error_line(_run("train-policy", "--device", device, "--project", project, "--steps", "10"), f"'{device}'")
    assert not project.exists()


@pytest.mark.parametrize("device", ["tpu", "cuda"])
def test_eval_policy_bad_device(no_cuda: None, tmp_path: Path, device: str, monkeypatch: pytest.MonkeyPatch) -> None:
    import wtkit.rl.evaluate

    monkeypatch.setattr(wtkit.rl.evaluate, "evaluate_policies", _never("evaluate_policies"))
    policy = tmp_path / "model.zip"
    policy.write_bytes(b"never read")
    _one_error_line(_run("eval", "--policy", policy, "--device", device), "device", f"'{device}'")


def test_one_device_resolver(no_cuda: None) -> None:
    from wtkit.detect import weights
    from wtkit.rl.config import EnvConfig
    from wtkit.training import engine

    assert engine.select_device is weights.select_device
    assert weights.select_device("auto") == torch.device("cpu")
    assert weights.select_device("cpu") == torch.device("cpu")
    for bad in ("tpu", "", "CUDA", "cuda:x", "mps"):
        with pytest.raises(ConfigError, match=r"^device: .* is not a device \(expected auto, cpu, cuda or cuda:N\)$"):
            weights.select_device(bad)
    with pytest.raises(ConfigError, match=r"^detector_device: 'tpu' is not a device"):
        EnvConfig(detector_device="tpu")
    with pytest.raises(ConfigError, match="detector_device: 'cuda' requested but CUDA is not available"):
        weights.select_device("cuda", field="detector_device")


# -- output paths that cannot be written, refused before the work -------------------------------------


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    path = tmp_path / "a_file"
    path.write_text("a regular file\n")
    return path


@pytest.mark.parametrize(
    ("option", "target"),
    [("--json-out", "m.json"), ("--plots", "plots"), ("--save-predictions", "p.json")],
)
def test_eval_map_output_under_a_file(
    tiny_ckpt: Path, tmp_path: Path, a_file: Path, option: str, target: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    import wtkit.eval.run

    monkeypatch.setattr(wtkit.eval.run, "run_map_eval", _never("run_map_eval"))
    data = _dataset(tmp_path / "ds")
    bad = a_file / target
    _one_error_line(
        _run("eval", "--map", "--data", data, "--weights", tiny_ckpt, "--device", "cpu", option, bad),
        option, str(bad), "is a file, not a folder",
    )


def test_eval_policy_output_under_a_file(tmp_path: Path, a_file: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import wtkit.rl.evaluate

    monkeypatch.setattr(wtkit.rl.evaluate, "evaluate_policies", _never("evaluate_policies"))
    policy = tmp_path / "model.zip"
    policy.write_bytes(b"never read")
    _one_error_line(_run("eval", "--policy", policy, "--plots", a_file / "plots"), "--plots", "a_file")
    _one_error_line(_run("eval", "--policy", policy, "--json-out", a_file / "x.json"), "--json-out", "a_file")


def test_detect_out_under_a_file(tiny_ckpt: Path, image: Path, a_file: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import wtkit.detect.run

    monkeypatch.setattr(wtkit.detect.run, "run_detect", _never("run_detect"))
    _one_error_line(_run("detect", image, "--weights", tiny_ckpt, "--out", a_file / "exp"), "--out", "a_file")
    _one_error_line(
        _run("detect", image, "--weights", "yolov5n", "--weights-dir", a_file / "cache"), "--weights-dir", "a_file"
    )


def test_train_detector_project_under_a_file(a_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import wtkit.training.engine

    monkeypatch.setattr(wtkit.training.engine, "train", _never("train_detector"))
    data = _dataset(tmp_path / "ds")
    _one_error_line(
        _run("train-detector", "--data", data, "--project", a_file / "runs", "--device", "cpu"), "--project", "a_file"
    )


def test_train_policy_project_under_a_file(a_file: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import wtkit.rl.train

    monkeypatch.setattr(wtkit.rl.train, "train_policy", _never("train_policy"))
    _one_error_line(_run("train-policy", "--project", a_file / "runs"), "--project", "a_file")
    _one_error_line(_run("train-policy", "--project", a_file, "--name", "x"), "--project", "a_file")


def test_read_only_output_folder(tmp_path: Path, image: Path, tiny_ckpt: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A read-only folder. The tests run as root, for whom every folder is writable, so the folder
    is made read-only by answering ``os.access`` for it as the kernel would for another user."""
    import wtkit.detect.run
    import wtkit.eval.run
    import wtkit.rl.train
    import wtkit.training.engine

    for module, name in ((wtkit.detect.run, "run_detect"), (wtkit.eval.run, "run_map_eval"),
                         (wtkit.training.engine, "train"), (wtkit.rl.train, "train_policy")):
        monkeypatch.setattr(module, name, _never(name))
    locked = tmp_path / "locked"
    locked.mkdir()
    real_access = os.access

    def access(p, mode, **kw):
        return False if Path(p) == locked and mode & os.W_OK else real_access(p, mode, **kw)

    monkeypatch.setattr(os, "access", access)
    data = _dataset(tmp_path / "ds")
    expect = f"folder {locked} is not writable"
    _one_error_line(_run("detect", image, "--weights", tiny_ckpt, "--out", locked / "exp"), "--out", expect)
    _one_error_line(_run("detect", image, "--weights", tiny_ckpt, "--out", locked), "--out", expect)
    _one_error_line(
        _run("eval", "--map", "--data", data, "--weights", tiny_ckpt, "--json-out", locked / "m.json"),
        "--json-out", expect,
    )
    _one_error_line(_run("train-detector", "--data", data, "--project", locked / "r"), "--project", expect)
    _one_error_line(_run("train-policy", "--project", locked / "r"), "--project", expect)


def test_check_writable(tmp_path: Path, a_file: Path) -> None:
    from wtkit.fsio import check_writable

    assert check_writable(tmp_path / "new" / "deeper", is_dir=True, field="--out") == tmp_path / "new" / "deeper"
    assert check_writable(tmp_path / "new" / "m.json", is_dir=False, field="--json-out") == tmp_path / "new" / "m.json"
    assert not (tmp_path / "new").exists()  # nothing is created
    with pytest.raises(ConfigError, match=r"^--out: .*a_file exists and is not a folder$"):
        check_writable(a_file, is_dir=True, field="--out")
    with pytest.raises(ConfigError, match=r"^--json-out: .* is a folder \(expected a file path\)$"):
        check_writable(tmp_path, is_dir=False, field="--json-out")
    with pytest.raises(ConfigError, match=r"^--plots: cannot write .*a_file/x/y: .*a_file is a file, not a folder$"):
        check_writable(a_file / "x" / "y", is_dir=True, field="--plots")
    with pytest.raises(ConfigError, match=r"^--out: cannot write .*File name too long"):
        check_writable(tmp_path / ("x" * 300) / "y", is_dir=True, field="--out")
    with pytest.raises(ConfigError, match=r"^--out: empty path"):
        check_writable("", is_dir=True, field="--out")


# -- evaluation episodes ------------------------------------------------------------------------------


@pytest.mark.parametrize("episodes", ["0", "-3"])
def test_eval_policy_refuses_no_episodes(tmp_path: Path, episodes: str, monkeypatch: pytest.MonkeyPatch) -> None:
    import wtkit.rl.evaluate

    monkeypatch.setattr(wtkit.rl.evaluate, "evaluate_policies", _never("evaluate_policies"))
    policy = tmp_path / "model.zip"
    policy.write_bytes(b"never read")
    report = tmp_path / "r.json"
    _one_error_line(
        _run("eval", "--policy", policy, "--episodes", episodes, "--json-out", report), "episodes", episodes, ">= 1"
    )
    assert not report.exists()


def test_eval_config_refuses_no_episodes_and_negative_seeds() -> None:
    from wtkit.rl.evaluate import EvalConfig

    with pytest.raises(ConfigError, match=r"^episodes: 0 is below 1"):
        EvalConfig(policy="model.zip", episodes=0)
    with pytest.raises(ConfigError, match=r"^seed: -1 is below 0"):
        EvalConfig(policy="model.zip", seed=-1)


# -- the rest of the sweep --------------------------------------------------------------------------


def test_detect_empty_source(tiny_ckpt: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # an empty SOURCE must not mean "this folder"
    _one_error_line(_run("detect", "", "--weights", tiny_ckpt, "--device", "cpu"), "SOURCE", "empty")
    assert not (tmp_path / "runs").exists()


def test_train_detector_negative_seed_and_folder_names(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import wtkit.training.engine

    monkeypatch.setattr(wtkit.training.engine, "train", _never("train_detector"))
    data = _dataset(tmp_path / "ds")
    project = tmp_path / "runs"
    common = ("train-detector", "--data", data, "--device", "cpu", "--project", project)
    _one_error_line(_run(*common, "--seed", "-1"), "--seed", "-1")
    for name in ("", ".", ".."):
        _one_error_line(_run(*common, "--name", name), "--name", f"{name!r}")
    assert not project.exists()


def test_policy_run_name_cannot_leave_the_project(tmp_path: Path) -> None:
    from wtkit.rl.train import run_dir_for

    for name in (".", ".."):
        with pytest.raises(ConfigError, match="^name: "):
            run_dir_for(tmp_path / "runs", name)
    assert run_dir_for(tmp_path / "runs", "a.b-c_1") == tmp_path / "runs" / "a.b-c_1"


def test_nan_is_refused(tmp_path: Path) -> None:
    project = tmp_path / "runs"
    _one_error_line(
        _run("train-policy", "--initial-eps", "nan", "--project", project), "exploration_initial_eps", "nan"
    )
    assert not project.exists()


def test_an_unforeseen_os_error_is_one_line(tiny_ckpt: Path, image: Path, tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    import wtkit.detect.run

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device", str(tmp_path / "out" / "img.jpg"))

    monkeypatch.setattr(wtkit.detect.run, "run_detect", disk_full)
    _one_error_line(
        _run("detect", image, "--weights", tiny_ckpt, "--out", tmp_path / "out"), "img.jpg: No space left on device"
    )
