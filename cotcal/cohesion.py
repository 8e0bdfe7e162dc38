"""LIGGGHTS' simplified-JKR cohesion (SJKR, energy density k in J/m³) vs EDEM's JKR (γ in J/m²).

No published mapping exists (notes, section 10), so cotcal uses one labelled convention:

**Equal pull-off force of an isolated contact.** Between two spheres (or a sphere and a wall)
LIGGGHTS' ``cohesion sjkr`` adds an attraction ``F_c = k · A(δ)``, where ``A`` is the area of the
circle in which the two undeformed spheres intersect (``π a²``); the elastic part is Hertz,
``F_H = 4/3 · E* · sqrt(R*) · δ^{3/2}``. Pulling the contact apart, the largest tensile force is
``F_po(k) = max_δ [k · A(δ) − F_H(δ)]``. EDEM's JKR contact of surface energy γ comes apart at

* ``F_po = 3 π γ R*`` — the maximum tensile force of its *printed force law* (reading "3π"), or
* ``F_po = 1.5 π γ R*`` — its *printed pull-off formula*, which the paper uses (reading "1.5π").

The readings differ by a factor of 2 in γ. cotcal reports both and names the reading; the
default is ``"3pi"`` (the force law LIGGGHTS users compare against; the 1.5π value is twice it).

With the small-overlap area ``A ≈ 2 π R* δ`` the maximum is at ``δ* = π² k² R*/E*²`` and

    F_po ≈ (2/3) π³ k³ R*² / E*²,    γ_eq(3π) ≈ 2 π² k³ R* / (9 E*²)

(:func:`gamma_small_overlap`); :func:`pull_off_force` maximises the exact expression
numerically (3–11 % lower at k = 500–1000 J/m³ for the cotton residue). γ_eq scales with R*, so
it is reported per particle size. All quantities SI.

Functions
---------
:func:`pull_off_force`, :func:`gamma_equivalent`, :func:`k_from_gamma`
    The conversion and its inverse.
:func:`resting_overlap_ratio`
    δ/R of a sphere resting on an identical sphere (or a wall) under its own weight with SJKR
    cohesion — the guard on usable k (notes, section 10: δ/R 0.2 soft, 0.3 hard ceiling).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from scipy import optimize

from cotcal.errors import ConfigError

Reading = Literal["3pi", "1.5pi"]
READINGS: dict[str, float] = {"3pi": 3.0, "1.5pi": 1.5}
GRAVITY = 9.81


@dataclass(frozen=True)
class Contact:
    """Geometry and stiffness of one contact: radii (m; ``r2 = None`` for a flat wall), E* (Pa)."""

    r1: float
    r2: float | None
    e_star: float

    @property
    def r_star(self) -> float:
        if self.r2 is None:
            return self.r1
        return self.r1 * self.r2 / (self.r1 + self.r2)

    @property
    def max_overlap(self) -> float:
        """Overlap at which the smaller body's centre would reach the other's surface."""
        return self.r1 if self.r2 is None else min(self.r1, self.r2)


def pair_e_star(e1: float, nu1: float, e2: float, nu2: float) -> float:
    """Effective modulus E* = 1 / ((1 − ν1²)/E1 + (1 − ν2²)/E2), Pa."""
    return 1.0 / ((1 - nu1**2) / e1 + (1 - nu2**2) / e2)


def contact_area(contact: Contact, overlap: float) -> float:
    """Area π a² of the intersection circle of the undeformed bodies at ``overlap`` δ, m².

    Two spheres at centre distance d = r1 + r2 − δ:
    ``a² = (d² − (r1 − r2)²)((r1 + r2)² − d²) / (4 d²)`` (as in LIGGGHTS' sjkr); a sphere on a
    wall: ``a² = 2 R δ − δ²``.
    """
    if overlap <= 0:
        return 0.0
    if contact.r2 is None:
        a2 = 2.0 * contact.r1 * overlap - overlap**2
    else:
        r1, r2 = contact.r1, contact.r2
        d = r1 + r2 - overlap
        a2 = (d * d - (r1 - r2) ** 2) * ((r1 + r2) ** 2 - d * d) / (4.0 * d * d)
    return math.pi * max(a2, 0.0)


def hertz_force(contact: Contact, overlap: float) -> float:
    """Elastic Hertz normal force 4/3 E* sqrt(R*) δ^{3/2}, N (repulsive positive)."""
    return 4.0 / 3.0 * contact.e_star * math.sqrt(contact.r_star) * max(overlap, 0.0) ** 1.5


def pull_off_force(k: float, contact: Contact) -> float:
    """Largest tensile force of an isolated SJKR contact, max_δ (k A(δ) − F_H(δ)), N."""
    if k < 0:
        raise ConfigError(f"cohesion energy density must be >= 0, found {k!r} J/m³")
    if k == 0:
        return 0.0
    guess = math.pi**2 * k**2 * contact.r_star / contact.e_star**2
    upper = min(contact.max_overlap * 0.999, max(4.0 * guess, 1e-12))
    result = optimize.minimize_scalar(
        lambda d: -(k * contact_area(contact, d) - hertz_force(contact, d)),
        bounds=(0.0, upper), method="bounded", options={"xatol": upper * 1e-10},
    )
    return max(float(-result.fun), 0.0)


def gamma_small_overlap(k: float, contact: Contact, reading: Reading = "3pi") -> float:
    """Closed-form (small-overlap) equivalent EDEM surface energy, J/m².

    ``γ = (2/3) π³ k³ R*² / E*² / (c π R*)`` with ``c = 3`` ("3pi") or ``1.5`` ("1.5pi").
    """
    f_po = 2.0 / 3.0 * math.pi**3 * k**3 * contact.r_star**2 / contact.e_star**2
    return f_po / (_factor(reading) * math.pi * contact.r_star)


def gamma_equivalent(k: float, contact: Contact, reading: Reading = "3pi") -> float:
    """EDEM JKR surface energy with the same pull-off force as SJKR ``k``, J/m² (exact)."""
    return pull_off_force(k, contact) / (_factor(reading) * math.pi * contact.r_star)


def k_from_gamma(gamma: float, contact: Contact, reading: Reading = "3pi") -> float:
    """SJKR energy density whose pull-off force equals EDEM's at ``gamma`` (inverse), J/m³."""
    if gamma < 0:
        raise ConfigError(f"surface energy must be >= 0, found {gamma!r} J/m²")
    if gamma == 0:
        return 0.0
    target = gamma * _factor(reading) * math.pi * contact.r_star
    # the small-overlap form is an upper bound of F_po, so its inverse brackets from below
    k_low = (target / (2.0 / 3.0 * math.pi**3 * contact.r_star**2 / contact.e_star**2)) ** (1 / 3)
    k_high = k_low * 2.0
    while pull_off_force(k_high, contact) < target:
        k_high *= 2.0
        if k_high > 1e12:
            raise ConfigError(f"no SJKR k reproduces gamma = {gamma} J/m² for this contact")
    return float(optimize.brentq(lambda k: pull_off_force(k, contact) - target, k_low * 0.5,
                                 k_high, xtol=1e-9, rtol=1e-10))


def _factor(reading: str) -> float:
    try:
        return READINGS[reading]
    except KeyError:
        raise ConfigError(
            f"unknown EDEM reading {reading!r}; use '3pi' (force-law maximum 3πγR*) or "
            "'1.5pi' (printed pull-off formula 1.5πγR*)"
        ) from None


def resting_overlap_ratio(k: float, radius: float, density: float, e_star: float, *,
                          on_wall: bool = False, gravity: float = GRAVITY) -> float:
    """Deformation per sphere, as a fraction of R, of a sphere resting under its own weight.

    On an identical sphere (``on_wall=False``, ``e_star`` of the pair) the centre-to-centre
    overlap δ is shared by both spheres and the value returned is δ/(2R); on a rigid wall
    (``e_star`` of sphere and wall) it is δ/R. The two coincide for a rigid wall, because the pair
    has half the E* and half the R* (this is the "per sphere" δ/R of notes section 10, whose
    usable-k table this reproduces: δ/R = 0.2 at k ≈ 1150 → 1110 J/m³ for R = 13 → 25 mm).

    Static balance ``F_H(δ) = k A(δ) + m g`` (damping is zero at rest). Returns ``inf`` when no
    balance exists (the sphere sinks in: notes section 4, k ≳ 4E*/(3π) on a wall).
    """
    contact = Contact(radius, None if on_wall else radius, e_star)
    weight = 4.0 / 3.0 * math.pi * radius**3 * density * gravity

    def net(d: float) -> float:
        return hertz_force(contact, d) - k * contact_area(contact, d) - weight

    top = contact.max_overlap * 0.999
    if net(top) < 0:
        return math.inf
    share = 1.0 if on_wall else 2.0
    # the net force is negative just above 0 (weight + cohesion) and positive at `top`; the
    # first sign change is the stable rest state
    previous = 1e-15
    for i in range(1, 401):
        d = top * (i / 400) ** 2
        if net(d) >= 0:
            return float(optimize.brentq(net, previous, d, xtol=1e-15)) / (share * radius)
        previous = d
    return math.inf  # pragma: no cover - net(top) >= 0 guarantees a sign change


def max_k_for_overlap(ratio: float, radius: float, density: float, e_star: float, *,
                      on_wall: bool = False) -> float:
    """Largest k (J/m³) whose resting deformation per sphere (δ/R, see
    :func:`resting_overlap_ratio`) stays at or below ``ratio``."""
    def gap(k: float) -> float:
        value = resting_overlap_ratio(k, radius, density, e_star, on_wall=on_wall)
        return (value if math.isfinite(value) else 2.0) - ratio

    if gap(0.0) >= 0:
        return 0.0  # the weight alone already compresses the contact that far
    high = 100.0
    while gap(high) < 0:
        high *= 2.0
    return float(optimize.brentq(gap, 0.0, high, xtol=1e-6))
