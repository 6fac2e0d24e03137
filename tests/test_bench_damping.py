"""The contract's bench_damping: the test bench's load machine as a damper
against its mean speed. It adds c / (2 J) to the load mode's decay rate,
carries none of the load, and exists only in the bench layout."""
import math

import numpy as np
import pytest

from reducer_fmu import reducers
from reducer_fmu.reducers.contract import brake_torque, engine_bench
from reducer_fmu.engine.checks import ParameterError
from reducer_fmu.engine.simulate import step, transmission_error

# the compact reducer as one linear oscillator: the input held by the speed
# source, the flange (J_out + J_load) on the linear K1, nothing else nonlinear
LINEAR = {"stiffness_curve": 0, "backlash_scale": 0.0, "ripple": 0.0, "te_scale": 0.0, "efficiency": 1.0}


def _decay_rate(c: float) -> float:
    """Decay rate [1/s] of the TE's ring after a 20 N*m brake step from the
    rigid assembly at 100 rpm: a line through the log of its extremes."""
    spec = reducers.get("compact")
    m, st = engine_bench(spec, 100.0, 0.0, {**LINEAR, "bench_damping": c})
    st.u[m.ports["flange"]] = -brake_torque(20.0, 100.0, m.ratio)
    x_static = -20.0 / spec.build(LINEAR).params["K1"]
    dt, xs = 1e-5, []
    for _ in range(4000):
        assert step(m, st, dt, tol=1e-10) == 0
        xs.append(transmission_error(m, st.y) - x_static)
    a = np.abs(np.array(xs))
    k = np.flatnonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:])) + 1
    y0, y1, y2 = a[k - 1], a[k], a[k + 1]
    d = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)          # parabola through each extreme
    t, amp = (k + d) * dt, y1 - 0.25 * (y0 - y2) * d
    assert len(t) >= 10
    return -np.polyfit(t, np.log(amp), 1)[0]


def test_it_adds_c_over_2j_to_the_load_modes_decay_rate():
    """A single-degree-of-freedom oscillator of inertia J decays at (c_own +
    c) / (2 J): the bench damper's c adds c / (2 J) with J = J_out + J_load.
    The ring is exponential, so the extremes' line gives the rate to the
    integration's accuracy (tol 1e-10), far inside 1e-5."""
    p = reducers.get("compact").build(LINEAR).params
    J = p["J_out"] + p["J_load"]
    s0 = _decay_rate(0.0)
    for c in (2.0, 5.0):
        assert _decay_rate(c) - s0 == pytest.approx(c / (2 * J), rel=1e-5)


@pytest.mark.parametrize("spec", reducers.all_specs(), ids=lambda s: s.name)
def test_it_carries_no_load_and_only_the_bench_has_it(spec):
    """The static equilibrium under the bench's load is the same with and
    without it (zero under rigid motion); the co-simulation layouts are built
    without it (the same packed model); the bench's has one element more."""
    speed, load = spec.default_speed_rpm, spec.default_load_nm
    _, a = engine_bench(spec, speed, load, {})
    _, b = engine_bench(spec, speed, load, {"bench_damping": 10.0})
    np.testing.assert_allclose(b.y, a.y, rtol=1e-12, atol=1e-15)
    for dm, lm in ((0, 0), (0, 2)):
        m0, m1 = (spec.build({"drive_mode": dm, "load_mode": lm, "bench_damping": c}) for c in (0.0, 10.0))
        assert all(np.array_equal(u, v) for u, v in zip(m0.packed, m1.packed))
    m0, m1 = (spec.build({"drive_mode": 1, "load_mode": 1, "bench_damping": c}) for c in (0.0, 10.0))
    assert not all(u.shape == v.shape and np.array_equal(u, v) for u, v in zip(m0.packed, m1.packed))


def test_a_negative_value_is_refused_by_name():
    with pytest.raises(ParameterError, match="bench_damping = -1"):
        reducers.get("compact").build({"bench_damping": -1.0})
    assert math.isfinite(reducers.get("compact").build({"bench_damping": 0.0}).ratio)
