"""Export a YOLOv5 checkpoint to ONNX for onnxruntime (the drone's on-board detector).

What is exported is YOLOv5's inference output before NMS, as YOLOv5's ``export.py`` writes it:
input ``images`` ``[B, 3, H, W]`` float32 RGB in 0..1 (letterboxed, H and W multiples of the
stride), output ``output0`` ``[B, N, 5 + nc]`` with box centre and size (xywh) in input pixels,
objectness and class probabilities, N = 3 anchors x (H/8·W/8 + H/16·W/16 + H/32·W/32). The
BatchNorms are folded into the convs first. Letterbox and NMS stay outside the graph (the
Detector does them, for PyTorch and ONNX alike).

The file describes itself in ``metadata_props`` (plain JSON values): ``format``
(``wtkit-yolov5-onnx``), ``names``, ``nc``, ``imgsz``, ``stride``, ``size``, ``dynamic``,
``wtkit_version``; YOLOv5's own loader reads the ``stride`` and ``names`` keys too.

The graph is traced with PyTorch's TorchScript-based exporter (``dynamo=False``): it needs no
package beyond ``onnx``, takes about a second, and writes the same bytes for the same weights.
Right after the export onnxruntime runs the file on a seeded random input and the largest
difference from PyTorch is reported (:attr:`ExportResult.max_abs_diff`).
"""

from __future__ import annotations

import inspect
import io
import json
import logging
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wtkit.detect.onnx_backend import DETECTOR_FORMAT, INSTALL_HINT
from wtkit.errors import ConfigError, WeightsError

log = logging.getLogger(__name__)

#: Opsets the TorchScript-based exporter writes (Resize for the upsampling needs 11+).
OPSET_RANGE = (11, 20)
DEFAULT_OPSET = 17
#: Largest |ONNX - PyTorch| on the check input above which the export logs a warning.
CHECK_TOLERANCE = 1e-3


@dataclass(frozen=True)
class ExportResult:
    """What an export wrote.

    Attributes:
        path: The ONNX file.
        input_shape: Input dims (ints, or names of dynamic axes).
        output_shape: Output dims of the first output.
        metadata: The ``metadata_props`` written.
        max_abs_diff: Largest |onnxruntime - PyTorch| over the raw outputs on the check input(s).
        diffs: The same per part of the output. Detector: ``boxes_px`` in input pixels,
            ``boxes_rel`` relative to each value or to the input size (whichever is larger),
            ``scores`` for objectness and class probabilities. Policy: ``q_values``.
        seconds: Wall time of the export and the check.
        bytes: File size.
    """

    path: Path
    input_shape: tuple[int | str, ...]
    output_shape: tuple[int | str, ...]
    metadata: dict[str, str] = field(default_factory=dict)
    max_abs_diff: float = 0.0
    diffs: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0
    bytes: int = 0


def import_onnx() -> tuple[Any, Any]:
    """``(onnx, onnxruntime)``, or a :class:`~wtkit.errors.ConfigError` telling how to install them."""
    try:
        import onnx
        import onnxruntime
    except ImportError as exc:
        raise ConfigError(f"format onnx needs the {exc.name or 'onnx'} package, which is not installed: "
                          f"{INSTALL_HINT}") from None
    return onnx, onnxruntime


def check_opset(opset: int) -> int:
    """``opset`` when the exporter supports it, else a :class:`~wtkit.errors.ConfigError`."""
    lo, hi = OPSET_RANGE
    if isinstance(opset, bool) or not isinstance(opset, int) or not lo <= opset <= hi:
        raise ConfigError(f"opset: got {opset!r}, expected an integer in [{lo}, {hi}]")
    return opset


def check_out_path(out: Path, source: Path | None = None) -> Path:
    """Refuse an output that is not ``*.onnx``, is a folder, overwrites the source, or cannot be written.

    Checked before any work, so a bad ``--out`` fails in a second and writes nothing.
    """
    from wtkit.fsio import check_writable

    if out.suffix.lower() != ".onnx":
        raise ConfigError(f"out: {out}: expected a file name ending in .onnx")
    check_writable(out, is_dir=False, field="out")
    if source is not None and out.exists() and out.resolve() == source.resolve():
        raise ConfigError(f"out: {out} is the input file")
    return out


def _export_kwargs() -> dict[str, Any]:
    """Select the TorchScript-based exporter on torch versions that have the dynamo one."""
    import torch

    return {"dynamo": False} if "dynamo" in inspect.signature(torch.onnx.export).parameters else {}


def trace_to_onnx(
    module: Any,
    example: Any,
    *,
    opset: int,
    input_names: list[str],
    output_names: list[str],
    dynamic_axes: dict[str, dict[int, str]] | None,
) -> bytes:
    """ONNX bytes of an eval-mode module traced on ``example`` (TorchScript-based exporter, quiet)."""
    import torch

    buf = io.BytesIO()
    with warnings.catch_warnings():
        # shape checks in forward() become constants of the trace (TracerWarning) and the exporter
        # announces the dynamo one (DeprecationWarning): neither concerns the exported graph
        warnings.simplefilter("ignore")
        torch.onnx.export(
            module,
            (example,),
            buf,
            opset_version=opset,
            input_names=input_names,
            output_names=output_names,
            dynamic_axes=dynamic_axes,
            do_constant_folding=True,
            **_export_kwargs(),
        )
    return buf.getvalue()


def with_metadata(onnx: Any, data: bytes, metadata: dict[str, str], output_dims: dict[int, int] | None = None) -> bytes:
    """The model ``data`` with ``metadata_props`` set, validated by ``onnx.checker``.

    ``output_dims`` fixes dimensions of the first output that the trace left symbolic (the
    ``5 + nc`` axis of a dynamic detector export).
    """
    proto = onnx.load_from_string(data)
    for axis, size in (output_dims or {}).items():
        proto.graph.output[0].type.tensor_type.shape.dim[axis].dim_value = int(size)
    del proto.metadata_props[:]
    for key, value in metadata.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(proto)
    return proto.SerializeToString()


def session_from_bytes(ort: Any, data: bytes, threads: int) -> Any:
    """A CPU onnxruntime session of an in-memory model."""
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = max(int(threads), 1)
    opts.inter_op_num_threads = 1
    opts.log_severity_level = 3
    return ort.InferenceSession(data, sess_options=opts, providers=["CPUExecutionProvider"])


def _dims(value: Any) -> tuple[int | str, ...]:
    return tuple(d if isinstance(d, int) else str(d) for d in value)


def default_out(weights: str | os.PathLike) -> Path:
    """``weights`` with the suffix ``.onnx`` beside a local file; ``./<name>.onnx`` for a hub name or URL."""
    path = Path(os.fspath(weights))
    if path.is_file():
        return path.with_suffix(".onnx")
    return Path(Path(path.name).stem + ".onnx")


def export_detector_onnx(
    weights: str | os.PathLike,
    out: str | os.PathLike | None = None,
    *,
    imgsz: int = 640,
    opset: int = DEFAULT_OPSET,
    dynamic: bool = False,
    weights_dir: str | os.PathLike | None = None,
) -> ExportResult:
    """Write the ONNX model of a YOLOv5 checkpoint (raw output before NMS).

    Args:
        weights: Checkpoint path, hub name (``yolov5s``) or URL, as for the Detector.
        out: Output ``.onnx`` file; default :func:`default_out`.
        imgsz: Square input size in pixels (rounded up to a multiple of 32); with ``dynamic`` only
            the size of the trace and of the check, and the ``imgsz`` recorded in the metadata.
        opset: ONNX opset, in :data:`OPSET_RANGE`.
        dynamic: Dynamic batch, height and width axes; else the input is fixed at ``[1, 3, imgsz, imgsz]``.
        weights_dir: Cache folder for hub downloads.

    Raises:
        ConfigError: onnx/onnxruntime missing, a bad ``imgsz``/``opset``/``out``.
        WeightsError: The weights cannot be loaded.
    """
    import numpy as np
    import torch

    from wtkit import __version__
    from wtkit.detect.weights import load_model

    t0 = time.perf_counter()
    onnx, ort = import_onnx()
    check_opset(opset)
    if isinstance(imgsz, bool) or not isinstance(imgsz, int) or not 32 <= imgsz <= 8192:
        raise ConfigError(f"imgsz: got {imgsz!r}, expected an integer in [32, 8192]")
    size = -(-imgsz // 32) * 32
    if size != imgsz:
        log.warning("imgsz %d is not a multiple of 32; exporting at %d", imgsz, size)
    out_path = check_out_path(Path(out) if out is not None else default_out(weights),
                              Path(os.fspath(weights)) if Path(os.fspath(weights)).is_file() else None)
    model = load_model(weights, device="cpu", weights_dir=weights_dir).fuse().eval()
    stride = int(max(model.detect.stride))

    class _Decoded(torch.nn.Module):
        """The eval-mode network's decoded output only (YOLOv5's ``export.py`` keeps ``[0]`` too)."""

        def __init__(self) -> None:
            super().__init__()
            self.net = model

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return self.net(x)[0]

    wrapper = _Decoded().eval()
    example = torch.zeros(1, 3, size, size)
    axes = None
    if dynamic:
        axes = {"images": {0: "batch", 2: "height", 3: "width"}, "output0": {0: "batch", 1: "anchors"}}
    data = trace_to_onnx(wrapper, example, opset=opset, input_names=["images"], output_names=["output0"],
                         dynamic_axes=axes)
    metadata = {
        "format": DETECTOR_FORMAT,
        "format_version": "1",
        "names": json.dumps(list(model.names)),
        "nc": str(model.nc),
        "imgsz": str(size),
        "stride": str(stride),
        "size": model.size,
        "dynamic": json.dumps(bool(dynamic)),
        "input": "images [B, 3, H, W] float32 RGB 0..1, letterboxed (grey 114/255)",
        "output": "output0 [B, N, 5 + nc] float32: cx, cy, w, h (input pixels), objectness, class probabilities; "
                  "before NMS",
        "wtkit_version": __version__,
    }
    data = with_metadata(onnx, data, metadata, output_dims={2: model.nc + 5})

    # check: onnxruntime against PyTorch on a seeded input (and on a non-square one when dynamic)
    session = session_from_bytes(ort, data, torch.get_num_threads())
    gen = torch.Generator().manual_seed(0)
    checks = [torch.rand(1, 3, size, size, generator=gen)]
    if dynamic:
        checks.append(torch.rand(2, 3, max(32, size // 2 // 32 * 32), size, generator=gen))
    diffs = {"boxes_px": 0.0, "boxes_rel": 0.0, "scores": 0.0}
    with torch.inference_mode():
        for x in checks:
            ref = wrapper(x).numpy()
            got = session.run(None, {"images": x.numpy()})[0]
            if got.shape != ref.shape:
                raise WeightsError(f"{weights}: the ONNX output has shape {got.shape}, PyTorch's {ref.shape}")
            diff = abs(got - ref)
            diffs["boxes_px"] = max(diffs["boxes_px"], float(diff[..., :4].max()))
            scale = np.maximum(abs(ref[..., :4]), max(x.shape[2:]))  # the value, or the input size when larger
            rel = diff[..., :4] / scale
            diffs["boxes_rel"] = max(diffs["boxes_rel"], float(rel.max()))
            diffs["scores"] = max(diffs["scores"], float(diff[..., 4:].max()))
    max_diff = max(diffs["boxes_px"], diffs["scores"])
    if diffs["scores"] > CHECK_TOLERANCE or diffs["boxes_rel"] > CHECK_TOLERANCE:
        log.warning("ONNX output differs from PyTorch by up to %.3g (scores) and %.3g px (boxes) on the check "
                    "input", diffs["scores"], diffs["boxes_px"])

    from wtkit.fsio import atomic_write_bytes

    atomic_write_bytes(out_path, data)
    inp, outp = session.get_inputs()[0], session.get_outputs()[0]
    log.info("exported %s to %s (opset %d, max |diff| %.3g)", weights, out_path, opset, max_diff)
    return ExportResult(
        path=out_path,
        input_shape=_dims(inp.shape),
        output_shape=_dims(outp.shape),
        metadata=metadata,
        max_abs_diff=max_diff,
        diffs=diffs,
        seconds=time.perf_counter() - t0,
        bytes=len(data),
    )


__all__ = [
    "DEFAULT_OPSET",
    "OPSET_RANGE",
    "ExportResult",
    "check_opset",
    "check_out_path",
    "default_out",
    "export_detector_onnx",
    "import_onnx",
]
