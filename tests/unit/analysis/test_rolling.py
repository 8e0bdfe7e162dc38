"""Rolling-test analysis on synthetic trajectories whose answers are known by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cotcal.analysis.rolling import (
    eq12_distance,
    flat_stop_distance,
    ramp_rolling_ratio,
    rolling_distance,
    slip_threshold,
    stop_index,
    stop_time,
)
from cotcal.errors import MeasurementError

G = 9.81
BETA = math.radians(30.0)
R = 0.015


def ramp_then_floor(mu_r=0.2, x0=-0.02, dt=1e-4, t_end=1.0, creep=0.0):
    """Centre x, speed, ωy of a point rolling down a 30° ramp onto a floor at x = 0.

    Ramp: a = g (sinβ − μr cosβ) / 1.4 along the slope (x component cosβ); the corner keeps the
    horizontal speed; floor: a = −μr g / 1.4 until it stops at x = v_c² / (2 a); after that it
    creeps at ``creep`` m/s (a cdt-like model).
    """
    a_ramp = G * (math.sin(BETA) - mu_r * math.cos(BETA)) / 1.4
    a_floor = mu_r * G / 1.4
    t = np.arange(0.0, t_end, dt)
    x = np.empty_like(t)
    v = np.empty_like(t)
    xc, vc, stopped_at = x0, 0.0, None
    for i in range(t.size):
        x[i], v[i] = xc, vc
        if xc < 0:
            vc += a_ramp * dt
            xc += vc * math.cos(BETA) * dt
            if xc >= 0:
                vc *= math.cos(BETA)  # keep only the horizontal part
        elif stopped_at is None:
            vc -= a_floor * dt
            if vc <= 0:
                vc, stopped_at = 0.0, xc
            xc += vc * dt
        else:
            vc = creep
            xc += creep * dt
    return t, x, np.abs(v), v / R


def expected_stop(mu_r=0.2, x0=-0.02):
    a_ramp = G * (math.sin(BETA) - mu_r * math.cos(BETA)) / 1.4
    slope_length = -x0 / math.cos(BETA)
    v_corner = math.sqrt(2 * a_ramp * slope_length) * math.cos(BETA)
    return v_corner**2 / (2 * mu_r * G / 1.4)


@pytest.mark.parametrize("mu_r", [0.12, 0.2])
def test_distance_of_ramp_and_floor_roll(mu_r):
    t, x, speed, _ = ramp_then_floor(mu_r)
    distance = rolling_distance(t, x, speed, corner_x=0.0, stop_speed=1e-3)
    # the Euler integration and the 0.1 ms sampling allow ~1 % of the hand-derived answer
    assert distance == pytest.approx(expected_stop(mu_r), rel=0.01)


def test_release_at_rest_on_the_ramp_is_not_a_stop():
    t, x, speed, _ = ramp_then_floor()
    assert speed[0] == 0.0 and x[0] < 0
    assert x[stop_index(x, speed, 0.0, 1e-3)] > 0


def test_distance_is_measured_from_the_corner():
    t, x, speed, _ = ramp_then_floor()
    shifted = rolling_distance(t, x + 0.05, speed, corner_x=0.05, stop_speed=1e-3)
    assert shifted == pytest.approx(rolling_distance(t, x, speed, 0.0, 1e-3), abs=1e-12)


def test_creep_after_the_stop_is_ignored():
    t, x, speed, _ = ramp_then_floor(creep=5e-4)  # cdt: 0.5 mm/s < stop_speed
    clean = rolling_distance(*ramp_then_floor()[:3], corner_x=0.0, stop_speed=1e-3)
    assert x[-1] > clean + 1e-4  # it did creep on
    assert rolling_distance(t, x, speed, 0.0, 1e-3) == pytest.approx(clean, abs=1e-9)


def test_rocking_about_the_rest_point_keeps_the_first_stop():
    # epsd2: after stopping the sphere rocks back and forth by ~0.1 mm
    t = np.linspace(0, 1, 1001)
    x = np.where(t < 0.5, 0.03 * (1 - (1 - t / 0.5) ** 2), 0.03 - 1e-4 * np.sin(40 * (t - 0.5)))
    speed = np.abs(np.gradient(x, t))
    assert rolling_distance(t, x, speed, 0.0, 1e-3) == pytest.approx(0.03, abs=2e-6)


def test_stop_time():
    t = np.array([0.0, 0.1, 0.2, 0.3])
    x = np.array([-0.01, 0.01, 0.02, 0.02])
    speed = np.array([0.0, 0.2, 5e-4, 0.0])
    assert stop_time(t, x, speed, 0.0, 1e-3) == 0.2
    assert rolling_distance(t, x, speed, 0.0, 1e-3) == pytest.approx(0.02)


def test_never_reaching_the_floor_is_a_measurement_error():
    t = np.linspace(0, 1, 11)
    with pytest.raises(MeasurementError, match="never reached the floor"):
        rolling_distance(t, np.full(11, -0.02), np.zeros(11), 0.0, 1e-3)


def test_never_stopping_is_a_measurement_error():
    t = np.linspace(0, 1, 11)
    x = np.linspace(0.0, 0.1, 11)
    with pytest.raises(MeasurementError, match="did not stop within the simulated time"):
        rolling_distance(t, x, np.full(11, 0.1), 0.0, 1e-3)


def test_bad_input_shapes():
    with pytest.raises(ValueError, match="shape"):
        rolling_distance([0, 1], [0, 1, 2], [0, 1], 0.0, 1e-3)
    with pytest.raises(ValueError, match="stop_speed"):
        stop_index([0.0, 1.0], [0.0, 0.0], 0.0, 0.0)
    with pytest.raises(ValueError, match="non-decreasing"):
        rolling_distance([1, 0], [0.1, 0.1], [0.0, 0.0], 0.0, 1e-3)


def test_flat_stop_distance():
    # 0.7 · 0.3² / (0.2 · 9.81) = 32.11 mm
    assert flat_stop_distance(0.3, 0.2, 9.81) == pytest.approx(0.0321101, rel=1e-5)
    with pytest.raises(ValueError):
        flat_stop_distance(0.3, 0.0)


def test_eq12_distance_inverts_the_papers_equation():
    L, mu_r = 0.030, 0.2
    distance = eq12_distance(L, BETA, mu_r)
    assert distance == pytest.approx(0.030 * (2.5 - math.sqrt(3) / 2), rel=1e-12)  # 49.0 mm
    # paper Eq. (12): mu_r = L sin(beta) / (L cos(beta) + L')
    assert L * math.sin(BETA) / (L * math.cos(BETA) + distance) == pytest.approx(mu_r)


def test_slip_threshold():
    # residue on steel, mu_s = 0.266: slides on a 30° ramp for mu_r above 0.1415
    threshold = slip_threshold(0.266, BETA)
    assert threshold == pytest.approx((0.266 - 2 / 7 * math.tan(BETA)) * 7 / 5)
    assert threshold == pytest.approx(0.1415, abs=1e-4)
    # at the threshold the friction needed to roll equals mu_s N
    needed = 2 / 7 * math.sin(BETA) + 5 / 7 * threshold * math.cos(BETA)
    assert needed == pytest.approx(0.266 * math.cos(BETA))


def test_ramp_rolling_ratio():
    t, x, speed, omega = ramp_then_floor()
    assert ramp_rolling_ratio(x, speed, omega, R, 0.0) == pytest.approx(1.0)
    assert ramp_rolling_ratio(x, speed, 0.5 * omega, R, 0.0) == pytest.approx(0.5)
    assert math.isnan(ramp_rolling_ratio([0.01, 0.02], [0.1, 0.1], [1.0, 1.0], R, 0.0))
