"""Shared fixtures: small, fast scenes and a bed cache of the test run's own."""

import os

import pytest

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")


@pytest.fixture(scope="session", autouse=True)
def bed_cache(tmp_path_factory):
    """Every pytest run (each xdist worker) settles its own beds into a fresh cache."""
    path = tmp_path_factory.mktemp("cache")
    old = os.environ.get("PYMGRAN_CACHE")
    os.environ["PYMGRAN_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("PYMGRAN_CACHE", None)
    else:
        os.environ["PYMGRAN_CACHE"] = old


def small_scene(kind="rigid", n=5, seed=0, width=0.08, depth=0.06, h0=0.05, pour_glass=False, **intruder):
    """A scene on a small bed (~250 grains, the plain pour unless pour_glass: the mechanism
    tests' beds; the glass pour has tests of its own) with cheaper pymunk numerics than the
    default (30 iterations at dt 1e-4 s), so that a run takes a second or two;
    tests of accuracy set their own. (The --fast preset, 2.5e-4 s, lets a 3 x 2
    jet tunnel into this bed at H0 = 0.1 m: the guard stops it.)"""
    from pymgran.model.scene import Bed, Cell, Drop, Intruder, PymunkNumerics, Scene

    if kind == "jet":
        intr = Intruder(kind="jet", rows=intruder.pop("rows", n), columns=intruder.pop("columns", 1), **intruder)
    else:
        intr = Intruder(kind=kind, n=n, **intruder)
    return Scene(
        cell=Cell(width_m=width),
        bed=Bed(depth_m=depth, seed=seed, pour_glass=pour_glass),
        intruder=intr,
        drop=Drop(h0_m=h0),
        pymunk=PymunkNumerics(dt_s=1e-4, iterations=30),
    )
