"""Point-mass estimate of vibratory conveying (Sloot & Kruyt 1996 type): one block on a floor that
oscillates sinusoidally along a stroke inclined above horizontal, with rest, slide and flight
phases, plastic landings and Coulomb friction. It gives the conveying speed a machine's
amplitude, frequency and stroke angle should produce, and the regime each condition runs in, to
hold the simulated discharge rate against.

A bed of entangled stalks is not a point mass (it shears, it is throttled), so this is an
estimate of the mechanism's trend and regime, not of the simulated rate itself.
"""

from __future__ import annotations

import dataclasses
import math

#: Throw number Γ_v = A_v ω² / g at which a plastic flight lasts exactly one period (the first
#: flight-time resonance): past it a particle lands in the next cycle.
FIRST_FLIGHT_RESONANCE = math.sqrt(1.0 + math.pi**2)


@dataclasses.dataclass(frozen=True)
class ConveyingEstimate:
    frequency_hz: float
    amplitude_m: float
    stroke_deg: float
    friction: float
    machine_number: float        # Γ = A ω² / g
    throw_number: float          # Γ_v = Γ sin β
    velocity_m_s: float          # mean conveying speed in steady state
    rest_fraction: float         # share of the time sticking to the floor
    slide_fraction: float
    flight_fraction: float

    @property
    def regime(self) -> str:
        if self.throw_number <= 1.0:
            return "rest-slide (no flight)" if self.slide_fraction > 0 else "rest"
        if self.throw_number < FIRST_FLIGHT_RESONANCE:
            return "flight, landing within the cycle"
        return "flight past the first flight-time resonance"

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "regime": self.regime}


def conveying_estimate(frequency_hz: float, amplitude_m: float, stroke_deg: float,
                       friction: float, *, gravity: float = 9.81, steps_per_cycle: int = 1000,
                       cycles: int = 30, settle_cycles: int = 15) -> ConveyingEstimate:
    """Steady mean speed of a point mass on a horizontal floor vibrating along the stroke.

    ``amplitude_m`` is along the stroke (its horizontal / vertical parts are A cos β, A sin β).
    Explicit integration at ``steps_per_cycle``; the mean is taken over ``cycles`` after
    ``settle_cycles`` of transient.
    """
    if frequency_hz <= 0 or amplitude_m <= 0 or friction < 0 or not 0 <= stroke_deg <= 90:
        raise ValueError("frequency and amplitude must be > 0, friction >= 0, stroke in 0..90 deg")
    omega = 2 * math.pi * frequency_hz
    beta = math.radians(stroke_deg)
    ah, av = amplitude_m * math.cos(beta), amplitude_m * math.sin(beta)
    dt = 1.0 / (frequency_hz * steps_per_cycle)
    total = steps_per_cycle * (settle_cycles + cycles)
    start = steps_per_cycle * settle_cycles
    x = vx = 0.0
    z = vz = 0.0
    contact, stick = True, True
    x0 = 0.0
    counts = {"rest": 0, "slide": 0, "flight": 0}
    for i in range(total):
        t1 = (i + 1) * dt
        s1, c1 = math.sin(omega * t1), math.cos(omega * t1)
        vxp1, vzp1 = ah * omega * c1, av * omega * c1
        t_mid = (i + 0.5) * dt
        s_mid = math.sin(omega * t_mid)
        axp, azp = -ah * omega**2 * s_mid, -av * omega**2 * s_mid
        if contact:
            normal = gravity + azp          # normal force per unit mass
            if normal <= 0.0:
                contact = stick = False      # take-off: keeps the floor's velocity
        if contact:
            if stick and abs(axp) > friction * normal:
                stick = False
            if stick:
                vx = vxp1
            else:
                rel = vx - floor_velocity_x(ah, omega, t_mid)
                direction = -math.copysign(1.0, rel) if rel != 0.0 else math.copysign(1.0, axp)
                vx_new = vx + direction * friction * normal * dt
                if (vx_new - vxp1) * direction >= 0.0 and abs(axp) <= friction * normal:
                    vx, stick = vxp1, True   # caught up with the floor: sticks again
                else:
                    vx = vx_new
            vz, z = vzp1, av * s1
        else:
            z += vz * dt - 0.5 * gravity * dt * dt   # exact ballistic step
            vz -= gravity * dt
            if z <= av * s1:                 # plastic landing: normal velocity lost
                z, vz, contact = av * s1, vzp1, True
        x += vx * dt
        if i == start - 1:
            x0 = x
        if i >= start:
            counts["flight" if not contact else "rest" if stick else "slide"] += 1
    n = total - start
    gamma = amplitude_m * omega**2 / gravity
    return ConveyingEstimate(frequency_hz, amplitude_m, stroke_deg, friction, gamma,
                             gamma * math.sin(beta), (x - x0) / (n * dt),
                             counts["rest"] / n, counts["slide"] / n, counts["flight"] / n)


def floor_velocity_x(ah: float, omega: float, t: float) -> float:
    """Horizontal floor velocity at time t."""
    return ah * omega * math.cos(omega * t)
