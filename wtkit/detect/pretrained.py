"""Known pretrained checkpoints (weights as data) and their download into the torch.hub cache.

A download happens only when the user names a hub checkpoint (``yolov5n`` … ``yolov5x``) or a URL,
never at import. Files land in ``torch.hub.get_dir()/checkpoints`` unless ``WTKIT_WEIGHTS_DIR`` or an
explicit ``weights_dir`` names another folder. A download goes to a temporary file in that folder and
is moved into place only after its size, archive integrity and (where known) sha256 check out, so
the cache never holds a partial or corrupt file. A cached file is reused without the network.
"""

from __future__ import annotations

import hashlib
import http.client
import logging
import os
import urllib.error
import urllib.parse
import zipfile
from dataclasses import dataclass
from pathlib import Path

from wtkit.errors import WeightsError

log = logging.getLogger(__name__)

WEIGHTS_DIR_ENV = "WTKIT_WEIGHTS_DIR"
RELEASE_URL = "https://github.com/ultralytics/yolov5/releases/download/v7.0"


@dataclass(frozen=True)
class WeightsSpec:
    """One known checkpoint.

    Attributes:
        name: Hub name the user types (``yolov5s``).
        url: Where the file is downloaded from.
        filename: File name inside the cache folder.
        size: Model size letter (n/s/m/l/x).
        params: Parameter count of the unfused model (checked after loading).
        classes: Number of classes.
        dataset: What it was trained on.
        sha256: Hex digest (or a prefix of at least 8 characters) of the file; None when unknown.
    """

    name: str
    url: str
    filename: str
    size: str
    params: int
    classes: int = 80
    dataset: str = "COCO train2017"
    sha256: str | None = None


def _official(size: str, params: int) -> WeightsSpec:
    name = f"yolov5{size}"
    url = f"{RELEASE_URL}/{name}.pt"
    return WeightsSpec(name=name, url=url, filename=f"{name}.pt", size=size, params=params)


#: The official YOLOv5 v7.0 release assets (COCO, 80 classes).
HUB_WEIGHTS: dict[str, WeightsSpec] = {
    spec.name: spec
    for spec in (
        _official("n", 1_872_157),
        _official("s", 7_235_389),
        _official("m", 21_190_557),
        _official("l", 46_563_709),
        _official("x", 86_749_405),
    )
}


def cache_dir(weights_dir: str | os.PathLike | None = None) -> Path:
    """Folder for downloaded checkpoints: ``weights_dir``, else ``$WTKIT_WEIGHTS_DIR``, else torch.hub's.

    The default is ``torch.hub.get_dir()/checkpoints`` (``$TORCH_HOME/hub/checkpoints``,
    ``~/.cache/torch/hub/checkpoints`` when unset).
    """
    if weights_dir is not None:
        return Path(weights_dir)
    env = os.environ.get(WEIGHTS_DIR_ENV)
    if env:
        return Path(env)
    import torch.hub

    return Path(torch.hub.get_dir()) / "checkpoints"


def sha256_file(path: Path, chunk: int = 1 << 20) -> str:
    """Hex sha256 digest of a file."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def verify_file(path: Path, sha256: str | None, label: str | None = None) -> None:
    """Check that ``path`` is a complete torch checkpoint archive and matches ``sha256`` (prefix) if given.

    Raises:
        WeightsError: Hash mismatch, or not a complete zip archive (truncated or not a checkpoint).
    """
    label = label or str(path)
    if sha256 is not None:
        actual = sha256_file(path)
        if not actual.startswith(sha256.lower()):
            raise WeightsError(f"{label}: sha256 {actual[:16]}… does not match the expected {sha256[:16]}…")
    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise WeightsError(f"{label}: not a complete torch checkpoint archive ({exc})") from None
    if bad is not None:
        raise WeightsError(f"{label}: corrupt archive member {bad!r} (truncated or damaged)")


def _filename_from_url(url: str) -> str:
    name = Path(urllib.parse.urlparse(url).path).name
    if not name:
        raise WeightsError(f"weights URL {url!r} does not end in a file name")
    return name


def download(url: str, dest: Path, sha256: str | None = None) -> Path:
    """Download ``url`` to ``dest`` through ``torch.hub.download_url_to_file`` and verify it.

    The bytes go to a hidden temporary file next to ``dest``; only a verified file is renamed to
    ``dest``. On any failure the temporary file is removed and :class:`WeightsError` is raised.
    """
    import torch.hub

    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(f".{dest.name}.{os.getpid()}.download")
    log.info("downloading %s to %s", url, dest)
    try:
        try:
            torch.hub.download_url_to_file(url, str(tmp), hash_prefix=None, progress=False)
        except (urllib.error.URLError, OSError, ValueError) as exc:
            reason = getattr(exc, "reason", None) or exc
            raise WeightsError(
                f"cannot download {url} ({reason}); download it by hand to {dest}, "
                "or pass a local checkpoint path as the weights"
            ) from None
        except (http.client.HTTPException, RuntimeError) as exc:  # e.g. IncompleteRead: connection cut short
            raise WeightsError(f"download of {url} failed ({exc}); nothing kept in {dest.parent}") from None
        try:
            verify_file(tmp, sha256, label=f"download of {url}")
        except WeightsError as exc:
            raise WeightsError(f"{exc}; nothing was kept in {dest.parent}") from None
        os.replace(tmp, dest)
    finally:
        tmp.unlink(missing_ok=True)
        # download_url_to_file writes "<tmp>.<uuid>.partial" and removes it on errors; sweep leftovers.
        for stale in dest.parent.glob(f"{tmp.name}.*.partial"):
            stale.unlink(missing_ok=True)
    return dest


def fetch(name_or_url: str, weights_dir: str | os.PathLike | None = None) -> tuple[Path, WeightsSpec | None]:
    """Path of a hub checkpoint or URL in the local cache, downloading it on first use.

    Args:
        name_or_url: A key of :data:`HUB_WEIGHTS` (``yolov5s``) or an ``http(s)://`` / ``file://`` URL.
        weights_dir: Cache folder override (see :func:`cache_dir`).

    Returns:
        The local path and the matching :class:`WeightsSpec` (None for an unknown URL).
    """
    spec = HUB_WEIGHTS.get(name_or_url)
    if spec is None:
        spec = next((s for s in HUB_WEIGHTS.values() if s.url == name_or_url), None)
    if spec is not None:
        url, filename, sha = spec.url, spec.filename, spec.sha256
    else:
        url, filename, sha = name_or_url, _filename_from_url(name_or_url), None
    dest = cache_dir(weights_dir) / filename
    if dest.is_file():
        if sha is not None:
            try:
                verify_file(dest, sha)
            except WeightsError as exc:
                raise WeightsError(f"{exc}; delete the cached file to download it again") from None
        log.info("using cached weights %s", dest)
        return dest, spec
    return download(url, dest, sha), spec


def is_url(text: str) -> bool:
    """True for ``http://``, ``https://`` and ``file://`` strings."""
    return text.split("://", 1)[0].lower() in ("http", "https", "file") and "://" in text
