"""Checkpoints: safe loading of official YOLOv5 files, our own format, transfer and freezing.

Two on-disk formats are read, both with ``torch.load(weights_only=True)``:

* **Ours** (written by :func:`save_checkpoint`): a dict of plain tensors and metadata,
  ``{"format": "wtkit-yolov5", "model": state_dict, "names", "nc", "size", "imgsz", "args",
  "metrics", "epoch", "date", "wtkit_version", ...}`` with the official key names.
* **Official YOLOv5** ``.pt``: a pickled ``models.yolo.DetectionModel`` inside a dict. The pickle's
  classes (``models.yolo.*``, ``models.common.*``, ``torch.nn.modules.*``) are mapped to an inert
  stand-in module through ``torch.serialization.safe_globals``: their parameters and buffers are
  recovered, no code from the file's origin is imported and nothing is executed. A pickle asking for
  any other global (``os.system``, ``builtins.eval``, ...) is refused before unpickling starts.
"""

from __future__ import annotations

import datetime as _dt
import logging
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from wtkit import __version__
from wtkit.config import check_device
from wtkit.detect import pretrained
from wtkit.detect.model import YOLOv5, nc_from_state_dict, size_from_state_dict
from wtkit.errors import ConfigError, WeightsError
from wtkit.fsio import atomic_torch_save

log = logging.getLogger(__name__)

FORMAT = "wtkit-yolov5"
FORMAT_VERSION = 1
HEAD_PREFIX = "model.24.m."


class _StandIn(nn.Module):
    """Inert stand-in for every pickled module class: keeps parameters, buffers and attributes only."""

    def forward(self, *args: Any, **kwargs: Any) -> Any:
        raise TypeError("a stand-in for a pickled YOLOv5 module cannot run; load it into YOLOv5 instead")


def _path_stand_in(*parts: str) -> str:
    """Stand-in for ``pathlib.PosixPath``/``WindowsPath`` in pickled training options: a plain string."""
    return "/".join(str(p) for p in parts)


_MODULE_GLOBALS = (
    "models.yolo.DetectionModel",
    "models.yolo.Model",
    "models.yolo.Detect",
    "models.common.Conv",
    "models.common.C3",
    "models.common.Bottleneck",
    "models.common.SPPF",
    "models.common.Concat",
    "torch.nn.modules.conv.Conv2d",
    "torch.nn.modules.batchnorm.BatchNorm2d",
    "torch.nn.modules.activation.SiLU",
    "torch.nn.modules.pooling.MaxPool2d",
    "torch.nn.modules.upsampling.Upsample",
    "torch.nn.modules.container.Sequential",
    "torch.nn.modules.container.ModuleList",
)


def _official_safe_globals() -> list[tuple[Any, str]]:
    """(object, pickled global name) pairs allowed when reading an official checkpoint."""
    import numpy as np

    pairs: list[tuple[Any, str]] = [(_StandIn, name) for name in _MODULE_GLOBALS]
    pairs += [(_path_stand_in, "pathlib.PosixPath"), (_path_stand_in, "pathlib.WindowsPath")]
    # Un-stripped training checkpoints hold numpy scalars/arrays (best_fitness); these rebuild data only.
    try:
        from numpy._core import multiarray
    except ImportError:  # numpy 1.x
        from numpy.core import multiarray

    for mod in ("numpy.core.multiarray", "numpy._core.multiarray"):
        pairs += [(multiarray._reconstruct, f"{mod}._reconstruct"), (multiarray.scalar, f"{mod}.scalar")]
    pairs += [(np.ndarray, "numpy.ndarray"), (np.dtype, "numpy.dtype")]
    # numpy >= 1.25 builds dtypes as per-type classes (numpy.dtypes.Float64DType, ...): numeric ones only
    for code in "?bBhHiIlLqQefdFD":
        cls = type(np.dtype(code))
        if cls is not np.dtype:
            pairs.append((cls, f"numpy.dtypes.{cls.__name__}"))
    return pairs


_GLOBAL_IN_MESSAGE = re.compile(r"GLOBAL ([\w.]+)")


def _py3_name(full_name: str) -> str:
    """Python 3 name of a global written by protocol-2 pickles (``commands.Popen`` → ``subprocess.Popen``)."""
    import _compat_pickle

    module, _, name = full_name.rpartition(".")
    if (module, name) in _compat_pickle.NAME_MAPPING:
        module, name = _compat_pickle.NAME_MAPPING[(module, name)]
    elif module in _compat_pickle.IMPORT_MAPPING:
        module = _compat_pickle.IMPORT_MAPPING[module]
    return f"{module}.{name}"


def _first_reason(exc: BaseException) -> str:
    """The informative line of a torch.load error (its weights-only unpickler detail when present)."""
    text = str(exc).strip()
    marker = "WeightsUnpickler error:"
    if marker in text:
        text = text.split(marker, 1)[1].strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _torch_load(path: Path) -> Any:
    """``torch.load(weights_only=True)`` with the official stand-ins; refuses any other global by name."""
    with torch.serialization.safe_globals(_official_safe_globals()):
        try:
            unsafe = sorted({_py3_name(g) for g in torch.serialization.get_unsafe_globals_in_checkpoint(str(path))})
        except ValueError:
            unsafe = []  # not a zip checkpoint (legacy format): the restricted unpickler below still guards
        except Exception as exc:
            raise WeightsError(f"{path}: not a readable torch checkpoint ({exc})") from None
        if unsafe:
            raise WeightsError(
                f"{path}: refusing to load, the pickle asks for global(s) {', '.join(unsafe)} "
                "that are not part of a YOLOv5 checkpoint"
            )
        try:
            return torch.load(str(path), map_location="cpu", weights_only=True)
        except Exception as exc:  # UnpicklingError, RuntimeError (bad zip), EOFError, ...
            found = _GLOBAL_IN_MESSAGE.search(str(exc))
            if found:
                raise WeightsError(
                    f"{path}: refusing to load, the pickle asks for global {_py3_name(found.group(1))} "
                    "that is not part of a YOLOv5 checkpoint"
                ) from None
            raise WeightsError(f"{path}: cannot read checkpoint ({_first_reason(exc)})") from None


def _names_list(names: Any, nc: int) -> list[str]:
    if isinstance(names, Mapping):
        return [str(names.get(i, names.get(str(i), i))) for i in range(nc)]
    if isinstance(names, Sequence) and not isinstance(names, str) and len(names) == nc:
        return [str(n) for n in names]
    return [str(i) for i in range(nc)]


def _from_official(obj: Mapping[str, Any], path: Path) -> dict[str, Any]:
    net = obj.get("ema") or obj.get("model")
    if not isinstance(net, nn.Module):
        raise WeightsError(f"{path}: checkpoint has no 'model' or 'ema' network")
    state_dict = {k: v for k, v in net.state_dict().items()}
    sd_keys = [k for k in state_dict if not k.startswith("model.")]
    if sd_keys:
        raise WeightsError(f"{path}: unexpected state_dict keys such as {sd_keys[0]!r}")
    nc = nc_from_state_dict(state_dict)
    yaml_cfg = getattr(net, "yaml", None)
    return {
        "format": "yolov5",
        "model": state_dict,
        "nc": nc,
        "names": _names_list(getattr(net, "names", None), nc),
        "size": size_from_state_dict(state_dict),
        "yaml": dict(yaml_cfg) if isinstance(yaml_cfg, Mapping) else None,
        "epoch": obj.get("epoch"),
        "date": obj.get("date"),
        "imgsz": None,
    }


def load_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """Read a checkpoint safely (never executes code from the file).

    Args:
        path: An official YOLOv5 v6/v7 ``.pt``, one of ours, or a bare ``state_dict`` file.

    Returns:
        A dict with at least ``model`` (state_dict, official key names, dtypes as stored), ``names``
        (list of str), ``nc``, ``size`` (n/s/m/l/x), ``imgsz`` (int or None) and ``format``
        (``"wtkit-yolov5"``, ``"yolov5"`` or ``"state_dict"``); our files keep all their metadata.

    Raises:
        WeightsError: Missing/unreadable file, a refused pickle global, or not a YOLOv5 v6+ model.
    """
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"weights file not found: {path}")
    obj = _torch_load(path)
    try:
        if isinstance(obj, Mapping) and obj.get("format") == FORMAT:
            ckpt = dict(obj)
            state_dict = ckpt["model"]
            ckpt["size"] = ckpt.get("size") or size_from_state_dict(state_dict)
            ckpt["nc"] = nc = int(ckpt.get("nc") or nc_from_state_dict(state_dict))
            ckpt["names"] = _names_list(ckpt.get("names"), nc)
            return ckpt
        if isinstance(obj, Mapping) and isinstance(obj.get("model") or obj.get("ema"), nn.Module):
            return _from_official(obj, path)
        state_dict = obj.get("model") if isinstance(obj, Mapping) and isinstance(obj.get("model"), Mapping) else obj
        if isinstance(state_dict, Mapping) and all(isinstance(v, torch.Tensor) for v in state_dict.values()):
            nc = nc_from_state_dict(state_dict)
            return {
                "format": "state_dict",
                "model": dict(state_dict),
                "nc": nc,
                "names": _names_list(obj.get("names") if isinstance(obj, Mapping) else None, nc),
                "size": size_from_state_dict(state_dict),
                "imgsz": None,
            }
    except (KeyError, ValueError, TypeError) as exc:
        raise WeightsError(f"{path}: not a YOLOv5 v6+ detection checkpoint ({exc})") from None
    raise WeightsError(f"{path}: not a YOLOv5 checkpoint (found {type(obj).__name__})")


def _plain(value: Any) -> Any:
    """Metadata as plain Python (dict/list/str/int/float/bool/None) so ``weights_only`` can read it."""
    if is_dataclass(value) and not isinstance(value, type):
        value = asdict(value)
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set):
        return [_plain(v) for v in value]
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, torch.Tensor):
        return value.detach().cpu()
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return value.item()
    return str(value)


def save_checkpoint(
    path: str | os.PathLike,
    model: YOLOv5,
    *,
    names: Sequence[str],
    imgsz: int,
    size: str | None = None,
    args: Any = None,
    metrics: Mapping[str, float] | None = None,
    epoch: int | None = None,
    half: bool = True,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write our checkpoint format atomically (readable with ``torch.load(weights_only=True)``).

    Args:
        path: Output file.
        model: An unfused :class:`YOLOv5` (its state_dict keeps the official key names).
        names: Class names, one per class.
        imgsz: Training/inference image size in pixels.
        size: Model size letter; defaults to ``model.size``.
        args: Training configuration (a dataclass or mapping; stored as plain values).
        metrics: Validation metrics (``{"map50": ..., "map50_95": ...}``).
        epoch: Epoch the weights come from.
        half: Store floating tensors as float16 (the ``anchors`` buffer stays float32).
        extra: More top-level keys (e.g. optimizer state for resuming); tensors and plain values only.

    Returns:
        The written path.
    """
    if getattr(model, "is_fused", False):
        raise ValueError("save_checkpoint needs an unfused model (fused BatchNorm changes the keys)")
    names = [str(n) for n in names]
    if len(names) != model.nc:
        raise ValueError(f"names has {len(names)} entries but the model has nc={model.nc}")
    state_dict = {}
    for key, value in model.state_dict().items():
        value = value.detach().to("cpu", copy=True).contiguous()  # files independent of the memory format
        if half and value.is_floating_point() and not key.endswith("anchors"):
            value = value.half()
        state_dict[key] = value
    ckpt: dict[str, Any] = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "model": state_dict,
        "names": names,
        "nc": model.nc,
        "size": size or model.size,
        "imgsz": int(imgsz),
        "args": _plain(args),
        "metrics": _plain(dict(metrics or {})),
        "epoch": epoch,
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "wtkit_version": __version__,
    }
    for key, value in (extra or {}).items():
        if key in ckpt:
            raise ValueError(f"extra key {key!r} clashes with a checkpoint field")
        ckpt[key] = value
    return atomic_torch_save(path, ckpt)


def transfer_state_dict(model: nn.Module, state_dict: Mapping[str, torch.Tensor]) -> tuple[int, int]:
    """Copy every entry whose key and shape match the model; leave the others as initialised.

    When only the class count differs, exactly the six ``model.24.m.*`` head tensors are skipped.

    Returns:
        ``(loaded, skipped)``: entries copied, model entries left untouched.
    """
    own = model.state_dict()
    matched = {k: v for k, v in state_dict.items() if k in own and own[k].shape == v.shape}
    with torch.no_grad():
        for key, value in matched.items():
            own[key].copy_(value)
    skipped = len(own) - len(matched)
    log.info("transferred %d/%d state_dict entries (%d skipped: shape or name differs)", len(matched), len(own),
             skipped)
    return len(matched), skipped


def resolve_weights(spec: str | os.PathLike, weights_dir: str | os.PathLike | None = None) -> Path:
    """Local path for a weights spec: an existing file, a hub name (``yolov5s``) or a URL.

    Hub names and URLs are downloaded into the cache on first use (see :mod:`wtkit.detect.pretrained`).
    """
    text = os.fspath(spec)
    path = Path(text).expanduser()
    if path.is_file():
        return path
    if text in pretrained.HUB_WEIGHTS or pretrained.is_url(text):
        return pretrained.fetch(text, weights_dir)[0]
    hub = ", ".join(pretrained.HUB_WEIGHTS)
    stem = Path(text).stem
    hint = f"; to download the official weights pass the hub name {stem!r}" if stem in pretrained.HUB_WEIGHTS else ""
    raise WeightsError(f"weights {text!r}: no such file, and not a hub name ({hub}) or URL{hint}")


def select_device(device: str | torch.device = "auto", local_rank: int = 0, *, field: str = "device") -> torch.device:
    """The ``torch.device`` for a device name: the one resolver of every command (detect, eval, training, the env).

    Args:
        device: ``"auto"`` (CUDA when available, else the CPU), ``"cpu"``, ``"cuda"``, ``"cuda:N"``
            or a ``torch.device``.
        local_rank: the GPU that ``"auto"`` and ``"cuda"`` pick (a distributed run's local rank).
        field: the config field or option named in errors.

    Raises:
        ConfigError: an unknown name, CUDA asked for where there is none, or a GPU index that does
            not exist (one line naming ``field`` and the value).
    """
    if isinstance(device, torch.device):
        if device.type != "cuda":
            return device
        spec = "cuda" if device.index is None else f"cuda:{device.index}"
    else:
        spec = check_device(field, device)
    if spec == "cpu" or (spec == "auto" and not torch.cuda.is_available()):
        return torch.device("cpu")
    hint = "--device cpu" if field == "device" else f"{field}: cpu"
    if not torch.cuda.is_available():
        raise ConfigError(f"{field}: {spec!r} requested but CUDA is not available (use {hint})")
    index = local_rank if spec in ("auto", "cuda") else int(spec.split(":")[1])
    count = torch.cuda.device_count()
    if index >= count:
        raise ConfigError(f"{field}: cuda:{index} does not exist ({count} GPU(s) visible)")
    return torch.device(f"cuda:{index}")


def load_model(
    spec: str | os.PathLike,
    nc: int | None = None,
    device: str | torch.device = "cpu",
    *,
    weights_dir: str | os.PathLike | None = None,
) -> YOLOv5:
    """Build a :class:`YOLOv5` from a checkpoint: eval mode, float32, unfused.

    Args:
        spec: Local path, hub name (``yolov5n`` … ``yolov5x``, downloaded on first use) or URL.
        nc: Class count; when it differs from the checkpoint's, matching tensors are transferred and
            the six ``model.24.m.*`` head tensors keep their fresh initialisation.
        device: ``"cpu"``, ``"cuda"``, ``"cuda:0"`` or ``"auto"``.
        weights_dir: Cache folder for hub downloads (else ``$WTKIT_WEIGHTS_DIR`` or torch.hub's).

    Raises:
        WeightsError: The weights cannot be found, downloaded, verified or safely read.
    """
    path = resolve_weights(spec, weights_dir)
    ckpt = load_checkpoint(path)
    ckpt_nc = int(ckpt["nc"])
    target_nc = ckpt_nc if nc is None else int(nc)
    names = ckpt["names"] if target_nc == ckpt_nc else None
    model = YOLOv5(ckpt["size"], nc=target_nc, names=names)
    if target_nc == ckpt_nc:
        try:
            model.load_state_dict(ckpt["model"], strict=True)
        except RuntimeError as exc:
            first = str(exc).strip().splitlines()[0]
            raise WeightsError(f"{path}: not a standard YOLOv5{ckpt['size']} v6+ model ({first})") from None
        log.info("loaded %s (yolov5%s, nc=%d)", path, ckpt["size"], target_nc)
    else:
        loaded, skipped = transfer_state_dict(model, ckpt["model"])
        log.info("loaded %s into yolov5%s nc=%d: %d entries loaded, %d skipped (head re-initialised)",
                 path, ckpt["size"], target_nc, loaded, skipped)
    known = pretrained.HUB_WEIGHTS.get(os.fspath(spec))
    if known is not None and target_nc == known.classes and model.num_params() != known.params:
        raise WeightsError(f"{path}: {model.num_params()} parameters, expected {known.params} for {known.name}")
    model.imgsz = ckpt.get("imgsz")
    return model.float().eval().to(select_device(device))


def freeze(model: nn.Module, n: int | Sequence[int]) -> list[str]:
    """Freeze layers by index, as YOLOv5's ``--freeze``.

    Args:
        model: A :class:`YOLOv5` (parameter names ``model.<i>.…``).
        n: One int N freezes layers ``0 … N−1`` (10 = the backbone incl. SPPF); a sequence freezes
            exactly those indices. Every other parameter is made trainable.

    Returns:
        Names of the frozen parameters (``requires_grad=False``).
    """
    indices = range(n) if isinstance(n, int) else [int(i) for i in n]
    prefixes = tuple(f"model.{i}." for i in indices)  # trailing dot: model.1. never matches model.10.
    frozen, count = [], 0
    for name, param in model.named_parameters():
        param.requires_grad_(True)
        if prefixes and name.startswith(prefixes):
            param.requires_grad_(False)
            frozen.append(name)
            count += param.numel()
    log.info("froze %d parameter tensors (%d parameters)", len(frozen), count)
    return frozen
