"""Blades of one rotor: its pixels split into arms by their angle around the hub.

The angular histogram of the rotor's pixels (those beyond twice the hub radius) breaks into
arms at empty sectors of at least ``arm_gap_deg`` (:func:`_arms`); slivers next to the hub join
the nearest arm (:func:`_merge_stubs`); a blade component whose far part lies in one arm is that
arm entirely (:func:`_arms_by_component`).
"""

from __future__ import annotations

import math

import numpy as np

from wtkit.data.masks.config import SeparationConfig


def split_arms(
    theta: np.ndarray, r: np.ndarray, comp: np.ndarray, hub_radius: float, cfg: SeparationConfig
) -> np.ndarray:
    """Arm (blade) index per rotor pixel.

    Args:
        theta: angle of every pixel around the hub (radians, 0..2 pi, image coordinates).
        r: distance of every pixel from the hub (px).
        comp: blade component label of every pixel.
        hub_radius: the hub's radius (px).
        cfg: thresholds.
    """
    arm = _merge_stubs(_arms(theta, r, hub_radius, cfg)[0], theta, r, hub_radius)
    return _arms_by_component(arm, comp, r >= 2.0 * hub_radius)


def _arms(theta: np.ndarray, r: np.ndarray, hub_radius: float, cfg: SeparationConfig) -> tuple[np.ndarray, np.ndarray]:
    """Split pixels around a hub into arms by angle.

    Returns:
        ``(arm index per pixel, angular width in degrees per arm)``; arms are numbered
        counter-clockwise in image coordinates from angle 0 (the +x axis).
    """
    far = r >= 2.0 * hub_radius
    if far.sum() < max(1, 0.2 * len(r)):
        far = np.ones(len(r), bool)
    # bins at least 2 px wide at the typical radius: small rotors have too few pixels for 1 degree
    n_bins = int(np.clip(2 * math.pi * float(np.median(r[far])) / 2.0, 12, 360))
    bins = np.minimum((theta * n_bins / (2 * math.pi)).astype(np.int64), n_bins - 1)
    use = bins[far]
    hist = np.bincount(use, minlength=n_bins)
    occupied = hist > max(0, 0.002 * hist.sum())
    if not occupied.any():
        return np.zeros(len(theta), np.int64), np.array([0.0])
    gap = max(1, int(round(cfg.arm_gap_deg * n_bins / 360)))
    # circular runs of occupied bins separated by >= gap empty bins
    start = int(np.flatnonzero(~occupied)[0]) if (~occupied).any() else 0
    order = (np.arange(n_bins) + start) % n_bins
    arm_of_bin = np.full(n_bins, -1, np.int64)
    widths: list[int] = []
    current, empty_run = -1, gap
    for b in order:
        if occupied[b]:
            if empty_run >= gap or current < 0:
                current += 1
                widths.append(0)
            arm_of_bin[b] = current
            widths[current] += 1 + (empty_run if empty_run < gap else 0)
            empty_run = 0
        else:
            empty_run += 1
    # bins between arms go to the angularly nearest arm
    assigned = np.flatnonzero(arm_of_bin >= 0)
    if assigned.size < n_bins:
        missing = np.flatnonzero(arm_of_bin < 0)
        diff = np.abs(missing[:, None] - assigned[None, :])
        diff = np.minimum(diff, n_bins - diff)
        arm_of_bin[missing] = arm_of_bin[assigned[diff.argmin(axis=1)]]
    deg = np.array(widths, np.float64) * 360.0 / n_bins
    return arm_of_bin[bins], deg


def _merge_stubs(arm: np.ndarray, theta: np.ndarray, r: np.ndarray, hub_radius: float) -> np.ndarray:
    """Give stubs (a sliver of a blade root next to the hub: under 10 % of the rotor's pixels and
    within 4 hub radii) to the angularly nearest real arm."""
    labels = np.unique(arm)
    if labels.size < 2:
        return arm
    total, near = len(arm), 4.0 * hub_radius + 4.0
    stub = [a for a in labels if (arm == a).sum() < 0.1 * total and float(r[arm == a].max()) < near]
    real = [a for a in labels if a not in stub]
    if not stub or not real:
        return arm
    mean = {a: math.atan2(np.sin(theta[arm == a]).mean(), np.cos(theta[arm == a]).mean()) for a in labels}
    out = arm.copy()
    for a in stub:
        d = [abs((mean[a] - mean[b] + math.pi) % (2 * math.pi) - math.pi) for b in real]
        out[arm == a] = real[int(np.argmin(d))]
    return out


def _arms_by_component(arm: np.ndarray, comp: np.ndarray, far: np.ndarray) -> np.ndarray:
    """A blade component whose pixels away from the hub all lie in one arm is that arm entirely
    (its root next to the hub too, where angles around an imprecise hub centre mislead)."""
    out = arm.copy()
    for c in np.unique(comp):
        sel = comp == c
        arms = np.unique(arm[sel & far])
        if arms.size == 1:
            out[sel] = arms[0]
    return out
