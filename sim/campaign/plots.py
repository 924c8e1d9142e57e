"""Campaign figures: touchdown scatter with the limit box, and histograms (matplotlib, Agg)."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from ..outcome import CaseOutcome, TouchdownLimits

_HISTOGRAMS = (
    ("vertical_speed_m_s", "vertical speed [m/s]", "vertical_speed_max_m_s"),
    ("horizontal_speed_m_s", "horizontal speed [m/s]", "horizontal_speed_max_m_s"),
    ("tilt_deg", "tilt [deg]", "tilt_max_deg"),
    ("fuel_fraction", "fuel / separation mass [-]", "fuel_fraction_max"),
)


def _values(outcomes: Sequence[CaseOutcome], name: str) -> np.ndarray:
    return np.array([getattr(o, name) for o in outcomes], dtype=float)


def _upper(v: np.ndarray, limit: float) -> float:
    """Axis end: the limit with margin, or the 99th percentile; rarer outliers are clipped."""
    v = v[np.isfinite(v)]
    return max(1.5 * limit, 1.1 * float(np.percentile(v, 99))) if v.size else 1.5 * limit


def campaign_figure(outcomes: Sequence[CaseOutcome], limits: TouchdownLimits) -> Figure:
    """Return the figure: scatter of vertical vs horizontal speed, then four histograms."""
    fig = Figure(figsize=(13, 7), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 4)
    ax = fig.add_subplot(grid[:, :2])
    vx, vz = _values(outcomes, "horizontal_speed_m_s"), _values(outcomes, "vertical_speed_m_s")
    ok = np.array([o.success for o in outcomes], dtype=bool)
    xmax = _upper(vx, limits.horizontal_speed_max_m_s)
    ymax = _upper(vz, limits.vertical_speed_max_m_s)
    # outliers are drawn on the frame, so that none disappears from the figure
    cx, cz = np.minimum(vx, xmax), np.minimum(vz, ymax)
    ax.scatter(cx[ok], cz[ok], s=8, c="tab:blue", label=f"success ({ok.sum()})")
    ax.scatter(cx[~ok], cz[~ok], s=14, c="tab:red", marker="x",
               label=f"failure ({(~ok).sum()})")
    ax.add_patch(Rectangle((0, 0), limits.horizontal_speed_max_m_s, limits.vertical_speed_max_m_s,
                           fill=False, ec="k", lw=1.5, ls="--", label="touchdown limits"))
    clipped = int(np.sum((vx > xmax) | (vz > ymax)))
    ax.set(xlabel="horizontal speed at touchdown [m/s]", ylabel="vertical speed at touchdown [m/s]",
           title=f"{len(outcomes)} cases" + (f", {clipped} beyond the axes drawn on the frame"
                                             if clipped else ""),
           xlim=(0, xmax * 1.02), ylim=(0, ymax * 1.02))
    ax.legend(loc="upper right")
    for i, (name, label, limit) in enumerate(_HISTOGRAMS):
        h = fig.add_subplot(grid[i // 2, 2 + i % 2])
        v = _values(outcomes, name)
        top = _upper(v, getattr(limits, limit))
        h.hist(np.minimum(v[np.isfinite(v)], top), bins=30, range=(0, top), color="tab:gray")
        h.axvline(getattr(limits, limit), color="k", ls="--")
        h.set(xlabel=label, ylabel="cases")
    return fig


def plot_campaign(outcomes: Sequence[CaseOutcome], limits: TouchdownLimits,
                  path: str | os.PathLike) -> None:
    """Draw :func:`campaign_figure` into a PNG file (atomically: :func:`sim.plots.save_png`)."""
    from ..plots import save_png

    save_png(campaign_figure(outcomes, limits), path, dpi=120)
