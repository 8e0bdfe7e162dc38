"""The spreading machine of :mod:`cotcal.vtests.spread`: vibrating box (with its gate and trough),
baffle, belt, skirts and catch tray as meshes, and the zones a particle is counted in.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from cotcal import meshes
from cotcal.config import SpreadCondition, SpreadTest
from cotcal.errors import ConfigError

#: Catch floor below the belt, m: spilled / delivered particles rest here, inside the domain.
CATCH_DEPTH = 0.20


#: Particles are in the belt zone down to this height (belt top at z = 0), m.
BELT_ZONE_BOTTOM = -0.02


#: The baffle zone reaches this far below the baffle surface, m.
BAFFLE_ZONE_DEPTH = 0.01


@dataclasses.dataclass(frozen=True)
class Machine:
    """Derived coordinates of box, baffle, belt, factory, domain and accounting zones (m)."""

    box_x0: float
    width: float
    wall_height: float
    floor_z: float
    baffle_angle_deg: float      # the condition's: sets the throttling gate (when there is one)
    chute_angle_deg: float       # the outlet chute's below the lip
    tip_x: float
    tip_z: float
    belt_x0: float
    belt_x1: float
    catch_z: float
    domain: tuple[float, float, float, float, float, float]
    factory: tuple[float, float, float, float, float, float]

    @property
    def top(self) -> float:
        return self.domain[5]

    def zones(self) -> dict[str, list[float]]:
        """Region parameters of the deck (and of :func:`classify`)."""
        hy = self.width / 2 + 0.05
        d = self.domain
        a = math.radians(self.chute_angle_deg)
        normal = (math.sin(a), 0.0, math.cos(a))
        point = (-BAFFLE_ZONE_DEPTH * normal[0], 0.0, self.floor_z - BAFFLE_ZONE_DEPTH * normal[2])
        return {
            "rbox": [self.box_x0 - 0.05, 0.0, -hy, hy, self.floor_z - 0.02, d[5]],
            "rbaf_block": [0.0, self.tip_x, -hy, hy, d[4], d[5]],
            "rbaf_plane": [*point, *normal],
            "rbelt": [self.belt_x0, self.belt_x1, -self.width / 2 - 0.01, self.width / 2 + 0.01,
                      BELT_ZONE_BOTTOM, d[5]],
            "rleft": [self.belt_x1, d[1], d[2], d[3], d[4], d[5]],
            "rspill": [d[0], self.belt_x1, d[2], d[3], d[4], BELT_ZONE_BOTTOM],
        }


def machine(test: SpreadTest, condition: SpreadCondition) -> Machine:
    length, width, height = test.box_size
    chute_deg = test.chute_angle_deg or condition.baffle_angle_deg
    a = math.radians(chute_deg)
    tip_x = test.baffle_length * math.cos(a)
    tip_z = test.floor_height - test.baffle_length * math.sin(a)
    belt_x1 = test.belt_start + test.belt_length
    fx, fy, fz = test.factory_size
    f_z0 = test.floor_height + test.factory_gap
    top = max(f_z0 + fz, test.floor_height + height) + 0.05
    catch_z = -CATCH_DEPTH
    domain = (-length - 0.10, belt_x1 + 0.40, -width / 2 - 0.15, width / 2 + 0.15,
              catch_z - 0.05, top)
    if test.gate_gap > 0:
        # over the hopper, centred between the back wall and the metering gate
        x0 = -length + (length - test.trough_length - fx) / 2
        factory = (x0, x0 + fx, -fy / 2, fy / 2, f_z0, f_z0 + fz)
    elif test.gate_length > 0:
        # behind the gate: the material falls into the box, not onto the gate plate
        x0 = -length + (length - test.gate_length - fx) / 2
        factory = (x0, x0 + fx, -fy / 2, fy / 2, f_z0, f_z0 + fz)
    else:
        factory = (-length / 2 - fx / 2, -length / 2 + fx / 2, -fy / 2, fy / 2, f_z0, f_z0 + fz)
    if tip_z <= 0.0:
        raise ConfigError(f"baffle tip at z = {tip_z:.3f} m is at or below the belt; "
                          "shorten tests.spread.baffle_length or raise floor_height")
    if test.belt_start >= tip_x:
        raise ConfigError("tests.spread.belt_start must lie before the baffle tip "
                          f"(x = {tip_x:.3f} m)")
    return Machine(-length, width, height, test.floor_height, condition.baffle_angle_deg, chute_deg,
                   tip_x, tip_z, test.belt_start, belt_x1, catch_z, domain, factory)


def machine_meshes(test: SpreadTest, m: Machine) -> dict[str, Any]:
    length, width, height = test.box_size
    d = m.domain
    box = meshes.open_box(length, width, height, floor_z=m.floor_z, outlet_x=0.0)
    if test.gate_gap > 0:
        # the metering gate is part of the box mesh: it vibrates with it
        box = meshes.merge(box, meshes.vertical_gate(-test.trough_length, width,
                                                     bottom_z=m.floor_z + test.gate_gap,
                                                     top_z=m.floor_z + height))
    return {
        "box": box if test.gate_length <= 0 else meshes.merge(
            meshes.open_box(length, width, height, floor_z=m.floor_z, outlet_x=0.0),
            # the gate is part of the box mesh: it vibrates with it
            meshes.gate(test.gate_length, width, m.baffle_angle_deg, hinge_x=0.0,
                        hinge_z=m.floor_z + test.gate_hinge_height,
                        wall_top_z=m.floor_z + height)),
        "baffle": meshes.baffle(test.baffle_length, width, m.chute_angle_deg, lip_x=0.0,
                                lip_z=m.floor_z, side_height=test.baffle_side_height),
        "belt": meshes.belt(m.belt_x0, test.belt_length, width),
        "frame": meshes.belt_frame(m.belt_x0, test.belt_length, width, test.skirt_height,
                                   catch_z=m.catch_z,
                                   catch_extent=(d[0] + 0.01, d[1] - 0.01, d[2] + 0.01,
                                                 d[3] - 0.01)),
    }


ZONES = ("feeder", "belt", "left", "spill", "other")


def classify(x, y, z, zones: dict[str, list[float]]) -> np.ndarray:
    """Zone index (into :data:`ZONES`) of each sphere centre, as the deck's regions count them.

    feeder = over the box or on the baffle; belt = above the belt and not feeder; left = past
    the belt end; spill = on the catch floor before the belt end; other = anywhere else
    (airborne, on a skirt top).
    """
    x, y, z = (np.asarray(a, float) for a in (x, y, z))

    def inside(box, px, py, pz):
        return ((px >= box[0]) & (px <= box[1]) & (py >= box[2]) & (py <= box[3])
                & (pz >= box[4]) & (pz <= box[5]))

    p = zones["rbaf_plane"]
    above = (x - p[0]) * p[3] + (y - p[1]) * p[4] + (z - p[2]) * p[5] >= 0
    feeder = inside(zones["rbox"], x, y, z) | (inside(zones["rbaf_block"], x, y, z) & above)
    belt = inside(zones["rbelt"], x, y, z) & ~feeder
    left = inside(zones["rleft"], x, y, z)
    spill = inside(zones["rspill"], x, y, z) & ~feeder
    out = np.full(x.shape, ZONES.index("other"), dtype=np.int64)
    for name, mask in (("spill", spill), ("left", left), ("belt", belt), ("feeder", feeder)):
        out[mask] = ZONES.index(name)
    return out
