"""Quasi-static equilibrium under load: the start a loaded test bench settles to.

A reducer assembled at its rigid kinematic position and then loaded goes
through a load-step transient (every mesh and bearing rings, lightly damped,
and backlash rattles until it decays). :func:`static_equilibrium` instead
moves the free coordinates to where, at the state's current speeds and
inputs, the generalised forces balance::

    Q_f(q, v) + u_f = 0        (free DOFs; then M a = 0)

Speeds are kept (a rigidly rotating reducer: the frame, damping and
transmission-error rate forces at those speeds are part of ``Q``). Prescribed
coordinates are kept too. Solved by Newton's method with the elements'
current stiffness as Jacobian; an element inside its backlash or clearance
counts with its contact stiffness in the Jacobian (so the step closes the gap
instead of seeing no stiffness). Inside a gap the forces do not change, so
such a step moves only force/stiffness; while the residual stays the same the
step length is doubled each iteration, so a wide gap closes in a few
iterations (the laws are piecewise linear: once in contact the plain Newton
step is exact again). An orbit mesh (two flanks whose gap follows the
centre distance) inside its backlash instead enters the step as the spring of
its nearer flank extended from that flank's edge: force k (d_f - f gap), so
the Newton step lands on the contact in one go (ring-plates at light load,
where doubling steps kept cycling between the two plates' flanks).
"""
from __future__ import annotations

import numpy as np

from . import elements
from .ccore import core_of
from .codes import EL_DEFLECTION, EL_DEPTH, EL_KSCALE, EL_SIDE, EL_STIFFNESS, EL_STIFFNESS_NEG, N_EL_OUT
from .elements import KIND_ORBIT_MESH
from .model import Model, State


class NoEquilibrium(RuntimeError):
    """No static equilibrium exists (a free rigid-body mode under net load) or
    Newton's method did not converge."""


def _residual(model, y, Q, el):
    """Forces at ``y``; an element inside its gap (not an orbit mesh) counts
    with its contact stiffness in the Jacobian."""
    A = model.arrays
    core_of(model).internal_forces(y, Q, el)
    gap = (el[:, EL_SIDE] == 0.0) & (A.el_gap > 0.0) & (A.el_kind != KIND_ORBIT_MESH)
    el[gap, EL_STIFFNESS] = A.el_k[gap, 0] * el[gap, EL_KSCALE]


def _orbit_gaps(model, y, el, R, free, tried):
    """Orbit meshes inside their backlash: the spring of one flank, extended
    from its edge, into the Jacobian (``el``) and the residual (``R``): the
    nearer flank first, the other once the first was tried (``tried``: element
    -> flanks that balanced without closing), none once both were (the mesh
    stays open). Returns {element: flank} of those treated."""
    A = model.arrays
    closed = {}
    for e in np.flatnonzero(A.el_kind == KIND_ORBIT_MESH):
        e = int(e)
        done = tried.get(e, set())
        if el[e, EL_SIDE] != 0.0 or len(done) == 2:
            continue
        d, w, gap = el[e, EL_DEFLECTION], el[e, EL_DEPTH], A.el_gap[e]
        f = 1 if gap - (d + w) <= (d - w) + gap else -1
        if f in done:
            f = -f
        closed[e] = f
        k = A.el_k[e, 0] * el[e, EL_KSCALE]
        el[e, EL_STIFFNESS if f == 1 else EL_STIFFNESS_NEG] = k
        g = elements.gradients(A, e, y[:model.n_dof], flank=f)[0]
        R -= k * (d + f * w - f * gap) * g[free]
    return closed


class _Singular(NoEquilibrium):
    """The free stiffness is singular: no load scaling helps."""


def static_equilibrium(model: Model, state: State, *, max_iter: int = 200, rtol: float = 1e-10) -> int:
    """Move ``state``'s free coordinates to the static equilibrium under
    ``state.u`` at its current speeds (in place). Returns the Newton
    iterations used. Converged when every free coordinate's correction is below
    ``rtol`` times its deflection scale (``model.arrays.pos_scale``) or within
    four floating-point spacings of the coordinate.

    If Newton's method does not converge (light load: every mesh starts inside
    its backlash and the steps crawl), it is retried by load continuation: the
    equilibrium under 100 x the inputs, where the contacts close, then down to
    the inputs in eight geometric steps, each started from the last.
    Raises :class:`NoEquilibrium` if the free stiffness is singular (a free
    rigid-body mode: e.g. torque-driven input with a free load) or both fail.
    """
    try:
        y, it = _newton(model, state.y, state.u, max_iter, rtol)
    except _Singular:
        raise
    except NoEquilibrium as plain:
        y, it = state.y, 0
        try:
            for lam in np.geomspace(100.0, 1.0, 9):
                y, k = _newton(model, y, lam * state.u, max_iter, rtol)
                it += k
        except NoEquilibrium:
            raise NoEquilibrium(f"{plain} (and by load continuation from 100x the load)") from None
    state.y[:] = y
    return it


def _newton(model: Model, y0, u, max_iter: int, rtol: float):
    """Newton's method for Q(y) + u = 0 on the free coordinates from ``y0``
    (module docstring); returns (y, iterations)."""
    A = model.arrays
    n = model.n_dof
    free = np.flatnonzero(A.prescribed == 0)
    y = y0.copy()
    if free.size == 0:
        return y, 0
    core = core_of(model)
    Q = np.zeros(n)
    el = np.zeros((len(model.element_names), N_EL_OUT))
    K = np.zeros((n, n))
    scale = A.pos_scale[free]
    grow = 1.0
    R_prev = None
    tried = {}            # orbit mesh -> flanks whose spring balanced the load without closing
    for it in range(1, max_iter + 1):
        _residual(model, y, Q, el)
        R = (Q + u)[free]
        virtual = _orbit_gaps(model, y, el, R, free, tried)
        core.elastic_stiffness(y, el, K)
        if R_prev is not None and np.array_equal(R, R_prev):
            grow *= 2.0          # inside gaps: nothing pushes back yet
        else:
            grow = 1.0
        R_prev = R
        Kff = K[np.ix_(free, free)]
        try:
            dq = np.linalg.solve(Kff, R)
        except np.linalg.LinAlgError:
            dq = None
        if dq is None or not np.all(np.isfinite(dq)) or np.linalg.cond(Kff) > 1e14:
            raise _Singular(f"{model.name}: the free stiffness matrix is singular (a free "
                            "rigid-body mode): no static equilibrium under load")
        # Q = -K dq to first order: the correction that balances R
        y[free] += grow * dq
        # converged: corrections below rtol deflection scales, or at the
        # coordinates' floating-point resolution (a large angle cannot move
        # by less than its spacing: below it Newton only flips the last bits)
        if np.all(np.abs(dq) <= np.maximum(rtol * scale, 4.0 * np.spacing(np.abs(y[free])))):
            if virtual:         # balanced by springs of flanks that did not close: try the other flank
                for e, f in virtual.items():
                    tried.setdefault(e, set()).add(f)
                continue
            return y, it
    raise NoEquilibrium(f"{model.name}: Newton's method for the static equilibrium did not "
                        f"converge in {max_iter} iterations (largest correction "
                        f"{np.max(np.abs(dq) / scale):.3g} deflection scales)")
