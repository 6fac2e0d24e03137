"""Double-ring-plate reducer: ratio and tooth geometry from the tooth counts,
the dead-point check of the linkage, the two-plane balance, load sharing
near the dead points and the bearing reactions, on the rated bench
(1500 r/min, 4 kN m)."""
import math

import numpy as np
import pytest

from reducer_fmu import reducers, step
from reducer_fmu.engine.checks import ParameterError
from reducer_fmu.engine.equilibrium import static_equilibrium
from reducer_fmu.engine.codes import EL_FORCE
from reducer_fmu.engine.simulate import assembled_state
from reducer_fmu.reducers import ringplate as rp
from reducer_fmu.reducers.ringplate_mechanism import dead_point_margin, phase_difference
from reducer_fmu.units import RPM

SPEC = reducers.get("ringplate")
W_IN = 1500 * RPM
REV = 2 * math.pi / W_IN
PER_REV = 400


def bench(values, load, revs, record_from=None):
    """The bench at 1500 r/min: input speed source, brake ``load`` [N m]
    resisting the output, from the static equilibrium; ``revs`` input
    revolutions in steps of 1/400 rev. Returns (model, flange angle at each
    whole revolution, rows [crank angle, F1, F2, 4 eccentric, 6 housing
    reactions, shaking Fx, Fy, Mx, My] from revolution ``record_from``)."""
    m = SPEC.build(dict(values, drive_mode=1, load_mode=1))
    st = assembled_state(m, 0.0, W_IN / m.ratio)
    st.u[m.ports["flange"]] = math.copysign(load, -m.ratio)
    if load:
        static_equilibrium(m, st)
    lay = m.layout
    ecc = [lay["ecc"][k] for k in ("in1", "in2", "s1", "s2")]
    phis, rows = [st.y[m.ports["flange"]]], []
    for r in range(revs):
        for _ in range(PER_REV):
            assert step(m, st, REV / PER_REV) == 0, f"diverged at t = {st.t}"
            if record_from is not None and r >= record_from:
                el = st.el
                rows.append([rp.crank_angle(m, st), *el[list(lay["meshes"]), EL_FORCE], *el[ecc, EL_FORCE],
                             *el[list(lay["housing"]), EL_FORCE], *rp.shaking(m, st)])
        phis.append(st.y[m.ports["flange"]])
    return m, np.array(phis), np.array(rows)


@pytest.fixture(scope="module")
def rated():
    """40 revolutions at the rated 4 kN m on a 0.5 kg m^2 bench flywheel
    (SPEC.bench_J_load), the last 4 recorded."""
    return bench({"J_load": SPEC.bench_J_load}, 4000.0, 40, record_from=36)


def test_ratio_and_gear_geometry_from_the_tooth_counts():
    """-z1/(z2 - z1) = -25.5; the zero-backlash working pressure angle of the
    table's profile shifts is the table's 43.985 deg (to the table's rounding);
    the eccentricity 5.2 mm is a little short of that pair's centre distance,
    which leaves a backlash 2 (r_b2 - r_b1)(inv a_w - inv a(e)); a ratio that
    disagrees with the teeth is refused by name."""
    m = SPEC.build({})
    assert m.ratio == -25.5
    gp = rp.pair(m.params)
    assert math.degrees(gp.working_pressure_angle) == pytest.approx(43.985, abs=0.01)
    a0 = gp.zero_backlash_centre_distance
    assert 5.2e-3 < a0 < 5.23e-3
    b = gp.backlash(5.2e-3)
    assert b == pytest.approx(2 * math.sin(gp.pressure_angle(5.2e-3)) * (a0 - 5.2e-3), rel=0.01)
    assert m.arrays.el_gap[m.layout["meshes"][0]] == pytest.approx(b / 2, rel=1e-12)
    with pytest.raises(ParameterError, match="ratio"):
        SPEC.build({"ratio": -25.0})


def test_mean_output_speed_is_input_over_ratio(rated):
    """The bench repeats every input revolution once settled (every excitation
    is locked to the crank angle: 53 mesh cycles per revolution); the output
    angle advanced over the last 4 revolutions gives the mean speed, equal to
    input / -25.5 within 1e-6 (it also ran 40 revolutions through the dead
    points)."""
    m, phis, _ = rated
    mean = (phis[-1] - phis[-5]) / (4 * REV)
    assert mean == pytest.approx(W_IN / m.ratio, rel=1e-6)


def test_phase_difference_from_the_teeth_and_the_dead_point_refused():
    """176.6038 deg = 180 - 180/53 from the tooth count; with exactly 180 deg
    both parallelograms pass their dead points together: the rigid linkage's
    smallest singular value vanishes there and the model refuses to build,
    naming the parameter; at 176.6038 deg the margin is finite."""
    assert math.degrees(phase_difference(53, 0.5)) == pytest.approx(176.6038, abs=5e-5)
    sigma, theta = dead_point_margin((0.0, math.pi), 0.2, 0.2)
    assert sigma < 1e-12 and min(abs(theta), abs(theta - math.pi)) < 1e-9
    sigma_ok, _ = dead_point_margin((0.0, phase_difference(53, 0.5)), 0.2, 0.2)
    assert sigma_ok > 10 * rp.DEAD_POINT_MARGIN
    with pytest.raises(ParameterError, match="phase_teeth"):
        SPEC.build({"phase_teeth": 0.0})


def _rotating(rows, col_x, col_y):
    """Amplitude of the once-per-revolution component turning with the crank."""
    th = rows[:, 0]
    return abs(np.mean((rows[:, col_x] + 1j * rows[:, col_y]) * np.exp(-1j * th)))


def test_counterweights_cancel_the_rigid_body_inertia_force_and_the_elastic_part_remains(rated):
    """No load, no backlash, TE or stiffness fluctuation (nothing but the
    rigid-body inertia forces excites the housing): the shaking force and
    moment turning once per revolution with the crank drop by at least 99 %
    with the computed counterweights. Under the rated load the shaking force
    with the counterweights stays far above the unbalanced inertia force:
    the elastic part, as the source reports."""
    quiet = {"backlash_scale": 0.0, "te_scale": 0.0, "k_var": 0.0}
    amp = {}
    for cw in (0, 1):
        _, _, rows = bench(dict(quiet, counterweights=cw), 0.0, 8, record_from=4)
        amp[cw] = (_rotating(rows, 13, 14), _rotating(rows, 15, 16))
    m = SPEC.build({})
    plates = 2 * (m.params["m_plate"] + 2 * m.params["m_bearing"]) * m.params["e"] * W_IN ** 2
    assert amp[0][0] > 0.01 * plates                 # near-opposite plates: a small net force
    assert amp[1][0] <= 0.01 * amp[0][0]
    assert amp[1][1] <= 0.01 * amp[0][1]
    _, _, rows = rated
    elastic = np.sqrt(np.mean(rows[:, 13] ** 2 + rows[:, 14] ** 2))
    assert elastic > 10 * amp[0][0]


def test_load_sharing_differs_most_near_the_dead_points(rated):
    """The two plates' mesh forces (averaged over each mesh cycle) differ most
    near the dead points (crank angle 0 or 180 deg for plate 1, 3.4 deg
    later for plate 2): the largest difference lies nearer to them than to
    the quarter-turn positions, and the mean difference within 45 deg of the
    dead points exceeds that within 45 deg of the quarter-turns."""
    _, _, rows = rated
    w = PER_REV // 53
    d = np.convolve(rows[:, 1] - rows[:, 2], np.ones(w) / w, mode="same")[w:-w]
    ang = np.degrees(rows[w:-w, 0]) % 180.0
    dead = np.minimum(np.minimum(ang, 180 - ang), np.abs(ang - 3.4))    # distance to a dead point
    i = int(np.argmax(np.abs(d)))
    assert dead[i] < 45.0, f"largest difference at {ang[i]:.1f} deg (mod 180)"
    assert np.abs(d[dead < 45]).mean() > np.abs(d[dead >= 45]).mean()


def test_eccentric_bearings_carry_more_than_the_housing_bearings(rated):
    """Mean over the last 4 revolutions: every eccentric-bearing reaction
    exceeds every housing-bearing reaction (the source: much larger)."""
    _, _, rows = rated
    ecc, housing = rows[:, 3:7].mean(axis=0), rows[:, 7:13].mean(axis=0)
    assert ecc.min() > housing.max(), (f"eccentric bearings {np.round(ecc / 1e3, 1)} kN, housing "
                                       f"{np.round(housing / 1e3, 1)} kN")


def _at_rest(values):
    """Static equilibrium at rest with the input and the flange held."""
    m = SPEC.build(dict(values, drive_mode=1, load_mode=0))
    st = assembled_state(m)
    static_equilibrium(m, st)
    from reducer_fmu.engine.simulate import probe
    probe_ = probe(m, st)
    st.el[:] = 0.0
    from reducer_fmu.engine.codes import N_EL_OUT
    from reducer_fmu.engine.ccore import core_of
    el = np.zeros((len(m.element_names), N_EL_OUT))
    core_of(m).internal_forces(st.y, np.zeros(m.n_dof), el)
    st.el = el
    return m, st, probe_


def test_gravity_option_the_housing_carries_the_weight():
    """gravity = 1 at rest: the housing bearings carry the whole weight
    (plates with their bearings, crankshafts, output shaft, counterweights),
    straight down; gravity is off by default (no housing force at rest)."""
    m, st, _ = _at_rest({"gravity": 1})
    p = m.params
    m_crank = math.pi * p["r_crank"] ** 2 * p["L_crank"] * 7850.0
    weight = 9.81 * (2 * (p["m_plate"] + 2 * p["m_bearing"]) + 2 * m_crank + p["m_out"]
                     + 4 * p["m_counterweight"])
    fx, fy, _, _ = rp.shaking(m, st)
    assert fy == pytest.approx(-weight, rel=1e-9)
    assert abs(fx) < 1e-9 * weight
    m0, st0, _ = _at_rest({})
    assert np.allclose(rp.shaking(m0, st0), 0.0, atol=1e-9)


def test_an_eccentric_error_strains_the_over_constrained_linkage_in_proportion():
    """A run-out error of one support eccentric, no load, at rest: the
    over-constrained linkage cannot follow it freely, so the bearings carry
    internal forces, proportional to the error (linear elasticity: twice the
    error, twice the force); without the error they carry none. The same for
    an indexing error."""
    forces = {}
    for name, err in (("de_s1", 5e-6), ("de_s1", 10e-6), ("dphi_s2", 1e-4), ("dphi_s2", 2e-4)):
        m, st, _ = _at_rest({name: err, "backlash_scale": 0.0})
        forces[name, err] = st.el[m.layout["ecc"]["s1" if name == "de_s1" else "s2"], EL_FORCE]
    assert forces["de_s1", 5e-6] > 100.0
    assert forces["de_s1", 10e-6] == pytest.approx(2 * forces["de_s1", 5e-6], rel=1e-3)
    assert forces["dphi_s2", 2e-4] == pytest.approx(2 * forces["dphi_s2", 1e-4], rel=1e-3)
    m, st, _ = _at_rest({"backlash_scale": 0.0})
    assert st.el[m.layout["ecc"]["s1"], EL_FORCE] < 1e-6


def test_loaded_start_moves_the_plates_at_their_rigid_centripetal_acceleration():
    """The equilibrium at speed is taken along the rigid motion: every orbiting
    plate accelerates at -e w^2 (cos, sin)(theta + phase) of its crank, every
    other free DOF not at all (to 1e-9 of e w^2)."""
    m = SPEC.build(dict(drive_mode=1, load_mode=1, J_load=SPEC.bench_J_load))
    st = assembled_state(m, 0.0, W_IN / m.ratio)
    st.u[m.ports["flange"]] = math.copysign(4000.0, -m.ratio)
    static_equilibrium(m, st)
    from reducer_fmu.engine.simulate import accelerations
    a, n = accelerations(m, st), m.n_dof
    scale = max(o.radius for o in m.orbits) * W_IN ** 2
    for o in m.orbits:
        th, w = st.y[o.crank], st.y[n + o.crank]
        assert a[o.x] == pytest.approx(-o.radius * w * w * math.cos(th + o.phase), abs=1e-9 * scale)
        assert a[o.y] == pytest.approx(-o.radius * w * w * math.sin(th + o.phase), abs=1e-9 * scale)
    free = [i for i in range(n) if not m.arrays.prescribed[i] and all(i not in (o.x, o.y) for o in m.orbits)]
    assert np.abs(a[free]).max() < 1e-9 * scale


def test_the_bench_report_runs_without_counterweights_on_either_fmu(reducer_fmus, native_fmus):
    """The shaking-moment comparison of ``testbench ringplate --plot``: a
    Python FMU takes counterweights = 0 as a start value; a native FMU, which
    builds it in, gets a temporary twin built from its own values (its layer
    settings too) with only counterweights changed, and the caller's start
    values pass through. The twin's shaking moment is the Python FMU's
    without counterweights at the same tolerance (to the layer's arithmetic
    at the bench's J_load, docs/fmu-contract.md), far from the one with them."""
    from reducer_fmu.bench import fmu_parameters, testbench
    from reducer_fmu.bench_reports import _without_counterweights
    sv = {"helix_slope": 1e-6, "start_loaded": 1}
    py = reducer_fmus["ringplate"]
    with _without_counterweights(py, fmu_parameters(py), sv) as (path, values):
        assert path == py and values == {**sv, "counterweights": 0}
    nat = native_fmus["ringplate"]
    p = {**fmu_parameters(nat), "tolerance": 2e-5}       # as if built with --set tolerance=2e-5
    kw = {"speed_rpm": 1500.0, "load_nm": 4000.0, "duration": 0.004, "dt": 1e-4, "progress": False}
    with _without_counterweights(nat, p, sv) as (path, values):
        assert values == sv
        twin = fmu_parameters(path)
        assert twin.pop("counterweights") == 0 and p.pop("counterweights") == 1
        assert twin == p
        bare_native = testbench(path, start_values=values, **kw).extra["shaking.Mx"]
    bare_py = testbench(py, start_values={**sv, "counterweights": 0, "tolerance": 2e-5}, **kw).extra["shaking.Mx"]
    with_cw = testbench(py, start_values={**sv, "tolerance": 2e-5}, **kw).extra["shaking.Mx"]
    swing = np.ptp(bare_py)
    assert np.abs(bare_native - bare_py).max() < 1e-9 * swing
    assert np.abs(with_cw - bare_py).max() > 0.1 * swing
