"""The YAML files shipped in data/ load as what the docs use them for (scene, hyp, env, dataset)."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[1] / "data"
KIND = {
    "close-range.yaml": "scene",
    "close-range-pylons.yaml": "scene",
    "close-range-transfer.yaml": "scene",
    "scene-pylons.yaml": "scene",
    "scene-transfer.yaml": "scene",
    "scene-detail.yaml": "scene",
    "close-range-detail.yaml": "scene",
    "scene-exposure.yaml": "scene",
    "close-range-exposure.yaml": "scene",
    "scene-dry.yaml": "scene",
    "close-range-dry.yaml": "scene",
    "scene-framing.yaml": "scene",
    "close-range-framing.yaml": "scene",
    "offshore-dusk.yaml": "scene",
    "hyp-continue.yaml": "hyp",
    "hyp-finetune.yaml": "hyp",
    "env-idle-machine.yaml": "env",
    "turbines-with-close-range.yaml": "dataset",
    "ablation-control.yaml": "dataset",
    "ablation-pylons.yaml": "dataset",
    "ablation-transfer.yaml": "dataset",
    "ablation-detail.yaml": "dataset",
    "ablation-exposure.yaml": "dataset",
    "ablation-dry.yaml": "dataset",
    "ablation-framing.yaml": "dataset",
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
        assert spec.names == ("rotor", "blade", "tower")
        if name.startswith("ablation-"):
            root = DATA / "ablation" / name.removeprefix("ablation-").removesuffix(".yaml")
            assert spec.root == root
            assert spec.sources("train") == (root / "default/images/train", root / "close/images/train")
        else:
            assert spec.root == DATA
            assert spec.sources("train") == (DATA / "turbines-seed0/images/train", DATA / "close/train/images/train")


@pytest.mark.parametrize("arm", ["pylons", "transfer", "detail", "exposure", "dry", "framing"])
def test_ablation_scenes_differ_from_their_base_only_by_the_arm(arm):
    """The arms' scenes: the default and close-range scenes plus pylons (close-ups, detail, exposure, ...)."""
    import dataclasses

    from wtkit.sim import load_scene_config

    closeup = (0.0, 0.0) if arm == "pylons" else (0.1, 0.3)
    detail = (0.4, 1.2) if arm in ("detail", "exposure", "dry", "framing") else (0.0, 0.0)
    exposure = (0.8, (1.0, 1.8)) if arm in ("exposure", "dry", "framing") else (0.0, (1.0, 1.0))
    dry = (0.0, 1.0) if arm == "dry" else (0.0, 0.0)
    for base, variant, close_p in ((None, f"scene-{arm}.yaml", closeup[0]),
                                   (DATA / "close-range.yaml", f"close-range-{arm}.yaml", closeup[1])):
        want = load_scene_config(base)
        want = dataclasses.replace(
            want, pylons=dataclasses.replace(want.pylons, prob=0.4),
            camera=dataclasses.replace(want.camera, blade_closeup_prob=close_p),
            environment=dataclasses.replace(want.environment, ground_detail=detail, dry_land=dry),
            effects=dataclasses.replace(want.effects, auto_exposure_prob=exposure[0], tone_contrast=exposure[1]),
        )
        if arm == "framing" and base is None:  # the photographs' box sizes: larger rotors, nearer neighbours
            want = dataclasses.replace(
                want, camera=dataclasses.replace(want.camera, rotor_px=(120.0, 1200.0)),
                distractors=dataclasses.replace(want.distractors, distance_factor=(1.2, 4.0)),
            )
        assert load_scene_config(DATA / variant) == want
