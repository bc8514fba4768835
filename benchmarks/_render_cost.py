"""What one scene feature costs a render: each scene rendered with and without it, alternately.

Shared by ``bench_pylons.py`` (a power line) and ``bench_exposure.py`` (dry land). The CPU time
(``process_time``, the figure that does not depend on the machine's load) and the wall time of
``Simulator.render`` are recorded for both versions of every scene, alternating which comes first
so that neither always runs on a warmer cache.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np


def paired_render_ms(
    sim: Any, scenes: Sequence[Any], without: Callable[[Any], Any], warm: int = 3
) -> tuple[dict[str, dict[str, list[float]]], list[np.ndarray]]:
    """Render every scene as it is ("with") and as ``without(scene)`` ("without"), alternately.

    Args:
        sim: a ``wtkit.sim.Simulator``.
        scenes: the ``SceneParams`` that have the feature.
        without: the same scene without it.
        warm: scenes rendered first, untimed (the unit-shape library is built on first use).

    Returns:
        ``({"cpu": {"with": ms, "without": ms}, "wall": {...}}, images)``: the times (ms) per scene
        and the RGB image of each scene as it is.
    """
    times = {clock: {"with": [], "without": []} for clock in ("cpu", "wall")}
    images = []
    for prm in scenes[:warm]:
        sim.render(prm)
    for i, prm in enumerate(scenes):
        for which in ("with", "without") if i % 2 == 0 else ("without", "with"):
            c0, t0 = time.process_time(), time.perf_counter()
            frame = sim.render(prm if which == "with" else without(prm))
            times["cpu"][which].append((time.process_time() - c0) * 1000)
            times["wall"][which].append((time.perf_counter() - t0) * 1000)
            if which == "with":
                images.append(frame.rgb)
    return times, images


def ms_summary(values: Sequence[float], digits: int = 2) -> dict[str, float]:
    """``{"mean_ms", "median_ms"}`` of ``values`` (ms), rounded to ``digits``."""
    return {"mean_ms": round(float(np.mean(values)), digits), "median_ms": round(float(np.median(values)), digits)}
