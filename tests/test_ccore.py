"""The C core (engine/csrc through engine/ccore.py) against the numba kernel
it replaces: the same equations written in the same order give the same
floating-point results, so every comparison here is exact (bit for bit), over
every registered reducer and every element kind."""
import pickle

import numpy as np
import pytest

from reducer_fmu import reducers
from reducer_fmu.engine import ccore, kernel, radau, stepping
from reducer_fmu.engine.elements import KIND_NAMES
from reducer_fmu.engine.simulate import assembled_state

# each reducer with the explicit, the linearly implicit and the Radau loop;
# the planetary also with its housing on the mounting (rotating frames,
# turning-frame supports) and axial motion; the ring-plate has eccentrics,
# unbalances and orbit meshes; the DDR an inertially coupled mass matrix
CASES = [("compact", {}, None), ("ringplate", {}, "dopri5"), ("ringplate", {}, "ros2"),
         ("ringplate", {}, "radau"), ("ddr", {}, "dopri5"), ("ddr", {}, "ros2"), ("ddr", {}, "radau"),
         ("planetary", {}, "ros2"), ("planetary", {}, "radau"),
         ("planetary", {"m_housing1": 1.0, "m_housing2": 1.2, "axial": 1}, "dopri5")]


def build(name, values, integrator):
    spec = reducers.get(name)
    return spec.build(values) if integrator is None else spec.build(values, integrator=integrator)


@pytest.fixture(scope="module", params=CASES, ids=lambda c: f"{c[0]}-{c[2] or 'default'}"
                + ("-housing-axial" if c[1] else ""))
def case(request):
    m = build(*request.param)
    st = assembled_state(m, 0.3, 20.0 / m.ratio)
    rng = np.random.default_rng(7)
    n = m.n_dof
    y = st.y.copy()
    # deflect every element by one to three of the model's own deflection
    # scales, alternating in sign (so the compact's mesh is twisted through its
    # backlash), with rates of a vibration of that size
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    y[:n] += sign * m.arrays.pos_scale * rng.uniform(1.0, 3.0, n)
    y[n:2 * n] += m.arrays.vel_scale * rng.uniform(-3.0, 3.0, n)
    u = np.zeros(n)
    u[m.ports["input"]] = 0.5
    return m, y, u


def arrays(m):
    return np.zeros(m.n_dof), np.zeros((len(m.element_names), kernel.N_EL_OUT))


def test_kernel_calls_are_bit_identical(case):
    m, y, u = case
    core = ccore.core_of(m)
    (Q1, e1), (Q2, e2) = arrays(m), arrays(m)
    dy1, dy2 = np.zeros(m.n_state), np.zeros(m.n_state)
    kernel.rhs_packed(*m.packed, y, u, dy1, Q1, e1)
    core.rhs(y, u, dy2, Q2, e2)
    assert np.abs(dy1[m.n_dof:2 * m.n_dof]).max() > 0.0          # the state is loaded
    np.testing.assert_array_equal(dy2, dy1)
    np.testing.assert_array_equal(Q2, Q1)
    np.testing.assert_array_equal(e2, e1)
    p1 = kernel.internal_forces_packed(*m.packed, y, Q1, e1)
    assert core.internal_forces(y, Q2, e2) == tuple(p1)
    assert core.energy(y) == kernel.energy_packed(*m.packed, y)
    K1, K2 = np.zeros((m.n_dof, m.n_dof)), np.zeros((m.n_dof, m.n_dof))
    kernel.elastic_stiffness(m.arrays, y, e1, K1)
    core.elastic_stiffness(y, e2, K2)
    assert np.abs(K1).max() > 0.0
    np.testing.assert_array_equal(K2, K1)


def numba_advance(m):
    """The numba loop of the model's method, with a Radau workspace carried
    between calls as simulate.step carries it."""
    if m.method != "radau":
        return lambda *a: stepping.advance_packed(*m.packed, *a)
    ws = radau.workspace(m)
    return lambda *a: radau.advance_packed(*m.packed, *a, ws)


def test_step_loop_is_bit_identical(case):
    """DOPRI5, ROS2 or Radau IIA with error control and event location
    (contacts open and close: the deflected start rattles in the backlash)
    over 5 ms in ten calls (Radau carries its Jacobian, factorisations and
    stages from one to the next; the input changes after the fifth)."""
    m, y0, u0 = case
    core = ccore.core_of(m)
    ws = ccore.Workspace(core)
    ref = numba_advance(m)
    (Q1, e1), (Q2, e2) = arrays(m), arrays(m)
    y1, y2 = y0.copy(), y0.copy()
    steps = 0
    for k in range(10):
        u = u0 if k < 5 else 2.0 * u0
        t0, t1 = k * 5e-4, (k + 1) * 5e-4
        r1 = ref(y1, u, t0, t1, 1e-6, 0.0, m.h_max, 10**7, Q1, e1)
        r2 = core.advance(ws, y2, u, t0, t1, 1e-6, 0.0, m.h_max, 10**7, Q2, e2)
        assert r2 == tuple(r1) and r1[0] == stepping.OK
        np.testing.assert_array_equal(y2, y1)
        np.testing.assert_array_equal(e2, e1)
        steps += r1[3]
    assert steps > 10
    # a budget too small for the interval: the same status and kept state
    y1, y2 = y0.copy(), y0.copy()
    r1 = numba_advance(m)(y1, u0, 0.0, 0.005, 1e-6, 0.0, m.h_max, 5, Q1, e1)
    r2 = core.advance(ccore.Workspace(core), y2, u0, 0.0, 0.005, 1e-6, 0.0, m.h_max, 5, Q2, e2)
    assert r2 == tuple(r1) and r1[0] == stepping.TOO_MANY_STEPS
    np.testing.assert_array_equal(y2, y1)


def test_every_element_kind_and_the_coupled_mass_matrix_are_covered():
    kinds, coupled = set(), False
    for name, values, integrator in CASES:
        m = build(name, values, integrator)
        kinds |= {KIND_NAMES[int(k)] for k in m.arrays.el_kind}
        coupled |= m.arrays.mfull.shape[0] > 0
    assert kinds == set(KIND_NAMES.values())
    assert coupled


def test_inconsistent_buffers_are_refused():
    m = build("compact", {}, None)
    F, I = m.packed
    bad = I.copy()
    bad[1] = F.size + 10          # the mass field runs past the float buffer
    with pytest.raises(ValueError, match="layout"):
        ccore.CoreModel(F, bad, name="broken")


def test_core_and_workspace_pickle_as_fresh_objects():
    """Dask ships states between processes: the C pointers are rebuilt, not copied."""
    m = build("compact", {}, None)
    core = ccore.core_of(m)
    ws = pickle.loads(pickle.dumps(ccore.Workspace(core)))
    assert ws.ptr and ws.core.ref is not core.ref
    st = assembled_state(m, 0.0, 1.0)
    Q, e = arrays(m)
    assert ws.core.advance(ws, st.y, st.u, 0.0, 1e-3, 1e-6, 0.0, m.h_max, 10**6, Q, e)[0] == 0
