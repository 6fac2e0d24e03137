"""Quasi-static equilibrium under load: the start a loaded test bench settles to.

A reducer assembled at its rigid kinematic position and then loaded goes
through a load-step transient (every mesh and bearing rings, lightly damped,
and backlash rattles until it decays). :func:`static_equilibrium` instead
moves the free coordinates to where, at the state's current speeds and
inputs, the generalised forces balance the rigid motion's inertia::

    Q_f(q, v) + u_f = (M a_rigid)_f     (free DOFs)

a_rigid is zero but on the pairs that orbit a crank (``model.orbits``: a
ring-plate's plates), which move at their centripetal -e w^2 (cos, sin)(theta
+ phase). Speeds are kept (a rigidly rotating reducer: the frame, damping and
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

The iteration is the C core's (``csrc/reducer_equilibrium.c``), so the Python
engine, the Python FMU and a native FMU start from the same state bit for bit.
"""
from __future__ import annotations

from .ccore import core_of
from .codes import EQ_MAX_ITER, EQ_NO_CONVERGENCE, EQ_OK, EQ_SINGULAR, EQ_RTOL
from .model import Model, State


class NoEquilibrium(RuntimeError):
    """No static equilibrium exists (a free rigid-body mode under net load) or
    Newton's method did not converge."""


class _Singular(NoEquilibrium):
    """The free stiffness is singular: no load scaling helps."""


def static_equilibrium(model: Model, state: State, *, max_iter: int = EQ_MAX_ITER,
                       rtol: float = EQ_RTOL) -> int:
    """Move ``state``'s free coordinates to the static equilibrium under
    ``state.u`` at its current speeds (in place; the C core's
    ``rc_static_equilibrium``). Returns the Newton iterations used. Converged
    when every free coordinate's correction is below ``rtol`` times its
    deflection scale (``model.arrays.pos_scale``) or within four
    floating-point spacings of the coordinate.

    If Newton's method does not converge (light load: every mesh starts inside
    its backlash and the steps crawl), it is retried by load continuation: the
    equilibrium under 100 x the inputs, where the contacts close, then down to
    the inputs in eight geometric steps, each started from the last.
    Raises :class:`NoEquilibrium` if the free stiffness is singular (a free
    rigid-body mode: e.g. torque-driven input with a free load) or both fail.
    """
    status, it, worst = core_of(model).static_equilibrium(state.y, state.u, max_iter, rtol, model.orbits)
    if status == EQ_SINGULAR:
        raise _Singular(f"{model.name}: the free stiffness matrix is singular (a free rigid-body mode): "
                        "no static equilibrium under load")
    if status == EQ_NO_CONVERGENCE:
        raise NoEquilibrium(f"{model.name}: Newton's method for the static equilibrium did not converge "
                            f"in {max_iter} iterations (largest correction {worst:.3g} deflection scales) "
                            "(and by load continuation from 100x the load)")
    if status != EQ_OK:
        raise MemoryError("static equilibrium: out of memory")
    return it
