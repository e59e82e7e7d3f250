"""The per-run forces figure (``pymgran run --forces-plot PATH``): for a rod, its tilt,
the normal forces on its tip and tail halves (F1, F2: f1f2.py) and the contact torque
about its centre of mass against the tilt rate; for a jet, the resultant contact force."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..physics.forces import resultant
from .f1f2 import analyse, series


def plot_run(track_npz, path, *, kind: str, title: str = "") -> dict | None:
    """Draw track_npz's forces (a file written with forces on) into path (PNG); returns
    the rod's f1f2.analyse numbers (None for a jet)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = np.load(track_npz)
    if "contact" not in d:
        raise ValueError(f"{track_npz} holds no forces (run with --forces)")
    t, pos, contact = d["t"], d["pos"], d["contact"]
    ms = t * 1e3
    if kind == "jet":
        fig, ax = plt.subplots(figsize=(6.4, 3.2))
        f = resultant(contact)
        ax.plot(ms, f[:, 0] * 1e3, label="F_x")
        ax.plot(ms, f[:, 1] * 1e3, label="F_y")
        ax.set(xlabel="t (ms)", ylabel="contact force (mN)", title=title)
        ax.legend(frameon=False)
        numbers = None
    else:
        s = series(t, pos, contact, d["contact_moment"])
        numbers = analyse(t, pos, contact, d["contact_moment"])
        fig, axes = plt.subplots(3, 1, figsize=(6.4, 7.0), sharex=True)
        axes[0].plot(ms, s["tilt_deg"], color="k")
        axes[0].set(ylabel="tilt (deg)", title=title)
        axes[1].plot(ms, np.abs(s["f1_n"]) * 1e3, label="|F1| tip half")
        axes[1].plot(ms, np.abs(s["f2_n"]) * 1e3, label="|F2| tail half")
        axes[1].set(ylabel="normal force (mN)")
        axes[1].legend(
            frameon=False,
            title=f"|F1| > |F2| in {numbers['f1_gt_f2']:.0%} of the tilted samples",
            title_fontsize="small",
        )
        axes[2].plot(ms, s["torque_n_m"] * 1e6, color="tab:red", label="torque")
        axes[2].set(xlabel="t (ms)", ylabel="torque (uN m)")
        tw = axes[2].twinx()
        tw.plot(ms, s["omega_rad_s"], color="tab:grey", lw=0.8, label="d tilt/dt")
        tw.set(ylabel="d tilt / dt (rad/s)")
        axes[2].legend(frameon=False, loc="upper left")
        tw.legend(frameon=False, loc="upper right")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return numbers
