"""ONNX Runtime backend of the :class:`~wtkit.detect.infer.Detector`: run a YOLOv5 ONNX export.

``Detector("model.onnx")`` uses :class:`OnnxYOLOv5` in place of the PyTorch network: letterbox,
NMS and the mapping back to image pixels are the Detector's own, only the forward pass runs in
onnxruntime. The model is the one :func:`wtkit.detect.export.export_detector_onnx` writes (or a
genuine YOLOv5 ``export.py --include onnx`` file): input ``images`` ``[B, 3, H, W]`` float32 RGB in
0..1, output ``[B, N, 5 + nc]`` (xywh in input pixels, objectness, class probabilities), before NMS.

Class names, image size and stride are read from the model's ``metadata_props`` as plain JSON or
Python literals (never evaluated). onnxruntime is imported when a model is opened, not when this
module is imported; without it the error says to install the ``onnx`` extra.

A model exported with a fixed input shape (the default of ``wtkit export``) runs only at its own
imgsz. A letterboxed batch smaller than that shape (a non-square image) is padded at the bottom and
right with the letterbox grey, which keeps the box coordinates valid; a fixed batch size is served
in chunks. ``--dynamic`` exports take any batch and any stride-aligned size.
"""

from __future__ import annotations

import ast
import json
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from wtkit.detect.boxes import PAD_VALUE
from wtkit.errors import ConfigError, WeightsError

log = logging.getLogger(__name__)

#: ``metadata_props["format"]`` of the detector exports this package writes.
DETECTOR_FORMAT = "wtkit-yolov5-onnx"
#: ``metadata_props["format"]`` of the DQN Q-network exports (refused as detector weights).
POLICY_FORMAT = "wtkit-dqn-qnet-onnx"
INSTALL_HINT = "install wtkit[onnx] (pip install 'wtkit[onnx]')"


def is_onnx_path(spec: Any) -> bool:
    """True for a weights spec that names an ONNX file (``*.onnx``, any case)."""
    return isinstance(spec, str | os.PathLike) and os.fspath(spec).lower().endswith(".onnx")


def import_onnxruntime() -> Any:
    """The ``onnxruntime`` module, or a :class:`~wtkit.errors.WeightsError` telling how to install it."""
    try:
        import onnxruntime
    except ImportError:
        raise WeightsError(f"ONNX models need onnxruntime, which is not installed: {INSTALL_HINT}") from None
    return onnxruntime


def _literal(text: str) -> Any:
    """A metadata value as JSON, else as a Python literal (YOLOv5 writes ``str(dict)``), never evaluated."""
    try:
        return json.loads(text)
    except ValueError:
        pass
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return None


def _names(raw: Any, nc: int | None) -> list[str] | None:
    """Class names from a list or an ``{index: name}`` mapping (YOLOv5's layout)."""
    if isinstance(raw, dict):
        try:
            items = sorted((int(k), str(v)) for k, v in raw.items())
        except (TypeError, ValueError):
            return None
        if [k for k, _ in items] != list(range(len(items))):
            return None
        raw = [v for _, v in items]
    if isinstance(raw, list | tuple) and raw and (nc is None or len(raw) == nc):
        return [str(n) for n in raw]
    return None


def _dim(value: Any) -> int | None:
    """A fixed dimension of an onnxruntime shape, None when symbolic."""
    return int(value) if isinstance(value, int) and value > 0 else None


def _providers(ort: Any, device: str | torch.device) -> list[str]:
    """Execution providers for a device name (``auto``, ``cpu``, ``cuda``, ``cuda:N``)."""
    name = str(device)
    available = ort.get_available_providers()
    if name == "cpu":
        return ["CPUExecutionProvider"]
    if name == "auto":
        return (["CUDAExecutionProvider"] if "CUDAExecutionProvider" in available else []) + ["CPUExecutionProvider"]
    if name == "cuda" or (name.startswith("cuda:") and name[5:].isdigit()):
        if "CUDAExecutionProvider" not in available:
            raise ConfigError(f"device {name!r}: this onnxruntime has no CUDA provider (install onnxruntime-gpu, "
                              "or use --device cpu)")
        return ["CUDAExecutionProvider", "CPUExecutionProvider"]
    raise ConfigError(f"device {name!r}: expected auto, cpu, cuda or cuda:N for an ONNX model")


class OnnxYOLOv5(nn.Module):
    """A YOLOv5 ONNX export behind the interface of an eval-mode :class:`~wtkit.detect.model.YOLOv5`.

    ``forward(x)`` takes ``[B, 3, H, W]`` float in 0..1 and returns ``(decoded,)`` with decoded
    ``[B, N, 5 + nc]`` float32 on the CPU, as ``YOLOv5(x)[0]`` in eval mode.

    onnxruntime runs with ``torch.get_num_threads()`` intra-op threads (one inter-op thread), read
    at each call, so ``torch.set_num_threads`` (the environment's ``detector_threads``) applies to
    both backends alike; one session is kept per thread count.

    Args:
        path: The ``.onnx`` file.
        imgsz: Inference size the Detector letterboxes to (a multiple of the stride); a model with
            a fixed input shape accepts only its own size.
        device: ``auto``, ``cpu``, ``cuda`` or ``cuda:N`` (CUDA needs ``onnxruntime-gpu``).

    Raises:
        WeightsError: Missing or unreadable file, onnxruntime not installed, not a YOLOv5 detector
            export (wrong input/output layout, no class count).
        ConfigError: ``imgsz`` differs from a fixed export's, or an unknown device.
    """

    def __init__(self, path: str | os.PathLike, imgsz: int = 640, device: str | torch.device = "auto") -> None:
        super().__init__()
        self.path = Path(path)
        if not self.path.is_file():
            raise WeightsError(f"weights file not found: {self.path}")
        self._ort = import_onnxruntime()
        self._provider_names = _providers(self._ort, device)
        self._sessions: dict[int, Any] = {}
        session = self._session()
        meta = dict(session.get_modelmeta().custom_metadata_map)
        fmt = meta.get("format")
        if fmt == POLICY_FORMAT:
            raise WeightsError(f"{self.path}: a DQN policy export (Q-network), not detector weights")
        inputs, outputs = session.get_inputs(), session.get_outputs()
        if len(inputs) != 1 or len(inputs[0].shape) != 4 or _dim(inputs[0].shape[1]) not in (3, None):
            shapes = [list(i.shape) for i in inputs]
            raise WeightsError(f"{self.path}: expected one image input [B, 3, H, W], found inputs {shapes}")
        if not outputs or len(outputs[0].shape) != 3:
            raise WeightsError(f"{self.path}: expected a YOLOv5 output [B, N, 5 + nc] before NMS, found "
                               f"{[list(o.shape) for o in outputs]}")
        self._input, self._output = inputs[0].name, outputs[0].name
        no = _dim(outputs[0].shape[2])
        nc_meta = _literal(meta["nc"]) if "nc" in meta else None
        nc = int(nc_meta) if isinstance(nc_meta, int) else (no - 5 if no is not None else None)
        names = _names(_literal(meta["names"]), nc) if "names" in meta else None
        if nc is None and names is not None:
            nc = len(names)
        if nc is None or nc < 1 or (no is not None and no != nc + 5):
            raise WeightsError(f"{self.path}: cannot tell the class count (output {list(outputs[0].shape)}, "
                               f"metadata nc={meta.get('nc')!r})")
        self.nc = nc
        self.names = names or [str(i) for i in range(nc)]
        stride = _literal(meta.get("stride", "32"))
        self.stride_px = int(stride) if isinstance(stride, int | float) else 32
        self.stride = torch.tensor([float(self.stride_px)])  # the largest output stride, as YOLOv5.stride's max
        self.size = str(meta.get("size", "")) or "?"
        shape = inputs[0].shape
        self.fixed_batch = _dim(shape[0])
        h, w = _dim(shape[2]), _dim(shape[3])
        self.fixed_hw: tuple[int, int] | None = (h, w) if h is not None and w is not None else None
        meta_imgsz = _literal(meta.get("imgsz", "null"))
        self.imgsz: int | None = max(self.fixed_hw) if self.fixed_hw else (
            int(meta_imgsz) if isinstance(meta_imgsz, int) else None)
        if self.fixed_hw is not None and int(imgsz) != max(self.fixed_hw):
            fh, fw = self.fixed_hw
            raise ConfigError(f"imgsz: {self.path} was exported for a fixed {fh}x{fw} input, got imgsz {imgsz} "
                              f"(use --imgsz {max(self.fixed_hw)}, or export with --dynamic)")
        self.eval()
        log.info("loaded %s (onnxruntime %s, %s, nc=%d, input %s)", self.path, self._ort.__version__,
                 self._provider_names[0], nc, list(shape))

    @property
    def providers(self) -> list[str]:
        """The execution providers of the session."""
        return self._session().get_providers()

    def _session(self) -> Any:
        threads = max(int(torch.get_num_threads()), 1)
        session = self._sessions.get(threads)
        if session is None:
            opts = self._ort.SessionOptions()
            opts.intra_op_num_threads = threads
            opts.inter_op_num_threads = 1
            # Worker threads sleep after a run instead of spinning, so they leave the cores to the
            # work that comes between two forward passes (PyTorch, the simulator's renderer).
            opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
            opts.log_severity_level = 3  # errors only: no provider chatter on stderr
            try:
                session = self._ort.InferenceSession(str(self.path), sess_options=opts,
                                                     providers=self._provider_names)
            except Exception as exc:  # noqa: BLE001 - onnxruntime raises its own types for any bad file
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                raise WeightsError(f"{self.path}: not a readable ONNX model ({first[:300]})") from None
            self._sessions[threads] = session
        return session

    def _run(self, arr: np.ndarray) -> np.ndarray:
        return self._session().run([self._output], {self._input: arr})[0]

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor]:
        """Decoded predictions ``[B, N, 5 + nc]`` (CPU float32) of ``x`` ``[B, 3, H, W]`` in 0..1."""
        arr = np.ascontiguousarray(x.detach().to("cpu", torch.float32).numpy())
        b, _, h, w = arr.shape
        if self.fixed_hw is not None and (h, w) != self.fixed_hw:
            fh, fw = self.fixed_hw
            if h > fh or w > fw:
                raise ConfigError(f"{self.path}: input {h}x{w} is larger than the exported {fh}x{fw} (export with "
                                  "--dynamic for other input shapes, such as eval --map's val.py batches)")
            padded = np.full((b, 3, fh, fw), PAD_VALUE / 255.0, np.float32)
            padded[:, :, :h, :w] = arr
            arr = padded
        fb = self.fixed_batch
        if fb is None or fb == b:
            out = self._run(arr)
        else:  # a fixed batch size: run chunks of fb, the last one filled up with copies
            parts = []
            for start in range(0, b, fb):
                chunk = arr[start:start + fb]
                n = chunk.shape[0]
                if n < fb:
                    chunk = np.concatenate([chunk, np.repeat(chunk[-1:], fb - n, 0)])
                parts.append(self._run(chunk)[:n])
            out = np.concatenate(parts)
        return (torch.from_numpy(np.ascontiguousarray(out, dtype=np.float32)),)

    def extra_repr(self) -> str:
        shape = f"fixed {self.fixed_hw}" if self.fixed_hw else "dynamic"
        return f"path={self.path}, nc={self.nc}, input={shape}"


__all__ = ["DETECTOR_FORMAT", "POLICY_FORMAT", "OnnxYOLOv5", "import_onnxruntime", "is_onnx_path"]
