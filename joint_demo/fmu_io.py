"""A reducer FMU instance driven through fmpy, with the contract's ports."""
from __future__ import annotations

import math
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Integer, fmi2Real,
                       fmi2ValueReference, free)

_EXTRACTED = {}   # one extraction per FMU file and process (pythonfmu keeps its library loaded)


class FmuError(RuntimeError):
    pass


class ReducerFMU:
    """One co-simulation instance of a reducer FMU (drive_mode 0, load_mode 0
    unless overridden). ``params`` are start values; unknown names are an error."""

    def __init__(self, path, *, params: dict | None = None, name: str = "reducer",
                 phi_out0: float = 0.0, w_out0: float = 0.0):
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"{path} not found (run `reducer-fmu build`)")
        key = str(path.resolve())
        if key not in _EXTRACTED:
            _EXTRACTED[key] = extract(key)
        self.md = read_model_description(key)
        self.var = {v.name: v for v in self.md.modelVariables}
        self.log = []

        def logger(env, inst, status, category, message):
            self.log.append((status, message.decode(errors="replace") if message else ""))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._cb = cb
        self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=_EXTRACTED[key],
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.s.instantiate(callbacks=cb, loggingOn=True)
        self.s.setupExperiment(startTime=0.0)
        params = dict(params or {})
        for k, v in params.items():
            if k not in self.var or self.var[k].causality != "parameter":
                raise KeyError(f"{path.name} has no parameter {k!r}")
            self._set(k, v)
        self.set_inputs(phi_out=phi_out0, w_out=w_out0)
        self.s.enterInitializationMode()
        self.s.exitInitializationMode()
        self._check("initialization")
        self.params = {v.name: (params.get(v.name, _start(v))) for v in self.md.modelVariables
                       if v.causality == "parameter"}
        self.link_mode = int(self.params.get("load_mode", 0)) == 2
        names_in = ("tau_in", "phi_out", "w_out") + (("tau_link",) if self.link_mode else ())
        self.vr_in = [self.var[n].valueReference for n in names_in]
        self.out_names = ["tau_out", "phi_in", "w_in", "te"] + [n for n in ("contact",) if n in self.var]
        self.real_names = [n for n in self.out_names if self.var[n].type == "Real"]
        self.int_names = [n for n in self.out_names if self.var[n].type == "Integer"]
        # preallocated ctypes buffers: the master loop calls the FMI functions directly
        # (fmpy's wrappers rebuild these arrays on every call)
        self._vr_in = (fmi2ValueReference * len(self.vr_in))(*self.vr_in)
        self._val_in = (fmi2Real * len(self.vr_in))()
        self._vr_r = (fmi2ValueReference * len(self.real_names))(
            *[self.var[n].valueReference for n in self.real_names])
        self._val_r = (fmi2Real * len(self.real_names))()
        self._vr_i = (fmi2ValueReference * len(self.int_names))(
            *[self.var[n].valueReference for n in self.int_names])
        self._val_i = (fmi2Integer * len(self.int_names))()

    def _set(self, name, value):
        v = self.var[name]
        if v.type == "Integer":
            self.s.setInteger([v.valueReference], [int(value)])
        else:
            self.s.setReal([v.valueReference], [float(value)])

    def _check(self, what):
        errors = [m for st, m in self.log if st >= 3]
        if errors:
            raise FmuError(f"{what}: " + "; ".join(errors[-3:]))

    def set_inputs(self, **kw):
        for k, v in kw.items():
            self._set(k, v)

    def contract(self, lost_motion: bool = False) -> dict:
        """The contract's calculated parameters (SI): output_stiffness,
        input_inertia, flange_inertia (and lost_motion, which costs two static
        solves), and the ratio."""
        names = ("output_stiffness", "input_inertia", "flange_inertia") + \
            (("lost_motion",) if lost_motion else ())
        vals = self.s.getReal([self.var[n].valueReference for n in names])
        out = dict(zip(names, vals))
        out["ratio"] = float(self.params["ratio"])
        return out

    def step(self, t: float, H: float, tau_in: float, phi_out: float, w_out: float,
             tau_link: float = 0.0) -> dict:
        """One doStep; ``tau_link`` is used in load_mode 2 (interface coupling)."""
        s, c = self.s, self.s.component
        v = self._val_in
        v[0], v[1], v[2] = tau_in, phi_out, w_out
        if self.link_mode:
            v[3] = tau_link
        try:
            s.fmi2SetReal(c, self._vr_in, len(self.vr_in), v)
            s.fmi2DoStep(c, t, H, 1)
        except FMICallException as e:
            raise FmuError(f"doStep at t = {t:.6g} s failed: {e}; FMU log: "
                           + "; ".join(m for _, m in self.log[-3:])) from None
        return self.outputs()

    def outputs(self) -> dict:
        s, c = self.s, self.s.component
        s.fmi2GetReal(c, self._vr_r, len(self.real_names), self._val_r)
        out = dict(zip(self.real_names, self._val_r))
        if self.int_names:
            s.fmi2GetInteger(c, self._vr_i, len(self.int_names), self._val_i)
            out.update(zip(self.int_names, self._val_i))
        return out

    def get_state(self):
        return self.s.getFMUstate()

    def set_state(self, st):
        self.s.setFMUstate(st)

    def free_state(self, st):
        self.s.freeFMUstate(st)

    def close(self):
        # keep the library loaded: pythonfmu's export library does not survive unloading
        self.s.fmi2FreeInstance(self.s.component)


def _start(v):
    if v.start is None:
        return math.nan
    return int(v.start) if v.type == "Integer" else float(v.start)
