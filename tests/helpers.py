"""Bench helpers for the physics tests (drive a compact reducer model through
the engine API exactly as a test stand would) and for the FMU tests (an fmpy
instance with a log-capturing callback, the bad-input checks)."""
import math
import subprocess
import sys

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from reducer_fmu import State, reducers, simulate
from reducer_fmu.fmu.ports import INPUTS

QUIET = {"ripple": 0.0, "te1_amp": 0.0, "te2_amp": 0.0}   # no parametric excitation
LOSSLESS = {"efficiency": 1.0, "tau_coulomb": 0.0, "c_viscous": 0.0}


def orbit_rattle(onset: float = 0.0, damping: float = 0.0):
    """A ring-plate's internal pair (51/53 teeth, module 4) whose ring rides a
    crank's eccentric (5.2 mm) at 157 rad/s, the pinion free and started 0.1 %
    off its rigid speed so the flanks meet and part within 20 ms. Returns
    (model, state, mesh element, crank DOF, pinion DOF)."""
    from reducer_fmu.engine.builder import Curve, ModelBuilder
    e = 5.2e-3
    rb1, rb2 = 4e-3 * 51 / 2 * math.cos(math.radians(20)), 4e-3 * 53 / 2 * math.cos(math.radians(20))
    b = ModelBuilder("orbit-rattle")
    th = b.body("crank", 1e-3, prescribed=True)
    phi = b.body("pinion", 0.2)
    x, y, g = b.body("ring.x", 3.0), b.body("ring.y", 3.0), b.body("ring.g", 0.1)
    b.eccentric("ecc", [(x, 1.0)], [(y, 1.0)], th, e, 5e8, offset=(e, 0.0))
    b.element("ring.hold", [(g, 1.0, False)], Curve.linear(1e6))
    el = b.orbit_mesh("mesh", [(phi, rb1), (g, -rb2)], ([(x, 1.0)], e), ([(y, 1.0)], 0.0),
                      ([(th, 1.0)], 0.0), (rb1, rb2), 5.21e-3, Curve.linear(1.4e9), backlash=5e-6,
                      damping=damping, onset=onset)
    model = b.compile(ports={"input": th, "flange": phi}, ratio=-51 / 2)
    w = 157.0
    st = State.initial(model)
    st.y[model.n_dof + th] = w
    st.y[model.n_dof + y] = e * w
    st.y[model.n_dof + phi] = -w * 2 / 51 * 1.001
    return model, st, el, th, phi


def compact(**overrides):
    """Co-simulation layout: input driven by torque, output flange prescribed."""
    return reducers.get("compact").build(overrides)


def bench_compact(**overrides):
    """Test-bench layout: speed source at the input, brake inertia at the output."""
    return reducers.get("compact").build({"drive_mode": 1, "load_mode": 1, **overrides})


def start(model, w_out=0.0, phi_out=0.0):
    """State at rigid-kinematic assembly: input at ratio*phi_out, ratio*w_out."""
    n = model.n_dof
    st = State.initial(model)
    i_in = model.ports["input"]
    for i in range(n):
        k = model.ratio if i == i_in else 1.0
        st.y[i] = k * phi_out
        st.y[n + i] = k * w_out
    return st


def speed_brake(model, w_in, tau_load, t_end, dt=1e-4, tol=1e-6, state=None):
    """Speed source at the input (drive_mode 1), brake torque tau_load(t) or
    constant on the output inertia (load_mode 1)."""
    i_in, i_fl = model.ports["input"], model.ports["flange"]
    st = state or start(model, w_out=w_in / model.ratio)
    load = tau_load if callable(tau_load) else (lambda t, v=tau_load: v)

    def forces(t, s):
        u = np.zeros(model.n_dof)
        u[i_fl] = -load(t)
        return u

    return simulate(model, t_end, dt, state=st, tol=tol, forces=forces,
                    motion={i_in: lambda t: (None, w_in)})


def fmpy_cli_bench(fmu, out_csv, *, stop_time, start_values):
    """Run ``fmpy simulate FMU --validate`` from the command line with the
    given start values (output interval 1e-4 s); returns the CSV as a
    structured array (fmpy/numpy drop the dots of structured names).

    pythonfmu's export library sometimes aborts while the process unloads
    it, after fmpy has written the complete result ("free(): corrupted ...",
    SIGABRT; PythonFMU issue #228, the native FMUs of the C-core issue are
    the fix): such an exit is accepted, with a warning, only when the CSV
    reaches the stop time; any other failure fails."""
    sv = [str(x) for kv in start_values.items() for x in kv]
    cmd = [sys.executable, "-m", "fmpy.cli", "simulate", str(fmu), "--validate", "--start-values", *sv,
           "--stop-time", str(stop_time), "--output-interval", "1e-4", "--output-file", str(out_csv)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        teardown = proc.returncode in (-6, 134) and "corrupted" in proc.stderr
        data = np.genfromtxt(out_csv, delimiter=",", names=True) if teardown else None
        assert teardown and data["time"][-1] >= stop_time - 0.5e-4, (proc.returncode, proc.stderr)
        import warnings
        warnings.warn(f"fmpy exited {proc.returncode} at unload after a complete run: {proc.stderr.strip()}")
        return data
    return np.genfromtxt(out_csv, delimiter=",", names=True)


class _Access:
    """set/get by name over a subclass's typed calls (_set_int/_set_real/_get_int/_get_real)."""

    def set(self, **kw):
        for k, v in kw.items():
            if self.types[k] == "Integer":
                self._set_int(self.vr[k], int(v))
            else:
                self._set_real(self.vr[k], float(v))

    def get(self, *names):
        return [self._get_int(self.vr[n]) if self.types[n] == "Integer" else self._get_real(self.vr[n])
                for n in names]


class Instance(_Access):
    """An fmpy FMU2Slave with a log-capturing callback."""

    bad_call = "discard"      # the status of a doStep with arguments the standard does not allow

    def __init__(self, path, unzipdir):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.log = []
        self.dir = unzipdir
        self.native = self.md.generationTool == "reducer-fmu native"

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

    def _set_int(self, vr, v):
        self.s.setInteger([vr], [v])

    def _set_real(self, vr, v):
        self.s.setReal([vr], [v])

    def _get_int(self, vr):
        return self.s.getInteger([vr])[0]

    def _get_real(self, vr):
        return self.s.getReal([vr])[0]

    def init(self, inputs=None, **params):
        self.s.setupExperiment(startTime=0.0)
        self.set(**(inputs or {}))
        self.set(**params)
        self.s.enterInitializationMode()
        self.s.exitInitializationMode()

    def close(self):
        # free the instance but keep the library loaded: unloading pythonfmu's
        # export library while its Python interpreter state lives on crashes
        # the next load in the same process
        self.s.fmi2FreeInstance(self.s.component)


def assert_error_logged(inst, name):
    errors = [msg for status, msg in inst.log if status == 3]   # fmi2Error lines
    assert any(name in msg and "allowed range" in msg for msg in errors), inst.log


def assert_step_refused(inst, name):
    inst.log.clear()
    with pytest.raises(FMICallException, match="discard"):
        inst.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    assert any(name in msg for _, msg in inst.log)


def reset_and_reuse(inst):
    inst.s.reset()
    inst.log.clear()
    inst.init()
    inst.set(tau_in=1.0)
    inst.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    phi_in, tau_out = inst.get("phi_in", "tau_out")
    assert phi_in > 0.0 and math.isfinite(tau_out)   # the reset instance runs again


def set_rejected(inst, **kw):
    """Set a value that must be refused: the native FMU's setter returns
    fmi2Error (fmpy raises); pythonfmu's cannot return a status, so its
    refusal shows only in the log and the unchanged value."""
    if inst.native:
        with pytest.raises(FMICallException):
            inst.set(**kw)
    else:
        inst.set(**kw)


# The bad-input matrix every FMU shell (pythonfmu, native FMI 2.0, FMI 3.0)
# runs: one list each, so the shells are held to the same cases.
INPUT_NAMES = [v.name for v in INPUTS]
NON_FINITE = [float("nan"), float("inf"), -float("inf")]
BAD_STEP_SIZES = [0.0, -1e-3, float("nan")]
TUNABLES_OUT_OF_RANGE = [("tolerance", 0.0), ("tolerance", 0.5), ("max_step", -1.0), ("max_step", 2.0),
                         ("drive_mode", 3), ("drive_mode", -1), ("load_mode", 3), ("stiffness_scale", 0.0),
                         ("backlash_scale", -1.0), ("te_scale", 2e3), ("J_load", 0.0), ("J_load", -1.0),
                         ("start_loaded", 3), ("kp_servo", -1.0), ("servo_rate", 0.0)]


def check_tunable_out_of_range(inst, name, value):
    """A tunable set outside its range before initialization: not applied, an
    error line names it and its range, the initialised instance refuses to
    step naming it, then reset and a valid run."""
    inst.s.setupExperiment(startTime=0.0)
    default = inst.get(name)[0]
    set_rejected(inst, **{name: value})
    assert inst.get(name)[0] == default
    assert_error_logged(inst, name)
    inst.s.enterInitializationMode()
    inst.s.exitInitializationMode()
    assert_step_refused(inst, name)
    reset_and_reuse(inst)


def check_non_finite_input(inst, name, bad):
    """The value is not applied, an fmi2Error log line names the variable and
    its range, and the instance refuses to step (fmi2Discard) until reset."""
    inst.init()
    before = inst.get(name)[0]
    set_rejected(inst, **{name: bad})
    assert inst.get(name)[0] == before
    assert_error_logged(inst, name)
    assert_step_refused(inst, name)
    reset_and_reuse(inst)


def check_bad_step_size(inst, h):
    """A step size outside (0, inf): refused naming it, with the status the
    FMI version prescribes (inst.bad_call: FMI 2.0's shell discards, FMI 3.0's
    returns an error, as the Reference-FMUs do)."""
    inst.init()
    with pytest.raises(FMICallException, match=inst.bad_call):
        inst.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=h)
    assert any("communicationStepSize" in msg for _, msg in inst.log)
    reset_and_reuse(inst)


def check_backwards_communication_point(inst):
    inst.init()
    inst.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    with pytest.raises(FMICallException, match=inst.bad_call):
        inst.s.doStep(currentCommunicationPoint=0.5e-3, communicationStepSize=1e-3)
    assert any("currentCommunicationPoint" in msg for _, msg in inst.log)


def overload_lines(inst, name, value, limit):
    """Log lines that name the overloaded torque, its value (None: any) and the allowed range."""
    text = f"overload: {name} = " + ("" if value is None else f"{value:g} N.m")
    return [m for s, m in inst.log if s in (1, 3) and text in m and f"[{-limit:g}, {limit:g}]" in m]


def check_overload(inst, spec, factor):
    """A bench brake torque ``factor`` x peak_torque: a computed step after
    which |tau_out| exceeds peak_torque sets ``overload`` and logs one warning
    naming tau_out, its value and the range, once per overload (a step that
    continues it logs nothing new); a step that diverges under the brake torque is discarded
    with an error line naming tau_load, its value and the range; then reset
    and a valid run."""
    p = spec.build({}).params
    peak, sign = p["peak_torque"], math.copysign(1.0, spec.build({}).ratio)
    w = spec.default_speed_rpm * 2.0 * math.pi / 60.0
    inst.init({"w_in_ref": w, "tau_load": sign * spec.default_load_nm}, drive_mode=1, load_mode=1)
    inst.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    assert inst.get("overload") == [0]
    assert not [m for s, m in inst.log if s == 1 or "overload" in m], inst.log
    bad = sign * factor * peak
    inst.set(tau_load=bad)
    onsets, prev = 0, 0
    for k in range(1, 21):
        try:
            inst.s.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
        except FMICallException:
            assert len(overload_lines(inst, "tau_load", bad, peak)) == 1, inst.log
            assert [m for s, m in inst.log if s == 3 and "simulation diverged" in m]
            break
        (over, tau_out) = inst.get("overload", "tau_out")
        assert math.isfinite(tau_out) and over == int(abs(tau_out) > peak)
        if over and not prev:    # the onset's line names this step's torque
            onsets += 1
            assert len(overload_lines(inst, "tau_out", tau_out, peak)) == 1, inst.log
        prev = over
        assert len(overload_lines(inst, "tau_out", None, peak)) == onsets, inst.log   # one per overload
    assert onsets or overload_lines(inst, "tau_load", bad, peak), \
        f"{factor} x peak_torque neither overloaded the reducer nor failed: {inst.log}"
    reset_and_reuse(inst)


def check_no_equilibrium(inst):
    """start_loaded = 1 with the input torque-driven and the flange free
    under a brake torque (a free rigid-body mode under net load): one
    fmi2Error line names start_loaded and says there is no equilibrium, the
    instance refuses to step, then reset and a valid run."""
    inst.log.clear()
    inst.s.setupExperiment(startTime=0.0)
    inst.set(tau_load=10.0, drive_mode=0, load_mode=1, start_loaded=1)
    inst.s.enterInitializationMode()
    try:
        inst.s.exitInitializationMode()
    except FMICallException:
        pass                 # the native FMU returns fmi2Error; pythonfmu's can only log
    assert [m for s, m in inst.log if s == 3 and "start_loaded = 1" in m and "no static equilibrium" in m], \
        inst.log
    assert_step_refused(inst, "start_loaded")
    reset_and_reuse(inst)


class Instance3(Instance):
    """An fmpy FMU3Slave with a log-capturing callback, behind the interface
    of :class:`Instance` (``s`` offers the FMI 2.0 calls the checks above
    make: setupExperiment, enter/exitInitializationMode, doStep, reset), so
    the bad-input checks run on FMI 3.0 unchanged."""

    bad_call = "error"

    def __init__(self, path, unzipdir):
        from fmpy.fmi3 import FMU3Slave
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: ("Integer" if v.type == "Int32" else "Real") for v in self.md.modelVariables}
        self.log = []
        self.native = True

        def log_message(env, status, category, message):
            self.log.append((status, message.decode() if message else ""))

        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="t")
        self.fmu.instantiate(loggingOn=True, logMessage=log_message)
        self.s = _Fmi2Calls(self.fmu)

    def _set_int(self, vr, v):
        self.fmu.setInt32([vr], [v])

    def _set_real(self, vr, v):
        self.fmu.setFloat64([vr], [v])

    def _get_int(self, vr):
        return self.fmu.getInt32([vr])[0]

    def _get_real(self, vr):
        return self.fmu.getFloat64([vr])[0]

    def close(self):
        self.fmu.freeInstance()


class _Fmi2Calls:
    """FMI 2.0's call sequence on an FMU3Slave: setupExperiment's start time and
    tolerance go to fmi3EnterInitializationMode."""

    def __init__(self, fmu):
        self.fmu = fmu
        self.start, self.tol = 0.0, None

    def setupExperiment(self, startTime=0.0, tolerance=None):
        self.start, self.tol = startTime, tolerance

    def enterInitializationMode(self):
        self.fmu.enterInitializationMode(tolerance=self.tol, startTime=self.start)

    def exitInitializationMode(self):
        self.fmu.exitInitializationMode()

    def doStep(self, currentCommunicationPoint, communicationStepSize):
        return self.fmu.doStep(currentCommunicationPoint, communicationStepSize)

    def reset(self):
        self.fmu.reset()
