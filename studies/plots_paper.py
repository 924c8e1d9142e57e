"""Figures of the ``paper`` study: Fig. 10, Figs. 13-16 and Fig. 17 with the paper's values.

Drawing only (the numbers come from :mod:`.study_paper`). Time is from casing separation; the
paper puts that instant at 100 s. Every panel has labelled axes with units, the limits drawn
(3 m/s down, 2 m/s sideways, 7 deg tilt, 80 m withdrawal) and the paper's values marked.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from marsbrake.dynamics import layout
from marsbrake.sim.flight import Landing
from marsbrake.studies.study_kit import save_figure

T_LABEL = "t from casing separation [s] (paper: 100 s + t)"
PAPER_STYLE = dict(color="tab:red", ls=":", lw=1.5)
LIMIT_STYLE = dict(color="k", ls="--", lw=1.0)


def _figure(rows: int, cols: int, size: tuple[float, float]) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, np.atleast_1d(fig.subplots(rows, cols))


def _finish(ax) -> None:
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")


def fig10(landing: Landing, ideal: dict, ours: dict[str, float]) -> Callable[[Path], None]:
    """Orientation and horizontal speed of the deflection manoeuvre, loop and idealised."""
    from marsbrake.studies.study_paper import signed_tilt_deg

    fig, ax = _figure(1, 2, (12, 4.5))
    t0 = landing.report.mode_times_s.get(9, 0.0)
    after = landing.t_s >= t0
    phi, vn = signed_tilt_deg(landing)
    t = landing.t_s[after] - t0
    ax[0].plot(t, phi[after], label="closed loop: tilt towards the drift")
    ax[0].plot(ideal["t_s"], ideal["tilt_deg"], **PAPER_STYLE, label="paper's process (Fig. 10)")
    for s in (1, -1):
        ax[0].axhline(20.0 * s, **LIMIT_STYLE, label="F_max = ±20 deg" if s > 0 else None)
    ax[0].set(xlabel="t from loop closure [s]", ylabel="tilt from the vertical [deg]",
              title="Fig. 10: orientation")
    ax[1].plot(t, vn[after], label="closed loop: horizontal speed")
    ax[1].plot(ideal["t_s"], ideal["vn_m_s"], **PAPER_STYLE, label="paper's process (Fig. 10)")
    k = int(np.argmax(ideal["tilt_deg"] >= 19.99))
    ax[1].plot(ideal["t_s"][k], 1.33, "r*", ms=10, label="paper: 1.33 m/s at 20 deg")
    j = int(np.argmax(ideal["tilt_deg"] <= -19.99))
    rev = int(np.argmax(ideal["t_s"] >= 12.0))
    ax[1].plot(ideal["t_s"][j], ideal["vn_m_s"][rev] - 2.65, "rv", ms=9,
               label="paper: 2.65 m/s lost at -20 deg")
    ax[1].axhline(15.0, color="tab:red", ls="-.", lw=1, label="paper: about 15 m/s")
    ax[1].set(xlabel="t from loop closure [s]", ylabel="horizontal speed [m/s]",
              title=f"distance L: ours {ours.get('fig10_L', math.nan):.0f} m, paper 127 m, "
                    f"idealised {ideal['distance_m']:.0f} m")
    for a in ax:
        _finish(a)
    fig.suptitle("Deflection manoeuvre (paper sec. 3.2.2), paper-withdrawal without "
                 "perturbations, F_max = 20 deg")
    return save_figure(fig)


def fig13_16(landing: Landing, ours: dict[str, float]) -> Callable[[Path], None]:
    """Draw the panels of Figs. 13-16 for ``paper-worst`` with the paper's values and the limits."""
    t, x, ch, r = landing.t_s, landing.x, landing.chamber_thrust_N, landing.report
    fig, ax = _figure(2, 3, (16, 8.5))
    ax = ax.ravel()
    ax[0].plot(t, x[:, 2], label="height [m]")
    ax[0].set(xlabel=T_LABEL, ylabel="height [m]", title="Fig. 13: height")
    a = ax[1]
    a.plot(t, -x[:, 5], label="descent speed")
    a.plot(t, np.hypot(x[:, 3], x[:, 4]), label="horizontal speed")
    a.axhline(3.0, **LIMIT_STYLE, label="3 m/s down limit")
    a.axhline(2.0, color="k", ls="-.", lw=1.0, label="2 m/s sideways limit")
    a.plot(r.flight_time_s, 1.65, "r*", ms=10, label="paper: 1.65 m/s at contact")
    a.plot(r.flight_time_s, r.horizontal_speed_m_s, "ko", ms=5,
           label=f"ours: {r.horizontal_speed_m_s:.2f} m/s at contact")
    a.set(xlabel=T_LABEL, ylabel="speed [m/s]", title="Fig. 13: speeds", ylim=(0, 40))
    a = ax[2]
    from marsbrake.studies.study_paper import signed_tilt_deg

    a.plot(t, np.abs(signed_tilt_deg(landing)[0]), label="tilt from the vertical")
    a.axhline(7.0, **LIMIT_STYLE, label="7 deg limit at contact")
    a.axhline(10.0, **PAPER_STYLE, label="paper: about 10 deg while braking")
    a.axhline(ours.get("worst_tilt", math.nan), color="k", lw=0.8,
              label=f"ours: median {ours.get('worst_tilt', math.nan):.1f} deg (from ip = 9)")
    a.set(xlabel=T_LABEL, ylabel="tilt [deg]", title="Fig. 13: orientation")
    a = ax[3]
    a.plot(t, np.degrees(x[:, layout.TCD]), label="TCD Del(1)")
    a.plot(t, np.degrees(x[:, layout.TCC1]), label="TCC1")
    a.plot(t, np.degrees(x[:, layout.TCC2]), label="TCC2")
    for s in (1, -1):
        a.axhline(10.0 * s, **PAPER_STYLE, label="paper: static TCC about ±10 deg"
                  if s > 0 else None)
    a.set(xlabel=T_LABEL, ylabel="drive angle [deg]", title="Fig. 14: TCD and TCC angles")
    a = ax[4]
    a.plot(t, x[:, layout.THRUST] / 1000.0, label="braking-engine thrust")
    a.set(xlabel=T_LABEL, ylabel="thrust [kN]", title="Fig. 15: thrust")
    a = ax[5]
    a.plot(t, ch[:, 0] - ch[:, 2], label="P1 - P3")
    a.plot(t, ch[:, 1] - ch[:, 3], label="P2 - P4")
    for s in (1, -1):
        a.axhline(500.0 * s, **PAPER_STYLE, label="paper: up to ±500 N" if s > 0 else None)
    a.set(xlabel=T_LABEL, ylabel="chamber thrust difference [N]",
          title=f"Fig. 16: chamber thrust difference (ours max {ours.get('worst_dp', 0):.0f} N)")
    for a in ax:
        a.set_xlim(left=min(-2.0, float(t[0])))
        _finish(a)
    verdict = r.cause or "landed within limits"
    fig.suptitle(f"paper-worst (sec. 3.3) with the paper gains: {verdict}")
    return save_figure(fig)


def fig17(landing: Landing) -> Callable[[Path], None]:
    """Ground track and distance from the separation point of ``paper-withdrawal``."""
    t, x, r = landing.t_s, landing.x, landing.report
    sep = landing.separation_point_L_m
    after = t >= 0
    dx, dy = x[after, 0] - sep[0], x[after, 1] - sep[1]
    fig, ax = _figure(1, 2, (12, 5))
    circle = np.linspace(0, 2 * math.pi, 200)
    a = ax[0]
    a.plot(dx, dy, label="ground track after separation")
    a.plot(80 * np.cos(circle), 80 * np.sin(circle), **LIMIT_STYLE, label="80 m limit")
    a.plot(87 * np.cos(circle), 87 * np.sin(circle), **PAPER_STYLE, label="paper: 87 m")
    a.plot(0, 0, "kx", label="separation point")
    a.set_aspect("equal", adjustable="datalim")
    a.set(xlabel="x_L from the separation point [m]", ylabel="y_L from the separation point [m]",
          title=f"Fig. 17: withdrawal, ours {r.withdrawal_m:.0f} m")
    a = ax[1]
    a.plot(t[after], np.hypot(dx, dy), label="distance from the separation point")
    a.axhline(80.0, **LIMIT_STYLE, label="80 m limit")
    a.axhline(87.0, **PAPER_STYLE, label="paper: 87 m")
    a.set(xlabel=T_LABEL, ylabel="distance [m]", title="Fig. 17: distance")
    for a in ax:
        _finish(a)
    fig.suptitle("paper-withdrawal (Vn0 = 1 m/s, sec. 3.3) with the paper gains")
    return save_figure(fig)
