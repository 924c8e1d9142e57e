"""Figures of one landing: the panels of the paper's Figs. 13-16 and Fig. 17 (withdrawal)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from marsbrake.dynamics import layout  # noqa: E402
from marsbrake.dynamics.frames import tilt_rad  # noqa: E402
from marsbrake.tomlio import writing  # noqa: E402

if TYPE_CHECKING:
    from .flight import Landing



def save_png(fig, path: str | Path, dpi: int) -> None:
    """Write ``fig`` to ``path`` through a temporary file and a rename, then close it.

    A figure is never half written, whatever interrupts the write; an ``OSError`` (a full disk)
    names ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.png")
    try:
        with writing(path):
            fig.savefig(tmp, dpi=dpi, format="png")
            tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
        plt.close(fig)

def plot_profile(landing: Landing, ax=None):
    """Draw height, descent and horizontal speed against time onto ``ax``; return ``ax``."""
    if ax is None:
        ax = plt.figure(figsize=(7, 4)).add_subplot()
    t, x = landing.t_s, landing.x
    ax.plot(t, x[:, 2], label="height [m]")
    ax.plot(t, -x[:, 5], label="descent speed [m/s]")
    ax.plot(t, np.hypot(x[:, 3], x[:, 4]), label="horizontal speed [m/s]")
    ax.axhline(3.0, color="k", lw=0.5, ls="--", label="3 m/s vertical limit")
    ax.set_xlabel("t from separation [s]")
    ax.set_yscale("symlog", linthresh=10.0)
    ax.set_title(landing.report.cause or "landed within limits")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return ax


def plot_landing(result: Landing, path: str | Path, title: str = "") -> None:
    """Draw motion parameters, TCD/TCC angles, thrust, chamber differences and the ground track.

    Written to a temporary file and renamed, so that a failed plot leaves no half-written PNG.
    """
    t, x, ch = result.t_s, result.x, result.chamber_thrust_N
    fig, ax = plt.subplots(3, 2, figsize=(12, 11))
    a = ax[0, 0]
    a.plot(t, x[:, 2], label="h [m]")
    a.set_ylabel("height [m]")
    b = a.twinx()
    b.plot(t, -x[:, 5], "C1", label="descent speed [m/s]")
    b.plot(t, np.hypot(x[:, 3], x[:, 4]), "C2", label="horizontal speed [m/s]")
    b.set_ylabel("speed [m/s]")
    b.legend(loc="upper right", fontsize=8)
    a.set_title("motion parameters (Fig. 13)")
    a = ax[0, 1]
    a.plot(t, np.degrees(tilt_rad(x[:, layout.Q_LB])), label="tilt [deg]")
    a.plot(t, np.degrees(np.linalg.norm(x[:, layout.W_B], axis=1)), label="|w| [deg/s]")
    a.axhline(7.0, color="k", lw=0.5, ls="--")
    a.legend(fontsize=8)
    a.set_title("orientation")
    a = ax[1, 0]
    a.plot(t, np.degrees(x[:, layout.TCD]), label="TCD Del(1)")
    a.plot(t, np.degrees(x[:, layout.TCC1]), label="TCC1")
    a.plot(t, np.degrees(x[:, layout.TCC2]), label="TCC2")
    a.set_ylabel("[deg]")
    a.legend(fontsize=8)
    a.set_title("TCD and TCC angles (Fig. 14)")
    a = ax[1, 1]
    a.plot(t, x[:, layout.THRUST] / 1000.0)
    a.set_ylabel("thrust [kN]")
    a.set_title("thrust (Fig. 15)")
    a = ax[2, 0]
    a.plot(t, ch[:, 0] - ch[:, 2], label="P1 - P3")
    a.plot(t, ch[:, 1] - ch[:, 3], label="P2 - P4")
    a.set_ylabel("[N]")
    a.legend(fontsize=8)
    a.set_title("chamber thrust difference (Fig. 16)")
    a = ax[2, 1]
    sep = result.separation_point_L_m
    after = t >= 0
    a.plot(x[after, 0] - sep[0], x[after, 1] - sep[1])
    circle = np.linspace(0, 2 * math.pi, 200)
    a.plot(80 * np.cos(circle), 80 * np.sin(circle), "k--", lw=0.5, label="80 m")
    a.plot(0, 0, "kx", label="separation point")
    a.set_aspect("equal", adjustable="datalim")
    a.set_xlabel("x_L [m]")
    a.set_ylabel("y_L [m]")
    a.legend(fontsize=8)
    a.set_title(f"withdrawal (Fig. 17): {result.report.withdrawal_m:.0f} m")
    for a in ax[:, 0].tolist() + ax[:2, 1].tolist():
        a.set_xlabel("t from separation [s]")
        a.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    save_png(fig, path, dpi=90)
