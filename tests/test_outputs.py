"""The reducer outputs the co-simulation layer computes from the state
(reducers/base.py StateOutput over rcs_output_value), each kind against
its plain numpy statement on a real model state; bad parameters are refused.
The point acceleration is checked against the time derivative of its
velocity in tests/test_planetary.py."""
import math

import numpy as np
import pytest

from reducer_fmu import reducers, step
from reducer_fmu.engine.codes import EL_FORCE, EL_FX, EL_FY
from reducer_fmu.engine.simulate import assembled_state
from reducer_fmu.reducers import base
from reducer_fmu.reducers import ringplate as rp


@pytest.fixture(scope="module")
def loaded():
    """The ring-plate's rated bench after 5 ms: every bearing and mesh loaded."""
    spec = reducers.get("ringplate")
    m = spec.build({"drive_mode": 1, "load_mode": 1, "J_load": 0.5})
    st = assembled_state(m, 0.0, 1500 * 2 * math.pi / 60 / m.ratio)
    st.u[m.ports["flange"]] = 4000.0
    step(m, st, 5e-3)
    return m, st


def test_element_sums_share_and_peak_share_follow_their_statements(loaded):
    m, st = loaded
    h = list(m.layout["housing"])
    z = np.array(rp._housing_z(m))
    fx, fy = st.el[h, EL_FX], st.el[h, EL_FY]
    assert abs(fx).max() > 1.0 and abs(fy).max() > 1.0
    Fx, Fy, Mx, My = rp.shaking(m, st)
    assert Fx == pytest.approx(fx.sum(), rel=1e-12) and Fy == pytest.approx(fy.sum(), rel=1e-12)
    assert Mx == pytest.approx(-(z * fy).sum(), rel=1e-12) and My == pytest.approx((z * fx).sum(), rel=1e-12)
    f = np.abs(st.el[list(m.layout["meshes"]), EL_FORCE])
    assert rp.load_sharing(m, st) == pytest.approx(f.max() / f.mean(), rel=1e-12) and f.max() > 0
    group = list(m.layout["meshes"])
    share = base.share(lambda m_: group[1], lambda m_: group, EL_FORCE, 2.0)
    F = st.el[group, EL_FORCE]
    assert share(m, st) == pytest.approx(2.0 * F[1] / F.sum(), rel=1e-12)


def test_shares_of_an_unloaded_group_are_one():
    """No load on any mesh of the group: the share and the peak share are 1
    (equal shares), not 0/0."""
    m = reducers.get("compact").build({})
    st = assembled_state(m)
    e = m.element("mesh")
    assert base.share(lambda m_: e, lambda m_: [e], EL_FORCE, 1.0)(m, st) == 1.0
    assert base.peak_share(lambda m_: [e], EL_FORCE)(m, st) == 1.0


@pytest.mark.parametrize("q", [-0.5, 0.0, 4 * math.pi, 7.0, -13.0, 1e-17])
def test_angle_wraps_into_zero_to_two_pi_as_python_does(q):
    m = reducers.get("compact").build({})
    st = assembled_state(m)
    d = m.ports["input"]
    st.y[d] = q
    value = base.angle(lambda m_: d, lambda m_: 0.25)(m, st)
    assert value == (q + 0.25) % (2 * math.pi) and 0.0 <= value < 2 * math.pi


def test_parameters_that_do_not_fit_the_model_are_refused():
    m = reducers.get("compact").build({})
    st = assembled_state(m)
    n_el = len(m.element_names)
    with pytest.raises(ValueError, match="does not fit"):
        base.element_output(lambda m_: n_el, EL_FORCE)(m, st)          # no such element
    with pytest.raises(ValueError, match="does not fit"):
        base.angle(lambda m_: m.n_dof, lambda m_: 0.0)(m, st)          # no such DOF
    with pytest.raises(ValueError, match="does not fit"):
        base.element_sum(lambda m_: [0, 0], EL_FORCE, lambda m_: [1.0])(m, st)   # one weight short
