"""End-to-end gen-data on 12 tiny images: determinism, workers, kill + resume, shards, COCO, preview."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from wtkit.cli import app
from wtkit.data.genconfig import load_gen_config
from wtkit.data.generate import generate_dataset
from wtkit.data.labels import parse_yolo_line
from wtkit.data.worker import DEPTH_UNIT_M
from wtkit.detect.boxes import yolo_to_box
from wtkit.sim import CLASS_NAMES, Simulator, sample_scene

N, W, H = 12, 160, 120
ARGS = ["--num-images", str(N), "--seed", "3", "--resolution", f"{W}x{H}", "--splits", "0.5,0.25,0.25"]


def _cfg():
    return load_gen_config(None, {"num_images": N, "seed": 3, "resolution": (W, H), "splits": (0.5, 0.25, 0.25)})


def _files(root: Path) -> dict[str, bytes]:
    """Every file under root by relative path; data.yaml's absolute ``path`` line is normalised."""
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file():
            data = p.read_bytes()
            if p.name == "data.yaml":
                data = data.replace(str(root).encode(), b"<root>")
            out[p.relative_to(root).as_posix()] = data
    return out


def _assert_same(a: Path, b: Path) -> None:
    fa, fb = _files(a), _files(b)
    assert sorted(fa) == sorted(fb)
    different = [k for k in fa if fa[k] != fb[k]]
    assert not different, f"files differ: {different[:5]}"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The reference dataset, made through the CLI with one worker."""
    out = tmp_path_factory.mktemp("ref") / "ds"
    result = CliRunner().invoke(app, ["gen-data", "--out", str(out), *ARGS])
    assert result.exit_code == 0, result.output
    assert "images and labelled instances" in result.output
    return out


def test_layout_and_data_yaml(dataset: Path) -> None:
    spec = yaml.safe_load((dataset / "data.yaml").read_text())
    assert spec == {
        "path": str(dataset),
        "train": "images/train",
        "val": "images/val",
        "test": "images/test",
        "nc": 3,
        "names": list(CLASS_NAMES),
    }
    images = sorted(p.relative_to(dataset).as_posix() for p in (dataset / "images").rglob("*.jpg"))
    assert len(images) == N
    assert [sum(1 for i in images if i.startswith(f"images/{s}/")) for s in ("train", "val", "test")] == [6, 3, 3]
    for rel in images:
        img = cv2.imread(str(dataset / rel))
        assert img.shape == (H, W, 3)
        assert (dataset / rel.replace("images/", "labels/", 1)).with_suffix(".txt").is_file()
    assert load_gen_config(dataset / "config.yaml") == _cfg()
    assert cv2.imread(str(dataset / "preview.jpg")) is not None


def test_manifest_records_scene_camera_and_instances(dataset: Path) -> None:
    lines = (dataset / "manifest.jsonl").read_text().splitlines()
    recs = [json.loads(ln) for ln in lines]
    assert [r["index"] for r in recs] == list(range(N))
    labelled = 0
    for r in recs:
        assert r["seed"] == 3 and r["stem"] == f"{r['index']:06d}"
        assert {"turbine", "camera", "light", "sky"} <= set(r["scene"])
        assert np.asarray(r["camera"]["K"]).shape == (3, 3)
        assert np.asarray(r["camera"]["view_matrix"]).shape == (4, 4)
        label_lines = (
            (dataset / r["file"].replace("images/", "labels/", 1)).with_suffix(".txt").read_text().splitlines()
        )
        kept = [i for i in r["instances"] if i["labelled"]]
        assert len(label_lines) == len(kept)
        labelled += len(kept)
        for inst in r["instances"]:
            assert 0.0 <= inst["visibility"] <= 1.0 and 0.0 <= inst["truncation"] <= 1.0
            assert len(inst["amodal_box"]) == 4
            if inst["labelled"]:
                x1, y1, x2, y2 = inst["box"]
                assert 0 <= x1 < x2 <= W and 0 <= y1 < y2 <= H
                assert inst["visible_px"] >= 20
    assert labelled > 0
    classes = {i["class"] for r in recs for i in r["instances"] if i["labelled"]}
    assert {"rotor", "tower"} <= classes


def test_labels_equal_mask_extent_of_a_fresh_render(dataset: Path) -> None:
    """Re-render one image: its YOLO lines are the extents of the segmentation pixels, depth PNG is metric."""
    cfg = load_gen_config(None, {"num_images": N, "seed": 3, "resolution": (W, H)})
    rec = json.loads((dataset / "manifest.jsonl").read_text().splitlines()[1])
    with Simulator(cfg.scene, W, H) as sim:
        frame = sim.render(sample_scene(np.random.default_rng([3, 1]), cfg.scene, W, H))
    expected = []
    for obj in frame.objects:
        mask = np.isin(frame.seg, obj.part_ids)
        if mask.sum() < cfg.min_pixels:
            continue
        ys, xs = np.nonzero(mask)
        box = (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)
        if min(box[2] - box[0], box[3] - box[1]) >= cfg.min_box_side:
            expected.append((CLASS_NAMES.index(obj.category), box))
    lines = (dataset / rec["file"].replace("images/", "labels/", 1)).with_suffix(".txt").read_text().splitlines()
    got = [(c, tuple(np.round(yolo_to_box(b, W, H)).astype(int))) for c, b in map(parse_yolo_line, lines)]
    assert got == [(c, tuple(int(v) for v in b)) for c, b in expected]


def test_same_command_twice_gives_identical_bytes(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "again"
    assert CliRunner().invoke(app, ["gen-data", "--out", str(out), *ARGS]).exit_code == 0
    _assert_same(dataset, out)


def test_two_workers_equal_one(dataset: Path, tmp_path: Path) -> None:
    summary = generate_dataset(_cfg(), tmp_path / "w2", workers=2)
    assert summary.complete and summary.generated == N
    assert 0 < summary.peak_worker_rss_mb < 2000
    _assert_same(dataset, tmp_path / "w2")


def test_resume_after_kill_9_equals_clean_run(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "killed"
    script = (
        "import os, signal, sys\n"
        "from wtkit.data.generate import generate_dataset\n"
        "from wtkit.data.genconfig import load_gen_config\n"
        "cfg = load_gen_config(sys.argv[2])\n"
        "def progress(done, total):\n"
        "    if done == 5:\n"
        "        os.kill(os.getpid(), signal.SIGKILL)\n"
        "generate_dataset(cfg, sys.argv[1], progress=progress)\n"
    )
    cfg_file = tmp_path / "cfg.yaml"
    shutil.copy(dataset / "config.yaml", cfg_file)
    proc = subprocess.run([sys.executable, "-c", script, str(out), str(cfg_file)], capture_output=True, timeout=120)
    assert proc.returncode == -9, proc.stderr.decode()
    assert len(list((out / ".records").glob("*.json"))) == 5 and not (out / "data.yaml").exists()
    # what a kill in the middle of writing leaves: a temporary file and an image without record
    (out / "images" / "train" / ".000011.jpg.abc123.tmp").write_bytes(b"partial")
    stale, emptied = sorted((out / "images").rglob("*.jpg"))[:2]
    stale.write_bytes(b"truncated garbage")
    (out / ".records" / f"{stale.stem}.json").unlink()
    # and what a machine crash can leave (files are not fsynced one by one): an empty file despite its record
    emptied.write_bytes(b"")
    result = CliRunner().invoke(app, ["gen-data", "--out", str(out), "--resume"])
    assert result.exit_code == 0, result.output
    assert "skipped 3 already present" in result.output
    _assert_same(dataset, out)


def test_coco_loads_in_pycocotools_and_equals_yolo(dataset: Path) -> None:
    from pycocotools.coco import COCO

    total = 0
    for split in ("train", "val", "test"):
        coco = COCO(str(dataset / "annotations" / f"instances_{split}.json"))
        assert sorted(coco.getCatIds()) == [0, 1, 2]
        assert [c["name"] for c in coco.loadCats([0, 1, 2])] == list(CLASS_NAMES)
        images = coco.loadImgs(coco.getImgIds())
        assert [im["id"] for im in images] == [int(Path(im["file_name"]).stem) for im in images]  # = saved predictions
        assert len(images) == len(list((dataset / "images" / split).glob("*.jpg")))
        ann_ids = sorted(coco.getAnnIds())
        assert ann_ids == list(range(1, len(ann_ids) + 1))
        for im in images:
            assert (im["width"], im["height"]) == (W, H)
            stem = Path(im["file_name"]).stem
            lines = (dataset / "labels" / split / f"{stem}.txt").read_text().splitlines()
            yolo = [(c, yolo_to_box(b, W, H)) for c, b in map(parse_yolo_line, lines)]
            anns = coco.loadAnns(coco.getAnnIds(imgIds=[im["id"]]))
            assert len(anns) == len(yolo)
            for ann, (cls, (x1, y1, x2, y2)) in zip(anns, yolo, strict=True):
                assert ann["category_id"] == cls and ann["iscrowd"] == 0
                np.testing.assert_allclose(ann["bbox"], [x1, y1, x2 - x1, y2 - y1], atol=1e-3)
                assert ann["area"] == ann["bbox"][2] * ann["bbox"][3]
            total += len(anns)
    assert total > 0


def test_shards_merge_into_the_unsharded_dataset(dataset: Path, tmp_path: Path) -> None:
    a, b = tmp_path / "shard0", tmp_path / "shard1"
    s0 = generate_dataset(_cfg(), a, shard=(0, 2), mode="resume")
    assert (s0.generated, s0.missing, s0.complete) == (6, 6, False)
    assert not (a / "data.yaml").exists()
    s1 = generate_dataset(_cfg(), b, shard=(1, 2))
    assert (s1.generated, s1.complete) == (6, False)
    # separate folders: copy into one and --resume (renders nothing, writes the shared files)
    merged = tmp_path / "merged"
    shutil.copytree(a, merged)
    shutil.copytree(b, merged, dirs_exist_ok=True)
    s = generate_dataset(_cfg(), merged, mode="resume")
    assert (s.generated, s.complete) == (0, True)
    _assert_same(dataset, merged)
    # shared folder: the shard that completes the set writes the shared files itself
    s1b = generate_dataset(_cfg(), a, shard=(1, 2), mode="resume")
    assert (s1b.generated, s1b.complete) == (6, True)
    _assert_same(dataset, a)


def test_depth_and_masks(tmp_path: Path) -> None:
    cfg = load_gen_config(None, {"num_images": 2, "resolution": (W, H), "save_depth": True, "save_masks": True})
    generate_dataset(cfg, tmp_path / "dm")
    rec = json.loads((tmp_path / "dm" / "manifest.jsonl").read_text().splitlines()[0])
    split, stem = rec["split"], rec["stem"]
    with Simulator(cfg.scene, W, H) as sim:
        frame = sim.render(sample_scene(np.random.default_rng([0, 0]), cfg.scene, W, H))
    depth = cv2.imread(str(tmp_path / "dm" / "depth" / split / f"{stem}.png"), cv2.IMREAD_UNCHANGED)
    assert depth.dtype == np.uint16 and depth.shape == (H, W)
    finite = np.isfinite(frame.depth) & (frame.depth < 655)
    np.testing.assert_allclose(depth[finite] * DEPTH_UNIT_M, frame.depth[finite], atol=0.006)
    assert (depth[~np.isfinite(frame.depth)] == 0).all()
    mask = cv2.imread(str(tmp_path / "dm" / "masks" / split / f"{stem}.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(mask.astype(np.int64) - 1, frame.seg)
