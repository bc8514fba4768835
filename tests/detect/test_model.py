"""YOLOv5 model: official state_dict layout, scaling, decode, bias init and BatchNorm fusing."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch

from wtkit.detect.model import YOLOv5, nc_from_state_dict, size_from_state_dict

# Every official key with shape and dtype (nc=80 and nc=2), taken from the reference model's state_dict.
SPEC = Path(__file__).resolve().parents[1] / "fixtures" / "yolov5s_state_dict.json"


@pytest.fixture(scope="module")
def manifest() -> dict:
    return json.loads(SPEC.read_text())


@pytest.mark.parametrize("nc", [80, 2])
def test_state_dict_equals_official_manifest(manifest: dict, nc: int) -> None:
    model = YOLOv5("s", nc=nc)
    ours = [[k, list(v.shape), str(v.dtype).removeprefix("torch.")] for k, v in model.state_dict().items()]
    assert ours == manifest[f"nc{nc}"]
    info = manifest[f"nc{nc}_info"]
    assert model.num_params() == info["n_params"]
    assert sum(1 for _ in model.parameters()) == info["n_parameter_tensors"]
    per_layer: dict[str, int] = {}
    for name, p in model.named_parameters():
        idx = name.split(".")[1]
        per_layer[idx] = per_layer.get(idx, 0) + p.numel()
    assert {k: v for k, v in info["params_per_layer_index"].items() if v} == per_layer
    assert torch.equal(model.anchors, torch.tensor(info["anchors_buffer_grid_units(model.24.anchors)"]))


def test_yolov5s_parameter_count() -> None:
    assert YOLOv5("s", nc=80).num_params() == 7_235_389


@pytest.mark.parametrize(
    ("size", "fused_params"),
    # parameter counts of the fused COCO models as printed by the reference's model summary
    [("n", 1_867_405), ("s", 7_225_885), ("m", 21_172_173), ("l", 46_533_693), ("x", 86_705_005)],
)
def test_width_depth_scaling(size: str, fused_params: int) -> None:
    with torch.device("meta"):  # shapes only: no memory, no weight init
        model = YOLOv5(size, nc=80)
    sd = model.state_dict()
    assert size_from_state_dict(sd) == size
    assert nc_from_state_dict(sd) == 80
    assert model.fuse().num_params() == fused_params


def test_named_views_do_not_register_twice() -> None:
    model = YOLOv5("n", nc=2)
    assert len(model.model) == 25
    assert len(model.state_dict()) == 349
    assert len(model.backbone) == 10 and model.backbone[9] is model.model[9]
    assert model.detect is model.model[24]
    assert model.stride.tolist() == [8.0, 16.0, 32.0]


def test_train_and_eval_outputs_and_decode() -> None:
    torch.manual_seed(0)
    model = YOLOv5("n", nc=2)
    x = torch.rand(2, 3, 64, 96)
    model.train()
    raw = model(x)
    assert [tuple(r.shape) for r in raw] == [(2, 3, 8, 12, 7), (2, 3, 4, 6, 7), (2, 3, 2, 3, 7)]
    model.eval()
    with torch.no_grad():
        decoded, raw = model(x)
    assert decoded.shape == (2, 3 * (8 * 12 + 4 * 6 + 2 * 3), 7)
    # recompute one prediction by hand: level P4 (stride 16), anchor 2, row 3, column 5, image 1
    level, a, gy, gx, stride = 1, 2, 3, 5, 16.0
    s = raw[level][1, a, gy, gx].sigmoid()
    anchor_px = model.anchors[level, a] * stride
    expect = torch.cat(
        (
            torch.tensor([(2 * s[0] - 0.5 + gx) * stride, (2 * s[1] - 0.5 + gy) * stride]),
            (2 * s[2:4]) ** 2 * anchor_px,
            s[4:],
        )
    )
    row = 3 * 8 * 12 + (a * 4 * 6 + gy * 6 + gx)
    torch.testing.assert_close(decoded[1, row], expect, rtol=1e-6, atol=1e-5)


def test_bias_init_priors() -> None:
    nc = 2
    model = YOLOv5("n", nc=nc)
    for conv, stride in zip(model.detect.m, (8, 16, 32), strict=True):
        b = conv.bias.detach().view(3, nc + 5)
        bound = 1 / math.sqrt(conv.in_channels)  # PyTorch's default uniform bias init
        assert torch.all((b[:, 4] - math.log(8 / (640 / stride) ** 2)).abs() <= bound)
        assert torch.all((b[:, 5:] - math.log(0.6 / (nc - 0.99999))).abs() <= bound)
        assert torch.all(b[:, :4].abs() <= bound)


def test_bn_settings() -> None:
    bn = YOLOv5("n").model[0].bn
    assert bn.eps == 1e-3 and bn.momentum == 0.03


def test_fuse_equals_unfused() -> None:
    torch.manual_seed(0)
    model = YOLOv5("n", nc=2)
    gen = torch.Generator().manual_seed(1)
    for mod in model.modules():  # non-trivial BN statistics, as after training
        if isinstance(mod, torch.nn.BatchNorm2d):
            c = mod.num_features
            mod.running_mean.copy_(torch.randn(c, generator=gen) * 0.1)
            mod.running_var.copy_(torch.rand(c, generator=gen) + 0.5)
            mod.weight.data.copy_(torch.rand(c, generator=gen) + 0.5)
            mod.bias.data.copy_(torch.randn(c, generator=gen) * 0.1)
    model.eval()
    x = torch.rand(1, 3, 96, 64, generator=gen)
    with torch.no_grad():
        ref_dec, ref_raw = model(x)
        assert not model.is_fused
        model.fuse()
        assert model.is_fused
        dec, raw = model(x)
    for a, b in zip(raw, ref_raw, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-5)
    torch.testing.assert_close(dec[..., 4:], ref_dec[..., 4:], rtol=0, atol=1e-5)
    torch.testing.assert_close(dec[..., :4], ref_dec[..., :4], rtol=1e-5, atol=1e-4)


def test_rejects_bad_input_shape_and_config() -> None:
    model = YOLOv5("n", nc=1).eval()
    with pytest.raises(ValueError, match="multiples of 32"):
        model(torch.zeros(1, 3, 50, 64))
    with pytest.raises(ValueError, match="model size"):
        YOLOv5("q")
    with pytest.raises(ValueError, match="nc"):
        YOLOv5("n", nc=0)


def test_calibrate_batchnorm_takes_the_statistics_of_one_batch():
    torch.manual_seed(0)
    model = YOLOv5("n", nc=2)
    images = torch.rand(2, 3, 64, 64)
    first = model.model[0]
    with torch.no_grad():
        out = first.conv(images)
    assert model.calibrate_batchnorm(images) is model and not model.training
    torch.testing.assert_close(first.bn.running_mean, out.mean((0, 2, 3)))
    torch.testing.assert_close(first.bn.running_var, out.var((0, 2, 3), unbiased=True))
    assert {m.momentum for m in model.modules() if isinstance(m, torch.nn.BatchNorm2d)} == {0.03}
