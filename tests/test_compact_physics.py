"""CompactReducer physics against independent expectations (issue: foundation).

Each test states the expectation it checks: lever rule, kinematics, the
catalogue curve, backlash, angle-locked excitation, energy, convergence.
"""
import math

import numpy as np
import pytest

from helpers import LOSSLESS, QUIET, bench_compact, compact, speed_brake, start
from reducer_fmu import simulate, total_energy
from reducer_fmu.engine.builder import Curve

N = 25.0


def _torque_on_held_output(m, tau_in, t_end=0.6):
    """Constant tau_in on the input, output flange held at rest (load_mode 0)."""
    i_in, i_fl = m.ports["input"], m.ports["flange"]
    u = np.zeros(m.n_dof)
    u[i_in] = tau_in
    return simulate(m, t_end, 1e-3, forces=u, motion={i_fl: lambda t: (0.0, 0.0)})


@pytest.mark.parametrize("ratio", [25.0, -25.0])
def test_lever_rule_output_held(ratio):
    """Lossless, output held (load_mode 0 at phi_out = w_out = 0), constant
    tau_in: the steady output torque is ratio * tau_in."""
    m = compact(ratio=ratio, efficiency=1.0, te1_amp=0.0, te2_amp=0.0)
    tau_in = 1.3
    res = _torque_on_held_output(m, tau_in)
    tau_out = res.Q[-1, m.ports["flange"]]
    assert tau_out == pytest.approx(ratio * tau_in, rel=1e-6)


def test_lever_rule_with_transmission_error_uses_the_instantaneous_ratio():
    """An angle-dependent TE e(theta_in) changes the instantaneous ratio: by
    virtual work the held output carries tau_in / (1/ratio + de/dtheta_in)."""
    amp, order, ph = 20e-6, 14.4, 0.3
    m = compact(efficiency=1.0, te1_amp=0.0, te2_amp=amp, te2_order=order, te2_phase=ph,
                te2_ref=0)
    tau_in = 1.3
    i_in, i_fl = m.ports["input"], m.ports["flange"]
    res = _torque_on_held_output(m, tau_in)
    theta = res.q[-1, i_in]
    de = amp * order * math.cos(order * theta + ph)
    assert abs(N * de) > 1e-3                       # the effect is well above the tolerance
    assert res.Q[-1, i_fl] == pytest.approx(tau_in / (1 / N + de), rel=1e-6)


@pytest.mark.parametrize("direction", ["forward", "backward"])
def test_mesh_efficiency_lever_rule(direction):
    """Speed source and brake, efficiency 0.9: forward the motor supplies
    tau_load/(ratio*eta); backward (load drives) it receives tau_load*eta/ratio."""
    eta = 0.9
    m = bench_compact(efficiency=eta, tau_coulomb=0.0, c_viscous=0.0, **QUIET)
    tau_load = 30.0 if direction == "forward" else -30.0
    res = speed_brake(m, 100.0, tau_load, 0.8, dt=1e-3)
    k = res.t > 0.5
    tau_motor = res.reaction[k, m.ports["input"]].mean()
    expected = tau_load / (N * eta) if direction == "forward" else tau_load * eta / N
    assert tau_motor == pytest.approx(expected, rel=1e-4)


def test_kinematics_mean_output_speed():
    """Speed-driven input, light load: mean output speed = w_in / ratio."""
    m = bench_compact(te1_amp=0.0, te2_amp=0.0)
    w_in = 100.0
    res = speed_brake(m, w_in, 1.0, 1.0, dt=1e-3)
    q, _ = res.dof("output")
    k = np.flatnonzero(res.t >= 0.4)
    w_mean = (q[k[-1]] - q[k[0]]) / (res.t[k[-1]] - res.t[k[0]])
    assert w_mean == pytest.approx(w_in / N, rel=1e-6)


def test_static_stiffness_follows_catalogue_curve_plus_half_backlash():
    """Input held, load ramped slowly through all three segments; as on a
    stiffness test stand the output angle is read against the torque sensor
    at the output: angle = -(catalogue deflection(T) + backlash/2)."""
    b = 0.2 * math.pi / 180
    m = bench_compact(backlash=b, **QUIET)
    T_max, t_ramp = 130.0, 4.0

    def load(t):  # smooth start, then linear: no step in the loading rate
        return T_max * (t / t_ramp - math.sin(2 * math.pi * t / t_ramp) / (2 * math.pi)) if t < t_ramp else T_max

    res = speed_brake(m, 0.0, load, t_ramp, dt=1e-3, state=start(m))
    curve = Curve.catalogue(6.7e4, 1.1e5, 1.2e5, 29.0, 108.0)
    q_out, _ = res.dof("output")
    k = res.t > 0.5
    T = res.Q[k, m.ports["flange"]]
    expected = -(np.array([curve.deflection(x) for x in T]) + b / 2)
    assert T.min() < 29.0 and T.max() > 108.0       # all three segments visited
    np.testing.assert_allclose(q_out[k], expected, rtol=1e-4)


def test_backlash_lost_motion():
    """A slowly reversing torque shows lost motion equal to the backlash (1 %):
    on the unloading branches of the hysteresis loop (teeth in contact), the
    output angle at -T0 minus the angle at +T0, less the elastic part 2*T0/K1."""
    b = 0.2 * math.pi / 180
    m = bench_compact(backlash=b, **QUIET)
    T_amp, T0, period = 5.0, 2.0, 2.0

    def load(t):
        return T_amp * math.sin(2 * math.pi * t / period)

    res = speed_brake(m, 0.0, load, 2 * period, dt=1e-3, state=start(m))
    q_out, _ = res.dof("output")
    T = np.array([load(t) for t in res.t])
    unload_pos = (res.t > 1.25 * period) & (res.t < 1.5 * period)   # +5 -> 0
    unload_neg = (res.t > 1.75 * period) & (res.t < 2.0 * period)   # -5 -> 0
    at_plus = np.interp(T0, T[unload_pos][::-1], q_out[unload_pos][::-1])
    at_minus = np.interp(-T0, T[unload_neg], q_out[unload_neg])
    lost = at_minus - at_plus - 2 * T0 / 6.7e4
    assert lost == pytest.approx(b, rel=1e-2)


@pytest.mark.parametrize("rpm", [600.0, 1500.0])
def test_torque_spectrum_peaks_at_mesh_order(rpm):
    """At constant speed the output torque spectrum peaks at the ripple
    order x input rotation frequency (within one FFT bin)."""
    from reducer_fmu.analysis.signals import peaks, spectrum
    m = bench_compact(te1_amp=0.0, te2_amp=0.0)
    w = rpm * 2 * math.pi / 60
    res = speed_brake(m, w, 30.0, 0.7, dt=1e-4)
    k = res.t > 0.3
    s = spectrum(res.Q[k, m.ports["flange"]], 1e-4)
    f_peak = peaks(s, 1, f_min=5.0)[0][0]
    f_mesh = m.params["ripple_order"] * rpm / 60
    assert abs(f_peak - f_mesh) <= s.df


def test_standstill_excites_nothing_and_stiffness_is_the_one_at_that_angle():
    """Held input at an angle theta under constant load: the output settles
    without any sustained oscillation, at the static deflection of the
    stiffness K1*(1 + r*cos(order*theta)) of that angle (mesh phase follows the
    angle, not time)."""
    r, order = 0.05, 14.4
    for theta in (0.0, 0.1):
        m = bench_compact(backlash=0.0, te1_amp=0.0, te2_amp=0.0, ripple=r, ripple_order=order,
                    stiffness_curve=0)
        st = start(m, phi_out=theta / N)
        res = speed_brake(m, 0.0, 10.0, 1.0, dt=1e-3, state=st)
        d = res.deflection[res.t > 0.7, 0]
        assert d.std() < 1e-9 * abs(d.mean())
        k_theta = 6.7e4 * (1 + r * math.cos(order * theta))
        assert d.mean() == pytest.approx(10.0 / k_theta, rel=1e-6)


def _free_twist(zeta):
    m = compact(zeta=zeta, ripple=0.0, **LOSSLESS, load_mode=1)
    st = start(m)
    st.y[m.ports["output"]] = -2.5e-3        # twisted beyond half the backlash
    return m, st


def test_energy_conserved_without_damping():
    """No damping, no friction, lossless: a free twisted system (backlash,
    catalogue curve and TE active) keeps T + V within 1e-6 relative over 1 s."""
    m, st = _free_twist(0.0)
    E0 = total_energy(m, st)
    res = simulate(m, 1.0, 1e-3, state=st, tol=1e-10)
    assert np.abs(res.energy / E0 - 1).max() < 1e-6


def test_energy_decays_monotonically_with_damping():
    m, st = _free_twist(0.05)
    E0 = total_energy(m, st)
    res = simulate(m, 0.3, 1e-4, state=st, tol=1e-8)
    assert np.all(np.diff(res.energy) <= 1e-9 * E0)
    assert res.energy[-1] < 0.5 * E0
    # the dissipated work accounts for the loss
    assert res.work_diss[-1] == pytest.approx(E0 - res.energy[-1], rel=1e-6)


def test_energy_balance_at_speed_with_all_effects():
    """Speed source + brake with ripple, TE, backlash, friction and losses:
    input work = output work + dissipation + change of stored energy - parametric work."""
    m = bench_compact(efficiency=0.93)
    res = speed_brake(m, 100.0, 20.0, 0.3, dt=1e-4, tol=1e-8)
    E = res.energy
    bal = res.work_ext.sum(axis=1) + res.work_par - (E - E[0]) - res.work_diss
    assert np.abs(bal).max() < 1e-6 * res.work_ext[-1, m.ports["input"]]


def test_tolerance_convergence():
    """Tightening the tolerance 10x changes TE by less than the looser
    tolerance promises (tol x the deflection scale of the output)."""
    m = bench_compact()
    scale = m.arrays.pos_scale[m.ports["output"]]
    te = {}
    for tol in (1e-5, 1e-6):
        res = speed_brake(m, 100.0, 30.0, 0.2, dt=1e-4, tol=tol)
        q_in, _ = res.dof("input")
        q_out, _ = res.dof("output")
        te[tol] = q_out - q_in / N
    assert np.abs(te[1e-5] - te[1e-6]).max() < 1e-5 * scale


def test_modes_report_the_declared_damping_ratio_and_the_layout_built():
    """`reducer-fmu modes compact`: against a held output the one mode is
    damped by exactly the preset zeta (its definition) when the input has no
    viscous friction; a viscous c at the input adds c / (2 J_in w); the
    Coulomb friction, constant while running, adds nothing; --set
    drive_mode=1 load_mode=1 builds the test bench, input held. The mode's
    strain energy is all in the compact's one spring, the mesh, and its zeta
    splits between the mesh and the input friction in those proportions."""
    from reducer_fmu import reducers
    from reducer_fmu.cli import modes_table
    preset = {p.name: p.default for p in reducers.get("compact").params}
    bare = modes_table("compact", {"c_viscous": 0.0, "tau_coulomb": 0.0})
    (mode,) = bare["modes"]
    assert bare["layout"] == "output held"
    assert mode["zeta"] == pytest.approx(preset["zeta"], rel=1e-12)
    ((spring, share),) = [(s["element"], s["share"]) for s in mode["strain_energy"]]
    assert spring == "mesh" and share == pytest.approx(1.0, rel=1e-12)
    c = 1e-3
    (visc,) = modes_table("compact", {"c_viscous": c, "tau_coulomb": 0.0})["modes"]
    w = 2 * math.pi * visc["f_Hz"]
    assert visc["zeta"] == pytest.approx(preset["zeta"] + c / (2 * preset["J_in"] * w), rel=1e-9)
    shares = {d["damper"]: d["share"] for d in visc["damping"]}      # each damper's part of that zeta
    assert shares["input friction"] == pytest.approx(c / (2 * preset["J_in"] * w) / visc["zeta"], rel=1e-9)
    assert shares["mesh"] == pytest.approx(preset["zeta"] / visc["zeta"], rel=1e-9)
    (coul,) = modes_table("compact", {"c_viscous": 0.0, "tau_coulomb": 1.0})["modes"]
    assert coul["zeta"] == pytest.approx(preset["zeta"], rel=1e-12)
    assert modes_table("compact", {"drive_mode": 1, "load_mode": 1})["layout"] == "input held"
