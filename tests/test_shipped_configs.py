"""The YAML files shipped in data/ load as what the docs use them for (scene, hyp, env, dataset)."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[1] / "data"
KIND = {
    "close-range.yaml": "scene",
    "offshore-dusk.yaml": "scene",
    "hyp-continue.yaml": "hyp",
    "hyp-finetune.yaml": "hyp",
    "env-idle-machine.yaml": "env",
    "turbines-with-close-range.yaml": "dataset",
}


def test_every_shipped_yaml_is_covered():
    assert sorted(p.name for p in DATA.glob("*.yaml")) == sorted(KIND)


@pytest.mark.parametrize("name", sorted(KIND))
def test_shipped_yaml_loads(name):
    path = DATA / name
    kind = KIND[name]
    if kind == "scene":
        from wtkit.sim import load_scene_config

        assert load_scene_config(path) != load_scene_config(None)
    elif kind == "hyp":
        from wtkit.training.hyp import load_hyp

        assert load_hyp(path) != load_hyp(None)
    elif kind == "env":
        from wtkit.rl.config import EnvConfig, load_env_config

        assert load_env_config(path) != EnvConfig()
    else:
        from wtkit.data.yolo import load_data_yaml

        spec = load_data_yaml(path)
        assert spec.root == DATA and spec.names == ("rotor", "blade", "tower")
        assert spec.sources("train") == (DATA / "turbines-seed0/images/train", DATA / "close/train/images/train")
