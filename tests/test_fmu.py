"""CompactReducer.fmu: contract, fmpy validation, FMU-vs-engine identity,
bad-input handling, FMU state."""
import math

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, \
    fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE

from helpers import fmpy_cli_bench, start
from reducer_fmu import State, reducers, step, probe

CONTRACT = {"tau_in": "input", "phi_out": "input", "w_out": "input", "w_in_ref": "input",
            "tau_load": "input", "tau_out": "output", "phi_in": "output", "w_in": "output",
            "te": "output", "ratio": "parameter", "efficiency": "parameter",
            "drive_mode": "parameter", "load_mode": "parameter", "J_load": "parameter"}


class Instance:
    """An fmpy FMU2Slave with a log-capturing callback."""

    def __init__(self, path, unzipdir):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.log = []
        self.dir = unzipdir

        def logger(env, name, status, category, message):
            self.log.append((status, message.decode() if message else ""))

        from fmpy.fmi2 import calloc, free
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._cb = cb
        self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="t")
        self.s.instantiate(callbacks=cb, loggingOn=True)

    def set(self, **kw):
        for k, v in kw.items():
            if self.types[k] == "Integer":
                self.s.setInteger([self.vr[k]], [int(v)])
            else:
                self.s.setReal([self.vr[k]], [float(v)])

    def get(self, *names):
        return [self.s.getInteger([self.vr[n]])[0] if self.types[n] == "Integer"
                else self.s.getReal([self.vr[n]])[0] for n in names]

    def init(self, **params):
        self.s.setupExperiment(startTime=0.0)
        self.set(**params)
        self.s.enterInitializationMode()
        self.s.exitInitializationMode()

    def close(self):
        # free the instance but keep the library loaded: unloading pythonfmu's
        # export library while its Python interpreter state lives on crashes
        # the next load in the same process
        self.s.fmi2FreeInstance(self.s.component)


@pytest.fixture(scope="module")
def unzipped(compact_fmu, tmp_path_factory):
    return extract(str(compact_fmu), unzipdir=str(tmp_path_factory.mktemp("unzipped")))


@pytest.fixture
def inst(compact_fmu, unzipped):
    i = Instance(compact_fmu, unzipped)
    yield i
    i.close()


def test_fmpy_validate_reports_no_problems(compact_fmu):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(compact_fmu)) == []


def test_contract_ports_units_and_descriptions(compact_fmu):
    md = read_model_description(str(compact_fmu))
    by = {v.name: v for v in md.modelVariables}
    for name, causality in CONTRACT.items():
        assert by[name].causality == causality, name
    for v in md.modelVariables:
        assert v.description, f"{v.name} has no description"
        if v.type == "Real":
            assert v.unit, f"{v.name} has no unit"
    assert by["te"].displayUnit == "arcmin" and by["w_in"].displayUnit == "rpm"
    units = {u.name: [d.name for d in u.displayUnits] for u in md.unitDefinitions}
    assert {"deg", "arcmin", "arcsec"} <= set(units["rad"]) and "rpm" in units["rad/s"]
    assert md.defaultExperiment.stopTime and md.coSimulation.canGetAndSetFMUstate
    assert md.coSimulation.canSerializeFMUstate and not md.coSimulation.needsExecutionTool


def test_fmu_run_equals_engine_driven_directly(inst):
    """Co-simulation layout with time-varying tau_in and a moving output:
    the FMU through fmpy and the engine stepped by hand agree to 1e-12."""
    H, n_steps = 2e-4, 400
    inst.init()
    m = reducers.get("compact").build({})
    st = start(m)
    i_in, i_fl = m.ports["input"], m.ports["flange"]
    n = m.n_dof
    te0 = st.y[i_fl] - st.y[i_in] / m.ratio
    fmu_rows, eng_rows = [], []
    for k in range(n_steps):
        t = k * H
        tau_in, w_out = 2.0 * math.sin(40 * t), 3.0 * math.cos(7 * t)
        phi_out = 3.0 / 7.0 * math.sin(7 * t)
        inst.set(tau_in=tau_in, phi_out=phi_out, w_out=w_out)
        inst.s.doStep(currentCommunicationPoint=t, communicationStepSize=H)
        fmu_rows.append(inst.get("tau_out", "phi_in", "w_in", "te"))
        st.u[:] = 0.0
        st.u[i_in] = tau_in
        st.y[i_fl], st.y[n + i_fl] = phi_out, w_out
        st.t = t                      # the master's communication point, as the FMU uses
        assert step(m, st, H) == 0
        p = probe(m, st)
        eng_rows.append([p.Q[i_fl], st.y[i_in], st.y[n + i_in],
                         st.y[i_fl] - st.y[i_in] / m.ratio - te0])
    fmu_rows, eng_rows = np.array(fmu_rows), np.array(eng_rows)
    np.testing.assert_allclose(fmu_rows, eng_rows, rtol=1e-12, atol=1e-15)
    assert np.abs(fmu_rows[:, 0]).max() > 10.0   # the run loaded the reducer


@pytest.mark.parametrize("name", ["tau_in", "phi_out", "w_out", "w_in_ref", "tau_load"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_input_is_rejected_and_named(inst, name, bad):
    """The value is not applied, an fmi2Error log line names the variable and
    its range, and the instance refuses to step (fmi2Discard) until reset."""
    inst.init()
    before = inst.get(name)[0]
    inst.set(**{name: bad})
    assert inst.get(name)[0] == before
    _assert_error_logged(inst, name)
    _assert_step_refused(inst, name)
    _reset_and_reuse(inst)


def _assert_error_logged(inst, name):
    errors = [msg for status, msg in inst.log if status == 3]   # fmi2Error lines
    assert any(name in msg and "allowed range" in msg for msg in errors), inst.log


def _assert_step_refused(inst, name):
    inst.log.clear()
    with pytest.raises(FMICallException, match="discard"):
        inst.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    assert any(name in msg for _, msg in inst.log)


def _reset_and_reuse(inst):
    inst.s.reset()
    inst.log.clear()
    inst.init()
    inst.set(tau_in=1.0)
    inst.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    phi_in, tau_out = inst.get("phi_in", "tau_out")
    assert phi_in > 0.0 and math.isfinite(tau_out)   # the reset instance runs again


@pytest.mark.parametrize("h", [0.0, -1e-3, float("nan")])
def test_bad_step_size_is_discarded_with_a_log_line(inst, h):
    inst.init()
    with pytest.raises(FMICallException, match="discard"):
        inst.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=h)
    assert any("communicationStepSize" in msg for _, msg in inst.log)
    _reset_and_reuse(inst)


def test_shrinking_step_time_is_rejected(inst):
    inst.init()
    inst.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    with pytest.raises(FMICallException, match="discard"):
        inst.s.doStep(currentCommunicationPoint=0.5e-3, communicationStepSize=1e-3)
    assert any("currentCommunicationPoint" in msg for _, msg in inst.log)


def _out_of_range(p):
    if p.integer:
        return p.hi + 1
    if math.isfinite(p.hi):
        return p.hi * 2 + 1 if p.hi > 0 else p.hi + 1
    return p.lo - 1.0 if math.isfinite(p.lo) else float("nan")


PARAMS = [p for p in reducers.get("compact").all_params]


@pytest.mark.parametrize("p", PARAMS, ids=[p.name for p in PARAMS])
def test_each_parameter_out_of_range_is_rejected_and_named(inst, p):
    inst.s.setupExperiment(startTime=0.0)
    inst.set(**{p.name: _out_of_range(p)})
    assert inst.get(p.name)[0] == p.default
    _assert_error_logged(inst, p.name)
    inst.s.enterInitializationMode()
    inst.s.exitInitializationMode()
    _assert_step_refused(inst, p.name)
    _reset_and_reuse(inst)


def test_inconsistent_parameters_are_reported_at_initialization(inst):
    inst.init(T1=50.0, T2=40.0)
    _assert_error_logged(inst, "T2")
    _assert_step_refused(inst, "T2")
    _reset_and_reuse(inst)


def test_parameter_change_after_initialization_is_refused(inst):
    inst.init()
    inst.set(ratio=10.0)
    assert inst.get("ratio")[0] == 25.0
    assert any("ratio" in msg and "fixed" in msg for _, msg in inst.log)
    _assert_step_refused(inst, "ratio")


def test_fmu_state_restore_repeats_a_step_bit_for_bit(inst):
    inst.init(drive_mode=1, load_mode=1)
    inst.set(w_in_ref=100.0, tau_load=20.0)
    t, H = 0.0, 1e-4
    for _ in range(50):
        inst.s.doStep(currentCommunicationPoint=t, communicationStepSize=H)
        t += H
    saved = inst.s.getFMUstate()
    blob = inst.s.serializeFMUstate(saved)
    names = ("tau_out", "te", "w_load", "tau_motor", "E_loss")
    runs = []
    for restore in ("state", "serialized", "state"):
        if restore == "state":
            inst.s.setFMUstate(saved)
        else:
            inst.s.setFMUstate(inst.s.deSerializeFMUstate(blob))
        tt = t
        for _ in range(20):
            inst.s.doStep(currentCommunicationPoint=tt, communicationStepSize=H)
            tt += H
        runs.append(inst.get(*names))
    assert runs[0] == runs[1] == runs[2]
    inst.s.freeFMUstate(saved)


def test_fmpy_command_line_bench_run(compact_fmu, tmp_path):
    data = fmpy_cli_bench(compact_fmu, tmp_path / "out.csv", stop_time=0.3,
                          start_values={"drive_mode": 1, "w_in_ref": 104.72, "load_mode": 1, "tau_load": 30})
    late = data["time"] > 0.2
    assert data["w_load"][late].mean() == pytest.approx(104.72 / 25, rel=1e-3)
    assert data["tau_out"][late].mean() == pytest.approx(30.0, rel=2e-2)
