"""The training recipe's package is imported lazily, and the label writers need no torch."""

from __future__ import annotations

import subprocess
import sys


def test_training_package_and_label_writers_do_not_import_torch() -> None:
    code = (
        "import sys\n"
        "import wtkit.training\n"
        "import wtkit.data.labels, wtkit.data.worker\n"
        "from wtkit.training import TrainConfig\n"
        "TrainConfig(data='data.yaml')\n"
        "print('torch' in sys.modules, sorted(wtkit.training.__all__))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout == "False ['NonFiniteLossError', 'TrainConfig', 'TrainProgress', 'TrainResult', 'train']\n"


def test_training_entry_point_is_the_engine() -> None:
    import wtkit.training
    from wtkit.training import engine

    assert wtkit.training.train is engine.train
    assert wtkit.training.TrainConfig is engine.TrainConfig
