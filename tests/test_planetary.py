"""Two-stage planetary of paper B: kinematics, statics, spectrum, energy and
the FMU, each against an expectation computed here from the tooth counts,
the lever rule or the energy bookkeeping."""
import math

import numpy as np
import pytest

from helpers import fmpy_cli_bench
from reducer_fmu import State, probe, simulate
from reducer_fmu.engine.checks import ParameterError
from reducer_fmu.engine.equilibrium import static_equilibrium
from reducer_fmu.engine.simulate import flange_torque, step
from reducer_fmu.reducers import planetary

RPM = 2 * math.pi / 60
Z = dict(z_s1=18, z_r1=72, z_s2=21, z_r2=84)   # Table 1 of Lin et al. 2025 (Machines 13(3) 245)


def bench_start(w_in, tau_load, **over):
    """Speed source at the input, brake on the output, started from the
    static equilibrium under the brake at rigid-kinematics speeds."""
    m = planetary.build(dict(drive_mode=1, load_mode=1, **over))
    st = State.initial(m, v0=np.array(m.kinematics) * w_in / 25.0)
    st.u[m.ports["flange"]] = -tau_load
    static_equilibrium(m, st)
    return m, st


def mesh_frequencies(rpm):
    """Section B's formulas: f_s = n_s/60, n_c = n_s/(1 + z_r/z_s) per stage,
    f_m = (n_s - n_c) z_s / 60; the stage-2 sun turns with the stage-1 carrier."""
    n_s1 = rpm
    n_c1 = n_s1 / (1 + Z["z_r1"] / Z["z_s1"])
    n_c2 = n_c1 / (1 + Z["z_r2"] / Z["z_s2"])
    return (n_s1 - n_c1) * Z["z_s1"] / 60, (n_c1 - n_c2) * Z["z_s2"] / 60


def test_ratio_is_25_from_the_tooth_counts_and_rigid_motion_deflects_nothing():
    m = planetary.build({})
    assert m.ratio == 25.0 and m.n_dof == 36
    kin = np.array(m.kinematics)
    assert kin[m.ports["input"]] == pytest.approx(25.0) and kin[m.ports["flange"]] == 1.0
    d1, d2 = m.layout
    meshes = d1.meshes_sp + d1.meshes_rp + d2.meshes_sp + d2.meshes_rp
    # rigid motion at 4 rad/s output: no mesh force (TE off: its rate would be the only term)
    m0 = planetary.build({"te_amp": 0.0})
    p0 = probe(m0, State.initial(m0, v0=kin * 4.0))
    np.testing.assert_allclose(p0.force[meshes], 0.0, atol=1e-9)


def test_inconsistent_ratio_is_refused():
    with pytest.raises(ParameterError, match="ratio"):
        planetary.build({"ratio": 20.0})


def test_lever_rule_through_both_stages():
    """Output held, torque on the input sun (TE off: an angle-dependent TE
    changes the instantaneous ratio): at the static equilibrium the held output
    carries 25 x the input torque within 1e-6, with backlash and the mesh
    stiffness ripple in; and the dynamics keep that state (accelerations 0)."""
    m = planetary.build({"te_amp": 0.0})
    tau = 1.0
    st = State.initial(m)
    st.u[m.ports["input"]] = tau
    static_equilibrium(m, st)
    step(m, st, 0.02, tol=1e-6)
    assert flange_torque(m, st) == pytest.approx(25.0 * tau, rel=1e-6)
    assert probe(m, st).reaction[m.ports["flange"]] == pytest.approx(-25.0 * tau, rel=1e-6)
    # the static twist is what the two stages' stiffness gives: it is not zero
    assert st.y[m.ports["input"]] > 0.0


def test_two_stage_modes_fall_into_lin_parker_families():
    """Flange held: per stage 6 rotational modes (5 for the stage whose carrier
    is held) and 6 degenerate translational pairs, no planet modes with 3
    planets, nothing mixed -- the single-stage structure survives the
    torsional coupling of the stages."""
    from reducer_fmu.engine.modes import modes
    from reducer_fmu.reducers.planetary import classify_planetary
    m = planetary.build({})
    md = modes(m)
    kinds = classify_planetary(m, md, m.layout)
    assert kinds.count("mixed") == 0 and kinds.count("planet") == 0
    assert kinds.count("rotational") == 11 and kinds.count("translational") == 24
    f = md.frequencies_hz
    for k, kind in enumerate(kinds):
        mult = int(np.sum(np.abs(f - f[k]) <= 1e-7 * f[k]))
        assert mult == (2 if kind == "translational" else 1), (k, kind, f[k])


def test_cli_modes_and_info_for_the_planetary():
    from reducer_fmu.cli import info, modes_table
    t = modes_table("planetary")
    assert len(t["modes"]) == 35 and {r["family"] for r in t["modes"]} == {"rotational", "translational"}
    d = info("planetary")
    assert d["ratio"] == 25.0
    k, j_in = d["effective_output_stiffness_Nm_per_rad"], d["input_inertia_at_output_kg_m2"]
    assert d["windup_damper_Nms_per_rad"] == pytest.approx(d["zeta_windup"] * 2 * math.sqrt(k * j_in), rel=1e-12)
    assert d["damping_ratios (flange held, input free)"][0] == pytest.approx(t["modes"][0]["zeta"], rel=1e-12)
    assert info("compact")["windup_damper_Nms_per_rad"] is None      # its one compliance is the windup
    assert d["excitation_Hz_per_1000rpm_input"]["stage-1 mesh"] == pytest.approx(240.0)
    assert d["excitation_Hz_per_1000rpm_input"]["stage-2 mesh"] == pytest.approx(56.0)


def test_mean_output_speed_is_input_over_25():
    """Full preset (TE, ripple, backlash) at 1000 rpm / 30 N m: the steady
    response repeats every 1/8 s (mesh frequencies 240 and 56 Hz, gcd 8 Hz), so
    over whole periods after the load mode has decayed (zeta ~ 0.05, 1/e in 12 ms)
    the mean output speed is the input speed / 25. The mean speed does not
    depend on vibration accuracy, hence the loose tolerance."""
    w = 1000 * RPM
    m, st = bench_start(w, 30.0)
    res = simulate(m, 0.75, 1e-3, state=st, tol=1e-3)
    fl = m.ports["flange"]
    k0, k1 = 500, 750   # t = 0.5 .. 0.75 s: two periods, the load mode decayed by e^-8
    mean = (res.q[k1, fl] - res.q[k0, fl]) / (res.t[k1] - res.t[k0])
    assert mean == pytest.approx(w / 25.0, rel=1e-6)
    # and the vibration is there: the output speed is not constant
    assert np.ptp(res.v[k0:, fl]) > 1e-4 * w / 25.0


@pytest.mark.parametrize("rpm", [1000.0, 1500.0])
def test_spectrum_peaks_at_the_stage_mesh_frequencies(rpm):
    """TE spectrum of a constant-speed run (30 N m): local peaks within one
    FFT bin of section B's mesh frequencies of both stages, standing well
    above the spectrum's median."""
    from reducer_fmu.analysis.signals import spectrum
    w = rpm * RPM
    m, st = bench_start(w, 30.0)
    dt = 1e-4
    res = simulate(m, 0.5, dt, state=st, tol=1e-3)
    fl, ip = m.ports["flange"], m.ports["input"]
    late = res.t >= 0.25
    te = res.q[late, fl] - res.q[late, ip] / 25.0
    sp = spectrum(te, dt)
    floor = np.median(sp.amp)
    for f_m in mesh_frequencies(rpm):
        i = int(round(f_m / sp.df))
        near = sp.amp[i - 1:i + 2]
        j = i - 1 + int(np.argmax(near))
        assert sp.amp[j] >= sp.amp[j - 1] and sp.amp[j] >= sp.amp[j + 1], (rpm, f_m)   # a local peak
        assert abs(sp.f[j] - f_m) <= sp.df, (rpm, f_m, sp.f[j])
        assert sp.amp[j] > 100 * floor, (rpm, f_m, sp.amp[j], floor)


HOUSING = {"m_housing1": 0.8, "m_housing2": 1.2}    # housing sections on their mounting


@pytest.mark.parametrize("over", [{}, HOUSING, {"axial": 1}],
                         ids=["rigid housing", "housing on its mounting", "axial motion"])
def test_energy_balance_over_a_tenth_of_a_second(over):
    """1000 rpm / 30 N m, full preset, 0.1 s with DOPRI5 (it resolves every
    mode; ROS2's L-stable damping of the unresolved ones shows as a loss):
    input work = output work + dissipation + change of stored energy (with the
    parametric-stiffness and rotating-frame work terms) within 1e-6 of the
    input work; also with the housing sections in the carrier frames."""
    w = 1000 * RPM
    m = planetary.build(dict(drive_mode=1, load_mode=1, **over), integrator="dopri5")
    st = State.initial(m, v0=np.array(m.kinematics) * w / 25.0)
    st.u[m.ports["flange"]] = -30.0
    static_equilibrium(m, st)
    res = simulate(m, 0.1, 5e-3, state=st, tol=1e-6)
    ip, fl = m.ports["input"], m.ports["flange"]
    w_in = res.work_ext[:, ip] - res.work_ext[0, ip]
    w_out = -(res.work_ext[:, fl] - res.work_ext[0, fl])          # delivered to the brake
    d = lambda x: x - x[0]   # noqa: E731
    lhs = w_in
    rhs = w_out + d(res.work_diss) + d(res.energy) - d(res.work_par) - d(res.work_frame)
    assert w_in[-1] == pytest.approx(30.0 / 25.0 * w * 0.1, rel=1e-2)   # ~ lever rule x angle
    assert np.max(np.abs(lhs - rhs)) <= 1e-6 * w_in[-1]
    assert res.work_diss[-1] > 0.0


def test_fmpy_command_line_bench_run_of_the_planetary(planetary_fmu, tmp_path):
    """1000 rpm / 30 N m from the fmpy command line alone (default tolerance,
    loaded start): mean brake torque and output speed over one common period
    of the two mesh frequencies (so every TE and stiffness harmonic averages
    out), started after the bench's load mode has decayed by e^-4; equal load
    sharing, housing accelerations and mesh forces present."""
    from fractions import Fraction
    f1, f2 = mesh_frequencies(1000.0)
    fr1, fr2 = Fraction(f1).limit_denominator(1000), Fraction(f2).limit_denominator(1000)
    common = Fraction(math.gcd(fr1.numerator * fr2.denominator, fr2.numerator * fr1.denominator),
                      fr1.denominator * fr2.denominator)
    T = float(1 / common)                             # 240 Hz and 56 Hz: 8 Hz, 0.125 s
    t0 = 4.0 / _load_mode_decay_rate()
    d = fmpy_cli_bench(planetary_fmu, tmp_path / "out.csv", stop_time=t0 + T,
                       start_values={"drive_mode": 1, "w_in_ref": 1000 * RPM, "load_mode": 1,
                                     "tau_load": 30, "start_loaded": 1})
    late = d["time"] > t0
    assert d["w_load"][late].mean() == pytest.approx(1000 * RPM / 25, rel=1e-4)
    assert d["tau_out"][late].mean() == pytest.approx(30.0, rel=1e-2)
    # lever rule per stage on the mean sun-mesh forces: 1.2 N m / (3 r_bs1), 6 N m / (3 r_bs2)
    from reducer_fmu.reducers.gear_geometry import GearPair
    r_bs1 = GearPair(18, 27, 0.8e-3, math.radians(20), math.radians(20), 8e-3).base_radius(18)
    r_bs2 = GearPair(21, 31, 0.8e-3, math.radians(20), math.radians(20), 12e-3).base_radius(21)
    for k in (1, 2, 3):
        assert d[f"stage1sun_planet{k}F"][late].mean() == pytest.approx(1.2 / (3 * r_bs1), rel=2e-2)
        assert d[f"stage2sun_planet{k}F"][late].mean() == pytest.approx(6.0 / (3 * r_bs2), rel=2e-2)
        assert d[f"stage1load_sharing{k}"][late].mean() == pytest.approx(1.0, abs=1e-9)
    for name in ("housing1ax", "housing1ay", "housing2ax", "housing2ay"):
        assert np.all(np.isfinite(d[name]))
    assert np.ptp(d["housing2ax"][late]) > 0.0


def _load_mode_decay_rate():
    """Decay rate [1/s] of the bench's slowest vibration mode (J_load on the
    output against the reducer, input held), from the linearised model's
    damped eigenvalues."""
    import scipy.linalg
    from reducer_fmu.engine import elements
    m = planetary.build(dict(drive_mode=1, load_mode=1))
    A = m.arrays
    free = np.flatnonzero(A.prescribed == 0)
    M = (A.mfull if A.mfull.shape[0] else np.diag(A.mass))[np.ix_(free, free)]
    K = elements.stiffness_matrix(A)[np.ix_(free, free)]
    C = elements.damping_matrix(A)[np.ix_(free, free)]
    nf = len(free)
    Z, I = np.zeros((nf, nf)), np.eye(nf)
    lam = scipy.linalg.eigvals(np.block([[Z, I], [-K, -C]]), np.block([[I, Z], [Z, M]]))
    lam = lam[np.abs(lam.imag) > 1.0]
    slowest = lam[np.argmin(np.abs(lam.imag))]
    return -slowest.real


def test_bench_labels_harmonics_and_sidebands_of_the_excitations():
    from reducer_fmu.bench import BenchResult
    z = np.zeros(3)
    r = BenchResult("x", 1000.0, 30.0, 1e-4, z, z, z, z, z, z, z, z > 0, 25.0,
                    [("sun rotation", 1000 / 60), ("stage-1 mesh", 240.0), ("stage-2 mesh", 56.0)])
    assert r.label(240.5, 2.0) == "stage-1 mesh"
    assert r.label(480.0, 2.0) == "2x stage-1 mesh"
    assert r.label(296.0, 2.0) == "stage-1 mesh + stage-2 mesh"
    assert r.label(184.0, 2.0) == "stage-1 mesh - stage-2 mesh"
    assert r.label(1234.5, 0.5) == ""


@pytest.mark.parametrize("over", [{}, HOUSING], ids=["rigid housing", "housing on its mounting"])
def test_housing_velocity_and_acceleration_outputs_agree(over):
    """The FMU reports the housing acceleration as the change of the housing
    point's velocity over a step; the instantaneous acceleration output must be
    that velocity's derivative (checked by the Richardson-extrapolated
    forward difference 2 q(h) - q(2h), h = 1e-7 s, second order, at eight
    states over one stage-2 mesh period, against the largest housing
    acceleration of the four channels, the accelerometers' full scale: a
    channel that is nearly still, such as stage 1's vertical one here at
    ~1e-7 m/s2, has no relative scale of its own)."""
    w = 1000 * RPM
    m, st = bench_start(w, 30.0, **over)
    step(m, st, 0.02, tol=1e-6)
    outs = {o.name: o for o in planetary.OUTPUTS}
    names = ("housing1.ax", "housing1.ay", "housing2.ax", "housing2.ay")
    quotient, value = {n: [] for n in names}, {n: [] for n in names}
    for _ in range(8):
        step(m, st, 1.0 / 56.0 / 8, tol=1e-6)
        for name in names:
            o = outs[name]
            q = []
            for h in (1e-7, 2e-7):
                s2 = st.copy()
                step(m, s2, h, tol=1e-9)
                q.append((o.rate_of(m, s2) - o.rate_of(m, st)) / h)
            quotient[name].append(2 * q[0] - q[1])
            value[name].append(o.value(m, st))
    full_scale = max(np.abs(value[n]).max() for n in names)
    assert full_scale > 1e-3
    for name in names:
        a, q = np.array(value[name]), np.array(quotient[name])
        assert np.abs(a).max() > 0.0, name
        assert np.abs(q - a).max() <= 2e-3 * full_scale, name


def test_sun_eccentricity_puts_the_sun_rotation_line_and_mesh_sidebands_in_the_housing(planetary_fmu):
    """1000 r/min, 30 N m, stage-1 housing acceleration over 0.48 s (bins of
    2.1 Hz). A 5 um eccentric stage-1 sun modulates its three meshes once per
    sun turn: the spectrum shows the sun-rotation line f_s = 16.7 Hz and the
    sidebands f_m +- f_s around the 240 Hz mesh line; the exact sun shows
    neither (the lower sideband's bin also holds 4x the stage-2 mesh, 224 Hz,
    so the upper one and the sun line are the clean checks)."""
    from reducer_fmu.analysis.signals import spectrum
    from reducer_fmu.bench import testbench
    amp = {}
    for key, sv in (("exact", {}), ("eccentric", {"ecc_sun1": 5e-6})):
        r = testbench(planetary_fmu, speed_rpm=1000, load_nm=30, duration=0.6, transient=0.12,
                      start_values=sv, progress=False)
        sp = spectrum(r.extra["housing1.ax"][r.steady], r.dt)
        f_s, f_m = 1000 / 60, dict(r.excitations)["stage-1 mesh"]

        def at(f):
            i = int(np.argmin(np.abs(sp.f - f)))
            return float(sp.amp[i - 1:i + 2].max())
        amp[key] = (at(f_s), at(f_m + f_s), at(f_m - f_s), at(f_m))
    assert amp["eccentric"][0] > 100 * amp["exact"][0]
    assert amp["eccentric"][1] > 100 * amp["exact"][1]
    assert amp["eccentric"][2] > 5 * amp["exact"][2]
    assert amp["eccentric"][0] < amp["eccentric"][3]          # a modulation, below the mesh line


def test_bench_losses_take_their_power_and_load_the_gears_at_no_load():
    """drag_in, drag_out (Coulomb) and churning (viscous, intermediate shaft)
    at 1000 r/min, no brake, the output free: at the static equilibrium of the
    rigid rotation the input source supplies exactly what the three losses
    take, drag_in w_in + drag_out |w_out| + churning w_c1^2 (the Coulomb
    tanh is saturated to 1e-9 here), and every mesh carries load, where the
    lossless model's meshes carry none."""
    from reducer_fmu.engine.simulate import assembled_state
    w_in = 1000 * 2 * math.pi / 60
    losses = {"drag_in": 0.2, "drag_out": 5.0, "churning": 1e-2}
    for vals, loaded in ((losses, True), ({}, False)):
        m = planetary.build(dict(vals, drive_mode=1, load_mode=1, te_scale=0.0))
        st = assembled_state(m, 0.0, w_in / m.ratio)
        if loaded:
            static_equilibrium(m, st)
        p = probe(m, st)
        d1, d2 = m.layout
        F = p.force[d1.meshes_sp + d1.meshes_rp + d2.meshes_sp + d2.meshes_rp]
        if loaded:
            w_out, w_c1 = w_in / m.ratio, st.y[m.n_dof + d1.carrier[2]]
            P_in = p.reaction[m.ports["input"]] * w_in
            assert P_in == pytest.approx(0.2 * w_in + 5.0 * abs(w_out) + 1e-2 * w_c1 ** 2, rel=1e-6)
            assert np.all(F > 0.0)
        else:
            assert np.all(np.abs(F) < 1e-6)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_pin_errors_of_each_planet_in_its_own_radial_and_tangential_directions(n):
    """pin_rKN / pin_tKN move planet N's pin of stage K along that planet's own
    radius and tangent: at the undeflected assembly that planet's bearing
    alone deflects, by minus the pin offset, the error vector turned to the
    planet's position angle; no other bearing of either stage does."""
    from reducer_fmu.engine.codes import EL_DEFLECTION, EL_FX, EL_FY, N_EL_OUT
    from reducer_fmu.engine.ccore import core_of
    e_r, e_t = 3e-6, -5e-6
    m = planetary.build({f"pin_r2{n}": e_r, f"pin_t2{n}": e_t})
    el = np.zeros((len(m.element_names), N_EL_OUT))
    core_of(m).internal_forces(State.initial(m).y, np.zeros(m.n_dof), el)
    psi = 2 * math.pi * (n - 1) / 3
    for j in (1, 2, 3):
        e = m.element(f"stage2.planet{j}.bearing")
        if j == n:
            assert el[e, EL_DEFLECTION] == pytest.approx(math.hypot(e_r, e_t), rel=1e-12)
            f = np.array([el[e, EL_FX], el[e, EL_FY]])
            # the element's force k (planet - pin) points against the pin offset
            d = -np.array([e_r * math.cos(psi) - e_t * math.sin(psi), e_r * math.sin(psi) + e_t * math.cos(psi)])
            np.testing.assert_allclose(f / np.linalg.norm(f), d / np.linalg.norm(d), atol=1e-12)
        else:
            assert el[e, EL_DEFLECTION] == 0.0
    for j in (1, 2, 3):
        assert el[m.element(f"stage1.planet{j}.bearing"), EL_DEFLECTION] == 0.0


def test_the_housing_on_its_mounting_carries_the_reducers_reaction_torque():
    """Static balance of the whole reducer: the housing's torsional mounting
    carries output torque minus input torque, (1 - 1/25) x the brake's (without
    TE, whose slope would change the instantaneous ratio and so the input's
    share by ~0.3 %); each
    housing section's mounting carries the same radial force as its ring's
    support (nothing else touches the section), zero here for equal load
    sharing; the accelerometers sit on the sections."""
    from reducer_fmu.engine.codes import EL_FORCE
    m, st = bench_start(0.0, 50.0, te_amp=0.0, **HOUSING)
    step(m, st, 1e-6)                              # fills the element outputs
    names = list(m.element_names)
    mount = names.index("housing.mount.torsion")
    assert abs(st.el[mount, EL_FORCE]) == pytest.approx(50.0 * (1 - 1 / 25.0), rel=1e-6)
    for k in (1, 2):
        ring = st.el[names.index(f"stage{k}.ring.support"), EL_FORCE]
        sec = st.el[names.index(f"stage{k}.housing.mount"), EL_FORCE]
        assert sec == pytest.approx(ring, abs=1e-6) and abs(sec) < 1e-3
        assert m.layout[k - 1].housing is not None


def test_iso_grade_sets_the_gear_errors_left_at_zero():
    """iso_grade 5: the stage-1 sun (d = 18 x 0.8 mm / cos 20 deg) gets
    F_pT = 0.002 d + 0.55 sqrt(d) + 0.7 m_n + 12 um and e = 0.9 F_pT / 2; an
    eccentricity given explicitly stays; grade 0 leaves every error at 0; a
    grade outside 0..11 is refused by name."""
    from reducer_fmu.params import resolve
    from reducer_fmu.reducers.base import CONTRACT_PARAMS
    p = resolve(planetary.PARAMS + CONTRACT_PARAMS, {"iso_grade": 5, "ecc_ring1": 3e-6})
    e1 = planetary.gear_errors(p, 1)
    d = 18 * 0.8 / math.cos(math.radians(20))
    F = (0.002 * d + 0.55 * math.sqrt(d) + 0.7 * 0.8 + 12) * 1e-6
    assert e1["pitch_sun"] == pytest.approx(F, rel=1e-12)
    assert e1["ecc_sun"] == pytest.approx(0.45 * F, rel=1e-12)
    assert e1["ecc_ring"] == 3e-6
    assert all(v == 0.0 for v in planetary.gear_errors(resolve(planetary.PARAMS + CONTRACT_PARAMS, {}), 2).values())
    with pytest.raises(ParameterError, match="iso_grade"):
        planetary.build({"iso_grade": 12})


@pytest.mark.parametrize("hand", [1, -1])
def test_helical_meshes_thrust_the_sun_and_ring_axially_by_f_tan_beta_b(hand):
    """With axial motion, 30 N*m static: each sun's axial support carries the
    helical thrust of its meshes, sum F tan(beta_b) (beta_b the base helix
    angle, ISO 21771), the ring the same the other way, with the hand's sign;
    a planet's two meshes thrust it equally and oppositely (no net axial force
    on its pin) and so the carrier carries none."""
    from reducer_fmu.engine.codes import EL_FORCE
    from reducer_fmu.reducers.gear_geometry import GearPair
    m, st = bench_start(0.0, 30.0, axial=1, helix_hand=hand)
    step(m, st, 1e-7)
    names = list(m.element_names)
    for k, (zs, zp) in ((1, (18, 27)), (2, (21, 31))):
        tb = math.tan(GearPair(zs, zp, 0.8e-3, math.radians(20), math.radians(20), 8e-3).base_helix_angle)
        F = sum(st.el[e, EL_FORCE] for e in m.layout[k - 1].meshes_sp)
        sun = st.el[names.index(f"stage{k}.sun.axial"), EL_FORCE]
        ring = st.el[names.index(f"stage{k}.ring.axial"), EL_FORCE]
        assert sun == pytest.approx(-hand * F * tb, rel=1e-9)
        assert ring == pytest.approx(hand * F * tb, rel=1e-9)
        for n in (1, 2, 3):
            assert abs(st.el[names.index(f"stage{k}.planet{n}.axial"), EL_FORCE]) < 1e-6 * F
        assert abs(st.el[names.index(f"stage{k}.carrier.axial"), EL_FORCE]) < 1e-6 * F


def test_axial_model_tends_to_the_transverse_one_as_the_axial_supports_stiffen():
    """As every axial support stiffens the members stop moving axially and the
    windup under 80 N*m tends to the transverse-plane model's, the difference
    falling in proportion to the axial compliance."""
    from reducer_fmu.engine.simulate import transmission_error
    _, st0 = bench_start(0.0, 80.0, te_amp=0.0)
    te0 = transmission_error(_, st0.y)
    diffs = []
    for k in (1e9, 1e10, 1e11):
        m, st = bench_start(0.0, 80.0, te_amp=0.0, axial=1, k_axial_planet=k, k_axial_carrier=k,
                            k_axial_sun=k, k_axial_ring=k)
        diffs.append(transmission_error(m, st.y) - te0)
    assert abs(diffs[0]) > 1e-3 * abs(te0)                 # the axial compliance does show
    assert diffs[1] / diffs[0] == pytest.approx(0.1, rel=0.05)
    assert diffs[2] / diffs[1] == pytest.approx(0.1, rel=0.05)


@pytest.mark.parametrize("load", [0.5, 2.0])
def test_a_light_load_bench_starts_from_its_static_equilibrium(load):
    """At 1000 rpm and 0.5 or 2 N*m every mesh starts inside its backlash and
    plain Newton crawls (it failed before load continuation): the start is
    found, and the stage-2 sun meshes carry the lever-rule torque load / 5:
    to 1e-6 without TE, within 0.5 % with it (the TE's slope changes the
    instantaneous ratio: 0.2-0.33 % here)."""
    from reducer_fmu.engine.codes import EL_FORCE
    s2 = planetary._stage(planetary.build({}).params, 2, False)[0]
    for over, rel in (({"te_amp": 0.0}, 1e-6), ({}, 5e-3)):
        m, st = bench_start(1000 * RPM, load, **over)
        step(m, st, 1e-7)
        torque = sum(st.el[e, EL_FORCE] for e in m.layout[1].meshes_sp) * s2.r_bs
        assert torque == pytest.approx(load / 5.0, rel=rel)
