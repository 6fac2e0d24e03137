"""Python binding of the engine's C core (``engine/csrc``), through ctypes.

The core is a plain C99 library (no Python API) that ``pip install`` builds
into the package as ``_reducer_core*.so`` (setup.py); the native FMUs compile
the same sources. It takes a model as the packed buffers of
:func:`~reducer_fmu.engine.layout.pack`.

Covered: the element laws (engine/laws.py binds them one by one), the kernel
(forces, right-hand side, energy, elastic Jacobian), the embedded-pair step
loop (DOPRI5, ROS2) and Radau IIA, both with event location, and the static
equilibrium (equilibrium.py states it).
"""
from __future__ import annotations

import ctypes
import importlib.machinery
import weakref
from pathlib import Path

import numpy as np

_HERE = Path(__file__).resolve().parent
SOURCES = tuple(sorted((_HERE / "csrc").glob("*.c")))      # every C file of csrc/, as setup.py builds
HEADER = _HERE / "csrc" / "reducer_core.h"
HEADERS = tuple(sorted((_HERE / "csrc").glob("*.h")))      # the core's and the co-simulation layer's


def _model_fields() -> tuple:
    """(name, dtype) of each packed model field, from RC_MODEL_FIELDS in
    csrc/reducer_fields.h, where the fields are declared once."""
    import re
    text = (_HERE / "csrc" / "reducer_fields.h").read_text()
    body = text[text.index("#define RC_MODEL_FIELDS(X)"):].split("\n\n", 1)[0]
    kinds = {"double": np.float64, "int64_t": np.int64}
    return tuple((name, kinds[ctype]) for name, ctype in re.findall(r"X\((\w+), (\w+)\)", body))


MODEL_FIELDS = _model_fields()

_dp = ctypes.POINTER(ctypes.c_double)
# rc_orbit (reducer_core.h): x, y, crank DOFs, radius, phase
ORBIT_DTYPE = np.dtype([("x", "<i8"), ("y", "<i8"), ("crank", "<i8"), ("radius", "<f8"), ("phase", "<f8")])
_ip = ctypes.POINTER(ctypes.c_int64)


class CoreMissing(ImportError):
    """The compiled core is not in the package (reinstall with ``pip install -e .``)."""


def library_path() -> Path:
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        p = _HERE / f"_reducer_core{suffix}"
        if p.exists():
            return p
    raise CoreMissing(f"the C core _reducer_core*.so is not in {_HERE}: build it with "
                      "`pip install -e .` (needs gcc)")


class _Model(ctypes.Structure):
    # rc_model: five counts, two flags, then one pointer per field (reducer_fields.h);
    # lib() checks the size against the core's sizeof(rc_model)
    _fields_ = ([("n", ctypes.c_int64), ("n_el", ctypes.c_int64), ("n_fr", ctypes.c_int64),
                 ("n_fm", ctypes.c_int64), ("n_hy", ctypes.c_int64), ("coupled", ctypes.c_int),
                 ("stiff", ctypes.c_int)]
                + [(name, ctypes.c_void_p) for name, _ in MODEL_FIELDS])


_lib = None


def lib():
    """The loaded core, with its function signatures declared."""
    global _lib
    if _lib is None:
        L = ctypes.CDLL(str(library_path()))
        L.rc_model_size.restype = ctypes.c_int64
        if L.rc_model_size() != ctypes.sizeof(_Model):
            raise ImportError(f"engine/ccore.py's rc_model ({ctypes.sizeof(_Model)} bytes) does not match the "
                              f"C core's ({L.rc_model_size()} bytes): reducer_core.h and _Model differ")
        mp = ctypes.POINTER(_Model)
        L.rc_unpack.argtypes = [_dp, ctypes.c_int64, _ip, ctypes.c_int64, mp]
        L.rc_unpack.restype = ctypes.c_int
        L.rc_internal_forces.argtypes = [mp, _dp, _dp, _dp, _dp]
        L.rc_internal_forces.restype = None
        L.rc_rhs.argtypes = [mp, _dp, _dp, _dp, _dp, _dp]
        L.rc_rhs.restype = None
        L.rc_energy.argtypes = [mp, _dp, _dp, _dp]
        L.rc_energy.restype = ctypes.c_double
        L.rc_elastic_stiffness.argtypes = [mp, _dp, _dp, _dp]
        L.rc_elastic_stiffness.restype = None
        L.rc_work_new.argtypes = [mp]
        L.rc_work_new.restype = ctypes.c_void_p
        L.rc_work_free.argtypes = [ctypes.c_void_p]
        L.rc_work_free.restype = None
        # the step loops take their arrays as plain addresses (Workspace.pointers):
        # building ctypes pointer objects cost more than a compact step itself
        vp = ctypes.c_void_p
        L.rc_advance.argtypes = [mp, vp, vp, vp, ctypes.c_double, ctypes.c_double, ctypes.c_double,
                                 ctypes.c_double, ctypes.c_double, ctypes.c_int64, vp, vp, vp, vp]
        L.rc_advance.restype = ctypes.c_int
        L.rc_periodic_state.argtypes = [mp, vp, vp, _dp, _dp, _dp, ctypes.c_double, ctypes.c_double,
                                        ctypes.c_double, ctypes.c_double, ctypes.c_int64, ctypes.c_double,
                                        _dp, _ip]
        L.rc_periodic_state.restype = ctypes.c_int
        L.rc_radau_new.argtypes = [mp, _dp]
        L.rc_radau_new.restype = ctypes.c_void_p
        L.rc_radau_free.argtypes = [ctypes.c_void_p]
        L.rc_radau_free.restype = None
        L.rc_radau_reset.argtypes = [ctypes.c_void_p]
        L.rc_radau_reset.restype = None
        L.rc_radau_advance.argtypes = L.rc_advance.argtypes
        L.rc_radau_advance.restype = ctypes.c_int
        L.rc_radau_dense.argtypes = [mp, vp, vp, vp, ctypes.c_double, ctypes.c_int64, vp, vp, ctypes.c_double,
                                     ctypes.c_double, ctypes.c_double, ctypes.c_int64, vp, vp, vp, vp]
        L.rc_radau_dense.restype = ctypes.c_int
        L.rc_advance_dense.argtypes = L.rc_radau_dense.argtypes
        L.rc_advance_dense.restype = ctypes.c_int
        for name, nargs in (("rc_curve_force", 6), ("rc_curve_energy", 6), ("rc_curve_slope", 6),
                            ("rc_loss_factor", 5), ("rc_friction_force", 6), ("rc_hysteresis_rate", 4)):
            getattr(L, name).argtypes = [ctypes.c_double] * nargs
            getattr(L, name).restype = ctypes.c_double
        L.rc_static_equilibrium.argtypes = [mp, _dp, _dp, ctypes.c_int64, ctypes.c_void_p, ctypes.c_int64,
                                            ctypes.c_double, _ip, _dp]
        L.rc_static_equilibrium.restype = ctypes.c_int
        L.rc_step_limit.argtypes = [ctypes.c_int, ctypes.c_double]
        L.rc_step_limit.restype = ctypes.c_double
        L.rc_dead_zone.argtypes = [ctypes.c_double, ctypes.c_double, _ip]
        L.rc_dead_zone.restype = ctypes.c_double
        L.rc_contact_force.argtypes = [ctypes.c_double, ctypes.c_double, ctypes.c_int64, ctypes.c_int64]
        L.rc_contact_force.restype = ctypes.c_double
        L.rc_onset.argtypes = [ctypes.c_double, ctypes.c_double, ctypes.POINTER(ctypes.c_double)]
        L.rc_onset.restype = ctypes.c_double
        L.rc_onset_energy.argtypes = [ctypes.c_double] * 7
        L.rc_onset_energy.restype = ctypes.c_double
        _lib = L
    return _lib


def _d(a: np.ndarray):
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        raise TypeError("arrays passed to the C core must be contiguous float64")
    return a.ctypes.data_as(_dp)


class CoreModel:
    """A model's packed buffers as the C core sees them (kept alive with it).
    Stateless: the calls write only into the arrays they are given, so one
    CoreModel serves every state and thread (ctypes releases the GIL)."""

    def __init__(self, F: np.ndarray, I: np.ndarray, name: str = "model", method: str = "dopri5"):
        self.F, self.I, self.name, self.method = F, I, name, method
        self._m = _Model()
        if lib().rc_unpack(F.ctypes.data_as(_dp), F.size, I.ctypes.data_as(_ip), I.size,
                           ctypes.byref(self._m)) != 0:
            raise ValueError(f"{name}: packed buffers do not match the C core's layout")
        self.ref = ctypes.byref(self._m)
        self.address = ctypes.addressof(self._m)   # for functions declared with void pointers
        self.n_dof, self.n_el = int(self._m.n), int(self._m.n_el)

    @classmethod
    def of(cls, model) -> "CoreModel":
        return cls(*model.packed, name=model.name, method=model.method)

    def __reduce__(self):       # rebuilt from the buffers: pointers do not travel
        return (CoreModel, (self.F, self.I, self.name, self.method))

    def internal_forces(self, y, Q, el_out):
        """Generalised forces: fills Q and el_out (columns codes.EL_*), returns the dissipated,
        parametric and frame powers (p_diss, p_par, p_frame) [W]."""
        p = np.zeros(3)
        lib().rc_internal_forces(self.ref, _d(y), _d(Q), _d(el_out), _d(p))
        return tuple(p)

    def rhs(self, y, u, dy, Q, el_out):
        """The right-hand side: dy = f(y) with external forces u."""
        lib().rc_rhs(self.ref, _d(y), _d(u), _d(dy), _d(Q), _d(el_out))

    def energy(self, y) -> float:
        """Kinetic plus potential energy [J]."""
        Q = np.zeros(self.n_dof)
        el = np.zeros((self.n_el, 11))
        return lib().rc_energy(self.ref, _d(y), _d(Q), _d(el))

    def bound_rhs(self, y, u, dy, Q, el_out):
        """A no-argument function computing dy = f(y) into the given arrays:
        their pointers are converted once (what a peer integrator's
        right-hand side callback uses; about 0.5 us per call less)."""
        f, ref = lib().rc_rhs, self.ref
        args = (_d(y), _d(u), _d(dy), _d(Q), _d(el_out))
        return lambda: f(ref, *args)

    def bound_stiffness(self, y, el_out, K):
        """As :meth:`bound_rhs` for the elastic Jacobian K = -dQ/dq."""
        f, ref = lib().rc_elastic_stiffness, self.ref
        args = (_d(y), _d(el_out), _d(K))
        return lambda: f(ref, *args)

    def elastic_stiffness(self, y, el_out, K):
        """The elastic Jacobian K = -dQ/dq from el_out's local stiffnesses."""
        lib().rc_elastic_stiffness(self.ref, _d(y), _d(el_out), _d(K))

    def static_equilibrium(self, y, u, max_iter: int, rtol: float, orbits=()):
        """rc_static_equilibrium on ``y`` (in place when it converges), the
        ``orbits`` (model.orbits) at their rigid centripetal accelerations:
        (status RC_EQ_*, iterations, largest last correction in deflection scales)."""
        it, worst = ctypes.c_int64(), ctypes.c_double()
        orb = np.array([(o.x, o.y, o.crank, o.radius, o.phase) for o in orbits], dtype=ORBIT_DTYPE)
        st = lib().rc_static_equilibrium(self.ref, _d(y), _d(u), orb.size, orb.ctypes.data, int(max_iter),
                                         float(rtol), ctypes.byref(it), ctypes.byref(worst))
        return int(st), int(it.value), float(worst.value)

    def advance(self, ws: "Workspace", y, u, t0, t1, tol, h, h_max, max_steps, Q, el_out):
        """Advance ``y`` from t0 to t1 with the model's method (DOPRI5, ROS2 for
        a stiff model, or Radau IIA with its workspace carried in ``ws``), error
        control at ``tol``, first step ``h`` (<= 0: from h_max), steps <= h_max,
        at most ``max_steps``: (status, t_reached, h_next, n_accepted, n_rejected)."""
        fn = lib().rc_radau_advance if self.method == "radau" else lib().rc_advance
        py, pu, pQ, pel = ws.pointers(y, u, Q, el_out)
        status = fn(self.ref, ws.ptr, py, pu, t0, t1, tol, h, h_max, int(max_steps), pQ, pel,
                    ws.out_ptr, ws.counts_ptr)
        return (int(status), float(ws.out[0]), float(ws.out[1]), int(ws.counts[0]),
                int(ws.counts[1]))


    def dense(self, ws: "Workspace", y, u, t0, t_out, y_out, tol, h, h_max, max_steps, Q, el_out):
        """Radau IIA or DOPRI5 from t0 to t_out[-1] with the dense output: y
        at every t_out (increasing, > t0) into the rows of y_out (len(t_out)
        x n_state), the steps not cut at the outputs (rc_radau_dense: the
        collocation polynomial; rc_advance_dense: DOPRI5's continuous
        extension). Returns as :meth:`advance`."""
        if self.method not in ("radau", "dopri5"):
            raise ValueError(f"{self.name}: a dense output is Radau IIA's or DOPRI5's; this model integrates "
                             f"with {self.method}")
        for a in (t_out, y_out):
            _d(a)
        fn = lib().rc_radau_dense if self.method == "radau" else lib().rc_advance_dense
        py, pu, pQ, pel = ws.pointers(y, u, Q, el_out)
        status = fn(self.ref, ws.ptr, py, pu, t0, t_out.size, t_out.ctypes.data, y_out.ctypes.data, tol, h,
                    h_max, int(max_steps), pQ, pel, ws.out_ptr, ws.counts_ptr)
        if status < 0:
            raise ValueError("t_out must increase from t0")
        return (int(status), float(ws.out[0]), float(ws.out[1]), int(ws.counts[0]),
                int(ws.counts[1]))

    def periodic_state(self, ws: "Workspace", y, u, kin, w_ref, period, tol, h_max, max_iter, rtol):
        """rc_periodic_state on ``y`` (in place) with the model's integrator in
        ``ws``: (status RC_PER_*, largest scaled residual, Newton iterations)."""
        res, it = ctypes.c_double(), ctypes.c_int64()
        radau = self.method == "radau"
        st = lib().rc_periodic_state(self.ref, None if radau else ws.ptr, ws.ptr if radau else None, _d(y), _d(u),
                                     _d(np.ascontiguousarray(kin, dtype=np.float64)), float(w_ref), float(period),
                                     float(tol), float(h_max), int(max_iter), float(rtol), ctypes.byref(res),
                                     ctypes.byref(it))
        return int(st), float(res.value), int(it.value)


def radau_coefficients() -> np.ndarray:
    """Radau IIA's coefficients (radau_tableau.py: c1, c2, T, T^-1, u1, alpha,
    beta, dd: RC_RADAU_NCOEF numbers), for rc_radau_new."""
    from . import radau_tableau as r
    return np.array([r.C1, r.C2, *r.T.ravel(), *r.TI.ravel(), r.U1, r.ALPHA, r.BETA,
                     r.DD1, r.DD2, r.DD3], dtype=np.float64)


class Workspace:
    """What the C step loop of one state needs: scratch (rc_work) for DOPRI5
    and ROS2; for Radau IIA the workspace it carries from one call to the
    next (rc_radau: Jacobian, factorisations, last stages). Freed with it."""

    def __init__(self, core: CoreModel):
        self.core = core          # the model view must outlive the workspace
        L = lib()
        if core.method == "radau":
            self.ptr = L.rc_radau_new(core.ref, _d(radau_coefficients()))
            self._free = L.rc_radau_free
        else:
            self.ptr = L.rc_work_new(core.ref)
            self._free = L.rc_work_free
        if not self.ptr:
            raise MemoryError("the C core could not allocate its workspace")
        self.out = np.zeros(2)
        self.counts = np.zeros(2, dtype=np.int64)
        self.out_ptr, self.counts_ptr = self.out.ctypes.data, self.counts.ctypes.data
        self._arrays = ()
        self._pointers = ()

    def pointers(self, y, u, Q, el_out) -> tuple:
        """Addresses of the state's arrays, checked and converted once while
        the state keeps the same arrays."""
        arrays = (y, u, Q, el_out)
        if len(self._arrays) != 4 or any(a is not b for a, b in zip(arrays, self._arrays)):
            for a in arrays:
                _d(a)           # contiguous float64, or TypeError
            self._arrays, self._pointers = arrays, tuple(a.ctypes.data for a in arrays)
        return self._pointers

    def __del__(self):
        if getattr(self, "ptr", None):
            self._free(self.ptr)
            self.ptr = None

    def __reduce__(self):       # a fresh workspace: scratch does not travel
        return (Workspace, (self.core,))


_cores: dict = {}


def core_of(model) -> CoreModel:
    """The model's CoreModel, made once per model (dropped with the model)."""
    key = id(model)
    hit = _cores.get(key)
    if hit is not None and hit[0]() is model:
        return hit[1]
    core = CoreModel.of(model)
    _cores[key] = (weakref.ref(model, lambda _, k=key: _cores.pop(k, None)), core)
    return core
