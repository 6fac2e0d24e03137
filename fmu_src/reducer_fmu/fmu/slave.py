"""Shared FMU plumbing: one pythonfmu slave class serves every reducer.

A reducer's FMU script only names its spec::

    from reducer_fmu.fmu.slave import ReducerSlave as Fmi2Slave
    class CompactReducer(Fmi2Slave):
        spec = get("CompactReducer")

(pythonfmu's loader finds the model class with the regex
``class X(Fmi2Slave):``, hence the alias.)

Life cycle: parameters are checked when set and the model is compiled in
``exit_initialization_mode``; each ``do_step`` applies the inputs to the
engine state and advances it with the error-controlled integrator.

Error reporting. pythonfmu turns every Python exception into fmi2Fatal
*and releases the instance's Python objects*, so after one the instance
cannot be reset safely; its setters have no other way to return an error
status. Therefore nothing here raises into pythonfmu:

- a bad value (non-finite input, parameter outside its range, a parameter set
  after initialization) is *not stored*; one log line at fmi2Error status names
  the variable, its value and the allowed range, and the instance refuses to
  step: every ``fmi2DoStep`` returns fmi2Discard, repeating the reason, until
  the variable is set to a valid value or the instance is reset (fmi2Reset);
- a bad step size, a non-consecutive communication point or a diverging
  integration makes ``fmi2DoStep`` return fmi2Discard with a log line and
  leaves the state at the start of the step;
- a step after which the reducer carries more than its ``peak_torque``
  (``tau_out``) is computed and sets the ``overload`` output; the first such
  step logs one line at fmi2Warning status naming the torque, its value and
  the allowed range, and returns OK (pythonfmu's doStep can report only OK
  or Discard; the native FMU returns fmi2Warning). A step that diverges names
  the input torque beyond the rating in its error line.
Outputs are never NaN.

Everything reducer-specific comes from the model's contract fields (ports,
kinematics) and the engine (assembly, TE); this module is FMI plumbing.
"""
from __future__ import annotations

import math

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Integer, Real

from ..engine.codes import OK, STATUS_TEXT
from ..engine.checks import ParameterError
from ..engine.model import State
from ..engine.ccore import core_of
from ..engine.equilibrium import NoEquilibrium, static_equilibrium
from ..engine.simulate import (accelerations, assembled_state, coupled_force, flange_torque, rigid_move,
                               step, transmission_error)
from ..reducers.contract import coupling, lost_motion
from .ports import INPUTS, solver_params, variables

STEP_BUDGET, STEP_RATE = 20_000, 1e8


def step_budget(step_size: float) -> int:
    """Internal steps one doStep may take: an average of 10 ns per step over a
    long communication step (a runaway, e.g. far beyond peak_torque, is
    discarded in seconds instead of running for minutes)."""
    return STEP_BUDGET + int(min(step_size * STEP_RATE, 1e15))


class ReducerSlave(Fmi2Slave):
    spec = None  # set by each FMU script

    author = "reducer-fmu"
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        spec = type(self).spec
        self.modelName = spec.fmu_name
        self.description = spec.description
        self._vars = variables(spec)
        self._table = {p.name: p for p in spec.all_params + solver_params(spec)}
        self._solver = {p.name for p in solver_params(spec)}
        self._par = {p.name: p.default for p in self._table.values()}
        self._in = {v.name: v.start for v in INPUTS}
        self._out = {v.name: 0.0 for v in self._vars if v.causality == "output"}
        self._initialized = False
        self._errors = {}         # variable -> reason it was rejected (blocks doStep)
        self._getters = {}        # output name -> function of the current state
        self._fmi_tol = None
        self.model = None
        self.state = None
        self._calc = {}           # calculated parameters, computed when first asked
        self._w0 = 0.0            # load_mode 2: flange speed at the start of the last step
        self._overload = 0        # the last step loaded the reducer beyond peak_torque
        from pythonfmu.default_experiment import DefaultExperiment
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=0.5, step_size=1e-4)
        for v in self._vars:
            self.register_variable(self._fmi_variable(v))

    # ---- registration -----------------------------------------------------
    def _fmi_variable(self, v):
        cls = Integer if v.integer else Real
        if v.causality == "calculatedParameter":
            return cls(v.name, causality=Fmi2Causality.calculatedParameter,
                       variability=Fmi2Variability.fixed, description=v.description,
                       getter=lambda n=v.name: self._calculated(n))
        if v.causality == "parameter":
            return cls(v.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                       description=v.description, getter=lambda n=v.name: self._par[n],
                       setter=lambda x, n=v.name: self._set_param(n, x))
        if v.causality == "input":
            return cls(v.name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                       description=v.description, getter=lambda n=v.name: self._in[n],
                       setter=lambda x, n=v.name: self._set_input(n, x))
        var = Fmi2Variability.discrete if v.integer else Fmi2Variability.continuous
        return cls(v.name, causality=Fmi2Causality.output, variability=var,
                   description=v.description, getter=lambda n=v.name: self._output(n))

    def _model_values(self) -> dict:
        """The parameters the model is built from (all but the solver's)."""
        return {k: v for k, v in self._par.items() if k not in self._solver}

    def _calculated(self, name):
        if self.model is None:
            return 0.0
        if name not in self._calc:
            if name == "lost_motion":    # two static solves: only when asked
                values = self._model_values()
                self._calc[name] = lost_motion(type(self).spec, values)
            else:
                c = coupling(self.model)
                self._calc.update(output_stiffness=c.stiffness, input_inertia=c.input_inertia,
                                  flange_inertia=c.flange_inertia)
        return self._calc[name]

    def _output(self, name):
        if self.state is None:
            return self._out[name]
        return self._getters[name]()

    def _reject(self, name: str, msg: str):
        self._errors[name] = msg
        self.log(msg, Fmi2Status.error)

    def _set_param(self, name, value):
        if self._initialized:
            return self._reject(name, f"{name}: parameter is fixed after initialization (set it "
                                "before fmi2EnterInitializationMode or call fmi2Reset)")
        try:
            self._par[name] = self._table[name].check(value)
            self._errors.pop(name, None)
        except ParameterError as e:
            self._reject(name, f"{e}; value not applied")

    def _set_input(self, name, value):
        if not math.isfinite(value):
            return self._reject(name, f"{name} = {value!r} is outside the allowed range "
                                "(-inf, inf): inputs must be finite; value not applied")
        self._in[name] = float(value)
        self._errors.pop(name, None)

    # ---- life cycle ---------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t_start = float(start_time or 0.0)
        if tolerance is not None and tolerance > 0:
            self._fmi_tol = float(tolerance)

    def exit_initialization_mode(self):
        try:
            values = self._model_values()
            self.model = type(self).spec.build(values)
            self._calc = {}
        except (ParameterError, KeyError, ValueError) as e:
            return self._reject(getattr(e, "name", "parameters"), f"cannot build the model: {e}")
        self.tol = self._fmi_tol if self._fmi_tol is not None else self._par["tolerance"]
        if self._fmi_tol is not None:
            self.log(f"integrator tolerance {self.tol:g} from setupExperiment", Fmi2Status.ok)
        try:
            self.state = self._assemble()
        except NoEquilibrium as e:
            self.model = None
            return self._reject("start_loaded", f"start_loaded = 1: {e}")
        self._initialized = True
        self._overload = 0
        self._bind_outputs()
        self._refresh_derived()

    def _assemble(self) -> State:
        """Rigid assembly for the given output angle and speed (or the speed
        source's); with ``start_loaded`` then moved to the static equilibrium
        under the inputs (TE stays referred to the rigid assembly)."""
        m = self.model
        follows_link = self._par["load_mode"] != 1
        w_out = self._in["w_out"] if follows_link else 0.0
        if self._par["drive_mode"] == 1 and not follows_link:
            w_out = self._in["w_in_ref"] / m.ratio
        phi_out = self._in["phi_out"] if follows_link else 0.0
        st = assembled_state(m, phi_out, w_out)
        st.t = getattr(self, "_t_start", 0.0)
        self._apply_inputs(st)
        self._w0 = float(st.y[m.n_dof + m.ports["flange"]])
        if self._par["start_loaded"] == 1:
            static_equilibrium(m, st)
        return st

    def _apply_inputs(self, st: State):
        m = self.model
        n = m.n_dof
        i_in, i_fl = m.ports["input"], m.ports["flange"]
        st.u[:] = 0.0
        if self._par["drive_mode"] == 0:
            st.u[i_in] = self._in["tau_in"]
        else:
            st.y[n + i_in] = self._in["w_in_ref"]
        mode = self._par["load_mode"]
        if mode == 0:      # the flange follows the link
            st.y[i_fl] = self._in["phi_out"]
            st.y[n + i_fl] = self._in["w_out"]
        elif mode == 2:
            # the step starts where the link is: the whole reducer moved
            # rigidly onto it, so no mesh or bearing deflection jumps (moving
            # the flange alone would kick every stiff mode at every step)
            rigid_move(m, st.y, self._in["phi_out"] - st.y[i_fl], self._in["w_out"] - st.y[n + i_fl])
        if mode == 1:
            st.u[i_fl] -= self._in["tau_load"]
        elif mode == 2:
            st.u[i_fl] += self._in["tau_link"]

    def _link_torque(self) -> float:
        """load_mode 2: torque the reducer applied to the link (inertia J_load):
        over the last step the mean, J_load (w_end - w_start) / H - tau_link;
        before any step the instantaneous J_load a - tau_link."""
        m, st = self.model, self.state
        i_fl = m.ports["flange"]
        if self._rate_h > 0.0:
            acc = (st.y[m.n_dof + i_fl] - self._w0) / self._rate_h
        else:
            acc = accelerations(m, st)[i_fl]
        return float(self._par["J_load"] * acc - self._in["tau_link"])

    def _bind_outputs(self):
        """One small function per output, reading the current state when the
        importer asks (``state.Q``/``state.el`` hold the forces and element
        quantities of the current state: left by the last step, or recomputed
        after initialization or a state restore)."""
        m = self.model
        n = m.n_dof
        i_in, i_fl = m.ports["input"], m.ports["flange"]
        speed_source = self._par["drive_mode"] == 1
        sv = self  # the state object is replaced on restore; always read self.state

        def tau_motor():
            st = sv.state
            if speed_source:  # what holds the input at the commanded speed
                return -(coupled_force(m, st, i_in) + float(st.u[i_in]))
            return sv._in["tau_in"]

        link_mode = self._par["load_mode"] == 2

        def tau_out():
            return sv._link_torque() if link_mode else flange_torque(m, sv.state)

        g = {
            "tau_out": tau_out,
            "phi_in": lambda: float(sv.state.y[i_in]),
            "w_in": lambda: float(sv.state.y[n + i_in]),
            "phi_load": lambda: float(sv.state.y[i_fl]),
            "w_load": lambda: float(sv.state.y[n + i_fl]),
            "te": lambda: transmission_error(m, sv.state.y),
            "tau_motor": tau_motor,
            "P_in": lambda: tau_motor() * float(sv.state.y[n + i_in]),
            "P_out": lambda: tau_out() * float(sv.state.y[n + i_fl]),
            "E_loss": lambda: float(sv.state.y[3 * n]),
            "overload": lambda: sv._overload,
        }
        self._rate_start = {}     # rate outputs: value of rate_of at the step start
        self._rate_h = 0.0        # length of the last step (0: none since start/restore)
        for out in type(self).spec.outputs:
            conv = int if out.integer else float
            if out.rate_of is not None:
                g[out.name] = (lambda o=out: sv._rate_output(o))
            else:
                g[out.name] = (lambda f=out.value, c=conv: c(f(m, sv.state)))
        self._rate_outputs = [o for o in type(self).spec.outputs if o.rate_of is not None]
        self._getters = g

    def _rate_output(self, out) -> float:
        if self._rate_h <= 0.0:
            return float(out.value(self.model, self.state))
        return float((out.rate_of(self.model, self.state) - self._rate_start[out.name]) / self._rate_h)

    def _refresh_derived(self):
        core_of(self.model).internal_forces(self.state.y, self.state.Q, self.state.el)

    def do_step(self, current_time, step_size):
        if self._errors:
            for msg in self._errors.values():
                self.log(f"refusing to step: {msg}", Fmi2Status.error)
            return False
        if not self._initialized:
            self.log("doStep called before initialization", Fmi2Status.error)
            return False
        if not (step_size > 0.0 and math.isfinite(step_size)):
            self.log(f"communicationStepSize = {step_size!r} is outside the allowed range (0, inf)",
                     Fmi2Status.error)
            return False
        gap = current_time - self.state.t
        if abs(gap) > 1e-9 * max(1.0, abs(current_time)):
            self.log(f"currentCommunicationPoint = {current_time!r} does not continue from the "
                     f"FMU time {self.state.t!r} (steps must be consecutive; restore a state to go back)",
                     Fmi2Status.error)
            return False
        st = self.state
        saved = (st.y.copy(), st.t, st.h)
        for o in self._rate_outputs:
            self._rate_start[o.name] = o.rate_of(self.model, st)
        self._rate_h = 0.0
        self._apply_inputs(st)
        self._w0 = float(st.y[self.model.n_dof + self.model.ports["flange"]])
        st.t = current_time
        status = step(self.model, st, step_size, tol=self.tol, max_steps=step_budget(step_size),
                      h_max=self._par["max_step"] or None)
        if status != OK:
            t_fail = st.t
            st.y[:], st.t, st.h = saved
            self._refresh_derived()
            over = self._overload_message(with_output=False)
            self.log(f"simulation diverged: {STATUS_TEXT[status]} at t = {t_fail:.9g} s "
                     f"(step from {current_time:.9g} s of {step_size:g} s); state kept at the step start"
                     + (f"; {over}" if over else ""), Fmi2Status.error)
            return False
        self._rate_h = step_size
        over = self._overload_message()
        if over is not None and not self._overload:
            self.log(over, Fmi2Status.warning)
        self._overload = int(over is not None)
        return True

    def _overload_message(self, with_output=True):
        """The torque beyond the peak rating, as the log line naming it, its
        value and the allowed range (None: within): ``tau_out``, what the
        reducer carried; with ``with_output`` false (a step that failed) the
        load the inputs put on it (tau_load or tau_link, tau_in x |ratio|)."""
        peak = self.model.params["peak_torque"]
        if with_output:
            checks = [("tau_out", self._getters["tau_out"](), peak)]
        else:
            checks = []
            if self._par["load_mode"] in (1, 2):
                name = "tau_load" if self._par["load_mode"] == 1 else "tau_link"
                checks.append((name, self._in[name], peak))
            if self._par["drive_mode"] == 0:
                checks.append(("tau_in", self._in["tau_in"], peak / abs(self.model.ratio)))
        for name, value, limit in checks:
            if abs(value) > limit:
                return (f"overload: {name} = {value:g} N.m is outside the allowed range [{-limit:g}, "
                        f"{limit:g}] N.m (peak_torque = {peak:g} N.m at the output, rated "
                        f"{self.model.params['rated_torque']:g} N.m): the results are outside the "
                        "model's validity (tooth breakage, bearing damage)")
        return None

    # ---- FMU state ----------------------------------------------------------
    def _get_fmu_state(self):
        return {"par": dict(self._par), "in": dict(self._in), "initialized": self._initialized,
                "errors": dict(self._errors),
                "fmi_tol": self._fmi_tol, "w0": self._w0, "overload": self._overload,
                "rate_h": getattr(self, "_rate_h", 0.0),
                "rate_start": dict(getattr(self, "_rate_start", {})),
                "state": self.state.to_dict() if self.state is not None else None}

    def _set_fmu_state(self, s):
        rebuild = s["par"] != self._par or self.model is None
        self._par = dict(s["par"])
        self._in = dict(s["in"])
        self._fmi_tol = s["fmi_tol"]
        self._w0 = s["w0"]
        self._overload = s["overload"]
        self._errors = dict(s["errors"])
        self._initialized = s["initialized"]
        if self._initialized:
            if rebuild:
                values = self._model_values()
                self.model = type(self).spec.build(values)
                self._calc = {}
            self.tol = self._fmi_tol if self._fmi_tol is not None else self._par["tolerance"]
            self.state = State.from_dict(s["state"], self.model)
            self._bind_outputs()
            self._rate_h = s["rate_h"]
            self._rate_start = dict(s["rate_start"])
            self._refresh_derived()
