"""Optimiser groups, LR schedule, warmup, EMA and the hyperparameter file."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from torch import nn

from wtkit.detect.model import YOLOv5
from wtkit.detect.weights import freeze
from wtkit.errors import ConfigError
from wtkit.training.ema import ModelEMA
from wtkit.training.hyp import DEFAULT_HYP_PATH, Hyp, load_hyp
from wtkit.training.optim import (
    accumulate_steps,
    apply_warmup,
    build_optimizer,
    lr_lambda,
    warmup_iterations,
)

# YOLOv5 v7.0 data/hyps/hyp.scratch-low.yaml
REFERENCE_SCRATCH_LOW = {
    "lr0": 0.01, "lrf": 0.01, "momentum": 0.937, "weight_decay": 0.0005, "warmup_epochs": 3.0,
    "warmup_momentum": 0.8, "warmup_bias_lr": 0.1, "box": 0.05, "cls": 0.5, "cls_pw": 1.0, "obj": 1.0,
    "obj_pw": 1.0, "iou_t": 0.20, "anchor_t": 4.0, "fl_gamma": 0.0, "hsv_h": 0.015, "hsv_s": 0.7, "hsv_v": 0.4,
    "degrees": 0.0, "translate": 0.1, "scale": 0.5, "shear": 0.0, "perspective": 0.0, "flipud": 0.0,
    "fliplr": 0.5, "mosaic": 1.0, "mixup": 0.0, "copy_paste": 0.0,
}


def test_default_hyp_file_matches_reference_values():
    hyp = load_hyp()
    assert hyp == Hyp()
    for key, value in REFERENCE_SCRATCH_LOW.items():
        assert getattr(hyp, key) == value, key
    assert DEFAULT_HYP_PATH.name == "hyp_scratch_low.yaml"


def test_hyp_file_subset_and_errors(tmp_path):
    f = tmp_path / "h.yaml"
    f.write_text("lr0: 0.02\nmosaic: 0\n")
    hyp = load_hyp(f)
    assert hyp.lr0 == 0.02 and hyp.mosaic == 0.0 and hyp.momentum == 0.937
    f.write_text("lr00: 0.02\n")
    with pytest.raises(ConfigError) as exc:
        load_hyp(f)
    assert str(exc.value).startswith(f"{f}: lr00: unknown config key (expected one of: ")
    f.write_text("fliplr: 1.5\n")
    with pytest.raises(ConfigError, match=r"fliplr: 1.5 is above 1 \(expected a value <= 1\)"):
        load_hyp(f)


def test_three_parameter_groups_only_trainable():
    model = YOLOv5("n", nc=3)
    frozen = freeze(model, 10)
    opt = build_optimizer(model, Hyp(), batch_size=16)
    bias, weight, norm = opt.param_groups
    trainable = {id(p) for p in model.parameters() if p.requires_grad}
    grouped = [id(p) for g in opt.param_groups for p in g["params"]]
    assert len(grouped) == len(set(grouped)) and set(grouped) == trainable
    names = {id(p): n for n, p in model.named_parameters()}
    assert all(names[id(p)].endswith(".bias") for p in bias["params"])
    assert all(".bn." in names[id(p)] and names[id(p)].endswith(".weight") for p in norm["params"])
    assert all(names[id(p)].endswith(".weight") and ".bn." not in names[id(p)] for p in weight["params"])
    assert bias["weight_decay"] == 0 and norm["weight_decay"] == 0 and weight["weight_decay"] == 0.0005
    assert not set(frozen) & {names[i] for i in grouped}
    assert isinstance(opt, torch.optim.SGD) and opt.defaults["nesterov"] and opt.defaults["momentum"] == 0.937


def test_weight_decay_scaled_to_nominal_batch():
    model = nn.Sequential(nn.Conv2d(3, 4, 3), nn.BatchNorm2d(4))
    assert accumulate_steps(16) == 4 and accumulate_steps(48) == 1 and accumulate_steps(128) == 1
    assert build_optimizer(model, Hyp(), 16).param_groups[1]["weight_decay"] == pytest.approx(0.0005)
    assert build_optimizer(model, Hyp(), 48).param_groups[1]["weight_decay"] == pytest.approx(0.0005 * 48 / 64)


def test_linear_and_cosine_schedules():
    lf = lr_lambda(50, 0.01)
    assert lf(0) == 1.0 and lf(50) == pytest.approx(0.01) and lf(25) == pytest.approx(0.505)
    cf = lr_lambda(50, 0.01, cos=True)
    assert cf(0) == pytest.approx(1.0) and cf(50) == pytest.approx(0.01) and cf(25) == pytest.approx(0.505)


def test_warmup_interpolates_rates_momentum_and_accumulation():
    hyp = Hyp()
    assert warmup_iterations(hyp, 10) == 100 and warmup_iterations(hyp, 1000) == 3000
    assert warmup_iterations(dataclasses.replace(hyp, warmup_epochs=0.0), 10) == 0
    model = nn.Sequential(nn.Conv2d(3, 4, 3), nn.BatchNorm2d(4))
    opt = build_optimizer(model, hyp, 16)
    for g in opt.param_groups:
        g["initial_lr"] = hyp.lr0
    assert apply_warmup(opt, hyp, 0, 100, 1.0, 16) == 1
    assert [g["lr"] for g in opt.param_groups] == [0.1, 0.0, 0.0]
    assert all(g["momentum"] == 0.8 for g in opt.param_groups)
    assert apply_warmup(opt, hyp, 50, 100, 0.5, 16) == round(2.5)
    assert opt.param_groups[0]["lr"] == pytest.approx((0.1 + 0.005) / 2)
    assert opt.param_groups[1]["lr"] == pytest.approx(0.0025)
    assert apply_warmup(opt, hyp, 100, 100, 0.5, 16) == 4
    assert [g["lr"] for g in opt.param_groups] == pytest.approx([0.005] * 3)
    assert all(g["momentum"] == pytest.approx(0.937) for g in opt.param_groups)


def test_ema_decay_average_and_skipped_keys():
    model = nn.Sequential(nn.Conv2d(1, 2, 1), nn.BatchNorm2d(2))
    ema = ModelEMA(model, skip=frozenset({"1.running_mean"}))
    start = {k: v.clone() for k, v in ema.state_dict().items()}
    with torch.no_grad():
        for p in model.parameters():
            p.add_(1.0)
        model[1].running_mean.add_(5.0)
        model[1].running_var.add_(2.0)
    ema.update(model)
    d = 0.9999 * (1 - torch.exp(torch.tensor(-1 / 2000.0))).item()
    assert ema.updates == 1
    sd = ema.state_dict()
    assert torch.allclose(sd["0.weight"], d * start["0.weight"] + (1 - d) * model[0].weight)
    assert torch.allclose(sd["1.running_var"], d * start["1.running_var"] + (1 - d) * model[1].running_var)
    assert torch.equal(sd["1.running_mean"], start["1.running_mean"])  # skipped: copied, never averaged
    assert not any(p.requires_grad for p in ema.ema.parameters()) and not ema.ema.training
