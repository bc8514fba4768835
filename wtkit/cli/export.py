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
    int8: Annotated[
        bool,
        typer.Option("--int8", help="Detector: write an int8 (static, QDQ) model calibrated on --calib "
                     "\\[default out: <weights>.int8.onnx]."),
    ] = False,
    calib: Annotated[
        str | None,
        typer.Option("--calib", help="--int8 calibration images: a folder, a glob or a data.yaml (its train split)."),
    ] = None,
    calib_images: Annotated[
        int, typer.Option("--calib-images", help="--int8: most calibration images (the first, sorted).")
    ] = 64,
) -> None:
    """Export the detector (raw output before NMS) or a policy's Q-network to ONNX."""
    if (weights is None) == (policy is None):
        raise ConfigError("export: give exactly one of --weights (a detector) or --policy (a model.zip)")
    if (int8 or calib is not None) and policy is not None:
        raise ConfigError("int8: --int8/--calib quantise a detector (--weights), not a policy")
    if calib is not None and not int8:
        raise ConfigError("calib: given without --int8")
    if int8:
        _export_int8(weights, imgsz, out, opset, dynamic, weights_dir, calib, calib_images)
        return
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


def calibration_images(source: str) -> list[Path]:
    """Images named by ``--calib``: a data.yaml's train split, else a folder, image file or glob."""
    from wtkit.detect.run import collect_sources

    if source.lower().endswith((".yaml", ".yml")):
        from wtkit.data.yolo import list_images, load_data_yaml

        return list_images(load_data_yaml(source), "train")
    from wtkit.errors import DataError

    try:
        images, _videos = collect_sources(source)
    except DataError as exc:
        raise DataError(f"calib: {exc}") from None
    return images


def _export_int8(weights: str | None, imgsz: int, out: Path | None, opset: int, dynamic: bool,
                 weights_dir: Path | None, calib: str | None, calib_images: int) -> None:
    import tempfile

    from wtkit.detect.export import default_out, export_detector_onnx
    from wtkit.detect.quantize import check_int8_options, default_int8_out, quantize_detector_onnx

    if calib is None:
        raise ConfigError("calib: --int8 needs calibration images (--calib FOLDER|GLOB|data.yaml)")
    dest = check_int8_options(out if out is not None else default_int8_out(default_out(weights or "")), calib_images)
    images = calibration_images(calib)
    with tempfile.TemporaryDirectory(prefix="wtkit-export-") as tmp:
        fp32 = export_detector_onnx(weights, Path(tmp) / "fp32.onnx", imgsz=imgsz, opset=opset, dynamic=dynamic,
                                    weights_dir=weights_dir)
        result = quantize_detector_onnx(fp32.path, images, dest, max_images=calib_images)
    console.print(
        f"exported the detector {weights} as int8 to {result.path} ({result.bytes / 1e6:.1f} MB, opset {opset}, "
        f"calibrated on {result.calibration_images} images) in {fp32.seconds + result.seconds:.1f} s: input "
        f"{list(fp32.input_shape)}; float32 export vs PyTorch max |diff| {fp32.max_abs_diff:.2g}; int8 vs float32: "
        f"scores max |diff| {result.diffs['scores_max']:.3f} (mean {result.diffs['scores_mean']:.2g}), boxes mean "
        f"|diff| {result.diffs['boxes_px_mean']:.2f} px; measure its accuracy with "
        f"`wtkit eval --map --weights {result.path}`",
        highlight=False,
        soft_wrap=True,
    )
