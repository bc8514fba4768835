"""Dataset-folder bookkeeping: stems, temporary files per shard, refusals, --overwrite scope, streamed writes."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from wtkit.data.layout import Layout, check_out_dir, clear_outputs, stem_of
from wtkit.errors import ConfigError
from wtkit.fsio import atomic_open, atomic_write_bytes, is_temp_file


def test_stems_are_zero_padded_indices() -> None:
    assert stem_of(42, 100) == "000042"
    assert stem_of(5, 2_000_000) == "0000005"


def _touch(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"x")
    return path


def test_remove_temp_files_only_of_this_shard(tmp_path: Path) -> None:
    layout = Layout(tmp_path)
    t4 = _touch(tmp_path / "images" / "train" / ".000004.jpg.k2j3.tmp")
    t5 = _touch(tmp_path / ".records" / ".000005.json.zz91.tmp")
    t_manifest = _touch(tmp_path / ".manifest.jsonl.q1.tmp")
    t_coco = _touch(tmp_path / "annotations" / ".instances_val.json.a8.tmp")
    done = _touch(tmp_path / ".records" / "000004.json")
    image = _touch(tmp_path / "images" / "train" / "000004.jpg")
    assert layout.done_stems() == {"000004"}
    assert layout.remove_temp_files((1, 2)) == 1  # index 5 only; shared files may be another shard's
    assert not t5.exists() and t4.exists() and t_manifest.exists() and t_coco.exists()
    assert layout.remove_temp_files() == 3
    assert not t4.exists() and not t_manifest.exists() and not t_coco.exists()
    assert done.exists() and image.exists()


def test_check_out_dir_modes(tmp_path: Path) -> None:
    assert check_out_dir(tmp_path / "absent", "new") is False
    foreign = tmp_path / "foreign"
    _touch(foreign / "a.txt")
    for mode in ("new", "resume", "overwrite"):
        with pytest.raises(ConfigError, match=f"--out: {foreign} is not empty"):
            check_out_dir(foreign, mode)
    ds = tmp_path / "ds"
    _touch(ds / "config.yaml")
    with pytest.raises(ConfigError, match="use --resume to continue it or --overwrite to replace it"):
        check_out_dir(ds, "new")
    assert check_out_dir(ds, "resume") is True
    assert check_out_dir(ds, "overwrite") is True
    afile = _touch(tmp_path / "f")
    with pytest.raises(ConfigError, match="exists and is not a folder"):
        check_out_dir(afile, "new")


def test_clear_outputs_keeps_foreign_files(tmp_path: Path) -> None:
    for rel in ("config.yaml", "data.yaml", "manifest.jsonl", "images/train/000000.jpg", ".records/000000.json"):
        _touch(tmp_path / rel)
    mine = _touch(tmp_path / "notes" / "readme.txt")
    clear_outputs(tmp_path)
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")) == ["notes", "notes/readme.txt"]
    assert mine.read_bytes() == b"x"


def test_atomic_open_streams_keeps_target_on_error_and_uses_umask(tmp_path: Path) -> None:
    target = tmp_path / "manifest.jsonl"
    target.write_bytes(b"old\n")
    with pytest.raises(RuntimeError), atomic_open(target) as fh:
        fh.write(b"half")
        raise RuntimeError("killed")
    assert target.read_bytes() == b"old\n" and not any(is_temp_file(p) for p in tmp_path.iterdir())
    with atomic_open(target, fsync=False) as fh:
        fh.write(b"a\n")
        fh.write(b"b\n")
    assert target.read_bytes() == b"a\nb\n"
    mask = os.umask(0o022)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask
    assert atomic_write_bytes(tmp_path / "x", b"1", fsync=False).stat().st_mode & 0o777 == 0o666 & ~mask


def test_test_only_dataset_writes_every_split_key_as_yolov5_needs(tmp_path: Path) -> None:
    import yaml

    from wtkit.data.genconfig import load_gen_config
    from wtkit.data.generate import generate_dataset
    from wtkit.data.yolo import list_images, load_data_yaml
    from wtkit.errors import DataError

    cfg = load_gen_config(None, {"num_images": 2, "seed": 1, "resolution": (48, 32), "splits": (0.0, 0.0, 1.0)})
    generate_dataset(cfg, tmp_path / "ds", workers=1)
    data = yaml.safe_load((tmp_path / "ds" / "data.yaml").read_text())
    # YOLOv5's check_dataset: the keys train, val and names must exist, and the val paths must exist
    assert {"train", "val", "test", "names"} <= set(data)
    root = Path(data["path"])
    for split in ("train", "val", "test"):
        assert data[split] == f"images/{split}"
        assert (root / "images" / split).is_dir() and (root / "labels" / split).is_dir()
    assert sorted(p.name for p in (root / "images" / "test").iterdir()) == ["000000.jpg", "000001.jpg"]
    assert not any((root / "images" / "val").iterdir())
    spec = load_data_yaml(tmp_path / "ds" / "data.yaml")
    assert len(list_images(spec, "test")) == 2
    with pytest.raises(DataError, match="val: no images found in"):
        list_images(spec, "val")
