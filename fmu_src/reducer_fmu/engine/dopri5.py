"""Dormand-Prince 5(4): the explicit embedded pair (the default integrator).

:func:`trial` takes one trial step; the step loop with error control, event
location and dense output is :func:`stepping.advance`. Error control (see
stepping.py): the RMS of ``err_i / (tol * scale_i)`` over coordinates and
velocities, with the deflection scales of the model, is <= 1.
"""
from __future__ import annotations

from ._jit import njit
from .kernel import rhs

# Dormand-Prince coefficients
A21 = 1.0 / 5.0
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63, A64, A65 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0
B1, B3, B4, B5, B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
E1, E3, E4, E5, E6, E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0,
                          22.0 / 525.0, -1.0 / 40.0)


@njit
def trial(A, y, u, h, k1, k2, k3, k4, k5, k6, k7, yt, yn, Q, el_out, nc):
    """One DOPRI5 step of size ``h`` from ``y`` (``k1`` = f(y)): the new
    point in ``yn``, f(yn) in ``k7`` (FSAL); returns the error norm."""
    m = y.shape[0]
    n = A.mass.shape[0]
    for i in range(m):
        yt[i] = y[i] + h * A21 * k1[i]
    rhs(A, yt, u, k2, Q, el_out)
    for i in range(m):
        yt[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i])
    rhs(A, yt, u, k3, Q, el_out)
    for i in range(m):
        yt[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i])
    rhs(A, yt, u, k4, Q, el_out)
    for i in range(m):
        yt[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i])
    rhs(A, yt, u, k5, Q, el_out)
    for i in range(m):
        yt[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i])
    rhs(A, yt, u, k6, Q, el_out)
    for i in range(m):
        yn[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i])
    rhs(A, yn, u, k7, Q, el_out)
    for i in range(nc):
        k6[i] = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i])
