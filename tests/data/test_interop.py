"""What wtkit writes, read by the tools people use beside it: pycocotools on gen-data's COCO files
and wtkit's saved predictions; YOLOv5's data.yaml rules on a test-only dataset."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest

from wtkit.data.genconfig import load_gen_config
from wtkit.data.generate import generate_dataset
from wtkit.eval.run import MapEvalConfig, run_map_eval


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> Path:
    """10 rendered 160x120 images (objects of every COCO size range), 8 train / 2 val."""
    root = tmp_path_factory.mktemp("interop")
    cfg = load_gen_config(None, {"num_images": 10, "seed": 5, "resolution": (160, 120), "splits": (0.8, 0.2, 0.0)})
    generate_dataset(cfg, root / "ds", workers=1)
    return root / "ds"


def _noisy_predictions(ds: Path, split: str, path: Path) -> Path:
    """Jittered copies of the labelled boxes with random scores, some wrong classes and spurious boxes,
    image_id = file stem (the exchange format)."""
    rng = np.random.default_rng(0)
    coco = json.loads((ds / "annotations" / f"instances_{split}.json").read_text())
    stem_of = {im["id"]: Path(im["file_name"]).stem for im in coco["images"]}
    dets = []
    for ann in coco["annotations"]:
        x, y, w, h = ann["bbox"]
        jitter = rng.normal(0, 0.08, 4) * [w, h, w, h]
        cls = ann["category_id"] if rng.random() < 0.85 else int(rng.integers(0, 3))
        box = [x + jitter[0], y + jitter[1], max(w + jitter[2], 1.0), max(h + jitter[3], 1.0)]
        dets.append({"image_id": stem_of[ann["image_id"]], "category_id": cls, "bbox": box,
                     "score": float(np.round(rng.random(), 2))})  # rounded: ties across images
    for stem in stem_of.values():
        for _ in range(3):
            x, y = rng.uniform(0, 140), rng.uniform(0, 100)
            dets.append({"image_id": stem, "category_id": int(rng.integers(0, 3)),
                         "bbox": [x, y, float(rng.uniform(4, 40)), float(rng.uniform(4, 40))],
                         "score": float(np.round(rng.random() * 0.5, 2))})
    path.write_text(json.dumps(dets))
    return path


def test_pycocotools_scores_saved_predictions_against_gen_data_instances_as_wtkit_does(rendered, tmp_path):
    coco_mod = pytest.importorskip("pycocotools.coco")
    cocoeval_mod = pytest.importorskip("pycocotools.cocoeval")
    split = "train"
    preds = _noisy_predictions(rendered, split, tmp_path / "preds.json")
    saved = tmp_path / "saved.json"
    report = run_map_eval(MapEvalConfig(data=rendered / "data.yaml", split=split, predictions=preds,
                                        save_predictions=saved))
    ours = report.result.coco
    with contextlib.redirect_stdout(io.StringIO()):
        gt = coco_mod.COCO(str(rendered / "annotations" / f"instances_{split}.json"))
        dt = gt.loadRes(str(saved))  # refuses ids that are not the instances file's image ids
        ev = cocoeval_mod.COCOeval(gt, dt, "bbox")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    assert len(gt.getAnnIds()) > 20 and ev.stats[3] > -1 and ev.stats[4] > -1  # small and medium objects
    expected = [ours.map, ours.map50, ours.map75, ours.map_small, ours.map_medium, ours.map_large,
                ours.ar1, ours.ar10, ours.ar100]
    np.testing.assert_allclose(ev.stats[:9], expected, atol=1e-9)
    assert 0.1 < ours.map < 0.9


BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def _results_helper():
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_results", BENCHMARKS / "_results.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _strings(obj):
    if isinstance(obj, dict):
        for v in obj.values():
            yield from _strings(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _strings(v)
    elif isinstance(obj, str):
        yield obj


def test_committed_benchmark_results_hold_no_machine_path() -> None:
    helper = _results_helper()
    files = sorted((BENCHMARKS / "results").glob("*.json"))
    assert len(files) >= 5
    for f in files:
        found = [s for s in _strings(json.loads(f.read_text(encoding="utf-8"))) if helper.is_absolute_path(s)]
        assert not found, f"{f.name}: absolute paths {found[:3]}"
    assert helper.is_absolute_path("/example/w.pt") and helper.is_absolute_path("C:\\x\\w.pt")
    assert not helper.is_absolute_path("weights/w.pt")


def test_benchmark_results_are_written_with_repository_relative_paths(tmp_path) -> None:
    helper = _results_helper()
    scripts = sorted(BENCHMARKS.glob("bench_*.py"))
    assert scripts and all("write_results(" in p.read_text(encoding="utf-8") for p in scripts)  # one writer
    inside = BENCHMARKS.parent / "weights" / "w.pt"
    result = {"weights": str(inside), "runs": [{"data": str(tmp_path / "d.yaml")}], "note": "text / with a slash",
              "n": 3}
    out = helper.write_results(tmp_path / "r.json", result)
    assert json.loads(out.read_text()) == {"weights": "weights/w.pt",
                                           "runs": [{"data": "<outside the repository>/d.yaml"}],
                                           "note": "text / with a slash", "n": 3}
    assert helper.repo_path(inside) == "weights/w.pt"
