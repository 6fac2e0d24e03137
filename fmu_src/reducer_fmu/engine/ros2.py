"""ROS2, the linearly implicit Rosenbrock method of order 2 (Verwer et al.
1999), L-stable for any W, with the elastic Jacobian (kernel.elastic_stiffness)
and the model's linear damping: W = I - g h J is solved over the free DOFs as
the SPD system S = M + g h C + (g h)^2 K by its own Cholesky factor.

:func:`trial` takes one trial step; the step loop is :func:`stepping.advance`.
"""
from __future__ import annotations

import math

from ._jit import njit
from .kernel import elastic_stiffness, rhs

ROS_G = 1.0 + 1.0 / math.sqrt(2.0)   # ROS2 (Verwer et al. 1999): L-stable, order 2 for any W


@njit
def _factor(A, gh, L, K):
    """Cholesky factor of S = M + gh C + gh^2 K over the free DOFs (in place in L)."""
    n = A.mass.shape[0]
    coupled = A.mfull.shape[0] > 0
    for i in range(n):
        for j in range(n):
            L[i, j] = 0.0
    for i in range(n):
        if A.prescribed[i]:
            L[i, i] = 1.0
            continue
        for j in range(i + 1):
            if A.prescribed[j]:
                continue
            mij = A.mfull[i, j] if coupled else (A.mass[i] if i == j else 0.0)
            sij = mij + gh * A.lin_C[i, j] + gh * gh * K[i, j]
            for k in range(j):
                sij -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = math.sqrt(sij)
            else:
                L[i, j] = sij / L[j, j]


@njit
def _w_solve(A, L, K, gh, f, out, r):
    """out = W^-1 f for W = I - gh J with J the model's linear Jacobian
    [[0, I], [-M^-1 K, -M^-1 C]]: over the free DOFs kv solves
    S kv = M f_v - gh (K_ff f_q,f + K_fp f_q,p), then kq = f_q + gh kv.
    Prescribed DOFs (kv = 0, kq = f_q) and the work accumulators pass through.
    ``r`` [n] is scratch."""
    n = A.mass.shape[0]
    m = f.shape[0]
    coupled = A.mfull.shape[0] > 0
    for i in range(m):
        out[i] = f[i]
    for i in range(n):
        if A.prescribed[i]:
            continue
        acc = 0.0
        for j in range(n):
            # prescribed coordinates move too (f_q = their speed): their
            # stiffness coupling K_fp belongs on the right-hand side
            acc -= gh * K[i, j] * f[j]
            if not A.prescribed[j]:
                mij = A.mfull[i, j] if coupled else (A.mass[i] if i == j else 0.0)
                acc += mij * f[n + j]
        r[i] = acc
    # forward and back substitution with L (unit rows for prescribed DOFs)
    for i in range(n):
        if A.prescribed[i]:
            r[i] = 0.0
            continue
        acc = r[i]
        for k in range(i):
            acc -= L[i, k] * r[k]
        r[i] = acc / L[i, i]
    for i in range(n - 1, -1, -1):
        if A.prescribed[i]:
            continue
        acc = r[i]
        for k in range(i + 1, n):
            acc -= L[k, i] * r[k]
        r[i] = acc / L[i, i]
    for i in range(n):
        if not A.prescribed[i]:
            out[n + i] = r[i]
            out[i] = f[i] + gh * r[i]


@njit
def trial(A, y, u, h, k1, k2, k3, k4, k6, k7, yt, yn, Q, el_out, el_out0, L, Kc, wscr):
    """One ROS2 step of size ``h`` from ``y`` (``k1`` = f(y), ``el_out0`` the
    laws' state at y): the new point in ``yn``, f(yn) in ``k7``, the embedded
    first-order error in ``k6``."""
    m = y.shape[0]
    n = A.mass.shape[0]
    elastic_stiffness(A, y, el_out0, Kc)
    _factor(A, h * ROS_G, L, Kc)
    _w_solve(A, L, Kc, h * ROS_G, k1, k2, wscr)                  # k2 <- W^-1 f(y)
    for i in range(m):
        yt[i] = y[i] + h * k2[i]
    rhs(A, yt, u, k3, Q, el_out)
    for i in range(m):
        k3[i] -= 2.0 * k2[i]
    _w_solve(A, L, Kc, h * ROS_G, k3, k4, wscr)                  # k4 <- W^-1 (f(y + h k2) - 2 k2)
    for i in range(m):
        yn[i] = y[i] + 1.5 * h * k2[i] + 0.5 * h * k4[i]
        k6[i] = 0.5 * h * (k2[i] + k4[i])                  # embedded first-order error
    # not filtered with W^-1 (RADAU5 style): on the planetary the filter
    # hid the numerical damping of the 1-10 kHz mesh modes (TE p-p 13 % low
    # at tol 1e-4 against 1 % unfiltered; docs/planetary.md)
    rhs(A, yn, u, k7, Q, el_out)
    for i in range(2 * n, m):
        # work accumulators (pure quadratures): trapezoid on the accepted
        # end point, O(h^3) per step, instead of the predictor point
        yn[i] = y[i] + 0.5 * h * (k1[i] + k7[i])
