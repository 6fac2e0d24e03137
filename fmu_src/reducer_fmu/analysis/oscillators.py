"""Reference oscillators with known nonlinear behaviour, to check the
nonlinear-dynamics toolkit on answers known from the literature.

- :func:`kahraman_singh` builds the single-mesh oscillator of Kahraman and
  Singh as an engine model, so it runs through the same kernel, integrators and
  toolkit as the reducers. Dimensionless (time by the mesh natural frequency,
  displacement by half the backlash)::

      x'' + 2 zeta x' + k(tau) f(x + e(tau)) = F_m,
      f(x) = x - 1 (x > 1), 0 (|x| <= 1), x + 1 (x < -1),
      k(tau) = 1 + sum_j k_j cos(j Omega tau),   e(tau) = e_a sin(Omega tau).

  DOF 0 ("mesh phase") is a prescribed driver turning at Omega: its angle is
  the mesh phase Omega*tau that the stiffness and the static TE e follow.
  DOF 1 ("x") is the dynamic mesh displacement. With ``backlash=False`` the
  dead zone is removed (f(x) = x) and with no ripple it is the linear forced
  oscillator x'' + 2 zeta x' + x = F_m - e_a sin(Omega tau).
- :func:`duffing_rhs` is the forced Duffing oscillator
  x'' + delta x' + alpha x + beta x^3 = gamma cos(omega t), a classic chaotic
  reference at delta = 0.3, alpha = -1, beta = 1, gamma = 0.5, omega = 1.2
  (Guckenheimer and Holmes 1983); it is a plain right-hand side for
  scipy.integrate, used through :class:`~reducer_fmu.analysis.nonlinear.OdeFlow`.
"""
from __future__ import annotations

import math

import numpy as np

from ..engine.builder import Curve, ModelBuilder
from ..engine.model import Excitation, Model, State

#: Kahraman-Singh typical values: zeta 0.05, F_m 0.1, k_j 0.2 / 0.1 / 0.05
#: (Kahraman and Singh 1990, 1991)
KS_ZETA = 0.05
KS_LOAD = 0.1
KS_RIPPLE = (0.2, 0.1, 0.05)

#: Duffing's chaotic setting (Guckenheimer and Holmes 1983, section 2.2)
DUFFING_CHAOTIC = dict(delta=0.3, alpha=-1.0, beta=1.0, gamma=0.5, omega=1.2)


def kahraman_singh(*, zeta: float = KS_ZETA, load: float = KS_LOAD, ripple=KS_RIPPLE,
                   te_amp: float = 0.0, backlash: bool = True, mass: float = 1.0,
                   stiffness: float = 1.0, half_backlash: float = 1.0,
                   integrator: str = "dopri5") -> Model:
    """The single-mesh oscillator above as an engine model. ``ripple`` = (k_1,
    k_2, ...) amplitudes of the stiffness harmonics; ``load`` = F_m and
    ``te_amp`` = e_a (dimensionless). By default in dimensionless units (unit
    mass, mean stiffness and half backlash); ``mass`` [kg], ``stiffness``
    [N/m] and ``half_backlash`` [m] give the same oscillator in SI (force
    F_m k b, damping 2 zeta sqrt(k m), TE e_a b). Use :func:`ks_state`."""
    for name, val in (("mass", mass), ("stiffness", stiffness), ("half_backlash", half_backlash)):
        if not (val > 0.0 and math.isfinite(val)):
            raise ValueError(f"{name} = {val!r} must be a finite number > 0")
    if not zeta >= 0.0:
        raise ValueError(f"zeta = {zeta!r} must be >= 0")
    b = ModelBuilder("KahramanSingh")
    phase = b.body("mesh phase", 1.0, prescribed=True)
    x = b.body("x", mass)
    bl = half_backlash
    b.element("mesh", [(x, 1.0, True)], Curve.linear(stiffness), backlash=2.0 * bl if backlash else 0.0,
              phase=[(phase, 1.0)],
              ripple=[(j + 1, a, 0.0) for j, a in enumerate(ripple) if a != 0.0],
              te=[([(phase, 1.0)], 1.0, te_amp * bl, 0.0)] if te_amp else (),
              deflection_scale=bl)
    if zeta > 0.0:
        b.friction([(x, 1.0)], viscous=2.0 * zeta * math.sqrt(stiffness * mass))
    return b.compile({"input": phase, "flange": x}, 1.0, kinematics=[1.0, 0.0],
                     excitations=[Excitation("mesh", 1.0)], integrator=integrator,
                     params=dict(zeta=zeta, load=load, ripple=tuple(ripple), te_amp=te_amp,
                                 mass=mass, stiffness=stiffness, half_backlash=bl))


def ks_state(model: Model, omega: float, x0: float | None = None, v0: float = 0.0) -> State:
    """State of :func:`kahraman_singh` driven at dimensionless speed ``omega``
    (mesh phase rate omega * omega_n), loaded by F_m, starting at ``x0``
    (dimensionless; default the static contact deflection 1 + F_m) with
    dimensionless speed ``v0``."""
    if not (omega > 0.0 and math.isfinite(omega)):
        raise ValueError(f"omega = {omega!r} must be a finite number > 0")
    p = model.params
    w_n, bl = math.sqrt(p["stiffness"] / p["mass"]), p["half_backlash"]
    st = State.initial(model)
    n = model.n_dof
    has_gap = model.arrays.el_gap[0] > 0.0
    x0 = (1.0 + p["load"] if has_gap else p["load"]) if x0 is None else x0
    st.y[1] = x0 * bl
    st.y[n] = omega * w_n
    st.y[n + 1] = v0 * bl * w_n
    st.u[1] = p["load"] * p["stiffness"] * bl
    return st


def duffing_rhs(delta: float, alpha: float, beta: float, gamma: float, omega: float):
    """Right-hand side f(t, [x, v]) of the forced Duffing oscillator."""
    def rhs(t, y):
        x, v = y
        return np.array([v, gamma * math.cos(omega * t) - delta * v - alpha * x - beta * x ** 3])
    return rhs
