"""Contact-mechanics plumbing: moduli, Rayleigh time step, Hertz overlaps. SI units throughout."""

from __future__ import annotations

import math

from cotcal.config import Material

GRAVITY = 9.81


def shear_modulus(youngs_modulus: float, poisson_ratio: float) -> float:
    """G = E / (2 (1 + ν)), Pa."""
    return youngs_modulus / (2.0 * (1.0 + poisson_ratio))


def rayleigh_time(radius: float, material: Material) -> float:
    """Rayleigh time T_R = π R sqrt(ρ/G) / (0.1631 ν + 0.8766), s.

    The same expression ``fix check/timestep/gran`` uses, so a time step chosen as a fraction of it
    is what LIGGGHTS' own check reports.
    """
    g = material.shear_modulus
    nu = material.poisson_ratio
    return math.pi * radius * math.sqrt(material.density / g) / (0.1631 * nu + 0.8766)


def effective_modulus(a: Material, b: Material) -> float:
    """E* = 1 / ((1 − ν_a²)/E_a + (1 − ν_b²)/E_b), Pa."""
    return 1.0 / (
        (1 - a.poisson_ratio**2) / a.youngs_modulus + (1 - b.poisson_ratio**2) / b.youngs_modulus
    )


def sphere_mass(radius: float, density: float) -> float:
    return 4.0 / 3.0 * math.pi * radius**3 * density


def resting_overlap(radius: float, particle: Material, wall: Material) -> float:
    """Hertz overlap of a sphere resting on a flat wall under its own weight, m.

    m g = (4/3) E* sqrt(R) δ^{3/2}  →  δ = (3 m g / (4 E* sqrt(R)))^{2/3}.
    """
    weight = sphere_mass(radius, particle.density) * GRAVITY
    e_star = effective_modulus(particle, wall)
    return (3.0 * weight / (4.0 * e_star * math.sqrt(radius))) ** (2.0 / 3.0)


def impact_overlap(radius: float, speed: float, particle: Material, wall: Material) -> float:
    """Peak Hertz overlap of an elastic sphere hitting a rigid-ish flat wall at ``speed``, m.

    δ_max = (15 m v² / (16 E* sqrt(R)))^{2/5}  (undamped Hertz; damping makes it a bit smaller).
    """
    mass = sphere_mass(radius, particle.density)
    e_star = effective_modulus(particle, wall)
    return (15.0 * mass * speed**2 / (16.0 * e_star * math.sqrt(radius))) ** 0.4


def free_fall_speed(height: float, gravity: float = GRAVITY) -> float:
    return math.sqrt(2.0 * gravity * height)
