"""Checkpoints: official pickle structure, refused pickles, our format, transfer, freeze, hub download."""

from __future__ import annotations

import builtins
import copy
import hashlib
import http.server
import importlib
import logging
import os
import pathlib
import pickle
import subprocess
import sys
import textwrap
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import torch

from wtkit.detect import freeze, load_checkpoint, load_model, pretrained, save_checkpoint, transfer_state_dict
from wtkit.detect import model as ours
from wtkit.detect.model import YOLOv5
from wtkit.errors import WeightsError

STAND_IN_COMMON = """
from torch import nn
class Conv(nn.Module): pass
class C3(nn.Module): pass
class Bottleneck(nn.Module): pass
class SPPF(nn.Module): pass
class Concat(nn.Module): pass
"""
STAND_IN_YOLO = """
from torch import nn
class Detect(nn.Module): pass
class DetectionModel(nn.Module): pass
"""


def _write_official_checkpoint(
    tmp_path: Path, model: YOLOv5, names: dict[int, str], path: Path, stripped: bool = True
) -> None:
    """Pickle ``model`` with the official class names, as a train.py checkpoint (stripped or per-epoch).

    Stand-in ``models.yolo``/``models.common`` modules are written to ``tmp_path``, importable only
    while saving; they are removed from ``sys.path``/``sys.modules`` before anything is loaded.
    """
    pkg = tmp_path / "reference_pkg" / "models"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "common.py").write_text(textwrap.dedent(STAND_IN_COMMON))
    (pkg / "yolo.py").write_text(textwrap.dedent(STAND_IN_YOLO))
    sys.path.insert(0, str(pkg.parent))
    try:
        common = importlib.import_module("models.common")
        yolo = importlib.import_module("models.yolo")
        classes = {
            ours.Conv: common.Conv, ours.C3: common.C3, ours.Bottleneck: common.Bottleneck,
            ours.SPPF: common.SPPF, ours.Concat: common.Concat, ours.Detect: yolo.Detect,
        }
        layers = copy.deepcopy(model.model)
        for i, layer in enumerate(layers):
            layer.i, layer.f, layer.np = i, -1, sum(p.numel() for p in layer.parameters())
        for module in layers.modules():
            if type(module) in classes:
                module.__class__ = classes[type(module)]
        net = yolo.DetectionModel()
        net.model = torch.nn.Sequential(*layers)
        net.names, net.nc, net.stride = names, len(names), torch.tensor([8.0, 16.0, 32.0])
        net.yaml = {"nc": len(names), "depth_multiple": 0.33, "width_multiple": 0.25}
        opt = {"evolve_population": pathlib.PosixPath("data/hyps"), "hyp": {"lr0": 0.01}}
        if stripped:
            ckpt = {"epoch": -1, "best_fitness": None, "model": net.half(), "ema": None, "updates": None,
                    "optimizer": None, "opt": opt, "date": "2023-01-01"}
        else:  # per-epoch file: the EMA is what gets loaded; numpy and optimizer state ride along
            trained = copy.deepcopy(net).train()
            with torch.no_grad():
                for p in trained.parameters():
                    p.add_(1.0)
            ckpt = {"epoch": 3, "best_fitness": np.array([0.25]), "model": trained.half(), "ema": net.half(),
                    "updates": 12, "optimizer": torch.optim.SGD(net.parameters(), lr=0.1).state_dict(), "opt": opt,
                    "git": {"commit": "abc"}, "date": "2023-01-01"}
        torch.save(ckpt, path)
    finally:
        sys.path.remove(str(pkg.parent))
        for name in [m for m in sys.modules if m == "models" or m.startswith("models.")]:
            del sys.modules[name]


@pytest.mark.parametrize("stripped", [True, False])
def test_official_pickle_structure_loads_and_matches(tmp_path: Path, stripped: bool) -> None:
    torch.manual_seed(0)
    model = YOLOv5("n", nc=3).eval()
    path = tmp_path / "official.pt"
    _write_official_checkpoint(tmp_path, model, {0: "rotor", 1: "blade", 2: "tower"}, path, stripped)
    assert "models" not in sys.modules
    # the file really needs the reference's classes: plain weights_only loading refuses it
    assert "models.yolo.DetectionModel" in torch.serialization.get_unsafe_globals_in_checkpoint(str(path))
    with pytest.raises(pickle.UnpicklingError):
        torch.load(path, weights_only=True)

    ckpt = load_checkpoint(path)
    assert ckpt["format"] == "yolov5" and ckpt["size"] == "n" and ckpt["nc"] == 3
    assert ckpt["names"] == ["rotor", "blade", "tower"]
    assert list(ckpt["model"]) == list(model.state_dict())
    loaded = load_model(path)
    assert not loaded.training and not loaded.is_fused
    assert next(loaded.parameters()).dtype == torch.float32
    assert loaded.names == ["rotor", "blade", "tower"]
    x = torch.rand(1, 3, 64, 96)
    with torch.no_grad():
        expect = copy.deepcopy(model).half().float()(x)[0]  # the file stores float16 weights
        got = loaded(x)[0]
    torch.testing.assert_close(got, expect, rtol=0, atol=1e-5)
    assert "models" not in sys.modules  # nothing of the origin was imported


class _System:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


class _Eval:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (builtins.eval, (f"open({str(self.marker)!r}, 'w').close()",))


class _Popen:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (subprocess.Popen, (["touch", str(self.marker)],))


@pytest.mark.parametrize(
    ("payload", "global_name"), [(_System, "system"), (_Eval, "eval"), (_Popen, "subprocess.Popen")]
)
def test_malicious_pickle_is_refused_without_side_effect(tmp_path: Path, payload, global_name: str) -> None:
    marker = tmp_path / "marker"
    path = tmp_path / "evil.pt"
    torch.save({"model": payload(marker), "epoch": -1}, path)
    with pytest.raises(WeightsError, match=global_name) as info:
        load_checkpoint(path)
    assert "refusing" in str(info.value)
    with pytest.raises(WeightsError):
        load_model(path)
    assert not marker.exists()


def test_our_checkpoint_round_trip(tmp_path: Path) -> None:
    torch.manual_seed(1)
    model = YOLOv5("n", nc=2, names=["blade", "hub"])
    path = save_checkpoint(
        tmp_path / "best.pt", model, names=model.names, imgsz=320, args={"epochs": 3, "data": Path("d.yaml")},
        metrics={"map50": 0.5}, epoch=2, extra={"optimizer": {"lr": torch.tensor(0.01)}},
    )
    raw = torch.load(path, weights_only=True)
    assert raw["format"] == "wtkit-yolov5" and raw["nc"] == 2 and raw["imgsz"] == 320
    assert raw["args"] == {"epochs": 3, "data": "d.yaml"} and raw["metrics"] == {"map50": 0.5}
    assert list(raw["model"]) == list(model.state_dict())
    assert raw["model"]["model.0.conv.weight"].dtype == torch.float16
    assert raw["model"]["model.24.anchors"].dtype == torch.float32
    assert "optimizer" in raw
    loaded = load_model(path)
    assert loaded.names == ["blade", "hub"] and loaded.imgsz == 320 and loaded.size == "n"
    for key, value in copy.deepcopy(model).half().float().state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[key], value, rtol=0, atol=0, msg=key)


def test_transfer_when_nc_differs(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    torch.manual_seed(2)
    src = YOLOv5("n", nc=80)
    path = save_checkpoint(tmp_path / "coco.pt", src, names=[str(i) for i in range(80)], imgsz=640, half=False)
    with caplog.at_level(logging.INFO, logger="wtkit.detect.weights"):
        model = load_model(path, nc=2)
    assert model.nc == 2
    assert any("343 entries loaded, 6 skipped" in r.getMessage() for r in caplog.records)
    loaded, skipped = transfer_state_dict(YOLOv5("n", nc=2), src.state_dict())
    assert (loaded, skipped) == (343, 6)
    src_sd, new_sd = src.state_dict(), model.state_dict()
    changed = {k for k in new_sd if k not in src_sd or src_sd[k].shape != new_sd[k].shape}
    assert changed == {f"model.24.m.{i}.{p}" for i in range(3) for p in ("weight", "bias")}
    assert all(torch.equal(new_sd[k], src_sd[k]) for k in new_sd if k not in changed)


def test_freeze_backbone() -> None:
    model = YOLOv5("s", nc=2)
    frozen = freeze(model, 10)
    assert len(frozen) == 99
    assert sum(p.numel() for n, p in model.named_parameters() if not p.requires_grad) == 4_171_456
    assert all(n.split(".")[1] in {str(i) for i in range(10)} for n in frozen)
    only_one = freeze(model, [1])  # trailing dot: model.1. never matches model.10.
    assert only_one and all(n.startswith("model.1.") for n in only_one)
    assert model.model[10].conv.weight.requires_grad and model.model[0].conv.weight.requires_grad
    assert freeze(model, 0) == [] and all(p.requires_grad for p in model.parameters())


def test_unreadable_and_missing_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(WeightsError, match="bad.pt"):
        load_checkpoint(bad)
    with pytest.raises(WeightsError, match="not found"):
        load_checkpoint(tmp_path / "nope.pt")
    with pytest.raises(WeightsError, match="hub name 'yolov5s'"):
        load_model(str(tmp_path / "yolov5s.pt"))
    with pytest.raises(WeightsError, match="not a hub name"):
        load_model("yolov9000")


# ----------------------------------------------------------------------------- hub download


class _Server:
    """A local HTTP server on 127.0.0.1 serving in-memory files; ``cut`` sends only part of a body."""

    def __init__(self) -> None:
        self.files: dict[str, bytes] = {}
        self.cut: set[str] = set()
        self.hits = 0
        outer = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802
                outer.hits += 1
                body = outer.files.get(self.path)
                if body is None:
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body[: len(body) // 2] if self.path in outer.cut else body)
                self.close_connection = True

            def log_message(self, *args) -> None:
                pass

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def server() -> Iterator[_Server]:
    srv = _Server()
    yield srv
    srv.close()


@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, int]:
    torch.manual_seed(3)
    model = YOLOv5("n", nc=1, names=["turbine"])
    path = save_checkpoint(tmp_path_factory.mktemp("ck") / "tiny.pt", model, names=model.names, imgsz=64)
    return path.read_bytes(), model.num_params()


def _hub_spec(monkeypatch: pytest.MonkeyPatch, url: str, params: int, sha256: str | None) -> None:
    spec = pretrained.WeightsSpec(
        name="yolov5n", url=url, filename="yolov5n.pt", size="n", params=params, classes=1, sha256=sha256
    )
    monkeypatch.setitem(pretrained.HUB_WEIGHTS, "yolov5n", spec)


def _cache_files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []


def test_hub_download_into_torch_cache_then_offline_reuse(
    tmp_path: Path, server: _Server, tiny_ckpt: tuple[bytes, int], monkeypatch: pytest.MonkeyPatch
) -> None:
    data, params = tiny_ckpt
    server.files["/v7.0/yolov5n.pt"] = data
    _hub_spec(monkeypatch, f"{server.url}/v7.0/yolov5n.pt", params, hashlib.sha256(data).hexdigest()[:10])
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "torch"))
    monkeypatch.delenv(pretrained.WEIGHTS_DIR_ENV, raising=False)
    model = load_model("yolov5n")
    cache = tmp_path / "torch" / "hub" / "checkpoints"
    assert _cache_files(cache) == ["yolov5n.pt"]
    assert (cache / "yolov5n.pt").read_bytes() == data
    assert model.names == ["turbine"] and server.hits == 1
    server.close()  # offline from here on: the cached file is reused
    load_model("yolov5n")
    assert server.hits == 1


def test_hub_download_into_weights_dir_env(
    tmp_path: Path, server: _Server, tiny_ckpt: tuple[bytes, int], monkeypatch: pytest.MonkeyPatch
) -> None:
    data, params = tiny_ckpt
    server.files["/a/yolov5n.pt"] = data
    _hub_spec(monkeypatch, f"{server.url}/a/yolov5n.pt", params, None)
    monkeypatch.setenv(pretrained.WEIGHTS_DIR_ENV, str(tmp_path / "weights"))
    load_model("yolov5n")
    assert _cache_files(tmp_path / "weights") == ["yolov5n.pt"]
    # a URL spec goes to the same cache, named after the URL's file
    server.files["/b/custom.pt"] = data
    assert load_model(f"{server.url}/b/custom.pt").nc == 1
    assert _cache_files(tmp_path / "weights") == ["custom.pt", "yolov5n.pt"]


def test_hub_hash_mismatch_leaves_nothing(
    tmp_path: Path, server: _Server, tiny_ckpt: tuple[bytes, int], monkeypatch: pytest.MonkeyPatch
) -> None:
    data, params = tiny_ckpt
    server.files["/yolov5n.pt"] = data
    _hub_spec(monkeypatch, f"{server.url}/yolov5n.pt", params, "0123456789abcdef")
    with pytest.raises(WeightsError, match="sha256"):
        load_model("yolov5n", weights_dir=tmp_path / "cache")
    assert _cache_files(tmp_path / "cache") == []


@pytest.mark.parametrize("how", ["connection cut", "truncated file"])
def test_hub_truncated_download_leaves_nothing(
    tmp_path: Path, server: _Server, tiny_ckpt: tuple[bytes, int], monkeypatch: pytest.MonkeyPatch, how: str
) -> None:
    data, params = tiny_ckpt
    if how == "connection cut":
        server.files["/yolov5n.pt"] = data
        server.cut.add("/yolov5n.pt")
    else:
        server.files["/yolov5n.pt"] = data[: len(data) * 2 // 3]
    _hub_spec(monkeypatch, f"{server.url}/yolov5n.pt", params, None)
    with pytest.raises(WeightsError, match="nothing"):
        load_model("yolov5n", weights_dir=tmp_path / "cache")
    assert _cache_files(tmp_path / "cache") == []


def test_hub_offline_with_empty_cache_says_what_to_do(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    url = "http://127.0.0.1:9/v7.0/yolov5n.pt"  # discard port: nothing listens
    _hub_spec(monkeypatch, url, 1, None)
    with pytest.raises(WeightsError) as info:
        load_model("yolov5n", weights_dir=tmp_path / "cache")
    message = str(info.value)
    assert "\n" not in message and url in message
    assert str(tmp_path / "cache" / "yolov5n.pt") in message and "local checkpoint path" in message
    assert _cache_files(tmp_path / "cache") == []


def test_file_url(tmp_path: Path, tiny_ckpt: tuple[bytes, int]) -> None:
    src = tmp_path / "src" / "mine.pt"
    src.parent.mkdir()
    src.write_bytes(tiny_ckpt[0])
    model = load_model(src.as_uri(), weights_dir=tmp_path / "cache")
    assert model.nc == 1 and _cache_files(tmp_path / "cache") == ["mine.pt"]


def test_package_import_does_not_import_torch() -> None:
    code = "import sys, wtkit.detect; assert 'torch' not in sys.modules, 'torch imported'"
    subprocess.run([sys.executable, "-c", code], check=True)
