"""Learning-curve and parameter-count figures (PNG, matplotlib Agg, atomic writes).

Input is a tidy table: rows ``{architecture, seed, timestep, metric, value}`` (plain dicts, e.g. read from a CSV
log with :func:`read_tidy_csv`). Curves follow the paper's plotting: per architecture, group by timestep, mean and
standard deviation across seeds, a centred rolling mean of each (pandas ``rolling(window, center=True,
min_periods=1)`` semantics), then every ``downsample``-th point; the band is smoothed mean ± smoothed std.

References:
  CASH paper, figures ("All plots are smoothed by downsampling the original mean and standard deviation over all
  seeds, then taking a rolling average"); reference ``plotting/plot.py::smooth_and_downsample``
  (docs/evaluation.md): window 100 and downsample 10 for QMIX/MAPPO, window 100 and downsample 1 for
  DAgger and the LayerNorm ablation.
"""

from __future__ import annotations

import csv
import io
import math
import os
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cashmarl.io import atomic_write_bytes

__all__ = [
    "PAPER_COLOURS",
    "METRIC_LABELS",
    "METRIC_RANGES",
    "metric_range",
    "architecture_colours",
    "rolling_mean",
    "seed_mean_std",
    "smooth_and_downsample",
    "read_tidy_csv",
    "plot_learning_curves",
    "plot_parameter_counts",
]

PAPER_COLOURS = {"CASH": "C2", "RNN-EXP": "C0", "RNN-IMP": "C1", "CASH w/o LN": "C3"}
"""The paper's colours (``plot.py``); other architectures get the next unused Matplotlib cycle colours."""

METRIC_LABELS = {
    "returns": "Returns",
    "train_returns": "Training returns",
    "test_returns": "Test returns",
    "success": "Success rate",
    "snd": "SND",
    "fires_extinguished": "Fires extinguished",
    "makespan": "Makespan",
}

METRIC_RANGES = {
    "success": (0.0, 1.0),
    "snd": (0.0, math.inf),
    "makespan": (0.0, math.inf),
    "fires_extinguished": (0.0, math.inf),
}
"""Values a metric can take; a curve's mean ± std band is clipped to them (a success rate's band never leaves [0, 1]).
Looked up by the metric's name, then by its last ``/`` component (``eval_ood/success`` is a success rate)."""


def metric_range(metric: str) -> tuple[float, float]:
    """``(low, high)`` of :data:`METRIC_RANGES` for ``metric`` or its last ``/`` component; unbounded otherwise."""
    name = str(metric)
    return METRIC_RANGES.get(name, METRIC_RANGES.get(name.rsplit("/", 1)[-1], (-math.inf, math.inf)))


_ALIASES = {"CASH-NO-LN": "CASH w/o LN", "CASH-W/O-LN": "CASH w/o LN", "CASH W/O LN": "CASH w/o LN"}


def _canonical(name: str) -> str:
    key = str(name).strip().upper().replace("_", "-")
    return _ALIASES.get(key, key if key in PAPER_COLOURS else str(name))


def architecture_colours(architectures: Iterable[str]) -> dict[str, str]:
    """Colour per architecture: the paper's for CASH/RNN-EXP/RNN-IMP/"CASH w/o LN" (any case, ``_`` or ``-``),
    then ``C4``, ``C5``, ... for the others in order of first appearance (C0-C3 stay reserved, so a colour means
    the same architecture across figures)."""
    names = list(dict.fromkeys(architectures))
    colours = {name: PAPER_COLOURS[_canonical(name)] for name in names if _canonical(name) in PAPER_COLOURS}
    used = set(PAPER_COLOURS.values())  # reserved even when absent: a colour means one architecture in every figure
    spare = (f"C{k}" for k in range(100) if f"C{k}" not in used)
    for name in names:
        if name not in colours:
            colours[name] = next(spare)
    return colours


# ----------------------------------------------------------------------------------------------------------------
# Smoothing


def rolling_mean(values: Sequence[float], window: int) -> np.ndarray:
    """Centred rolling mean with ``min_periods=1``, NaNs skipped (pandas ``rolling(window, center=True)``).

    Position ``i`` averages ``values[i - window // 2 : i + (window - 1) // 2 + 1]`` clipped to the array (for even
    windows the extra point is on the left, as pandas); NaN where that window holds no number.
    """
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        raise ValueError(f"window={window!r} must be a positive integer")
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"values must be one-dimensional, got shape {x.shape}")
    finite = ~np.isnan(x)
    # Prefix sums over numbers and counts: every window in O(1).
    sums = np.concatenate([[0.0], np.cumsum(np.where(finite, x, 0.0))])
    counts = np.concatenate([[0], np.cumsum(finite)])
    index = np.arange(x.size)
    start = np.clip(index - window // 2, 0, x.size)
    stop = np.clip(index + (window - 1) // 2 + 1, 0, x.size)
    total, count = sums[stop] - sums[start], counts[stop] - counts[start]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def seed_mean_std(timesteps: Sequence[float], values: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Groups samples (pooled over seeds) by timestep: ``(sorted timesteps, mean, std with ddof=1)``.

    The std is NaN at timesteps logged by a single seed (pandas' groupby std).
    """
    t = np.asarray(timesteps, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if t.shape != v.shape or t.ndim != 1:
        raise ValueError(f"timesteps {t.shape} and values {v.shape} must be one-dimensional and the same length")
    unique, group = np.unique(t, return_inverse=True)
    count = np.bincount(group, minlength=unique.size)
    mean = np.bincount(group, weights=v, minlength=unique.size) / count
    squares = np.bincount(group, weights=(v - mean[group]) ** 2, minlength=unique.size)
    with np.errstate(invalid="ignore", divide="ignore"):
        std = np.where(count > 1, np.sqrt(squares / np.maximum(count - 1, 1)), np.nan)
    return unique, mean, std


def smooth_and_downsample(
    timesteps: Sequence[float],
    values: Sequence[float],
    *,
    window: int = 1,
    std_window: int | None = None,
    downsample: int = 1,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paper's curve smoothing: per-timestep seed mean/std, centred rolling means, every ``downsample``-th point.

    Args:
      timesteps, values: samples of one metric of one architecture, pooled over seeds.
      window: rolling window of the mean (1 = none).
      std_window: rolling window of the std (default: ``window``).
      downsample: keep every ``downsample``-th timestep, starting with the first.
    """
    if isinstance(downsample, bool) or not isinstance(downsample, int) or downsample < 1:
        raise ValueError(f"downsample={downsample!r} must be a positive integer")
    t, mean, std = seed_mean_std(timesteps, values)
    mean = rolling_mean(mean, window)
    std = rolling_mean(std, window if std_window is None else std_window)
    return t[::downsample], mean[::downsample], std[::downsample]


# ----------------------------------------------------------------------------------------------------------------
# Input


def read_tidy_csv(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Reads a tidy CSV with columns ``architecture, seed, timestep, metric, value`` (others kept as text)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"tidy table {str(path)!r} does not exist")
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    required = ("architecture", "seed", "timestep", "metric", "value")
    if rows and any(key not in rows[0] for key in required):
        raise ValueError(f"{str(path)!r} must have the columns {', '.join(required)}; got {', '.join(rows[0])}")
    for row in rows:
        row["timestep"] = float(row["timestep"])
        row["value"] = float(row["value"]) if row["value"] not in ("", "nan") else math.nan
    return rows


def _check_rows(rows: Iterable[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    rows = list(rows)
    if not rows:
        raise ValueError("no rows to plot: expected records {architecture, seed, timestep, metric, value}")
    for row in rows:
        missing = [key for key in ("architecture", "seed", "timestep", "metric", "value") if key not in row]
        if missing:
            raise ValueError(f"row {dict(row)!r} lacks the key(s) {', '.join(missing)}")
    return rows


# ----------------------------------------------------------------------------------------------------------------
# Figures


def _new_figure(width: float, height: float):
    # Figure + Agg canvas directly: no pyplot global state, no backend switching in the caller's process.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _save_png(figure, path: str | os.PathLike, dpi: int) -> Path:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    return atomic_write_bytes(path, buffer.getvalue())


def plot_learning_curves(
    rows: Iterable[Mapping[str, Any]],
    path: str | os.PathLike,
    *,
    metrics: Sequence[str] | None = None,
    window: int = 1,
    std_window: int | None = None,
    downsample: int = 1,
    title: str | None = None,
    metric_labels: Mapping[str, str] | None = None,
    architecture_order: Sequence[str] | None = None,
    x_label: str = "Timestep",
    dpi: int = 100,
) -> Path:
    """One panel per metric (e.g. returns, success, SND), one line per architecture, band = mean ± std over seeds,
    clipped to the metric's range (:func:`metric_range`).

    Args:
      rows: tidy records ``{architecture, seed, timestep, metric, value}``.
      path: the PNG to write (atomically).
      metrics: panels, in order (default: metrics in order of first appearance). A metric without rows is an error.
      window, std_window, downsample: see :func:`smooth_and_downsample`.
      architecture_order: legend order (default: first appearance).
    """
    rows = _check_rows(rows)
    found_metrics = list(dict.fromkeys(str(row["metric"]) for row in rows))
    metrics = list(metrics) if metrics is not None else found_metrics
    absent = [metric for metric in metrics if metric not in found_metrics]
    if absent:
        raise ValueError(f"metric {absent[0]!r} has no rows; metrics present: {', '.join(found_metrics)}")
    architectures = list(dict.fromkeys(str(row["architecture"]) for row in rows))
    if architecture_order is not None:
        architectures = [a for a in architecture_order if a in architectures] + [
            a for a in architectures if a not in architecture_order
        ]
    colours = architecture_colours(architectures)
    labels = {**METRIC_LABELS, **(metric_labels or {})}

    figure = _new_figure(4.0 * len(metrics), 3.2)
    axes = figure.subplots(1, len(metrics), squeeze=False)[0]
    for axis, metric in zip(axes, metrics):
        low, high = metric_range(metric)
        for architecture in architectures:
            samples = [(float(r["timestep"]), float(r["value"])) for r in rows
                       if str(r["metric"]) == metric and str(r["architecture"]) == architecture]
            if not samples:
                continue
            t, v = zip(*samples)
            t, mean, std = smooth_and_downsample(t, v, window=window, std_window=std_window, downsample=downsample)
            colour = colours[architecture]
            axis.plot(t, mean, color=colour, label=architecture, linewidth=1.5)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # NaN std (one seed): no band there
                axis.fill_between(t, np.clip(mean - std, low, high), np.clip(mean + std, low, high), color=colour,
                                  alpha=0.2, linewidth=0)
        axis.set_title(labels.get(metric, metric))
        axis.set_xlabel(x_label)
        axis.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    if title:
        figure.suptitle(title)
    return _save_png(figure, path, dpi)


def plot_parameter_counts(
    counts: Mapping[str, int] | Mapping[str, Mapping[str, int]],
    path: str | os.PathLike,
    *,
    title: str | None = "Learnable parameters",
    dpi: int = 100,
) -> Path:
    """Bar chart of learnable-parameter counts, coloured by architecture.

    ``counts`` is ``{architecture: count}`` or ``{group: {architecture: count}}`` (e.g. per algorithm/task), drawn
    as groups of bars.
    """
    if not counts:
        raise ValueError("counts is empty: expected {architecture: count} or {group: {architecture: count}}")
    grouped = all(isinstance(v, Mapping) for v in counts.values())
    groups: dict[str, Mapping[str, int]] = dict(counts) if grouped else {"": counts}  # type: ignore[arg-type]
    architectures = list(dict.fromkeys(a for per_group in groups.values() for a in per_group))
    for group, per_group in groups.items():
        for architecture, count in per_group.items():
            if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 0:
                raise ValueError(f"parameter count {count!r} for {architecture!r} {group!r} must be an integer >= 0")
    colours = architecture_colours(architectures)
    width = 0.8 / len(architectures)
    figure = _new_figure(max(4.0, 1.2 * len(groups) * len(architectures) ** 0.5 + 2.0), 3.2)
    axis = figure.subplots()
    for k, architecture in enumerate(architectures):
        xs = [g for g, per_group in enumerate(groups.values()) if architecture in per_group]
        heights = [list(groups.values())[g][architecture] for g in xs]
        bars = axis.bar([x + (k - (len(architectures) - 1) / 2) * width for x in xs], heights, width,
                        color=colours[architecture], label=architecture)
        axis.bar_label(bars, labels=[f"{h / 1000:.0f}K" if h >= 1000 else str(h) for h in heights],
                       fontsize="x-small")
    axis.set_xticks(range(len(groups)), list(groups) if grouped else [""])
    axis.set_ylabel("Parameters")
    axis.legend(loc="best", fontsize="small")
    if title:
        axis.set_title(title)
    return _save_png(figure, path, dpi)
