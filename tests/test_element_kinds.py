"""The element kinds the next reducers need, each against an analytic
expectation: a spiral-bevel mesh from direction cosines (3-D builder
component), a body on a crank's eccentric, a rotating unbalance."""
import cmath
import math

import numpy as np
import pytest
from helpers import orbit_rattle

from reducer_fmu import State, simulate, step
from reducer_fmu.engine import simulate as sim
from reducer_fmu.engine.builder import Curve, ModelBuilder
from reducer_fmu.engine.elements import KIND_ECCENTRIC, KIND_LINEAR, KIND_UNBALANCE
from reducer_fmu.engine.equilibrium import static_equilibrium
from reducer_fmu.engine.codes import EL_FORCE, EL_FX, EL_FY
from reducer_fmu.engine.spatial import bearing3d, bevel_contact, body3d, mesh3d

DEG = math.pi / 180


@pytest.mark.parametrize("hand", [1, -1])
def test_spiral_bevel_pair_lever_rule_and_thrusts_along_the_direction_cosines(hand):
    """Drive gear (z1 = 17, about z) loaded by T1, driven gear (z2 = 43, about
    x) held: the held gear reacts T1 z2 / z1 (lever rule from the tooth counts),
    and the drive gear's bearings carry the mesh force along the direction
    cosines: tangential W_t = T1 / R1, radial and axial thrusts by the textbook
    spiral-bevel formulas W_r = W_t (tan a cos d + h sin b sin d) / cos b,
    W_a = W_t (h sin b cos d - tan a sin d) / cos b."""
    z1, z2, m, a, b_sp = 17, 43, 3e-3, 20 * DEG, 35 * DEG
    n, r1, r2, delta = bevel_contact(z1, z2, m, a, b_sp, hand)
    b = ModelBuilder("bevel")
    g1 = body3d(b, "drive", 0.5, 1e-4, axis="z")
    g2 = body3d(b, "driven", 2.0, 3e-3, axis="x", prescribed=True)
    k_r, k_a = 2e8, 1e8
    bearing3d(b, "drive.bearing", g1, k_r, k_a)
    bearing3d(b, "driven.bearing", g2, k_r, k_a)
    e = mesh3d(b, "mesh", g1, g2, n, r1, r2, Curve.linear(5e8))
    model = b.compile(ports={"input": g1.th, "flange": g2.th}, ratio=-z2 / z1)
    assert model.arrays.el_kind[e] == KIND_LINEAR
    T1 = 50.0
    st = State.initial(model)
    st.u[g1.th] = T1
    static_equilibrium(model, st)
    Q = np.zeros(model.n_dof)
    from reducer_fmu.engine.codes import N_EL_OUT
    from reducer_fmu.engine.ccore import core_of
    el = np.zeros((len(model.element_names), N_EL_OUT))
    core_of(model).internal_forces(st.y, Q, el)
    # lever rule: what holds the driven gear
    assert -Q[g2.th] / T1 == pytest.approx(z2 / z1, rel=1e-9)
    R1 = m * z1 / (2 * math.cos(b_sp))
    W_t = T1 / R1
    F = el[e, EL_FORCE]
    assert F * math.cos(a) * math.cos(b_sp) == pytest.approx(W_t, rel=1e-9)
    # the drive gear's centre moved by -F n / k: bearing reactions along the cosines
    u = st.y[[g1.x, g1.y, g1.z]]
    reaction = np.array([k_r * u[0], k_r * u[1], k_a * u[2]])
    np.testing.assert_allclose(reaction, -F * n, rtol=1e-9, atol=1e-9 * F)
    W_r = W_t * (math.tan(a) * math.cos(delta) + hand * math.sin(b_sp) * math.sin(delta)) / math.cos(b_sp)
    W_a = W_t * (hand * math.sin(b_sp) * math.cos(delta) - math.tan(a) * math.sin(delta)) / math.cos(b_sp)
    assert -reaction[0] == pytest.approx(W_r, rel=1e-9)     # radial: along +x at the contact
    assert -reaction[2] == pytest.approx(W_a, rel=1e-9)     # axial: along the drive axis z
    assert -reaction[1] == pytest.approx(W_t, rel=1e-9)     # tangential


def test_bevel_normal_must_be_a_unit_vector():
    b = ModelBuilder("bad")
    g1, g2 = body3d(b, "a", 1.0, 1e-4), body3d(b, "b", 1.0, 1e-4, axis="x")
    with pytest.raises(ValueError, match="unit vector"):
        mesh3d(b, "mesh", g1, g2, (1.0, 1.0, 0.0), (0, 0, 0), (0, 0, 0), Curve.linear(1e8))


def _eccentric_model(m, e, k, c, w, phase=0.0):
    b = ModelBuilder("eccentric")
    crank = b.body("crank", 1e-3, prescribed=True)
    x = b.body("plate.x", m)
    y = b.body("plate.y", m)
    el = b.eccentric("bearing", [(x, 1.0)], [(y, 1.0)], crank, e, k, damping=c, phase=phase)
    model = b.compile(ports={"input": crank, "flange": crank}, ratio=1.0)
    return model, crank, x, y, el


def test_eccentric_at_constant_speed_carries_m_e_w2_rotating_with_the_crank():
    """A plate of mass m on an eccentric (radius e) through a bearing k, c, the
    crank at constant w: in the steady state the plate whirls with complex
    amplitude Z = e (k + i c w) / (k - m w^2 + i c w), so the bearing force on
    it is -m w^2 Z e^{i theta} (~ m e w^2 for k >> m w^2), turning with the
    crank; the crank's source supplies what the damper dissipates."""
    m, e, k, c, w, phase = 2.0, 1e-3, 1e7, 50.0, 150.0, 0.3
    model, crank, x, y, el = _eccentric_model(m, e, k, c, w, phase)
    assert model.arrays.el_kind[el] == KIND_ECCENTRIC
    Z = e * (k + 1j * c * w) / (k - m * w * w + 1j * c * w)
    st = State.initial(model)
    z0 = Z * cmath.exp(1j * phase)
    st.y[[x, y]] = z0.real, z0.imag
    n = model.n_dof
    st.y[n + crank] = w
    st.y[[n + x, n + y]] = (1j * w * z0).real, (1j * w * z0).imag
    res = simulate(model, 0.1, 1e-3, state=st, tol=1e-9, motion={crank: lambda t: (None, w)})
    for k_out in (10, 55, 100):
        th = res.q[k_out, crank] + phase
        F = -m * w * w * Z * cmath.exp(1j * th)
        fx, fy = _bearing_force(model, res.q[k_out], res.v[k_out], el)
        assert fx == pytest.approx(F.real, rel=1e-6, abs=1e-6 * abs(F))
        assert fy == pytest.approx(F.imag, rel=1e-6, abs=1e-6 * abs(F))
    assert abs(F) == pytest.approx(m * e * w * w, rel=1e-2)
    # power: the crank source supplies the damper's c |w (Z - e)|^2
    p_diss = c * abs(1j * w * (Z - e)) ** 2
    assert res.reaction[-1, crank] * w == pytest.approx(p_diss, rel=1e-5)


def _bearing_force(model, q, v, el):
    from reducer_fmu.engine.codes import N_EL_OUT
    from reducer_fmu.engine.ccore import core_of
    y = np.concatenate([q, v, np.zeros(model.n_dof + 3)])
    Q = np.zeros(model.n_dof)
    out = np.zeros((len(model.element_names), N_EL_OUT))
    core_of(model).internal_forces(y, Q, out)
    # the element pushes the plate with -(fx, fy)
    return -out[el, EL_FX], -out[el, EL_FY]


def _shaft(m_u, r, *, J=1e-3, prescribed=True, centre=None):
    b = ModelBuilder("unbalance")
    th = b.body("shaft", J, prescribed=prescribed)
    c = None
    if centre is not None:
        M, k, damp = centre
        cx, cy = b.body("shaft.x", M), b.body("shaft.y", M)
        b.radial_bearing("bearing", [(cx, 1.0)], [(cy, 1.0)], k, damping=damp)
        c = (cx, cy)
    e = b.unbalance("unbalance", th, m_u, r, centre=c)
    return b.compile(ports={"input": th, "flange": th}, ratio=1.0), th, c, e


def test_unbalance_on_a_held_centre_is_m_r_w2_at_the_actual_angle_and_zero_at_rest():
    m_u, r, w = 0.01, 0.02, 300.0
    model, th, _, e = _shaft(m_u, r)
    assert model.arrays.el_kind[e] == KIND_UNBALANCE
    assert model.arrays.mass[th] == pytest.approx(1e-3 + m_u * r * r)   # the point's inertia
    st = State.initial(model)
    n = model.n_dof
    st.y[n + th] = w
    step(model, st, 0.0123)
    ang = st.y[th]
    assert ang == pytest.approx(w * 0.0123, rel=1e-12)
    assert st.el[e, EL_FX] == pytest.approx(m_u * r * w * w * math.cos(ang), rel=1e-9)
    assert st.el[e, EL_FY] == pytest.approx(m_u * r * w * w * math.sin(ang), rel=1e-9)
    rest = State.initial(model)
    step(model, rest, 0.01)
    assert rest.el[e, EL_FORCE] == 0.0


def test_unbalance_tangential_part_under_acceleration():
    """Free shaft J + m r^2 under torque T: dw/dt = T / (J + m r^2) and the
    housing feels m r (w^2 cos + dw/dt sin, w^2 sin - dw/dt cos)."""
    m_u, r, J, T = 0.01, 0.02, 1e-3, 0.5
    model, th, _, e = _shaft(m_u, r, J=J, prescribed=False)
    st = State.initial(model)
    st.u[th] = T
    step(model, st, 0.05)
    al = T / (J + m_u * r * r)
    w, ang = st.y[model.n_dof + th], st.y[th]
    assert w == pytest.approx(al * 0.05, rel=1e-9)
    from reducer_fmu.engine.simulate import accelerations
    accelerations(model, st)            # rhs refreshes el with the acceleration terms
    from reducer_fmu.engine.codes import N_EL_OUT
    from reducer_fmu.engine.ccore import core_of
    dy = np.zeros(model.n_state)
    Q = np.zeros(model.n_dof)
    out = np.zeros((len(model.element_names), N_EL_OUT))
    core_of(model).rhs(st.y, st.u, dy, Q, out)
    assert out[e, EL_FX] == pytest.approx(m_u * r * (w * w * math.cos(ang) + al * math.sin(ang)), rel=1e-9)
    assert out[e, EL_FY] == pytest.approx(m_u * r * (w * w * math.sin(ang) - al * math.cos(ang)), rel=1e-9)


def test_unbalance_whirl_of_an_elastically_held_shaft():
    """Jeffcott rotor: shaft at constant w on a bearing k, c, centre mass M:
    the centre whirls with amplitude m r w^2 / |k - (M + m) w^2 + i c w|."""
    m_u, r, w, M, k, c = 0.02, 0.01, 400.0, 1.0, 4e5, 40.0
    model, th, (cx, cy), e = _shaft(m_u, r, centre=(M, k, c))
    assert model.arrays.mass[cx] == pytest.approx(M + m_u)
    X = m_u * r * w * w / (k - (M + m_u) * w * w + 1j * c * w)
    st = State.initial(model)
    n = model.n_dof
    st.y[[cx, cy]] = X.real, X.imag
    st.y[[n + cx, n + cy]] = (1j * w * X).real, (1j * w * X).imag
    st.y[n + th] = w
    res = simulate(model, 0.2, 1e-3, state=st, tol=1e-9, motion={th: lambda t: (None, w)})
    z = res.q[:, cx] + 1j * res.q[:, cy]
    expected = X * np.exp(1j * res.q[:, th])
    assert np.max(np.abs(z - expected)) <= 1e-6 * abs(X)


def _orbit_pair(z1=51, z2=53, m=4e-3, e=5.2e-3, alpha0=20 * DEG, a_ref=None, backlash=0.0, k=1.4e9):
    """Pinion (angle phi, centre held) inside a non-rotating ring whose centre
    (x, y, plus its rotation g) orbits at radius e on a prescribed crank
    (angle th); the ring is free: its own coordinates measure from the
    assembly point (e, 0)."""
    rb1, rb2 = m * z1 / 2 * math.cos(alpha0), m * z2 / 2 * math.cos(alpha0)
    b = ModelBuilder("orbit")
    th = b.body("crank", 1e-3, prescribed=True)
    phi = b.body("pinion", 0.2)
    x, y, g = b.body("ring.x", 30.0), b.body("ring.y", 30.0), b.body("ring.g", 1.0)
    el = b.orbit_mesh("mesh", [(phi, rb1), (g, -rb2)], ([(x, 1.0)], e), ([(y, 1.0)], 0.0),
                      ([(th, 1.0)], 0.0), (rb1, rb2), a_ref or e, Curve.linear(k), backlash=backlash)
    model = b.compile(ports={"input": th, "flange": phi}, ratio=-z1 / (z2 - z1))
    return model, el, (th, phi, x, y, g), (rb1, rb2)


def _rigid(model, dofs, theta, e, z1=51, z2=53):
    th, phi, x, y, g = dofs
    st = State.initial(model)
    st.y[th] = theta
    st.y[phi] = -theta * (z2 - z1) / z1
    st.y[x], st.y[y] = e * math.cos(theta) - e, e * math.sin(theta)
    return st


def test_orbit_mesh_is_undeflected_along_the_rigid_orbit_and_pushes_along_the_turning_line_of_action():
    """Ring centre on its orbit at crank angle theta, pinion at -theta (z2 - z1)/z1
    (the internal pair's kinematics): zero deflection at every angle. Pushing
    the pinion by a small extra angle: the force on the pinion centre has
    magnitude F, lies at the working pressure angle from the tangent of the
    line of centres (so it turns with the crank), and the pinion's torque is
    F r_b1 (the ring's F r_b2)."""
    e = 5.2e-3
    model, el, dofs, (rb1, rb2) = _orbit_pair(e=e)
    th, phi, x, y, g = dofs
    alpha_w = math.acos((rb2 - rb1) / e)
    for theta in np.linspace(0.0, 4 * math.pi, 17):
        st = _rigid(model, dofs, theta, e)
        p = sim.probe(model, st)
        assert abs(p.deflection[el]) < 1e-15 and abs(p.force[el]) < 1e-3
        st.y[phi] += 1e-6
        p = sim.probe(model, st)
        F = p.force[el]
        assert F == pytest.approx(1.4e9 * rb1 * 1e-6, rel=1e-6)
        assert -p.Q[phi] == pytest.approx(F * rb1, rel=1e-9)
        assert p.Q[g] == pytest.approx(F * rb2, rel=1e-9)
        fx, fy = -p.Q[x], -p.Q[y]                 # force on the pinion = - force on the ring
        u = np.array([math.cos(theta), math.sin(theta)])
        t = np.array([-u[1], u[0]])
        f = np.array([fx, fy])
        assert np.hypot(fx, fy) == pytest.approx(F, rel=1e-9)
        assert abs(f @ t) == pytest.approx(F * math.cos(alpha_w), rel=1e-9)
        assert abs(f @ u) == pytest.approx(F * math.sin(alpha_w), rel=1e-9)


def test_orbit_mesh_backlash_follows_the_centre_distance_by_the_involute_function():
    """Zero-backlash centre distance a0 (profile-shifted pair): at the orbit
    radius e < a0 each flank has the clearance c (inv alpha(a0) - inv alpha(e))
    along the line of action (c = r_b2 - r_b1). Found by turning the pinion
    until each flank touches."""
    e, a0 = 5.2e-3, 5.2207e-3
    model, el, dofs, (rb1, rb2) = _orbit_pair(e=e, a_ref=a0)
    c = rb2 - rb1

    def inv(a):
        al = math.acos(c / a)
        return math.tan(al) - al

    expect = c * (inv(a0) - inv(e))
    st = _rigid(model, dofs, 0.7, e)
    for sign in (1.0, -1.0):
        lo, hi = 0.0, 1e-3
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            s = st.copy()
            s.y[dofs[1]] += sign * mid / rb1
            (lo, hi) = (lo, mid) if sim.probe(model, s).side[el] != 0 else (mid, hi)
        assert hi == pytest.approx(expect, rel=1e-6)
    assert expect == pytest.approx(math.sin(math.acos(c / e)) * (a0 - e), rel=0.01)


def test_orbit_mesh_free_ring_and_pinion_keep_their_energy():
    """Ring (free x, y, rotation) and pinion (free) on a crank turning at a
    constant speed through its eccentric bearing, no damping: the mesh forces
    are conservative, so kinetic + potential energy changes only by the work
    the crank's source does, to the integration tolerance."""
    model, st, el, th, phi = orbit_rattle()
    E0 = sim.total_energy(model, st)
    f_max = 0.0
    for _ in range(200):
        assert step(model, st, 1e-4, tol=1e-9) == 0
        f_max = max(f_max, abs(sim.probe(model, st).force[el]))
    n = model.n_dof
    W_src = st.y[2 * n + th]
    assert f_max > 10.0                      # the flanks did meet
    assert sim.total_energy(model, st) - E0 == pytest.approx(W_src, abs=1e-6 * abs(W_src) + 1e-9)


@pytest.mark.parametrize("in_frame", [False, True])
def test_housing_support_damps_the_inertial_velocity_of_a_member_measured_in_a_turning_frame(in_frame):
    """A 2 kg mass on a housing-fixed isotropic spring-damper, its position
    measured in a frame turning at 300 rad/s (a planetary's sun or ring in the
    carrier frame), against the same mass in fixed coordinates: the damper
    acts on the housing-relative (inertial) velocity, so rotated back the
    motions agree. Damping the frame-relative velocity instead drags the mass
    round with the frame. The damper's reaction on the frame's rotation (a
    member measured in the frame turns with it under a virtual frame rotation)
    closes the energy balance."""
    k, c, m_, W = 2e6, 400.0, 2.0, 300.0

    def model(frame):
        b = ModelBuilder("support")
        th = b.body("frame", 1.0, prescribed=True)
        x, y = b.body("x", m_), b.body("y", m_)
        if frame:
            b.rotating_frame(x, y, m_, [(th, 1.0)])
        b.radial_bearing("support", [(x, 1.0)], [(y, 1.0)], k, damping=c,
                         frame=[(th, 1.0)] if frame else None)
        return b.compile(ports={"input": th, "flange": th}, ratio=1.0), th, x, y

    r0, v0, T = 1e-4, 0.05, 0.02
    mi, thi, xi, yi = model(False)
    si = State.initial(mi)
    si.y[xi], si.y[mi.n_dof + yi] = r0, v0
    mf, thf, xf, yf = model(in_frame)
    sf = State.initial(mf)
    sf.y[xf] = r0
    sf.y[mf.n_dof + thf] = W if in_frame else 0.0
    sf.y[mf.n_dof + yf] = v0 - (W * r0 if in_frame else 0.0)     # frame-relative velocity
    for _ in range(200):
        assert step(mi, si, T / 200, tol=1e-10) == 0
        assert step(mf, sf, T / 200, tol=1e-10) == 0
    a = sf.y[thf]
    xr, yr = sf.y[xf], sf.y[yf]
    back = np.array([xr * math.cos(a) - yr * math.sin(a), xr * math.sin(a) + yr * math.cos(a)])
    np.testing.assert_allclose(back, si.y[[xi, yi]], rtol=0, atol=1e-7 * r0)
    if in_frame:        # damping the frame-relative velocity (no frame= on the support) drags it round
        b = ModelBuilder("support-rel")
        th = b.body("frame", 1.0, prescribed=True)
        x, y = b.body("x", m_), b.body("y", m_)
        b.rotating_frame(x, y, m_, [(th, 1.0)])
        b.radial_bearing("support", [(x, 1.0)], [(y, 1.0)], k, damping=c)
        mr = b.compile(ports={"input": th, "flange": th}, ratio=1.0)
        sr = State.initial(mr)
        sr.y[x], sr.y[mr.n_dof + th], sr.y[mr.n_dof + y] = r0, W, v0 - W * r0
        for _ in range(200):
            assert step(mr, sr, T / 200, tol=1e-10) == 0
        a = sr.y[th]
        wrong = np.array([sr.y[x] * math.cos(a) - sr.y[y] * math.sin(a), sr.y[x] * math.sin(a) + sr.y[y] * math.cos(a)])
        assert np.max(np.abs(wrong - si.y[[xi, yi]])) > 1e-2 * r0
    # energy balance of the model as written (docs/engine.md): the frame
    # source's work plus the centrifugal work is the change of energy plus
    # what the damper dissipated
    n = mf.n_dof
    E0 = 0.5 * m_ * (v0 - (W * r0 if in_frame else 0.0)) ** 2 + 0.5 * k * r0 ** 2 + 0.5 * (W if in_frame else 0.0) ** 2
    lhs = sf.y[2 * n:3 * n].sum() + sf.y[3 * n + 1] + sf.y[3 * n + 2]
    rhs = sim.total_energy(mf, sf) - E0 + sf.y[3 * n]
    assert lhs == pytest.approx(rhs, abs=1e-6 * sf.y[3 * n])
