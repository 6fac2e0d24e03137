"""Shared stepping code of the integrators: status codes, step clipping,
law-branch switches (event location on the step's interpolant), dense
output, and the step loop of the embedded pairs (DOPRI5 and ROS2; Radau IIA
has its own loop in radau.py around the same helpers).

Error control: after each trial step of size h the embedded 4th-order
solution gives an error estimate per component; the step is accepted when
the RMS of ``err_i / sc_i`` is <= 1, with

    sc_i = tol * pos_scale_i                       (coordinates)
    sc_i = tol * vel_scale_i                       (velocities)

``pos_scale`` is the elastic deflection scale each DOF sees (from the model),
``vel_scale = pos_scale * omega_max`` the speed of a vibration of that size at
the highest natural frequency. So ``tol`` is a relative tolerance on
deflections and their rates, which is what transmission error, mesh forces and
contact detection depend on. Absolute angles and speeds (which grow large in a
running reducer) are deliberately *not* in the scale: a relative tolerance on a
100 rad/s shaft speed would allow deflection-rate errors far above the
vibration being resolved.
The work accumulators ride along without error control. Steps are limited to
``h_max`` (a fraction of the period of the fastest mode) so that no contact
or mesh event is stepped over, and are clipped to end exactly at ``t1``.
"""
from __future__ import annotations

import math

import numpy as np

from . import dopri5, ros2
from ._jit import njit
from .kernel import EL_REGION, internal_forces, regions, rhs
from .packing import unpack

from .codes import NONFINITE, OK, STATUS_TEXT, STEP_UNDERFLOW, TOO_MANY_STEPS  # noqa: F401


@njit
def clip_step(t, t1, h, h_max):
    """(proposal, step, last, code) for the next trial step: the proposal
    limited to h_max, the step clipped to end exactly at t1. code 1: the
    remaining interval is below 1e-14 s (done); 2: the step underflowed."""
    h_prop = min(h, h_max)
    h = h_prop
    last = False
    if t + h >= t1 - 1e-15 * max(1.0, abs(t1)):
        h = t1 - t
        last = True
    code = 0
    if h < 1e-14:
        code = 1 if last else 2
    return h_prop, h, last, code


@njit
def changed_elements(el_out, reg0, reg1, changed_els):
    """Branches ``reg1`` of every element from ``el_out``; the elements whose
    branch differs from ``reg0`` go to ``changed_els``. Returns their count."""
    k = 0
    for e in range(reg0.shape[0]):
        reg1[e] = int(el_out[e, EL_REGION])
        if reg1[e] != reg0[e]:
            changed_els[k] = e
            k += 1
    return k


@njit
def colloc_weights(th):
    """Weights of the Radau IIA stages in the collocation polynomial at
    fraction ``th`` of the step (Lagrange basis on 0, c1, c2, 1; the node 0
    carries y0 itself): y(th) = y0 + l1 Z1 + l2 Z2 + l3 Z3."""
    c1 = (4.0 - math.sqrt(6.0)) / 10.0
    c2 = (4.0 + math.sqrt(6.0)) / 10.0
    l1 = th * (th - c2) * (th - 1.0) / (c1 * (c1 - c2) * (c1 - 1.0))
    l2 = th * (th - c1) * (th - 1.0) / (c2 * (c2 - c1) * (c2 - 1.0))
    l3 = th * (th - c1) * (th - c2) / ((1.0 - c1) * (1.0 - c2))
    return l1, l2, l3


@njit
def interpolate(kind, th, h, a0, a1, a2, a3, out, k_end):
    """The step's interpolant at fraction ``th``, first ``k_end`` components.
    kind 0: cubic Hermite (a0 = y0, a1 = f(y0), a2 = y1, a3 = f(y1));
    kind 1: Radau collocation polynomial (a0 = y0, a1..a3 = stage increments
    Z1..Z3 at c = (4 - sqrt 6)/10, (4 + sqrt 6)/10, 1)."""
    if kind == 0:
        h00 = (1 + 2 * th) * (1 - th) ** 2
        h10 = th * (1 - th) ** 2
        h01 = th * th * (3 - 2 * th)
        h11 = th * th * (th - 1)
        for i in range(k_end):
            out[i] = h00 * a0[i] + h10 * h * a1[i] + h01 * a2[i] + h11 * h * a3[i]
        return
    l1, l2, l3 = colloc_weights(th)
    for i in range(k_end):
        out[i] = a0[i] + l1 * a1[i] + l2 * a2[i] + l3 * a3[i]


@njit
def locate_switch(A, kind, h, a0, a1, a2, a3, reg0, changed_els, n_changed, yh, reg1, Qs, els):
    """Fraction of the step at which the first of the ``changed_els`` leaves
    its branch ``reg0``, by bisection on the step's interpolant (only the
    switching elements are evaluated), to 1e-12 of the step: the redone step's
    own interpolant then still puts the switch inside it, so the next step
    starts on the new branch (with an implicit method: with its Jacobian)."""
    n = A.mass.shape[0]
    lo, hi = 0.0, 1.0
    while hi - lo > 1e-12:
        th = 0.5 * (lo + hi)
        interpolate(kind, th, h, a0, a1, a2, a3, yh, 2 * n)
        regions(A, yh, changed_els, n_changed, reg1, Qs, els)
        same = True
        for k in range(n_changed):
            e = changed_els[k]
            if reg1[e] != reg0[e]:
                same = False
        if same:
            lo = th
        else:
            hi = th
    return hi


@njit
def advance(A, y, u, t0, t1, tol, h, h_max, max_steps, Q, el_out):
    """Integrate ``y`` in place from ``t0`` to ``t1`` with external forces ``u``.

    ``h`` is the proposed first step (<= 0: pick one from ``h_max``).
    ``Q`` [n] and ``el_out`` [n_el, N_EL_OUT] receive the generalised forces
    and element quantities at the final state.
    Returns ``(status, t_reached, h_next, n_accepted, n_rejected)``; on any
    status other than OK, ``y`` holds the last accepted state at ``t_reached``.
    """
    n = A.mass.shape[0]
    m = y.shape[0]
    nc = 2 * n  # error-controlled components
    ne = A.el_eta.shape[0]
    stiff = A.lin_K.shape[0] > 0      # the model was compiled for ROS2 instead of DOPRI5
    expo = 0.5 if stiff else 0.2      # error estimate of order 1 (ROS2) or 4 (DOPRI5)
    L = np.zeros((n, n))
    Kc = np.zeros((n, n))
    wscr = np.empty(n)
    work = np.empty((10, m))
    k1, k2, k3, k4, k5, k6, k7, yt, yn, yh = (work[0], work[1], work[2], work[3], work[4],
                                              work[5], work[6], work[7], work[8], work[9])
    regs = np.empty((2, ne), dtype=np.int64)
    changed_els = np.empty(ne, dtype=np.int64)
    Qs = np.empty(n)                  # scratch for event location
    els = np.empty((ne, el_out.shape[1]))
    reg0, reg1 = regs[0], regs[1]
    retry_event = False
    h_resume = 0.0
    fresh = True      # Q and el_out describe the current y (last rhs was at y)
    if h <= 0.0:
        h = 0.1 * h_max
    t = t0
    acc = 0
    rej = 0
    h_next = h
    rhs(A, y, u, k1, Q, el_out)
    el_out0 = el_out.copy()
    for e in range(ne):
        reg0[e] = int(el_out[e, EL_REGION])
    while t < t1:
        if acc + rej >= max_steps:
            return TOO_MANY_STEPS, t, h_next, acc, rej
        h_prop, h, last, code = clip_step(t, t1, h, h_max)
        if code == 1:
            t = t1
            break
        if code == 2:
            return STEP_UNDERFLOW, t, h, acc, rej
        if stiff:
            ros2.trial(A, y, u, h, k1, k2, k3, k4, k6, k7, yt, yn, Q, el_out, el_out0, L, Kc, wscr)
        else:
            dopri5.trial(A, y, u, h, k1, k2, k3, k4, k5, k6, k7, yt, yn, Q, el_out, nc)
        err = 0.0
        finite = True
        for i in range(nc):
            ei = k6[i]           # both trials leave the embedded error estimate here
            if i < n:
                sc = tol * A.pos_scale[i]
            else:
                sc = tol * A.vel_scale[i - n]
            r = ei / sc
            err += r * r
            if not math.isfinite(yn[i]):
                finite = False
        err = math.sqrt(err / nc)
        if not finite or not math.isfinite(err):
            # a non-finite trial is treated as a failed step; a finite state
            # that cannot be advanced at any step size has diverged
            if h < 1e-12:
                return NONFINITE, t, h, acc, rej
            h *= 0.1
            rej += 1
            fresh = False
            continue
        if err <= 1.0:
            # stop exactly where an element's law changes branch (contact,
            # separation, damper limit, curve break): locate the switch on the
            # cubic Hermite interpolant of the step and redo the step up to it
            n_changed = changed_elements(el_out, reg0, reg1, changed_els)   # rhs(yn) set el_out
            if n_changed > 0:
                hi = locate_switch(A, 0, h, y, k1, yn, k7, reg0, changed_els, n_changed, yh, reg1, Qs, els)
                # a switch within 1e-12 s of either end counts as located
                if hi * h > 1e-12 and (1.0 - hi) * h > 1e-12:
                    if not retry_event:
                        h_resume = h_prop
                    retry_event = True
                    last = False
                    # redo the step up to the switch (restarting a stiff model
                    # from the interpolant instead was tried: the interpolated
                    # state is off the slow manifold and the kicked fast modes
                    # cost more steps than the redo)
                    h = hi * h
                    rej += 1
                    fresh = False
                    continue
        if err <= 1.0:
            t = t1 if last else t + h
            for i in range(m):
                y[i] = yn[i]
                k1[i] = k7[i]
            acc += 1
            fresh = True
            for e in range(ne):
                reg0[e] = int(el_out[e, EL_REGION])
            if stiff:
                el_out0[:, :] = el_out
            fac = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** -expo))
            if retry_event:
                # after stopping at a switch, resume with the step proposed before it
                retry_event = False
                h = h_resume
                h_next = h
                if last:
                    break
                continue
            if last:
                # a step clipped to the interval end keeps the unclipped proposal
                h_next = max(h_prop, h * fac)
                break
            h = h * fac
            h_next = h
        else:
            h = h * max(0.2, 0.9 * err ** -expo)
            retry_event = False
            rej += 1
            fresh = False
    # Q and el_out must describe the final state; the last evaluation may
    # have been a rejected trial
    if not fresh:
        internal_forces(A, y, Q, el_out)
    return OK, t, h_next, acc, rej


@njit
def advance_packed(F, I, y, u, t0, t1, tol, h, h_max, max_steps, Q, el_out):
    """:func:`advance` on a model given as packed buffers (see packing.py).
    On any status other than OK, ``Q``/``el_out`` are refreshed to describe
    the kept state (the last evaluation may have been a failed trial)."""
    A = unpack(F, I)
    res = advance(A, y, u, t0, t1, tol, h, h_max, max_steps, Q, el_out)
    if res[0] != OK:
        internal_forces(A, y, Q, el_out)
    return res
