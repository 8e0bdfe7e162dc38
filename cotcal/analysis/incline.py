"""Slide onset of a specimen on a tilting plate (arrays in, numbers out).

The plate turns about the horizontal y axis through ``origin``; a positive angle lowers the
plate's +x end, so the plate's downslope direction is ``(cos θ, 0, −sin θ)`` and a point fixed
to the plate keeps its plate coordinate ``u = (x − x0) cos θ − (z − z0) sin θ``.

Onset criterion (what :func:`slide_angle` returns)
--------------------------------------------------
A slide is *detected* when the specimen's displacement relative to the plate, along the plate's
downslope direction, first exceeds ``threshold`` (2 mm by default in the case file). The
displacement counts everything the specimen moves relative to the plate, including the elastic
creep of the stuck contacts (the Mindlin tangential springs stretch in proportion to the
downslope load before they saturate; about 0.03 mm for the cotton-residue raft): the thresholds
are chosen far above that creep, so it is simply part of what is counted.

Under a constant tilt rate ω with Coulomb friction (static = kinetic, as in LIGGGHTS), the
excess of the downslope force over friction grows linearly in time after the onset angle θ0,
so the slide grows as ``s = K (θ − θ0)³``. The angle at which a fixed threshold is reached
therefore lags θ0 by ``(s/K)^(1/3)`` — 0.6° at 2 °/s for a 2 mm threshold. That lag belongs to
the detector, not to the friction, so the default estimate removes it: with θ_hi the crossing
of ``threshold`` and θ_lo the crossing of ``threshold · low_fraction`` (1/8),

    θ0 = (r θ_lo − θ_hi) / (r − 1),   r = low_fraction^(−1/3)  (r = 2 for 1/8: θ0 = 2 θ_lo − θ_hi)

which is exact for the cubic law and independent of K (of g, ω and μ). A sudden slip
(θ_lo ≈ θ_hi) gives θ0 ≈ θ_lo, never more.
"""

from __future__ import annotations

import numpy as np

from cotcal.errors import MeasurementError

__all__ = ["crossing_angle", "relative_displacement", "slide_angle"]


def relative_displacement(angle_deg, x, z, *, origin=(0.0, 0.0), reference: int = 0) -> np.ndarray:
    """Displacement of a point relative to the tilting plate, along the plate's downslope axis.

    Parameters
    ----------
    angle_deg : (n,) float, degrees
        Plate angle at each sample (rotation about +y through ``origin``, right-handed).
    x, z : (n,) float, m
        Lab-frame position of the specimen's centre of mass at each sample.
    origin : (float, float), m
        ``(x0, z0)`` of the tilt axis.
    reference : int
        Sample at which the displacement is zero (the start of the tilt).

    Returns
    -------
    (n,) float, m
        ``u − u[reference]``; positive downslope.
    """
    theta = np.radians(np.asarray(angle_deg, dtype=float))
    x = np.asarray(x, dtype=float) - origin[0]
    z = np.asarray(z, dtype=float) - origin[1]
    if not theta.shape == x.shape == z.shape or theta.ndim != 1:
        raise ValueError(
            f"angle, x and z must be 1-D arrays of one shape, got {theta.shape}, {x.shape}, "
            f"{z.shape}"
        )
    u = x * np.cos(theta) - z * np.sin(theta)
    return u - u[reference]


def crossing_angle(angle_deg, displacement_m, level_m: float) -> float:
    """Plate angle at which ``displacement_m`` first exceeds ``level_m`` (linear interpolation).

    Parameters
    ----------
    angle_deg : (n,) float, degrees, non-decreasing
    displacement_m : (n,) float, m
    level_m : float, m

    Raises
    ------
    MeasurementError
        If the displacement never exceeds the level.
    """
    angle = np.asarray(angle_deg, dtype=float)
    disp = np.asarray(displacement_m, dtype=float)
    if angle.shape != disp.shape or angle.ndim != 1 or angle.size < 2:
        raise ValueError(f"angle and displacement must be 1-D of one shape (≥ 2 samples), got "
                         f"{angle.shape} and {disp.shape}")
    above = np.flatnonzero(disp > level_m)
    if above.size == 0:
        raise MeasurementError(
            f"did not slide up to {angle.max():.2f}° (largest relative displacement "
            f"{disp.max() * 1e3:.3g} mm < {level_m * 1e3:.3g} mm); raise max_angle_deg"
        )
    k = int(above[0])
    if k == 0:
        return float(angle[0])
    d0, d1 = disp[k - 1], disp[k]
    w = (level_m - d0) / (d1 - d0)
    return float(angle[k - 1] + w * (angle[k] - angle[k - 1]))


def slide_angle(angle_deg, displacement_m, threshold_m: float, *, extrapolate: bool = True,
                low_fraction: float = 0.125) -> float:
    """Plate angle at which the specimen started to slide, degrees.

    Parameters
    ----------
    angle_deg : (n,) float, degrees, non-decreasing
        Plate angle, from the start of the tilt on.
    displacement_m : (n,) float, m
        Displacement relative to the plate along its downslope axis
        (:func:`relative_displacement`), zero at the start of the tilt.
    threshold_m : float, m
        Displacement that counts as "it slid".
    extrapolate : bool
        True: remove the detector lag with the two-level estimate of the module docstring.
        False: return the angle at which ``threshold_m`` is crossed.
    low_fraction : float, (0, 1)
        Lower level as a fraction of ``threshold_m``.

    Raises
    ------
    MeasurementError
        If the displacement never exceeds ``threshold_m`` ("did not slide up to X°").
    """
    if threshold_m <= 0:
        raise ValueError(f"threshold_m must be > 0, got {threshold_m}")
    if not 0.0 < low_fraction < 1.0:
        raise ValueError(f"low_fraction must lie in (0, 1), got {low_fraction}")
    hi = crossing_angle(angle_deg, displacement_m, threshold_m)
    if not extrapolate:
        return hi
    lo = crossing_angle(angle_deg, displacement_m, threshold_m * low_fraction)
    ratio = low_fraction ** (-1.0 / 3.0)
    return float(min(lo, (ratio * lo - hi) / (ratio - 1.0)))
