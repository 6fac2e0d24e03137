"""Lay out a reducer from components and compile it to a :class:`Model`.

A reducer builder (see ``reducer_fmu.reducers``) creates bodies, then connects
them with force elements (meshes, shafts, bearings) and friction elements.
Every force element has a deflection that is a linear combination of the
coordinates; a gear mesh's combination is the projection of both gears'
motion on the line of action (for a torsional model: r_a*theta_a - r_b*theta_b,
or theta_in/ratio - theta_out at the output side).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from . import elements
from .ccore import MODEL_FIELDS
from .checks import check_range
from .elements import KIND_ECCENTRIC, KIND_LINEAR, KIND_ORBIT_MESH, KIND_RADIAL, KIND_UNBALANCE
from .laws import curve_force
from .model import Model, ModelArrays
from .layout import pack

INF = float("inf")
INTEGRATORS = ("dopri5", "radau", "ros2")


@dataclass(frozen=True)
class Curve:
    """Odd, piecewise-linear stiffness curve of an element.

    ``k`` = (K1, K2, K3) slopes, ``s`` = (s1, s2) elastic deflections where the
    slope changes. Build with :meth:`linear` or :meth:`catalogue`.
    """

    k: tuple
    s: tuple

    @classmethod
    def linear(cls, k: float) -> "Curve":
        check_range("stiffness", k, 0.0, INF, lo_open=True)
        return cls((k, k, k), (INF, INF))

    @classmethod
    def catalogue(cls, K1, K2, K3, T1, T2) -> "Curve":
        """Harmonic-Drive-style three-segment curve: deflection T/K1 up to
        torque T1, then slope 1/K2 up to T2, then 1/K3 [N*m/rad, N*m]."""
        for name, val in (("K1", K1), ("K2", K2), ("K3", K3)):
            check_range(name, val, 0.0, INF, lo_open=True)
        check_range("T1", T1, 0.0, INF, lo_open=True)
        check_range("T2", T2, T1, INF, lo_open=False)
        s1 = T1 / K1
        s2 = s1 + (T2 - T1) / K2
        return cls((K1, K2, K3), (s1, s2))

    def force(self, deflection: float) -> float:
        """Elastic force at ``deflection`` (odd): the kernel's law."""
        return float(curve_force(float(deflection), *self.k, *self.s))

    def deflection(self, force: float) -> float:
        """Inverse of the curve: elastic deflection at ``force``."""
        k1, k2, k3 = self.k
        s1, s2 = self.s
        f = abs(force)
        f1 = k1 * s1 if s1 < INF else INF
        if f <= f1:
            d = f / k1
        else:
            f2 = f1 + k2 * (s2 - s1) if s2 < INF else INF
            d = s1 + (f - f1) / k2 if f <= f2 else s2 + (f - f2) / k3
        return d if force >= 0 else -d

    @property
    def k_initial(self) -> float:
        return self.k[0]

    def scaled(self, factor: float) -> "Curve":
        """Every slope times ``factor`` at the same break *forces* (a stiffer or
        softer part of the same rating): break deflections divided by it."""
        return Curve(tuple(k * factor for k in self.k), tuple(s / factor for s in self.s))


@dataclass(frozen=True)
class Scales:
    """Study scales a builder applies to every element it lays out (the
    contract's ``stiffness_scale``, ``backlash_scale``, ``te_scale``):

    - ``stiffness``: every element stiffness (meshes, shafts, bearings,
      supports) times it, curve breaks at the same forces; damping
      coefficients times its square root, so damping *ratios* stay;
    - ``backlash``: every element backlash (1-D dead zones) times it; radial
      bearing clearances are not backlash and stay;
    - ``te``: every transmission-error harmonic amplitude times it (constant
      offsets such as pin errors stay).
    """

    stiffness: float = 1.0
    backlash: float = 1.0
    te: float = 1.0

    def __post_init__(self):
        check_range("stiffness_scale", self.stiffness, 0.0, INF, lo_open=True)
        check_range("backlash_scale", self.backlash, 0.0, INF)
        check_range("te_scale", self.te, 0.0, INF)


def _inertia_law(law):
    """(a, b, c, d) of an inertia (a + b J) / (c + d J) that a damping
    coefficient was set from, checked; None for none."""
    if law is None:
        return None
    a, b, c, d = (float(x) for x in law)
    if not (c > 0.0 or d > 0.0) or min(a, b, c, d) < 0.0 or (a == 0.0 and b == 0.0):
        raise ValueError(f"damping_inertia = {law!r}: (a, b, c, d) >= 0 with a + b > 0 and c + d > 0")
    return (a, b, c, d)


def _csr(rows, width):
    """Row pointers and ``width`` column lists of ``rows`` of ``width``-tuples."""
    ptr = np.zeros(len(rows) + 1, dtype=np.int64)
    cols = [[] for _ in range(width)]
    for r, terms in enumerate(rows):
        ptr[r + 1] = ptr[r] + len(terms)
        for t in terms:
            for w in range(width):
                cols[w].append(t[w])
    return ptr, cols


def _min_stiffness_factor(ripple) -> float:
    """Lowest value of 1 + sum(a cos(n psi + ph)): sampled over one period when
    all orders are whole numbers, else the bound 1 - sum|a|."""
    if not ripple:
        return 1.0
    return _min_factor(tuple(tuple(r) for r in ripple))


@functools.lru_cache(maxsize=256)
def _min_factor(ripple: tuple) -> float:
    orders = np.array([r[0] for r in ripple])
    if np.all(orders == np.round(orders)):
        psi = np.linspace(0.0, 2 * np.pi, 8192, endpoint=False)
        k = 1.0 + sum(a * np.cos(n * psi + p) for n, a, p in ripple)
        return float(k.min())
    return 1.0 - sum(abs(a) for _, a, _ in ripple)


def rectangular_mesh_stiffness(contact_ratio: float, k_single: float, k_double: float,
                               n_harmonics: int = 8, phase: float = 0.0):
    """Mesh stiffness as the rectangular single/double-tooth-contact wave.

    Over one mesh cycle (mesh phase 0..2*pi) two tooth pairs are in contact for
    the fraction ``contact_ratio - 1`` (stiffness ``k_double``, centred on
    ``phase``) and one pair for the rest (``k_single``); 1 <= contact_ratio <= 2.
    Returns ``(k_mean, ripple)`` with ripple = [(order, amplitude, phase)] the
    first ``n_harmonics`` Fourier terms relative to k_mean, ready for
    ``ModelBuilder.element(..., ripple=ripple)`` with ``Curve.linear(k_mean)``.
    """
    check_range("contact_ratio", contact_ratio, 1.0, 2.0)
    check_range("k_single", k_single, 0.0, INF, lo_open=True)
    check_range("k_double", k_double, k_single, INF)
    if int(n_harmonics) != n_harmonics or n_harmonics < 0:
        raise ValueError(f"n_harmonics = {n_harmonics!r} must be a whole number >= 0")
    d = contact_ratio - 1.0                       # double-contact fraction of the cycle
    k_mean = k_single + (k_double - k_single) * d
    ripple = []
    for n in range(1, int(n_harmonics) + 1):
        # pulse of height (k_double - k_single), width 2*pi*d, centred at `phase`
        a = 2.0 * (k_double - k_single) * math.sin(n * math.pi * d) / (n * math.pi) / k_mean
        if a != 0.0:
            ripple.append((float(n), abs(a), -n * phase + (0.0 if a > 0 else math.pi)))
    return k_mean, ripple


def _minv_pattern(mfull, prescribed) -> dict:
    """minv_ptr, minv_col: the structural nonzeros of the inverse of the free
    block of ``mfull`` (empty when not coupled). The inverse of a matrix is
    nonzero only inside the connected components of its graph, so each free
    DOF's row holds the free DOFs of its component: a superset of the
    nonzeros whatever values the entries take (a native FMU rewrites minv
    when J_load changes)."""
    if mfull.shape[0] == 0:
        return {"minv_ptr": np.zeros(0, dtype=np.int64), "minv_col": np.zeros(0, dtype=np.int64)}
    from scipy.sparse.csgraph import connected_components   # coupled models only
    free = np.flatnonzero(prescribed == 0)
    _, label = connected_components(mfull[np.ix_(free, free)] != 0.0, directed=False)
    component = dict(zip(free.tolist(), label.tolist()))
    ptr, col = [0], []
    for i in range(mfull.shape[0]):
        if i in component:
            col += free[label == component[i]].tolist()
        ptr.append(len(col))
    return {"minv_ptr": np.array(ptr, dtype=np.int64), "minv_col": np.array(col, dtype=np.int64)}


def _check_onset(name: str, onset: float, curve) -> None:
    """A contact onset (laws.onset) spreads the first slope of ``curve`` (as
    compiled, after the stiffness scale) across the face: 0 <= onset <= 2 s1
    (the C core's rc_onset_misfit)."""
    check_range(f"{name}.onset", onset, 0.0, INF)
    if onset > 0.0 and curve.s[0] < 0.5 * onset:
        raise ValueError(f"{name}: onset = {onset!r} must be at most twice the curve's first break "
                         f"s1 = {curve.s[0]!r}: the onset spreads the first slope across the face")


class ModelBuilder:
    """Collects components; :meth:`compile` turns them into flat arrays."""

    def __init__(self, name: str, scales: Scales | None = None):
        self.name = name
        self.scales = scales or Scales()
        self._dofs = []      # (name, mass, prescribed)
        self._cmbs = []      # (terms [(dof, coef)], offset)
        self._els = []       # dicts
        self._ripple = []    # (el, order, amp, phase)
        self._te = []        # (el, cmb, order, amp, phase)
        self._fric = []      # (terms, cv, tc, ueps, breakaway, stribeck speed, cv from the stiffness, name)
        self._frame = []     # (dof_x, dof_y, mass, ox, oy, cmb)
        self._mcoup = []     # (i, j, m_ij) off-diagonal mass entries
        self._bias = []      # constant generalised force per DOF
        self._load = (-1, 0.0)   # (DOF whose inertia holds J_load, J_load)
        self._tp = []            # (parameter name, field, entry, factor) of law parameters
        self._tp_values = {}     # parameter name -> value

    @property
    def n_dof(self) -> int:
        return len(self._dofs)

    # ---- bodies -----------------------------------------------------------
    def body(self, name: str, mass: float, prescribed: bool = False) -> int:
        """Add a DOF with inertia [kg*m^2] (or mass [kg]); returns its index."""
        check_range(f"{name}.inertia", mass, 0.0, INF, lo_open=True)
        if any(d[0] == name for d in self._dofs):
            raise ValueError(f"DOF {name!r} defined twice")
        self._dofs.append((name, float(mass), bool(prescribed)))
        return len(self._dofs) - 1

    def combination(self, terms, offset: float = 0.0) -> int:
        """A linear combination sum(coef * q[dof]) + offset; returns its index."""
        terms = [(int(d), float(c)) for d, c in terms]
        self._cmbs.append((terms, float(offset)))
        return len(self._cmbs) - 1

    # ---- force elements ---------------------------------------------------
    def element(self, name: str, terms, curve: Curve, *, backlash: float = 0.0,
                damping: float = 0.0, offset: float = 0.0, efficiency: float = 1.0,
                phase=None, ripple=(), te=(), deflection_scale: float | None = None,
                loss_force_eps: float = 1.0, loss_speed_eps: float = 1e-3, damping_inertia=None,
                hysteresis: float = 0.0, onset: float = 0.0) -> int:
        """Add a force element.

        terms: [(dof, coef, drives)] -- deflection = sum(coef*q) + offset + TE;
            ``drives`` marks the driving side, whose reaction carries the losses.
        backlash: total backlash or diametral clearance (dead zone width).
        damping: viscous coefficient on the deflection rate.
        efficiency: mesh efficiency in (0, 1].
        phase: combination index (or term list) whose value is the mesh phase
            [rad]; harmonics ``ripple`` = [(order, amplitude, phase)] multiply
            the stiffness by 1 + sum(a*cos(order*phase + ph)).
        te: [(combination or term list, order, amplitude, phase)] adds
            a*sin(order*value + ph) to the deflection (static transmission error).
        deflection_scale: elastic deflection that counts as "large" for error
            control (default: the curve's first break, or 1e-3 of the unit).
        damping_inertia: (a, b, c, d) where ``damping`` was set from a damping
            ratio against an inertia that holds J_load, (a + b J) / (c + d J)
            (:meth:`mark_load_inertia`): a native FMU rescales it with J_load.
        hysteresis: width of the force-deflection loop at zero force, in
            deflection units (0: elastic): a Dahl hysteresis force, saturating
            at first slope x width / 2 (engine/laws.py hysteresis_rate). Needs
            backlash = 0 and the explicit integrator.
        onset: width of the contact's onset, in deflection units (0: the whole
            face at once): each flank's contact spreads across the face over
            this approach, as a helix slope deviation of that size makes it
            (engine/laws.py onset). Needs backlash > 0 (without a gap the
            element is a two-sided spring) and the curve's first slope over
            half the width.
        """
        check_range(f"{name}.backlash", backlash, 0.0, INF)
        if onset > 0.0 and not backlash > 0.0:
            raise ValueError(f"{name}: onset = {onset!r} needs backlash > 0 (got {backlash!r}): without a gap "
                             "the element is a two-sided spring, whose flanks never separate")
        check_range(f"{name}.hysteresis", hysteresis, 0.0, INF)
        if hysteresis > 0.0 and backlash > 0.0:
            raise ValueError(f"{name}: hysteresis = {hysteresis!r} needs backlash = 0 (got {backlash!r}): the "
                             "Dahl force acts on a closed contact")
        check_range(f"{name}.damping", damping, 0.0, INF)
        check_range(f"{name}.efficiency", efficiency, 0.0, 1.0, lo_open=True)
        sc = self.scales
        curve = curve.scaled(sc.stiffness) if sc.stiffness != 1.0 else curve
        _check_onset(name, onset, curve)
        damping *= math.sqrt(sc.stiffness)
        backlash *= sc.backlash
        te = [(ref, order, amp * sc.te, ph) for ref, order, amp, ph in te]
        check_range(f"{name}.loss_force_eps", loss_force_eps, 0.0, INF, lo_open=True)
        check_range(f"{name}.loss_speed_eps", loss_speed_eps, 0.0, INF, lo_open=True)
        terms = [(int(d), float(c), bool(dr)) for d, c, dr in terms]
        if isinstance(phase, (list, tuple)):
            phase = self.combination(phase)
        idx = len(self._els)
        ripple = [(float(o), float(a), float(p)) for o, a, p in ripple]
        if ripple and phase is None:
            raise ValueError(f"{name}: stiffness ripple needs a mesh phase")
        k_min = _min_stiffness_factor(ripple)
        if k_min <= 0.0:
            raise ValueError(f"{name}.ripple: the stiffness factor reaches {k_min:.3g} <= 0 "
                             "(stiffness would become negative)")
        for order, amp, ph in ripple:
            self._ripple.append((idx, order, amp, ph))
        for ref, order, amp, ph in te:
            cmb = self.combination(ref) if isinstance(ref, (list, tuple)) else int(ref)
            self._te.append((idx, cmb, float(order), float(amp), float(ph)))
        ds_break = deflection_scale is None and curve.s[0] < INF
        if deflection_scale is None:
            deflection_scale = curve.s[0] if curve.s[0] < INF else 1e-3
        ds = float(deflection_scale)
        deflection_scale = max(deflection_scale, backlash / 2.0)
        self._els.append(dict(name=name, terms=terms, curve=curve, gap=0.5 * float(backlash),
                              ds=ds, dsk=int(ds_break), gs=1, dlaw=_inertia_law(damping_inertia),
                              damp=float(damping), e0=float(offset), eta=float(efficiency),
                              feps=float(loss_force_eps), veps=float(loss_speed_eps),
                              phase=-1 if phase is None else int(phase),
                              scale=float(deflection_scale), ycmb=-1, kind=KIND_LINEAR,
                              par=(0.0, 0.0, 0.0), ref=(-1, -1, -1), hys=float(hysteresis),
                              onset=float(onset)))
        return idx

    def radial_bearing(self, name: str, x_terms, y_terms, stiffness: float, *, damping: float = 0.0,
                       clearance: float = 0.0, offset=(0.0, 0.0), frame=None,
                       deflection_scale: float | None = None) -> int:
        """Isotropic 2-D bearing between members: deflection vector
        (sum(c*q) over ``x_terms``, same over ``y_terms``, plus ``offset``) [m]. With a radial
        ``clearance`` [m] it pushes only beyond it, along the deflection (a circle,
        not the square two 1-D gaps would give). ``frame`` (terms of the frame
        angle): the deflection is a member's position measured in a turning
        frame against a housing-fixed centre, so the damper acts on the
        inertial velocity, rate + W z x d, and its moment about the axis acts
        on the frame's rotation."""
        check_range(f"{name}.stiffness", stiffness, 0.0, INF, lo_open=True)
        check_range(f"{name}.damping", damping, 0.0, INF)
        check_range(f"{name}.clearance", clearance, 0.0, INF)
        stiffness *= self.scales.stiffness
        damping *= math.sqrt(self.scales.stiffness)
        xt = [(int(d), float(c), False) for d, c in x_terms]
        ycmb = self.combination(y_terms, offset=float(offset[1]))
        if deflection_scale is None:
            deflection_scale = max(clearance, 1e-6)
        fcmb = -1 if frame is None else self.combination(frame)
        self._els.append(dict(name=name, terms=xt, curve=Curve.linear(stiffness), gap=float(clearance),
                              ds=float(deflection_scale), dsk=0, gs=0, dlaw=None,
                              damp=float(damping), e0=float(offset[0]), eta=1.0, feps=1.0, veps=1e-3, phase=-1,
                              scale=float(max(deflection_scale, clearance)), ycmb=ycmb, kind=KIND_RADIAL,
                              par=(0.0, 0.0, 0.0), ref=(fcmb, -1, -1)))
        return len(self._els) - 1

    def eccentric(self, name: str, x_terms, y_terms, crank: int, radius: float, stiffness: float, *,
                  phase: float = 0.0, damping: float = 0.0, clearance: float = 0.0, offset=(0.0, 0.0),
                  deflection_scale: float | None = None) -> int:
        """A body riding on an eccentric of radius ``radius`` [m] of the crank
        whose angle is DOF ``crank``, through an isotropic bearing (stiffness
        [N/m], damping [N s/m], radial ``clearance`` [m]). The bearing's
        deflection is the body's position relative to the crank centre (x from
        ``x_terms``, y from ``y_terms``, plus ``offset``) minus the eccentric's
        centre ``radius (cos, sin)(theta + phase)`` at the *actual* crank angle,
        so the load direction and the inertia forces turn with the crank; the
        bearing force's moment about the crank axis acts on the crank."""
        check_range(f"{name}.radius", radius, 0.0, INF)
        idx = self.radial_bearing(name, x_terms, y_terms, stiffness, damping=damping, clearance=clearance,
                                  offset=offset, deflection_scale=deflection_scale)
        el = self._els[idx]
        el.update(kind=KIND_ECCENTRIC, par=(float(radius), float(phase), 0.0), ref=(int(crank), -1, -1))
        return idx

    def orbit_mesh(self, name: str, terms, ring_x, ring_y, reference, base_radii, centre_distance: float,
                   curve: Curve, *, backlash: float = 0.0, damping: float = 0.0, phase=None, order: float = 0.0,
                   ripple=(), te=(), deflection_scale: float | None = None, damping_inertia=None,
                   onset: float = 0.0) -> int:
        """An internal involute gear pair whose ring centre orbits the pinion
        centre (a ring-plate's internal gear on a translating plate).

        terms: [(dof, coef)]: the rotations, r_b1 on the pinion angle and -r_b2
            on the ring's; ring_x, ring_y: (terms, offset) of the ring centre
            relative to the pinion centre [m]; reference: (terms, offset) of an
            angle that stays within half a turn of the line of centres (the
            crank angle plus the eccentric's phase) to unwrap it;
        base_radii: (r_b1, r_b2) [m] of pinion and ring; centre_distance [m]:
            where the flanks' depth change w(a) is zero (the assembly); at the
            rigid assembly the deflection is centred in the backlash;
        backlash: total backlash along the line of action at that distance;
        phase: combination (or term list) of the mesh phase's nominal part;
            ``order`` z: the kernel adds z (beta - reference), so ripple and TE
            follow the actual line of centres; onset: as :meth:`element`'s (each
            flank is one-sided, so it needs no backlash). docs/engine.md, ORBIT_MESH."""
        rb1, rb2 = (float(r) for r in base_radii)
        check_range(f"{name}.r_b1", rb1, 0.0, INF, lo_open=True)
        check_range(f"{name}.r_b2", rb2, rb1, INF, lo_open=True)
        check_range(f"{name}.centre_distance", centre_distance, rb2 - rb1, INF, lo_open=True)
        cx, cy = self.combination(*ring_x), self.combination(*ring_y)
        ref = self.combination(*reference)
        rx0, ry0 = self._cmbs[cx][1], self._cmbs[cy][1]
        beta0 = math.atan2(ry0, rx0)
        ref0 = self._cmbs[ref][1]
        beta0 = ref0 + (beta0 - ref0 - 2 * math.pi * math.floor((beta0 - ref0) / (2 * math.pi) + 0.5))
        c_b = rb2 - rb1
        alpha = math.acos(c_b / centre_distance)
        idx = self.element(name, [(d, c, False) for d, c in terms], curve, backlash=backlash, damping=damping,
                           offset=-c_b * beta0, phase=phase, ripple=ripple, te=te,
                           deflection_scale=deflection_scale, damping_inertia=damping_inertia)
        _check_onset(name, onset, self._els[idx]["curve"])
        self._els[idx].update(kind=KIND_ORBIT_MESH, par=(c_b, math.tan(alpha) - alpha, float(order)),
                              ref=(cx, cy, ref), onset=float(onset))
        return idx

    def unbalance(self, name: str, shaft: int, mass: float, radius: float, *, phase: float = 0.0,
                  centre=None) -> int:
        """A point mass ``mass`` [kg] at ``radius`` [m] on the shaft whose angle
        is DOF ``shaft`` (at angle theta + ``phase``). Its constant inertia
        m r^2 is added to the shaft (and m to the centre translations
        ``centre = (dof_x, dof_y)`` if the shaft centre moves); the element
        applies the rest: the centrifugal m r w^2 along the actual angle and
        the tangential m r dw/dt, on the shaft centre, or on the housing when
        the centre is held (``centre=None``: the element's force output is then
        the shaking force the housing feels)."""
        check_range(f"{name}.mass", mass, 0.0, INF, lo_open=True)
        check_range(f"{name}.radius", radius, 0.0, INF)
        self.add_mass(shaft, mass * radius ** 2)
        cx, cy = (-1, -1) if centre is None else (int(centre[0]), int(centre[1]))
        if centre is not None:
            self.add_mass(cx, mass)
            self.add_mass(cy, mass)
        self._els.append(dict(name=name, terms=[], curve=Curve((0.0, 0.0, 0.0), (INF, INF)), gap=0.0,
                              ds=1.0, dsk=0, gs=0, dlaw=None, damp=0.0, e0=0.0, eta=1.0, feps=1.0, veps=1e-3, phase=-1, scale=1.0,
                              ycmb=-1, kind=KIND_UNBALANCE, par=(float(mass * radius), float(phase), 0.0),
                              ref=(int(shaft), cx, cy)))
        return len(self._els) - 1

    def constant_force(self, dof: int, force: float) -> None:
        """A constant generalised force [N or N*m] on DOF ``dof`` (gravity on a
        translation: -m g); its potential -force * q counts in the energy."""
        self._bias += [0.0] * (len(self._dofs) - len(self._bias))
        self._bias[dof] += float(force)

    def add_mass(self, dof: int, mass: float) -> None:
        """Add ``mass`` [kg or kg m^2] to an existing DOF's diagonal mass."""
        name, m, presc = self._dofs[dof]
        self._dofs[dof] = (name, m + float(mass), presc)

    def mark_load_inertia(self, dof: int, j_load: float) -> None:
        """Declare that DOF ``dof``'s diagonal inertia holds the contract's
        J_load (``j_load`` [kg*m^2], already included by the caller): a native
        FMU's J_load then changes it, with the mass matrix and what follows."""
        if self._load[0] >= 0:
            raise ValueError(f"J_load is already held by DOF {self._dofs[self._load[0]][0]!r}")
        self._load = (int(dof), float(j_load))

    TUNABLE_FIELDS = ("el_eta", "fr_cv", "fr_tc", "el_onset")

    def tunable(self, name: str, value: float, field: str, index: int, coef: float = 1.0) -> None:
        """Declare that entry ``index`` of ``field`` (an element's efficiency
        ``el_eta`` or contact onset width ``el_onset``, a friction's viscous
        ``fr_cv`` or Coulomb ``fr_tc`` coefficient) is ``coef`` x the parameter
        ``name`` (value ``value``):
        a native FMU keeps that parameter tunable."""
        if field not in self.TUNABLE_FIELDS:
            raise ValueError(f"{field!r}: a law parameter is one of {', '.join(self.TUNABLE_FIELDS)}")
        if self._tp_values.setdefault(name, float(value)) != float(value):
            raise ValueError(f"{name}: declared with two values")
        self._tp.append((name, field, int(index), float(coef)))

    def friction(self, terms, viscous: float = 0.0, coulomb: float = 0.0,
                 speed_eps: float = 1e-3, breakaway: float = 0.0, stribeck_speed: float = 1.0,
                 viscous_from_stiffness: bool = False, name: str = "") -> int:
        """Friction on the speed w = sum(coef*v[dof]): tau = viscous*w +
        (coulomb + breakaway*exp(-(w/stribeck_speed)^2))*tanh(w/speed_eps)
        (laws.friction_force; ``breakaway``: the rise above ``coulomb`` toward standstill).
        ``viscous_from_stiffness``: ``viscous`` was set from a damping ratio
        against the model's stiffness as built, so a native FMU's study
        stiffness_scale s rescales it by sqrt(s), as it does element dampers.
        ``name``: its label in :attr:`Model.friction_names` (default
        ``friction<index>``)."""
        check_range("viscous friction", viscous, 0.0, INF)
        check_range("coulomb friction", coulomb, 0.0, INF)
        check_range("friction speed_eps", speed_eps, 0.0, INF, lo_open=True)
        check_range("friction breakaway", breakaway, 0.0, INF)
        check_range("friction stribeck_speed", stribeck_speed, 0.0, INF, lo_open=True)
        self._fric.append(([(int(d), float(c)) for d, c in terms], float(viscous), float(coulomb),
                           float(speed_eps), float(breakaway), float(stribeck_speed),
                           bool(viscous_from_stiffness), name or f"friction{len(self._fric)}"))
        return len(self._fric) - 1

    def rotating_frame(self, dof_x: int, dof_y: int, mass: float, speed, *, at=(0.0, 0.0)) -> int:
        """Declare that translations ``dof_x``, ``dof_y`` (mass [kg]) are measured
        in a frame turning at the rate of ``speed`` (a combination index or term
        list, e.g. the carrier angle), their nominal position in it being ``at``
        [m]: the engine adds the Coriolis and centrifugal forces of the frame's
        *actual* speed, and the Coriolis reaction -2 m W r.v on the frame's
        rotation. Not included: the Euler force m dW/dt x r (see
        docs/engine.md: exact at constant frame speed, and for masses near the
        axis up to O(m r^2 / J)). Elements on these DOFs should be isotropic or
        fixed in the frame."""
        check_range("frame mass", mass, 0.0, INF, lo_open=True)
        cmb = self.combination(speed) if isinstance(speed, (list, tuple)) else int(speed)
        self._frame.append((int(dof_x), int(dof_y), float(mass), float(at[0]), float(at[1]), cmb))
        return len(self._frame) - 1

    def mass_coupling(self, i: int, j: int, m_ij: float) -> None:
        """Constant off-diagonal mass entry M[i, j] = M[j, i] += m_ij (for
        example a planet's tangential translation measured in the carrier frame
        and the carrier's rotation: m_p * R). The full mass matrix must stay
        positive definite."""
        if int(i) == int(j):
            raise ValueError("mass_coupling needs two different DOFs; use body() for the diagonal")
        self._mcoup.append((int(i), int(j), float(m_ij)))

    # ---- compile ----------------------------------------------------------
    def _arrays(self, mass, mfull, minv, prescribed) -> ModelArrays:
        """The flat arrays of everything laid out (integrator matrices and
        error scales as placeholders: :meth:`compile` fills them)."""
        n = len(self._dofs)
        cmb_ptr, (cmb_dof, cmb_coef) = _csr([c[0] for c in self._cmbs], 2)
        el_ptr, (el_dof, el_coef, el_drive) = _csr([e["terms"] for e in self._els], 3)
        fr_ptr, (fr_dof, fr_coef) = _csr([f[0] for f in self._fric], 2)

        def f64(x, shape=None):
            a = np.array(x, dtype=np.float64)
            return a.reshape(shape) if shape is not None else a

        def i64(x):
            return np.array(x, dtype=np.int64)

        ne = len(self._els)
        ripple = sorted(self._ripple, key=lambda r: r[0])
        te = sorted(self._te, key=lambda r: r[0])

        def rows_ptr(rows):
            counts = np.bincount([r[0] for r in rows], minlength=ne) if rows else np.zeros(ne, int)
            return np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

        A = ModelArrays(
            mass=mass, mfull=mfull, minv=minv, lin_K=np.zeros((0, n)), lin_C=np.zeros((0, n)),
            prescribed=prescribed, pos_scale=np.ones(n), vel_scale=np.ones(n),
            cmb_ptr=cmb_ptr, cmb_dof=i64(cmb_dof), cmb_coef=f64(cmb_coef),
            cmb_off=f64([c[1] for c in self._cmbs]),
            el_ptr=el_ptr, el_dof=i64(el_dof), el_coef=f64(el_coef), el_drive=i64(el_drive),
            el_k=f64([e["curve"].k for e in self._els], (ne, 3)),
            el_s=f64([e["curve"].s for e in self._els], (ne, 2)),
            el_gap=f64([e["gap"] for e in self._els]), el_damp=f64([e["damp"] for e in self._els]),
            el_e0=f64([e["e0"] for e in self._els]), el_eta=f64([e["eta"] for e in self._els]),
            el_feps=f64([e["feps"] for e in self._els]), el_veps=f64([e["veps"] for e in self._els]),
            el_phase=i64([e["phase"] for e in self._els]),
            el_rp_ptr=rows_ptr(ripple), el_te_ptr=rows_ptr(te),
            el_ycmb=i64([e["ycmb"] for e in self._els]),
            rp_el=i64([r[0] for r in ripple]), rp_order=f64([r[1] for r in ripple]),
            rp_amp=f64([r[2] for r in ripple]), rp_ph=f64([r[3] for r in ripple]),
            te_el=i64([r[0] for r in te]), te_cmb=i64([r[1] for r in te]),
            te_order=f64([r[2] for r in te]), te_amp=f64([r[3] for r in te]),
            te_ph=f64([r[4] for r in te]),
            fr_ptr=fr_ptr, fr_dof=i64(fr_dof), fr_coef=f64(fr_coef),
            fr_cv=f64([f[1] for f in self._fric]), fr_tc=f64([f[2] for f in self._fric]),
            fr_ueps=f64([f[3] for f in self._fric]),
            fm_x=i64([f[0] for f in self._frame]), fm_y=i64([f[1] for f in self._frame]),
            fm_mass=f64([f[2] for f in self._frame]), fm_ox=f64([f[3] for f in self._frame]),
            fm_oy=f64([f[4] for f in self._frame]), fm_cmb=i64([f[5] for f in self._frame]),
            el_kind=i64([e["kind"] for e in self._els]),
            el_par=f64([e["par"] for e in self._els], (ne, 3)),
            el_ref=np.array([e["ref"] for e in self._els], dtype=np.int64).reshape(ne, 3),
            bias=f64(self._bias + [0.0] * (n - len(self._bias))),
            **_minv_pattern(mfull, prescribed),
            tn_built=f64([self.scales.stiffness, self.scales.backlash, self.scales.te, self._load[1]]),
            el_gs=i64([e["gs"] for e in self._els]), el_ds=f64([e["ds"] for e in self._els]),
            el_dsk=i64([e["dsk"] for e in self._els]),
            ps_ptr=np.zeros(n + 1, dtype=np.int64), ps_el=i64([]), ps_g=f64([]),
            cg_ptr=np.zeros(ne + 1, dtype=np.int64), cg_idx=i64([]), cg_val=f64([]),
            dl_el=i64([k for k, e in enumerate(self._els) if e["dlaw"] is not None]),
            dl_par=f64([e["dlaw"] for e in self._els if e["dlaw"] is not None], (-1, 4)),
            ld_dof=i64([self._load[0]]), kx_ff=f64([]), kx_diag=f64([]),
            tp_par=i64([list(self._tp_values).index(t[0]) for t in self._tp]),
            tp_fld=i64([[f for f, _ in MODEL_FIELDS].index(t[1]) for t in self._tp]),
            tp_idx=i64([t[2] for t in self._tp]), tp_coef=f64([t[3] for t in self._tp]),
            tp_built=f64(list(self._tp_values.values())),
            fg_ptr=np.zeros(len(self._fric) + 1, dtype=np.int64), fg_idx=i64([]), fg_val=f64([]),
            el_hy=i64(_hysteresis_index([e.get("hys", 0.0) for e in self._els])),
            hy_el=i64([k for k, e in enumerate(self._els) if e.get("hys", 0.0) > 0.0]),
            hy_w=f64([e["hys"] for e in self._els if e.get("hys", 0.0) > 0.0]),
            fr_ts=f64([f[4] for f in self._fric]), fr_us=f64([f[5] for f in self._fric]),
            rp_cph=np.cos(f64([r[3] for r in ripple])), rp_sph=np.sin(f64([r[3] for r in ripple])),
            fr_ks=i64([int(f[6]) for f in self._fric]),
            el_onset=f64([e.get("onset", 0.0) for e in self._els]),
        )
        for name, field, i, coef in self._tp:
            if getattr(A, field)[i] != coef * self._tp_values[name]:
                raise ValueError(f"tunable {name}: {field}[{i}] = {getattr(A, field)[i]!r} is not "
                                 f"{coef!r} x {self._tp_values[name]!r}")
        return A

    def compile(self, ports: dict, ratio: float, *, kinematics=None, excitations=(),
                params: dict | None = None, layout=None, integrator: str = "dopri5", orbits=()) -> Model:
        """Flat arrays and the contract fields of :class:`Model` (``kinematics``:
        rigid speed of every DOF per unit flange speed; ``excitations``:
        :class:`~reducer_fmu.engine.model.Excitation` list). ``integrator``: "dopri5" (explicit, the default), "radau" (Radau IIA order 5
        with the elastic Jacobian: the stiff models' method) or "ros2" (linearly
        implicit, order 2; the cheaper-per-step stiff option). docs/engine.md."""
        allowed = INTEGRATORS
        if integrator not in allowed:
            raise ValueError(f"integrator = {integrator!r}; allowed: {', '.join(map(repr, allowed))}")
        hysteretic = [e["name"] for e in self._els if e.get("hys", 0.0) > 0.0]
        if hysteretic and integrator != "dopri5":
            raise ValueError(f"integrator = {integrator!r}: the hysteresis of {', '.join(hysteretic)} is "
                             "integrated explicitly only (dopri5)")
        n = len(self._dofs)
        if n == 0:
            raise ValueError("model has no DOFs")
        mass = np.array([d[1] for d in self._dofs])
        prescribed = np.array([1 if d[2] else 0 for d in self._dofs], dtype=np.int64)
        free = prescribed == 0
        M = np.diag(mass)
        for i, j, mij in self._mcoup:
            M[i, j] += mij
            M[j, i] += mij
        coupled = bool(self._mcoup)
        if coupled:
            if np.linalg.eigvalsh(M).min() <= 0.0:
                raise ValueError("mass matrix with the couplings is not positive definite")
            minv = np.zeros((n, n))
            minv[np.ix_(free, free)] = np.linalg.inv(M[np.ix_(free, free)])
            mfull = M
        else:
            minv = mfull = np.zeros((0, n))
        A = self._arrays(mass, mfull, minv, prescribed)
        K = elements.stiffness_matrix(A, use_max=True)
        omega_max = highest_frequency(K[np.ix_(free, free)], M[np.ix_(free, free)]) if free.any() else 0.0
        implicit = integrator != "dopri5"
        cg = [[] for _ in self._els]     # each element's lin_C per unit damping
        if implicit:
            lin_K, lin_C = elements.stiffness_matrix(A), elements.damping_matrix(A)
            for e in range(len(self._els)):
                if A.el_damp[e] != 0.0:
                    G = sum((np.outer(g, g) for g in elements.gradients(A, e, np.zeros(n))), np.zeros((n, n)))
                    cg[e] = [(int(i), float(G.flat[i])) for i in np.flatnonzero(G)]
        else:
            lin_K = lin_C = np.zeros((0, n))
        fg = [[] for _ in self._fric]    # each friction's lin_C per unit viscous coefficient
        if implicit:
            for r in range(len(self._fric)):
                g = elements.friction_gradient(A, r)
                G = np.outer(g, g)
                fg[r] = [(int(i), float(G.flat[i])) for i in np.flatnonzero(G)]

        pos_scale = np.full(n, np.inf)
        ps = [[] for _ in range(n)]      # per DOF: (element, |g|)
        for e, el in enumerate(self._els):
            for g in elements.gradients(A, e, np.zeros(n)):
                for d in np.flatnonzero(g):
                    pos_scale[d] = min(pos_scale[d], el["scale"] / abs(g[d]))
                    ps[d].append((e, abs(float(g[d]))))
        pos_scale[~np.isfinite(pos_scale)] = 1.0
        if implicit:
            # the implicit steps are far longer than the fastest period, so the
            # velocity of each DOF is held to the vibration speed at its *own*
            # frequency sqrt(K_ii/M_ii) (with omega_max, a light stiff member
            # would loosen every other DOF's velocity error by orders of
            # magnitude: housing accelerations 10x off; docs/planetary.md)
            w_own = np.sqrt(np.clip(np.diag(K), 0.0, None) / np.diag(M))
            vel_scale = pos_scale * np.clip(w_own, 1.0, max(omega_max, 1.0))
        else:
            vel_scale = pos_scale * max(omega_max, 1.0)

        ps_ptr, (ps_el, ps_g) = _csr(ps, 2)
        cg_ptr, (cg_idx, cg_val) = _csr(cg, 2)
        fg_ptr, (fg_idx, fg_val) = _csr(fg, 2)
        i64, f64 = (lambda x: np.array(x, dtype=np.int64)), (lambda x: np.array(x, dtype=np.float64))
        A = A._replace(lin_K=lin_K, lin_C=lin_C, pos_scale=pos_scale, vel_scale=vel_scale,
                       ps_ptr=ps_ptr, ps_el=i64(ps_el), ps_g=f64(ps_g),
                       cg_ptr=cg_ptr, cg_idx=i64(cg_idx), cg_val=f64(cg_val),
                       fg_ptr=fg_ptr, fg_idx=i64(fg_idx), fg_val=f64(fg_val),
                       kx_ff=np.ascontiguousarray(K[np.ix_(free, free)]), kx_diag=np.diag(K).copy())
        for a in A:
            a.setflags(write=False)
        kin = np.zeros(n) if kinematics is None else np.array(kinematics, dtype=float)
        if kin.shape != (n,):
            raise ValueError(f"kinematics has {kin.size} entries; the model has {n} DOFs")
        kin.setflags(write=False)
        return Model(name=self.name, arrays=A, dof_names=tuple(d[0] for d in self._dofs),
                     element_names=tuple(e["name"] for e in self._els), ports=dict(ports),
                     friction_names=tuple(f[7] for f in self._fric),
                     ratio=float(ratio), omega_max=omega_max,
                     kinematics=kin, excitations=tuple(excitations), params=dict(params or {}),
                     layout=layout, packed=pack(A),
                     method=integrator, orbits=tuple(orbits), tunables=tuple(self._tp_values))


def _hysteresis_index(widths) -> list:
    """Each element's hysteresis state (counting the hysteretic ones in order), -1 if none."""
    out, k = [], 0
    for w in widths:
        out.append(k if w > 0.0 else -1)
        k += w > 0.0
    return out


def highest_frequency(K: np.ndarray, M: np.ndarray) -> float:
    """Largest natural frequency [rad/s] of K x = w^2 M x (M a matrix or its diagonal)."""
    M = np.diag(M) if M.ndim == 1 else M
    L = np.linalg.cholesky(M)
    Li = np.linalg.inv(L)
    w2 = np.linalg.eigvalsh(Li @ K @ Li.T)
    return float(np.sqrt(max(w2.max(), 0.0)))
