"""The two engines' force histories on the intruder, seed-mean against seed-mean (slow).

A single steel bead (jet 1 x 1) from H0 = 0.05 m into tests/conftest.py's small beds
(8 x 6 cm), bed seeds 0-3, under the viscous glass (glass none: the model on which the
engines' depths agree within 0.4 cm, docs/crosscheck.md), the first 80 ms recorded
with forces on. Per 10 ms bin, the vertical contact force on the bead (its mean over
the bin) is averaged over the seeds on each engine. Single seeds are not compared (the
paths are chaotic). Tolerance, per bin: the difference of the seed means within three
of its standard errors (sqrt(sem_p^2 + sem_r^2)) plus 10 % of the bead's weight (the
engines' resting loads differ by the bed's own creep, a few % of the weight). Also the
impulse over the 80 ms (what stops the bead) within three standard errors of its
difference. Measured: docs/forces.md;
``python tests/test_forces_crosscheck.py`` prints the table.
"""

from __future__ import annotations

import dataclasses
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
from conftest import small_scene  # noqa: E402

SEEDS = (0, 1, 2, 3)
T_S = 0.08
BIN_S = 0.01


def histories(engine: str) -> tuple[np.ndarray, float]:
    """((seeds, bins) mean vertical contact force per bin, N; the bead's weight, N)."""
    from pymgran.model.scene import Glass, RunControl, Scene
    from pymgran.run.simulate import simulate

    out = []
    for seed in SEEDS:
        scene = small_scene(kind="jet", n=1, seed=seed, h0=0.05).replace(
            engine=engine, glass=Glass(law="none"), run=RunControl(t_max_s=T_S, stop_at_rest=False)
        )
        scene = scene.with_glass_calibration(Scene().glass.law)
        if engine == "pymunk":
            scene = scene.replace(
                pymunk=dataclasses.replace(scene.pymunk, iterations=60)
            )  # converged, as the cross-check
        res = simulate(scene, None, progress=False, forces=True)
        fy = res["forces"]["contact"][1:, 0, 1]  # (samples,) the means over each 1 ms sample
        per_bin = int(round(BIN_S * scene.run.sample_hz))
        nb = len(fy) // per_bin
        out.append(fy[: nb * per_bin].reshape(nb, per_bin).mean(axis=1))
        weight = scene.intruder_material.mass_kg * scene.drop.gravity_m_s2
    return np.array(out), weight


def compare():
    p, weight = histories("pymunk")
    r, _ = histories("reference")
    n = min(p.shape[1], r.shape[1])
    p, r = p[:, :n], r[:, :n]
    sem = lambda a: a.std(axis=0, ddof=1) / np.sqrt(len(a))  # noqa: E731
    ip, ir = p.sum(axis=1) * BIN_S, r.sum(axis=1) * BIN_S  # per seed, N s
    return (
        p.mean(axis=0),
        r.mean(axis=0),
        np.sqrt(sem(p) ** 2 + sem(r) ** 2),
        weight,
        (ip.mean(), ir.mean(), float(np.hypot(sem(ip), sem(ir)))),
    )


@pytest.mark.slow
def test_seed_mean_force_histories_agree():
    mp, mr, se, weight, (ip, ir, ise) = compare()
    assert np.all(np.abs(mp - mr) <= 3 * se + 0.1 * weight), (mp / weight, mr / weight, se / weight)
    assert abs(ip - ir) <= 3 * ise, (ip, ir, ise)


if __name__ == "__main__":
    mp, mr, se, weight, (ip, ir, ise) = compare()
    print(
        f"bead weight {weight * 1e3:.3f} mN; vertical contact force / weight per {BIN_S * 1e3:.0f} ms bin, "
        f"seeds {SEEDS}"
    )
    print("t_ms   pymunk  reference  diff  3 sem")
    for i, (a, b, s) in enumerate(zip(mp, mr, se)):
        print(
            f"{(i + 0.5) * BIN_S * 1e3:4.0f}  {a / weight:7.2f}  {b / weight:9.2f}  {(a - b) / weight:5.2f}  "
            f"{3 * s / weight:5.2f}"
        )
    print(
        f"impulse over {T_S * 1e3:.0f} ms: pymunk {ip * 1e3:.3f}, reference {ir * 1e3:.3f} mN s, "
        f"difference {(ip - ir) * 1e3:.3f} +- {ise * 1e3:.3f} (sem)"
    )
