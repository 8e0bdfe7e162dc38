"""Slide onset on a tilting plate: synthetic trajectories whose onset is known by construction."""

from __future__ import annotations

import numpy as np
import pytest

from cotcal.analysis.incline import crossing_angle, relative_displacement, slide_angle
from cotcal.errors import MeasurementError

THETA0 = 24.0  # onset angle, degrees
ANGLE = np.linspace(0.0, 30.0, 1501)  # 0.02° samples, as the deck writes them


def cubic_slide(k_per_deg3: float, creep_per_deg: float = 0.0) -> np.ndarray:
    """Relative displacement, m: linear creep, then ``k (θ − θ0)³`` after the onset."""
    excess = np.clip(ANGLE - THETA0, 0.0, None)
    return creep_per_deg * np.minimum(ANGLE, THETA0) + k_per_deg3 * excess**3


def on_plate(angle_deg, u, w=0.005, origin=(0.0, 0.0)):
    """Lab (x, z) of a point at plate coordinates (u downslope, w normal) for the given angles."""
    t = np.radians(angle_deg)
    x = origin[0] + u * np.cos(t) + w * np.sin(t)
    z = origin[1] - u * np.sin(t) + w * np.cos(t)
    return x, z


def test_point_fixed_to_plate_has_zero_relative_displacement():
    x, z = on_plate(ANGLE, 0.013, origin=(0.02, -0.01))
    disp = relative_displacement(ANGLE, x, z, origin=(0.02, -0.01))
    np.testing.assert_allclose(disp, 0.0, atol=1e-15)


def test_downslope_motion_is_positive_and_exact():
    u = np.linspace(0.0, 0.004, ANGLE.size)
    x, z = on_plate(ANGLE, u)
    np.testing.assert_allclose(relative_displacement(ANGLE, x, z), u, atol=1e-15)


def test_reference_sample_sets_zero():
    u = np.linspace(0.001, 0.003, ANGLE.size)
    x, z = on_plate(ANGLE, u)
    disp = relative_displacement(ANGLE, x, z, reference=10)
    assert disp[10] == 0.0
    assert disp[-1] == pytest.approx(0.003 - u[10])


def test_shapes_must_match():
    with pytest.raises(ValueError, match="one shape"):
        relative_displacement(ANGLE, ANGLE[:-1], ANGLE)


def test_crossing_is_interpolated_between_samples():
    angle = np.array([0.0, 1.0, 2.0, 3.0])
    disp = np.array([0.0, 0.0, 0.001, 0.003])
    assert crossing_angle(angle, disp, 0.002) == pytest.approx(2.5)


@pytest.mark.parametrize("k", [1e-4, 1e-3, 1e-2])
def test_extrapolated_onset_removes_the_cubic_lag(k):
    disp = cubic_slide(k)
    lag = (0.002 / k) ** (1 / 3)  # where the 2 mm threshold is crossed, degrees past θ0
    assert slide_angle(ANGLE, disp, 0.002, extrapolate=False) == pytest.approx(THETA0 + lag,
                                                                               abs=2e-3)
    assert slide_angle(ANGLE, disp, 0.002) == pytest.approx(THETA0, abs=5e-3)


def test_other_low_fraction_also_recovers_the_onset():
    disp = cubic_slide(1e-3)
    assert slide_angle(ANGLE, disp, 0.002, low_fraction=0.3) == pytest.approx(THETA0, abs=5e-3)


def test_creep_below_the_levels_barely_shifts_the_onset():
    disp = cubic_slide(1e-3, creep_per_deg=0.03e-3 / THETA0)  # 0.03 mm of creep at the onset
    assert slide_angle(ANGLE, disp, 0.002) == pytest.approx(THETA0, abs=0.05)


def test_sudden_slip_gives_the_jump_angle():
    disp = np.where(ANGLE >= THETA0, 0.01, 0.0)
    # the jump happens somewhere between the samples at 23.98° and 24.00°
    assert 23.98 - 0.005 <= slide_angle(ANGLE, disp, 0.002) <= THETA0


def test_no_slide_raises_with_the_reached_angle():
    disp = cubic_slide(0.0, creep_per_deg=1e-6)
    with pytest.raises(MeasurementError, match=r"did not slide up to 30.00°.*raise max_angle_deg"):
        slide_angle(ANGLE, disp, 0.002)


@pytest.mark.parametrize(("kwargs", "match"), [({"threshold_m": 0.0}, "threshold_m"),
                                               ({"threshold_m": 0.002, "low_fraction": 1.0},
                                                "low_fraction")])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        slide_angle(ANGLE, cubic_slide(1e-3), **kwargs)
