"""Static int8 quantisation of a detector ONNX export, for CPUs on board a drone.

The float32 export (:mod:`wtkit.detect.export`) reproduces PyTorch to 1e-4; this module makes a
second, smaller and faster file from it with onnxruntime's static quantisation: weights int8 per
output channel, activations uint8 with ranges calibrated (min/max) on images the user names, in
the QDQ format (QuantizeLinear/DequantizeLinear pairs that onnxruntime fuses into integer kernels).

The detection head stays float32: its three 1x1 output convolutions (a few per cent of the
compute) and the decoding after them (sigmoid, grid offsets, anchor scaling and the concatenation
of pixel coordinates with probabilities: one uint8 scale cannot hold box centres in pixels and
probabilities in [0, 1] at once). Their inputs are dequantised from the neck's int8 activations.

The result is not PyTorch's output to 1e-4: it is a different model whose accuracy is measured
like any other detector's (``wtkit eval --map --weights model.int8.onnx``). Calibration images
should look like what the drone will see (renders or photographs of turbines); a few dozen do.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wtkit.detect.onnx_backend import DETECTOR_FORMAT
from wtkit.errors import ConfigError, DataError, WeightsError

log = logging.getLogger(__name__)

#: Images used for calibration at most (the first ones of the sorted list).
DEFAULT_CALIB_IMAGES = 64
#: Images of the calibration set on which the int8 output is compared with the float32 one.
CHECK_IMAGES = 8
#: Confidence above which the box differences of the check are taken.
CHECK_CONF = 0.25
QUANTIZATION = "int8-static-qdq"


@dataclass(frozen=True)
class QuantizeResult:
    """What a quantisation wrote.

    Attributes:
        path: The int8 ONNX file.
        source: The float32 export it was made from.
        calibration_images: Images whose activations set the ranges.
        metadata: The ``metadata_props`` written (the source's plus ``quantization`` and
            ``calibration_images``).
        diffs: int8 against float32 on up to :data:`CHECK_IMAGES` calibration images:
            ``scores_max`` / ``scores_mean`` (|difference| of objectness x class probability) and
            ``boxes_px_mean`` (mean |difference| of box coordinates, in input pixels, over the
            predictions the float32 model scores above :data:`CHECK_CONF`).
        seconds: Wall time.
        bytes: File size.
    """

    path: Path
    source: Path
    calibration_images: int
    metadata: dict[str, str] = field(default_factory=dict)
    diffs: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0
    bytes: int = 0


def default_int8_out(source: str | os.PathLike) -> Path:
    """``x.onnx`` → ``x.int8.onnx`` beside it."""
    path = Path(source)
    return path.with_name(path.stem + ".int8.onnx")


def check_int8_options(out: Path, max_images: int, source: Path | None = None) -> Path:
    """Refuse a bad output file or calibration count before any work (``out`` when both are fine)."""
    from wtkit.detect.export import check_out_path

    check_out_path(out, source)
    if isinstance(max_images, bool) or not isinstance(max_images, int) or max_images < 1:
        raise ConfigError(f"calib_images: got {max_images!r}, expected an integer >= 1")
    return out


def _head_nodes(graph: Any) -> list[str]:
    """Names of the detection head's nodes: the last convolutions and everything between them and the
    output (walking producers back from the graph output, up to and including Conv nodes)."""
    producer = {out: node for node in graph.node for out in node.output}
    seen: set[str] = set()
    names: list[str] = []
    stack = [o.name for o in graph.output]
    while stack:
        node = producer.get(stack.pop())
        if node is None or node.name in seen:
            continue
        seen.add(node.name)
        names.append(node.name)
        if node.op_type != "Conv":
            stack.extend(node.input)
    return sorted(names)


def _input_tensor(path: Path, imgsz: int, fixed: tuple[int, int] | None) -> np.ndarray:
    """The network input of one image as the Detector makes it at batch 1 (its reader, RGB, letterbox
    to the fixed input or the stride-aligned minimum, 0..1)."""
    from wtkit.detect.boxes import PAD_VALUE, letterbox
    from wtkit.detect.infer import read_image, to_rgb

    image = to_rgb(read_image(path))
    eight_bit = image.dtype == np.uint8
    boxed, _ = letterbox(image, imgsz, stride=32, auto=fixed is None, target=fixed,
                         pad_value=PAD_VALUE if eight_bit else PAD_VALUE / 255.0)
    x = np.ascontiguousarray(boxed.transpose(2, 0, 1)[None], dtype=np.float32)
    return x / np.float32(255.0) if eight_bit else x


def _read_source(onnx: Any, source: Path) -> tuple[Any, dict[str, str]]:
    if not source.is_file():
        raise WeightsError(f"weights file not found: {source}")
    try:
        model = onnx.load(str(source))
    except Exception as exc:  # noqa: BLE001  (a protobuf decode error of any kind)
        raise WeightsError(f"{source}: not an ONNX model ({type(exc).__name__})") from None
    meta = {p.key: p.value for p in model.metadata_props}
    if meta.get("format") != DETECTOR_FORMAT:
        raise WeightsError(f"{source}: not a wtkit detector export (metadata format {meta.get('format')!r}, "
                           f"expected {DETECTOR_FORMAT!r}; make one with `wtkit export --weights W`)")
    if "quantization" in meta:
        raise WeightsError(f"{source}: already quantised ({meta['quantization']}); give the float32 export")
    return model, meta


def quantize_detector_onnx(
    source: str | os.PathLike,
    images: Sequence[str | os.PathLike],
    out: str | os.PathLike | None = None,
    *,
    max_images: int = DEFAULT_CALIB_IMAGES,
    per_channel: bool = True,
    threads: int = 1,
) -> QuantizeResult:
    """Write an int8 copy of a float32 detector export, calibrated on ``images``.

    Args:
        source: A detector ONNX file written by :func:`~wtkit.detect.export.export_detector_onnx`.
        images: Calibration images (the first ``max_images`` in sorted order are used).
        out: Output file (default ``<source stem>.int8.onnx`` beside the source).
        max_images: Most calibration images.
        per_channel: One weight scale per output channel (else per tensor).
        threads: onnxruntime threads for calibration and the check.

    Raises:
        WeightsError: ``source`` missing, not ONNX, not a wtkit detector export, already quantised.
        DataError: no calibration image, or one that cannot be read.
        ConfigError: onnx/onnxruntime missing, a bad ``out`` or ``max_images``.
    """
    from wtkit.detect.export import import_onnx, session_from_bytes, with_metadata
    from wtkit.fsio import atomic_write_bytes

    start = time.perf_counter()
    onnx, ort = import_onnx()
    src = Path(source)
    dest = check_int8_options(Path(out) if out is not None else default_int8_out(src), max_images, src)
    model, meta = _read_source(onnx, src)
    paths = sorted(Path(p) for p in images)[:max_images]
    if not paths:
        raise DataError("calibration: no images (give a folder, glob or data.yaml with images)")
    try:
        from onnxruntime.quantization import (
            CalibrationDataReader,
            CalibrationMethod,
            QuantFormat,
            QuantType,
            quantize_static,
        )
        from onnxruntime.quantization.shape_inference import quant_pre_process
    except ImportError as exc:
        raise ConfigError(f"int8 quantisation needs onnxruntime.quantization ({exc})") from None

    imgsz = int(json.loads(meta.get("imgsz", "640")))
    dims = model.graph.input[0].type.tensor_type.shape.dim
    fixed = (int(dims[2].dim_value), int(dims[3].dim_value)) if dims[2].dim_value and dims[3].dim_value else None
    input_name = model.graph.input[0].name
    tensors = [_input_tensor(p, imgsz, fixed) for p in paths]

    class _Reader(CalibrationDataReader):
        def __init__(self) -> None:
            self._items = iter(tensors)

        def get_next(self) -> dict[str, np.ndarray] | None:
            item = next(self._items, None)
            return None if item is None else {input_name: item}

    with tempfile.TemporaryDirectory(prefix="wtkit-int8-") as tmp:
        pre = Path(tmp) / "pre.onnx"
        q = Path(tmp) / "int8.onnx"
        quant_pre_process(str(src), str(pre), skip_symbolic_shape=True)
        graph = onnx.load(str(pre)).graph
        quantize_static(
            str(pre), str(q), _Reader(),
            quant_format=QuantFormat.QDQ,
            per_channel=per_channel,
            activation_type=QuantType.QUInt8,
            weight_type=QuantType.QInt8,
            calibrate_method=CalibrationMethod.MinMax,
            nodes_to_exclude=_head_nodes(graph),
        )
        data = q.read_bytes()
    metadata = dict(meta)
    metadata["quantization"] = QUANTIZATION
    metadata["calibration_images"] = str(len(paths))
    data = with_metadata(onnx, data, metadata)
    diffs = _compare(ort, src.read_bytes(), data, input_name, tensors[:CHECK_IMAGES], threads, session_from_bytes)
    atomic_write_bytes(dest, data)
    seconds = time.perf_counter() - start
    log.info("quantised %s -> %s on %d images in %.1f s", src, dest, len(paths), seconds)
    return QuantizeResult(path=dest, source=src, calibration_images=len(paths), metadata=metadata, diffs=diffs,
                          seconds=seconds, bytes=len(data))


def _compare(ort: Any, fp32: bytes, int8: bytes, input_name: str, tensors: list[np.ndarray], threads: int,
             session_from_bytes: Any) -> dict[str, float]:
    a_sess = session_from_bytes(ort, fp32, threads)
    b_sess = session_from_bytes(ort, int8, threads)
    score_max, score_sum, score_n, box_sum, box_n = 0.0, 0.0, 0, 0.0, 0
    for x in tensors:
        a = a_sess.run(None, {input_name: x})[0][0]
        b = b_sess.run(None, {input_name: x})[0][0]
        sa, sb = a[:, 4:5] * a[:, 5:], b[:, 4:5] * b[:, 5:]
        d = np.abs(sa - sb)
        score_max = max(score_max, float(d.max()))
        score_sum += float(d.sum())
        score_n += d.size
        keep = sa.max(axis=1) > CHECK_CONF
        box_sum += float(np.abs(a[keep, :4] - b[keep, :4]).sum())
        box_n += int(keep.sum()) * 4
    return {
        "scores_max": score_max,
        "scores_mean": score_sum / max(score_n, 1),
        "boxes_px_mean": box_sum / box_n if box_n else 0.0,
    }
