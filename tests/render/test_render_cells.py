"""Tests of pymgran.render.cells (the cell behind the beads)."""

import numpy as np

from pymgran.render import BeadStyle, Look, View, rasterize


def test_custom_look_and_cell():
    look = Look(background=(255, 255, 255), styles={0: BeadStyle((0, 255, 0), (0, 255, 0), layer=0)})
    v = View(0.0, 0.0, 0.04, 0.04, 40, 40)
    img = rasterize(np.array([[0.02, 0.02]]), 0.005, [0], v, look, cell=(0.01, 0.03, 0.005))
    assert tuple(img[20, 20]) == (0, 255, 0)
    assert tuple(img[20, 2]) == look.outside  # left of the cell
    assert tuple(img[38, 20]) == look.outside  # below the floor
    assert tuple(img[2, 20]) == (255, 255, 255)
