"""Training dataset: label scan and cache, corrupt files, letterbox mapping, mosaic, albumentations 2.x."""

from __future__ import annotations

import dataclasses
import json
import warnings

import albumentations
import cv2
import numpy as np
import pytest
import torch

from wtkit.detect.rect import rect_batch_shapes
from wtkit.training import augment as aug
from wtkit.training import dataset as ds_mod
from wtkit.training.dataset import YoloDataset, collate, make_loader, scan_split
from wtkit.training.hyp import Hyp

NO_AUG = dataclasses.replace(
    Hyp(), mosaic=0.0, scale=0.0, translate=0.0, fliplr=0.0, hsv_h=0.0, hsv_s=0.0, hsv_v=0.0, blur=0.0,
    median_blur=0.0, to_gray=0.0, clahe=0.0,
)


def _write(root, split, i, w=64, h=48, boxes=((0, 0.5, 0.5, 0.5, 0.5),)):
    img_dir, lbl_dir = root / "images" / split, root / "labels" / split
    img_dir.mkdir(parents=True, exist_ok=True)
    lbl_dir.mkdir(parents=True, exist_ok=True)
    im = np.full((h, w, 3), (40 + 10 * i) % 200, np.uint8)
    for c, cx, cy, bw, bh in boxes:
        x1, y1, x2, y2 = int((cx - bw / 2) * w), int((cy - bh / 2) * h), int((cx + bw / 2) * w), int((cy + bh / 2) * h)
        im[y1:y2, x1:x2] = (200, 60 + 80 * c, 30)  # BGR
    path = img_dir / f"{i:03d}.png"
    cv2.imwrite(str(path), im)
    (lbl_dir / f"{i:03d}.txt").write_text("".join(f"{c} {cx} {cy} {bw} {bh}\n" for c, cx, cy, bw, bh in boxes))
    return path


@pytest.fixture()
def split(tmp_path):
    return [_write(tmp_path, "train", i, boxes=((i % 2, 0.3 + 0.05 * i, 0.5, 0.4, 0.5),)) for i in range(6)]


def test_scan_skips_corrupt_files_and_counts_them(tmp_path):
    good = [_write(tmp_path, "train", i) for i in range(3)]
    bad_img = tmp_path / "images" / "train" / "100.png"
    bad_img.write_bytes(b"not an image at all")
    bad_lbl = _write(tmp_path, "train", 101)
    (tmp_path / "labels" / "train" / "101.txt").write_text("7 0.5 0.5 0.2 0.2\n")
    no_lbl = _write(tmp_path, "train", 102)
    (tmp_path / "labels" / "train" / "102.txt").unlink()
    cache = tmp_path / "labels" / "train.wtkit-cache.json"
    res = scan_split([*good, bad_img, bad_lbl, no_lbl], nc=3, cache_path=cache)
    assert res.images == [*good, no_lbl]
    assert len(res.corrupt) == 2 and res.missing_labels == 1 and res.empty_labels == 0
    assert any("100.png: not a readable image" in m for m in res.corrupt)
    assert any("labels/train/101.txt:1: class 7 out of range (expected an integer 0..2)" in m for m in res.corrupt)
    assert res.summary() == "4 images, 3 boxes, 1 without label file, 0 empty, 2 corrupt skipped"
    assert res.sizes[0] == (64, 48) and res.labels[0].tolist() == [[0, 0.5, 0.5, 0.5, 0.5]]
    assert json.loads(cache.read_text())["version"] == ds_mod.CACHE_VERSION


def test_scan_reuses_cache_until_a_file_changes(split, tmp_path, monkeypatch):
    cache = tmp_path / "c.json"
    first = scan_split(split, 2, cache)
    calls = []
    monkeypatch.setattr(ds_mod, "_check_one", lambda p, nc: calls.append(p) or {"missing": True, "size": [1, 1],
                                                                                   "labels": []})
    again = scan_split(split, 2, cache)
    assert calls == [] and [lb.tolist() for lb in again.labels] == [lb.tolist() for lb in first.labels]
    lbl = split[0].parent.parent.parent / "labels" / "train" / "000.txt"
    lbl.write_text("1 0.5 0.5 0.1 0.1\n")
    scan_split(split, 2, cache)
    assert len(calls) == len(split)  # the change invalidated the cache


def test_scan_with_no_usable_image_raises(tmp_path):
    bad = tmp_path / "images" / "train" / "x.png"
    bad.parent.mkdir(parents=True)
    bad.write_bytes(b"\x89PNG broken")
    with pytest.raises(Exception, match=r"no usable images \(1 corrupt, 1 listed\)"):
        scan_split([bad], 1)


def test_letterbox_maps_boxes_back_to_the_original(tmp_path):
    path = _write(tmp_path, "val", 0, w=64, h=32, boxes=((1, 0.25, 0.5, 0.25, 0.5),))
    ds = YoloDataset([path], nc=2, imgsz=64, augment=False, rect=False, cache_path=tmp_path / "c.json")
    image, targets, info = ds[0]
    assert image.shape == (3, 64, 64) and image.dtype == torch.uint8
    assert info.ratio == (1.0, 1.0) and info.pad == (0.0, 16.0) and info.size == (64, 32)
    # box x 8..24, y 8..24 in the original -> y shifted by the 16 px pad in the 64x64 letterbox
    assert targets.tolist() == [pytest.approx([0, 1, 16 / 64, 32 / 64, 16 / 64, 16 / 64])]
    assert image[:, 0, 0].tolist() == [aug.PAD_VALUE] * 3
    assert image[:, 30, 12].tolist() == [30, 140, 200]  # written as BGR, sampled as RGB


def test_rect_batch_shapes_by_hand():
    order, shapes = rect_batch_shapes([(640, 480), (480, 640), (640, 480)], batch_size=2, imgsz=320, stride=32)
    # aspect ratios h/w 0.75, 1.33, 0.75 -> sorted [0, 2, 1]; batch 1 of landscapes: ceil([0.75, 1] * 10 + 0.5) * 32
    assert order.tolist() == [0, 2, 1]
    assert shapes.tolist() == [[256, 352], [256, 352], [352, 256]]


def test_mosaic_sample_is_seeded_and_valid(split, tmp_path):
    ds = YoloDataset(split, nc=2, imgsz=96, hyp=Hyp(), augment=True, seed=3, cache_path=tmp_path / "c.json")
    a_img, a_t, _ = ds[2]
    b_img, b_t, _ = ds[2]
    assert a_img.shape == (3, 96, 96)
    assert torch.equal(a_img, b_img) and torch.equal(a_t, b_t)
    assert len(a_t) and (a_t[:, 2:] >= 0).all() and (a_t[:, 2:] <= 1).all() and (a_t[:, 4:] > 0).all()
    ds.set_epoch(1)
    c_img, _, _ = ds[2]
    assert not torch.equal(a_img, c_img)


def test_loader_workers_do_not_change_batches(split, tmp_path):
    ds = YoloDataset(split, nc=2, imgsz=64, hyp=Hyp(), augment=True, seed=1, cache_path=tmp_path / "c.json")
    batches = []
    for workers in (0, 2):
        loader = make_loader(ds, batch_size=3, workers=workers, shuffle=True, seed=5)
        loader.sampler.set_epoch(4)
        ds.set_epoch(4)
        batches.append([(im.clone(), t.clone()) for im, t, _ in loader])
    for (ia, ta), (ib, tb) in zip(*batches, strict=True):
        assert torch.equal(ia, ib) and torch.equal(ta, tb)
    images, targets, infos = collate([ds[0], ds[1]])
    assert images.shape[0] == 2 and set(targets[:, 0].tolist()) <= {0.0, 1.0} and len(infos) == 2


def test_ram_cache_gives_the_same_samples(split, tmp_path):
    plain = YoloDataset(split, nc=2, imgsz=64, hyp=Hyp(), augment=True, cache_path=tmp_path / "c.json")
    ram = YoloDataset(split, nc=2, imgsz=64, hyp=Hyp(), augment=True, cache="ram", cache_path=tmp_path / "c.json")
    assert torch.equal(plain[1][0], ram[1][0])


def test_flip_and_affine_move_boxes_with_the_image():
    hyp = dataclasses.replace(NO_AUG, fliplr=1.0)
    image = np.zeros((20, 40, 3), np.uint8)
    boxes = np.array([[2.0, 4.0, 10.0, 12.0]], np.float32)
    flipped, fb = aug.flip(image, boxes, hyp, np.random.default_rng(0))
    assert fb.tolist() == [[30.0, 4.0, 38.0, 12.0]]
    # identity hyp -> random_perspective keeps image and boxes
    im2, b2, c2 = aug.random_perspective(image, boxes, np.array([1.0]), NO_AUG, np.random.default_rng(0))
    assert im2.shape == image.shape and np.allclose(b2, boxes) and c2.tolist() == [1.0]


def test_albumentations_2_pipeline_is_active_and_box_safe():
    assert albumentations.__version__.startswith("2.")
    hyp = dataclasses.replace(Hyp(), blur=1.0, median_blur=1.0, to_gray=1.0, clahe=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no deprecation or argument warnings from albumentations 2.x
        tf = aug.Albumentations(hyp)
    assert tf.active and len(tf.transform.transforms) == 4
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
    boxes = np.array([[0.0, 0.0, 64.0, 48.0], [10.0, 5.0, 30.0, 40.0], [5.0, 5.0, 5.0, 9.0]], np.float32)
    out, ob, oc = tf(image, boxes, np.array([0.0, 2.0, 1.0]), np.random.default_rng(1))
    assert out.shape == image.shape and not np.array_equal(out, image)
    assert np.allclose(ob, boxes[:2], atol=1e-3) and oc.tolist() == [0.0, 2.0]  # zero-width box dropped
    again, _, _ = tf(image, boxes, np.array([0.0, 2.0, 1.0]), np.random.default_rng(1))
    assert np.array_equal(out, again)  # seeded from the sample's generator
    assert not aug.Albumentations(Hyp(blur=0, median_blur=0, to_gray=0, clahe=0)).active


def test_default_albumentations_probabilities_fire_rarely(split, tmp_path):
    tf = aug.Albumentations(Hyp())
    image = np.random.default_rng(0).integers(0, 255, (32, 32, 3), dtype=np.uint8)
    changed = sum(not np.array_equal(tf(image, np.zeros((0, 4), np.float32), np.zeros(0),
                                        np.random.default_rng([7, i]))[0], image) for i in range(400))
    assert 2 <= changed <= 40  # four transforms at p=0.01 each: about 16 of 400


def _jpeg(root, split, stem, seed=0, w=96, h=64, label="0 0.5 0.5 0.4 0.5\n"):
    """A noisy JPEG (compresses to several kB) and, unless ``label`` is None, its label file."""
    path = root / "images" / split / f"{stem}.jpg"
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.random.default_rng(seed).integers(0, 255, (h, w, 3), dtype=np.uint8))
    if label is not None:
        lbl = root / "labels" / split / f"{stem}.txt"
        lbl.parent.mkdir(parents=True, exist_ok=True)
        lbl.write_text(label)
    return path


def test_scan_leaves_out_truncated_jpegs_the_decoder_accepts(tmp_path):
    good = [_jpeg(tmp_path, "train", f"{i:03d}", seed=i) for i in range(2)]
    cut = _jpeg(tmp_path, "train", "cut", seed=5)
    cut.write_bytes(cut.read_bytes()[: cut.stat().st_size * 2 // 3])  # an interrupted copy
    extra = _jpeg(tmp_path, "train", "extra", seed=6)
    extra.write_bytes(extra.read_bytes() + b"\x00" * 4096)  # data after the end marker (motion photos): fine
    with warnings.catch_warnings():
        assert cv2.imread(str(cut)) is not None  # OpenCV decodes it (grey rows), so the decoder cannot be relied on
    res = scan_split([*good, cut, extra], nc=1, cache_path=tmp_path / "labels" / "train.wtkit-cache.json")
    assert res.images == [*good, extra]
    assert res.corrupt == [f"{cut}: truncated JPEG (no end-of-image marker)"]
    assert res.issues()["corrupt_examples"] == res.corrupt and res.issues()["listed"] == 4


def test_scan_names_images_without_labels_and_a_missing_labels_folder(tmp_path):
    images = [_jpeg(tmp_path, "val", f"{i:03d}", seed=i, label=None) for i in range(3)]
    res = scan_split(images, nc=1, cache_path=tmp_path / "labels" / "val.wtkit-cache.json")
    assert res.no_label_files and res.missing_labels == 3
    assert res.missing_label_dirs == [tmp_path / "labels" / "val"]
    assert not (tmp_path / "labels").exists()  # the scan does not create a labels folder for its cache
    lines = ds_mod.issue_lines("val", res.issues())
    assert lines == [f"val: no label file for any of the 3 images ({tmp_path / 'labels' / 'val'} not found): "
                     "every image counts as background"]
    with pytest.raises(ds_mod.DataError, match=r"train: no label file for any of the 3 images \(expected e\.g\. "
                       r".*labels/val/000\.txt \(folder not found\)\); training needs labels"):
        ds_mod.require_labels(res, "train")
    (tmp_path / "labels" / "val").mkdir(parents=True)
    (tmp_path / "labels" / "val" / "001.txt").write_text("0 0.5 0.5 0.2 0.2\n")
    res = scan_split(images, nc=1)
    ds_mod.require_labels(res, "train")  # background images without label files are fine
    assert not res.no_label_files and res.unlabelled == [images[0], images[2]]
    assert ds_mod.issue_lines("val", res.issues()) == ["val: 2 of 3 images have no label file (background): "
                                                        "000.jpg, 002.jpg"]


def test_train_detector_summary_names_unreadable_and_unlabelled_images(tmp_path):
    from typer.testing import CliRunner

    from wtkit.cli import app

    for i in range(5):
        _jpeg(tmp_path, "train", f"{i:03d}", seed=i)
    _jpeg(tmp_path, "train", "background", seed=9, label=None)
    cut = _jpeg(tmp_path, "train", "cut", seed=8)
    cut.write_bytes(cut.read_bytes()[:1500])
    for i in range(2):
        _jpeg(tmp_path, "val", f"{i:03d}", seed=20 + i, label=None)  # the val labels were never copied
    (tmp_path / "data.yaml").write_text(f"path: {tmp_path}\ntrain: images/train\nval: images/val\nnames: [rotor]\n")
    args = ["train-detector", "--data", str(tmp_path / "data.yaml"), "--weights", "scratch", "--cfg", "yolov5n",
            "--epochs", "1", "--imgsz", "64", "--batch", "4", "--freeze", "0", "--device", "cpu", "--workers", "0",
            "--no-plots", "--project", str(tmp_path / "runs"), "--name", "t"]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    out = " ".join(r.output.split())
    assert f"train: 1 of 7 images left out as unreadable: {cut}: truncated JPEG (no end-of-image marker)" in out
    assert "train: 1 of 6 images have no label file (background): background.jpg" in out
    assert (f"val: no label file for any of the 2 images ({tmp_path / 'labels' / 'val'} not found): every image "
            "counts as background") in out
    # no label file at all in the training split: refused with one line, before any run folder is made
    (tmp_path / "data.yaml").write_text(f"path: {tmp_path}\ntrain: images/val\nval: images/val\nnames: [rotor]\n")
    r = CliRunner().invoke(app, [*args[:-1], "t2"])
    assert r.exit_code == 2 and "train: no label file for any of the 2 images" in r.output
    assert len([ln for ln in r.output.splitlines() if ln.strip()]) == 1, r.output
    assert not (tmp_path / "runs" / "t2").exists()
