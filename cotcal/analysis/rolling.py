"""Rolling-test responses from the trajectory of one sphere (arrays in, numbers out).

The roll test (paper section 2.4.3) releases a sphere on a ramp and records how far it rolls on
the horizontal floor. The functions here take the sampled centre trajectory; they know nothing
about LIGGGHTS or files.

Stop criterion
--------------
The sphere has *stopped* at the first sample whose centre lies past the slope/floor corner
(``x > corner_x``) and whose speed ``|v|`` is below ``stop_speed``. A speed threshold rather than
"``vx`` first reaches 0" because

* it needs no sign convention and also catches a sphere that settles without ``vx`` changing
  sign exactly at a sample;
* with a decelerating roll (``a = μr g / 1.4``) the sphere is only ``stop_speed² / (2a)`` short of
  its rest point when it crosses the threshold: 0.4 µm for 1 mm/s at μr = 0.2;
* it is the same condition the deck uses to end the run early, so analysis and deck agree;
* a model that creeps after stopping (``cdt``: a constant 0.1–0.5 mm/s backwards) is still
  caught at the stop, not at the end of the creep; epsd2, which rocks back by ~0.1 mm on its
  rolling spring, is taken at its first stop.
"""

from __future__ import annotations

import math

import numpy as np

from cotcal.errors import MeasurementError

__all__ = [
    "eq12_distance",
    "flat_stop_distance",
    "ramp_rolling_ratio",
    "rolling_distance",
    "stop_index",
    "stop_time",
    "slip_threshold",
]

# 0.7 = (1 + 2/5) / 2: translational plus rotational kinetic energy of a rolling solid sphere,
# (1/2) m v² (1 + I/(m R²)), per unit m v².
_ROLLING_SPHERE_ENERGY = 0.7


def _vectors(**arrays) -> dict[str, np.ndarray]:
    out = {name: np.asarray(values, dtype=float) for name, values in arrays.items()}
    shapes = {a.shape for a in out.values()}
    if len(shapes) != 1 or out[next(iter(out))].ndim != 1:
        found = ", ".join(f"{name} {a.shape}" for name, a in out.items())
        raise ValueError(f"expected 1-D arrays of one shape, found {found}")
    return out


def stop_index(x, speed, corner_x: float, stop_speed: float) -> int:
    """Index of the first sample at which the sphere rests on the floor.

    Parameters
    ----------
    x : (n,) array_like of float, m
        Horizontal position of the sphere centre.
    speed : (n,) array_like of float, m/s
        Magnitude of the centre velocity.
    corner_x : float, m
        x of the slope/floor corner; only samples with ``x > corner_x`` count as "on the floor".
    stop_speed : float, m/s
        Speed below which the sphere counts as stopped (> 0).

    Returns
    -------
    int

    Raises
    ------
    MeasurementError
        The sphere never passed the corner, or never slowed below ``stop_speed`` past it.
    """
    arrays = _vectors(x=x, speed=speed)
    x, speed = arrays["x"], arrays["speed"]
    if not stop_speed > 0:
        raise ValueError(f"stop_speed must be > 0 m/s, found {stop_speed!r}")
    if x.size == 0:
        raise MeasurementError("empty trajectory (did the run write any samples?)")
    past = x > corner_x
    if not past.any():
        raise MeasurementError(
            f"the sphere never reached the floor: its centre stayed at x <= {x.max():.4g} m, the "
            f"corner is at x = {corner_x:.4g} m"
        )
    hits = np.flatnonzero(past & (speed < stop_speed))
    if hits.size == 0:
        last = speed[-1]
        raise MeasurementError(
            f"the sphere did not stop within the simulated time: last speed {last:.3g} m/s "
            f"(stop_speed {stop_speed:.3g} m/s) at x = {x[-1]:.4g} m; raise max_time"
        )
    return int(hits[0])


def rolling_distance(t, x, speed, corner_x: float, stop_speed: float) -> float:
    """Horizontal distance L' from the corner to the sphere centre where it first rests, m.

    Parameters
    ----------
    t : (n,) array_like of float, s
        Sample times (only checked for shape and order).
    x : (n,) array_like of float, m
        Horizontal position of the sphere centre (the floor is at ``x > corner_x``).
    speed : (n,) array_like of float, m/s
        Magnitude of the centre velocity.
    corner_x : float, m
        x of the slope/floor corner (the line where the ramp meets the floor).
    stop_speed : float, m/s
        Speed below which the sphere counts as stopped.

    Returns
    -------
    float
        ``x[i] - corner_x`` at the stop sample ``i`` (see the module docstring), m.

    Raises
    ------
    MeasurementError
        Never reached the floor, or never stopped on it (see :func:`stop_index`).

    Examples
    --------
    >>> rolling_distance([0, 1, 2, 3], [-0.01, 0.02, 0.04, 0.04], [0.0, 0.3, 0.1, 0.0], 0.0, 1e-3)
    0.04
    """
    arrays = _vectors(t=t, x=x, speed=speed)
    if np.any(np.diff(arrays["t"]) < 0):
        raise ValueError("t must be non-decreasing")
    i = stop_index(arrays["x"], arrays["speed"], corner_x, stop_speed)
    return float(arrays["x"][i] - corner_x)


def stop_time(t, x, speed, corner_x: float, stop_speed: float) -> float:
    """Time of the stop sample (see :func:`rolling_distance`), s."""
    arrays = _vectors(t=t, x=x, speed=speed)
    return float(arrays["t"][stop_index(arrays["x"], arrays["speed"], corner_x, stop_speed)])


def flat_stop_distance(v0: float, mu_r: float, gravity: float = 9.81) -> float:
    """Stopping distance of a solid sphere rolling without slip on a flat plate, m.

    Constant rolling-resistance torque ``μr R m g`` dissipates ``μr m g`` per metre, against a
    kinetic energy of ``0.7 m v0²``: ``d = 0.7 v0² / (μr g)``.

    Parameters
    ----------
    v0 : float, m/s
        Initial centre speed (rolling without slip: ω = v0 / R).
    mu_r : float
        Rolling friction coefficient (> 0).
    gravity : float, m/s²
    """
    if not mu_r > 0:
        raise ValueError(f"mu_r must be > 0, found {mu_r!r}")
    return _ROLLING_SPHERE_ENERGY * v0 * v0 / (mu_r * gravity)


def eq12_distance(release_distance: float, slope_angle_rad: float, mu_r: float) -> float:
    """Closed-form horizontal rolling distance of the paper's Eq. (12), m.

    ``μr = L sinβ / (L cosβ + L')``  →  ``L' = L sinβ / μr − L cosβ``: all potential energy of a
    drop ``L sinβ`` goes into rolling resistance over ``L cosβ + L'``. It ignores the energy lost
    when the sphere hits the floor at the corner, so a simulation rolls less far.

    Parameters
    ----------
    release_distance : float, m
        L, the rolling distance on the ramp (release point of the contact to the corner).
    slope_angle_rad : float, rad
        β, the ramp inclination.
    mu_r : float
        Rolling friction coefficient (> 0).
    """
    if not mu_r > 0:
        raise ValueError(f"mu_r must be > 0, found {mu_r!r}")
    return release_distance * (math.sin(slope_angle_rad) / mu_r - math.cos(slope_angle_rad))


def ramp_rolling_ratio(x, speed, omega, radius: float, corner_x: float) -> float:
    """``|ω| R / |v|`` at the last sample before the centre passes the corner (1 = pure rolling).

    Parameters
    ----------
    x : (n,) array_like of float, m
        Horizontal centre position; the ramp is at ``x < corner_x``.
    speed : (n,) array_like of float, m/s
        Centre speed.
    omega : (n,) array_like of float, rad/s
        Angular velocity about the rolling axis.
    radius : float, m
        Sphere radius.
    corner_x : float, m

    Returns
    -------
    float
        About 1.01 for rolling without slip (the rolling radius is R minus the overlap), clearly
        below 1 when the sphere slides down the ramp; NaN if no moving sample precedes the corner.
    """
    arrays = _vectors(x=x, speed=speed, omega=omega)
    before = np.flatnonzero((arrays["x"] <= corner_x) & (arrays["speed"] > 0))
    if before.size == 0:
        return math.nan
    i = before[-1]
    return float(abs(arrays["omega"][i]) * radius / arrays["speed"][i])


def slip_threshold(static_friction: float, slope_angle_rad: float) -> float:
    """Largest μr at which a sphere still rolls down the ramp without sliding.

    Rolling without slip on the ramp needs a friction force ``f = m g ((2/7) sinβ + (5/7) μr
    cosβ)`` (translation and rotation with the rolling-resistance torque ``μr R N``); it slides
    once ``f > μs m g cosβ``, i.e. for ``μr > (μs − (2/7) tanβ) / (5/7)``. Negative when even
    μr = 0 slides.

    Parameters
    ----------
    static_friction : float
        Coulomb friction coefficient μs of the sphere on the ramp.
    slope_angle_rad : float, rad
    """
    return (static_friction - 2.0 / 7.0 * math.tan(slope_angle_rad)) / (5.0 / 7.0)
