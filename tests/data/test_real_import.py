"""Turbine instances from semantic masks (wtkit.data.masks) and `wtkit import-masks` (wtkit.data.real).

The masks are drawn with OpenCV one instance at a time, so every instance's true box is known
(the extent of its own layer); the semantic mask is those layers painted together, as in the
WTA dataset (0 background, 1 blade, 2 tower with the hub painted as tower).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from wtkit.cli import app
from wtkit.data.masks import BLADE, ROTOR, TOWER, separate_instances
from wtkit.data.real import ImportConfig, import_masks
from wtkit.errors import ConfigError, DataError

H, W = 300, 480


def _extent(layer: np.ndarray) -> tuple[int, int, int, int]:
    ys, xs = np.nonzero(layer)
    return int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1


def _blade(hub: tuple[float, float], angle_deg: float, length: float, root: float = 10, tip: float = 4, start=6.0):
    """One blade layer: a trapezoid from ``start`` to ``length`` px along ``angle_deg`` (y down)."""
    a = math.radians(angle_deg)
    ux, uy, nx, ny = math.cos(a), math.sin(a), -math.sin(a), math.cos(a)
    x0, y0 = hub[0] + start * ux, hub[1] + start * uy
    x1, y1 = hub[0] + length * ux, hub[1] + length * uy
    pts = [
        (x0 + nx * root / 2, y0 + ny * root / 2),
        (x1 + nx * tip / 2, y1 + ny * tip / 2),
        (x1 - nx * tip / 2, y1 - ny * tip / 2),
        (x0 - nx * root / 2, y0 - ny * root / 2),
    ]
    layer = np.zeros((H, W), np.uint8)
    cv2.fillPoly(layer, [np.round(np.array(pts)).astype(np.int32)], 1)
    return layer


def _tower(x: int, top: int, bottom: int, width: int) -> np.ndarray:
    layer = np.zeros((H, W), np.uint8)
    cv2.rectangle(layer, (x - width // 2, top), (x - width // 2 + width - 1, bottom), 1, -1)
    return layer


def _hub(center: tuple[int, int], radius: int) -> np.ndarray:
    layer = np.zeros((H, W), np.uint8)
    cv2.circle(layer, center, radius, 1, -1)
    return layer


def _compose(towers: list[np.ndarray], blades: list[np.ndarray]) -> np.ndarray:
    """Tower-class layers first, then blades painted on top (blades in front)."""
    mask = np.zeros((H, W), np.uint8)
    for t in towers:
        mask[t > 0] = 2
    for b in blades:
        mask[b > 0] = 1
    return mask


def _close(a, b, tol: int = 3) -> bool:
    return max(abs(int(u) - int(v)) for u, v in zip(a, b, strict=True)) <= tol


def _match(found: list, expected: list, tol: int = 3) -> None:
    """Every expected box has one found box within ``tol`` px per side, and no box is left over."""
    assert len(found) == len(expected), (found, expected)
    left = list(found)
    for e in expected:
        hit = [f for f in left if _close(f, e, tol)]
        assert hit, (e, found)
        left.remove(hit[0])


def _front_turbine(hub: tuple[int, int], length: float, width: int, tower_bottom: int, angles=(-90, 30, 150)):
    """Tower, hub disc and three blades of a turbine seen from the front: (tower layers, blade layers)."""
    tower = _tower(hub[0], hub[1] + 5, tower_bottom, width)
    disc = _hub(hub, 7)
    blades = [_blade(hub, a, length) for a in angles]
    return [tower, disc], blades


def test_single_front_view_turbine_gives_rotor_three_blades_and_tower() -> None:
    towers, blades = _front_turbine((240, 110), 90, 10, 299)
    res = separate_instances(_compose(towers, blades))
    blade_boxes = [_extent(b) for b in blades]
    _match(res.boxes(BLADE), blade_boxes)
    rotor = _extent(np.maximum.reduce([*blades, towers[1]]))  # hub + blades
    _match(res.boxes(ROTOR), [rotor])
    # the tower without the hub disc on it (the synthetic tower label stops under the rotor)
    _match(res.boxes(TOWER), [_extent(towers[0] & ~towers[1].astype(bool))], tol=4)
    assert len({i.turbine for i in res.instances}) == 1


def test_two_overlapping_turbines_are_separated_by_their_hubs() -> None:
    near_t, near_b = _front_turbine((180, 100), 95, 12, 299, angles=(-90, 30, 150))
    far_t, far_b = _front_turbine((300, 130), 60, 8, 240, angles=(-80, 40, 160))
    # the far turbine is behind: paint it first, the near one over it
    mask = _compose(far_t, far_b)
    near = _compose(near_t, near_b)
    mask[near > 0] = near[near > 0]
    assert (far_b[2] & near_b[1]).any()  # a far blade and a near blade overlap in the image
    res = separate_instances(mask)
    assert len(res.boxes(ROTOR)) == 2
    rotors = [_extent(np.maximum.reduce([*b, t[1]])) for t, b in ((near_t, near_b), (far_t, far_b))]
    _match(res.boxes(ROTOR), rotors, tol=4)
    # the near blade that hides part of the far one keeps its box; the far one loses hidden pixels
    assert any(_close(b, _extent(near_b[1])) for b in res.boxes(BLADE))
    assert len(res.boxes(TOWER)) == 2
    # blades, rotor and tower of one turbine share a turbine index
    for inst in res.instances:
        if inst.class_id == TOWER and _close(inst.box[:1], (174,), 2):
            near_turbine = inst.turbine
    assert sum(i.class_id == BLADE and i.turbine == near_turbine for i in res.instances) == 3


def test_touching_blades_are_split_by_angle_around_the_hub() -> None:
    hub = (240, 150)
    blades = [_blade(hub, a, 100, root=16, tip=5, start=4) for a in (-90, 30, 150)]
    disc = _hub(hub, 5)  # a small hub: the blade roots overlap each other around it
    mask = _compose([disc], blades)
    n, _ = cv2.connectedComponents((mask == 1).astype(np.uint8), connectivity=8)
    assert n - 1 == 1  # one blade component
    res = separate_instances(mask)
    _match(res.boxes(BLADE), [_extent(b) for b in blades], tol=4)
    assert len(res.boxes(ROTOR)) == 1 and res.boxes(TOWER) == []


def test_lone_blade_filling_the_frame_is_one_blade_and_one_rotor() -> None:
    layer = np.zeros((H, W), np.uint8)
    cv2.fillPoly(layer, [np.array([[0, 60], [W - 1, 120], [W - 1, 200], [0, 180]], np.int32)], 1)
    res = separate_instances(_compose([], [layer]))
    assert res.boxes(BLADE) == [_extent(layer)] == [(0, 60, W, 201)]
    assert res.boxes(ROTOR) == [(0, 60, W, 201)]
    assert all(i.source == "orphan" for i in res.instances)


def test_blade_behind_a_tower_without_hub_stays_one_blade() -> None:
    blade = np.zeros((H, W), np.uint8)
    cv2.fillPoly(blade, [np.array([[20, 100], [460, 140], [460, 160], [20, 130]], np.int32)], 1)
    tower = _tower(240, 40, 299, 20)
    mask = np.zeros((H, W), np.uint8)
    mask[blade > 0] = 1
    mask[tower > 0] = 2  # the tower in front cuts the blade in two pieces
    res = separate_instances(mask)
    assert res.boxes(BLADE) == [_extent(blade)]
    _match(res.boxes(TOWER), [_extent(tower)], tol=0)


def test_tower_box_excludes_the_nacelle() -> None:
    tower = _tower(200, 120, 299, 14)
    nacelle = np.zeros((H, W), np.uint8)
    cv2.rectangle(nacelle, (170, 100), (260, 122), 1, -1)  # side view: long nacelle on the top
    blades = [_blade((255, 110), a, 90) for a in (-100, 20, 140)]
    res = separate_instances(_compose([tower, nacelle], blades))
    (box,) = res.boxes(TOWER)
    assert _close(box, (193, 123, 207, 300))  # the tower under the nacelle: 14 px wide
    assert len(res.boxes(ROTOR)) == 1 and len(res.boxes(BLADE)) == 3
    (rotor,) = res.boxes(ROTOR)
    assert rotor[0] > 170  # the nacelle's rear end is not part of the rotor


# ---------------------------------------------------------------------------------------------
# the import command


def _write_pair(images: Path, masks: Path, stem: str, mask: np.ndarray) -> None:
    images.mkdir(parents=True, exist_ok=True)
    masks.mkdir(parents=True, exist_ok=True)
    rgb = np.full((H, W, 3), 90, np.uint8)
    rgb[mask == 1] = (230, 230, 230)
    rgb[mask == 2] = (200, 200, 200)
    cv2.imwrite(str(images / f"{stem}.JPG"), rgb)
    cv2.imwrite(str(masks / f"{stem}.png"), mask)


@pytest.fixture
def photos(tmp_path: Path) -> tuple[Path, Path]:
    images, masks = tmp_path / "in" / "images", tmp_path / "in" / "masks"
    towers, blades = _front_turbine((240, 110), 90, 10, 299)
    _write_pair(images, masks, "siteA_01", _compose(towers, blades))
    lone = np.zeros((H, W), np.uint8)
    cv2.fillPoly(lone, [np.array([[0, 60], [W - 1, 120], [W - 1, 200], [0, 180]], np.int32)], 1)
    _write_pair(images, masks, "siteA_02", lone)
    _write_pair(images, masks, "siteB_01", np.zeros((H, W), np.uint8))  # background only
    return images, masks


def test_import_writes_a_complete_dataset(photos: tuple[Path, Path], tmp_path: Path) -> None:
    images, masks = photos
    out = tmp_path / "ds"
    summary = import_masks(ImportConfig(images=images, masks=masks, out=out))
    data = yaml.safe_load((out / "data.yaml").read_text())
    assert data["names"] == ["rotor", "blade", "tower"] and data["val"] == "images/val"
    names = sorted(p.name for p in (out / "images" / "val").iterdir())
    assert names == ["siteA_01.JPG", "siteA_02.JPG", "siteB_01.JPG"]
    assert not (out / "images" / "val" / "siteA_01.JPG").is_symlink()  # copies by default
    lines = (out / "labels" / "val" / "siteA_01.txt").read_text().splitlines()
    assert sorted(int(line.split()[0]) for line in lines) == [0, 1, 1, 1, 2]
    assert (out / "labels" / "val" / "siteB_01.txt").read_text() == ""
    coco = json.loads((out / "annotations" / "instances_val.json").read_text())
    assert len(coco["images"]) == 3 and len(coco["annotations"]) == 5 + 2
    assert [c["id"] for c in coco["categories"]] == [0, 1, 2]
    assert summary.stats["sites"]["siteA"]["images"] == 2
    assert (out / "preview.jpg").stat().st_size > 0
    assert (out / "sites" / "siteB.txt").read_text() == "../images/val/siteB_01.JPG\n"
    records = [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]
    assert [r["site"] for r in records] == ["siteA", "siteA", "siteB"]


def test_site_held_out_split_and_links(photos: tuple[Path, Path], tmp_path: Path) -> None:
    images, masks = photos
    out = tmp_path / "ds"
    import_masks(ImportConfig(images=images, masks=masks, out=out, val_site="siteB", link=True))
    assert sorted(p.name for p in (out / "images" / "train").iterdir()) == ["siteA_01.JPG", "siteA_02.JPG"]
    assert [p.name for p in (out / "images" / "val").iterdir()] == ["siteB_01.JPG"]
    assert (out / "images" / "train" / "siteA_01.JPG").is_symlink()
    assert json.loads((out / "annotations" / "instances_test.json").read_text())["images"] == []


def test_bad_inputs_are_refused_before_anything_is_written(photos: tuple[Path, Path], tmp_path: Path) -> None:
    images, masks = photos
    out = tmp_path / "ds"
    bad = np.zeros((H, W), np.uint8)
    bad[5, 5] = 7
    cv2.imwrite(str(masks / "siteB_01.png"), bad)
    with pytest.raises(DataError, match=r"siteB_01\.png: mask value 7"):
        import_masks(ImportConfig(images=images, masks=masks, out=out))
    assert not out.exists()
    cv2.imwrite(str(masks / "siteB_01.png"), np.zeros((H // 2, W), np.uint8))
    with pytest.raises(DataError, match=r"mask is 480x150 but its photograph is 480x300"):
        import_masks(ImportConfig(images=images, masks=masks, out=out))
    (masks / "siteB_01.png").unlink()
    with pytest.raises(DataError, match=r"no mask for 1 photograph\(s\), e\.g\. siteB_01\.JPG"):
        import_masks(ImportConfig(images=images, masks=masks, out=out))
    cv2.imwrite(str(masks / "siteB_01.png"), np.zeros((H, W), np.uint8))
    with pytest.raises(ConfigError, match=r"--val-site: no photograph of site 'siteC' \(sites found: siteA, siteB\)"):
        import_masks(ImportConfig(images=images, masks=masks, out=out, val_site="siteC"))
    assert not out.exists()


def test_non_empty_output_is_kept_unless_overwrite_of_an_import(photos: tuple[Path, Path], tmp_path: Path) -> None:
    images, masks = photos
    out = tmp_path / "ds"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="is not empty"):
        import_masks(ImportConfig(images=images, masks=masks, out=out))
    with pytest.raises(ConfigError, match="holds no import-masks dataset"):
        import_masks(ImportConfig(images=images, masks=masks, out=out, overwrite=True))
    (out / "notes.txt").unlink()
    import_masks(ImportConfig(images=images, masks=masks, out=out))
    (out / "notes.txt").write_text("mine")
    import_masks(ImportConfig(images=images, masks=masks, out=out, overwrite=True, val_site="siteA"))
    assert (out / "notes.txt").read_text() == "mine"
    assert not (out / "images" / "val" / "siteB_01.JPG").exists()  # the earlier import is replaced


def test_cli_import_then_eval_scores_the_labels_perfectly(photos: tuple[Path, Path], tmp_path: Path) -> None:
    images, masks = photos
    out = tmp_path / "ds"
    runner = CliRunner()
    res = runner.invoke(app, ["import-masks", "--images", str(images), "--masks", str(masks), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "site siteA" in res.output
    coco = json.loads((out / "annotations" / "instances_val.json").read_text())
    stems = {im["id"]: Path(im["file_name"]).stem for im in coco["images"]}
    preds = [
        {"image_id": stems[a["image_id"]], "category_id": a["category_id"], "bbox": a["bbox"], "score": 0.9}
        for a in coco["annotations"]
    ]
    (tmp_path / "p.json").write_text(json.dumps(preds))
    report = tmp_path / "m.json"
    res = runner.invoke(
        app,
        ["eval", "--map", "--data", str(out / "data.yaml"), "--predictions", str(tmp_path / "p.json"),
         "--json-out", str(report)],
    )
    assert res.exit_code == 0, res.output
    assert json.loads(report.read_text())["coco"]["map"] == pytest.approx(1.0)


def test_cli_bad_option_is_one_line_and_exit_2(photos: tuple[Path, Path], tmp_path: Path) -> None:
    images, masks = photos
    res = CliRunner().invoke(
        app,
        ["import-masks", "--images", str(images), "--masks", str(masks), "--out", str(tmp_path / "o"),
         "--site-pattern", "env"],
    )
    assert res.exit_code == 2
    assert "--site-pattern: 'env' has no group" in res.output


# ---------------------------------------------------------------------------------------------
# labelled folders from elsewhere evaluate with `wtkit eval --map` unchanged


def _tiny_photos(folder: Path) -> list[tuple[str, list[tuple[int, int, int, int, int]]]]:
    """Three small photographs and their boxes ``(class, x1, y1, x2, y2)``."""
    folder.mkdir(parents=True, exist_ok=True)
    items = [
        ("IMG_0001", [(0, 10, 10, 60, 50), (2, 30, 50, 40, 110)]),
        ("IMG_0002", [(1, 5, 5, 100, 30)]),
        ("IMG_0003", []),
    ]
    for stem, _ in items:
        cv2.imwrite(str(folder / f"{stem}.jpg"), np.full((120, 160, 3), 100, np.uint8))
    return items


def _perfect_predictions(items, path: Path, class_offset: int = 0) -> Path:
    preds = [
        {"image_id": stem, "category_id": c, "bbox": [x1, y1, x2 - x1, y2 - y1], "score": 0.9}
        for stem, boxes in items
        for c, x1, y1, x2, y2 in boxes
    ]
    path.write_text(json.dumps(preds))
    return path


def _map(runner: CliRunner, data: Path, preds: Path, out: Path) -> dict:
    args = ["eval", "--map", "--data", str(data), "--predictions", str(preds), "--json-out", str(out)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    return json.loads(out.read_text())


def test_eval_of_a_yolo_labelled_folder(tmp_path: Path) -> None:
    root = tmp_path / "export"
    items = _tiny_photos(root / "images" / "test")
    (root / "labels" / "test").mkdir(parents=True)
    for stem, boxes in items:
        lines = [
            f"{c} {(x1 + x2) / 320} {(y1 + y2) / 240} {(x2 - x1) / 160} {(y2 - y1) / 120}"
            for c, x1, y1, x2, y2 in boxes
        ]
        (root / "labels" / "test" / f"{stem}.txt").write_text("\n".join(lines))
    (root / "data.yaml").write_text("test: images/test\nnames: [rotor, blade, tower]\n")  # no path, no train/val
    runner = CliRunner()
    res = runner.invoke(
        app,
        ["eval", "--map", "--data", str(root / "data.yaml"), "--split", "test", "--predictions",
         str(_perfect_predictions(items, tmp_path / "p.json")), "--json-out", str(tmp_path / "m.json")],
    )
    assert res.exit_code == 0, res.output
    report = json.loads((tmp_path / "m.json").read_text())
    assert report["images"] == 3 and report["instances"] == 3
    assert report["coco"]["map"] == pytest.approx(1.0)


def test_eval_of_a_coco_only_folder(tmp_path: Path) -> None:
    """A labelling tool's COCO export (1-based category ids, integer image ids, no YOLO labels)."""
    root = tmp_path / "export"
    items = _tiny_photos(root / "images")
    coco = {
        "images": [
            {"id": k + 1, "file_name": f"{stem}.jpg", "width": 160, "height": 120} for k, (stem, _) in enumerate(items)
        ],
        "annotations": [
            {"id": 10 * k + j, "image_id": k + 1, "category_id": c + 1, "bbox": [x1, y1, x2 - x1, y2 - y1]}
            for k, (_, boxes) in enumerate(items)
            for j, (c, x1, y1, x2, y2) in enumerate(boxes)
        ],
        "categories": [{"id": 1, "name": "rotor"}, {"id": 2, "name": "blade"}, {"id": 3, "name": "tower"}],
    }
    (root / "annotations").mkdir()
    (root / "annotations" / "instances_default.json").write_text(json.dumps(coco))
    runner = CliRunner()
    preds = _perfect_predictions(items, tmp_path / "p.json")  # class indices 0..2 = ids 1..3 in order
    report = _map(runner, root / "annotations" / "instances_default.json", preds, tmp_path / "m.json")
    assert report["images"] == 3 and report["instances"] == 3 and report["names"] == ["rotor", "blade", "tower"]
    assert report["coco"]["map"] == pytest.approx(1.0)
    # the images are found for a detector run (beside the annotations folder, in images/)
    from wtkit.eval.inputs import ground_truth_from_coco

    gt, spec = ground_truth_from_coco(root / "annotations" / "instances_default.json", need_images=True)
    assert [p.name for p in gt.paths] == ["IMG_0001.jpg", "IMG_0002.jpg", "IMG_0003.jpg"]
    assert spec.category_ids == (1, 2, 3)
    (root / "images" / "IMG_0002.jpg").unlink()
    with pytest.raises(DataError, match="image IMG_0002.jpg not found"):
        ground_truth_from_coco(root / "annotations" / "instances_default.json", need_images=True)
    # a wrong category is one line naming the entry
    coco["annotations"][0]["category_id"] = 7
    (root / "annotations" / "instances_default.json").write_text(json.dumps(coco))
    res = runner.invoke(app, ["eval", "--map", "--data", str(root / "annotations" / "instances_default.json"),
                              "--predictions", str(preds)])
    assert res.exit_code == 2 and "annotation 0: category_id 7 is not in 'categories'" in res.output


def test_eval_reports_name_paths_as_given_or_relative_to_the_current_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Reports committed with the docs (docs/real/*.json) name no machine path."""
    from wtkit.eval.run import report_path

    root = tmp_path / "work"
    items = _tiny_photos(root / "export" / "images" / "test")
    (root / "export" / "data.yaml").write_text("test: images/test\nnames: [rotor, blade, tower]\n")
    _perfect_predictions(items, root / "p.json")
    outside = _perfect_predictions(items, tmp_path / "elsewhere.json")
    monkeypatch.chdir(root)
    runner = CliRunner()
    base = ["eval", "--map", "--split", "test", "--json-out", "r.json"]
    res = runner.invoke(app, [*base, "--data", str(root / "export" / "data.yaml"), "--predictions", "./p.json"])
    assert res.exit_code == 0, res.output
    run = json.loads((root / "r.json").read_text())["run"]
    assert run["data"] == "export/data.yaml" and run["predictions"] == "p.json"  # under the folder; as given
    res = runner.invoke(app, [*base, "--data", "export/data.yaml", "--predictions", str(outside)])
    assert res.exit_code == 0, res.output
    run = json.loads((root / "r.json").read_text())["run"]
    assert run["data"] == "export/data.yaml" and run["predictions"] == str(outside)  # outside: absolute
    assert report_path(root / "w" / "best.pt") == "w/best.pt"
    assert report_path("yolov5s") == "yolov5s" and report_path("https://x.org/a.pt") == "https://x.org/a.pt"


def test_eval_of_an_imported_dataset_from_its_coco_file(photos: tuple[Path, Path], tmp_path: Path) -> None:
    """The COCO file import-masks writes scores as its YOLO labels do."""
    images, masks = photos
    out = tmp_path / "ds"
    import_masks(ImportConfig(images=images, masks=masks, out=out))
    coco = json.loads((out / "annotations" / "instances_val.json").read_text())
    stems = {im["id"]: Path(im["file_name"]).stem for im in coco["images"]}
    preds = [
        {"image_id": stems[a["image_id"]], "category_id": a["category_id"], "bbox": [v + 3 for v in a["bbox"]],
         "score": 0.5 + 0.01 * k}
        for k, a in enumerate(coco["annotations"])
    ]
    (tmp_path / "p.json").write_text(json.dumps(preds))
    runner = CliRunner()
    a = _map(runner, out / "data.yaml", tmp_path / "p.json", tmp_path / "a.json")
    b = _map(runner, out / "annotations" / "instances_val.json", tmp_path / "p.json", tmp_path / "b.json")
    assert a["coco"]["map"] == pytest.approx(b["coco"]["map"]) and a["yolo"]["map"] == pytest.approx(b["yolo"]["map"])
    assert 0 < a["coco"]["map"] < 1


# ---------------------------------------------------------------------------------------------
# figures (wtkit.viz.real)


def test_comparison_tile_draws_truth_left_and_confident_predictions_right(tmp_path: Path) -> None:
    from wtkit.viz.preview import class_colour
    from wtkit.viz.real import comparison_tile, highlight_tile, write_small_png

    img = np.zeros((200, 400, 3), np.uint8)
    gt = [(2, 40, 40, 80, 160)]
    preds = [(0, 200, 20, 300, 100, 0.9), (1, 20, 20, 60, 60, 0.1)]  # the second is under conf
    tile = comparison_tile(img, gt, preds, ("rotor", "blade", "tower"), width=200, conf=0.25)
    assert tile.shape == (16 + 100, 2 * 200 + 2, 3)
    left, right = tile[16:, :200], tile[16:, 202:]
    assert (left[50, 20] == class_colour(2)).all()  # the tower's left edge at x 40 / 2
    assert (right[30, 100] == class_colour(0)).all()  # the rotor prediction's left edge at x 200 / 2
    assert not (right == class_colour(1)).all(axis=2).any()  # the low-score blade is not drawn
    assert not (left == class_colour(0)).all(axis=2).any()  # predictions are not on the truth side
    hi = highlight_tile(img, (200, 20, 300, 100), gt, ("rotor", "blade", "tower"), width=200, text="fp")
    assert (hi[16 + 30, 100] == (0, 255, 255)).all()
    path = write_small_png(tmp_path / "f.png", np.concatenate([tile[:, :200], hi], axis=0))
    back = cv2.imread(str(path))
    assert back.shape == (2 * 116, 200, 3) and (back[16 + 50, 20] == class_colour(2)).all()


def test_the_demo_photographs_import_with_a_rotor_per_turbine(tmp_path: Path) -> None:
    """The four real photographs shipped for ``make demo`` (data/real-demo, WTA, Apache-2.0)."""
    root = Path(__file__).resolve().parents[2] / "data" / "real-demo"
    out = tmp_path / "real"
    import_masks(ImportConfig(images=root / "images", masks=root / "masks", out=out))
    counts = {}
    for f in sorted((out / "labels" / "val").glob("*.txt")):
        cls = [int(line.split()[0]) for line in f.read_text().splitlines()]
        counts[f.stem] = (cls.count(0), cls.count(1), cls.count(2))
    assert sorted(counts) == ["envA_17", "envB_03", "envC_01", "envC_03"]
    assert counts["envA_17"] == (1, 3, 1)  # the close-up: one turbine, three blades, its tower
    assert all(r >= 1 and b >= r and t >= 1 for r, b, t in counts.values())
    assert sum(r for r, _, _ in counts.values()) == 10
