"""Chart figures after the paper's Figs. 6 and 7: L/ℓ, L_p/ℓ, a_app/ℓ and v_o/V against Ca, one curve
per a/ℓ, the steady cases as markers and the interpolated chart as lines."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from capsulekit.charts.chart import Chart
from capsulekit.output.figures import save_figure

PANELS = {"L": r"$L/\ell$", "Lp": r"$L_p/\ell$", "a_app": r"$a_{app}/\ell$", "vo_over_V": r"$v_o/V$"}
"""Observable drawn in each panel, with its axis label."""


def chart_figure(chart: Chart, samples: int = 60) -> Figure:
    """Four panels (:data:`PANELS`) of one chart against Ca."""
    fig = Figure(figsize=(10, 7.5), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    colours = matplotlib.colormaps["viridis"](np.linspace(0.0, 0.9, max(len(chart.size_ratios), 1)))
    for ax, (name, label) in zip(axes, PANELS.items(), strict=True):
        for i, a in enumerate(chart.size_ratios):
            low, high = chart.row_ranges[i]
            steady = chart.steady[i]
            ax.plot(chart.capillary_numbers[steady], chart.observables[name][i, steady], "o", ms=3.5,
                    color=colours[i], label=f"a/ℓ = {a:g}")
            if not np.isnan(low):
                ca = np.linspace(low, high, samples)
                ax.plot(ca, [chart.interpolate(name, float(a), float(c)) for c in ca], "-", lw=1.0, color=colours[i])
        ax.set(xlabel="Ca", ylabel=label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncols=2)
    fig.suptitle(chart.describe(), fontsize=9)
    return fig


def save_chart_figures(charts: list[Chart], folder: str | Path) -> list[Path]:
    """One PNG per chart (``<key>.png``) in ``folder``; returns the paths."""
    folder = Path(folder)
    return [save_figure(chart_figure(c), folder / f"{c.key}.png") for c in charts]
