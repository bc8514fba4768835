"""The preview mosaic: boxes drawn in class colours at the right place, grid shape, JPEG written."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from wtkit.viz.preview import class_colour, draw_labels, mosaic, write_preview


def test_draw_labels_draws_box_border_in_class_colour() -> None:
    img = np.zeros((60, 80, 3), np.uint8)
    out = draw_labels(img, [(2, 10, 30, 20, 50)], ("rotor", "blade", "tower"))  # narrow box: no name tag
    assert img.sum() == 0  # input untouched
    colour = np.array(class_colour(2))
    assert (out[40, 10] == colour).all() and (out[40, 19] == colour).all()  # left and right edges (x2 exclusive)
    assert (out[40, 15] == 0).all()  # inside stays
    assert (out[40, 25] == 0).all() and (out[25, 15] == 0).all()  # outside stays


def test_draw_labels_scales_boxes() -> None:
    out = draw_labels(np.zeros((30, 40, 3), np.uint8), [(0, 20, 20, 40, 40)], ("rotor",), scale=0.5)
    assert (out[15, 10] == class_colour(0)).all()


def test_mosaic_grid() -> None:
    tiles = [np.full((10, 20, 3), i, np.uint8) for i in range(6)]
    grid = mosaic(tiles, cols=4, gap=2)
    assert grid.shape == (2 * 10 + 2, 4 * 20 + 3 * 2, 3)
    assert grid[0, 0, 0] == 0 and grid[0, 22, 0] == 1 and grid[12, 22, 0] == 5
    assert grid[12, 44:, 0].max() == 0  # empty cells stay black


def test_write_preview(tmp_path: Path) -> None:
    items = []
    for i in range(5):
        p = tmp_path / f"{i}.jpg"
        cv2.imwrite(str(p), np.full((120, 160, 3), 40 * i, np.uint8))
        items.append((p, [(0, 10, 10, 100, 90)]))
    out = write_preview(tmp_path / "preview.jpg", items, ("rotor", "blade", "tower"), tile_width=80)
    img = cv2.imread(str(out))
    assert img.shape[1] == 4 * 80 + 3 * 2 and img.shape[0] == 2 * 60 + 2 + 18
