"""Component laws, each a small compiled function (separable, as in Modelica's
Rotational library). Units are those of the element: a torsional element works
in rad and N*m, a translational one in m and N.

Sign convention of a force element: its deflection ``d`` is positive when the
driving side leads; a positive element force ``F`` pushes the driven side
forward and holds the driving side back, i.e. the generalised force on DOF j
is ``-F * dd/dq_j``.
"""
from __future__ import annotations

import math

from ._jit import njit


@njit
def curve_force(s, k1, k2, k3, s1, s2):
    """Three-segment odd stiffness curve (catalogue style) [N*m or N].

    ``s`` is the elastic deflection after backlash; slopes ``k1`` up to ``s1``,
    ``k2`` up to ``s2``, ``k3`` beyond. A linear spring has ``k1 = k2 = k3``.
    """
    a = abs(s)
    if a <= s1:
        f = k1 * a
    elif a <= s2:
        f = k1 * s1 + k2 * (a - s1)
    else:
        f = k1 * s1 + k2 * (s2 - s1) + k3 * (a - s2)
    return f if s >= 0.0 else -f


@njit
def curve_energy(s, k1, k2, k3, s1, s2):
    """Potential energy of :func:`curve_force`, the integral from 0 to ``s`` [J]."""
    a = abs(s)
    if a <= s1:
        return 0.5 * k1 * a * a
    e1 = 0.5 * k1 * s1 * s1
    f1 = k1 * s1
    if a <= s2:
        x = a - s1
        return e1 + f1 * x + 0.5 * k2 * x * x
    x2 = s2 - s1
    e2 = e1 + f1 * x2 + 0.5 * k2 * x2 * x2
    f2 = f1 + k2 * x2
    x = a - s2
    return e2 + f2 * x + 0.5 * k3 * x * x


@njit
def curve_slope(s, k1, k2, k3, s1, s2):
    """Local stiffness dF/ds of :func:`curve_force`."""
    a = abs(s)
    if a <= s1:
        return k1
    if a <= s2:
        return k2
    return k3


@njit
def dead_zone(d, gap):
    """Backlash / clearance dead zone: elastic deflection of a contact with
    half-gap ``gap`` >= 0, and the contact side (+1, 0 in the gap, -1)."""
    if d > gap:
        return d - gap, 1
    if d < -gap:
        return d + gap, -1
    return 0.0, 0


@njit
def contact_force(fc, fd, side, has_gap):
    """Combine spring force ``fc`` and damper force ``fd`` of a contact.

    Without a gap this is a plain spring-damper (``fc + fd``). With a gap it is
    Modelica's ElastoBacklash law: zero in the gap, and in contact the damper
    force is limited to the spring force, so the contact never pulls and the
    force does not jump when contact starts.
    """
    if not has_gap:
        return fc + fd
    if side > 0:
        if fc + fd <= 0.0:
            return 0.0
        return fc + min(fc, fd)
    if side < 0:
        if fc + fd >= 0.0:
            return 0.0
        return fc + max(fc, fd)
    return 0.0


@njit
def loss_factor(force, drive_speed, eta, feps, veps):
    """Factor on the driving side's reaction for a mesh of efficiency ``eta``.

    Power flows forward when the driving side pushes along its motion
    (``force * drive_speed > 0``): the driving side then supplies ``1/eta`` of
    the transmitted power. Backward it receives ``eta`` of it. The direction is
    regularised by ``tanh(force/feps) * tanh(drive_speed/veps)`` so the law is
    smooth through standstill and load reversal.
    """
    if eta == 1.0:
        return 1.0
    sigma = math.tanh(force / feps) * math.tanh(drive_speed / veps)
    inv = 1.0 / eta
    return 0.5 * (inv + eta) + 0.5 * sigma * (inv - eta)


@njit
def friction_force(u, cv, tc, ueps):
    """Viscous plus regularised Coulomb friction opposing the speed ``u``."""
    return cv * u + tc * math.tanh(u / ueps)
