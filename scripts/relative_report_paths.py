"""Rewrite the file paths in ``wtkit eval --json-out`` reports (``run.data``, ``run.weights``,
``run.predictions``) relative to the current folder, so reports committed with the docs name no
machine paths::

    python scripts/relative_report_paths.py docs/real/*.json
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path


def main() -> None:
    here = Path.cwd().resolve()
    for name in sys.argv[1:]:
        path = Path(name)
        report = json.loads(path.read_text(encoding="utf-8"))
        run = report.get("run", {})
        for key in ("data", "weights", "predictions"):
            value = run.get(key)
            if isinstance(value, str) and os.path.isabs(value):
                run[key] = os.path.relpath(value, here)
        path.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
        print(f"{path}: run.data = {run.get('data')}")


if __name__ == "__main__":
    main()
