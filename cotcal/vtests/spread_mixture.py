"""The 4 kg stalk + residue mixture of the spread test as LIGGGHTS particle templates.

Stalks (paper section 2.3, Table 1): straight chains of touching spheres of
``stalk_sphere_diameter`` (10 mm), one model per length class whose length is the class midpoint
(150, 250, 350, 450, 550 mm → 15 … 55 spheres). Residues: single spheres of the repose test's
four sizes (26/30/40/50 mm).

Size dispersion. The paper scales every particle by a random factor in 0.9–1.1. LIGGGHTS 3.8
cannot: ``particletemplate/sphere`` takes only ``radius constant`` and
``particletemplate/multisphere`` one constant ``scale`` per template (notes section 11). So every
model is instantiated once per factor of ``size_scales`` (default 0.9 / 1.0 / 1.1, a discrete
stand-in for the uniform distribution) with the same *number* of particles per factor, and the
mixture is 5 × 3 stalk templates + 4 × 3 residue templates. A scaled clump is scaled as a whole:
length and sphere diameter both.

Counts are integers chosen so that each class's mass is as close as possible to its target
(total mass × material fraction × class fraction); :func:`build_mixture` reports the achieved
fractions and :attr:`Mixture.max_class_error` bounds the deviation (about half a particle of the
heaviest template per class). One ``insert/rate/region`` per template inserts exactly its count
(``mass_in_region`` would count mass already present and ``mass`` truncates, notes section 11).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cotcal.config import Material, SpreadTest


@dataclass(frozen=True)
class Template:
    """One LIGGGHTS particle template and how many particles of it are inserted.

    Attributes
    ----------
    name : str
        Identifier used in the deck (``s3x1.1`` = stalk class 3 at scale 1.1, ``r40x0.9`` …).
    kind : "stalk" or "residue"
    class_index : int
        Index into ``stalk_classes`` or ``residue_sizes``.
    scale : float
        Size factor applied to the nominal model.
    n_spheres : int
        Spheres per particle (1 for a residue).
    sphere_diameter : float, m
        Diameter of each sphere after scaling.
    particle_mass : float, kg
    count : int
        Particles of this template in one run.
    """

    name: str
    kind: str
    class_index: int
    scale: float
    n_spheres: int
    sphere_diameter: float
    particle_mass: float
    count: int

    @property
    def length(self) -> float:
        """Tip-to-tip length of one particle, m (the diameter for a residue)."""
        return self.n_spheres * self.sphere_diameter

    @property
    def mass(self) -> float:
        return self.count * self.particle_mass

    @property
    def atoms(self) -> int:
        return self.count * self.n_spheres


@dataclass(frozen=True)
class Mixture:
    """Every template of one run plus the bookkeeping against the targets."""

    templates: tuple[Template, ...]
    target_stalk_mass: float
    target_residue_mass: float
    stalk_class_targets: tuple[float, ...]  # kg per stalk class
    residue_class_targets: tuple[float, ...]  # kg per residue size

    def of_kind(self, kind: str) -> list[Template]:
        return [t for t in self.templates if t.kind == kind]

    @property
    def atoms(self) -> int:
        return sum(t.atoms for t in self.templates)

    @property
    def particles(self) -> int:
        return sum(t.count for t in self.templates)

    @property
    def stalk_mass(self) -> float:
        return sum(t.mass for t in self.of_kind("stalk"))

    @property
    def residue_mass(self) -> float:
        return sum(t.mass for t in self.of_kind("residue"))

    @property
    def total_mass(self) -> float:
        return self.stalk_mass + self.residue_mass

    def class_masses(self, kind: str) -> list[float]:
        targets = self.stalk_class_targets if kind == "stalk" else self.residue_class_targets
        masses = [0.0] * len(targets)
        for t in self.of_kind(kind):
            masses[t.class_index] += t.mass
        return masses

    @property
    def max_class_error(self) -> float:
        """Largest |achieved − target| class mass, kg."""
        errs = []
        for kind, targets in (("stalk", self.stalk_class_targets),
                              ("residue", self.residue_class_targets)):
            errs += [abs(m - t) for m, t in zip(self.class_masses(kind), targets, strict=True)]
        return max(errs)

    def report(self) -> dict:
        """Achieved vs target masses and fractions (for summary.json)."""
        total = self.total_mass
        out = {
            "total_mass_kg": total, "atoms": self.atoms, "particles": self.particles,
            "stalk_mass_fraction": self.stalk_mass / total,
            "residue_mass_fraction": self.residue_mass / total,
            "stalk_classes": [], "residue_sizes": [],
        }
        for kind, key, targets in (("stalk", "stalk_classes", self.stalk_class_targets),
                                   ("residue", "residue_sizes", self.residue_class_targets)):
            kind_mass = self.stalk_mass if kind == "stalk" else self.residue_mass
            kind_target = sum(targets)
            for i, (m, t) in enumerate(zip(self.class_masses(kind), targets, strict=True)):
                count = sum(x.count for x in self.of_kind(kind) if x.class_index == i)
                out[key].append({"index": i, "count": count, "mass_kg": m, "target_kg": t,
                                 "fraction": m / kind_mass, "target_fraction": t / kind_target})
        return out


def sphere_chain(n_spheres: int, diameter: float) -> np.ndarray:
    """Centres and radii ``(n, 4)`` of a straight chain of touching spheres along x, centred.

    The chain is ``n_spheres · diameter`` long tip to tip (spacing = diameter).
    """
    if n_spheres < 1:
        raise ValueError("a chain needs at least one sphere")
    x = (np.arange(n_spheres) - (n_spheres - 1) / 2.0) * diameter
    out = np.zeros((n_spheres, 4))
    out[:, 0] = x
    out[:, 3] = diameter / 2.0
    return out


def multisphere_file_text(n_spheres: int, diameter: float) -> str:
    """The ``spheres file`` of ``particletemplate/multisphere``: one ``x y z r`` line per sphere."""
    return "".join(f"{x:.9g} {y:.9g} {z:.9g} {r:.9g}\n" for x, y, z, r in
                   sphere_chain(n_spheres, diameter))


def stalk_spheres(length_range: tuple[float, float], diameter: float) -> int:
    """Spheres of the model stalk of a length class: its midpoint over the sphere diameter."""
    return max(1, round((length_range[0] + length_range[1]) / 2.0 / diameter))


def _integer_counts(unit_masses: list[list[float]], targets: list[float]) -> list[list[int]]:
    """Integer counts per (class, scale), equal per scale in expectation, masses near targets.

    Class ``c`` needs ``targets[c]`` kg from particles of mass ``unit_masses[c][s]``; with the same
    count per scale the real-valued count per scale is ``target / sum_s(mass)``. Counts are
    floored, then one particle at a time is added where it reduces the squared mass error of its
    class most, while some addition still reduces it.
    """
    counts = []
    for masses, target in zip(unit_masses, targets, strict=True):
        per_scale = target / sum(masses)
        c = [math.floor(per_scale) for _ in masses]
        while True:
            current = sum(n * m for n, m in zip(c, masses, strict=True))
            # prefer the scale that is behind in count (keeps the scales balanced), then mass
            options = sorted(range(len(masses)),
                             key=lambda s: (abs(current + masses[s] - target), c[s]))
            best = options[0]
            if abs(current + masses[best] - target) < abs(current - target):
                c[best] += 1
            else:
                break
        counts.append(c)
    return counts


def build_mixture(test: SpreadTest, stalk: Material, residue: Material) -> Mixture:
    """Templates and counts of one run's mixture.

    Parameters
    ----------
    test : SpreadTest
        Total mass, stalk fraction, length classes, residue sizes, size scales (SI).
    stalk, residue : Material
        Densities (kg/m³) of the stalk clumps and residue spheres.
    """
    scales = list(test.size_scales)
    stalk_target = test.total_mass * test.stalk_mass_fraction
    residue_target = test.total_mass - stalk_target
    d = test.stalk_sphere_diameter
    sphere_volume = math.pi / 6.0

    stalk_n = [stalk_spheres(c.length_range, d) for c in test.stalk_classes]
    stalk_targets = [stalk_target * c.mass_fraction for c in test.stalk_classes]
    stalk_unit = [[n * stalk.density * sphere_volume * (d * s) ** 3 for s in scales]
                  for n in stalk_n]
    residue_targets = [residue_target * r.mass_fraction for r in test.residue_sizes]
    residue_unit = [[residue.density * sphere_volume * (r.diameter * s) ** 3 for s in scales]
                    for r in test.residue_sizes]

    templates = []
    for i, counts in enumerate(_integer_counts(stalk_unit, stalk_targets)):
        for s, count, mass in zip(scales, counts, stalk_unit[i], strict=True):
            templates.append(Template(f"s{i + 1}x{s:g}", "stalk", i, s, stalk_n[i], d * s,
                                      mass, count))
    for i, counts in enumerate(_integer_counts(residue_unit, residue_targets)):
        diameter = test.residue_sizes[i].diameter
        for s, count, mass in zip(scales, counts, residue_unit[i], strict=True):
            templates.append(Template(f"r{diameter * 1e3:g}x{s:g}", "residue", i, s, 1,
                                      diameter * s, mass, count))
    return Mixture(tuple(templates), stalk_target, residue_target, tuple(stalk_targets),
                   tuple(residue_targets))


