"""Right-hand side of the equations of motion, assembled from the components.

For every free DOF i::

    mass[i] * dv_i/dt = Q_i(q, v) + u_i

with ``Q`` the generalised forces of all force elements and friction elements
and ``u`` the external forces of the step. A prescribed DOF has dv/dt = 0;
the source holding it supplies the reaction ``-(Q_i + u_i)``.
See docs/engine.md for the element equations.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .elements import KIND_ECCENTRIC, KIND_ORBIT_MESH, KIND_RADIAL, KIND_UNBALANCE
from .packing import unpack
from .laws import (contact_force, curve_energy, curve_force, curve_slope, dead_zone,
                   friction_force, loss_factor)

from .codes import (EL_DEFLECTION, EL_DEPTH, EL_FORCE, EL_FX, EL_FY, EL_KSCALE,  # noqa: F401
                    EL_RATE, EL_REGION, EL_SIDE, EL_STIFFNESS, EL_STIFFNESS_NEG, N_EL_OUT)


@njit(inline="always")
def _combination(A, c, y, n):
    """Value and rate of linear combination ``c`` of the coordinates."""
    val = A.cmb_off[c]
    rate = 0.0
    for j in range(A.cmb_ptr[c], A.cmb_ptr[c + 1]):
        d = A.cmb_dof[j]
        val += A.cmb_coef[j] * y[d]
        rate += A.cmb_coef[j] * y[n + d]
    return val, rate


@njit
def law_region(s, side, fc, fd, has_gap, s1, s2):
    """Index of the smooth branch an element's law is on: contact side, the
    ElastoBacklash damper branch (released / spring+damper / damper limited)
    and the curve segment. The force is smooth while the index stays the same;
    the integrator stops exactly where it changes."""
    a = abs(s)
    seg = 0 if a <= s1 else (1 if a <= s2 else 2)
    if not has_gap:
        return seg
    mode = 0
    if side > 0:
        mode = 0 if fc + fd <= 0.0 else (1 if fd < fc else 2)
    elif side < 0:
        mode = 0 if fc + fd >= 0.0 else (1 if fd > fc else 2)
    return 9 * (side + 1) + 3 * mode + seg


@njit(inline="always")
def _radial_bearing(A, e, y, n, Q, el_out):
    """Isotropic 2-D bearing (RADIAL) and a body on a crank's eccentric
    (ECCENTRIC): deflection vector (dx, dy) from the element's terms and its y
    combination, for ECCENTRIC less the eccentric's centre e (cos, sin)(theta +
    phase) at the actual crank angle theta. A RADIAL support of a member
    measured in a turning frame (el_ref[e, 0]: the frame angle's combination)
    damps the inertial rate (dx', dy') + W (-dy, dx) and puts the force's
    moment dx fy - dy fx on the frame's rotation. With radial clearance c > 0 the
    force acts along the deflection only beyond c (ElastoBacklash damping on
    the radial rate); without clearance it is a linear 2-D spring-damper. An
    eccentric's force also turns the crank: Q_theta -= F . d(deflection)/d(theta).
    Returns (p_diss, 0)."""
    dx = A.el_e0[e]
    dxd = 0.0
    for j in range(A.el_ptr[e], A.el_ptr[e + 1]):
        dx += A.el_coef[j] * y[A.el_dof[j]]
        dxd += A.el_coef[j] * y[n + A.el_dof[j]]
    c = A.el_ycmb[e]
    dy, dyd = _combination(A, c, y, n)
    crank = -1
    gxc = 0.0
    gyc = 0.0
    if A.el_kind[e] == KIND_ECCENTRIC:
        crank = A.el_ref[e, 0]
        ecc = A.el_par[e, 0]
        ang = y[crank] + A.el_par[e, 1]
        ca, sa = math.cos(ang), math.sin(ang)
        gxc, gyc = ecc * sa, -ecc * ca          # d(dx, dy)/d(theta)
        dx -= ecc * ca
        dy -= ecc * sa
        dxd += gxc * y[n + crank]
        dyd += gyc * y[n + crank]
    frame = A.el_ref[e, 0] if A.el_kind[e] == KIND_RADIAL else -1
    if frame >= 0:      # a member measured in a turning frame on a housing-fixed support
        _, om = _combination(A, frame, y, n)
        dxd -= om * dy
        dyd += om * dx
    r = math.sqrt(dx * dx + dy * dy)
    gap = A.el_gap[e]
    k = A.el_k[e, 0]
    damp = A.el_damp[e]
    rd = (dx * dxd + dy * dyd) / r if r > 0.0 else 0.0
    if gap > 0.0:
        s, side = dead_zone(r, gap)
        fc = k * s
        fd = 0.0 if side == 0 else damp * rd
        f = contact_force(fc, fd, side, True)
        fx = f * dx / r if side != 0 else 0.0
        fy = f * dy / r if side != 0 else 0.0
        p_diss = (f - fc) * rd
        region = law_region(s, side, fc, fd, True, math.inf, math.inf)
    else:
        side = 1
        s = r
        fx = k * dx + damp * dxd
        fy = k * dy + damp * dyd
        f = math.sqrt(fx * fx + fy * fy)
        p_diss = damp * (dxd * dxd + dyd * dyd)
        region = 0
    for j in range(A.el_ptr[e], A.el_ptr[e + 1]):
        Q[A.el_dof[j]] -= fx * A.el_coef[j]
    for j in range(A.cmb_ptr[c], A.cmb_ptr[c + 1]):
        Q[A.cmb_dof[j]] -= fy * A.cmb_coef[j]
    if crank >= 0:
        Q[crank] -= fx * gxc + fy * gyc
    if frame >= 0:      # a virtual frame rotation turns the member with it: the force's moment
        tq = dx * fy - dy * fx
        for j in range(A.cmb_ptr[frame], A.cmb_ptr[frame + 1]):
            Q[A.cmb_dof[j]] -= tq * A.cmb_coef[j]
    el_out[e, EL_FX] = fx
    el_out[e, EL_FY] = fy
    el_out[e, EL_DEFLECTION] = r
    el_out[e, EL_FORCE] = f
    el_out[e, EL_SIDE] = side
    el_out[e, EL_KSCALE] = 1.0
    el_out[e, EL_RATE] = rd
    el_out[e, EL_STIFFNESS] = 0.0 if side == 0 else k
    el_out[e, EL_REGION] = region
    return p_diss, 0.0


@njit(inline="always")
def _unbalance(A, e, y, n, Q, el_out, acc, with_acc):
    """Point mass m at radius r on a shaft (angle theta + phase): the forces
    its motion puts on the shaft beyond the constant inertias the builder
    added (m r^2 on the shaft, m on a moving centre), from Lagrange's
    equations of the point: on the centre
    F_x = m r (w^2 cos + dw/dt sin), F_y = m r (w^2 sin - dw/dt cos), and on
    the shaft, while the centre accelerates, tau = m r (a_x sin - a_y cos).
    Without ``with_acc`` only the centrifugal part (``internal_forces`` knows
    no accelerations); ``rhs`` adds the acceleration terms in a second pass
    from the first pass's accelerations ``acc`` (first order in m r / M).
    Returns (0, 0)."""
    th = A.el_ref[e, 0]
    cx, cy = A.el_ref[e, 1], A.el_ref[e, 2]
    mr = A.el_par[e, 0]
    ang = y[th] + A.el_par[e, 1]
    ca, sa = math.cos(ang), math.sin(ang)
    w = y[n + th]
    fx = mr * w * w * ca
    fy = mr * w * w * sa
    if with_acc:
        al = acc[th]
        fx += mr * al * sa
        fy -= mr * al * ca
    if cx >= 0:
        Q[cx] += fx
        Q[cy] += fy
        if with_acc:
            Q[th] += mr * (acc[cx] * sa - acc[cy] * ca)
    el_out[e, EL_FX] = fx
    el_out[e, EL_FY] = fy
    el_out[e, EL_DEFLECTION] = 0.0
    el_out[e, EL_FORCE] = math.sqrt(fx * fx + fy * fy)
    el_out[e, EL_SIDE] = 1
    el_out[e, EL_KSCALE] = 1.0
    el_out[e, EL_RATE] = 0.0
    el_out[e, EL_STIFFNESS] = 0.0
    el_out[e, EL_REGION] = 0
    return 0.0, 0.0


@njit(inline="always")
def force_element(A, e, y, n, Q, el_out):
    """Add element ``e``'s generalised forces at state ``y`` to ``Q`` and write
    its row of ``el_out``, by its kind. Returns (dissipated power, parametric
    power)."""
    kind = A.el_kind[e]
    if kind == KIND_RADIAL or kind == KIND_ECCENTRIC:
        return _radial_bearing(A, e, y, n, Q, el_out)
    if kind == KIND_UNBALANCE:
        return _unbalance(A, e, y, n, Q, el_out, y, False)
    if kind == KIND_ORBIT_MESH:
        return _orbit_mesh(A, e, y, n, Q, el_out)
    return _linear_element(A, e, y, n, Q, el_out)


@njit(inline="always")
def _orbit_geometry(A, e, y, n):
    """Polar geometry of an orbit mesh's ring centre about its pinion centre:
    (rx, ry, a, beta, a_dot, beta_dot, cos alpha(a), sin alpha(a),
    beta - theta_ref), (rx, ry) the ring centre relative to the pinion centre,
    beta unwrapped next to the reference angle theta_ref (the crank angle plus
    the eccentric's phase), so it turns continuously through any number of
    revolutions; sin alpha is NaN inside the base-radius difference (no
    involute contact)."""
    rx, rxd = _combination(A, A.el_ref[e, 0], y, n)
    ry, ryd = _combination(A, A.el_ref[e, 1], y, n)
    ref, _ = _combination(A, A.el_ref[e, 2], y, n)
    a2 = rx * rx + ry * ry
    a = math.sqrt(a2)
    rel = math.atan2(ry, rx) - ref
    rel -= 2.0 * math.pi * math.floor(rel / (2.0 * math.pi) + 0.5)
    beta = ref + rel
    ad = (rx * rxd + ry * ryd) / a
    bd = (rx * ryd - ry * rxd) / a2
    ca = A.el_par[e, 0] / a
    sa = math.sqrt(1.0 - ca * ca) if ca < 1.0 else math.nan
    return rx, ry, a, beta, ad, bd, ca, sa, rel


@njit(inline="always")
def _orbit_mesh(A, e, y, n, Q, el_out):
    """Internal involute mesh whose ring centre orbits the pinion centre
    (ORBIT_MESH, docs/engine.md). With (a, beta) the ring centre's polar
    coordinates about the pinion centre and c = r_b2 - r_b1, the + and - flank
    deflections are d+- = d_mid +- w(a), d_mid = c . q + e0 + c beta + TE,
    w(a) = c (inv alpha(a) - inv_ref), cos alpha(a) = c / a: exact for rigid
    involutes, so the line of action turns with the line of centres and the
    backlash follows the centre distance. Each flank is a one-sided
    ElastoBacklash contact beyond the half gap. The ripple and TE phases are
    their combinations plus z (beta - theta_ref). Returns (p_diss, p_par)."""
    c_rb = A.el_par[e, 0]
    zb = A.el_par[e, 2]
    rx, ry, a, beta, ad, bd, ca, sa, rel = _orbit_geometry(A, e, y, n)
    if ca < 1.0:
        alpha = math.acos(ca)
        w = c_rb * (math.tan(alpha) - alpha - A.el_par[e, 1])
    else:
        w = math.nan
    wd = sa * ad
    kscale = 1.0
    kdot = 0.0
    if A.el_rp_ptr[e + 1] > A.el_rp_ptr[e]:
        psi, psid = _combination(A, A.el_phase[e], y, n)
        psi += zb * rel
        for r in range(A.el_rp_ptr[e], A.el_rp_ptr[e + 1]):
            arg = A.rp_order[r] * psi + A.rp_ph[r]
            kscale += A.rp_amp[r] * math.cos(arg)
            kdot -= A.rp_amp[r] * A.rp_order[r] * math.sin(arg) * psid
    d = A.el_e0[e] + c_rb * beta
    dd = c_rb * bd
    te_b = 0.0          # dTE/dbeta
    for r in range(A.el_te_ptr[e], A.el_te_ptr[e + 1]):
        psi, psid = _combination(A, A.te_cmb[r], y, n)
        arg = A.te_order[r] * (psi + zb * rel) + A.te_ph[r]
        g = A.te_amp[r] * A.te_order[r] * math.cos(arg)
        d += A.te_amp[r] * math.sin(arg)
        dd += g * (psid + zb * bd)
        te_b += g * zb
    for j in range(A.el_ptr[e], A.el_ptr[e + 1]):
        d += A.el_coef[j] * y[A.el_dof[j]]
        dd += A.el_coef[j] * y[n + A.el_dof[j]]
    gap = A.el_gap[e]
    k1 = A.el_k[e, 0] * kscale
    k2 = A.el_k[e, 1] * kscale
    k3 = A.el_k[e, 2] * kscale
    s1 = A.el_s[e, 0]
    s2 = A.el_s[e, 1]
    damp = A.el_damp[e]
    dp, dm = d + w, d - w
    sp = dp - gap if dp > gap else 0.0
    sm = dm + gap if dm < -gap else 0.0
    side_p = 1 if dp > gap else 0
    side_m = -1 if dm < -gap else 0
    fcp = curve_force(sp, k1, k2, k3, s1, s2)
    fcm = curve_force(sm, k1, k2, k3, s1, s2)
    fdp = damp * (dd + wd) if side_p != 0 else 0.0
    fdm = damp * (dd - wd) if side_m != 0 else 0.0
    fp = contact_force(fcp, fdp, side_p, True)
    fm = contact_force(fcm, fdm, side_m, True)
    f = fp + fm
    # d(d+-)/d(rx, ry) = (c + dTE/dbeta) dbeta/dr +- sin(alpha) da/dr
    cb = (c_rb + te_b) / (a * a)
    frx = f * cb * (-ry) + (fp - fm) * sa * rx / a
    fry = f * cb * rx + (fp - fm) * sa * ry / a
    cx, cy, cr = A.el_ref[e, 0], A.el_ref[e, 1], A.el_ref[e, 2]
    for j in range(A.cmb_ptr[cx], A.cmb_ptr[cx + 1]):
        Q[A.cmb_dof[j]] -= frx * A.cmb_coef[j]
    for j in range(A.cmb_ptr[cy], A.cmb_ptr[cy + 1]):
        Q[A.cmb_dof[j]] -= fry * A.cmb_coef[j]
    for j in range(A.el_ptr[e], A.el_ptr[e + 1]):
        Q[A.el_dof[j]] -= f * A.el_coef[j]
    for r in range(A.el_te_ptr[e], A.el_te_ptr[e + 1]):
        c = A.te_cmb[r]
        psi, _ = _combination(A, c, y, n)
        g = A.te_amp[r] * A.te_order[r] * math.cos(A.te_order[r] * (psi + zb * rel) + A.te_ph[r])
        for j in range(A.cmb_ptr[c], A.cmb_ptr[c + 1]):
            Q[A.cmb_dof[j]] -= f * g * A.cmb_coef[j]
        for j in range(A.cmb_ptr[cr], A.cmb_ptr[cr + 1]):      # TE phase's -z theta_ref
            Q[A.cmb_dof[j]] += f * g * zb * A.cmb_coef[j]
    p_diss = (fp - fcp) * (dd + wd) + (fm - fcm) * (dd - wd)
    p_par = 0.0
    if kdot != 0.0:
        p_par = kdot / kscale * (curve_energy(sp, k1, k2, k3, s1, s2) + curve_energy(sm, k1, k2, k3, s1, s2))
    el_out[e, EL_DEFLECTION] = d
    el_out[e, EL_FORCE] = f
    el_out[e, EL_SIDE] = side_p if side_p != 0 else side_m
    el_out[e, EL_KSCALE] = kscale
    el_out[e, EL_RATE] = dd
    el_out[e, EL_STIFFNESS] = curve_slope(sp, k1, k2, k3, s1, s2) if side_p != 0 else 0.0
    el_out[e, EL_STIFFNESS_NEG] = curve_slope(sm, k1, k2, k3, s1, s2) if side_m != 0 else 0.0
    el_out[e, EL_DEPTH] = w
    el_out[e, EL_REGION] = 32 * law_region(sp, side_p, fcp, fdp, True, s1, s2) + \
        law_region(sm, side_m, fcm, fdm, True, s1, s2)
    el_out[e, EL_FX] = frx
    el_out[e, EL_FY] = fry
    return p_diss, p_par


@njit(inline="always")
def _linear_element(A, e, y, n, Q, el_out):
    """The 1-D element (LINEAR): curve, backlash, ripple, TE, damping, losses."""
    # stiffness factor and its rate from the ripple harmonics (mesh phase)
    kscale = 1.0
    kdot = 0.0
    if A.el_rp_ptr[e + 1] > A.el_rp_ptr[e]:
        psi, psid = _combination(A, A.el_phase[e], y, n)
        for r in range(A.el_rp_ptr[e], A.el_rp_ptr[e + 1]):
            arg = A.rp_order[r] * psi + A.rp_ph[r]
            kscale += A.rp_amp[r] * math.cos(arg)
            kdot -= A.rp_amp[r] * A.rp_order[r] * math.sin(arg) * psid
    # deflection: linear combination + offset + transmission error
    d = A.el_e0[e]
    dd = 0.0
    for r in range(A.el_te_ptr[e], A.el_te_ptr[e + 1]):
        psi, psid = _combination(A, A.te_cmb[r], y, n)
        arg = A.te_order[r] * psi + A.te_ph[r]
        d += A.te_amp[r] * math.sin(arg)
        dd += A.te_amp[r] * A.te_order[r] * math.cos(arg) * psid
    wdrive = 0.0
    for j in range(A.el_ptr[e], A.el_ptr[e + 1]):
        k = A.el_dof[j]
        d += A.el_coef[j] * y[k]
        dd += A.el_coef[j] * y[n + k]
        if A.el_drive[j]:
            wdrive += A.el_coef[j] * y[n + k]
    gap = A.el_gap[e]
    has_gap = gap > 0.0
    s, side = dead_zone(d, gap)
    if not has_gap:
        side = 1 if d >= 0.0 else -1   # always in contact; the side is the load direction
    k1 = A.el_k[e, 0] * kscale
    k2 = A.el_k[e, 1] * kscale
    k3 = A.el_k[e, 2] * kscale
    s1 = A.el_s[e, 0]
    s2 = A.el_s[e, 1]
    fc = curve_force(s, k1, k2, k3, s1, s2)
    fd = 0.0 if (has_gap and side == 0) else A.el_damp[e] * dd
    f = contact_force(fc, fd, side, has_gap)
    g = loss_factor(f, wdrive, A.el_eta[e], A.el_feps[e], A.el_veps[e])
    for j in range(A.el_ptr[e], A.el_ptr[e + 1]):
        k = A.el_dof[j]
        if A.el_drive[j]:
            Q[k] -= f * g * A.el_coef[j]
        else:
            Q[k] -= f * A.el_coef[j]
    # the transmission error moves the contact with the angles it depends on
    for r in range(A.el_te_ptr[e], A.el_te_ptr[e + 1]):
        c = A.te_cmb[r]
        psi, _ = _combination(A, c, y, n)
        grad = A.te_amp[r] * A.te_order[r] * math.cos(A.te_order[r] * psi + A.te_ph[r])
        for j in range(A.cmb_ptr[c], A.cmb_ptr[c + 1]):
            Q[A.cmb_dof[j]] -= f * grad * A.cmb_coef[j]
    p_diss = (f - fc) * dd + (g - 1.0) * f * wdrive
    p_par = kdot / kscale * curve_energy(s, k1, k2, k3, s1, s2) if kdot != 0.0 else 0.0
    el_out[e, EL_DEFLECTION] = d
    el_out[e, EL_FORCE] = f
    el_out[e, EL_SIDE] = side
    el_out[e, EL_KSCALE] = kscale
    el_out[e, EL_RATE] = dd
    el_out[e, EL_STIFFNESS] = 0.0 if (has_gap and side == 0) else curve_slope(s, k1, k2, k3, s1, s2)
    el_out[e, EL_REGION] = law_region(s, side, fc, fd, has_gap, s1, s2)
    el_out[e, EL_FX] = f
    el_out[e, EL_FY] = 0.0
    return p_diss, p_par


@njit
def internal_forces(A, y, Q, el_out):
    """Fill ``Q`` with the generalised forces of all elements at state ``y``.

    Writes deflection, force, contact side, stiffness factor, deflection rate,
    current stiffness and law branch of each element into ``el_out``. Returns
    the dissipated power and the power pumped in by parametric stiffness.
    Allocation-free: it runs seven times per integrator step.
    """
    n = A.mass.shape[0]
    n_el = A.el_eta.shape[0]
    for i in range(n):
        Q[i] = A.bias[i]
    p_diss = 0.0
    p_par = 0.0
    for e in range(n_el):
        pd, pp = force_element(A, e, y, n, Q, el_out)
        p_diss += pd
        p_par += pp
    for r in range(A.fr_cv.shape[0]):
        w = 0.0
        for j in range(A.fr_ptr[r], A.fr_ptr[r + 1]):
            w += A.fr_coef[j] * y[n + A.fr_dof[j]]
        tau = friction_force(w, A.fr_cv[r], A.fr_tc[r], A.fr_ueps[r])
        for j in range(A.fr_ptr[r], A.fr_ptr[r + 1]):
            Q[A.fr_dof[j]] -= tau * A.fr_coef[j]
        p_diss += tau * w
    # rotating frames: Coriolis 2 m W x v_rel and centrifugal m W^2 r from the
    # frame's actual angular speed W, and on the frame's rotation the reaction
    # -2 m W r.v_rel (the kinetic energy's d/dt dT/dW). The Euler term
    # m dW/dt x r is the constant mass coupling for the nominal offset; its
    # small-deflection part is not here (docs/engine.md)
    p_frame = 0.0
    for r in range(A.fm_x.shape[0]):
        c = A.fm_cmb[r]
        _, om = _combination(A, c, y, n)
        ix, iy = A.fm_x[r], A.fm_y[r]
        px, py = y[ix] + A.fm_ox[r], y[iy] + A.fm_oy[r]
        vx, vy = y[n + ix], y[n + iy]
        m = A.fm_mass[r]
        fx = m * (2.0 * om * vy + om * om * px)
        fy = m * (-2.0 * om * vx + om * om * py)
        Q[ix] += fx
        Q[iy] += fy
        tau = -2.0 * m * om * (px * vx + py * vy)
        for j in range(A.cmb_ptr[c], A.cmb_ptr[c + 1]):
            Q[A.cmb_dof[j]] += tau * A.cmb_coef[j]
        p_frame += fx * vx + fy * vy + tau * om
    return p_diss, p_par, p_frame


@njit
def rhs(A, y, u, dy, Q, el_out):
    """Time derivative ``dy`` of the state vector (see model.py for layout)."""
    n = A.mass.shape[0]
    p_diss, p_par, p_frame = internal_forces(A, y, Q, el_out)
    dy[3 * n] = p_diss
    dy[3 * n + 1] = p_par
    dy[3 * n + 2] = p_frame
    _accelerations(A, y, u, Q, dy)
    # unbalances: their acceleration terms from the first pass's accelerations
    again = False
    for e in range(A.el_kind.shape[0]):
        if A.el_kind[e] == KIND_UNBALANCE:
            th, cx, cy = A.el_ref[e, 0], A.el_ref[e, 1], A.el_ref[e, 2]
            mr, ang = A.el_par[e, 0], y[th] + A.el_par[e, 1]
            if cx >= 0:   # take the centrifugal part out again: _unbalance adds it whole
                w = y[n + th]
                Q[cx] -= mr * w * w * math.cos(ang)
                Q[cy] -= mr * w * w * math.sin(ang)
            _unbalance(A, e, y, n, Q, el_out, dy[n:2 * n].copy(), True)
            again = again or cx >= 0
    if again:
        _accelerations(A, y, u, Q, dy)


@njit
def _accelerations(A, y, u, Q, dy):
    """dy's q, v and external-work rows from the forces ``Q``."""
    n = A.mass.shape[0]
    if A.mfull.shape[0] > 0:
        _coupled_accelerations(A, y, u, Q, dy)
        return
    for i in range(n):
        v = y[n + i]
        dy[i] = v
        if A.prescribed[i]:
            dy[n + i] = 0.0
            dy[2 * n + i] = -Q[i] * v
        else:
            dy[n + i] = (Q[i] + u[i]) / A.mass[i]
            dy[2 * n + i] = u[i] * v


@njit
def _coupled_accelerations(A, y, u, Q, dy):
    """M a = Q + u with a constant non-diagonal mass matrix: a_f = M_ff^-1 (Q + u)_f
    for the free DOFs, a = 0 for prescribed ones, whose sources supply
    R_p = (M a)_p - Q_p - u_p; source power (u_p + R_p) v_p = ((M a)_p - Q_p) v_p."""
    n = A.mass.shape[0]
    for i in range(n):
        dy[i] = y[n + i]
        if A.prescribed[i]:
            dy[n + i] = 0.0
            continue
        acc = 0.0
        for j in range(n):
            if not A.prescribed[j]:
                acc += A.minv[i, j] * (Q[j] + u[j])
        dy[n + i] = acc
    for i in range(n):
        v = y[n + i]
        if A.prescribed[i]:
            ma = 0.0
            for j in range(n):
                ma += A.mfull[i, j] * dy[n + j]
            dy[2 * n + i] = (ma - Q[i]) * v
        else:
            dy[2 * n + i] = u[i] * v


@njit
def energy(A, y):
    """Kinetic plus potential energy [J] at state ``y`` (ripple factor at its
    current value; prescribed DOFs count with their inertia too)."""
    n = A.mass.shape[0]
    n_el = A.el_eta.shape[0]
    Q = np.zeros(n)
    el_out = np.zeros((n_el, N_EL_OUT))
    internal_forces(A, y, Q, el_out)
    t_kin = 0.0
    if A.mfull.shape[0] > 0:
        for i in range(n):
            for j in range(n):
                t_kin += 0.5 * y[n + i] * A.mfull[i, j] * y[n + j]
    else:
        for i in range(n):
            t_kin += 0.5 * A.mass[i] * y[n + i] ** 2
    for e in range(n_el):
        if A.el_kind[e] == KIND_UNBALANCE and A.el_ref[e, 1] >= 0:
            th, cx, cy = A.el_ref[e, 0], A.el_ref[e, 1], A.el_ref[e, 2]
            ang = y[th] + A.el_par[e, 1]
            # cross term of 1/2 m |v_centre + r w t|^2 (the squares are in the masses)
            t_kin += A.el_par[e, 0] * y[n + th] * (y[n + cy] * math.cos(ang) - y[n + cx] * math.sin(ang))
    v_pot = 0.0
    for i in range(n):
        v_pot -= A.bias[i] * y[i]
    for e in range(n_el):
        ks = el_out[e, EL_KSCALE]
        k1, k2, k3 = A.el_k[e, 0] * ks, A.el_k[e, 1] * ks, A.el_k[e, 2] * ks
        if A.el_kind[e] == KIND_ORBIT_MESH:
            d, w, gap = el_out[e, EL_DEFLECTION], el_out[e, EL_DEPTH], A.el_gap[e]
            sp = d + w - gap if d + w > gap else 0.0
            sm = d - w + gap if d - w < -gap else 0.0
            v_pot += curve_energy(sp, k1, k2, k3, A.el_s[e, 0], A.el_s[e, 1])
            v_pot += curve_energy(sm, k1, k2, k3, A.el_s[e, 0], A.el_s[e, 1])
            continue
        s, _ = dead_zone(el_out[e, EL_DEFLECTION], A.el_gap[e])
        v_pot += curve_energy(s, k1, k2, k3, A.el_s[e, 0], A.el_s[e, 1])
    return t_kin + v_pot



@njit
def elastic_stiffness(A, y, el_out, K):
    """The elastic Jacobian -dQ/dq at ``y`` with every element's *current*
    local stiffness from ``el_out`` (contact state, curve segment, ripple
    factor): sum k g g^T over each element's deflection gradients g (both
    directions of the 2-D kinds, an eccentric's including its crank angle).
    Left out: TE gradients, the geometric stiffness of turning eccentrics and
    rotating frames; the implicit integrators only need it for Newton."""
    n = A.mass.shape[0]
    for i in range(n):
        for j in range(n):
            K[i, j] = 0.0
    for e in range(A.el_eta.shape[0]):
        k = el_out[e, EL_STIFFNESS]
        kind = A.el_kind[e]
        if kind == KIND_ORBIT_MESH:
            _orbit_stiffness(A, e, y, n, k, 1.0, K)
            _orbit_stiffness(A, e, y, n, el_out[e, EL_STIFFNESS_NEG], -1.0, K)
            continue
        if k == 0.0 or kind == KIND_UNBALANCE:
            continue
        for a in range(A.el_ptr[e], A.el_ptr[e + 1]):
            for b in range(A.el_ptr[e], A.el_ptr[e + 1]):
                K[A.el_dof[a], A.el_dof[b]] += k * A.el_coef[a] * A.el_coef[b]
        c = A.el_ycmb[e]
        if kind == KIND_RADIAL or kind == KIND_ECCENTRIC:
            for a in range(A.cmb_ptr[c], A.cmb_ptr[c + 1]):
                for b in range(A.cmb_ptr[c], A.cmb_ptr[c + 1]):
                    K[A.cmb_dof[a], A.cmb_dof[b]] += k * A.cmb_coef[a] * A.cmb_coef[b]
        if kind == KIND_ECCENTRIC:
            cr = A.el_ref[e, 0]
            ang = y[cr] + A.el_par[e, 1]
            gx = A.el_par[e, 0] * math.sin(ang)
            gy = -A.el_par[e, 0] * math.cos(ang)
            for a in range(A.el_ptr[e], A.el_ptr[e + 1]):
                K[A.el_dof[a], cr] += k * A.el_coef[a] * gx
                K[cr, A.el_dof[a]] += k * A.el_coef[a] * gx
            for a in range(A.cmb_ptr[c], A.cmb_ptr[c + 1]):
                K[A.cmb_dof[a], cr] += k * A.cmb_coef[a] * gy
                K[cr, A.cmb_dof[a]] += k * A.cmb_coef[a] * gy
            K[cr, cr] += k * (gx * gx + gy * gy)


@njit(inline="always")
def _orbit_part(A, e, p, gx, gy):
    """Term range and weight of part p of an orbit mesh's flank gradient:
    0 its own terms (weight 1), 1 the x combination (gx), 2 the y one (gy)."""
    if p == 0:
        return A.el_ptr[e], A.el_ptr[e + 1], 1.0
    c = A.el_ref[e, p - 1]
    return A.cmb_ptr[c], A.cmb_ptr[c + 1], gx if p == 1 else gy


@njit(inline="always")
def _orbit_term(A, e, p, j):
    """(dof, coefficient) of term j of part p (see :func:`_orbit_part`)."""
    if p == 0:
        return A.el_dof[j], A.el_coef[j]
    return A.cmb_dof[j], A.cmb_coef[j]


@njit
def _orbit_stiffness(A, e, y, n, k, sign, K):
    """k g g^T of one flank (sign +1 or -1) of an orbit mesh, g its deflection
    gradient at y (TE gradients left out, as for every kind)."""
    if k == 0.0:
        return
    rx, ry, a, _, _, _, _, sa, _ = _orbit_geometry(A, e, y, n)
    cb = A.el_par[e, 0] / (a * a)
    gx = -cb * ry + sign * sa * rx / a
    gy = cb * rx + sign * sa * ry / a
    for p in range(3):
        lo, hi, wp = _orbit_part(A, e, p, gx, gy)
        for ja in range(lo, hi):
            da, ca = _orbit_term(A, e, p, ja)
            for q in range(3):
                lo2, hi2, wq = _orbit_part(A, e, q, gx, gy)
                for jb in range(lo2, hi2):
                    db, cq = _orbit_term(A, e, q, jb)
                    K[da, db] += k * wp * ca * wq * cq


@njit
def regions(A, y, elements, n_elements, out, Q, el_out):
    """Branch index (see :func:`law_region`) at state ``y`` of the first
    ``n_elements`` elements listed in ``elements``, into ``out[e]``
    (``Q`` and ``el_out`` are scratch arrays)."""
    n = A.mass.shape[0]
    for k in range(n_elements):
        e = elements[k]
        force_element(A, e, y, n, Q, el_out)
        out[e] = int(el_out[e, EL_REGION])


@njit
def internal_forces_packed(F, I, y, Q, el_out):
    return internal_forces(unpack(F, I), y, Q, el_out)


@njit
def energy_packed(F, I, y):
    return energy(unpack(F, I), y)


@njit
def rhs_packed(F, I, y, u, dy, Q, el_out):
    rhs(unpack(F, I), y, u, dy, Q, el_out)
