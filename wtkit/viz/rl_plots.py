"""Plots of a policy run that mirror the paper's figures, and of a policy evaluation.

Fig. 4: the centring reward over the image; Fig. 5: mean episode length vs steps; Fig. 6: mean
episode reward vs steps; Fig. 7: trajectories of every 100th episode with the turbine drawn.
Trajectories are shown in the turbine frame of their episode: x = distance in front of the hub
along the rotor axis, y = lateral offset, z = height above the hub (metres).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from wtkit.fsio import atomic_write_bytes

WINDOW = 100
"""Episodes averaged per point of the learning curves (stable-baselines3's stats window)."""


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def _figure(*args: Any, **kwargs: Any) -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.figure(*args, **kwargs)


def read_monitor(run_dir: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Episodes of all ``monitor*.csv`` files in the order they ended: (steps_at_end, returns, lengths).

    The order comes from each environment's own step count at the episode's end (the running sum of
    its file's ``l`` column; environments of a vector env step in lockstep), ties broken by file, not
    from the wall-clock ``t`` column, which restarts when a run is resumed.
    """
    rows: list[tuple[int, int, float, int]] = []
    for k, f in enumerate(sorted(Path(run_dir).glob("monitor*.csv"))):
        with f.open(encoding="utf-8") as fh:
            lines = [ln for ln in fh if not ln.startswith("#")]
        env_steps = 0
        for row in csv.DictReader(lines):
            env_steps += int(row["l"])
            rows.append((env_steps, k, float(row["r"]), int(row["l"])))
    rows.sort()
    r = np.array([x[2] for x in rows], dtype=np.float64)
    ln = np.array([x[3] for x in rows], dtype=np.int64)
    return np.cumsum(ln), r, ln


def rolling_mean(x: np.ndarray, window: int = WINDOW) -> np.ndarray:
    """Mean of the last ``window`` values at each index (fewer at the start)."""
    c = np.cumsum(np.insert(np.asarray(x, dtype=np.float64), 0, 0.0))
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


def plot_curve(
    steps: np.ndarray, values: np.ndarray, ylabel: str, title: str, path: Path, cap: float | None = None
) -> Path:
    """A learning curve: per-episode values (faint) and their rolling mean against environment steps."""
    fig = _figure(figsize=(6.4, 3.6))
    ax = fig.add_subplot(111)
    if len(values):
        ax.plot(steps, values, ".", ms=2, alpha=0.25, color="tab:blue", label="episode")
        ax.plot(steps, rolling_mean(values), color="tab:blue", lw=2, label=f"mean of last {WINDOW}")
    if cap is not None:
        ax.axhline(cap, color="grey", ls="--", lw=1, label="episode cap")
    ax.set_xlabel("environment steps")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, path)


def plot_center_heatmap(scores: np.ndarray, region: float, path: Path) -> Path:
    """The centring reward (paper Fig. 4) of every pixel, ``scores`` (height, width): red +2, pink 0,
    blue -2, the optimal region (``region`` of the half-size) outlined in green."""
    from matplotlib.colors import LinearSegmentedColormap

    z = np.asarray(scores)
    height, width = z.shape
    cmap = LinearSegmentedColormap.from_list("paper", [(0, 0, 1), (1, 0, 1), (1, 0, 0)])
    fig = _figure(figsize=(6.0, 4.6))
    ax = fig.add_subplot(111)
    im = ax.imshow(z, cmap=cmap, vmin=-2, vmax=2, extent=(0, width, height, 0))
    hw, hh = region * width / 2, region * height / 2
    ax.add_patch(
        __import__("matplotlib.patches", fromlist=["Rectangle"]).Rectangle(
            (width / 2 - hw, height / 2 - hh), 2 * hw, 2 * hh, fill=False, ec="lime", lw=2
        )
    )
    fig.colorbar(im, ax=ax, label="center() reward")
    ax.set_title(f"center(): optimal region {region:.2f} of the half-size (green)", fontsize=10)
    ax.set_xlabel("x (px)")
    ax.set_ylabel("y (px)")
    return _save(fig, path)


def turbine_frame(points: np.ndarray, hub: Sequence[float], base: Sequence[float], axis: Sequence[float]) -> np.ndarray:
    """World points (N, 3) in the turbine frame.

    x along the horizontal rotor axis from the hub, y lateral, z up from the tower base (metres).
    """
    a = np.array([axis[0], axis[1], 0.0])
    a /= max(np.linalg.norm(a), 1e-9)
    lat = np.array([-a[1], a[0], 0.0])
    rel = np.asarray(points, dtype=np.float64) - np.array([hub[0], hub[1], base[2]])
    return np.stack([rel @ a, rel @ lat, rel[:, 2]], axis=1)


def _draw_turbine(ax: Any, hub_h: float, radius: float, radii: Sequence[float] = ()) -> None:
    """Rotor disc (grey), tower and the paper's wireframe box, in the hub-centred frame (hub at z = 0).

    ``radii``: the smallest and largest rotor radius of the episodes, dotted where they differ.
    """
    th = np.linspace(0, 2 * np.pi, 60)
    ax.plot(np.zeros_like(th), radius * np.cos(th), radius * np.sin(th), color="grey", lw=1.2)
    for r in radii:
        if abs(r - radius) > 0.05 * radius:
            ax.plot(np.zeros_like(th), r * np.cos(th), r * np.sin(th), color="grey", lw=0.6, ls=":")
    ax.plot([0, 0], [0, 0], [-hub_h, 0], color="grey", lw=3)
    # the paper's green dashed wireframe box around the rotor
    x0, x1 = -5.0, 5.0
    y0, y1 = -radius, radius
    z0, z1 = -radius, radius
    for ys, zs in (((y0, y1), (z0, z0)), ((y0, y1), (z1, z1)), ((y0, y0), (z0, z1)), ((y1, y1), (z0, z1))):
        for x in (x0, x1):
            ax.plot([x, x], ys, zs, color="green", ls="--", lw=1)
    for y in (y0, y1):
        for z in (z0, z1):
            ax.plot([x0, x1], [y, y], [z, z], color="green", ls="--", lw=1)


def read_trajectories(run_dir: Path) -> list[dict[str, Any]]:
    """Recorded trajectories of every training environment, in training order.

    Environment 0 writes ``trajectories.jsonl``, environment r ``trajectories_<r>.jsonl``; each
    numbers its own episodes. With n environments running side by side, episode k of
    environment r is about episode ``k * n + r`` of the run, the number given to it here."""
    run_dir = Path(run_dir)
    files = {0: run_dir / "trajectories.jsonl"}
    for f in run_dir.glob("trajectories_*.jsonl"):
        rank = f.stem.split("_", 1)[1]
        if rank.isdigit():
            files[int(rank)] = f
    n = max(files) + 1
    out = []
    for rank, f in files.items():
        if not f.is_file():
            continue
        for ln in f.read_text(encoding="utf-8").splitlines():
            if ln.strip():
                t = json.loads(ln)
                t["episode"] = int(t["episode"]) * n + rank
                out.append(t)
    return sorted(out, key=lambda t: t["episode"])


def plot_trajectories(trajs: list[dict[str, Any]], path: Path, title: str) -> Path:
    """Trajectories in each episode's hub-centred turbine frame (3-D), coloured by episode.

    Episodes sample different turbines, so every path is drawn relative to its own hub (x in front
    of the rotor, y lateral, z above the hub); the rotor of median size is drawn, other sizes as
    dotted circles. Start marked with a dot, end with a cross.
    """
    import matplotlib

    fig = _figure(figsize=(7.5, 6.0))
    ax = fig.add_subplot(111, projection="3d")
    cmap = matplotlib.colormaps["viridis"]
    n = max(1, len(trajs) - 1)
    hub_heights, radii = [], []
    for i, t in enumerate(trajs):
        pts = turbine_frame(np.asarray(t["positions"]), t["hub"], t["base"], t["rotor_axis"])
        hub_h = float(t["hub"][2] - t["base"][2])
        pts[:, 2] -= hub_h
        c = cmap(i / n)
        ax.plot(
            pts[:, 0], pts[:, 1], pts[:, 2], color=c, lw=1.5, label=f"ep {t['episode']}" if len(trajs) <= 12 else None
        )
        ax.scatter(pts[:1, 0], pts[:1, 1], pts[:1, 2], color=c, s=12)
        ax.scatter(pts[-1:, 0], pts[-1:, 1], pts[-1:, 2], color=c, s=18, marker="x")
        hub_heights.append(hub_h)
        radii.append(float(t["rotor_radius_m"]))
    if trajs:
        _draw_turbine(ax, float(np.median(hub_heights)), float(np.median(radii)), (min(radii), max(radii)))
    ax.set_xlabel("in front of hub (m)")
    ax.set_ylabel("lateral (m)")
    ax.set_zlabel("above hub (m)")
    ax.set_title(title)
    if 0 < len(trajs) <= 12:
        ax.legend(fontsize=7, loc="upper left")
    elif trajs:
        sm = matplotlib.cm.ScalarMappable(
            cmap=cmap, norm=matplotlib.colors.Normalize(trajs[0]["episode"], trajs[-1]["episode"])
        )
        fig.colorbar(sm, ax=ax, shrink=0.6, label="episode")
    ax.view_init(elev=20, azim=-60)
    return _save(fig, path)


def plot_training_run(run_dir: Path, env_cfg: Any, center_scores: np.ndarray) -> list[Path]:
    """Figs. 4-7 of one run, written to ``run_dir/plots/``; returns their paths. ``center_scores``:
    the centring reward of every pixel (:func:`wtkit.rl.reward.center_grid`)."""
    run_dir = Path(run_dir)
    out = run_dir / "plots"
    steps, rets, lens = read_monitor(run_dir)
    paths = [
        plot_center_heatmap(center_scores, env_cfg.reward.region, out / "fig4_center_reward.png"),
        plot_curve(
            steps,
            lens,
            "episode length (steps)",
            "Mean episode length",
            out / "fig5_episode_length.png",
            env_cfg.max_steps,
        ),
        plot_curve(steps, rets, "episode reward", "Mean episode reward", out / "fig6_episode_reward.png"),
        plot_trajectories(
            read_trajectories(run_dir), out / "fig7_trajectories.png", "Every 100th episode of each environment"
        ),
    ]
    return paths


def plot_evaluation(result: dict[str, Any], out_dir: Path, max_paths: int = 25) -> list[Path]:
    """Success/failure bars of every policy and top-down paths of the first episodes of each.

    ``result`` is an ``eval --policy`` report as its JSON holds it: ``stats`` (per policy ``name``,
    ``episodes``, ``success_rate``, ``collisions``, ``target_losses``) and ``episodes`` (per policy
    name, episodes with ``trajectory``, ``hub``, ``success``, ``collided``).
    """
    out_dir = Path(out_dir)
    stats = result["stats"]
    names = [s["name"] for s in stats]
    fig = _figure(figsize=(max(6.4, 1.5 * len(names)), 3.6))
    ax = fig.add_subplot(111)
    x = np.arange(len(names))
    n = np.array([max(1, s["episodes"]) for s in stats], dtype=float)
    ax.bar(x - 0.25, [s["success_rate"] for s in stats], 0.25, label="success", color="tab:green")
    ax.bar(x, np.array([s["collisions"] for s in stats]) / n, 0.25, label="collision", color="tab:red")
    ax.bar(x + 0.25, np.array([s["target_losses"] for s in stats]) / n, 0.25, label="target lost", color="tab:orange")
    ax.set_xticks(x, [n.replace("_", " ") for n in names], fontsize=8)
    ax.set_ylim(0, 1)
    ax.set_ylabel("fraction of episodes")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    paths = [_save(fig, out_dir / "eval_outcomes.png")]
    fig = _figure(figsize=(4.0 * len(names), 4.0))
    for k, name in enumerate(names):
        ax = fig.add_subplot(1, len(names), k + 1)
        for ep in result["episodes"][name][:max_paths]:
            pts = np.asarray(ep["trajectory"])
            hub = np.asarray(ep["hub"])
            # top-down, relative to the hub; the start heading is not aligned across episodes
            rel = pts[:, :2] - hub[:2]
            colour = "tab:green" if ep["success"] else ("tab:red" if ep["collided"] else "tab:orange")
            ax.plot(rel[:, 0], rel[:, 1], color=colour, lw=1, alpha=0.8)
            ax.plot(rel[-1, 0], rel[-1, 1], "x", color=colour, ms=4)
        ax.plot(0, 0, "k^", ms=8)
        ax.set_aspect("equal")
        ax.set_title(name)
        ax.set_xlabel("x - hub (m)")
        ax.grid(alpha=0.3)
    fig.axes[0].set_ylabel("y - hub (m)")
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color=c, label=lab)
        for c, lab in (("tab:green", "success"), ("tab:red", "collision"), ("tab:orange", "other failure"))
    ]
    fig.axes[0].legend(handles=handles, fontsize=8, loc="lower left")
    paths.append(_save(fig, out_dir / "eval_paths.png"))
    return paths
