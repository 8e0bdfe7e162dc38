"""PNG figures of the statistics stage (matplotlib, Agg canvas, imported lazily).

Figures are built with :class:`matplotlib.figure.Figure` and an Agg canvas, so no pyplot
global state or display is involved and importing :mod:`cotcal.stats` stays cheap.
"""

from __future__ import annotations

from collections.abc import Mapping
from itertools import combinations
from pathlib import Path

import numpy as np
import pandas as pd

from cotcal.stats.curve import CurveFit, CurveInversion
from cotcal.stats.invert import Solution
from cotcal.stats.rsm import RSMFit

__all__ = ["plot_curve", "plot_pred_vs_actual", "plot_rsm"]


def _new_figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=120, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _save(figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
    return path


def plot_curve(
    fit: CurveFit,
    x,
    y,
    *,
    path: str | Path,
    target: float | None = None,
    solution: CurveInversion | tuple[float, float] | None = None,
    xlabel: str = "x",
    ylabel: str = "y",
    title: str | None = None,
) -> Path:
    """Data points, fitted polynomial, target line and calibrated point (like Figs. 7, 9, 11).

    Parameters
    ----------
    fit : CurveFit
    x, y : array_like, shape (n,)
        The fitted data (x: parameter, y: response).
    path : str or Path
        PNG file to write (parent directories are created).
    target : float, optional
        Measured response, drawn as a horizontal line.
    solution : CurveInversion or (x, y), optional
        Calibrated point to mark.
    xlabel, ylabel, title : str

    Returns
    -------
    Path
        ``path``.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if isinstance(solution, CurveInversion):
        solution = (solution.x, solution.target)
    low, high = fit.x_range
    if solution is not None:
        low, high = min(low, solution[0]), max(high, solution[0])
    margin = 0.05 * (high - low or 1.0)
    grid = np.linspace(low - margin, high + margin, 200)
    figure = _new_figure(5.0, 3.6)
    axes = figure.add_subplot()
    axes.plot(x, y, "o", label="data")
    axes.plot(grid, fit.predict(grid), "-", label=f"{fit.equation('x', 'y', 4)}\nR² = {fit.r2:.4f}")
    if target is not None:
        axes.axhline(target, color="grey", linestyle="--", linewidth=1, label=f"target {target:g}")
    if solution is not None:
        axes.plot(
            [solution[0]],
            [solution[1]],
            "*",
            markersize=12,
            color="crimson",
            label=f"x = {solution[0]:.4g}",
        )
    axes.set_xlabel(xlabel)
    axes.set_ylabel(ylabel)
    if title:
        axes.set_title(title)
    axes.legend(fontsize="small")
    return _save(figure, path)


def _centre_point(fit: RSMFit, solution: Solution | Mapping[str, float] | None) -> dict:
    if isinstance(solution, Solution):
        return dict(solution.solution)
    if solution is None:
        return {name: fit.coding[name].center for name in fit.factors}
    return {name: float(solution.get(name, fit.coding[name].center)) for name in fit.factors}


def plot_rsm(
    fit: RSMFit,
    solution: Solution | Mapping[str, float] | None,
    path: str | Path,
    resolution: int = 41,
) -> Path:
    """Contour plots of the fitted surface for every factor pair (like the paper's Fig. 14).

    Each panel varies two factors over their design range (coded −1..1, drawn in natural
    units) and holds the others at ``solution`` (the design centre when None).  The solution
    is marked and, for a :class:`Solution`, the target level is drawn as a thick contour.

    Parameters
    ----------
    fit : RSMFit
    solution : Solution or mapping of str -> float (natural units) or None
    path : str or Path
        PNG file to write.
    resolution : int, default 41
        Grid points per axis.

    Returns
    -------
    Path
    """
    point = _centre_point(fit, solution)
    pairs = list(combinations(fit.factors, 2))
    columns = min(3, max(1, len(pairs)))
    rows = int(np.ceil(len(pairs) / columns)) if pairs else 1
    figure = _new_figure(4.0 * columns, 3.4 * rows)
    target = solution.target if isinstance(solution, Solution) else None
    for index, (first, second) in enumerate(pairs):
        axes = figure.add_subplot(rows, columns, index + 1)
        ranges = []
        for name in (first, second):
            low, high = fit.coding[name].natural_bounds
            ranges.append(np.linspace(low, high, resolution))
        grid_first, grid_second = np.meshgrid(*ranges)
        frame = {name: np.full(grid_first.size, point[name]) for name in fit.factors}
        frame[first] = grid_first.ravel()
        frame[second] = grid_second.ravel()
        values = np.asarray(fit.predict(frame)).reshape(grid_first.shape)
        filled = axes.contourf(grid_first, grid_second, values, levels=12, cmap="viridis")
        lines = axes.contour(grid_first, grid_second, values, levels=12, colors="k", linewidths=0.4)
        axes.clabel(lines, fontsize=6, fmt="%.3g")
        if target is not None and values.min() <= target <= values.max():
            axes.contour(
                grid_first, grid_second, values, levels=[target], colors="crimson", linewidths=2.0
            )
        axes.plot([point[first]], [point[second]], "*", color="crimson", markersize=11)
        axes.set_xlabel(first)
        axes.set_ylabel(second)
        others = [f"{n}={point[n]:.4g}" for n in fit.factors if n not in (first, second)]
        axes.set_title(", ".join(others) if others else fit.response, fontsize="small")
        figure.colorbar(filled, ax=axes, label=fit.response)
    return _save(figure, path)


def plot_pred_vs_actual(fit: RSMFit, df: pd.DataFrame, path: str | Path) -> Path:
    """Predicted vs. actual response with the 1:1 line.

    Parameters
    ----------
    fit : RSMFit
    df : pandas.DataFrame
        Runs with the factor columns (natural units) and the response column.
    path : str or Path

    Returns
    -------
    Path
    """
    actual = df[fit.response].to_numpy(dtype=float)
    predicted = np.asarray(fit.predict(df), dtype=float)
    low = float(min(actual.min(), predicted.min()))
    high = float(max(actual.max(), predicted.max()))
    figure = _new_figure(4.2, 4.0)
    axes = figure.add_subplot()
    axes.plot([low, high], [low, high], "-", color="grey", linewidth=1)
    axes.plot(actual, predicted, "o")
    axes.set_xlabel(f"actual {fit.response}")
    axes.set_ylabel(f"predicted {fit.response}")
    axes.set_title(f"R² = {fit.r2:.4f}, adj. R² = {fit.r2_adj:.4f}", fontsize="small")
    axes.set_aspect("equal", adjustable="datalim")
    return _save(figure, path)
