"""Compiled reducer model (immutable flat arrays) and its mutable state.

The split follows MuJoCo's mjModel/mjData: a :class:`Model` holds topology and
parameters as flat, read-only numpy arrays (bundled in :class:`ModelArrays`,
what the C core integrates), a :class:`State` holds what changes
during a run. Many states may share one model.

Coordinates and signs
---------------------
Every degree of freedom (DOF) ``q[i]`` is a rotation [rad] or a translation [m]
in its own positive direction; ``v[i]`` is its rate. ``mass[i]`` is the inertia
[kg*m^2] or mass [kg] on that DOF (the mass matrix is diagonal).

A *prescribed* DOF follows a velocity given for each step (a speed source, or
the load model's flange); its acceleration is zero inside a step and the
engine reports the reaction the source must supply.

Integrated state vector ``y`` (length ``3*n + 3 + n_hy``)::

    y[0:n]        q, generalised coordinates
    y[n:2n]       v, generalised velocities
    y[2n:3n]      W_ext[i], work done on DOF i by external torques/forces and
                  by the source that prescribes it [J]
    y[3n]         W_diss, energy dissipated by damping, friction and mesh losses [J]
    y[3n+1]       W_par, work pumped in by parametric (time-varying) stiffness [J]
    y[3n+2]       W_frame, work of the fictitious forces (centrifugal, and the
                  Coriolis reaction on the frame rotation) on DOFs
                  expressed in a rotating frame [J]
    y[3n+3+h]     z_h, the hysteresis force of hysteretic element hy_el[h]
                  (Dahl's law, engine/laws.py hysteresis_rate) [N*m or N]

Energy balance (exact for the continuous system, to integration accuracy for
the discrete one; T counts rotating-frame DOFs with their relative speed; V
holds each hysteresis force's stored z^2 / (2 sigma))::

    sum(W_ext) + W_par + W_frame = (T + V)(t) - (T + V)(0) + W_diss
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np


class ModelArrays(NamedTuple):
    """Flat arrays the compiled kernel reads. All float arrays are float64, all
    index arrays int64. Per-element arrays have length ``n_el``; ``*_ptr`` arrays
    are CSR row pointers into the matching term arrays."""

    # degrees of freedom
    mass: np.ndarray          # [n] inertia or mass on each DOF (the mass matrix's diagonal)
    mfull: np.ndarray         # [n, n] full mass matrix when DOFs are inertially coupled, else [0, n]
    minv: np.ndarray          # [n, n] inverse of its free-DOF block (zeros elsewhere), else [0, n]
    lin_K: np.ndarray         # [n, n] linear stiffness for the implicit integrator, else [0, n] (explicit)
    lin_C: np.ndarray         # [n, n] linear damping for the implicit integrator, else [0, n]
    prescribed: np.ndarray    # [n] 1 = velocity prescribed per step, 0 = free
    pos_scale: np.ndarray     # [n] error-control length scale of each coordinate
    vel_scale: np.ndarray     # [n] error-control velocity scale
    # linear combinations of coordinates (used for mesh phases and TE references)
    cmb_ptr: np.ndarray
    cmb_dof: np.ndarray
    cmb_coef: np.ndarray
    cmb_off: np.ndarray       # [n_cmb] constant offset of each combination
    # force elements, one row each, of the kind ``el_kind`` (KIND_* in elements.py):
    # deflection = sum(c_j q_j) + e0 + TE along the element's terms (its x
    # direction for the 2-D kinds, whose y direction is combination el_ycmb)
    el_ptr: np.ndarray
    el_dof: np.ndarray
    el_coef: np.ndarray
    el_drive: np.ndarray      # [terms] 1 if the term is on the element's driving side
    el_k: np.ndarray          # [n_el, 3] segment stiffnesses K1, K2, K3
    el_s: np.ndarray          # [n_el, 2] segment break deflections s1 <= s2 (after backlash)
    el_gap: np.ndarray        # [n_el] half backlash / clearance (>= 0)
    el_damp: np.ndarray       # [n_el] viscous damping coefficient
    el_e0: np.ndarray         # [n_el] constant deflection offset (mean TE, preload)
    el_eta: np.ndarray        # [n_el] efficiency (1 = lossless)
    el_feps: np.ndarray       # [n_el] force scale of the power-flow regularisation
    el_veps: np.ndarray       # [n_el] speed scale of the power-flow regularisation
    el_phase: np.ndarray      # [n_el] combination giving the mesh phase, -1 = none
    el_rp_ptr: np.ndarray     # [n_el+1] each element's rows of the ripple table
    el_te_ptr: np.ndarray     # [n_el+1] each element's rows of the TE table
    el_ycmb: np.ndarray       # [n_el] 2-D kinds: combination of the y deflection (1-D kinds: unused, -1)
    # stiffness ripple harmonics: k *= 1 + sum amp*cos(order*phase + ph), rows by element
    rp_el: np.ndarray
    rp_order: np.ndarray
    rp_amp: np.ndarray
    rp_ph: np.ndarray
    # transmission-error harmonics: deflection += amp*sin(order*cmb + ph), rows by element
    te_el: np.ndarray
    te_cmb: np.ndarray
    te_order: np.ndarray
    te_amp: np.ndarray
    te_ph: np.ndarray
    # friction on a velocity combination: tau = cv*u + tc*tanh(u/ueps)
    fr_ptr: np.ndarray
    fr_dof: np.ndarray
    fr_coef: np.ndarray
    fr_cv: np.ndarray
    fr_tc: np.ndarray
    fr_ueps: np.ndarray
    # translational DOF pairs expressed in a frame rotating at the rate of a
    # combination (e.g. a carrier): fictitious forces from the actual frame speed
    fm_x: np.ndarray
    fm_y: np.ndarray
    fm_mass: np.ndarray
    fm_ox: np.ndarray         # nominal position of the pair in the frame (x)
    fm_oy: np.ndarray         # nominal position of the pair in the frame (y)
    fm_cmb: np.ndarray        # combination whose rate is the frame's angular speed
    # element kinds and their own data (docs/engine.md, "Element kinds")
    el_kind: np.ndarray       # [n_el] KIND_LINEAR, KIND_RADIAL, KIND_ECCENTRIC, KIND_UNBALANCE, KIND_ORBIT_MESH
    el_par: np.ndarray        # [n_el, 3] kind parameters (eccentric: e, phase; unbalance: m r, phase;
                              #   orbit mesh: r_b2 - r_b1, inv alpha at zero depth change, phase order)
    el_ref: np.ndarray        # [n_el, 3] kind references (eccentric: crank DOF; unbalance: shaft angle, x, y
                              #   DOFs; orbit mesh: combinations of the ring centre's x, y and the reference angle)
    bias: np.ndarray          # [n] constant generalised force on each DOF (gravity), part of Q
    # the structural nonzeros of minv (coupled models), which the kernel's product with it visits
    minv_ptr: np.ndarray      # [n + 1] CSR row pointers (each free DOF: the free DOFs inertially
                              #   coupled to it, directly or through others), else [0]
    minv_col: np.ndarray      # their columns, ascending within each row
    # the tunables and what the layer recomputes from them (engine/csrc/reducer_cosim.c
    # apply_tunables; docs/fmu-contract.md, "Native FMUs")
    tn_built: np.ndarray      # [4] stiffness_scale, backlash_scale, te_scale, J_load the arrays hold
    el_gs: np.ndarray         # [n_el] 1 where backlash_scale scales the gap (dead zones, orbit meshes)
    el_ds: np.ndarray         # [n_el] the element's deflection scale before the max with its gap
    el_dsk: np.ndarray        # [n_el] 1 where el_ds is a curve break (it scales 1/stiffness_scale)
    ps_ptr: np.ndarray        # [n + 1] per DOF, the (element, |gradient|) pairs of pos_scale:
    ps_el: np.ndarray         #   pos_scale[d] = min over them of scale_e / |g| (1 if none)
    ps_g: np.ndarray
    cg_ptr: np.ndarray        # [n_el + 1] each element's lin_C per unit damping coefficient
    cg_idx: np.ndarray        #   (flat n x n indices and values; implicit models, else empty)
    cg_val: np.ndarray
    dl_el: np.ndarray         # [n_dl] damping coefficients set from a ratio against an inertia that
    dl_par: np.ndarray        #   holds J_load: (a, b, c, d) of that inertia (a + b J) / (c + d J)
    ld_dof: np.ndarray        # [1] the DOF whose diagonal inertia holds J_load, -1 if none
    kx_ff: np.ndarray         # [nf, nf] stiffness at every element's largest slope and ripple peak,
    kx_diag: np.ndarray       #   free block and full diagonal (step limit, velocity scales)
    tp_par: np.ndarray        # [n_tp] law parameters that are one model entry each: the parameter
    tp_fld: np.ndarray        #   (index in Model.tunables), the field (RC_MODEL_FIELDS index, el_eta,
    tp_idx: np.ndarray        #   fr_cv or fr_tc), the entry and its factor: F = coef x value
    tp_coef: np.ndarray
    tp_built: np.ndarray      # [len(Model.tunables)] their values as built
    fg_ptr: np.ndarray        # [n_fr + 1] each friction's lin_C per unit viscous coefficient
    fg_idx: np.ndarray        #   (flat n x n indices and values; implicit models, else empty)
    fg_val: np.ndarray
    # hysteresis (Dahl) of linear elements without a gap, one state each in y after the works
    el_hy: np.ndarray         # [n_el] the element's hysteresis state, -1 if none
    hy_el: np.ndarray         # [n_hy] the element of each hysteresis state
    hy_w: np.ndarray          # [n_hy] the loop's width at zero force, in deflection units [rad or m]
    # Stribeck breakaway of each friction: the Coulomb torque rises by fr_ts toward standstill
    fr_ts: np.ndarray         # [n_fr] breakaway torque above the Coulomb one [N*m or N]
    fr_us: np.ndarray         # [n_fr] Stribeck speed of that rise [rad/s or m/s]
    # derived from rp_ph: the kernel forms cos(k x + ph) from cos(k x), sin(k x) by these
    rp_cph: np.ndarray        # [n_rp] cos(rp_ph)
    rp_sph: np.ndarray        # [n_rp] sin(rp_ph)
    fr_ks: np.ndarray         # [n_fr] 1 where fr_cv was set from a damping ratio against the stiffness:
                              #   a study's stiffness_scale s multiplies it by sqrt(s), as it does el_damp
    el_onset: np.ndarray      # [n_el] width of a contact's onset [m or rad]: the approach over which the
                              #   flank's contact spreads across the face (laws.onset); 0 = at once


@dataclass(frozen=True)
class Excitation:
    """An excitation order of a reducer: ``order`` cycles per input revolution."""

    label: str                # e.g. "stage-1 mesh"
    order: float


@dataclass(frozen=True)
class Orbit:
    """A translation pair that moves on a circle under rigid kinematics (a
    ring-plate on its crank's eccentric): position
    ``radius (cos(theta + phase) - cos(phase), sin(theta + phase) - sin(phase))``
    with theta the rigid angle of DOF ``crank`` (zero at the assembly)."""

    x: int
    y: int
    crank: int
    radius: float
    phase: float = 0.0



@dataclass(frozen=True)
class Model:
    """An immutable compiled reducer model.

    ``arrays`` is what the kernel integrates; the rest names things so that
    tools (FMU, CLI, analysis, co-simulation) find what they need without
    knowing the layout. The reducer-contract fields (docs/fmu-contract.md):

    - ``ports``: DOF index of ``"input"`` and ``"flange"`` (and any others the
      builder names);
    - ``ratio``: signed, w_in = ratio * w_flange under rigid kinematics;
    - ``kinematics``: speed of every DOF per unit flange speed under rigid
      kinematics (1 at the flange, ``ratio`` at the input); every element's
      deflection rate vanishes on it; ``orbits``: translation pairs whose
      rigid motion is a circle about a crank instead (0 in ``kinematics``;
      ``simulate.assembled_state`` and ``rigid_move`` handle both);
    - ``excitations``: the excitation orders with their labels;
    - ``params``: the resolved parameter values (SI) the model was built from;
    - ``layout``: the builder's own handles (e.g. a planetary's stage DOFs),
      for the reducer's outputs and mode classification; opaque to the engine.
    """

    name: str
    arrays: ModelArrays
    dof_names: tuple
    element_names: tuple
    ports: dict                       # e.g. {"input": 0, "output": 1, "flange": 1}
    ratio: float                      # signed: w_in = ratio * w_out (rigid)
    omega_max: float                  # highest natural frequency [rad/s], prescribed DOFs held
    kinematics: np.ndarray = None     # [n] rigid speeds per unit flange speed
    excitations: tuple = ()           # Excitation, ...
    params: dict = field(default_factory=dict)
    layout: object = None
    packed: tuple = ()                # (F, I) buffers of ``arrays`` for the C core (layout.py)
    method: str = "dopri5"            # integrator: "dopri5" | "ros2" | "radau" (builder.compile)
    orbits: tuple = ()                # Orbit, ...: pairs moving on a crank's circle (rigid)
    tunables: tuple = ()              # names of the law parameters in arrays.tp_* (ModelBuilder.tunable)
    friction_names: tuple = ()        # one per friction element (ModelBuilder.friction)

    @property
    def excitation_orders(self) -> dict:
        """``{label: order per input revolution}``."""
        return {e.label: e.order for e in self.excitations}

    @property
    def n_dof(self) -> int:
        return int(self.arrays.mass.shape[0])

    @cached_property
    def h_max(self) -> float:
        """Longest integrator step [s]: the C core's rc_step_limit (stated in
        reducer_core.h), the rule the co-simulation layer applies too.
        Explicit (DOPRI5): a quarter of the fastest mode's period; implicit
        (stiff models: Radau IIA, ROS2): 1e-3 s."""
        from .ccore import lib
        return float(lib().rc_step_limit(int(self.arrays.lin_K.shape[0] > 0), float(self.omega_max)))

    @property
    def integrator(self) -> str:
        return {"dopri5": "DOPRI5 (explicit)", "ros2": "ROS2 (linearly implicit)",
                "radau": "Radau IIA (implicit, order 5)"}[self.method]

    @property
    def n_state(self) -> int:
        return 3 * self.n_dof + 3 + len(self.arrays.hy_el)

    def dof(self, name: str) -> int:
        try:
            return self.dof_names.index(name)
        except ValueError:
            raise KeyError(f"model {self.name!r} has no DOF {name!r}; it has {self.dof_names}") from None

    def element(self, name: str) -> int:
        try:
            return self.element_names.index(name)
        except ValueError:
            raise KeyError(f"model {self.name!r} has no element {name!r}; it has {self.element_names}") from None


@dataclass
class State:
    """Mutable simulation state for one :class:`Model`.

    ``y`` is the integrated vector laid out as described in the module
    docstring; ``u`` holds the external generalised force on each DOF for the
    current step; ``h`` is the step size the integrator proposes next (kept so
    that a restored state repeats a step bit for bit; with Radau IIA to within
    its Newton tolerance, as the restored state rebuilds the integrator's
    scratch ``work``).
    """

    y: np.ndarray
    u: np.ndarray
    t: float = 0.0
    h: float = 0.0
    n_steps: int = 0
    n_rejected: int = 0
    Q: np.ndarray = None      # derived: generalised forces after the last step
    el: np.ndarray = None     # derived: element quantities after the last step
    # integrator scratch carried between steps (Radau: Jacobian, factorisations,
    # last stages); not part of the state proper: copies and restores start
    # without it, and it is rebuilt whenever the state does not continue
    work: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        if self.Q is None:
            self.Q = np.zeros(self.u.shape[0])
        if self.el is None:
            self.el = np.zeros((0, 0))

    @classmethod
    def initial(cls, model: Model, q0=None, v0=None) -> "State":
        n = model.n_dof
        y = np.zeros(model.n_state)
        if q0 is not None:
            y[:n] = np.asarray(q0, dtype=float)
        if v0 is not None:
            y[n:2 * n] = np.asarray(v0, dtype=float)
        from .codes import N_EL_OUT
        return cls(y=y, u=np.zeros(n), el=np.zeros((len(model.element_names), N_EL_OUT)))

    def copy(self) -> "State":
        return State(self.y.copy(), self.u.copy(), self.t, self.h, self.n_steps, self.n_rejected,
                     self.Q.copy(), self.el.copy())

    def q(self, model: Model) -> np.ndarray:
        return self.y[:model.n_dof]

    def v(self, model: Model) -> np.ndarray:
        n = model.n_dof
        return self.y[n:2 * n]

    def to_dict(self) -> dict:
        return {"y": self.y.tolist(), "u": self.u.tolist(), "t": self.t, "h": self.h,
                "n_steps": self.n_steps, "n_rejected": self.n_rejected}

    @classmethod
    def from_dict(cls, d: dict, model: Model) -> "State":
        st = cls.initial(model)
        st.y[:] = d["y"]
        st.u[:] = d["u"]
        st.t, st.h = float(d["t"]), float(d["h"])
        st.n_steps, st.n_rejected = int(d["n_steps"]), int(d["n_rejected"])
        return st
