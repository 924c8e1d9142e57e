"""Figures of the campaign studies (montecarlo, faults, sensitivity): drawing only.

Each function returns a ``draw(path)`` callable for :meth:`.study_kit.StudyOutputs.figure`;
the figures are object-oriented matplotlib (Agg canvas), so no global backend is touched.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from marsbrake.sim.campaign.plots import campaign_figure
from marsbrake.sim.outcome import CaseOutcome, TouchdownLimits
from marsbrake.studies.study_kit import save_figure


def campaign_figure_drawn(outcomes: Sequence[CaseOutcome], limits: TouchdownLimits,
                          title: str) -> Callable[[Path], None]:
    """Return the drawing of the campaign scatter and histograms, titled, limits in legends.

    The figure is :func:`sim.campaign.plots.campaign_figure`'s.
    """
    fig = campaign_figure(outcomes, limits)
    for ax in fig.axes[1:]:
        for line in ax.lines:
            line.set_label(f"limit {line.get_xdata()[0]:g}")
        ax.legend(fontsize=8)
    fig.suptitle(title)
    return save_figure(fig)


def _figure(size: tuple[float, float]) -> Figure:
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def faults_figure(rates: dict[str, dict[str, tuple[float, float]]], n: int,
                  title: str) -> Callable[[Path], None]:
    """Success rate and its 90 % lower bound per fault class (rows) for every set (colours).

    ``rates[set][class] = (success rate, lower bound)``.
    """
    sets = list(rates)
    classes = list(dict.fromkeys(c for s in sets for c in rates[s]))
    fig = _figure((9, 0.55 * len(classes) * max(1, len(sets)) + 1.8))
    ax = fig.add_subplot()
    h = 0.8 / max(1, len(sets))
    y = np.arange(len(classes))
    for i, s in enumerate(sets):
        rate = np.array([rates[s].get(c, (np.nan, np.nan))[0] for c in classes])
        low = np.array([rates[s].get(c, (np.nan, np.nan))[1] for c in classes])
        ax.barh(y + i * h, rate, height=h, color=f"C{i}", alpha=0.8, label=f"{s}: landed")
        ax.plot(low, y + i * h, "k|", ms=12, mew=2,
                label="90 % lower bound (Clopper-Pearson)" if i == 0 else None)
    ax.set_yticks(y + h * (len(sets) - 1) / 2, classes)
    ax.invert_yaxis()
    lo = np.nanmin([v[1] for s in sets for v in rates[s].values()] + [1.0])
    ax.set(xlabel=f"share of {n} cases within every touchdown limit [-]",
           xlim=(max(0.0, min(0.9, lo - 0.02)), 1.0), title=title)
    ax.grid(axis="x", alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    return save_figure(fig)


def sensitivity_figure(indices: dict[str, dict[str, float]], outputs: dict[str, str],
                       title: str, top: int = 10) -> Callable[[Path], None]:
    """Bars of the first-order index of the ``top`` inputs of each output (one panel each).

    ``indices[output][input]``: the index in [0, 1] (NaN: undefined).
    """
    names = [o for o in outputs if o in indices]
    cols = 3
    rows = max(1, -(-len(names) // cols))
    fig = _figure((5.2 * cols, 3.4 * rows))
    for k, name in enumerate(names):
        ax = fig.add_subplot(rows, cols, k + 1)
        items = sorted(((v, i) for i, v in indices[name].items() if np.isfinite(v)),
                       reverse=True)[:top]
        if not items:
            ax.text(0.5, 0.5, "undefined (no variance)", ha="center", transform=ax.transAxes)
        vals = [v for v, _ in items]
        ax.barh(range(len(items)), vals, color="C0", label="first-order index")
        ax.set_yticks(range(len(items)), [i for _, i in items], fontsize=7)
        ax.invert_yaxis()
        ax.set(xlim=(0, 1), xlabel="share of the variance [-]", title=outputs[name])
        ax.grid(axis="x", alpha=0.3)
        ax.legend(loc="lower right", fontsize=7)
    fig.suptitle(title)
    return save_figure(fig)
