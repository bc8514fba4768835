"""The shipped policy: yolo perception with the shipped detector, and flown by `wtkit eval` as it is."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from wtkit.cli import app

ROOT = Path(__file__).resolve().parents[2]
POLICY = Path("weights") / "wtkit-dqn-turbine.zip"
DETECTOR = Path("weights") / "wtkit-yolov5s-turbine.pt"


def test_the_shipped_policy_flies_with_the_shipped_detector_and_its_card_names_both():
    """The policy's run record points at the shipped detector's path; the card names the file now there
    (the policy's evaluation with it) and the policy file by their hashes."""
    from wtkit.rl.policy_io import check_spaces, env_spaces, file_sha256, read_policy_file

    pf = read_policy_file(ROOT / POLICY)
    check_spaces(pf, *env_spaces())
    run = pf.run_meta
    assert run["perception"] == "yolo" and Path(run["weights"]) == DETECTOR
    assert not run["constant_obs"] and run["env_config"]["actions"] == "authors"
    edge = run["env_config"]["edge"]
    assert edge["blade_only"] and edge["leading_only"]  # the leading edge on blade pixels
    card = (ROOT / "docs" / "policy-card.md").read_text(encoding="utf-8")
    assert file_sha256(ROOT / DETECTOR)[:16] in card and file_sha256(ROOT / POLICY)[:16] in card


def test_eval_flies_the_shipped_policy_with_no_other_argument(tmp_path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(ROOT)  # the run record names the detector relative to the repository
    out = tmp_path / "eval.json"
    r = CliRunner().invoke(
        app, ["eval", "--policy", str(POLICY), "--episodes", "1", "--n-envs", "1", "--json-out", str(out)]
    )
    assert r.exit_code == 0, r.output
    report = json.loads(out.read_text())
    assert report["perception"] == "yolo"
    assert [s["name"] for s in report["stats"]] == ["dqn", "scripted", "random"]
    assert len(report["episodes"]["dqn"]) == 1 and len(report["episodes"]["dqn"][0]["trajectory"]) >= 2
