"""Reader for any YOLOv5-format dataset: ``data.yaml``, image lists, label files, image sizes.

Image sizes (:func:`image_size`) and the truncation check (:func:`check_image_complete`) live in
:mod:`wtkit.imagefile` and are re-exported here.

Layout (the one YOLOv5 users know)::

    <path>/images/<split>/<stem>.jpg      images (jpg, jpeg, png, bmp, tif, tiff, webp)
    <path>/labels/<split>/<stem>.txt      one row per object: ``class cx cy w h`` normalised to 0..1

``data.yaml`` keys: ``path`` (dataset root; relative to the yaml's folder; default that folder),
``train`` / ``val`` / ``test`` (each a folder of images, a ``.txt`` file listing image paths, or a
list of those; relative to ``path``), ``names`` (a list, or a dict ``{index: name}``) and optionally
``nc`` (must agree with ``names``). A missing label file means the image has no objects.

Used by evaluation, training and ``wtkit detect``; every problem raises
:class:`~wtkit.errors.DataError` (or :class:`~wtkit.errors.ConfigError` for the yaml) naming the
file, and the key or line.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wtkit.config import load_yaml_mapping
from wtkit.errors import ConfigError, DataError
from wtkit.imagefile import check_image_complete as check_image_complete  # re-exported
from wtkit.imagefile import image_size as image_size  # re-exported

IMAGE_SUFFIXES: tuple[str, ...] = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")
"""Image file suffixes recognised in split folders and lists (compared case-insensitively)."""

SPLITS: tuple[str, ...] = ("train", "val", "test")

_COORD_TOL = 1e-4  # normalised coordinates up to this much outside 0..1 are clipped, not refused


@dataclass(frozen=True)
class DataSpec:
    """A parsed ``data.yaml``.

    Attributes:
        yaml_path: the ``data.yaml`` file (absolute).
        root: the dataset root (``path`` resolved against the yaml's folder).
        splits: split name → tuple of image sources, each an image folder or a ``.txt`` list file
            (absolute paths). Only splits present (and not empty/null) in the yaml.
        names: class names, index = class id.
    """

    yaml_path: Path
    root: Path
    splits: Mapping[str, tuple[Path, ...]]
    names: tuple[str, ...]

    @property
    def nc(self) -> int:
        """Number of classes."""
        return len(self.names)

    def sources(self, split: str) -> tuple[Path, ...]:
        """The image sources of ``split``; a :class:`DataError` when the yaml does not define it."""
        if split not in self.splits:
            defined = ", ".join(self.splits) or "none"
            raise DataError(f"{self.yaml_path.name}: split '{split}' is not defined (defined: {defined})")
        return self.splits[split]


def _parse_names(raw: object, where: str) -> tuple[str, ...]:
    if isinstance(raw, Mapping):
        try:
            keys = sorted(int(k) for k in raw)
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: 'names' keys must be class indices 0..n-1, got {list(raw)!r}") from None
        if keys != list(range(len(keys))):
            raise ConfigError(f"{where}: 'names' keys must be 0..{len(keys) - 1} without gaps, got {keys}")
        by_int = {int(k): v for k, v in raw.items()}
        values = [by_int[i] for i in keys]
    elif isinstance(raw, (list, tuple)):
        values = list(raw)
    else:
        raise ConfigError(f"{where}: 'names' must be a list or a mapping of index to name, got {raw!r}")
    if not values:
        raise ConfigError(f"{where}: 'names' is empty (expected at least one class)")
    names = tuple(str(v) for v in values)
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise ConfigError(f"{where}: 'names' lists '{dup}' more than once")
    return names


def load_data_yaml(path: str | os.PathLike) -> DataSpec:
    """Parse a YOLOv5 ``data.yaml``.

    Args:
        path: the yaml file.

    Returns:
        The frozen :class:`DataSpec`. Split sources are resolved to absolute paths but not checked
        for existence here (:func:`list_images` does that).

    Raises:
        ConfigError: unreadable yaml, a missing ``names`` key, bad ``names``/``nc``/split values.
    """
    path = Path(path).resolve()
    data = load_yaml_mapping(path)
    where = path.name
    if "names" not in data:
        raise ConfigError(f"{where}: missing key 'names'")
    names = _parse_names(data["names"], where)
    if data.get("nc") is not None:
        nc = data["nc"]
        if isinstance(nc, bool) or not isinstance(nc, int) or nc != len(names):
            raise ConfigError(f"{where}: 'nc' is {nc!r} but 'names' lists {len(names)} classes")
    raw_root = data.get("path")
    if raw_root is None or raw_root == "":
        root = path.parent
    elif isinstance(raw_root, str):
        root = Path(os.path.expanduser(raw_root))
        root = root if root.is_absolute() else (path.parent / root)
    else:
        raise ConfigError(f"{where}: 'path' must be a folder path, got {raw_root!r}")
    root = Path(os.path.normpath(root))
    splits: dict[str, tuple[Path, ...]] = {}
    for split in SPLITS:
        raw = data.get(split)
        if raw is None or raw == "" or raw == []:
            continue
        items = raw if isinstance(raw, (list, tuple)) else [raw]
        sources = []
        for item in items:
            if not isinstance(item, str) or not item:
                raise ConfigError(f"{where}: '{split}' must be a folder, a .txt list or a list of those, got {raw!r}")
            p = Path(os.path.expanduser(item))
            sources.append(Path(os.path.normpath(p if p.is_absolute() else root / p)))
        splits[split] = tuple(sources)
    return DataSpec(yaml_path=path, root=root, splits=splits, names=names)


def _is_image(p: str) -> bool:
    return os.path.splitext(p)[1].lower() in IMAGE_SUFFIXES


def _images_in_list(list_file: Path, where: str) -> list[str]:
    try:
        lines = list_file.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise DataError(f"{where}: cannot read image list {list_file} ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise DataError(
            f"{where}: image list {list_file} is not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset "
            f"{exc.start}); save it as UTF-8"
        ) from None
    out = []
    for line in lines:
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        p = Path(os.path.expanduser(line))
        out.append(os.path.normpath(p if p.is_absolute() else list_file.parent / p))
    return out


def list_images(spec: DataSpec, split: str) -> list[Path]:
    """All images of ``split``, sorted by path, duplicates removed.

    Folders are searched recursively for files with an :data:`IMAGE_SUFFIXES` suffix; ``.txt``
    lists give one image path per line (relative lines are relative to the list file's folder).

    Raises:
        DataError: the split is not defined, a source does not exist, or it holds no images.
    """
    where = f"{spec.yaml_path.name}: {split}"
    found: set[str] = set()
    for src in spec.sources(split):
        if src.is_dir():
            for dirpath, _dirs, files in os.walk(src, followlinks=True):
                found.update(os.path.join(dirpath, f) for f in files if _is_image(f))
        elif src.is_file() and src.suffix.lower() == ".txt":
            found.update(p for p in _images_in_list(src, where) if _is_image(p))
        elif src.is_file() and _is_image(str(src)):
            found.add(str(src))
        else:
            raise DataError(f"{where}: {src} not found (expected an image folder or a .txt list)")
    if not found:
        sources = ", ".join(str(s) for s in spec.sources(split))
        raise DataError(f"{where}: no images found in {sources} (suffixes: {' '.join(IMAGE_SUFFIXES)})")
    return [Path(p) for p in sorted(found)]


def label_path(image_path: str | os.PathLike) -> Path:
    """The label file of an image: the last ``/images/`` becomes ``/labels/``, suffix ``.txt``.

    An image outside any ``images`` folder has its label file beside it.
    """
    s = os.fspath(image_path)
    sa, sb = f"{os.sep}images{os.sep}", f"{os.sep}labels{os.sep}"
    if sa in s:
        head, tail = s.rsplit(sa, 1)
        s = head + sb + tail
    return Path(os.path.splitext(s)[0] + ".txt")


def read_labels(path: str | os.PathLike, nc: int, dtype: type = np.float32) -> np.ndarray:
    """Read one YOLO label file.

    Rows are ``class cx cy w h`` (normalised to the image, 0..1). A row of ``class x1 y1 x2 y2 ...``
    (a polygon, at least 3 points) is turned into its bounding box. Empty lines are skipped;
    coordinates within 1e-4 outside 0..1 are clipped.

    Args:
        path: the ``.txt`` file; a missing file means no objects.
        nc: number of classes; class ids must be integers in ``0..nc-1``.
        dtype: float type of the result (float32 by default; float64 keeps the text's precision).

    Returns:
        array [n, 5]: class, cx, cy, w, h (normalised).

    Raises:
        DataError: ``"<file>:<line>: ..."`` for a malformed or out-of-range row.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return np.zeros((0, 5), dtype)
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{_short(path)}: cannot read label file ({exc})") from None
    rows = [line.split() for line in text.splitlines()]
    boxes = _valid_box_rows(rows, nc)
    if boxes is None:  # polygons, or a bad row: the line-by-line parser (it names the bad line)
        boxes = _parse_rows(rows, nc, _short(path))
    return boxes.astype(dtype, copy=False)


def read_label_files(paths: list[str | os.PathLike], nc: int) -> list[np.ndarray]:
    """:func:`read_labels` for many files at once (float64), validated in one vectorised pass.

    Args:
        paths: label files (missing files mean no objects).
        nc: number of classes.

    Returns:
        One float64 array [n_i, 5] (class, cx, cy, w, h) per file.

    Raises:
        DataError: as :func:`read_labels`, naming the first bad file and line.
    """
    tokens: list[list[str]] = []
    counts: list[int] = []
    slow: dict[int, np.ndarray] = {}
    for i, p in enumerate(paths):
        try:
            with open(p, encoding="utf-8") as fh:
                rows = [r for r in (line.split() for line in fh) if r]
        except FileNotFoundError:
            rows = []
        except (OSError, UnicodeDecodeError):
            rows = None
        if rows is None or any(len(r) != 5 for r in rows):
            slow[i] = read_labels(p, nc, np.float64)  # raises with the file and line, or parses polygons
            counts.append(0)
            continue
        tokens.extend(rows)
        counts.append(len(rows))
    try:
        a = np.array(tokens, np.float64).reshape(-1, 5)
        bad = np.flatnonzero(~_rows_ok(a, nc))
        suspects = [int(np.searchsorted(np.cumsum(counts), int(bad[0]), side="right"))] if len(bad) else []
    except ValueError:  # a token that is not a number, somewhere
        suspects = [i for i in range(len(paths)) if i not in slow]
    for i in suspects:
        read_labels(paths[i], nc)  # raises the message naming the file and line
    if suspects:
        raise DataError(f"{_short(Path(paths[suspects[0]]))}: malformed label file")
    np.clip(a[:, 1:], 0.0, 1.0, out=a[:, 1:])
    out = np.split(a, np.cumsum(counts)[:-1]) if counts else []
    for i, arr in slow.items():
        out[i] = arr
    return out


def _rows_ok(a: np.ndarray, nc: int) -> np.ndarray:
    """Per row of [n, 5] values: finite, integer class in 0..nc-1, coordinates within 0..1 (+tolerance)."""
    cls, coords = a[:, 0], a[:, 1:]
    return (
        np.isfinite(a).all(1)
        & (cls == np.floor(cls))
        & (cls >= 0)
        & (cls < nc)
        & ((coords >= -_COORD_TOL) & (coords <= 1 + _COORD_TOL)).all(1)
    )


def _valid_box_rows(rows: list[list[str]], nc: int) -> np.ndarray | None:
    """Fast path: every non-empty row has 5 valid values → float64 [n, 5] (clipped), else None."""
    rows = [r for r in rows if r]
    if not rows:
        return np.zeros((0, 5))
    if any(len(r) != 5 for r in rows):
        return None
    try:
        a = np.array(rows, np.float64)
    except ValueError:
        return None
    if not _rows_ok(a, nc).all():
        return None
    np.clip(a[:, 1:], 0.0, 1.0, out=a[:, 1:])
    return a


def _parse_rows(rows: list[list[str]], nc: int, name: str) -> np.ndarray:
    out = []
    for lineno, parts in enumerate(rows, 1):
        if not parts:
            continue
        where = f"{name}:{lineno}"
        line = " ".join(parts)
        try:
            vals = [float(v) for v in parts]
        except ValueError:
            raise DataError(f"{where}: expected numbers 'class cx cy w h', got {line!r}") from None
        if not all(math.isfinite(v) for v in vals):
            raise DataError(f"{where}: non-finite value in {line!r}")
        cls = vals[0]
        if not cls.is_integer() or not 0 <= cls < nc:
            raise DataError(f"{where}: class {parts[0]} out of range (expected an integer 0..{nc - 1})")
        if len(vals) == 5:
            coords = vals[1:]
        elif len(vals) >= 7 and len(vals) % 2 == 1:
            if any(v < -_COORD_TOL or v > 1 + _COORD_TOL for v in vals[1:]):
                raise DataError(f"{where}: polygon coordinates out of range (expected normalised values 0..1)")
            xs, ys = [min(max(v, 0.0), 1.0) for v in vals[1::2]], [min(max(v, 0.0), 1.0) for v in vals[2::2]]
            coords = [(min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2, max(xs) - min(xs), max(ys) - min(ys)]
        else:
            raise DataError(f"{where}: expected 5 values 'class cx cy w h', got {len(vals)}")
        if any(v < -_COORD_TOL or v > 1 + _COORD_TOL for v in coords):
            raise DataError(
                f"{where}: coordinates {' '.join(parts[1:5])} out of range (expected normalised values 0..1)"
            )
        out.append([cls, *(min(max(v, 0.0), 1.0) for v in coords)])
    return np.asarray(out, np.float64).reshape(-1, 5)


def _short(path: Path) -> str:
    """``labels/val/000003.txt`` style name: the last three path parts."""
    return "/".join(path.parts[-3:])
