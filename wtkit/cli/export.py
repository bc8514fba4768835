"""`wtkit export`: write a detector checkpoint or a DQN policy as ONNX for onnxruntime."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from wtkit.cli._app import app, console, handles_errors
from wtkit.errors import ConfigError


class Format(str, Enum):
    onnx = "onnx"


@app.command("export")
@handles_errors
def export(
    weights: Annotated[
        str | None, typer.Option("--weights", "-w", help="Detector checkpoint path, hub name (yolov5s) or URL.")
    ] = None,
    policy: Annotated[
        Path | None, typer.Option("--policy", help="A train-policy model.zip: exports its Q-network.", dir_okay=False)
    ] = None,
    fmt: Annotated[Format, typer.Option("--format", help="Export format.")] = Format.onnx,
    imgsz: Annotated[
        int, typer.Option("--imgsz", "--img", help="Detector input size in pixels (square, multiple of 32).")
    ] = 640,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output .onnx file \\[default: beside the input, suffix .onnx].")
    ] = None,
    opset: Annotated[int, typer.Option("--opset", help="ONNX opset (11-20).")] = 17,
    dynamic: Annotated[
        bool, typer.Option("--dynamic", help="Detector: dynamic batch, height and width (else fixed 1x3xIMGSZxIMGSZ).")
    ] = False,
    weights_dir: Annotated[
        Path | None,
        typer.Option("--weights-dir", help="Cache for hub downloads \\[default: $WTKIT_WEIGHTS_DIR or torch.hub's]."),
    ] = None,
) -> None:
    """Export the detector (raw output before NMS) or a policy's Q-network to ONNX."""
    if (weights is None) == (policy is None):
        raise ConfigError("export: give exactly one of --weights (a detector) or --policy (a model.zip)")
    if policy is not None:
        from wtkit.rl.export import export_policy_onnx

        result = export_policy_onnx(policy, out, opset=opset)
        what = f"Q-network of {policy}"
    else:
        from wtkit.detect.export import export_detector_onnx

        result = export_detector_onnx(weights, out, imgsz=imgsz, opset=opset, dynamic=dynamic,
                                      weights_dir=weights_dir)
        what = f"detector {weights}"
    console.print(
        f"exported the {what} to {result.path} ({result.bytes / 1e6:.1f} MB, opset {opset}) in "
        f"{result.seconds:.1f} s: input {list(result.input_shape)} -> output {list(result.output_shape)}; "
        "onnxruntime vs PyTorch max |diff| " + ", ".join(f"{k} {v:.2g}" for k, v in result.diffs.items()),
        highlight=False,
        soft_wrap=True,
    )
