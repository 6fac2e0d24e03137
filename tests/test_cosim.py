"""The C co-simulation layer through its Python binding (engine/cosim.py),
on every integrator: a saved state repeats the uninterrupted run bit for
bit, a state of another model is refused, and the layer's outputs are the
engine's quantities at the same state."""
import math

import numpy as np
import pytest

from reducer_fmu import reducers
from reducer_fmu.engine import cosim
from reducer_fmu.engine.simulate import flange_torque, transmission_error
from reducer_fmu.fmu.native import built_model_bytes

SOLVER = {"tolerance": 1e-5, "max_step": 0.0}


def instance(name, integrator, **values):
    spec = reducers.get(name)
    v = {"drive_mode": 1, "load_mode": 1, "start_loaded": 1, **values}
    m = spec.build(v) if integrator is None else spec.build(v, integrator=integrator)
    log = []
    c = cosim.Cosim(cosim.CosimModel(built_model_bytes(spec, m, SOLVER)), lambda st, msg: log.append((st, msg)))
    k = c.model.index
    c.set(k["w_in_ref"], spec.default_speed_rpm * 2 * math.pi / 60)
    c.set(k["tau_load"], math.copysign(spec.default_load_nm, m.ratio))
    assert c.init() == cosim.OK, log
    return m, c, log


def outputs(c, names=("tau_out", "te", "w_in", "w_load", "tau_motor", "E_loss")):
    return [c.get(c.model.index[n]) for n in names]


def run(c, k0, k1, H=1e-4):
    """Steps k0 .. k1 - 1 of H; the outputs after each."""
    rows = []
    for k in range(k0, k1):
        assert c.step(k * H, H) == cosim.OK
        rows.append(outputs(c))
    return rows


@pytest.mark.parametrize("integrator", ["dopri5", "ros2", "radau"])
def test_a_saved_state_repeats_the_uninterrupted_run_on_every_integrator(integrator):
    _, a, _ = instance("planetary", integrator)
    _, ref, _ = instance("planetary", integrator)
    for c in (a, ref):
        run(c, 0, 50)
    saved = a.save()
    uninterrupted = run(ref, 50, 150)
    for _ in range(2):
        assert a.load(saved) == cosim.OK
        assert run(a, 50, 150) == uninterrupted


def test_a_restore_with_tuned_values_continues_the_tuned_model():
    """With J_load and a study scale tuned, a state restored into the same
    instance (whose tuned buffer is current) and into one initialised with
    the built values (which recomputes it) both repeat the uninterrupted run
    bit for bit."""
    tuned = {"J_load": 0.2, "stiffness_scale": 1.7}
    a, ref, fresh = (instance("planetary", None)[1] for _ in range(3))
    spec = reducers.get("planetary")
    for c in (a, ref):        # re-initialised with the tuned values
        cosim.lib().rcs_reset(c.ptr)
        c.set(c.model.index["w_in_ref"], spec.default_speed_rpm * 2 * math.pi / 60)
        c.set(c.model.index["tau_load"], spec.default_load_nm)
        for k, v in tuned.items():
            assert c.set(c.model.index[k], v) == cosim.OK
        assert c.init() == cosim.OK
    for c in (a, ref):
        run(c, 0, 30)
    saved = a.save()
    uninterrupted = run(ref, 30, 80)
    for c in (a, a, fresh):
        assert c.load(saved) == cosim.OK
        assert run(c, 30, 80) == uninterrupted


def test_a_state_of_another_model_is_refused():
    _, a, log = instance("compact", None)
    _, b, _ = instance("planetary", "radau")
    assert a.load(b.save()) == cosim.ERROR
    assert a.load(a.save()[:100]) == cosim.ERROR
    assert any("not a state of this FMU" in msg or "another FMU" in msg for _, msg in log)


def test_the_layers_outputs_are_the_engines_quantities():
    """tau_out and te at the loaded start equal the engine's flange torque
    and transmission error at the layer's state (rcs_coupled_force on the
    planetary's inertially coupled flange)."""
    m, c, _ = instance("planetary", "radau")
    c.step(0.0, 1e-4)

    class View:
        y, u, Q, el = c.y.copy(), c.u.copy(), c.Q.copy(), c.el.copy()

    assert c.get(c.model.index["te"]) == transmission_error(m, View.y)
    assert c.get(c.model.index["tau_out"]) == pytest.approx(flange_torque(m, View), rel=1e-12)
    assert np.isfinite(outputs(c)).all()


@pytest.mark.parametrize("name", ["compact", "planetary", "ddr", "ringplate"])
@pytest.mark.parametrize("factor", [0.3, 3.0])
def test_the_tunables_recompute_the_model_the_builder_lays_out(name, factor):
    """The study scales, J_load and the declared law parameters set on the
    layer (the model's tunable fields, engine/csrc/reducer_cosim.c
    apply_tunables) give the
    float buffer the Python builder lays out at those values, field by field
    (to 1e-9 of each field's largest entry: the inverse mass matrix and the
    velocity scales come from the layer's own Cholesky and eigenvalue code)."""
    from reducer_fmu.engine.ccore import MODEL_FIELDS
    spec = reducers.get(name)
    bench = {"drive_mode": 1, "load_mode": 1, "bench_damping": 5.0}     # with a friction element
    built = spec.build(bench)
    p = built.params
    tuned = {"stiffness_scale": factor, "backlash_scale": factor, "te_scale": factor,
             "J_load": factor * p["J_load"]}
    hi = {q.name: q.hi for q in spec.all_params}
    for law in built.tunables:         # the declared law parameters: efficiencies, friction, onsets
        v = p[law]
        tuned[law] = (1.0 - (1.0 - v) * factor if law == "efficiency"
                      else (v * factor if v > 0 else 0.1 * factor * min(1.0, hi[law])))
    assert "bench_damping" in built.tunables
    c = cosim.Cosim(cosim.CosimModel(built_model_bytes(spec, built, SOLVER)))
    for k, v in tuned.items():
        assert c.set(c.model.index[k], v) == cosim.OK
    assert c.init() == cosim.OK
    F = c.buffer()
    ref, I = spec.build({**bench, **tuned}).packed
    assert F.size == ref.size and np.array_equal(I, built.packed[1])
    changed = 0
    for k, (field, dtype) in enumerate(MODEL_FIELDS):
        off, n, buf = (int(x) for x in I[3 * k:3 * k + 3])
        if buf != 0 or n == 0:
            continue
        a, b = F[off:off + n], ref[off:off + n]
        fin = np.isfinite(b)
        assert np.array_equal(np.isfinite(a), fin), field
        size = max(np.abs(b[fin]).max(initial=0.0), 1e-300)
        assert np.abs(a[fin] - b[fin]).max(initial=0.0) <= 1e-9 * size, field
        changed += not np.array_equal(a, built.packed[0][off:off + n])
    assert changed >= 5          # the scales and J_load did change the model


@pytest.mark.parametrize("name", [s.name for s in reducers.all_specs()])
def test_a_loaded_start_in_the_interface_coupling_holds_the_flange_at_the_link(name):
    """start_loaded = 1 with torque in and the link inside the FMU (drive_mode
    0, load_mode 2: both ends free): the flange is held at phi_out for the
    static equilibrium, so the start is the motion
    coupling's (load_mode 0: flange prescribed) bit for bit, the reducer wound
    up under the motor torque. With the link's torque balancing the lever
    rule the output torque then stays within 1 % of the load over 10 ms,
    where the unloaded start's load step swings it by tens of percent."""
    spec = reducers.get(name)
    T = 0.5 * spec.default_load_nm / abs(spec.build({}).ratio)
    states, spans = {}, {}
    for lm, sl in ((0, 1), (2, 1), (2, 0)):
        m = spec.build({"drive_mode": 0, "load_mode": lm, "start_loaded": sl})
        log = []
        c = cosim.Cosim(cosim.CosimModel(built_model_bytes(spec, m, SOLVER)), lambda st, msg: log.append(msg))
        k = c.model.index
        c.set(k["tau_in"], T)
        c.set(k["phi_out"], 0.3)
        c.set(k["w_out"], 0.0)
        if lm == 2:
            c.set(k["tau_link"], -T * m.ratio)
        assert c.init() == cosim.OK, log
        states[lm, sl] = c.y[:2 * m.n_dof].copy()
        if lm == 2:
            tau = []
            for i in range(100):
                assert c.step(i * 1e-4, 1e-4) == cosim.OK, log
                tau.append(c.get(k["tau_out"]))
            spans[sl] = np.ptp(tau) / abs(T * m.ratio)
    assert list(states[2, 1]) == list(states[0, 1])
    assert spans[1] < 0.01 and spans[0] > 0.2
