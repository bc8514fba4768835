"""Where every file of a generated dataset lives, and how an output folder is prepared.

::

    DIR/config.yaml                       resolved GenConfig (written first)
    DIR/images/<split>/<stem>.jpg         RGB images (or .png)
    DIR/labels/<split>/<stem>.txt         YOLO labels ``class cx cy w h``
    DIR/depth/<split>/<stem>.png          optional depth (uint16 cm)
    DIR/masks/<split>/<stem>.png          optional part-id masks (uint16, id + 1)
    DIR/.records/<stem>.json              per-image record (written last; marks the image done)
    DIR/manifest.jsonl                    one record per image, sorted by index   ┐
    DIR/annotations/instances_<split>.json COCO                                   │ written when
    DIR/stats.json                        counts and box sizes                    │ every record
    DIR/preview.jpg                       4x4 mosaic with labels                  │ is present
    DIR/data.yaml                         YOLOv5 dataset file (written last)      ┘
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from wtkit.errors import ConfigError
from wtkit.fsio import is_temp_file

Mode = Literal["new", "resume", "overwrite"]

OUTPUT_DIRS: tuple[str, ...] = ("images", "labels", "depth", "masks", "annotations", ".records")
OUTPUT_FILES: tuple[str, ...] = ("config.yaml", "manifest.jsonl", "stats.json", "preview.jpg", "data.yaml")


def stem_of(index: int, num_images: int) -> str:
    """File stem of image ``index``: the zero-padded index, at least 6 digits (``000042``)."""
    return f"{index:0{max(6, len(str(num_images - 1)))}d}"


@dataclass(frozen=True)
class Layout:
    """Paths of one dataset folder.

    Attributes:
        root: the dataset folder (absolute).
        image_suffix: ``.jpg`` or ``.png``.
    """

    root: Path
    image_suffix: str = ".jpg"

    def image(self, split: str, stem: str) -> Path:
        return self.root / "images" / split / f"{stem}{self.image_suffix}"

    def label(self, split: str, stem: str) -> Path:
        return self.root / "labels" / split / f"{stem}.txt"

    def depth(self, split: str, stem: str) -> Path:
        return self.root / "depth" / split / f"{stem}.png"

    def mask(self, split: str, stem: str) -> Path:
        return self.root / "masks" / split / f"{stem}.png"

    def record(self, stem: str) -> Path:
        return self.root / ".records" / f"{stem}.json"

    def annotations(self, split: str) -> Path:
        return self.root / "annotations" / f"instances_{split}.json"

    @property
    def config(self) -> Path:
        return self.root / "config.yaml"

    @property
    def manifest(self) -> Path:
        return self.root / "manifest.jsonl"

    @property
    def stats(self) -> Path:
        return self.root / "stats.json"

    @property
    def preview(self) -> Path:
        return self.root / "preview.jpg"

    @property
    def data_yaml(self) -> Path:
        return self.root / "data.yaml"

    def done_stems(self) -> set[str]:
        """Stems whose record exists (those images are complete)."""
        folder = self.root / ".records"
        if not folder.is_dir():
            return set()
        return {p.stem for p in folder.iterdir() if p.suffix == ".json" and not is_temp_file(p)}

    def remove_temp_files(self, shard: tuple[int, int] = (0, 1)) -> int:
        """Delete temporary files left by a killed run in the folders gen-data writes; return the count.

        With ``shard=(I, N)``, ``N > 1``, only the temporary files of this shard's images are deleted:
        other shards writing into the same folder at the same time keep theirs.
        """
        shard_i, shard_n = shard

        def mine(path: Path) -> bool:
            stem = path.name[1:].split(".", 1)[0]  # fsio names them ".<file name>.<pid>-<n>.tmp" (or a random part)
            if stem.isdigit():
                return int(stem) % shard_n == shard_i
            return shard_n == 1

        candidates = [p for p in self.root.glob(".*.tmp")]
        for name in OUTPUT_DIRS:
            folder = self.root / name
            if folder.is_dir():
                candidates += [Path(d) / f for d, _, files in os.walk(folder) for f in files]
        removed = 0
        for path in candidates:
            if is_temp_file(path) and mine(path):
                path.unlink(missing_ok=True)
                removed += 1
        return removed


def _is_dataset(root: Path) -> bool:
    return (root / "config.yaml").is_file() or (root / ".records").is_dir()


def check_out_dir(root: Path, mode: Mode) -> bool:
    """Validate the output folder for ``mode`` without changing anything in it.

    Returns:
        Whether the folder already holds (part of) a dataset that ``mode`` continues or replaces.

    Raises:
        ConfigError: naming ``--out`` and the path, when the folder cannot be used as asked.
    """
    if root.exists() and not root.is_dir():
        raise ConfigError(f"--out: {root} exists and is not a folder")
    # temporary files do not count: another shard may be creating the folder at this moment
    nonempty = root.is_dir() and any(not is_temp_file(p) for p in root.iterdir())
    if not nonempty:
        return False
    if mode == "new":
        raise ConfigError(f"--out: {root} is not empty (use --resume to continue it or --overwrite to replace it)")
    if not _is_dataset(root):
        raise ConfigError(
            f"--out: {root} is not empty and holds no wtkit dataset (no config.yaml); refusing to --{mode}"
        )
    return True


def ensure_writable(root: Path) -> None:
    """Create ``root`` if needed and check that files can be created in it."""
    try:
        root.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-probe.", suffix=".tmp", dir=root)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(f"--out: cannot write to {root} ({exc.strerror or exc})") from None


def clear_outputs(root: Path) -> None:
    """Delete what gen-data writes in ``root`` (only those entries; other files stay)."""
    for name in OUTPUT_DIRS:
        shutil.rmtree(root / name, ignore_errors=True)
    for name in OUTPUT_FILES:
        (root / name).unlink(missing_ok=True)
    for path in root.glob(".*.tmp"):
        path.unlink(missing_ok=True)
