"""Double Differential Reducer: Willis kinematics and the tooth-set check, the
ratio search, the 21-DOF model's rigid kinematics, torque balance and
symmetry, and the mean output speed on the source's bench."""
import math

import numpy as np
import pytest

from reducer_fmu import State, reducers, simulate
from reducer_fmu.engine.checks import ParameterError
from reducer_fmu.engine.equilibrium import static_equilibrium
from reducer_fmu.engine.codes import EL_FORCE, N_EL_OUT
from reducer_fmu.engine.ccore import core_of
from reducer_fmu.reducers.ddr import MESHES, geometry
from reducer_fmu.reducers.ddr_kinematics import IncompatibleTeeth, ToothSet, search
from reducer_fmu.units import RPM

SPEC = reducers.get("ddr")
PRESET = ToothSet(21, 27, 64, 14, 18, 53)


def _willis_ratio(ts):
    """Both differentials solved as a linear system in (w_c, w_p, w_8) for
    w_1 = w_5 = 1, w_4 = 0: rolling at every pitch point in the carrier frame."""
    z1, z2, z4, z5, z6, z8 = ts.z1, ts.z2, ts.z4, ts.z5, ts.z6, ts.z8
    # unknowns x = (w_c, w_p, w_8); z_side (w_side - w_c) = +-z_planet w_p
    A = np.array([[-z1, -z2, 0.0],          # gear 1, one side of planet 2
                  [-z4, z2, 0.0],           # gear 4 (held), the other side
                  [-z8, z6, z8]])           # gear 8, the side of planet 6 opposite gear 5
    rhs = np.array([-z1, 0.0, 0.0])
    wc, wp, w8 = np.linalg.solve(A, rhs)
    # gear 5 on planet 6's other side must roll too: z5 (1 - w_c) = z6 w_p
    return 1.0 / w8, z5 * (1.0 - wc) - z6 * wp


def test_preset_ratio_is_the_design_ratio_and_willis_agrees():
    ratio, slip5 = _willis_ratio(PRESET)
    assert slip5 == pytest.approx(0.0, abs=1e-12)
    assert PRESET.check().ratio == pytest.approx(ratio, rel=1e-12)
    assert abs(PRESET.ratio / 20.76 - 1.0) < 1e-3
    assert SPEC.build({}).ratio == pytest.approx(PRESET.ratio, rel=1e-12)


def test_incompatible_tooth_set_is_refused_naming_the_relation():
    bad = ToothSet(21, 27, 64, 15, 18, 53)
    ratio, slip5 = _willis_ratio(bad)
    assert slip5 != 0.0                      # gear 5 would not roll: the train locks
    with pytest.raises(IncompatibleTeeth, match=r"z5\*z2 = 15\*27 = 405 differs from z6\*z1 = 18\*21 = 378"):
        bad.check()
    with pytest.raises(ParameterError, match="z5"):
        SPEC.build({"z5": 15})
    with pytest.raises(ParameterError, match="ratio"):
        SPEC.build({"ratio": 20.0})


def test_ratio_search_lists_compatible_sets_sorted_by_error():
    found = search(20.76, tolerance=1e-3, limit=50)
    assert len(found) == 50
    errs = [e for e, _ in found]
    assert np.all(np.diff(errs) >= -1e-12) and max(errs) <= 1e-3
    for err, ts in found:
        ts.check()
        assert abs(_willis_ratio(ts)[0] / 20.76 - 1.0) == pytest.approx(err, abs=1e-12)
    # what the preset's source says: the most efficient set within 2e-5 of 20.76
    close = [ts for e, ts in search(20.76, tolerance=2e-5, limit=10_000)]
    assert PRESET in close
    assert max(ts.efficiency() for ts in close) == pytest.approx(PRESET.efficiency(), rel=1e-12)


def test_mesh_power_balances_in_the_carrier_frame():
    """Power into the gear train in the carrier frame (input side, housing
    gear) equals the power out (output gear): the carrier frame conserves it."""
    ts = PRESET
    c, o, i = ts.carrier, ts.output, ts.ratio
    # per unit input power, signed: T1 (w1 - wc) + T4 (0 - wc) + T8 (w8 - wc) with T8 = -i T1, T4 = (i-1) T1
    p_in, p_4, p_8 = (1 - c), (i - 1) * (-c), -i * (o - c)
    assert p_in + p_4 + p_8 == pytest.approx(0.0, abs=1e-12)
    pw = ts.mesh_power()
    assert [pw["input (12, 56)"], pw["housing (24)"], pw["output (68)"]] == \
        pytest.approx([abs(p_in), abs(p_4), abs(p_8)], rel=1e-12)


def test_mesh_normals_carry_the_torque_share_cos_alpha_cos_beta():
    p = SPEC.build({}).params
    for mesh, (side, pl, n, point) in geometry(p).items():
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
        t = np.cross([0, 0, 1.0], point)
        t /= np.linalg.norm(t)
        assert n @ t == pytest.approx(math.cos(p["alpha_n"]) * math.cos(p["beta"]), rel=1e-12), mesh


def _static(load):
    m = SPEC.build({"te_scale": 0.0})
    st = State.initial(m)
    st.u[m.ports["input"]] = load / m.ratio
    static_equilibrium(m, st)
    Q = np.zeros(m.n_dof)
    el = np.zeros((len(m.element_names), N_EL_OUT))
    core_of(m).internal_forces(st.y, Q, el)
    return m, st, Q, el


def test_torque_balance_symmetry_and_housing_reaction():
    """Output held, input torque T1: the flange reacts i T1 (lever rule), the
    housing gear reacts (i - 1) T1 (global balance about z), the two planets
    carry equal mesh forces, and the symmetric layout leaves the side gears'
    radial bearings unloaded."""
    T_out = 50.0
    m, st, Q, el = _static(T_out)
    T1 = T_out / m.ratio
    assert -Q[m.ports["flange"]] == pytest.approx(-T_out, rel=1e-9)
    geo = geometry(m.params)
    T4 = 0.0
    for mesh in ("24", "34"):
        _, _, n, point = geo[mesh]
        T4 += el[m.element_names.index(f"mesh{mesh}"), EL_FORCE] * float(n @ np.cross([0, 0, 1.0], point))
    assert T4 == pytest.approx((m.ratio - 1.0) * T1, rel=1e-9)
    F = {k: el[m.element_names.index(f"mesh{k}"), EL_FORCE] for k in MESHES}
    for a, b in (("12", "13"), ("24", "34"), ("56", "57"), ("68", "78")):
        assert F[a] == pytest.approx(F[b], rel=1e-9)
        assert abs(F[a]) > 1.0
    for g in ("1", "5", "8"):
        assert abs(el[m.element_names.index(f"bearing{g}.radial"), EL_FORCE]) < 1e-6 * abs(F["68"])


def test_mean_output_speed_at_200_rpm_is_input_over_ratio():
    """The source's bench, 200 r/min input and 200 N m, TE and stiffness
    fluctuation on: every mesh phase is locked to the planets' spin, so the
    steady state repeats every 2 pi / (gcd(z2, z6) w_p); the output angle
    advanced over whole such periods gives the mean speed."""
    m = SPEC.build({"drive_mode": 1, "load_mode": 1, "start_loaded": 1})
    w_in = 200.0 * RPM
    st = State.initial(m)
    n = m.n_dof
    st.y[n:2 * n] = m.kinematics * w_in / m.ratio
    u = np.zeros(n)
    u[m.ports["flange"]] = -200.0
    st.u[:] = u
    static_equilibrium(m, st)
    ts = PRESET
    T = 2 * math.pi / (math.gcd(ts.z2, ts.z6) * abs(ts.planet) * w_in)
    # the start's slowest transient decays at about 8 1/s (measured: the mean over
    # 2 periods is off by 4e-6, 1.6e-6, 5e-7, 7e-8 after 0, 2, 4, 6 periods): 8 periods
    k = 8
    r = simulate(m, 12 * T, T / k, forces=u, state=st, motion={m.ports["input"]: lambda t: (None, w_in)})
    phi = r.q[:, m.ports["flange"]]
    mean = (phi[12 * k] - phi[8 * k]) / (4 * T)     # 4 whole periods after 8
    assert mean == pytest.approx(w_in / m.ratio, rel=1e-6)
