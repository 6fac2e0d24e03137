"""Radau IIA (order 5, 3 stages, L-stable) for stiff models, compiled with the RHS.

Hairer & Wanner's RADAU5 scheme (Solving ODEs II, IV.8) specialised to the
engine's first-order form y = (q, v, W) with v' = M_ff^-1 (Q + u)_f:

* the collocation system is solved by simplified Newton iterations in the
  eigenbasis of A^-1 (one real and one complex linear system per iteration);
* the Jacobian is the engine's elastic one at the step start, as for ROS2
  (ros2.py): every element's current stiffness K and the linear damping
  C, so ``(lambda I - J) z = r`` reduces to the n x n system
  ``(lambda^2 M + lambda C + K) z_q = M r_v + (lambda M + C) r_q`` (free DOFs,
  prescribed DOFs' coupling on the right), with ``z_v = lambda z_q - r_q``;
* error estimate: RADAU5's embedded order-3 solution filtered by
  (u1/h I - J)^-1, which is L-stable (its stiff residue is damped, not
  reported), with the deflection/velocity scales of stepping.py;
* law-branch switches (contact, damper branch, curve segment) are located on
  the collocation polynomial and the step is redone up to the switch, as in
  stepping.py.

Same return values as :func:`stepping.advance`; the arrays carried from one
call to the next are a :class:`RadauWork`.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ._jit import njit
from .stepping import (NONFINITE, OK, STEP_UNDERFLOW, TOO_MANY_STEPS, changed_elements,
                         clip_step, colloc_weights, interpolate, locate_switch)
from .kernel import EL_REGION, elastic_stiffness, internal_forces, rhs
from .packing import unpack


from .radau_tableau import (ALPHA, BETA, C1, C2, DD1, DD2, DD3, T11, T12, T13, T21, T22,  # noqa: F401
                            T23, T31, T32, T33, TI11, TI12, TI13, TI21, TI22, TI23, TI31, TI32,
                            TI33, U1)
NEWTON_MAX = 7
THETA_JAC = 0.1    # RADAU5's THET: recompute the Jacobian when Newton contracts slower


@njit
def _lu(S, piv):
    """In-place LU with partial pivoting (real or complex)."""
    n = S.shape[0]
    for k in range(n):
        p = k
        big = abs(S[k, k])
        for i in range(k + 1, n):
            if abs(S[i, k]) > big:
                big = abs(S[i, k])
                p = i
        piv[k] = p
        if p != k:
            for j in range(n):
                tmp = S[k, j]
                S[k, j] = S[p, j]
                S[p, j] = tmp
        d = S[k, k]
        if d == 0:
            continue
        for i in range(k + 1, n):
            S[i, k] = S[i, k] / d
            f = S[i, k]
            if f != 0:
                for j in range(k + 1, n):
                    S[i, j] -= f * S[k, j]


@njit
def _lu_solve(S, piv, b):
    n = S.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= S[i, k] * b[k]
        b[i] = acc
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for k in range(i + 1, n):
            acc -= S[i, k] * b[k]
        b[i] = acc / S[i, i]


@njit
def _assemble(A, lam, K, S, free_idx):
    """S = lam^2 M_ff + lam C_ff + K_ff (free DOFs, compressed)."""
    coupled = A.mfull.shape[0] > 0
    nf = free_idx.shape[0]
    for a in range(nf):
        i = free_idx[a]
        for b in range(nf):
            j = free_idx[b]
            mij = A.mfull[i, j] if coupled else (A.mass[i] if i == j else 0.0)
            S[a, b] = lam * lam * mij + lam * A.lin_C[i, j] + K[i, j]


@njit
def _solve(A, lam, S, piv, K, r, z, rhs_f, free_idx, n, m):
    """z = (lam I - J)^-1 r for the engine's Jacobian (S = factored
    lam^2 M + lam C + K over the free DOFs). ``rhs_f`` is scratch [nf]."""
    coupled = A.mfull.shape[0] > 0
    for i in range(n):
        if A.prescribed[i]:
            z[n + i] = r[n + i] / lam
            z[i] = (r[i] + z[n + i]) / lam
    for i in range(2 * n, m):
        z[i] = r[i] / lam
    nf = free_idx.shape[0]
    for a in range(nf):
        i = free_idx[a]
        acc = 0.0 * lam
        for j in range(n):
            if A.prescribed[j]:
                acc -= K[i, j] * z[j] + A.lin_C[i, j] * z[n + j]
            else:
                mij = A.mfull[i, j] if coupled else (A.mass[i] if i == j else 0.0)
                acc += mij * (r[n + j] + lam * r[j]) + A.lin_C[i, j] * r[j]
        rhs_f[a] = acc
    _lu_solve(S, piv, rhs_f)
    for a in range(nf):
        i = free_idx[a]
        z[i] = rhs_f[a]
        z[n + i] = lam * rhs_f[a] - r[i]


@njit
def _rms(e, sc, nc):
    acc = 0.0
    for i in range(nc):
        a = e[i] / sc[i]
        acc += a * a
    return max(math.sqrt(acc / nc), 1e-10)


class RadauWork(NamedTuple):
    """What :func:`advance` carries from one call to the next; valid while the
    state continues from the previous call's end (t0 equal to its end time and
    the laws on the branches the Jacobian was taken for), else rebuilt."""

    Kc: np.ndarray       # [n, n] elastic Jacobian
    S1: np.ndarray       # [nf, nf] real factorisation (u1/h M + C + h/u1 K, LU in place)
    S2: np.ndarray       # [nf, nf] complex factorisation
    p1: np.ndarray       # pivots of S1
    p2: np.ndarray       # pivots of S2
    Zp: np.ndarray       # [3, m] the last accepted step's stage increments
    kreg: np.ndarray     # [n_el] law branches the Jacobian was taken on
    carry: np.ndarray    # [8] scalars, indexed by the CARRY_* constants
    y_end: np.ndarray    # [m] the state the last call ended with
    u_end: np.ndarray    # [n] the inputs it ran with


CARRY_VALID, CARRY_H_FACT, CARRY_SMOOTH, CARRY_H_PREV, CARRY_T, CARRY_FACCON = range(6)


@njit
def advance(A, y, u, t0, t1, tol, h, h_max, max_steps, Q, el_out, ws):
    """Integrate ``y`` from ``t0`` to ``t1`` (as :func:`stepping.advance`) with
    the carried workspace ``ws`` (:class:`RadauWork`)."""
    Kc, S1, S2, p1, p2, Zp, kreg, meta, y_end, u_end = ws
    n = A.mass.shape[0]
    m = y.shape[0]
    nc = 2 * n
    ne = A.el_eta.shape[0]
    nf = 0
    for i in range(n):
        if not A.prescribed[i]:
            nf += 1
    free_idx = np.empty(nf, dtype=np.int64)
    k = 0
    for i in range(n):
        if not A.prescribed[i]:
            free_idx[k] = i
            k += 1
    b1 = np.zeros(nf)
    b2 = np.zeros(nf, dtype=np.complex128)
    work = np.zeros((16, m))
    f0, P1, P2, P3, W1, W2, W3, F1, F2, F3, yt, r1, d1, yn, yh, ev = (
        work[0], work[1], work[2], work[3], work[4], work[5], work[6], work[7], work[8], work[9],
        work[10], work[11], work[12], work[13], work[14], work[15])
    Z1, Z2, Z3 = Zp[0], Zp[1], Zp[2]   # P1..P3: scratch for the extrapolated start
    # a master's communication points k*H and the sum of its steps differ in
    # the last bits: the state continues if t0 is the last end to rounding
    continues = meta[CARRY_VALID] == 1.0 and abs(t0 - meta[CARRY_T]) <= 1e-12 * max(1.0, abs(t0))
    meta[CARRY_VALID] = 0.0         # valid again only after a successful call
    # Z1..Z3: the last accepted step's stages, a good Newton start if the
    # solution continues smoothly: same state, same inputs (a co-simulation
    # master changes the inputs, or moves the state, at every call: the
    # extrapolated start is then off and the tangent start is better)
    same = True
    for i in range(m):
        if y[i] != y_end[i]:
            same = False
            break
    for i in range(n):
        if u[i] != u_end[i]:
            same = False
            break
    have_prev = continues and same and meta[CARRY_SMOOTH] == 1.0
    h_prev = meta[CARRY_H_PREV]
    rc = np.zeros(m, dtype=np.complex128)
    dc = np.zeros(m, dtype=np.complex128)
    sc = np.empty(m)
    for i in range(m):
        if i < n:
            sc[i] = tol * A.pos_scale[i]
        elif i < 2 * n:
            sc[i] = tol * A.vel_scale[i - n]
        else:
            sc[i] = math.inf
    regs = np.empty((2, ne), dtype=np.int64)
    reg0, reg1 = regs[0], regs[1]
    changed_els = np.empty(ne, dtype=np.int64)
    Qs = np.empty(n)
    els = np.empty((ne, el_out.shape[1]))
    el_out0 = el_out.copy()
    eps = 2.2e-16
    w_top = 1.0
    for i in range(n):
        if not A.prescribed[i] and A.pos_scale[i] > 0.0:
            w_top = max(w_top, A.vel_scale[i] / A.pos_scale[i])
    h_restart = 0.5 / w_top
    jac_switched = False   # the Jacobian was just re-taken past a switch at the step start
    rtoll = 0.1 * tol ** (2.0 / 3.0)      # RADAU5: rtol is mapped so that err ~ tol
    fnewt = max(10.0 * eps / rtoll, min(0.03, math.sqrt(rtoll)))
    if h <= 0.0:
        h = 0.1 * h_max
    t = t0
    acc = 0
    rej = 0
    h_next = h
    retry_event = False
    h_resume = 0.0
    fresh = True
    rhs(A, y, u, f0, Q, el_out)
    el_out0[:, :] = el_out
    same_branches = True
    for e in range(ne):
        reg0[e] = int(el_out[e, EL_REGION])
        if reg0[e] != kreg[e]:
            same_branches = False
    if continues and same_branches:
        h_fact = meta[CARRY_H_FACT]   # step size the factorisations belong to
        faccon = meta[CARRY_FACCON]
    else:
        elastic_stiffness(A, y, el_out0, Kc)
        kreg[:] = reg0
        h_fact = -1.0
        faccon = 1.0
    while t < t1:
        if acc + rej >= max_steps:
            return TOO_MANY_STEPS, t, h_next, acc, rej
        h_prop, h, last, code = clip_step(t, t1, h, h_max)
        if code == 1:
            t = t1
            break
        if code == 2:
            return STEP_UNDERFLOW, t, h, acc, rej
        if abs(h - h_fact) > 1e-6 * h:
            _assemble(A, U1 / h, Kc, S1, free_idx)
            _lu(S1, p1)
            _assemble(A, complex(ALPHA, -BETA) / h, Kc, S2, free_idx)
            _lu(S2, p2)
            h_fact = h
        # simplified Newton on the collocation system, in the eigenbasis of A^-1,
        # started from the previous step's collocation polynomial (extrapolated)
        # when that step was smooth
        if have_prev:
            q = h / h_prev
            for j in range(3):
                # the old polynomial at 1 + c_j q, minus its end value y0 = y_old + Z3
                l1, l2, l3 = colloc_weights(1.0 + (C1 if j == 0 else (C2 if j == 1 else 1.0)) * q)
                row = P1 if j == 0 else (P2 if j == 1 else P3)
                for i in range(m):
                    row[i] = l1 * Z1[i] + l2 * Z2[i] + (l3 - 1.0) * Z3[i]
            Z1[:] = P1
            Z2[:] = P2
            Z3[:] = P3
        else:
            # no smooth history: start from the tangent, Z_i = c_i h f(y0)
            for i in range(m):
                Z1[i] = C1 * h * f0[i]
                Z2[i] = C2 * h * f0[i]
                Z3[i] = h * f0[i]
        for i in range(m):
            W1[i] = TI11 * Z1[i] + TI12 * Z2[i] + TI13 * Z3[i]
            W2[i] = TI21 * Z1[i] + TI22 * Z2[i] + TI23 * Z3[i]
            W3[i] = TI31 * Z1[i] + TI32 * Z2[i] + TI33 * Z3[i]
        faccon = max(faccon, eps) ** 0.8
        theta = 0.0          # one-iteration convergence counts as fast
        dynold = 1.0
        thqold = 1.0
        converged = False
        newt = 0
        lam1 = U1 / h_fact        # the factorised matrices' shifts (h may differ by rounding)
        lam2 = complex(ALPHA, -BETA) / h_fact
        while newt < NEWTON_MAX:
            for i in range(m):
                yt[i] = y[i] + Z1[i]
            rhs(A, yt, u, F1, Q, el_out)
            for i in range(m):
                yt[i] = y[i] + Z2[i]
            rhs(A, yt, u, F2, Q, el_out)
            for i in range(m):
                yt[i] = y[i] + Z3[i]
            rhs(A, yt, u, F3, Q, el_out)
            for i in range(m):
                g1 = TI11 * F1[i] + TI12 * F2[i] + TI13 * F3[i]
                g2 = TI21 * F1[i] + TI22 * F2[i] + TI23 * F3[i]
                g3 = TI31 * F1[i] + TI32 * F2[i] + TI33 * F3[i]
                r1[i] = g1 - U1 / h * W1[i]
                rc[i] = complex(g2 - (ALPHA * W2[i] + BETA * W3[i]) / h,
                                g3 - (-BETA * W2[i] + ALPHA * W3[i]) / h)
            _solve(A, lam1, S1, p1, Kc, r1, d1, b1, free_idx, n, m)
            _solve(A, lam2, S2, p2, Kc, rc, dc, b2, free_idx, n, m)
            dyno = 0.0
            finite = True
            for i in range(nc):
                a1 = d1[i] / sc[i]
                a2 = dc[i].real / sc[i]
                a3 = dc[i].imag / sc[i]
                dyno += a1 * a1 + a2 * a2 + a3 * a3
                if not (math.isfinite(d1[i]) and math.isfinite(dc[i].real) and math.isfinite(dc[i].imag)):
                    finite = False
            dyno = math.sqrt(dyno / (3 * nc))
            if not finite:
                break
            if newt >= 1:
                thq = dyno / dynold
                theta = thq if newt == 1 else math.sqrt(thq * thqold)
                thqold = thq
                if theta < 0.99:
                    faccon = theta / (1.0 - theta)
                    dyth = faccon * dyno * theta ** (NEWTON_MAX - 1 - newt) / fnewt
                    if dyth >= 1.0:   # will not converge in time: shorter step
                        break
                else:       # diverging
                    break
            dynold = max(dyno, eps)
            for i in range(m):
                W1[i] += d1[i]
                W2[i] += dc[i].real
                W3[i] += dc[i].imag
                Z1[i] = T11 * W1[i] + T12 * W2[i] + T13 * W3[i]
                Z2[i] = T21 * W1[i] + T22 * W2[i] + T23 * W3[i]
                Z3[i] = T31 * W1[i] + T32 * W2[i] + T33 * W3[i]
            newt += 1
            if faccon * dyno <= fnewt:
                converged = True
                break
        if not converged:
            have_prev = False
            if h < 1e-12:
                return NONFINITE, t, h, acc, rej
            h *= 0.5
            faccon = 1.0
            rej += 1
            retry_event = False
            fresh = False
            continue
        # error estimate (RADAU5's ESTRAD): (u1/h I - J)^-1 (f(y0) + (dd . Z)/h)
        for i in range(m):
            r1[i] = f0[i] + (DD1 * Z1[i] + DD2 * Z2[i] + DD3 * Z3[i]) / h
        _solve(A, lam1, S1, p1, Kc, r1, ev, b1, free_idx, n, m)
        err = _rms(ev, sc, nc)
        for i in range(m):
            yn[i] = y[i] + Z3[i]
        if err >= 1.0 and (acc == 0 or rej > 0):
            # RADAU5's second estimate for the first/after-rejection step:
            # one more filtering pass with f at y0 + err
            for i in range(m):
                yt[i] = y[i] + ev[i]
            rhs(A, yt, u, F1, Q, el_out)
            for i in range(m):
                r1[i] = F1[i] + (DD1 * Z1[i] + DD2 * Z2[i] + DD3 * Z3[i]) / h
            _solve(A, lam1, S1, p1, Kc, r1, ev, b1, free_idx, n, m)
            err = _rms(ev, sc, nc)
        fac = min(0.9, 0.9 * (2 * NEWTON_MAX + 1) / (2 * NEWTON_MAX + newt))
        if not (err < 1.0):
            have_prev = False
            h = h * max(0.2, fac * err ** -0.25)
            rej += 1
            retry_event = False
            fresh = False
            continue
        rhs(A, yn, u, F1, Q, el_out)       # f at the new point: next f0, laws' branches
        n_changed = changed_elements(el_out, reg0, reg1, changed_els)
        if n_changed > 0:
            hi = locate_switch(A, 1, h, y, Z1, Z2, Z3, reg0, changed_els, n_changed, yh, reg1, Qs, els)
            if hi * h > 1e-12 and (1.0 - hi) * h > 1e-12:
                if not retry_event:
                    h_resume = h_prop
                retry_event = True
                have_prev = False
                h = hi * h
                rej += 1
                fresh = False
                continue
            if hi * h <= 1e-12 and not jac_switched:
                # the switch is at the very start (the previous step ended a
                # hair before it): this whole step ran on the new branch with
                # the old branch's Jacobian, which Newton's first-iteration
                # test cannot see. Take the branch and Jacobian just past the
                # switch and redo the step.
                interpolate(1, hi, h, y, Z1, Z2, Z3, yh, 2 * n)
                for i in range(2 * n, m):
                    yh[i] = y[i]
                internal_forces(A, yh, Qs, els)
                for e in range(ne):
                    reg0[e] = int(els[e, EL_REGION])
                elastic_stiffness(A, yh, els, Kc)
                kreg[:] = reg0
                h_fact = -1.0
                faccon = 1.0
                have_prev = False
                jac_switched = True
                rej += 1
                fresh = False
                continue
        jac_switched = False
        # accept
        have_prev = n_changed == 0
        h_prev = h
        t = t1 if last else t + h
        for i in range(m):
            y[i] = yn[i]
            f0[i] = F1[i]
        acc += 1
        fresh = True
        for e in range(ne):
            reg0[e] = int(el_out[e, EL_REGION])
        el_out0[:, :] = el_out
        if n_changed > 0 or theta > THETA_JAC:
            # a contact/branch change or slow Newton convergence: new Jacobian
            # (a stale one only slows Newton; the solution is the collocation one)
            elastic_stiffness(A, y, el_out0, Kc)
            kreg[:] = reg0
            h_fact = -1.0
            if n_changed > 0:
                faccon = 1.0      # new branch: no first-iteration convergence on old contraction
        hnew = h * min(5.0, max(0.2, fac * err ** -0.25))
        if h_fact > 0.0 and 1.0 <= hnew / h <= 1.2:
            hnew = h        # keep the factorisations (RADAU5's quot1/quot2)
        if retry_event:
            # restart after a switch from a step that resolves the fastest
            # local mode (0.5 / omega): started with the long pre-switch step,
            # an impact's contact oscillation can be under-resolved in the
            # stage values and the embedded solution alike, so that their
            # difference (the estimate) stays small; from here the step
            # grows under error control
            retry_event = False
            h = min(h_resume, h_restart)
            h_next = h
            if last:
                break
            continue
        if last:
            h_next = max(h_prop, hnew)
            break
        h = hnew
        h_next = h
    if not fresh:
        internal_forces(A, y, Q, el_out)
    y_end[:] = y
    u_end[:] = u
    meta[CARRY_VALID] = 1.0
    meta[CARRY_H_FACT] = h_fact
    meta[CARRY_SMOOTH] = 1.0 if have_prev else 0.0
    meta[CARRY_H_PREV] = h_prev
    meta[CARRY_T] = t
    meta[CARRY_FACCON] = faccon
    return OK, t, h_next, acc, rej


def workspace(model):
    """Arrays :func:`advance` carries between calls for ``model`` (empty = rebuild)."""
    A = model.arrays
    n, m, ne = model.n_dof, model.n_state, len(model.element_names)
    nf = int(np.sum(A.prescribed == 0))
    return RadauWork(np.zeros((n, n)), np.zeros((nf, nf)), np.zeros((nf, nf), dtype=np.complex128),
                     np.zeros(nf, dtype=np.int64), np.zeros(nf, dtype=np.int64), np.zeros((3, m)),
                     np.full(ne, -1, dtype=np.int64), np.zeros(8), np.full(m, np.nan), np.zeros(n))


@njit
def advance_packed(F, I, y, u, t0, t1, tol, h, h_max, max_steps, Q, el_out, ws):
    """:func:`advance` on a model given as packed buffers (see packing.py);
    as :func:`stepping.advance_packed`, Q/el_out describe the kept state."""
    A = unpack(F, I)
    res = advance(A, y, u, t0, t1, tol, h, h_max, max_steps, Q, el_out, ws)
    if res[0] != OK:
        internal_forces(A, y, Q, el_out)
    return res
