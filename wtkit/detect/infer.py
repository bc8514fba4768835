"""Inference: :class:`Detector` (letterbox → YOLOv5 → NMS → original-image boxes) and :class:`Detections`.

``Detector(weights).predict(images)`` is the one inference entry point, used by ``wtkit detect``,
the evaluator and the RL perception. Images are file paths or numpy arrays: HxW (grey), HxWx1,
HxWx3 (BGR by default, or RGB) or HxWx4 (alpha dropped), ``uint8``, ``uint16`` or float in 0..1.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from wtkit.detect.boxes import PAD_VALUE, LetterboxInfo, letterbox, letterbox_target, scale_boxes
from wtkit.detect.onnx_backend import OnnxYOLOv5, is_onnx_path
from wtkit.detect.postprocess import nms
from wtkit.detect.weights import load_model, select_device
from wtkit.errors import ConfigError, DataError

log = logging.getLogger(__name__)

ImageInput = str | os.PathLike | np.ndarray


@dataclass(frozen=True, eq=False)
class Detections:
    """Detections of one image, in original-image pixels.

    Attributes:
        xyxy: ``[n, 4]`` float32 boxes (x1, y1, x2, y2), pixels of the original image.
        conf: ``[n]`` float32 confidences (objectness × class probability), descending.
        cls: ``[n]`` int64 class ids.
        names: Class names of the model (index = class id).
        image_shape: Original image ``(h, w)``.
        source: The image's path when it was read from a file.
    """

    xyxy: np.ndarray
    conf: np.ndarray
    cls: np.ndarray
    names: tuple[str, ...]
    image_shape: tuple[int, int]
    source: str | None = None

    def __len__(self) -> int:
        return int(self.conf.shape[0])

    def _rows(self) -> list[tuple[list[float], float, int]]:
        return list(zip(self.xyxy.tolist(), self.conf.tolist(), self.cls.tolist(), strict=True))

    @property
    def class_names(self) -> list[str]:
        """Name of each detection's class."""
        return [self.names[int(c)] for c in self.cls]

    def to_coco(self, image_id: int | str) -> list[dict[str, Any]]:
        """COCO results rows: ``image_id``, ``category_id`` (class index), ``bbox`` [x, y, w, h] px, ``score``."""
        rows = []
        for (x1, y1, x2, y2), score, c in self._rows():
            bbox = [round(x1, 3), round(y1, 3), round(x2 - x1, 3), round(y2 - y1, 3)]
            rows.append({"image_id": image_id, "category_id": int(c), "bbox": bbox, "score": round(score, 5)})
        return rows

    def to_yolo_lines(self, with_conf: bool = False) -> list[str]:
        """YOLO label rows ``cls cx cy w h [conf]`` normalised by the image size."""
        h, w = self.image_shape
        lines = []
        for (x1, y1, x2, y2), score, c in self._rows():
            vals = [(x1 + x2) / 2 / w, (y1 + y2) / 2 / h, (x2 - x1) / w, (y2 - y1) / h]
            row = f"{int(c)} " + " ".join(f"{v:.6f}" for v in vals)
            lines.append(row + (f" {score:.5f}" if with_conf else ""))
        return lines


def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image file unchanged (BGR/BGRA/grey, 8 or 16 bit); handles non-ASCII paths.

    Raises:
        DataError: The file is missing or not a decodable image.
    """
    import cv2

    path = Path(path)
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as exc:
        raise DataError(f"cannot read image {path}: {exc.strerror or exc}") from None
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise DataError(f"cannot decode image {path} (not an image file or corrupt)")
    return img


def to_rgb(img: np.ndarray, channels: str = "bgr") -> np.ndarray:
    """Normalise an image array to HxWx3 RGB, ``uint8`` or float32 in 0..1 (16-bit and floats).

    Args:
        img: HxW, HxWx1, HxWx3 or HxWx4 array; uint8, uint16 or float (0..1).
        channels: Channel order of 3/4-channel input, ``"bgr"`` (OpenCV) or ``"rgb"``.
    """
    if channels not in ("bgr", "rgb"):
        raise ConfigError(f"channels: got {channels!r}, expected 'bgr' or 'rgb'")
    if not isinstance(img, np.ndarray) or img.ndim not in (2, 3) or min(img.shape[:2]) < 1:
        shape = getattr(img, "shape", None)
        raise DataError(f"expected an image array HxW or HxWxC, got {type(img).__name__} with shape {shape}")
    if img.ndim == 3 and img.shape[2] not in (1, 3, 4):
        raise DataError(f"expected 1, 3 or 4 channels, got an image of shape {img.shape}")
    if img.dtype == np.uint16:
        img = img.astype(np.float32) / 65535.0
    elif img.dtype.kind == "f":
        img = np.clip(img.astype(np.float32, copy=False), 0.0, 1.0)
    elif img.dtype != np.uint8:
        raise DataError(f"unsupported image dtype {img.dtype} (expected uint8, uint16 or float in 0..1)")
    if img.ndim == 2 or img.shape[2] == 1:
        gray = img.reshape(img.shape[0], img.shape[1])
        return np.repeat(gray[:, :, None], 3, axis=2)
    rgb = img[:, :, :3]
    if channels == "bgr":
        rgb = rgb[:, :, ::-1]
    return np.ascontiguousarray(rgb)


class Detector:
    """YOLOv5 inference on images of any size.

    Args:
        weights: Checkpoint path, hub name (``yolov5s``), URL, an ONNX export (``*.onnx``, run with
            onnxruntime: :mod:`wtkit.detect.onnx_backend`), or an in-memory :class:`YOLOv5` (used as
            is: not fused, its train/eval mode restored after each call).
        imgsz: Inference size (long side, rounded up to a multiple of 32).
        conf: Confidence threshold for NMS.
        iou: IoU threshold for NMS.
        max_det: Maximum detections per image.
        device: ``"auto"`` (CUDA when available), ``"cpu"``, ``"cuda"``, ``"cuda:1"``.
        half: float16 inference (CUDA only; ignored with a warning on CPU).
        agnostic: Class-agnostic NMS.
        multi_label: Several labels per box (as used for mAP evaluation).
        classes: Keep only these class ids.
        channels_last: NHWC memory format; None uses it on CPU (measured faster there).
        weights_dir: Cache folder for hub downloads.
        compile: Compile the fused model with ``torch.compile`` (inductor, weights frozen as
            constants). On a 2-core CPU this measured 1.1x faster than eager at batch 1
            (``benchmarks/results/detect.json``) but costs 15-22 s for the first call of each input
            shape, so it pays off only for long runs (large folders, videos). Needs a C++ compiler;
            when compilation fails the Detector warns once and runs eagerly.
    """

    def __init__(
        self,
        weights: str | os.PathLike | nn.Module,
        imgsz: int = 640,
        conf: float = 0.25,
        iou: float = 0.45,
        max_det: int = 300,
        device: str | torch.device = "auto",
        half: bool = False,
        *,
        agnostic: bool = False,
        multi_label: bool = False,
        classes: Sequence[int] | None = None,
        channels_last: bool | None = None,
        weights_dir: str | os.PathLike | None = None,
        compile: bool = False,
    ) -> None:
        if not 0.0 <= conf <= 1.0:
            raise ConfigError(f"conf: got {conf}, expected a value in [0, 1]")
        if not 0.0 <= iou <= 1.0:
            raise ConfigError(f"iou: got {iou}, expected a value in [0, 1]")
        if int(imgsz) < 32:
            raise ConfigError(f"imgsz: got {imgsz}, expected >= 32")
        self.stride = 32
        self.imgsz = int(-(-int(imgsz) // self.stride) * self.stride)
        if self.imgsz != int(imgsz):
            log.warning("imgsz %d is not a multiple of %d; using %d", imgsz, self.stride, self.imgsz)
        self.conf, self.iou, self.max_det = float(conf), float(iou), int(max_det)
        self.agnostic, self.multi_label = agnostic, multi_label
        self.classes = None if classes is None else tuple(int(c) for c in classes)
        if isinstance(weights, nn.Module):  # used as is: device, dtype and memory format kept
            self.model = weights
            self._owned = False
            param = next(weights.parameters())
            self.device = param.device
            self.half = param.dtype == torch.float16
            self.channels_last = False
        elif is_onnx_path(weights):  # onnxruntime runs the forward pass; letterbox and NMS stay the same
            if compile:
                raise ConfigError("compile: not available for ONNX weights (onnxruntime optimises the graph itself)")
            if half:
                log.warning("half precision is not used with ONNX weights; running the float32 export")
            self.model = OnnxYOLOv5(weights, imgsz=self.imgsz, device=device)
            self.stride = self.model.stride_px
            self._owned, self.half, self.channels_last = True, False, False
            self.device = torch.device("cpu")  # onnxruntime takes and returns host arrays
        else:
            self.device = select_device(device)
            self.model = load_model(weights, device=self.device, weights_dir=weights_dir).fuse()
            self._owned = True
            self.half = bool(half) and self.device.type == "cuda"
            if half and not self.half:
                log.warning("half precision needs CUDA; running float32 on %s", self.device)
            if self.half:
                self.model.half()
            self.channels_last = self.device.type == "cpu" if channels_last is None else bool(channels_last)
            if self.channels_last:
                self.model.to(memory_format=torch.channels_last)
        self.names: tuple[str, ...] = tuple(getattr(self.model, "names", None) or
                                            [str(i) for i in range(self.model.nc)])
        self.nc: int = int(self.model.nc)
        self._compiled: Any = None
        if compile:
            if not self._owned:
                raise ConfigError("compile: needs weights the Detector loads itself (a path or hub name), "
                                  "not an in-memory model that may still change")
            self._compiled = torch.compile(self.model, dynamic=False, options={"freezing": True})

    @property
    def compiled(self) -> bool:
        """Whether forward passes go through the compiled model (False after a failed compilation)."""
        return self._compiled is not None

    def _forward(self, x: torch.Tensor) -> torch.Tensor:
        if self._compiled is not None:
            try:
                return self._compiled(x)[0]
            except Exception as exc:  # noqa: BLE001 - any compiler failure falls back to eager
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                log.warning("torch.compile failed (%s); running the detector eagerly", first[:200])
                self._compiled = None
        return self.model(x)[0]

    # ------------------------------------------------------------------ low level
    def preprocess(
        self, images: Sequence[np.ndarray], channels: str = "bgr"
    ) -> tuple[torch.Tensor, list[LetterboxInfo]]:
        """Letterbox a list of arrays into one CPU batch ``[B, 3, H, W]`` (RGB).

        The batch is ``uint8`` when every image is 8-bit (converted to float on the device later),
        else float32 in 0..1. All images share one padded shape: the stride-aligned minimum that
        holds every resized image.
        """
        return self._letterbox_batch([to_rgb(im, channels) for im in images])

    def _letterbox_batch(self, rgbs: list[np.ndarray]) -> tuple[torch.Tensor, list[LetterboxInfo]]:
        target = letterbox_target([im.shape[:2] for im in rgbs], self.imgsz, self.stride)
        all_8bit = all(im.dtype == np.uint8 for im in rgbs)
        boxed, infos = [], []
        for im in rgbs:
            pad = PAD_VALUE if im.dtype == np.uint8 else PAD_VALUE / 255.0
            out, info = letterbox(im, self.imgsz, self.stride, target=target, pad_value=pad)
            if out.dtype == np.uint8 and not all_8bit:
                out = out.astype(np.float32) / 255.0
            boxed.append(out)
            infos.append(info)
        batch = torch.from_numpy(np.stack(boxed)).permute(0, 3, 1, 2)  # NCHW view of NHWC memory
        return batch, infos

    def predict_tensor(
        self, batch: torch.Tensor, infos: Sequence[LetterboxInfo] | None = None
    ) -> list[torch.Tensor]:
        """Run the model and NMS on a letterboxed batch.

        Args:
            batch: ``[B, 3, H, W]`` RGB, float in 0..1 or uint8 (H, W multiples of 32).
            infos: Per-image letterbox info; when given, boxes are mapped to original-image pixels.

        Returns:
            Per image a CPU float32 tensor ``[n, 6]`` (x1, y1, x2, y2, conf, cls).
        """
        model = self.model
        was_training = model.training
        dtype = torch.float16 if self.half else torch.float32
        fmt = torch.channels_last if self.channels_last else torch.contiguous_format
        x = batch.to(self.device, non_blocking=True)
        x = x.to(dtype) / 255.0 if x.dtype == torch.uint8 else x.to(dtype)
        x = x.contiguous(memory_format=fmt)
        try:
            model.eval()
            with torch.inference_mode():
                pred = self._forward(x)
                dets = nms(pred.float(), self.conf, self.iou, multi_label=self.multi_label,
                           agnostic=self.agnostic, max_det=self.max_det, classes=self.classes)
        finally:
            model.train(was_training)
        dets = [d.cpu() for d in dets]
        if infos is not None:
            dets = [torch.cat((scale_boxes(d[:, :4], info), d[:, 4:]), 1)
                    for d, info in zip(dets, infos, strict=True)]
        return dets

    # ------------------------------------------------------------------ entry point
    def predict(
        self, images: ImageInput | Iterable[ImageInput], channels: str = "bgr", batch_size: int = 8
    ) -> list[Detections]:
        """Detect objects in images.

        Args:
            images: One image or a list: file paths (read as stored, BGR) or numpy arrays.
            channels: Channel order of the numpy arrays, ``"bgr"`` or ``"rgb"``.
            batch_size: Images per forward pass.

        Returns:
            One :class:`Detections` per image, boxes in original-image pixels.
        """
        if isinstance(images, np.ndarray | str | os.PathLike):
            images = [images]
        items = list(images)
        results: list[Detections] = []
        for start in range(0, len(items), max(int(batch_size), 1)):
            chunk = items[start:start + max(int(batch_size), 1)]
            arrays, orders, sources = [], [], []
            for item in chunk:
                if isinstance(item, str | os.PathLike):
                    arrays.append(read_image(item))
                    orders.append("bgr")
                    sources.append(os.fspath(item))
                else:
                    arrays.append(item)
                    orders.append(channels)
                    sources.append(None)
            rgbs = [to_rgb(a, o) for a, o in zip(arrays, orders, strict=True)]
            batch, infos = self._letterbox_batch(rgbs)
            for det, info, src in zip(self.predict_tensor(batch, infos), infos, sources, strict=True):
                results.append(
                    Detections(
                        xyxy=det[:, :4].numpy().astype(np.float32),
                        conf=det[:, 4].numpy().astype(np.float32),
                        cls=det[:, 5].numpy().astype(np.int64),
                        names=self.names,
                        image_shape=info.shape,
                        source=src,
                    )
                )
        return results

    def __repr__(self) -> str:
        kind = type(self.model).__name__
        size = getattr(self.model, "size", "?")
        return f"Detector({kind}{size}, nc={self.nc}, imgsz={self.imgsz}, device={self.device})"


__all__ = ["Detections", "Detector", "read_image", "to_rgb"]
