"""Detector training end to end on a tiny rendered dataset: freezing, resume, non-finite loss, DDP,
configuration and bad-input errors."""

from __future__ import annotations

import dataclasses
import math
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from typer.testing import CliRunner

from wtkit.cli import app
from wtkit.data.genconfig import load_gen_config
from wtkit.data.generate import generate_dataset
from wtkit.data.yolo import list_images, load_data_yaml
from wtkit.detect.model import YOLOv5
from wtkit.detect.weights import load_checkpoint, save_checkpoint
from wtkit.errors import ConfigError
from wtkit.training import engine as train_mod
from wtkit.training.config import TrainConfig
from wtkit.training.dataset import YoloDataset, make_loader
from wtkit.training.engine import NonFiniteLossError, TrainProgress, _Trainer
from wtkit.training.engine import train as train_detector
from wtkit.training.hyp import Hyp
from wtkit.training.loss import YoloLoss
from wtkit.training.validate import validate


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    """8 rendered 160x120 images of one turbine each (rotor 50-150 px); train and val are the same images."""
    root = tmp_path_factory.mktemp("tiny")
    gen = root / "gen.yaml"
    gen.write_text(
        "num_images: 8\nseed: 3\nresolution: [160, 120]\nsplits: [1.0, 0.0, 0.0]\n"
        "scene:\n  camera: {rotor_px: [50.0, 150.0]}\n  distractors: {count: [0, 0], occluder_prob: 0.0}\n"
    )
    generate_dataset(load_gen_config(gen), root / "ds", workers=1)
    data = root / "data.yaml"
    data.write_text(f"path: {root / 'ds'}\ntrain: images/train\nval: images/train\nnames: [rotor, blade, tower]\n")
    return data


@pytest.fixture()
def one_thread():
    """Training tests use one thread: stable timing on a shared 2-core machine."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _cfg(data: Path, tmp_path: Path, **kw) -> TrainConfig:
    base = dict(data=str(data), weights="scratch", cfg="yolov5n", epochs=2, imgsz=160, batch=4, freeze=0,
                device="cpu", workers=0, project=str(tmp_path / "runs"), name="t", plots=False, tensorboard=False)
    base.update(kw)
    return TrainConfig(**base)


def test_freeze_keeps_backbone_bit_identical_and_trains_the_head(tiny, tmp_path, one_thread):
    hyp = tmp_path / "hyp.yaml"
    hyp.write_text("warmup_epochs: 0\n")  # full learning rate from the first step
    trainer = _Trainer(_cfg(tiny, tmp_path, cfg="yolov5s", freeze=10, epochs=1, hyp=str(hyp)), None)
    model = trainer.model
    assert len(trainer.frozen) == 99  # conv weights + BN gamma/beta of layers 0-9 (YOLOv5s)
    assert sum(p.numel() for p in model.parameters() if not p.requires_grad) == 4_171_456
    before = {k: v.clone() for k, v in model.state_dict().items()}
    grad_seen = {}
    hooks = [model.model[i].register_forward_hook(lambda m, a, out, i=i: grad_seen.__setitem__(i, out.requires_grad))
             for i in (4, 6, 9, 10)]
    trainer.train_one_epoch(0)
    for h in hooks:
        h.remove()
    assert grad_seen == {4: False, 6: False, 9: False, 10: True}  # no autograd graph in the frozen part
    bn = [m for n, m in model.named_modules() if isinstance(m, torch.nn.BatchNorm2d)]
    assert not model.model[0].bn.training and model.model[10].bn.training and len(bn) > 0
    after = model.state_dict()
    frozen_keys = [k for k in after if int(k.split(".")[1]) < 10]
    head_keys = [k for k in after if int(k.split(".")[1]) >= 10 and after[k].is_floating_point()
                 and not k.endswith("anchors")]
    assert any(k.endswith("running_var") for k in frozen_keys)
    assert all(torch.equal(before[k], after[k]) for k in frozen_keys)
    unchanged = [k for k in head_keys if torch.equal(before[k], after[k])]
    assert unchanged == []
    ema = trainer.ema.state_dict()
    assert all(torch.equal(before[k], ema[k]) for k in frozen_keys)


def test_resume_after_kill_matches_uninterrupted_run(tiny, tmp_path, one_thread):
    common = dict(epochs=3, close_mosaic=1, seed=7)
    full = train_detector(_cfg(tiny, tmp_path, name="full", **common))

    class Killed(Exception):
        pass

    def kill_after_epoch_2(p: TrainProgress) -> None:
        if p.phase == "epoch" and p.epoch == 2:
            raise Killed  # as if kill -9 hit right after epoch 2's checkpoint was written

    with pytest.raises(Killed):
        train_detector(_cfg(tiny, tmp_path, name="cut", **common), progress=kill_after_epoch_2)
    last = tmp_path / "runs" / "cut" / "weights" / "last.pt"
    assert load_checkpoint(last)["epoch"] == 2 and "train_state" in load_checkpoint(last)
    resumed = train_detector(_cfg(tiny, tmp_path, resume=str(last)))
    assert resumed.run_dir == last.parent.parent.resolve() and resumed.epochs_completed == 3
    a, b = load_checkpoint(full.last)["model"], load_checkpoint(resumed.last)["model"]
    assert a.keys() == b.keys()
    for k in a:
        assert torch.allclose(a[k].float(), b[k].float(), rtol=1e-3, atol=1e-4), k
    rows_a = (full.run_dir / "results.csv").read_text().splitlines()
    rows_b = (resumed.run_dir / "results.csv").read_text().splitlines()
    assert len(rows_b) == 4 and [r.split(",")[:4] for r in rows_a] == [r.split(",")[:4] for r in rows_b]
    with pytest.raises(ConfigError, match="holds no training state"):
        train_detector(_cfg(tiny, tmp_path, resume=str(last)))


def test_resume_with_a_new_epoch_count(tiny, tmp_path, one_thread):
    def stop_after_1(p: TrainProgress) -> None:
        if p.phase == "epoch":
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_detector(_cfg(tiny, tmp_path, name="grow", epochs=1, close_mosaic=0), progress=stop_after_1)
    last = tmp_path / "runs" / "grow" / "weights" / "last.pt"
    with pytest.raises(ConfigError, match=r"already completed 1 of 1 epochs \(pass a larger --epochs to train on\)"):
        train_detector(_cfg(tiny, tmp_path, resume=str(last)))
    result = train_detector(_cfg(tiny, tmp_path, resume=str(last)), resume_epochs=2)
    assert result.epochs_completed == 2 and len(result.history) == 2
    assert load_checkpoint(result.last)["args"]["epochs"] == 2


def test_non_finite_loss_stops_and_keeps_last_checkpoint(tiny, tmp_path, monkeypatch, one_thread):
    real = train_mod.YoloLoss.__call__
    calls = {"n": 0}

    def poisoned(self, preds, targets):
        calls["n"] += 1
        loss, items = real(self, preds, targets)
        return (loss * float("nan"), items) if calls["n"] > 2 else (loss, items)  # 2 batches per epoch

    monkeypatch.setattr(train_mod.YoloLoss, "__call__", poisoned)
    with pytest.raises(NonFiniteLossError) as exc:
        train_detector(_cfg(tiny, tmp_path, epochs=3, name="nan"))
    last = tmp_path / "runs" / "nan" / "weights" / "last.pt"
    assert str(exc.value) == (
        f"non-finite training loss (nan) at epoch 2, batch 1: training stopped; the last good checkpoint is {last} "
        "(try a lower lr0 in --hyp)"
    )
    ckpt = load_checkpoint(last)
    assert ckpt["epoch"] == 1 and all(torch.isfinite(v.float()).all() for v in ckpt["model"].values())


def test_overfit_eight_images(tiny, one_thread):
    """250 steps on one batch of 8 images at 160 px: the loss falls by more than half and the
    model then finds the turbines in those images."""
    spec = load_data_yaml(tiny)
    images = list_images(spec, "train")
    no_aug = dataclasses.replace(Hyp(), mosaic=0.0, scale=0.0, translate=0.0, fliplr=0.0, hsv_h=0.0, hsv_s=0.0,
                                 hsv_v=0.0, blur=0.0, median_blur=0.0, to_gray=0.0, clahe=0.0)
    train_ds = YoloDataset(images, 3, 160, no_aug, augment=True, workers=1)
    x, targets, _ = next(iter(make_loader(train_ds, 8, 0)))
    x = x.float() / 255
    torch.manual_seed(0)
    model = YOLOv5("n", nc=3, names=list(spec.names)).train()
    loss_fn = YoloLoss(model.anchors, 3, no_aug, imgsz=160)
    steps = 250
    opt = torch.optim.Adam(model.parameters(), lr=0.01)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda i: 0.05 + 0.95 * (1 + math.cos(math.pi * i / steps)) / 2)
    losses = []
    for _ in range(steps):
        loss, _items = loss_fn(model(x), targets)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        losses.append(loss.item())
    assert sum(losses[-10:]) / 10 < 0.5 * losses[0]
    val_ds = YoloDataset(images, 3, 160, augment=False, rect=True, batch_size=8, workers=1)
    out = validate(model, make_loader(val_ds, 8, 0), spec.names, torch.device("cpu"))
    assert out.result.images == 8 and out.result.instances == int(targets.shape[0])
    assert out.metrics["map50"] >= 0.9, out.result.to_json()["yolo"]


def test_validation_of_folders_with_repeating_stems(tiny, tmp_path, one_thread):
    """Two datasets numbered alike (two gen-data runs) in one split: validation scores all images once."""
    import shutil

    spec = load_data_yaml(tiny)
    shutil.copytree(spec.root, tmp_path / "copy")
    data = tmp_path / "mixed.yaml"
    data.write_text(f"path: {tmp_path}\ntrain: [{spec.root}/images/train, copy/images/train]\n"
                    f"val: [{spec.root}/images/train, copy/images/train]\nnames: [rotor, blade, tower]\n")
    mixed = load_data_yaml(data)
    images = list_images(mixed, "val")
    assert len(images) == 16 and len({p.stem for p in images}) == 8
    val_ds = YoloDataset(images, 3, 160, augment=False, rect=True, batch_size=8, workers=1)
    torch.manual_seed(0)
    model = YOLOv5("n", nc=3, names=list(mixed.names))
    out = validate(model, make_loader(val_ds, 8, 0), mixed.names, torch.device("cpu"))
    single = YoloDataset(list_images(spec, "train"), 3, 160, augment=False, rect=True, batch_size=8, workers=1)
    assert out.result.images == 16 and out.result.instances == 2 * sum(len(lb) for lb in single.labels)
    # one epoch of training on the mixed split validates without error and writes its row
    train_detector(_cfg(data, tmp_path, epochs=1))
    rows = (tmp_path / "runs" / "t" / "results.csv").read_text().strip().splitlines()
    assert len(rows) == 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_ddp_two_cpu_processes(tiny, tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_addr", "127.0.0.1",
           "--master_port", str(_free_port()), "-m", "wtkit.cli", "train-detector", "--data", str(tiny),
           "--weights", "scratch", "--cfg", "yolov5n", "--epochs", "1", "--imgsz", "160", "--batch", "4",
           "--freeze", "10", "--workers", "0", "--device", "cpu", "--project", str(tmp_path / "runs"),
           "--name", "ddp", "--no-plots"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["ddp"]  # rank 0 alone made the run dir
    run = tmp_path / "runs" / "ddp"
    assert (run / "weights" / "best.pt").is_file() and (run / "weights" / "last.pt").is_file()
    assert len((run / "results.csv").read_text().splitlines()) == 2
    assert proc.stdout.count("train-detector:") == 1  # one summary, from rank 0
    ckpt = load_checkpoint(run / "weights" / "last.pt")
    assert ckpt["args"]["batch"] == 4 and ckpt["epoch"] == 1


def _run_cli(*args: str):
    return CliRunner().invoke(app, ["train-detector", *args])


def _line(result) -> str:
    return " ".join(result.output.split())


def test_bad_inputs_exit_2_with_one_clear_line(tiny, tmp_path):
    common = ["--epochs", "1", "--imgsz", "160", "--batch", "4", "--workers", "0", "--device", "cpu",
              "--project", str(tmp_path / "runs")]
    no_val = tmp_path / "noval.yaml"
    no_val.write_text(f"path: {tiny.parent / 'ds'}\ntrain: images/train\nnames: [rotor, blade, tower]\n")
    r = _run_cli("--data", str(no_val), "--weights", "scratch", *common)
    assert r.exit_code == 2 and _line(r) == f"error: {no_val}: missing key 'val'"

    empty = tmp_path / "empty.yaml"
    (tmp_path / "none").mkdir()
    empty.write_text(f"path: {tmp_path}\ntrain: none\nval: none\nnames: [a]\n")
    r = _run_cli("--data", str(empty), "--weights", "scratch", *common)
    assert r.exit_code == 2 and "empty.yaml: train: no images found in" in _line(r)

    model_yaml = tmp_path / "m.yaml"
    model_yaml.write_text("nc: 5\ndepth_multiple: 0.33\nwidth_multiple: 0.25\n")
    r = _run_cli("--data", str(tiny), "--weights", "scratch", "--cfg", str(model_yaml), *common)
    assert r.exit_code == 2
    assert _line(r) == f"error: --cfg {model_yaml}: nc 5 does not match the 3 classes of {tiny}"

    r = _run_cli("--data", str(tiny), "--weights", "scratch", "--cfg", "yolov5q", *common)
    assert _line(r) == "error: --cfg 'yolov5q': expected a model size (yolov5n/s/m/l/x) or a model YAML file"

    r = _run_cli("--data", str(tiny), "--weights", "yolov5q", *common)
    assert r.exit_code == 2 and _line(r).startswith("error: weights 'yolov5q': no such file, and not a hub name")

    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"\x80\x02garbage" * 100)
    r = _run_cli("--data", str(tiny), "--weights", str(corrupt), *common)
    assert r.exit_code == 2 and _line(r).startswith(f"error: {corrupt}") and len(r.output.strip().splitlines()) == 1

    r = _run_cli("--data", str(tiny), "--weights", "scratch", "--imgsz", "100", "--epochs", "1")
    assert r.exit_code == 2 and _line(r) == "error: imgsz: 100 is not a multiple of 32 (try 128)"

    r = _run_cli("--data", str(tiny), "--resume", "--project", str(tmp_path / "nothing"))
    assert r.exit_code == 2 and _line(r) == f"error: --resume: no {tmp_path / 'nothing'}/*/weights/last.pt to resume"
    assert not (tmp_path / "runs").exists()  # nothing was written by any failed run


def test_fine_tune_from_our_checkpoint_with_cli(tiny, tmp_path, one_thread):
    base = YOLOv5("n", nc=3, names=["rotor", "blade", "tower"])
    weights = tmp_path / "base.pt"
    save_checkpoint(weights, base, names=base.names, imgsz=160)
    r = _run_cli("--data", str(tiny), "--weights", str(weights), "--epochs", "1", "--imgsz", "160", "--batch", "8",
                 "--workers", "0", "--device", "cpu", "--project", str(tmp_path / "runs"), "--name", "ft")
    assert r.exit_code == 0, r.output
    run = tmp_path / "runs" / "ft"
    for name in ("config.yaml", "results.csv", "results.png", "labels.jpg", "train_batch0.jpg",
                 "val_batch0_pred.jpg", "weights/best.pt", "weights/last.pt"):
        assert (run / name).is_file(), name
    assert list(run.glob("events.out.tfevents.*"))
    ckpt = load_checkpoint(run / "weights" / "best.pt")
    assert ckpt["size"] == "n" and ckpt["names"] == ["rotor", "blade", "tower"] and "train_state" not in ckpt
    assert ckpt["args"]["freeze"] == 10 and ckpt["args"]["hyperparameters"]["lr0"] == 0.01
    assert all(v.dtype == torch.float16 for k, v in ckpt["model"].items() if k.endswith(".weight"))
    header = (run / "results.csv").read_text().splitlines()[0].split(",")
    assert header[:8] == ["epoch", "train/box_loss", "train/obj_loss", "train/cls_loss", "metrics/precision",
                          "metrics/recall", "metrics/mAP_0.5", "metrics/mAP_0.5:0.95"]
    r2 = _run_cli("--data", str(tiny), "--weights", str(weights), "--epochs", "1", "--imgsz", "160", "--batch", "8",
                  "--workers", "0", "--device", "cpu", "--project", str(tmp_path / "runs"), "--name", "ft",
                  "--no-plots")
    assert r2.exit_code == 0 and (tmp_path / "runs" / "ft2" / "weights" / "best.pt").is_file()
