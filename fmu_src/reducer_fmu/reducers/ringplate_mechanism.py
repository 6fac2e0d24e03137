"""Double-ring-plate reducer, rigid parts: the internal gear pair's geometry,
the phase difference of the two parallelograms, their dead points and the
two-plane counterweight balance (docs/ringplate.md).

Angles in rad, lengths in m, masses in kg. Crank angle theta: the input
crankshaft's angle, zero when plate 1's eccentrics point along +x (from the
input crank towards the support crank); plate k's eccentrics are at
theta + phase_k on both crankshafts.
"""
from __future__ import annotations

import cmath
import functools
import math
from dataclasses import dataclass

import numpy as np


def inv(alpha: float) -> float:
    """Involute function tan(alpha) - alpha."""
    return math.tan(alpha) - alpha


def inv_inverse(value: float) -> float:
    """The pressure angle whose involute function is ``value`` (Newton)."""
    if not value > 0.0:
        raise ValueError(f"involute function value {value!r} must be > 0")
    a = (3.0 * value) ** (1.0 / 3.0)          # inv a ~ a^3 / 3 for small a
    for _ in range(60):
        step = (inv(a) - value) / math.tan(a) ** 2
        a -= step
        if abs(step) < 1e-15:
            return a
    raise ArithmeticError(f"inv_inverse({value!r}) did not converge")


@dataclass(frozen=True)
class InternalPair:
    """External gear z1 (output) inside internal gear z2 (ring-plate), module
    m, standard pressure angle alpha, profile shifts x1, x2 (ISO 21771, the
    internal gear's shift positive when its teeth get thinner)."""

    z1: int
    z2: int
    m: float
    alpha: float
    x1: float
    x2: float

    @property
    def ratio(self) -> float:
        """Signed ratio w_in / w_out with the ring translating on its crank: -z1/(z2 - z1)."""
        return -self.z1 / (self.z2 - self.z1)

    @property
    def base_radii(self) -> tuple:
        c = 0.5 * self.m * math.cos(self.alpha)
        return c * self.z1, c * self.z2

    @property
    def working_pressure_angle(self) -> float:
        """Zero-backlash working pressure angle: inv a_w = inv a + 2 tan a (x2 - x1)/(z2 - z1)."""
        return inv_inverse(inv(self.alpha) + 2.0 * math.tan(self.alpha) * (self.x2 - self.x1) / (self.z2 - self.z1))

    @property
    def zero_backlash_centre_distance(self) -> float:
        rb1, rb2 = self.base_radii
        return (rb2 - rb1) / math.cos(self.working_pressure_angle)

    def pressure_angle(self, a: float) -> float:
        """Working pressure angle at centre distance ``a``: cos = (r_b2 - r_b1)/a."""
        rb1, rb2 = self.base_radii
        return math.acos((rb2 - rb1) / a)

    def backlash(self, a: float) -> float:
        """Total backlash along the line of action at centre distance ``a``:
        2 (r_b2 - r_b1)(inv a_w - inv a(a)); for an internal pair it grows as
        the centres come closer."""
        rb1, rb2 = self.base_radii
        return 2.0 * (rb2 - rb1) * (inv(self.working_pressure_angle) - inv(self.pressure_angle(a)))


def phase_difference(z2: int, phase_teeth: float) -> float:
    """Phase between the two parallelograms [rad]: 180 deg less ``phase_teeth``
    tooth angles of the internal gear (the source: half a tooth angle,
    180 - 180/z2 = 176.6038 deg for z2 = 53)."""
    return math.pi - phase_teeth * 2.0 * math.pi / z2


def mechanism_jacobian(theta: float, phases, A_in: float, A_s: float) -> np.ndarray:
    """Velocity constraints of the rigid linkage with the input crank held:
    rows the two eccentric pins of each plate (x, y), columns (dX, dY, A_in dgamma)
    per plate and e dtheta_s of the support crank, all per unit e (so the matrix
    is dimensionless). A zero singular value is a mobile mode: the support crank
    and the plates' rotation undetermined (a dead point)."""
    n = len(phases)
    J = np.zeros((4 * n, 3 * n + 1))
    for k, ph in enumerate(phases):
        th = theta + ph
        r, c = 4 * k, 3 * k
        J[r, c] = 1.0                                       # input pin x
        J[r + 1, c + 1], J[r + 1, c + 2] = 1.0, -1.0        # input pin y: dY - A_in dgamma
        J[r + 2, c] = 1.0                                   # support pin x
        J[r + 2, -1] = math.sin(th)
        J[r + 3, c + 1], J[r + 3, c + 2] = 1.0, A_s / A_in  # support pin y
        J[r + 3, -1] = -math.cos(th)
    return J


def dead_point_margin(phases, A_in: float, A_s: float, n: int = 1440) -> tuple:
    """(sigma_min, theta) : the smallest singular value of
    :func:`mechanism_jacobian` over one input revolution and where it falls,
    sampled every 360/n deg and at every plate's own dead points (theta +
    phase_k = 0 or 180 deg), where the minimum lies."""
    return _dead_point_margin(tuple(float(p) for p in phases), float(A_in), float(A_s), int(n))


@functools.lru_cache(maxsize=32)
def _dead_point_margin(phases: tuple, A_in: float, A_s: float, n: int) -> tuple:
    th = list(np.linspace(0.0, 2 * math.pi, n, endpoint=False))
    for ph in phases:
        th += [(-ph) % (2 * math.pi), (math.pi - ph) % (2 * math.pi)]
    J = np.array([mechanism_jacobian(t, phases, A_in, A_s) for t in th])
    s = np.linalg.svd(J, compute_uv=False)[:, -1]
    k = min(range(len(th)), key=lambda i: (float(s[i]), float(th[i])))
    return float(s[k]), float(th[k])


@dataclass(frozen=True)
class Counterweight:
    crank: str        # "input" or "support"
    plane: str        # "I" or "II"
    z: float          # axial position [m]
    mass: float       # [kg]
    radius: float     # [m]
    phase: float      # angle on the crank relative to theta [rad]

    @property
    def moment(self) -> float:
        """Static unbalance m r [kg*m]."""
        return self.mass * self.radius


def counterweights(*, m_plate: float, m_bearing: float, e: float, phases, z_plates, z_I: float, z_II: float,
                   mass: float) -> list:
    """The two-plane balance of each crankshaft (the source's section on
    counterweights): plate k loads each crank with the rotating inertia force
    F_k = (m_plate/2 + m_bearing) e w^2 at theta + phase_k in plane z_k; the
    counterweights in planes I and II cancel their resultant and moment,
    F_I = -sum F_k (z_II - z_k)/(z_II - z_I), F_II = -sum F_k (z_k - z_I)/(z_II - z_I),
    each of the given ``mass`` at radius |F|/(mass w^2). Both crankshafts get the
    same set (they carry the same halves of the plates)."""
    if not z_II > z_I:
        raise ValueError(f"counterweight planes z_I = {z_I!r}, z_II = {z_II!r}: need z_II > z_I")
    if not mass > 0.0:
        raise ValueError(f"counterweight mass = {mass!r} must be > 0")
    F = [(0.5 * m_plate + m_bearing) * e * cmath.exp(1j * ph) for ph in phases]
    L = z_II - z_I
    fI = -sum(f * (z_II - z) / L for f, z in zip(F, z_plates))
    fII = -sum(f * (z - z_I) / L for f, z in zip(F, z_plates))
    out = []
    for crank in ("input", "support"):
        for plane, z, f in (("I", z_I, fI), ("II", z_II, fII)):
            out.append(Counterweight(crank, plane, z, mass, abs(f) / mass, cmath.phase(f)))
    return out
