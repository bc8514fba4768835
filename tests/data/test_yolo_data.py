"""Tests for the YOLOv5-format dataset reader (wtkit.data.yolo)."""

from __future__ import annotations

import io
import struct
import warnings
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from wtkit.data.yolo import image_size, label_path, list_images, load_data_yaml, read_label_files, read_labels
from wtkit.errors import ConfigError, DataError


def _write_image(path: Path, w: int, h: int, ext: str = ".jpg") -> Path:
    path = path.with_suffix(ext)
    path.parent.mkdir(parents=True, exist_ok=True)
    img = np.full((h, w, 3), 127, np.uint8)
    assert cv2.imwrite(str(path), img)
    return path


def test_names_list_and_dict_and_relative_path(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    (root / "images" / "val").mkdir(parents=True)
    (tmp_path / "cfg").mkdir()
    yaml_file = tmp_path / "cfg" / "data.yaml"
    yaml_file.write_text("path: ../ds\nval: images/val\nnames: {1: tower, 0: rotor}\n")
    spec = load_data_yaml(yaml_file)
    assert spec.names == ("rotor", "tower")
    assert spec.nc == 2
    assert spec.root == root
    assert spec.splits["val"] == (root / "images" / "val",)
    assert "train" not in spec.splits

    yaml_file.write_text("val: images/val\nnc: 2\nnames: [a, b]\n")
    spec = load_data_yaml(yaml_file)
    assert spec.root == tmp_path / "cfg"
    assert spec.names == ("a", "b")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("val: images\n", "data.yaml: missing key 'names'"),
        ("names: [a, b]\nnc: 3\n", "'nc' is 3 but 'names' lists 2"),
        ("names: {0: a, 2: b}\n", "without gaps"),
        ("names: 5\n", "'names' must be a list"),
        ("names: [a]\nval: 3\n", "'val' must be a folder"),
        ("names: [a, a]\n", "more than once"),
    ],
)
def test_yaml_errors_name_file_and_key(tmp_path: Path, text: str, message: str) -> None:
    f = tmp_path / "data.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_data_yaml(f)


def test_list_images_dir_txt_and_list(tmp_path: Path) -> None:
    a = _write_image(tmp_path / "images" / "val" / "b", 8, 6)
    b = _write_image(tmp_path / "images" / "val" / "sub" / "a", 8, 6, ".png")
    (tmp_path / "images" / "val" / "notes.txt").write_text("not an image")
    c = _write_image(tmp_path / "images" / "extra" / "c", 8, 6, ".BMP")
    (tmp_path / "list.txt").write_text("./images/extra/c.BMP\n\nimages/val/b.jpg\n")
    (tmp_path / "data.yaml").write_text("names: [x]\nval: images/val\ntrain: list.txt\ntest: [images/val, list.txt]\n")
    spec = load_data_yaml(tmp_path / "data.yaml")
    assert list_images(spec, "val") == sorted([a, b])
    assert list_images(spec, "train") == sorted([a, c])
    assert list_images(spec, "test") == sorted([a, b, c])


def test_list_images_errors(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    (tmp_path / "data.yaml").write_text("names: [x]\nval: missing\ntrain: empty\n")
    spec = load_data_yaml(tmp_path / "data.yaml")
    with pytest.raises(DataError, match="data.yaml: val: .*missing not found"):
        list_images(spec, "val")
    with pytest.raises(DataError, match="no images found"):
        list_images(spec, "train")
    with pytest.raises(DataError, match="split 'test' is not defined"):
        list_images(spec, "test")


def test_label_path_replaces_last_images_folder() -> None:
    assert label_path("/d/images/x/images/val/a.b.jpg") == Path("/d/images/x/labels/val/a.b.txt")
    assert label_path("/d/pics/a.png") == Path("/d/pics/a.txt")


def test_read_labels_values_missing_and_polygon(tmp_path: Path) -> None:
    f = tmp_path / "labels" / "val" / "000001.txt"
    f.parent.mkdir(parents=True)
    f.write_text("0 0.5 0.5 0.2 0.4\n\n1 0.1 0.2 0.3 0.2 0.3 0.6\n2 1.00001 0.5 0.1 0.1\n")
    lb = read_labels(f, nc=3)
    assert lb.dtype == np.float32 and lb.shape == (3, 5)
    np.testing.assert_allclose(lb[0], [0, 0.5, 0.5, 0.2, 0.4])
    np.testing.assert_allclose(lb[1], [1, 0.2, 0.4, 0.2, 0.4], atol=1e-7)  # polygon → its box
    assert lb[2, 1] == 1.0  # clipped
    missing = read_labels(tmp_path / "labels" / "val" / "nope.txt", nc=3)
    assert missing.shape == (0, 5)


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("3 0.5 0.5 0.1 0.1", r"labels/val/000003.txt:2: class 3 out of range \(expected an integer 0..2\)"),
        ("0.5 0.5 0.5 0.1 0.1", "labels/val/000003.txt:2: class 0.5 out of range"),
        ("0 0.5 0.5 0.1", "labels/val/000003.txt:2: expected 5 values"),
        ("0 0.5 1.5 0.1 0.1", "labels/val/000003.txt:2: coordinates 0.5 1.5 0.1 0.1 out of range"),
        ("0 0.5 -0.2 0.1 0.1", "labels/val/000003.txt:2: coordinates"),
        ("0 a 0.5 0.1 0.1", "labels/val/000003.txt:2: expected numbers"),
        ("0 nan 0.5 0.1 0.1", "labels/val/000003.txt:2: non-finite"),
    ],
)
def test_read_labels_errors_name_file_and_line(tmp_path: Path, line: str, message: str) -> None:
    f = tmp_path / "labels" / "val" / "000003.txt"
    f.parent.mkdir(parents=True)
    f.write_text(f"0 0.5 0.5 0.1 0.1\n{line}\n")
    with pytest.raises(DataError, match=message):
        read_labels(f, nc=3)


@pytest.mark.parametrize("ext", [".jpg", ".png", ".bmp", ".tif", ".webp"])
def test_image_size_matches_opencv(tmp_path: Path, ext: str) -> None:
    p = _write_image(tmp_path / "im", 37, 21, ext)
    assert image_size(p) == (37, 21)
    img = cv2.imread(str(p))
    assert image_size(p) == (img.shape[1], img.shape[0])


def _with_exif_orientation(jpeg: bytes, orientation: int) -> bytes:
    ifd = struct.pack("<H", 1) + struct.pack("<HHIHH", 0x0112, 3, 1, orientation, 0) + struct.pack("<I", 0)
    tiff = b"II" + struct.pack("<HI", 42, 8) + ifd
    payload = b"Exif\x00\x00" + tiff
    app1 = b"\xff\xe1" + struct.pack(">H", len(payload) + 2) + payload
    return jpeg[:2] + app1 + jpeg[2:]


def test_image_size_jpeg_exif_rotation_agrees_with_opencv(tmp_path: Path) -> None:
    p = _write_image(tmp_path / "plain", 40, 24)
    rotated = tmp_path / "rotated.jpg"
    rotated.write_bytes(_with_exif_orientation(p.read_bytes(), 6))
    img = cv2.imread(str(rotated))
    assert (img.shape[1], img.shape[0]) == (24, 40)
    assert image_size(rotated) == (24, 40)


def _pillow_jpeg(w: int = 40, h: int = 24, orientation: int | None = None) -> bytes:
    im = Image.fromarray(np.random.default_rng(0).integers(0, 255, (h, w, 3), dtype=np.uint8))
    exif = Image.Exif()
    if orientation is not None:
        exif[0x0112] = orientation
    buf = io.BytesIO()
    im.save(buf, "JPEG", exif=exif.tobytes() if orientation is not None else b"")
    return buf.getvalue()


def _opencv_size(path: Path) -> tuple[int, int]:
    img = cv2.imread(str(path))
    return img.shape[1], img.shape[0]


@pytest.mark.parametrize("orientation", range(1, 9))
def test_image_size_of_pillow_written_jpeg_follows_its_exif_orientation(tmp_path: Path, orientation: int) -> None:
    p = tmp_path / "photo.jpg"
    p.write_bytes(_pillow_jpeg(orientation=orientation))
    expected = (24, 40) if orientation >= 5 else (40, 24)
    assert _opencv_size(p) == expected
    assert image_size(p) == expected


def _xmp_orientation(jpeg: bytes, orientation: int) -> bytes:
    xmp = b"http://ns.adobe.com/xap/1.0/\x00" + f'<rdf:Description tiff:Orientation="{orientation}"/>'.encode()
    return jpeg[:2] + b"\xff\xe1" + struct.pack(">H", len(xmp) + 2) + xmp + jpeg[2:]


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(lambda jpg: _with_exif_orientation(_with_exif_orientation(jpg, 6), 1), id="first-of-two-exif"),
        pytest.param(lambda jpg: _xmp_orientation(jpg, 6), id="xmp-orientation-only"),
    ],
)
def test_image_size_reads_the_orientation_opencv_applies(tmp_path: Path, make) -> None:
    p = tmp_path / "photo.jpg"
    p.write_bytes(make(_pillow_jpeg()))
    assert image_size(p) == _opencv_size(p) == (40, 24)


def test_image_size_reads_the_header_of_a_very_large_image(tmp_path: Path) -> None:
    # 20000 x 10000 pixels: past the size at which Pillow's Image.open refuses to open a file
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", 20000, 10000, 8, 2, 0, 0, 0)
    p = tmp_path / "huge.png"
    idat = zlib.compress(b"\0")
    p.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b""))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert image_size(p) == (20000, 10000)


@pytest.mark.parametrize("ext", [".jpg", ".png"])
def test_image_size_names_a_file_cut_inside_its_header_as_truncated(tmp_path: Path, ext: str) -> None:
    whole = _write_image(tmp_path / "whole", 37, 21, ext).read_bytes()
    cut_at = whole.index(b"\xff\xda") - 10 if ext == ".jpg" else 30  # inside a table / IHDR's checksum
    p = tmp_path / f"cut{ext}"
    p.write_bytes(whole[:cut_at])
    kind = "JPEG" if ext == ".jpg" else "PNG"
    with pytest.raises(DataError, match=rf"^{p}: truncated {kind}"):
        image_size(p)


def test_image_size_of_an_image_opencv_refuses_is_a_data_error(tmp_path: Path) -> None:
    p = tmp_path / "wide.tif"
    Image.new("L", (1 << 21, 1)).save(p)  # wider than OpenCV's limit: cv2.imread raises
    with pytest.raises(DataError, match=rf"^{p}: not a readable image$"):
        image_size(p)


def test_image_size_errors(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="image not found"):
        image_size(tmp_path / "none.jpg")
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"garbage")
    with pytest.raises(DataError, match="not a readable image"):
        image_size(bad)


def test_read_label_files_matches_read_labels_and_names_the_bad_line(tmp_path: Path) -> None:
    d = tmp_path / "labels" / "val"
    d.mkdir(parents=True)
    (d / "a.txt").write_text("0 0.5 0.5 0.2 0.4\n1 0.1 0.1 0.1 0.1\n")
    (d / "b.txt").write_text("")
    (d / "c.txt").write_text("1 0.1 0.2 0.3 0.2 0.3 0.6\n")  # polygon
    files = [d / "a.txt", d / "missing.txt", d / "b.txt", d / "c.txt"]
    got = read_label_files(files, nc=2)
    assert [g.shape for g in got] == [(2, 5), (0, 5), (0, 5), (1, 5)]
    for g, f in zip(got, files, strict=True):
        assert g.dtype == np.float64
        np.testing.assert_allclose(g, read_labels(f, nc=2), atol=1e-7)
    (d / "b.txt").write_text("0 0.5 0.5 0.2 0.4\n\n0 0.5 0.5 0.2 1.7\n")
    with pytest.raises(DataError, match=r"labels/val/b.txt:3: coordinates 0.5 0.5 0.2 1.7 out of range"):
        read_label_files(files, nc=2)
    (d / "b.txt").write_text("0 0.5 0.5 0.2 x\n")
    with pytest.raises(DataError, match=r"labels/val/b.txt:1: expected numbers"):
        read_label_files(files, nc=2)
