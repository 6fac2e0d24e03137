"""Component laws (separable, as in Modelica's Rotational library), stated
here and computed by the engine's C core (``csrc/reducer_core.c``, section
"laws"): each function below calls the core's own, so the law documented and
tested here is the one the engine integrates. Units are those of the
element: a torsional element works in rad and N*m, a translational one in m
and N.

Sign convention of a force element: its deflection ``d`` is positive when the
driving side leads; a positive element force ``F`` pushes the driven side
forward and holds the driving side back, i.e. the generalised force on DOF j
is ``-F * dd/dq_j``.
"""
from __future__ import annotations

import ctypes

from .ccore import lib


def curve_force(s, k1, k2, k3, s1, s2) -> float:
    """Three-segment odd stiffness curve (catalogue style) [N*m or N].

    ``s`` is the elastic deflection after backlash; slopes ``k1`` up to ``s1``,
    ``k2`` up to ``s2``, ``k3`` beyond. A linear spring has ``k1 = k2 = k3``.
    """
    return lib().rc_curve_force(s, k1, k2, k3, s1, s2)


def curve_energy(s, k1, k2, k3, s1, s2) -> float:
    """Potential energy of :func:`curve_force`, the integral from 0 to ``s`` [J]."""
    return lib().rc_curve_energy(s, k1, k2, k3, s1, s2)


def curve_slope(s, k1, k2, k3, s1, s2) -> float:
    """Local stiffness dF/ds of :func:`curve_force`."""
    return lib().rc_curve_slope(s, k1, k2, k3, s1, s2)


def dead_zone(d, gap) -> tuple:
    """Backlash / clearance dead zone: elastic deflection of a contact with
    half-gap ``gap`` >= 0, and the contact side (+1, 0 in the gap, -1)."""
    side = ctypes.c_int64()
    return lib().rc_dead_zone(d, gap, ctypes.byref(side)), side.value


def onset(x, width) -> tuple:
    """One flank's elastic deflection when its contact spreads across the face
    over an approach ``width`` > 0, and its slope (the share of the face in
    contact): ``x`` is the approach beyond the hard contact point (``d - gap``
    on the forward flank, ``-d - gap`` on the reverse). With ``u = x +
    width/2`` the approach from first contact,

        s = u^2 / (2 width)   for 0 < u < width,   s = x   beyond,

    so the contact force k s and the stiffness k ds/dx rise continuously from
    first contact and reach the hard law's line at full face contact. This is
    the thin-slice model of a helix slope deviation f_beta = ``width``: the
    separation grows linearly across the face, and the face in contact grows
    with the approach (``reducers/tooth_contact.py``, whose slice model this
    equals). A mesh element's damping acts in proportion to the slope, as its
    stiffness does. ``width`` = 0 is the hard onset ``max(x, 0)``."""
    slope = ctypes.c_double()
    return lib().rc_onset(x, width, ctypes.byref(slope)), slope.value


def onset_energy(x, width, k1, k2=None, k3=None, s1=float("inf"), s2=float("inf")) -> float:
    """Potential energy of :func:`onset`'s flank under :func:`curve_force`
    (its first slope ``k1`` spanning the onset), the integral of the force
    over the approach from first contact [J]."""
    k2 = k1 if k2 is None else k2
    k3 = k2 if k3 is None else k3
    return lib().rc_onset_energy(x, width, k1, k2, k3, s1, s2)


def contact_force(fc, fd, side, has_gap) -> float:
    """Combine spring force ``fc`` and damper force ``fd`` of a contact.

    Without a gap this is a plain spring-damper (``fc + fd``). With a gap it is
    Modelica's ElastoBacklash law: zero in the gap, and in contact the damper
    force is limited to the spring force, so the contact never pulls and the
    force does not jump when contact starts.
    """
    return lib().rc_contact_force(fc, fd, int(side), int(bool(has_gap)))


def loss_factor(force, drive_speed, eta, feps, veps) -> float:
    """Factor on the driving side's reaction for a mesh of efficiency ``eta``.

    Power flows forward when the driving side pushes along its motion
    (``force * drive_speed > 0``): the driving side then supplies ``1/eta`` of
    the transmitted power. Backward it receives ``eta`` of it. The direction is
    regularised by ``tanh(force/feps) * tanh(drive_speed/veps)`` so the law is
    smooth through standstill and load reversal.
    """
    return lib().rc_loss_factor(force, drive_speed, eta, feps, veps)


def friction_force(u, cv, tc, ueps, ts=0.0, us=1.0) -> float:
    """Viscous plus regularised Coulomb friction opposing the speed ``u``, with
    a Stribeck breakaway: ``cv u + (tc + ts exp(-(u/us)^2)) tanh(u/ueps)``.
    Toward standstill (ueps << |u| << us) it tends to the breakaway ``tc + ts``,
    the torque that starts the motion; fast (|u| >> us) to the running
    ``tc + cv |u|`` (Armstrong-Helouvry, Dupont and Canudas de Wit 1994,
    Automatica 30(7) 1083-1138, the exponential Stribeck curve)."""
    return lib().rc_friction_force(u, cv, tc, ueps, ts, us)


def hysteresis_rate(z, rate, fc, sigma) -> float:
    """Dahl's hysteresis: the rate of the hysteresis force ``z`` of an element
    whose deflection changes at ``rate``, ``sigma (rate - |rate| z / fc)``.

    ``z`` saturates at ``+-fc`` in the direction of motion and starts from
    each reversal with stiffness ``sigma``; dz/dd depends on the direction of
    travel only, so the loop is rate-independent (Dahl 1968, The Aerospace
    Corporation TOR-0158(3107-18)-1). Stored energy ``z^2 / (2 sigma)``,
    dissipated power ``z^2 |rate| / fc``. A force element of first slope k
    with ``fc = k w / 2`` has a loop ``w`` wide at zero force; the engine uses
    ``sigma = 10 k`` (csrc/reducer_core.h RC_HYS_SHARPNESS).
    """
    return lib().rc_hysteresis_rate(z, rate, fc, sigma)
