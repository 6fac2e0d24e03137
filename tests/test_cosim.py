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


@pytest.mark.parametrize("integrator", ["dopri5", "ros2", "radau"])
def test_a_saved_state_repeats_the_uninterrupted_run_on_every_integrator(integrator):
    _, a, _ = instance("planetary", integrator)
    _, ref, _ = instance("planetary", integrator)
    H = 1e-4
    for c in (a, ref):
        for k in range(50):
            assert c.step(k * H, H) == cosim.OK
    saved = a.save()
    uninterrupted = []
    for k in range(50, 150):
        ref.step(k * H, H)
        uninterrupted.append(outputs(ref))
    for _ in range(2):
        assert a.load(saved) == cosim.OK
        run = []
        for k in range(50, 150):
            a.step(k * H, H)
            run.append(outputs(a))
        assert run == uninterrupted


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
