"""The periodic start of a bench (engine/periodic.py, csrc/reducer_periodic.c):
the state it finds repeats itself, the ring-plate's rated bench starts on its
settled envelope, and the co-simulation layer's start_loaded = 2 is the same
call."""
import math

import numpy as np
import pytest

from reducer_fmu import reducers, step
from reducer_fmu.engine import cosim
from reducer_fmu.engine.periodic import periodic_state
from reducer_fmu.engine.simulate import flange_torque
from reducer_fmu.fmu.native import built_model_bytes
from reducer_fmu.reducers.contract import engine_bench

# the compact reducer with every excitation locked to the input angle (whole
# orders per input revolution): one input revolution is a period
LOCKED = {"te1_amp": 0.0, "te2_order": 14.0, "ripple_order": 14.0}


def _shoot_coords(m, st, w_ref):
    n = m.n_dof
    free = np.flatnonzero(m.arrays.prescribed == 0)
    kin = np.asarray(m.kinematics)
    return np.concatenate([(st.y[:n] - kin * w_ref * st.t)[free], st.y[n:2 * n][free]])


def _one_period_drift(m, st, period, w_ref, tol):
    """Largest change of the shooting coordinates over one more period, over their swing in it."""
    x0, xs = _shoot_coords(m, st, w_ref), []
    for _ in range(100):
        assert step(m, st, period / 100, tol=tol) == 0
        xs.append(_shoot_coords(m, st, w_ref))
    xs = np.array(xs)
    swing = np.maximum(np.ptp(np.vstack([x0, xs]), axis=0), 1e-300)
    return float(np.max(np.abs(xs[-1] - x0) / swing))


def test_newton_shooting_converges_on_a_smooth_bench_and_the_state_repeats():
    """Contacts closed under the brake, excitations input-locked: each Newton
    iteration cuts the residual by over 10x (the map is nearly affine), and
    the start found (at integrator tolerance 1e-10) repeats over a further
    period, stepped outside the shooting with other steps, to 1e-7 of each
    coordinate's swing, where the static start drifts by over 1 % (its
    load-step transient)."""
    spec = reducers.get("compact")
    residuals = []
    for k in range(4):
        m, st = engine_bench(spec, 1000.0, 30.0, LOCKED)
        residuals.append(periodic_state(m, st, max_iter=k, rtol=1e-12).residual)
    assert all(b < a / 10 for a, b in zip(residuals, residuals[1:])), residuals
    m, st = engine_bench(spec, 1000.0, 30.0, LOCKED)
    w_ref = st.y[m.n_dof + m.ports["input"]] / m.ratio
    static = engine_bench(spec, 1000.0, 30.0, LOCKED)[1]
    r = periodic_state(m, st, tol=1e-10, rtol=1e-9)
    assert r.converged and r.period == pytest.approx(60.0 / 1000.0)
    n = m.n_dof
    assert np.all(st.y[2 * n:3 * n + 3] == 0.0)          # the works restart at zero
    assert _one_period_drift(m, st, r.period, w_ref, 1e-10) < 1e-7
    assert _one_period_drift(m, static, r.period, w_ref, 1e-10) > 1e-2


def test_the_ring_plates_rated_bench_starts_on_its_settled_envelope():
    """1500 rpm, 4 kN*m on the bench flywheel: from the periodic start the
    first 0.1 s of tau_out stays within 5 % (of the settled range) of the
    envelope it settles to by 0.2-0.4 s, and below the 12 kN*m peak; from the
    static equilibrium the start-up transient leaves that envelope by more
    than that 5 %."""
    spec = reducers.get("ringplate")
    peak = spec.build().params["peak_torque"]
    excess = {}
    for periodic in (True, False):
        m, st = engine_bench(spec, spec.default_speed_rpm, spec.default_load_nm, periodic=periodic)
        tau = []
        for _ in range(4000):
            assert step(m, st, 1e-4) == 0
            tau.append(flange_torque(m, st))
        tau, t = np.array(tau), np.arange(1, 4001) * 1e-4
        early, late = tau[t <= 0.1], tau[t >= 0.2]
        excess[periodic] = max(early.max() - late.max(), late.min() - early.min()) / np.ptp(late)
        if periodic:
            assert np.abs(tau).max() < peak
    assert excess[True] < 0.05, excess
    assert excess[False] > 0.05, excess


def _layer(spec, values, **inputs):
    m = spec.build({"drive_mode": 1, "load_mode": 1, **values})
    log = []
    c = cosim.Cosim(cosim.CosimModel(built_model_bytes(spec, m, {"tolerance": spec.default_tol, "max_step": 0.0})),
                    lambda st, msg: log.append((st, msg)))
    for k, v in inputs.items():
        c.set(c.model.index[k], v)
    return c, log


def test_the_layers_periodic_start_is_the_engines_bit_for_bit():
    """start_loaded = 2 in the co-simulation layer (under every FMU) starts
    from the state engine/periodic.py finds, to the last bit."""
    spec = reducers.get("compact")
    w_in = 1000.0 * 2 * math.pi / 60
    c, log = _layer(spec, LOCKED, w_in_ref=w_in, tau_load=30.0, start_loaded=2, J_load=0.05)
    assert c.init() == cosim.OK, log
    assert [m for s, m in log if "start_loaded = 2: periodic steady state" in m], log
    m, st = engine_bench(spec, 1000.0, 30.0, {**LOCKED, "J_load": 0.05})
    periodic_state(m, st, tol=spec.default_tol)
    n = m.n_dof
    np.testing.assert_array_equal(c.y[:2 * n], st.y[:2 * n])


def test_the_periodic_start_outside_a_bench_is_refused_by_name():
    spec = reducers.get("compact")
    c, log = _layer(spec, {}, w_in_ref=0.0, tau_load=30.0, start_loaded=2)
    assert c.init() != cosim.OK
    assert [m for s, m in log if "start_loaded = 2" in m and "w_in_ref != 0" in m], log
