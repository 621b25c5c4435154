"""Charts: steady observables over (a/ℓ, Ca) for one law in one channel (paper §III E, physics.md §6).

- :class:`ChartSpec` says what a chart is (law, channel, resolution, grid);
- :func:`build_chart` sweeps its grid on local processes or a dask.distributed cluster, resumably,
  into an HDF5 chart file (:mod:`capsulekit.charts.store` documents the layout);
- :class:`Chart` reads one back and interpolates any observable inside its steady domain;
- :func:`select_chart` and :func:`chart_at` pick a chart by its physics (law parameters, prestress,
  bending) and interpolate a family of charts in one of them (:mod:`capsulekit.charts.family`);
- :func:`shipped_charts` are the charts that come with capsulekit (``capsulekit chart show``).
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from capsulekit.charts.cases import OBSERVABLES, CaseResult, run_case
from capsulekit.charts.chart import Chart, OutsideChartError, find_chart, read_charts
from capsulekit.charts.family import chart_at, select_chart
from capsulekit.charts.spec import ChartSpec
from capsulekit.charts.store import ChartFileError
from capsulekit.charts.sweep import SweepProgress, build_chart, executor_for, find_seed

SHIPPED = "shipped.h5"
"""The package data file of :func:`shipped_charts`."""


def shipped_path() -> Path:
    """Path of the chart file shipped with capsulekit."""
    return Path(str(files("capsulekit.charts") / "data" / SHIPPED))


def shipped_charts() -> list[Chart]:
    """The charts shipped with capsulekit (docs/charts.md says how each was built)."""
    return read_charts(shipped_path())


__all__ = ["OBSERVABLES", "CaseResult", "Chart", "ChartFileError", "ChartSpec", "OutsideChartError",
           "SweepProgress", "build_chart", "chart_at", "executor_for", "find_chart", "find_seed", "read_charts", "run_case",
           "select_chart",
           "shipped_charts", "shipped_path"]
