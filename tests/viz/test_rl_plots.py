"""Learning-curve input: episodes read back from stable-baselines3 monitor files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wtkit.viz.rl_plots import read_monitor

HEADER = '#{"t_start": 0.0, "env_id": "wtkit/TurbineInspection-v0"}\nr,l,t\n'


def test_episodes_keep_their_order_when_the_clock_restarts(tmp_path: Path) -> None:
    # A resumed run: the wall-clock column restarts at the resume (episodes 3 and 4 have small t).
    (tmp_path / "monitor.csv").write_text(HEADER + "1.0,10,50.0\n2.0,20,90.0\n3.0,5,1.0\n4.0,7,3.0\n")
    steps, returns, lengths = read_monitor(tmp_path)
    np.testing.assert_array_equal(returns, [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(lengths, [10, 20, 5, 7])
    np.testing.assert_array_equal(steps, [10, 30, 35, 42])


def test_episodes_of_several_environments_interleave_by_their_steps(tmp_path: Path) -> None:
    # Two lockstep environments: env 0 ends episodes at its steps 10 and 25, env 1 at 8 and 30.
    (tmp_path / "monitor.csv").write_text(HEADER + "1.0,10,9.0\n2.0,15,9.5\n")
    (tmp_path / "monitor_1.csv.monitor.csv").write_text(HEADER + "10.0,8,1.0\n20.0,22,2.0\n")
    steps, returns, lengths = read_monitor(tmp_path)
    np.testing.assert_array_equal(returns, [10.0, 1.0, 2.0, 20.0])
    np.testing.assert_array_equal(lengths, [8, 10, 15, 22])
    np.testing.assert_array_equal(steps, np.cumsum([8, 10, 15, 22]))


def test_trajectories_of_every_environment_in_training_order(tmp_path):
    import json

    from wtkit.viz.rl_plots import read_trajectories

    def line(k):
        return json.dumps({"episode": k, "positions": [[0, 0, 0], [1, 0, 0]], "hub": [0, 0, 0]}) + "\n"

    (tmp_path / "trajectories.jsonl").write_text(line(0) + line(100))
    (tmp_path / "trajectories_1.jsonl").write_text(line(0) + line(100))
    (tmp_path / "trajectories_2.jsonl").write_text(line(0))
    assert [t["episode"] for t in read_trajectories(tmp_path)] == [0, 1, 2, 300, 301]


def test_the_plots_import_nothing_from_the_rl_and_eval_packages():
    import ast
    from pathlib import Path

    import wtkit.viz

    for f in Path(wtkit.viz.__file__).parent.glob("*.py"):
        tree = ast.parse(f.read_text(encoding="utf-8"))
        names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
        for stage in ("wtkit.rl", "wtkit.eval"):  # viz draws what its callers pass it
            assert not [m for m in names if m == stage or m.startswith(stage + ".")], (f.name, stage)
