"""gen-data configuration: YAML forms, overrides, validation messages, CLI errors (nothing is rendered)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from wtkit.cli import app
from wtkit.data.genconfig import (
    GenConfig,
    config_yaml,
    first_difference,
    load_gen_config,
    parse_resolution,
    parse_shard,
    parse_splits,
)
from wtkit.errors import ConfigError
from wtkit.sim import DEFAULT_SCENE_YAML, load_scene_config


def test_defaults_and_overrides() -> None:
    cfg = load_gen_config(None, {"num_images": 12, "resolution": (160, 120), "seed": None})
    assert (cfg.num_images, cfg.width, cfg.height, cfg.seed) == (12, 160, 120, 0)
    assert cfg.scene == load_scene_config(None)


def test_written_config_loads_back_identically(tmp_path: Path) -> None:
    cfg = load_gen_config(None, {"num_images": 7, "splits": (0.5, 0.25, 0.25), "image_format": "png"})
    path = tmp_path / "config.yaml"
    path.write_text(config_yaml(cfg))
    assert load_gen_config(path) == cfg
    assert first_difference(load_gen_config(path), cfg) is None


def test_gen_file_with_scene_section_and_scene_only_file(tmp_path: Path) -> None:
    gen = tmp_path / "gen.yaml"
    gen.write_text("num_images: 9\nscene:\n  camera:\n    fov_deg: [50, 60]\n")
    cfg = load_gen_config(gen)
    assert cfg.num_images == 9 and cfg.scene.camera.fov_deg == (50.0, 60.0)
    assert cfg.scene.light == load_scene_config(None).light
    scene_only = tmp_path / "scene.yaml"
    scene_only.write_text(DEFAULT_SCENE_YAML.read_text().replace("offshore_prob: 0.5", "offshore_prob: 1.0"))
    cfg = load_gen_config(scene_only, {"num_images": 3})
    assert cfg.scene.environment.offshore_prob == 1.0 and cfg.num_images == 3


def test_first_difference_names_dotted_field() -> None:
    a = load_gen_config(None)
    b = load_gen_config(None, {"seed": 4})
    assert first_difference(a, b) == ("seed", 0, 4)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "scene:\n  camera:\n    fov_deg: [90, 40]\n",
            "scene.camera.fov_deg: min 90 > max 40 (expected [min, max] with min <= max)",
        ),
        (
            "scene:\n  camera:\n    min_distance_m: -5\n",
            "scene.camera.min_distance_m: -5 is below 0 (expected a value >= 0)",
        ),
        ("scene:\n  camera:\n    zoom: 2\n", "scene.camera.zoom: unknown config key (expected one of: "),
        ("num_images: 5\ncolour: red\n", "colour: unknown config key (expected one of: image_format, jpeg_quality, "),
        ("num_images: 0\n", "num_images: 0 is below 1 (expected a value >= 1)"),
        ("min_pixels: 0\n", "min_pixels: 0 is below 1 (expected a value >= 1)"),
        ("image_format: gif\n", "image_format: expected one of 'jpg', 'png', got 'gif'"),
        ("resolution: [640, 8]\n", "resolution: expected width and height in 16..8192 pixels, got 640x8"),
        (
            "splits: [0.8, 0.1, 0.2]\n",
            "splits: expected 3 non-negative fractions (train, val, test) summing to 1, got 0.8, 0.1, 0.2",
        ),
    ],
)
def test_config_errors_name_file_and_field(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_gen_config(path)
    assert str(info.value).startswith(f"{path}: {message}")


def test_scene_only_file_errors_name_file(tmp_path: Path) -> None:
    path = tmp_path / "scene.yaml"
    path.write_text("camera:\n  rotor_px: [600, 40]\n")
    with pytest.raises(ConfigError) as info:
        load_gen_config(path)
    assert str(info.value) == f"{path}: camera.rotor_px: min 600 > max 40 (expected [min, max] with min <= max)"


def test_parsers() -> None:
    assert parse_resolution("640x480") == (640, 480)
    assert parse_splits("0.7,0.2,0.1") == (0.7, 0.2, 0.1)
    assert parse_shard("3/4") == (3, 4)
    with pytest.raises(ConfigError, match=r"^--resolution: expected WIDTHxHEIGHT like 640x480, got '640x'$"):
        parse_resolution("640x")
    with pytest.raises(ConfigError, match=r"^--splits: expected 3 non-negative numbers"):
        parse_splits("0.9,0.1")
    with pytest.raises(ConfigError, match=r"^--shard: expected I/N with 0 <= I < N like 0/4, got '3/2'$"):
        parse_shard("3/2")
    with pytest.raises(ConfigError):
        GenConfig(splits=(1.2, -0.1, -0.1))


runner = CliRunner()


def _run(*args: str):
    return runner.invoke(app, ["gen-data", *args])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--resolution", "640x"], "--resolution: expected WIDTHxHEIGHT like 640x480, got '640x'"),
        (
            ["--splits", "0.5,0.5,0.5"],
            "--splits: expected 3 non-negative numbers (train,val,test) summing to 1 like 0.8,0.1,0.1, "
            "got '0.5,0.5,0.5'",
        ),
        (["--shard", "3/2"], "--shard: expected I/N with 0 <= I < N like 0/4, got '3/2'"),
        (
            ["--resume", "--overwrite"],
            "--resume and --overwrite: choose one (--resume continues DIR, --overwrite replaces it)",
        ),
        (["--num-images", "0"], "num_images: 0 is below 1 (expected a value >= 1)"),
        (["--workers", "0"], "--workers: expected an integer >= 1, got 0"),
        (["--overwrite", "--shard", "0/2"], "--overwrite: not allowed with --shard"),
    ],
)
def test_cli_bad_input_one_line_exit_2(tmp_path: Path, args: list[str], message: str) -> None:
    out = tmp_path / "ds"
    result = _run("--out", str(out), *args)
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"error: {message}"), result.output
    assert not out.exists() or not any(out.iterdir())


def test_cli_unknown_config_key_in_file(tmp_path: Path) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text("scene:\n  camera:\n    fov_deg: [60, 50]\n")
    result = _run("--out", str(tmp_path / "ds"), "--config", str(cfg))
    assert result.exit_code == 2
    assert f"error: {cfg}: scene.camera.fov_deg: min 60 > max 50" in result.output


def test_cli_refuses_non_empty_dir_and_leaves_it_untouched(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    out.mkdir()
    keep = out / "notes.txt"
    keep.write_text("mine")
    stamp = keep.stat().st_mtime_ns
    for extra in ([], ["--overwrite"], ["--resume"]):
        result = _run("--out", str(out), "--num-images", "2", *extra)
        assert result.exit_code == 2
        assert f"error: --out: {out} is not empty" in result.output
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert keep.read_text() == "mine" and keep.stat().st_mtime_ns == stamp


def test_cli_unwritable_out_names_path(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    out = blocker / "ds"
    result = _run("--out", str(out), "--num-images", "2")
    assert result.exit_code == 2
    assert f"error: --out: cannot write to {out} (" in result.output
    if os.geteuid() != 0:  # root ignores permission bits
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        result = _run("--out", str(ro / "ds"), "--num-images", "2")
        assert result.exit_code == 2 and f"error: --out: cannot write to {ro / 'ds'} (" in result.output


def test_cli_resume_with_other_config_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    out.mkdir()
    (out / "config.yaml").write_text(config_yaml(load_gen_config(None, {"num_images": 4})))
    result = _run("--out", str(out), "--resume", "--num-images", "5")
    assert result.exit_code == 2
    assert (
        f"error: {out / 'config.yaml'}: the dataset was generated with num_images=4, this run asks for 5"
        in result.output
    )
    assert sorted(p.name for p in out.iterdir()) == ["config.yaml"]
