"""Radau IIA's (order 5, 3 stages) coefficients in the form RADAU5 uses them:
the nodes, the eigenbasis T of A^-1 and its inverse TI (one real eigenvalue u1 and the pair
alpha +- i beta) and the embedded-error weights dd (Hairer & Wanner, Solving
ODEs II, IV.8). Computed once with numpy/LAPACK; the C core takes them as
data (ccore.radau_coefficients).
"""
from __future__ import annotations

import math

import numpy as np


def _coefficients():
    s6 = math.sqrt(6.0)
    A = np.array([[(88 - 7 * s6) / 360, (296 - 169 * s6) / 1800, (-2 + 3 * s6) / 225],
                  [(296 + 169 * s6) / 1800, (88 + 7 * s6) / 360, (-2 - 3 * s6) / 225],
                  [(16 - s6) / 36, (16 + s6) / 36, 1 / 9]])
    w, V = np.linalg.eig(np.linalg.inv(A))
    ir = int(np.argmin(np.abs(w.imag)))
    ic = [i for i in range(3) if w[i].imag > 0][0]
    T = np.column_stack([V[:, ir].real, V[:, ic].real, V[:, ic].imag])
    # T^-1 A^-1 T = [[u1, 0, 0], [0, alpha, beta], [0, -beta, alpha]]
    L = np.linalg.inv(T) @ np.linalg.inv(A) @ T
    return (np.array([(4 - s6) / 10, (4 + s6) / 10, 1.0]), T, np.linalg.inv(T), L[0, 0], L[1, 1], L[1, 2],
            np.array([-(13 + 7 * s6) / 3, (-13 + 7 * s6) / 3, -1.0 / 3.0]))


_C, T, TI, U1, ALPHA, BETA, _DD = _coefficients()
C1, C2 = float(_C[0]), float(_C[1])
U1, ALPHA, BETA = float(U1), float(ALPHA), float(BETA)
DD1, DD2, DD3 = (float(x) for x in _DD)
