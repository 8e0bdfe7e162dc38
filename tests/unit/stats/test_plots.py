"""The PNG figures are written and readable (content is inspected by eye, not pixel-tested)."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cotcal.stats.curve import fit_polynomial, invert_curve
from cotcal.stats.invert import invert_rsm
from cotcal.stats.plots import plot_curve, plot_pred_vs_actual, plot_rsm
from cotcal.stats.rsm import fit_quadratic

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def assert_png(path: Path) -> None:
    assert path.read_bytes()[:8] == PNG_MAGIC


@pytest.fixture(scope="module")
def surface():
    from cotcal.design.doe import box_behnken

    coded = box_behnken(3, n_center=3)
    frame = pd.DataFrame(coded * [0.1, 1.0, 2.0] + [0.5, 10.0, 0.0], columns=["a", "b", "c"])
    x = coded
    noise = np.resize([0.05, -0.05, 0.02], len(frame))
    frame["y"] = 10 + 2 * x[:, 0] - x[:, 1] + 0.5 * x[:, 0] * x[:, 2] - x[:, 2] ** 2 + noise
    return frame, fit_quadratic(frame, ["a", "b", "c"], "y")


def test_plot_curve_with_inversion_and_tuple(tmp_path):
    x = np.linspace(0.25, 0.34, 10)
    y = -190 * x**2 + 262 * x - 23.7
    fit = fit_polynomial(x, y)
    inversion = invert_curve(fit, 26.3)
    first = plot_curve(
        fit,
        x,
        y,
        path=tmp_path / "a" / "c.png",
        target=26.3,
        solution=inversion,
        xlabel="e",
        ylabel="h (mm)",
        title="drop",
    )
    second = plot_curve(fit, x, y, path=tmp_path / "d.png", solution=(0.3, 35.0))
    assert_png(first)
    assert_png(second)


def test_plot_rsm_at_solution_and_centre(tmp_path, surface):
    frame, fit = surface
    solution = invert_rsm(fit, 10.5)
    assert_png(plot_rsm(fit, solution, tmp_path / "s.png"))
    assert_png(plot_rsm(fit, None, tmp_path / "c.png"))
    assert_png(plot_rsm(fit, {"a": 0.45}, tmp_path / "m.png"))


def test_plot_pred_vs_actual(tmp_path, surface):
    frame, fit = surface
    assert_png(plot_pred_vs_actual(fit, frame, tmp_path / "p.png"))
