"""Planetary stage laid out from engine components: kinematics, lever rule,
load sharing and Lin & Parker's modal structure."""
import math

import numpy as np
import pytest

from reducer_fmu import State, probe, simulate
from reducer_fmu.engine.builder import ModelBuilder
from reducer_fmu.engine.modes import modes
from reducer_fmu.reducers.planetary_stage import StageSpec, add_stage, rigid_speeds

A24 = math.radians(24.6)


def lin_parker(n_planets=4, **over):
    """Lin & Parker (1999) benchmark set: m_c, m_r, m_s, m_p =
    5.43, 2.35, 0.4, 0.66 kg; I/r^2 = 6.29, 3.0, 0.39, 0.61 kg; alpha 24.6 deg;
    k_sp = k_rp = 5e8 N/m; bearings 1e8 N/m; ring torsional support 1e9 N/m in
    u = r theta units (Lin & Parker's Table 1; sun and carrier rotation free).
    Radii (not part of the set, chosen): pitch 0.05 / 0.03 / 0.11 m."""
    rbs, rbp = 0.05 * math.cos(A24), 0.03 * math.cos(A24)
    rbr = rbs + 2 * rbp
    R = (rbs + rbp) / math.cos(A24)
    kw = dict(n_planets=n_planets, r_bs=rbs, r_bp=rbp, r_br=rbr, alpha_t=A24,
              m_s=0.4, m_p=0.66, m_c=5.43, m_r=2.35,
              I_s=0.39 * rbs ** 2, I_p=0.61 * rbp ** 2, I_c=6.29 * R ** 2, I_r=3.0 * rbr ** 2,
              k_sp=5e8, k_rp=5e8, k_bearing=1e8, k_sun=1e8, k_carrier=1e8, k_ring=1e8,
              k_ring_tors=1e9 * rbr ** 2)
    kw.update(over)
    return StageSpec(**kw)


def build(spec):
    b = ModelBuilder("stage")
    d = add_stage(b, "s", spec)
    return b.compile(ports={"input": d.sun[2], "flange": d.carrier[2]}, ratio=1 + spec.r_br / spec.r_bs), d


def rigid_rotation(m, spec, d, w_sun):
    """State of the stage turning rigidly with the ring held, sun at
    ``w_sun`` [rad/s], at the assembly position; and the speeds by DOF."""
    w = rigid_speeds(spec, d, w_sun)
    v = np.zeros(m.n_dof)
    for i, val in w.items():
        v[i] = val
    return State.initial(m, v0=v), w


def test_rigid_kinematics_ratio_from_the_base_radii():
    """The rigid motion with w_s / w_c = 1 + r_br / r_bs (ring held, planets
    spinning at -(r_bs/r_bp)(w_s - w_c) relative to the carrier) deflects no mesh."""
    spec = lin_parker()
    m, d = build(spec)
    st, w = rigid_rotation(m, spec, d, 100.0)
    p = probe(m, st)
    # the rigid motion deflects no mesh
    np.testing.assert_allclose(p.deflection[d.meshes_sp + d.meshes_rp], 0.0, atol=1e-15)
    assert w[d.sun[2]] / w[d.carrier[2]] == pytest.approx(1 + spec.r_br / spec.r_bs, rel=1e-14)


def _held_carrier_static(spec, tau=10.0, t_end=0.2):
    spec.carrier_prescribed = True
    spec.zeta_mesh = 0.1
    spec.zeta_bearing = 0.2
    m, d = build(spec)
    st = State.initial(m)
    st.u[d.sun[2]] = tau
    res = simulate(m, t_end, 1e-3, state=st)
    return m, d, res


def test_lever_rule_and_equal_load_sharing():
    """Carrier held, torque on the sun: the carrier carries (1 + r_br/r_bs) x the
    sun torque, every mesh the same force tau / (N r_bs), sun- and ring-side alike."""
    spec = lin_parker(n_planets=3)
    tau = 10.0
    m, d, res = _held_carrier_static(spec, tau)
    i_c = d.carrier[2]
    assert res.reaction[-1, i_c] == pytest.approx(-tau * (1 + spec.r_br / spec.r_bs), rel=1e-6)
    F = res.force[-1]
    f0 = tau / (spec.n_planets * spec.r_bs)
    np.testing.assert_allclose(F[d.meshes_sp], f0, rtol=1e-6)
    np.testing.assert_allclose(F[d.meshes_rp], f0, rtol=1e-6)


@pytest.mark.parametrize("direction", [-1.0, 1.0])
def test_pin_error_shifts_load_as_the_hand_calculation_predicts(direction):
    """Planet 1's pin moved 10 um tangentially. Hand calculation: the sun pushes
    its planets along n_s = (-sin(psi - a), cos(psi - a)), the ring along
    n_r = (-sin(psi + a), cos(psi + a)); a pin shift e t (t the tangential
    direction) changes both deflections of that planet by -e (t . n) = -e cos(a).
    Shifted backwards (against the push) the planet meets the sun first and
    carries more than a third; shifted forwards it carries less; the two other
    planets stay equal."""
    e = 10e-6 * direction
    pin = [(0.0, e), (0.0, 0.0), (0.0, 0.0)]          # planet 1 at psi = 0: tangential = +y
    spec = lin_parker(n_planets=3, pin_errors=tuple(pin))
    m, d, res = _held_carrier_static(spec, tau=50.0)
    F = res.force[-1][d.meshes_sp]
    share = F / F.sum()
    if direction < 0:
        assert share[0] > 1 / 3 + 1e-3
    else:
        assert share[0] < 1 / 3 - 1e-3
    assert share[1] == pytest.approx(share[2], rel=1e-6)      # symmetric about planet 1
    np.testing.assert_allclose(res.force[-1][d.meshes_rp] / res.force[-1][d.meshes_rp].sum(), share,
                               rtol=1e-6)                      # ring side shares alike


def _classify(m, d, shape):
    """Lin & Parker's families from a mode shape: energy share of central-member
    translation and rotation, and whether all planets move alike."""
    central_t = [d.sun[0], d.sun[1], d.carrier[0], d.carrier[1], d.ring[0], d.ring[1]]
    central_r = [d.sun[2], d.carrier[2], d.ring[2]]
    M = m.arrays.mfull if m.arrays.mfull.shape[0] else np.diag(m.arrays.mass)
    e = shape * (M @ shape)
    total = np.abs(e).sum()
    ct, cr = np.abs(e[central_t]).sum() / total, np.abs(e[central_r]).sum() / total
    if ct < 1e-8 and cr < 1e-8:
        return "planet"
    if ct < 1e-8:
        return "rotational"
    if cr < 1e-8:
        return "translational"
    return "mixed"


def test_lin_parker_modal_structure():
    """4 equally spaced planets: 6 distinct rotational modes, 6 degenerate
    translational pairs, N - 3 = 1 planet mode of each of 3 frequencies
    (Lin & Parker 1999); 21 modes in all, no mixed ones."""
    spec = lin_parker(n_planets=4)
    m, d = build(spec)
    md = modes(m)
    f = md.frequencies_hz
    assert len(f) == 21
    kinds = [_classify(m, d, md.shapes[:, k]) for k in range(len(f))]
    assert kinds.count("mixed") == 0
    assert kinds.count("rotational") == 6
    assert kinds.count("translational") == 12
    assert kinds.count("planet") == 3

    def multiplicity(k):
        return int(np.sum(np.abs(f - f[k]) <= 1e-7 * max(f[k], 1.0)))

    for k, kind in enumerate(kinds):
        expected = {"rotational": 1, "translational": 2, "planet": 1}[kind]
        assert multiplicity(k) == expected, (k, kind, f[k])
    assert f[0] == 0.0 and kinds[0] == "rotational"     # free rotation of sun + carrier


@pytest.mark.parametrize("direction", [-1.0, 1.0])
def test_pin_error_load_shift_has_the_hand_calculated_magnitude(direction):
    """Stiff-support limit (sun and carrier centres, ring, planet bearings
    1e6 x stiffer than the meshes; carrier held). The pin shift e moves both
    meshes of planet 1 by -e cos(a); the planet's free rotation balances its
    two mesh forces (F_sp = F_rp, equal k), so each mesh of planet n deflects
    by r_bs theta_s / 2 - delta_n with delta_1 = e cos(a), delta_2,3 = 0.
    With the torque balance T = r_bs sum F_n: F_1 = T / (3 r_bs) - (2/3) k e
    cos(a) and F_2 = F_3 = T / (3 r_bs) + (1/3) k e cos(a)."""
    from reducer_fmu.engine.equilibrium import static_equilibrium
    e, k, T = 0.5e-6 * direction, 5e8, 200.0
    stiff = 1e6 * k
    spec = lin_parker(n_planets=3, pin_errors=((0.0, e), (0.0, 0.0), (0.0, 0.0)),
                      k_bearing=stiff, k_sun=stiff, k_carrier=stiff, k_ring=stiff,
                      k_ring_tors=stiff * 0.1 ** 2,
                      carrier_prescribed=True)
    m, d = build(spec)
    st = State.initial(m)
    st.u[d.sun[2]] = T
    static_equilibrium(m, st)
    F = probe(m, st).force
    f0 = T / (3 * spec.r_bs)
    shift = k * e * math.cos(spec.alpha_t)
    assert F[d.meshes_sp[0]] == pytest.approx(f0 - 2 / 3 * shift, rel=1e-4)
    for n in (1, 2):
        assert F[d.meshes_sp[n]] == pytest.approx(f0 + 1 / 3 * shift, rel=1e-4)
    np.testing.assert_allclose(F[d.meshes_rp], F[d.meshes_sp], rtol=1e-6)   # F_sp = F_rp per planet
    assert abs(shift) / f0 > 0.1                 # the shift is a real share of the load


@pytest.mark.parametrize("eta", [0.98, 0.95])
def test_stage_efficiency_from_the_mesh_efficiencies_in_the_carrier_frame(eta):
    """Sun driven at 100 rad/s, ring held, carrier output, both meshes at
    efficiency eta: in the carrier frame the train is an ordinary one of basic
    ratio z_r/z_s with efficiency eta0 = eta^2 (sun mesh, then ring mesh),
    so Willis' formula gives the stage efficiency (1 + eta0 i0)/(1 + i0),
    i0 = r_br / r_bs. Both speeds held at their rigid values, the carrier
    a little behind so the meshes carry load, the rest at its static
    equilibrium: the sources' powers give the efficiency."""
    from reducer_fmu.engine.equilibrium import static_equilibrium
    spec = lin_parker(n_planets=3, efficiency=eta, sun_prescribed=True, carrier_prescribed=True)
    m, d = build(spec)
    st, w = rigid_rotation(m, spec, d, 100.0)
    st.y[d.carrier[2]] = -2e-5               # the output lags: forward power flow
    static_equilibrium(m, st)
    p = probe(m, st)
    P_in = p.reaction[d.sun[2]] * w[d.sun[2]]
    P_out = -p.reaction[d.carrier[2]] * w[d.carrier[2]]
    assert P_in > 0 and P_out > 0
    i0 = spec.r_br / spec.r_bs
    assert P_out / P_in == pytest.approx((1 + eta ** 2 * i0) / (1 + i0), rel=1e-6)


@pytest.mark.parametrize("mesh", ["sun", "ring"])
def test_planet_mesh_phasing_from_the_geometry_with_teeth_not_divisible_by_the_planets(mesh):
    """z_s = 13, z_r = 47, three equally spaced planets ((z_s + z_r)/3 whole,
    neither count divisible by 3, so the planet phasing shows). Turning the
    carrier by one planet spacing with sun and ring held (their teeth stay in
    space) brings planet 1 to where planet 2 was, against the same teeth: its
    mesh must be exactly where planet 2's was, same stiffness factor and
    same transmission error (Parker & Lin's phasing, sun and ring of
    opposite sense, without using their formula)."""
    from reducer_fmu.engine import elements
    from reducer_fmu.engine.codes import EL_DEFLECTION, EL_KSCALE, N_EL_OUT
    from reducer_fmu.engine.ccore import core_of
    spec = lin_parker(n_planets=3, z_s=13, z_r=47, contact_ratio_sp=1.6, contact_ratio_rp=1.7,
                      te_amp=1e-6, te_gamma_sr=0.3)
    m, d = build(spec)
    meshes = d.meshes_sp if mesh == "sun" else d.meshes_rp

    def state(delta, th0=0.37):
        st = State.initial(m)
        st.y[d.carrier[2]] = th0 + delta
        st.y[d.sun[2]] = 0.11
        st.y[d.ring[2]] = -0.05
        el = np.zeros((len(m.element_names), N_EL_OUT))
        core_of(m).internal_forces(st.y, np.zeros(m.n_dof), el)
        q = st.y[:m.n_dof]
        te = [el[e, EL_DEFLECTION] - elements.gradients(m.arrays, e, q)[0] @ q - m.arrays.el_e0[e]
              for e in meshes]
        return el[meshes, EL_KSCALE], np.array(te)

    k0, te0 = state(0.0)
    k1, te1 = state(2 * math.pi / 3)
    assert np.ptp(k0) > 0.05 and np.ptp(te0) > 1e-7        # the phasing shows
    assert k1[0] == pytest.approx(k0[1], abs=1e-12)
    assert te1[0] == pytest.approx(te0[1], abs=1e-15)


def test_ring_mesh_pressure_angle_from_the_actual_centre_distance():
    """A ring whose base radius is not r_bs + 2 r_bp (profile-shifted, as the
    paper's stage 2 with 84 ring teeth against 21 + 2 x 31): the planet sits at
    the sun pair's centre distance R, so the ring pair works at cos a_rp =
    (r_br - r_bp)/R. Moving a planet radially out by u closes the ring mesh by
    u sin a_rp and opens the sun mesh by u sin a_sp (involute geometry of
    the two pairs)."""
    base = lin_parker(n_planets=3)
    spec = lin_parker(n_planets=3, r_br=base.r_br + 0.004)
    m, d = build(spec)
    R = spec.orbit_radius
    a_rp = math.acos((spec.r_br - spec.r_bp) / R)
    assert abs(a_rp - spec.alpha_t) > math.radians(2)
    u = 1e-6
    for n, psi in enumerate(spec.angles):
        st = State.initial(m)
        xp, yp, _ = d.planets[n]
        st.y[xp], st.y[yp] = u * math.cos(psi), u * math.sin(psi)
        p = probe(m, st)
        assert p.deflection[d.meshes_rp[n]] == pytest.approx(u * math.sin(a_rp), rel=1e-9)
        assert p.deflection[d.meshes_sp[n]] == pytest.approx(-u * math.sin(spec.alpha_t), rel=1e-9)


@pytest.mark.parametrize("member", ["sun", "ring", "planet"])
def test_an_eccentricity_moves_every_mesh_of_the_member_as_shifting_it_would(member):
    """A pitch circle off its axis by e at angle phi (on the member, which is
    turned by th relative to the carrier) is, for the meshes, the member's
    teeth shifted by e (cos, sin)(th + phi) in the carrier frame: every mesh
    deflection of the eccentric model equals that of the exact model with the
    member translated so (for a planet, each planet by its own offset)."""
    from reducer_fmu.engine.codes import EL_DEFLECTION, N_EL_OUT
    from reducer_fmu.engine.ccore import core_of
    e, phi = 7e-6, 0.6
    angles = {"sun": 0.9, "ring": -0.4, "planet": 2.2}

    def deflections(model, y):
        el = np.zeros((len(model.element_names), N_EL_OUT))
        core_of(model).internal_forces(y, np.zeros(model.n_dof), el)
        return el[:, EL_DEFLECTION]

    me, d = build(lin_parker(n_planets=3, **{f"ecc_{member}": e, f"ecc_{member}_phase": phi}))
    m0, _ = build(lin_parker(n_planets=3))
    st = State.initial(me)
    st.y[d.carrier[2]] = 0.3
    bodies = {"sun": [d.sun], "ring": [d.ring], "planet": d.planets}[member]
    for body in bodies:
        st.y[body[2]] = 0.3 + angles[member]
    y0 = st.y.copy()
    for body in bodies:
        a = angles[member] + phi
        y0[body[0]] += e * math.cos(a)
        y0[body[1]] += e * math.sin(a)
    meshes = d.meshes_sp + d.meshes_rp
    got, want = deflections(me, st.y)[meshes], deflections(m0, y0)[meshes]
    assert np.max(np.abs(want)) > 0.5 * e
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * e)


def test_a_carrier_eccentricity_is_every_pin_shifted_like_the_carrier_itself():
    """A pin circle e off the carrier's axis at angle phi: every planet
    bearing sees what it sees when the exact carrier is translated by
    e (cos, sin) phi in its own frame (the pins go with it): the same bearing
    deflections, and no mesh deflects (the planets have not moved)."""
    from reducer_fmu.engine.codes import EL_FX, EL_FY, N_EL_OUT
    from reducer_fmu.engine.ccore import core_of
    e, phi = 8e-6, 1.1

    def probe_el(model, y):
        el = np.zeros((len(model.element_names), N_EL_OUT))
        core_of(model).internal_forces(y, np.zeros(model.n_dof), el)
        return el

    me, d = build(lin_parker(n_planets=3, ecc_carrier=e, ecc_carrier_phase=phi))
    m0, _ = build(lin_parker(n_planets=3))
    y0 = State.initial(m0).y
    y0[d.carrier[0]], y0[d.carrier[1]] = e * math.cos(phi), e * math.sin(phi)
    bearings = [me.element(f"s.planet{n}.bearing") for n in (1, 2, 3)]
    el_e, el_0 = probe_el(me, State.initial(me).y), probe_el(m0, y0)
    np.testing.assert_allclose(el_e[bearings][:, [EL_FX, EL_FY]], el_0[bearings][:, [EL_FX, EL_FY]],
                               rtol=1e-12, atol=1e-9)
    assert np.abs(el_e[bearings][:, EL_FX]).max() > 100.0
    assert np.abs(probe(me, State.initial(me)).deflection[d.meshes_sp + d.meshes_rp]).max() < 1e-18


@pytest.mark.parametrize("member", ["sun", "ring", "planet"])
def test_a_cumulative_pitch_deviation_turns_each_tooth_in_contact_as_its_own_rotation(member):
    """Cumulative pitch deviation F_p (p-p over a turn) at phase phi: the
    tooth at the member's own angle a sits (F_p/2) sin(a + phi) ahead along
    the reference circle r. For each mesh, that is the exact member turned by
    that arc / r, with a the angle of the tooth in contact: psi_n - rel for
    the sun and ring (rel the member's rotation against the carrier), and for
    planet n psi_n + pi towards the sun and psi_n towards the ring."""
    from reducer_fmu.engine.codes import EL_DEFLECTION, N_EL_OUT
    from reducer_fmu.engine.ccore import core_of
    F, phi, rel = 12e-6, 0.7, 0.45

    def deflections(model, y):
        el = np.zeros((len(model.element_names), N_EL_OUT))
        core_of(model).internal_forces(y, np.zeros(model.n_dof), el)
        return el[:, EL_DEFLECTION]

    spec = lin_parker(n_planets=3, **{f"pitch_{member}": F, f"pitch_{member}_phase": phi})
    me, d = build(spec)
    m0, _ = build(lin_parker(n_planets=3))
    r = {"sun": spec.r_bs, "ring": spec.r_br, "planet": spec.r_bp}[member] / math.cos(spec.alpha_t)
    bodies = {"sun": [d.sun], "ring": [d.ring], "planet": d.planets}[member]
    y = State.initial(me).y
    y[d.carrier[2]] = 0.3
    for body in bodies:
        y[body[2]] = 0.3 + rel
    got = deflections(me, y)
    checked = 0
    for n, psi in enumerate(spec.angles):
        for meshes, toward in ((d.meshes_sp, psi + (math.pi if member == "planet" else 0.0)), (d.meshes_rp, psi)):
            if member == "sun" and meshes is d.meshes_rp or member == "ring" and meshes is d.meshes_sp:
                continue
            body = bodies[n] if member == "planet" else bodies[0]
            y0 = y.copy()
            y0[body[2]] += 0.5 * F * math.sin(toward - rel + phi) / r
            want = deflections(m0, y0)[meshes[n]]
            assert got[meshes[n]] == pytest.approx(want, abs=1e-12 * F)
            checked += 1
    assert checked == (6 if member == "planet" else 3)
    assert np.abs(got[d.meshes_sp + d.meshes_rp]).max() > 0.2 * F


def test_iso_1328_tolerances_by_hand():
    """ISO 1328-1:2013 eq. 5 and 6 for grade 6, m_n 3 mm, d 120 mm:
    f_pT = (0.12 + 1.2 + 5) sqrt(2) = 8.94 um, F_pT = (0.24 + 0.55 sqrt(120) +
    2.1 + 12) sqrt(2); a grade up or down is a factor sqrt(2); out of range
    refused."""
    from reducer_fmu.reducers.gear_geometry import iso1328_tolerances
    t = iso1328_tolerances(3e-3, 0.12, 6)
    assert t.single_pitch == pytest.approx(6.32 * math.sqrt(2) * 1e-6, rel=1e-12)
    assert t.cumulative_pitch == pytest.approx((14.34 + 0.55 * math.sqrt(120)) * math.sqrt(2) * 1e-6, rel=1e-12)
    assert t.runout == pytest.approx(0.9 * t.cumulative_pitch, rel=1e-12)
    assert iso1328_tolerances(3e-3, 0.12, 7).cumulative_pitch == pytest.approx(math.sqrt(2) * t.cumulative_pitch)
    with pytest.raises(ValueError, match="grade"):
        iso1328_tolerances(3e-3, 0.12, 12)
    with pytest.raises(ValueError, match="m_n"):
        iso1328_tolerances(0.1e-3, 0.12, 5)
