"""ONNX export of the detector and of the DQN Q-network, and the onnxruntime backend of the Detector."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import onnx  # the onnx extra is part of the dev install: a missing package fails here, it is never skipped
import onnxruntime as ort
import pytest
import torch
from conftest import calibrated_yolo
from typer.testing import CliRunner

from wtkit.cli import app
from wtkit.detect import Detector, save_checkpoint
from wtkit.detect.export import export_detector_onnx
from wtkit.detect.model import YOLOv5
from wtkit.errors import ConfigError, WeightsError

NAMES = ["rotor", "blade"]
HEAD_SCALE = {"n": 0.02, "s": 0.005}  # spreads the random models' confidences over (0, 1): few ties at 1.0


def _calibrated(size: str, nc: int, head_scale: float | None = None) -> YOLOv5:
    """A random model whose BatchNorm statistics come from one batch, so its outputs depend on the image."""
    return calibrated_yolo(size, nc, NAMES[:nc], HEAD_SCALE[size] if head_scale is None else head_scale)


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory: pytest.TempPathFactory) -> Path:
    model = _calibrated("n", 2)
    return save_checkpoint(tmp_path_factory.mktemp("w") / "tiny.pt", model, names=NAMES, imgsz=96, half=False)


@pytest.fixture(scope="module")
def fixed_onnx(ckpt: Path) -> Path:
    """A fixed-shape export at 96 px (the default kind)."""
    return export_detector_onnx(ckpt, ckpt.with_name("tiny96.onnx"), imgsz=96).path


def _image(h: int, w: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng([seed, h, w])
    img = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    cv2.rectangle(img, (w // 4, h // 4), (w // 2, h // 2), (255, 255, 255), -1)
    cv2.circle(img, (3 * w // 4, 2 * h // 3), min(h, w) // 6, (0, 0, 0), -1)
    return img


def _assert_same_detections(got, ref, imgsz: int) -> None:
    assert len(got) == len(ref) > 0
    np.testing.assert_allclose(got.conf, ref.conf, atol=1e-4)
    np.testing.assert_allclose(got.xyxy, ref.xyxy, atol=1e-4 * imgsz)
    assert (got.cls == ref.cls).all() and got.names == ref.names


# ----------------------------------------------------------------------------- detector export


def test_fixed_export_matches_pytorch_raw_and_after_nms(ckpt: Path, fixed_onnx: Path) -> None:
    proto = onnx.load(str(fixed_onnx))
    meta = {p.key: p.value for p in proto.metadata_props}
    assert meta["format"] == "wtkit-yolov5-onnx"
    assert json.loads(meta["names"]) == NAMES and meta["nc"] == "2" and meta["imgsz"] == "96"
    assert meta["stride"] == "32" and meta["dynamic"] == "false"
    session = ort.InferenceSession(str(fixed_onnx), providers=["CPUExecutionProvider"])
    (inp,), (out,) = session.get_inputs(), session.get_outputs()
    assert inp.name == "images" and inp.shape == [1, 3, 96, 96]
    assert out.shape == [1, 3 * (12 * 12 + 6 * 6 + 3 * 3), 7]  # (B, N, 5 + nc) before NMS

    model = _calibrated("n", 2).fuse()
    x = torch.rand(1, 3, 96, 96, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        ref = model(x)[0].numpy()
    got = session.run(None, {"images": x.numpy()})[0]
    assert got.shape == ref.shape
    np.testing.assert_allclose(got[..., 4:], ref[..., 4:], atol=1e-4)  # objectness, class probabilities
    # boxes (xywh pixels): within 1e-4 of the value or of the input size, whichever is larger
    np.testing.assert_array_less(np.abs(got[..., :4] - ref[..., :4]), 1e-4 * np.maximum(np.abs(ref[..., :4]), 96))

    img = _image(96, 96)  # square: the same letterboxed input for both backends
    (want,) = Detector(ckpt, imgsz=96, conf=0.2, device="cpu").predict(img)
    (have,) = Detector(fixed_onnx, imgsz=96, conf=0.2, device="cpu").predict(img)
    _assert_same_detections(have, want, 96)


def test_dynamic_export_runs_other_sizes_and_batches(tmp_path: Path) -> None:
    model = _calibrated("s", 2)
    pt = save_checkpoint(tmp_path / "s.pt", model, names=NAMES, imgsz=64, half=False)
    result = export_detector_onnx(pt, tmp_path / "s.onnx", imgsz=64, dynamic=True)
    assert result.input_shape == ("batch", 3, "height", "width") and result.output_shape[2] == 7
    assert result.diffs["scores"] < 1e-4 and result.diffs["boxes_rel"] < 1e-4
    images = [_image(90, 120, 1), _image(128, 80, 2), _image(60, 60, 3)]  # non-square, traced at 64, run at 128
    want = Detector(pt, imgsz=128, conf=0.2, device="cpu").predict(images, batch_size=3)
    have = Detector(result.path, imgsz=128, conf=0.2, device="cpu").predict(images, batch_size=3)
    for got, ref in zip(have, want, strict=True):
        _assert_same_detections(got, ref, 128)


def test_fixed_export_refuses_another_imgsz_and_pads_other_shapes(fixed_onnx: Path) -> None:
    with pytest.raises(ConfigError, match=r"fixed 96x96 input, got imgsz 128 \(use --imgsz 96"):
        Detector(fixed_onnx, imgsz=128, device="cpu")
    with pytest.raises(ConfigError, match="compile"):
        Detector(fixed_onnx, imgsz=96, device="cpu", compile=True)
    det = Detector(fixed_onnx, imgsz=96, conf=0.01, device="cpu")
    # a 4:3 image letterboxes to 96x64 (padded to the exported 96x96), and a batch of 3 meets a fixed batch of 1
    results = det.predict([_image(60, 80), _image(30, 40, 1), _image(96, 96)], batch_size=3)
    assert [r.image_shape for r in results] == [(60, 80), (30, 40), (96, 96)]
    for r in results:
        assert len(r) > 0 and (r.xyxy >= 0).all()
        assert (r.xyxy[:, [0, 2]] <= r.image_shape[1]).all() and (r.xyxy[:, [1, 3]] <= r.image_shape[0]).all()


def test_export_is_deterministic(ckpt: Path, fixed_onnx: Path, tmp_path: Path) -> None:
    again = export_detector_onnx(ckpt, tmp_path / "again.onnx", imgsz=96).path
    assert again.read_bytes() == fixed_onnx.read_bytes()


def test_cli_export_then_detect_with_onnx(ckpt: Path, tmp_path: Path) -> None:
    src = tmp_path / "imgs"
    src.mkdir()
    for i in range(2):
        cv2.imwrite(str(src / f"im{i}.png"), _image(64, 64, i))
    model_file = tmp_path / "m.onnx"
    runner = CliRunner()
    r = runner.invoke(app, ["export", "--weights", str(ckpt), "--format", "onnx", "--imgsz", "64",
                            "--out", str(model_file)])
    assert r.exit_code == 0, r.output
    assert model_file.is_file() and "[1, 3, 64, 64]" in r.output and "scores" in r.output
    rows = {}
    for name, weights in (("pt", ckpt), ("onnx", model_file)):
        r = runner.invoke(app, ["detect", str(src), "--weights", str(weights), "--imgsz", "64", "--conf", "0.2",
                                "--device", "cpu", "--out", str(tmp_path / name), "--save-json", "--nosave"])
        assert r.exit_code == 0, r.output
        rows[name] = json.loads((tmp_path / name / "predictions.json").read_text())
    assert len(rows["onnx"]) == len(rows["pt"]) > 0
    for a, b in zip(rows["onnx"], rows["pt"], strict=True):
        assert a["image_id"] == b["image_id"] and a["category_id"] == b["category_id"]
        np.testing.assert_allclose(a["bbox"], b["bbox"], atol=0.01)
        assert abs(a["score"] - b["score"]) <= 1e-4

    r = runner.invoke(app, ["detect", str(src), "--weights", str(model_file), "--out", str(tmp_path / "o2")])
    assert r.exit_code == 2 and "--imgsz 64" in r.output and len(r.output.strip().splitlines()) == 1
    assert not (tmp_path / "o2").exists()


def test_eval_map_scores_a_dynamic_onnx_like_its_checkpoint(ckpt: Path, tmp_path: Path) -> None:
    """eval --map batches val.py's rect shapes (up to imgsz + 32): a --dynamic export runs them."""
    root = tmp_path / "ds"
    for i in range(3):
        (root / "images" / "val").mkdir(parents=True, exist_ok=True)
        (root / "labels" / "val").mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(root / "images" / "val" / f"{i:06d}.png"), _image(64, 96, i))
        (root / "labels" / "val" / f"{i:06d}.txt").write_text("0 0.375 0.375 0.25 0.25\n")
    (root / "data.yaml").write_text(f"path: {root}\nval: images/val\nnames: [rotor, blade]\n")
    model_file = export_detector_onnx(ckpt, tmp_path / "dyn.onnx", imgsz=96, dynamic=True).path
    saved = {}
    for name, weights in (("pt", ckpt), ("onnx", model_file)):
        r = CliRunner().invoke(app, ["eval", "--map", "--data", str(root / "data.yaml"), "--weights", str(weights),
                                     "--imgsz", "96", "--conf", "0.2", "--device", "cpu", "--batch", "2",
                                     "--save-predictions", str(tmp_path / f"{name}.json")])
        assert r.exit_code == 0, r.output
        saved[name] = json.loads((tmp_path / f"{name}.json").read_text())
    assert len(saved["onnx"]) == len(saved["pt"]) > 0
    for a, b in zip(saved["onnx"], saved["pt"], strict=True):
        assert a["image_id"] == b["image_id"] and a["category_id"] == b["category_id"]
        np.testing.assert_allclose(a["bbox"], b["bbox"], atol=0.01)
        assert abs(a["score"] - b["score"]) <= 1e-4


def test_cli_export_bad_input_is_one_line(ckpt: Path, fixed_onnx: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    cases = [
        (["export", "--format", "onnx"], "exactly one of --weights"),
        (["export", "--weights", str(ckpt), "--policy", str(tmp_path / "m.zip")], "exactly one"),
        (["export", "--weights", str(ckpt), "--out", str(tmp_path / "m.pt")], "ending in .onnx"),
        (["export", "--weights", str(ckpt), "--opset", "99", "--out", str(tmp_path / "m.onnx")], "opset"),
        (["export", "--weights", str(tmp_path / "missing.pt"), "--out", str(tmp_path / "m.onnx")], "missing.pt"),
        (["export", "--weights", str(ckpt), "--imgsz", "16", "--out", str(tmp_path / "m.onnx")], "imgsz"),
        (["export", "--weights", str(ckpt), "--out", str(ckpt / "m.onnx")], "is a file"),
    ]
    for args, expected in cases:
        r = runner.invoke(app, args)
        assert r.exit_code == 2, (args, r.output)
        assert expected in r.output and len(r.output.strip().splitlines()) == 1, (args, r.output)
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # nothing written

    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"\x08\x07not a protobuf model")
    img = tmp_path / "a.png"
    cv2.imwrite(str(img), _image(32, 32))
    for weights, expected in ((bad, "not a readable ONNX model"), (tmp_path / "none.onnx", "not found")):
        r = runner.invoke(app, ["detect", str(img), "--weights", str(weights), "--imgsz", "96",
                                "--out", str(tmp_path / "o")])
        assert r.exit_code == 2 and expected in r.output and len(r.output.strip().splitlines()) == 1, r.output


def test_missing_onnx_packages_give_the_install_hint(ckpt: Path, fixed_onnx: Path, tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # import fails as if not installed
    monkeypatch.setitem(sys.modules, "onnx", None)
    img = tmp_path / "a.png"
    cv2.imwrite(str(img), _image(32, 32))
    runner = CliRunner()
    for args in (["export", "--weights", str(ckpt), "--out", str(tmp_path / "m.onnx")],
                 ["detect", str(img), "--weights", str(fixed_onnx), "--imgsz", "96", "--out", str(tmp_path / "o")]):
        r = runner.invoke(app, args)
        assert r.exit_code == 2 and "install wtkit[onnx]" in r.output, r.output
        assert len(r.output.strip().splitlines()) == 1
    with pytest.raises(WeightsError, match=r"install wtkit\[onnx\]"):
        Detector(fixed_onnx, imgsz=96)


def test_onnxruntime_is_not_imported_with_wtkit() -> None:
    code = ("import sys, wtkit.cli, wtkit.detect.infer, wtkit.detect.export, wtkit.rl.export; "
            "print(sorted(m for m in ('onnx', 'onnxruntime') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert out.stdout.strip() == "[]"


def test_yolov5_style_metadata_is_read_without_eval(fixed_onnx: Path, tmp_path: Path) -> None:
    """A genuine YOLOv5 export stores names as a Python dict literal and nothing else of ours."""
    proto = onnx.load(str(fixed_onnx))
    del proto.metadata_props[:]
    for key, value in (("stride", "32"), ("names", "{0: 'rotor', 1: 'blade'}")):
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    path = tmp_path / "yolov5.onnx"
    onnx.save(proto, str(path))
    assert Detector(path, imgsz=96, device="cpu").names == ("rotor", "blade")
    entry = proto.metadata_props[1]
    marker = tmp_path / "payload-ran"
    entry.value = f"__import__('os').mkdir({str(marker)!r})"
    onnx.save(proto, str(path))
    assert Detector(path, imgsz=96, device="cpu").names == ("0", "1")  # not evaluated: default names
    assert not marker.exists()


# ----------------------------------------------------------------------------- policy export


@pytest.fixture(scope="module")
def dqn_zip(tmp_path_factory: pytest.TempPathFactory):
    gymnasium = pytest.importorskip("gymnasium")
    from gymnasium import spaces
    from stable_baselines3 import DQN

    from wtkit.rl.observation import OBS_DIM

    class Dummy(gymnasium.Env):
        observation_space = spaces.Box(-1.0, 1.0, (OBS_DIM,), dtype=np.float32)
        action_space = spaces.Discrete(7)

        def reset(self, seed=None, options=None):
            super().reset(seed=seed)
            return np.zeros(OBS_DIM, np.float32), {}

        def step(self, action):
            return np.zeros(OBS_DIM, np.float32), 0.0, True, False, {}

    model = DQN("MlpPolicy", Dummy(), policy_kwargs={"net_arch": [32, 16]}, seed=0, buffer_size=64, device="cpu")
    run = tmp_path_factory.mktemp("run")
    model.save(run / "model.zip")
    env_config = {"env_id": "wtkit/TurbineInspection-v0", "perception": "oracle", "constant_obs": False,
                  "env_config": {"actions": "translate", "max_steps": 30}}
    (run / "env_config.json").write_text(json.dumps(env_config))
    return run / "model.zip", model


def test_policy_export_matches_the_q_network(dqn_zip) -> None:
    from wtkit.rl.export import export_policy_onnx
    from wtkit.rl.observation import OBS_DIM

    path, model = dqn_zip
    result = export_policy_onnx(path)
    assert result.path == path.with_suffix(".onnx") and result.path.is_file()
    session = ort.InferenceSession(str(result.path), providers=["CPUExecutionProvider"])
    obs = np.random.default_rng(3).uniform(-1, 1, (5, OBS_DIM)).astype(np.float32)
    got = session.run(["q_values"], {"obs": obs})[0]
    with torch.no_grad():
        ref = model.q_net(torch.from_numpy(obs)).numpy()
    assert got.shape == (5, 7)
    np.testing.assert_allclose(got, ref, atol=1e-5)
    assert (got.argmax(1) == np.array([model.predict(o, deterministic=True)[0] for o in obs])).all()
    meta = {p.key: json.loads(p.value) for p in onnx.load(str(result.path)).metadata_props
            if p.key not in ("format", "format_version", "input", "output", "wtkit_version")}
    assert meta["observation_space"]["shape"] == [OBS_DIM] and meta["observation_space"]["low"] == -1.0
    assert meta["observation_space"]["high"] == 1.0 and meta["observation_space"]["fields"][0] == "detected"
    assert meta["action_space"]["n"] == 7 and meta["action_space"]["names"][0] == "+x"  # the run's action set
    assert meta["net_arch"] == [32, 16] and meta["constant_obs"] is False and meta["perception"] == "oracle"
    # the policy export is not detector weights
    with pytest.raises(WeightsError, match="DQN policy export"):
        Detector(result.path, imgsz=96)


def test_cli_policy_export_and_refused_pickles(dqn_zip, tmp_path: Path) -> None:
    import io
    import zipfile

    path, _ = dqn_zip
    out = tmp_path / "q.onnx"
    r = CliRunner().invoke(app, ["export", "--policy", str(path), "--out", str(out)])
    assert r.exit_code == 0 and out.is_file() and "q_values" in r.output, r.output

    marker = tmp_path / "payload-ran"

    class Payload:
        def __reduce__(self):
            return (os.mkdir, (str(marker),))

    buf = io.BytesIO()
    torch.save({"q_net.q_net.0.weight": Payload()}, buf)
    evil = tmp_path / "evil.zip"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(evil, "w") as dst:
        for item in src.namelist():
            dst.writestr(item, buf.getvalue() if item == "policy.pth" else src.read(item))
    r = CliRunner().invoke(app, ["export", "--policy", str(evil), "--out", str(tmp_path / "evil.onnx")])
    assert r.exit_code == 2 and "policy.pth" in r.output and len(r.output.strip().splitlines()) == 1, r.output
    assert not marker.exists() and not (tmp_path / "evil.onnx").exists()
    r = CliRunner().invoke(app, ["export", "--policy", str(tmp_path / "none.zip")])
    assert r.exit_code == 2 and "not found" in r.output


def test_environment_flies_with_an_onnx_detector(tmp_path: Path) -> None:
    """The yolo-perception env takes an .onnx as its weights; its observations match the .pt's."""
    import gymnasium

    import wtkit.rl  # noqa: F401  (registers the env)

    ckpt = save_checkpoint(tmp_path / "env.pt", _calibrated("n", 2, head_scale=0.2), names=NAMES, imgsz=160,
                           half=False)
    model_file = export_detector_onnx(ckpt, tmp_path / "env.onnx", imgsz=160, dynamic=True).path
    config = {"width": 160, "height": 120, "depth_width": 80, "depth_height": 60, "detector_imgsz": 160,
              "detector_conf": 0.05, "track_conf": 0.05, "track_target": False, "start_tries": 2}
    envs = (  # the same scene, seeded, seen by either backend
        gymnasium.make("wtkit/TurbineInspection-v0", perception="yolo", weights=model_file, config=config),
        gymnasium.make("wtkit/TurbineInspection-v0", perception="yolo", config=config,
                       detector=Detector(ckpt, imgsz=160, conf=0.05, device="cpu")),
    )
    observations = []
    for env in envs:
        obs, _ = env.reset(seed=0)
        observations.append(np.stack([obs, env.step(6)[0]]))
        env.close()
    assert [type(env.unwrapped.detector.model).__name__ for env in envs] == ["OnnxYOLOv5", "YOLOv5"]
    assert observations[0].shape == (2, env.observation_space.shape[0])
    assert observations[1][:, 0].any()  # the detector saw a box, so the comparison means something
    np.testing.assert_allclose(observations[0], observations[1], atol=1e-4)


# ----------------------------------------------------------------------------- int8 quantisation


def _calib_folder(root: Path, n: int = 6, shape: tuple[int, int] = (96, 96)) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        cv2.imwrite(str(root / f"c{i}.png"), _image(*shape, seed=10 + i))
    return root


def test_int8_quantisation_keeps_the_head_float_and_tracks_float32(fixed_onnx: Path, tmp_path: Path) -> None:
    from wtkit.detect.quantize import QUANTIZATION, quantize_detector_onnx

    calib = sorted(_calib_folder(tmp_path / "calib").iterdir())
    result = quantize_detector_onnx(fixed_onnx, calib, tmp_path / "q.onnx")
    assert result.path.is_file() and result.calibration_images == len(calib)
    assert result.bytes < 0.5 * fixed_onnx.stat().st_size  # int8 weights
    model = onnx.load(str(result.path))
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["quantization"] == QUANTIZATION and meta["format"] == "wtkit-yolov5-onnx"
    ops = [n.op_type for n in model.graph.node]
    assert ops.count("QuantizeLinear") > 20 and ops.count("DequantizeLinear") > 20
    # walking back from the output to the last convolutions meets no (de)quantisation: the head is float32,
    # down to the head convolutions' float weights; only their inputs come dequantised from the neck
    producer = {o: n for n in model.graph.node for o in n.output}
    floats = {t.name for t in model.graph.initializer if t.data_type == onnx.TensorProto.FLOAT}
    stack, seen, convs = ["output0"], set(), 0
    while stack:
        node = producer.get(stack.pop())
        if node is None or node.name in seen:
            continue
        seen.add(node.name)
        assert node.op_type not in ("QuantizeLinear", "DequantizeLinear"), node.name
        if node.op_type == "Conv":
            convs += 1
            assert node.input[1] in floats and producer[node.input[0]].op_type == "DequantizeLinear"
        else:
            stack.extend(node.input)
    assert convs == 3 and len(seen) > 10

    # raw outputs follow the float32 model's on held-out images
    sess = {k: ort.InferenceSession(str(p)) for k, p in (("fp32", fixed_onnx), ("int8", result.path))}
    for seed in (0, 1):
        x = (np.ascontiguousarray(_image(96, 96, seed).transpose(2, 0, 1)[None]) / 255.0).astype(np.float32)
        a, b = (sess[k].run(None, {"images": x})[0][0] for k in ("fp32", "int8"))
        sa, sb = a[:, 4:5] * a[:, 5:], b[:, 4:5] * b[:, 5:]
        assert np.corrcoef(sa.ravel(), sb.ravel())[0, 1] > 0.9
        assert np.median(np.abs(a[:, :2] - b[:, :2])) < 2.0  # box centres, pixels of a 96-px input
    assert set(result.diffs) == {"scores_max", "scores_mean", "boxes_px_mean"}

    again = quantize_detector_onnx(fixed_onnx, calib, tmp_path / "q2.onnx")
    assert again.path.read_bytes() == result.path.read_bytes()  # same calibration, same bytes

    det = Detector(result.path, imgsz=96, conf=0.01)
    assert list(det.names) == NAMES
    assert det.predict(_image(96, 96, 3))[0].xyxy.shape[1] == 4


def test_cli_export_int8_then_detect_and_refusals(ckpt: Path, fixed_onnx: Path, tmp_path: Path) -> None:
    calib = _calib_folder(tmp_path / "calib", n=4, shape=(64, 96))
    runner = CliRunner()
    out = tmp_path / "m.int8.onnx"
    r = runner.invoke(app, ["export", "--weights", str(ckpt), "--imgsz", "96", "--dynamic", "--int8",
                            "--calib", str(calib), "--calib-images", "3", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert out.is_file() and "calibrated on 3 images" in r.output and "eval --map" in r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["calib", "m.int8.onnx"]  # the float32 file was temporary
    r = runner.invoke(app, ["detect", str(calib), "--weights", str(out), "--imgsz", "96", "--device", "cpu",
                            "--out", str(tmp_path / "pred"), "--save-json", "--nosave"])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "pred" / "predictions.json").is_file()

    cases = [
        (["export", "--weights", str(ckpt), "--int8", "--out", str(tmp_path / "a.onnx")], "--calib"),
        (["export", "--weights", str(ckpt), "--calib", str(calib), "--out", str(tmp_path / "a.onnx")],
         "without --int8"),
        (["export", "--policy", str(tmp_path / "p.zip"), "--int8", "--calib", str(calib)], "not a policy"),
        (["export", "--weights", str(ckpt), "--int8", "--calib", str(tmp_path / "none*.png"),
          "--out", str(tmp_path / "a.onnx")], "calib:"),
        (["export", "--weights", str(ckpt), "--int8", "--calib", str(calib), "--calib-images", "0",
          "--out", str(tmp_path / "a.onnx")], "calib_images"),
    ]
    for args, expected in cases:
        r = runner.invoke(app, args)
        assert r.exit_code == 2, (args, r.output)
        assert expected in r.output and len(r.output.strip().splitlines()) == 1, (args, r.output)
    assert not (tmp_path / "a.onnx").exists()

    from wtkit.detect.quantize import quantize_detector_onnx

    with pytest.raises(WeightsError, match="already quantised"):
        quantize_detector_onnx(out, sorted(calib.iterdir()), tmp_path / "b.onnx")
    with pytest.raises(WeightsError, match="not a wtkit detector export"):
        onnx.save(onnx.helper.make_model(onnx.helper.make_graph([], "g", [], [])), str(tmp_path / "x.onnx"))
        quantize_detector_onnx(tmp_path / "x.onnx", sorted(calib.iterdir()), tmp_path / "b.onnx")
    assert not (tmp_path / "b.onnx").exists()
