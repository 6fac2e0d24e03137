"""Model/data structure: packed buffers, builder checks, modal analysis."""
import math

import numpy as np
import pytest

from helpers import compact
from reducer_fmu.engine.builder import Curve, ModelBuilder
from reducer_fmu.engine.checks import ParameterError
from reducer_fmu.engine.model import ModelArrays
from reducer_fmu.engine.elements import static_stiffness
from reducer_fmu.engine.modes import modes
from reducer_fmu.engine.layout import field


def test_packed_buffers_hold_every_field():
    m = compact(k_out_shaft=5e4, load_mode=1)
    for k, name in enumerate(ModelArrays._fields):
        np.testing.assert_array_equal(field(*m.packed, k), getattr(m.arrays, name).ravel(), err_msg=name)


def test_model_is_immutable_and_states_are_independent():
    from reducer_fmu import State
    m = compact()
    with pytest.raises(ValueError):
        m.arrays.mass[0] = 1.0
    a, b = State.initial(m), State.initial(m)
    a.y[0] = 1.0
    assert b.y[0] == 0.0


def test_two_mass_modes_match_the_analytic_frequency():
    """Free-free two-inertia torsion: w^2 = k (1/J1 + 1/J2), plus a rigid mode."""
    b = ModelBuilder("two")
    J1, J2, k = 2e-3, 5e-3, 1e4
    i = b.body("a", J1)
    j = b.body("b", J2)
    b.element("spring", [(i, 1.0, True), (j, -1.0, False)], Curve.linear(k))
    m = b.compile(ports={"input": i, "flange": j}, ratio=1.0)
    f = modes(m).frequencies_hz
    assert f[0] == 0.0
    assert f[1] == pytest.approx(math.sqrt(k * (1 / J1 + 1 / J2)) / (2 * math.pi), rel=1e-12)
    assert m.omega_max == pytest.approx(2 * math.pi * f[1], rel=1e-12)


def test_compact_output_stiffness_series_with_shaft():
    """Input held: reducer K1 in series with the output shaft stiffness."""
    K1, ks = 6.7e4, 2e5
    m = compact(k_out_shaft=ks, load_mode=1)
    k = static_stiffness(m, m.ports["flange"], hold=[m.ports["input"]])
    assert k == pytest.approx(1 / (1 / K1 + 1 / ks), rel=1e-12)


def test_compact_mode_with_output_held_is_reflected_rotor_on_k1():
    m = compact()
    N, J = 25.0, m.params["J_in"]
    f = modes(m).frequencies_hz
    assert f[0] == pytest.approx(math.sqrt(6.7e4 / (J * N * N)) / (2 * math.pi), rel=1e-12)


@pytest.mark.parametrize("name,value", [("J_in", 0.0), ("backlash", -1e-3), ("efficiency", 1.5),
                                        ("zeta", float("nan")), ("ratio", 0.5), ("drive_mode", 3)])
def test_bad_parameters_raise_with_the_name_and_range(name, value):
    with pytest.raises(ParameterError) as e:
        compact(**{name: value})
    assert e.value.name == name and "allowed range" in str(e.value)


def test_unknown_parameter_is_an_error():
    with pytest.raises(KeyError, match="bakclash"):
        compact(bakclash=1e-3)


def test_ripple_that_would_make_stiffness_negative_is_refused():
    b = ModelBuilder("x")
    i, j = b.body("a", 1.0), b.body("b", 1.0)
    with pytest.raises(ValueError, match="ripple"):
        b.element("m", [(i, 1.0, True), (j, -1.0, False)], Curve.linear(1.0), phase=[(i, 1.0)],
                  ripple=[(1.0, 0.7, 0.0), (2.0, 0.5, math.pi)])   # 1 + ... = -0.2 at psi = pi


def test_rectangular_mesh_stiffness_is_the_single_double_contact_wave():
    """Fourier form of the rectangular wave: mean = contact-ratio weighted
    stiffness; the synthesised wave approaches k_double inside the double-contact
    window and k_single outside as harmonics are added."""
    from reducer_fmu.engine.builder import rectangular_mesh_stiffness
    eps, ks, kd = 1.6, 2e8, 3.5e8
    k_mean, ripple = rectangular_mesh_stiffness(eps, ks, kd, n_harmonics=400)
    assert k_mean == pytest.approx(ks + (kd - ks) * (eps - 1), rel=1e-12)

    def k(psi):
        return k_mean * (1 + sum(a * math.cos(n * psi + ph) for n, a, ph in ripple))

    half = math.pi * (eps - 1)             # half-width of the double-contact window
    for psi in (0.0, 0.5 * half, -0.5 * half):
        assert k(psi) == pytest.approx(kd, rel=5e-3)
    for psi in (half + 0.3, math.pi, -half - 0.3):
        assert k(psi) == pytest.approx(ks, rel=5e-3)
    assert max(a for _, a, _ in ripple) < 1.0
    # usable as an element's ripple although sum(|a|) > 1 (the wave itself stays positive)
    k8, r8 = rectangular_mesh_stiffness(eps, ks, kd, n_harmonics=8)
    assert sum(a for _, a, _ in r8) > 0.5
    b = ModelBuilder("mesh")
    i, j = b.body("a", 1.0), b.body("b", 1.0)
    b.element("m", [(i, 1.0, True), (j, -1.0, False)], Curve.linear(k8), phase=[(i, 20.0)], ripple=r8)


def test_rotating_frame_mass_follows_the_inertial_solution():
    """A mass on an isotropic spring, its coordinates measured in a frame turning
    at the actual speed of a prescribed carrier (W = 300 rad/s): rotated back,
    the motion is the inertial 2-D oscillator; the energy balance closes with
    the work of the frame's centrifugal forces."""
    from reducer_fmu import State, simulate
    m_, k_, W, x0 = 0.2, 2e5, 300.0, 1e-4
    b = ModelBuilder("frame")
    c = b.body("carrier", 1.0, prescribed=True)
    x = b.body("x", m_)
    y = b.body("y", m_)
    b.element("kx", [(x, 1.0, True)], Curve.linear(k_))
    b.element("ky", [(y, 1.0, True)], Curve.linear(k_))
    b.rotating_frame(x, y, m_, [(c, 1.0)])
    model = b.compile(ports={"input": c, "flange": c}, ratio=1.0)
    st = State.initial(model)
    st.y[x] = x0
    st.y[model.n_dof + c] = W
    res = simulate(model, 0.02, 1e-5, state=st, tol=1e-10)
    w0 = math.sqrt(k_ / m_)
    t = res.t
    # inertial solution: r(0) = (x0, 0), v(0) = W x r(0) = (0, W x0)
    X = x0 * np.cos(w0 * t)
    Y = W * x0 / w0 * np.sin(w0 * t)
    ang = W * t
    xr = np.cos(ang) * X + np.sin(ang) * Y
    yr = -np.sin(ang) * X + np.cos(ang) * Y
    np.testing.assert_allclose(res.q[:, x], xr, atol=1e-9 * x0 / 1e-4)
    np.testing.assert_allclose(res.q[:, y], yr, atol=1e-9 * x0 / 1e-4)
    E = res.energy
    bal = res.work_ext.sum(axis=1) + res.work_par + res.work_frame - (E - E[0]) - res.work_diss
    scale = 0.5 * k_ * x0 ** 2             # the oscillator's energy (the carrier's is constant)
    assert np.abs(bal).max() < 1e-6 * scale
    assert np.abs(res.work_frame).max() > 1e-2 * scale     # the frame terms did work


def _bearing_model(clearance, damping=0.0, m_=0.5, k_=1e7):
    b = ModelBuilder("bearing")
    x = b.body("x", m_)
    y = b.body("y", m_)
    b.radial_bearing("brg", [(x, 1.0)], [(y, 1.0)], k_, damping=damping, clearance=clearance)
    return b.compile(ports={"input": x, "flange": y}, ratio=1.0), x, y


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 45.0, 77.0])
def test_radial_clearance_is_a_circle(angle_deg):
    """Static load F in any direction: displacement = clearance + F/k along it
    (two 1-D gaps would give a square clearance: larger on the diagonals)."""
    from reducer_fmu import State, simulate
    c, k_, F = 10e-6, 1e7, 50.0
    model, x, y = _bearing_model(c, damping=2000.0, k_=k_)   # zeta ~ 0.45
    a = math.radians(angle_deg)
    st = State.initial(model)
    st.u[x], st.u[y] = F * math.cos(a), F * math.sin(a)
    res = simulate(model, 0.05, 1e-4, state=st)
    r = math.hypot(res.q[-1, x], res.q[-1, y])
    assert r == pytest.approx(c + F / k_, rel=1e-6)
    assert math.atan2(res.q[-1, y], res.q[-1, x]) == pytest.approx(a, abs=1e-6)


def test_radial_bearing_orbit_conserves_energy_through_impacts():
    """No damping: a journal thrown around inside its clearance keeps T + V
    within 1e-6 over many impacts; inside the clearance it flies freely."""
    from reducer_fmu import State, simulate, total_energy
    model, x, y = _bearing_model(10e-6)
    st = State.initial(model)
    st.y[model.n_dof + x], st.y[model.n_dof + y] = 0.02, 0.013
    E0 = total_energy(model, st)
    res = simulate(model, 0.05, 1e-5, state=st, tol=1e-10)
    assert np.abs(res.energy / E0 - 1).max() < 1e-6
    r = np.hypot(res.q[:, x], res.q[:, y])
    assert r.max() > 10e-6 and (res.side[:, 0] == 0).any() and (res.side[:, 0] == 1).any()
    free = res.side[:, 0] == 0
    assert np.abs(res.force[free, 0]).max() == 0.0


def test_radial_bearing_without_clearance_is_isotropic_linear():
    model, x, y = _bearing_model(0.0)
    f = modes(model).frequencies_hz
    w = math.sqrt(1e7 / 0.5) / (2 * math.pi)
    np.testing.assert_allclose(f, [w, w], rtol=1e-12)


def _carrier_with_planet(couple=True, J=2e-3, m_=0.3, R=0.05, k_=1e6):
    """Carrier rotation th and a planet's tangential translation eta measured in
    the carrier frame, on a tangential pin spring: T = J th'^2/2 + m (R th' + eta')^2/2."""
    b = ModelBuilder("carrier+planet")
    th = b.body("carrier.th", J + m_ * R ** 2)
    eta = b.body("planet.eta", m_)
    b.element("pin", [(eta, 1.0, True)], Curve.linear(k_))
    if couple:
        b.mass_coupling(th, eta, m_ * R)
    return b.compile(ports={"input": th, "flange": th}, ratio=1.0), th, eta


def test_mass_coupling_gives_the_lagrangian_frequency():
    J, m_, R, k_ = 2e-3, 0.3, 0.05, 1e6
    model, th, eta = _carrier_with_planet(True, J, m_, R, k_)
    f = modes(model).frequencies_hz
    assert f[0] == 0.0
    assert f[1] == pytest.approx(math.sqrt(k_ * (J + m_ * R ** 2) / (m_ * J)) / (2 * math.pi), rel=1e-12)
    uncoupled, _, _ = _carrier_with_planet(False, J, m_, R, k_)
    assert modes(uncoupled).frequencies_hz[1] < 0.9 * f[1]   # the coupling is not negligible here


def test_mass_coupling_conserves_energy_and_momentum():
    from reducer_fmu import State, simulate, total_energy
    model, th, eta = _carrier_with_planet(True)
    st = State.initial(model)
    st.y[model.n_dof + th] = 10.0
    st.y[eta] = 1e-4
    E0 = total_energy(model, st)
    M = model.arrays.mfull
    L0 = (M @ st.y[model.n_dof:2 * model.n_dof])[th]          # angular momentum about the axis
    res = simulate(model, 0.05, 1e-4, state=st, tol=1e-10)
    assert np.abs(res.energy / E0 - 1).max() < 1e-8
    L = (res.v @ M)[:, th]
    np.testing.assert_allclose(L, L0, rtol=1e-9)


def test_a_planet_moving_radially_in_the_turning_frame_keeps_the_angular_momentum():
    """A free carrier (no torque on it) with one planet at orbit radius R on an
    isotropic pin spring, x radial and y tangential in the carrier frame: the
    angular momentum about the axis, J W + m [X (y' + W X) - Y (x' - W Y)] with
    (X, Y) = (R + x, y), is conserved. The planet's radial motion changes it by
    2 m W R x unless the Coriolis force has its reaction on the carrier; with
    it only the small-deflection Euler term (order m W x^2) is left; the
    energy balance closes with the frame's work."""
    from reducer_fmu import State, simulate
    # stiff enough that the centrifugal deflection m W^2 R / k stays small (1.4 um)
    J, m_, R, k_, W0, x0 = 2e-3, 0.3, 0.05, 1e9, 300.0, 1e-5
    b = ModelBuilder("carrier+planet 2-D")
    th = b.body("carrier.th", J + m_ * R ** 2)
    x, y = b.body("planet.x", m_), b.body("planet.y", m_)
    b.radial_bearing("pin", [(x, 1.0)], [(y, 1.0)], k_)
    b.rotating_frame(x, y, m_, [(th, 1.0)], at=(R, 0.0))
    b.mass_coupling(th, y, m_ * R)
    model = b.compile(ports={"input": th, "flange": th}, ratio=1.0)
    st = State.initial(model)
    n = model.n_dof
    st.y[n + th] = W0
    st.y[x] = x0

    def momentum(q, v):
        X, Y = R + q[..., x], q[..., y]
        W = v[..., th]
        return J * W + m_ * (X * (v[..., y] + W * X) - Y * (v[..., x] - W * Y))

    L0 = momentum(st.y[:n], st.y[n:2 * n])
    res = simulate(model, 0.005, 1e-6, state=st, tol=1e-10)
    L = momentum(res.q, res.v)
    effect = 2 * m_ * W0 * R * x0            # the change without the carrier's reaction
    assert np.ptp(res.q[:, x]) > x0          # the planet did move radially
    assert np.abs(L - L0).max() < 1e-2 * effect
    E = res.energy
    bal = res.work_ext.sum(axis=1) + res.work_par + res.work_frame - (E - E[0]) - res.work_diss
    assert np.abs(bal).max() < 1e-8 * E[0]


@pytest.mark.parametrize("stiff", ["ros2", "radau"])
def test_implicit_integrators_on_a_stiff_system(stiff):
    """A slow mode under a very stiff one (10 rad/s against 1e6 rad/s): ROS2
    and Radau IIA follow DOPRI5's trajectory within the tolerance's promise
    with an order of magnitude fewer steps."""
    from reducer_fmu import State, simulate

    def model(integ):
        b = ModelBuilder("two")
        i, j = b.body("a", 1.0), b.body("b", 1e-4)
        b.element("k", [(i, 1.0, True), (j, -1.0, False)], Curve.linear(1e4), deflection_scale=1e-3)
        b.element("kg", [(j, 1.0, True)], Curve.linear(1e8), deflection_scale=1e-3)
        return b.compile(ports={"input": i, "flange": j}, ratio=1.0, integrator=integ)

    runs = {}
    for integ in ("dopri5", stiff):
        m = model(integ)
        st = State.initial(m)
        st.y[0] = 1e-3
        runs[integ] = simulate(m, 0.1, 1e-3, state=st, tol=1e-6)
    assert ("ROS2" if stiff == "ros2" else "Radau") in model(stiff).integrator
    ex, im = runs["dopri5"], runs[stiff]
    assert im.n_steps < ex.n_steps / 10
    np.testing.assert_allclose(im.q[:, 0], ex.q[:, 0], atol=1e-3 * 1e-3 * 0.1)   # 1e-4 of the amplitude


@pytest.mark.parametrize("stiff", ["ros2", "radau"])
def test_implicit_integrator_with_a_speed_driven_dof(stiff):
    """A stiff follower dragged by a prescribed shaft at constant speed: the
    W-solve must carry the prescribed DOF's motion through the stiffness
    coupling (K_fp f_q,p), otherwise every step shows an error and the method
    crawls. ROS2 agrees with DOPRI5 and takes far fewer steps."""
    from reducer_fmu import State, simulate

    def model(integ):
        b = ModelBuilder("drag")
        a = b.body("shaft", 1.0, prescribed=True)
        f = b.body("follower", 1e-4)
        b.element("k", [(a, 1.0, True), (f, -1.0, False)], Curve.linear(1e8), damping=10.0,
                  deflection_scale=1e-6)
        b.friction([(f, 1.0)], viscous=1e-3)
        return b.compile(ports={"input": a, "flange": f}, ratio=1.0, integrator=integ)

    res = {}
    for integ in ("dopri5", stiff):
        m = model(integ)
        st = State.initial(m)
        st.y[m.n_dof + 0] = st.y[m.n_dof + 1] = 10.0
        res[integ] = simulate(m, 0.05, 1e-3, state=st, tol=1e-6,
                              motion={0: lambda t: (None, 10.0)})
    ex, im = res["dopri5"], res[stiff]
    assert im.n_steps < ex.n_steps / 10
    lag_ex = ex.q[:, 0] - ex.q[:, 1]
    lag_im = im.q[:, 0] - im.q[:, 1]
    assert lag_ex[-1] == pytest.approx(1e-3 * 10.0 / 1e8, rel=1e-3)   # viscous drag / k at steady state
    np.testing.assert_allclose(lag_im, lag_ex, atol=1e-6 * 1e-6)


def _rattle(integrator):
    """Two inertias, a stiff lossless contact with a 2e-3 rad gap between
    them, the first under a soft spring."""
    b = ModelBuilder("rattle")
    i, j = b.body("a", 1e-3), b.body("b", 1e-3)
    b.element("soft", [(i, 1.0, True)], Curve.linear(10.0), deflection_scale=1e-3)
    b.element("mesh", [(i, 1.0, True), (j, -1.0, False)], Curve.linear(1e6), backlash=2e-3,
              deflection_scale=1e-5)
    return b.compile(ports={"input": i, "flange": j}, ratio=1.0, integrator=integrator)


def test_dopri5_through_a_located_impact_follows_the_analytic_bounce():
    """A free inertia at 1 rad/s into a lossless linear stop 1e-3 rad away
    (k/J = 1e7 /s^2): free flight to t_c = 1 ms, a half sine of period 2 ms
    in contact, then free flight back at -1 rad/s. DOPRI5 locates the
    contact's onset and end and restarts its step there, so its error stays
    within 10 tol over the whole bounce (a global error of a few local
    tolerances, as on the smooth oscillator) and falls in proportion to
    tol (at least 30x per 100x; measured 43x and 82x). A step that straddles
    the kink and passes the error test is not accurate enough to end on:
    taken as the start of the next, it is 200 tol off at tol 1e-6."""
    from reducer_fmu import State, trajectory

    b = ModelBuilder("bounce")
    i = b.body("a", 1e-3)
    b.element("stop", [(i, 1.0, True)], Curve.linear(1e4), backlash=2e-3, deflection_scale=1e-5)
    m = b.compile(ports={"input": i, "flange": i}, ratio=1.0)
    w, gap, v = math.sqrt(1e4 / 1e-3), 1e-3, 1.0
    t_c = gap / v
    t_e = t_c + math.pi / w
    t = np.linspace(0.0, 2 * t_e, 2001)[1:]
    x = np.where(t < t_c, v * t, np.where(t < t_e, gap + v / w * np.sin(w * (t - t_c)), gap - v * (t - t_e)))
    xd = np.where(t < t_c, v, np.where(t < t_e, v * np.cos(w * (t - t_c)), -v))
    errs = []
    for tol in (1e-4, 1e-6, 1e-8):
        st = State.initial(m)
        st.y[m.n_dof] = v
        Y = trajectory(m, st, t, tol=tol)
        errs.append(max(np.abs(Y[:, 0] - x).max() / gap, np.abs(Y[:, 1] - xd).max() / v))
        assert errs[-1] < 10 * tol, (tol, errs[-1])
    assert errs[1] < errs[0] / 30 and errs[2] < errs[1] / 30


def test_radau_through_backlash_impacts_matches_dopri5_and_conserves_energy():
    """Two inertias rattling through a backlash gap (lossless, stiff contact
    under a soft spring): Radau IIA, which leaves the contact switches to its
    error control, follows DOPRI5 (which locates them), its position and
    energy errors fall with the tolerance, and at the default tolerance each
    impact loses or gains far less energy than any damped mesh dissipates:
    a contact with zeta = 0.02 loses 1 - exp(-2 pi zeta) = 12 % per impact."""
    from reducer_fmu import State, simulate

    def run(integ, tol):
        m = _rattle(integ)
        st = State.initial(m)
        st.y[m.n_dof] = 1.0          # a flies into b
        return simulate(m, 0.2, 1e-3, state=st, tol=tol)

    ref = run("dopri5", 1e-10)
    impacts = np.sum(np.abs(np.diff(ref.side[:, 1])) > 0) // 2
    assert impacts >= 3
    errs, drifts = [], []
    for tol in (1e-5, 1e-7):
        r = run("radau", tol)
        errs.append(np.max(np.abs(r.q - ref.q)))
        drifts.append(np.max(np.abs(r.energy - r.energy[0])) / r.energy[0])
    assert drifts[1] < drifts[0] / 30 and errs[1] < errs[0] / 30     # 100x tighter tolerance
    assert errs[1] < 1e-2 * 2e-3            # below 1 % of the gap after the impacts
    assert drifts[0] / impacts < 0.1 * (1.0 - math.exp(-2.0 * math.pi * 0.02))


def test_radau_workspace_carried_between_steps_changes_nothing_but_cost():
    """Radau keeps its Jacobian, factorisations and last stages in
    ``state.work`` between calls; stepping with it and with it cleared before
    every call (a fresh Jacobian and Newton start each time) both follow a
    tight DOPRI5 reference through the impacts to 1e-4 of the gap (measured
    2e-6 and 8e-6 of it), and a copied state starts without it."""
    from reducer_fmu import State, step

    runs = []
    for integ, tol, keep in (("dopri5", 1e-12, True), ("radau", 1e-8, True), ("radau", 1e-8, False)):
        m = _rattle(integ)
        st = State.initial(m)
        st.y[m.n_dof] = 1.0
        for _ in range(200):
            if not keep:
                st.work.clear()
            assert step(m, st, 1e-4, tol=tol) == 0
        runs.append(st)
    ref, kept, cleared = runs
    assert "core" in kept.work and not kept.copy().work
    for st in (kept, cleared):
        np.testing.assert_allclose(st.y[:2], ref.y[:2], atol=1e-4 * 2e-3)


def _oscillator(integrator):
    """A unit inertia on a 1e6 N*m/rad spring: q = q0 cos(1000 t)."""
    b = ModelBuilder("oscillator")
    i = b.body("a", 1.0)
    b.element("k", [(i, 1.0, True)], Curve.linear(1e6), deflection_scale=1e-3)
    return b.compile(ports={"input": i, "flange": i}, ratio=1.0, integrator=integrator)


def _dense_errors(integ, tol):
    """trajectory() of the oscillator over 3 periods at 1000 outputs: (largest
    error over the outputs, error at the last output, a step's end, in
    amplitudes; steps taken)."""
    from reducer_fmu import State, trajectory

    m = _oscillator(integ)
    t = np.linspace(0.0, 0.02, 1001)[1:]
    st = State.initial(m)
    st.y[0] = 1e-3
    Y = trajectory(m, st, t, tol=tol)
    assert st.t == t[-1]
    e = np.maximum(np.abs(Y[:, 0] - 1e-3 * np.cos(1000.0 * t)) / 1e-3, np.abs(Y[:, 1] + np.sin(1000.0 * t)))
    return float(e.max()), float(e[-1]), st.n_steps


def test_radau_dense_output_follows_the_analytic_oscillation_within_the_tolerance():
    """trajectory() on Radau IIA takes its outputs from the collocation
    polynomial of the step that covers them (1000 outputs over 3 periods,
    about 100-300 steps): every output is within tol of the amplitude of
    q0 cos(w t), and the error falls with the tolerance (order 3 between the
    step points: at least 30x per 100x tolerance; measured 118x)."""
    errs = []
    for tol in (1e-5, 1e-7):
        worst, _, n_steps = _dense_errors("radau", tol)
        assert n_steps < 500 and worst < tol
        errs.append(worst)
    assert errs[1] < errs[0] / 30


def test_dopri5_dense_output_is_as_accurate_as_its_steps():
    """trajectory() on DOPRI5 takes its outputs from the continuous extension
    of the step that covers them (order 4) instead of cutting the steps:
    about 50-130 steps for 1000 outputs. The outputs between the step points
    are no less accurate than the steps themselves: the largest error over
    the outputs is within 2x the error at the last output (a step's end,
    where the global error has grown longest), and it falls in proportion
    to the tolerance (DOPRI5's error per unit step control: at least 30x per
    100x tolerance; measured 105x)."""
    errs = []
    for tol in (1e-5, 1e-7):
        worst, at_end, n_steps = _dense_errors("dopri5", tol)
        assert n_steps < 200 and worst < 2.0 * at_end
        errs.append(worst)
    assert errs[1] < errs[0] / 30


@pytest.mark.parametrize("integ", ["radau", "dopri5"])
def test_trajectory_outputs_do_not_change_the_steps(integ):
    """The dense outputs do not cut the steps: the end state with 500
    outputs is the one trajectory() and step() reach without them, bit for
    bit, through the rattle's contact events."""
    from reducer_fmu import State, step, trajectory

    m = _rattle(integ)
    t = np.linspace(0.0, 0.05, 501)[1:]

    def start():
        st = State.initial(m)
        st.y[m.n_dof] = 1.0
        return st

    a, b, c = start(), start(), start()
    Y = trajectory(m, a, t)
    trajectory(m, b, t[-1:])
    assert step(m, c, t[-1]) == 0
    assert np.array_equal(Y[-1], a.y) and np.array_equal(a.y, b.y) and np.array_equal(a.y, c.y)


def test_trajectory_refuses_times_that_do_not_increase_from_the_state():
    from reducer_fmu import State, trajectory

    m = _rattle("radau")
    st = State.initial(m)
    for bad in ([], [0.0, 1e-3], [2e-3, 1e-3], [1e-3, np.nan]):
        with pytest.raises(ValueError, match="times"):
            trajectory(m, st, bad)
    assert st.t == 0.0


def test_static_equilibrium_far_from_the_origin_converges_at_floating_point_resolution():
    """A spring between a free body and a held one, both turned 1e6 rad (a long
    run): the equilibrium is F/k past the held one. Newton's corrections then
    stop at the angle's floating-point spacing (1.2e-10 rad), far above
    rtol x the deflection scale; it must report convergence there, with the
    spring force F to that resolution, not fail."""
    from reducer_fmu import State
    from reducer_fmu.engine.equilibrium import static_equilibrium
    k_, F = 1e4, 3.0
    b = ModelBuilder("far")
    a = b.body("a", 1.0)
    c = b.body("c", 1.0, prescribed=True)
    b.element("k", [(a, 1.0, True), (c, -1.0, False)], Curve.linear(k_), deflection_scale=1e-9)
    model = b.compile(ports={"input": c, "flange": a}, ratio=1.0)
    st = State.initial(model)
    st.y[a] = st.y[c] = 1e6
    st.u[a] = F
    its = static_equilibrium(model, st)
    assert its < 10
    assert st.y[a] - st.y[c] == pytest.approx(F / k_, abs=8 * np.spacing(1e6))


def test_strain_energy_shares_of_a_two_mass_chain_are_the_analytic_ones():
    """Ground - k - m - k - m: the modes' shapes are (1, phi) and (1, 1 - phi)
    with phi the golden ratio, so the first mode keeps (5 + sqrt 5) / 10 of
    its strain energy in the grounded spring and the second (5 - sqrt 5) / 10.
    With dampers c_e = 2 zeta_e k_e / w_e each mode's damping ratio is
    sum_e zeta_e s_e w / w_e, the relation the docstring states."""
    from reducer_fmu.engine.modes import damping_ratios, strain_energy_shares

    k, mass, zeta, w_e = 1e4, 1e-2, (0.03, 0.08), (2e3, 5e3)

    c_ground, c_link = (2 * z * k / w for z, w in zip(zeta, w_e))
    b = ModelBuilder("chain")
    i, j = b.body("a", mass), b.body("b", mass)
    b.element("ground", [(i, 1.0, True)], Curve.linear(k), damping=c_ground, deflection_scale=1e-4)
    b.element("link", [(i, 1.0, True), (j, -1.0, False)], Curve.linear(k), damping=c_link, deflection_scale=1e-4)
    m = b.compile(ports={"input": i, "flange": j}, ratio=1.0)
    md = modes(m)
    w = 2 * np.pi * md.frequencies_hz
    np.testing.assert_allclose(w ** 2, np.array([3 - math.sqrt(5), 3 + math.sqrt(5)]) / 2 * k / mass, rtol=1e-12)
    s = strain_energy_shares(m, md)
    hi, lo = (5 + math.sqrt(5)) / 10, (5 - math.sqrt(5)) / 10
    np.testing.assert_allclose(s, [[hi, lo], [lo, hi]], rtol=1e-12)
    np.testing.assert_allclose(s.sum(axis=0), 1.0, rtol=1e-14)
    expected = [sum(z * s[e, kk] * w[kk] / w_e[e] for e, z in enumerate(zeta)) for kk in range(2)]
    np.testing.assert_allclose(damping_ratios(m, md), expected, rtol=1e-12)


def test_damping_shares_split_each_modes_zeta_between_its_dampers():
    """Ground - k - m - k - m with a damper in each spring and a viscous
    friction on the link's relative speed: each damper's share of a mode is
    c (g . phi)^2 / phi^T C phi, with the shapes (1, phi) and (1, 1 - phi)
    (phi the golden ratio), so (g . phi)^2 is 1 for the grounded spring and
    (1 - phi)^2, phi^2 for the link and the friction in the two modes."""
    from reducer_fmu.engine.modes import damping_shares

    k, mass, c_ground, c_link, c_fric = 1e4, 1e-2, 0.3, 0.2, 0.1
    b = ModelBuilder("chain")
    i, j = b.body("a", mass), b.body("b", mass)
    b.element("ground", [(i, 1.0, True)], Curve.linear(k), damping=c_ground, deflection_scale=1e-4)
    b.element("link", [(i, 1.0, True), (j, -1.0, False)], Curve.linear(k), damping=c_link, deflection_scale=1e-4)
    b.friction([(i, 1.0), (j, -1.0)], viscous=c_fric, name="slip")
    m = b.compile(ports={"input": i, "flange": j}, ratio=1.0)
    names, d = damping_shares(m, modes(m))
    assert names == ("ground", "link", "slip")
    golden = (1 + math.sqrt(5)) / 2
    for col, rel in zip(d.T, ((1 - golden) ** 2, golden ** 2)):
        raw = np.array([c_ground, c_link * rel, c_fric * rel])
        np.testing.assert_allclose(col, raw / raw.sum(), rtol=1e-12)
