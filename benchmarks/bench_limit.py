"""The limit rows: the engine against a minimal hand-written C integrator of
the same equations with the same error norm, measured in the same run.

    python benchmarks/bench_limit.py [--tol 1e-6] [--repeats 200]
    python benchmarks/bench_limit.py --reducer planetary [--duration 1.0] [--repeats 3]

Compact (default): the linear compact bench (1000 r/min, 30 N*m, no ripple,
TE or backlash; from the static equilibrium), one simulated second at tol
1e-6. The limit (benchmarks/limit_dopri5.c, compiled here with the core's
flags) integrates the output's equation of motion with DOPRI5 and the
engine's error norm and step control, without event location and energy
accumulators. The engine is timed the way an FMU calls it over one long step
(one C-core call for the whole second), alternating with the limit (both
through ctypes) so that a noisy machine loads both alike, and the way the
Python API is used per 0.1 ms output step. Target (issue #26): the engine
within 2x of the limit. Printed: best of ``--repeats`` for each, and the
spread of the paired ratios.

Planetary (``--reducer planetary``, or ddr): the reducer's own
bench (as bench_planetary.py) at its default tolerance. The limit
(benchmarks/limit_radau.c) is RADAU5 on the first-order system (q, v) with
the engine's compiled right-hand side, the full Jacobian [[0, I], [-M^-1 K,
-M^-1 C]] from the engine's elastic stiffness, LAPACK factorisations (scipy's
dgetrf/zgetrf), the engine's error norm, step control and step limit, no
event location, and its dense output (RADAU5's collocation polynomial) at
every 1 ms output point; the engine through ``trajectory()`` (its own dense
output) at the same points. Timed alternately, best of
``--repeats``; the TE error of each against a tight reference (the engine's
DOPRI5 at tol 1e-9) is printed next to it. Target (issue #26): the engine
within 2x of the limit per simulated second at the same accuracy.
"""
from __future__ import annotations

import argparse
import ctypes
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from reducer_fmu import reducers, step
from reducer_fmu.reducers.contract import engine_bench
from reducer_fmu.engine import ccore
from reducer_fmu.engine.ccore import Workspace, core_of, radau_coefficients
from reducer_fmu.engine.codes import N_EL_OUT

sys.path.insert(0, str(Path(__file__).parent))
from bench_planetary import engine_run  # noqa: E402

HERE = Path(__file__).resolve().parent
LINEAR = {"te_scale": 0.0, "backlash_scale": 0.0, "ripple": 0.0}


def limit_case(m, st0):
    """The limit's arguments (p, y0, sc) for the linear compact bench case."""
    A = m.arrays
    i_in, i_fl = m.ports["input"], m.ports["flange"]
    e = m.element("mesh")
    if A.el_gap[e] != 0.0 or np.any(A.te_amp != 0.0) or np.any(A.rp_amp != 0.0):
        sys.exit("error: the limit row is written for the linear compact case (no backlash, TE, ripple)")
    coef = dict(zip(A.el_dof[A.el_ptr[e]:A.el_ptr[e + 1]], A.el_coef[A.el_ptr[e]:A.el_ptr[e + 1]]))
    if coef.get(i_fl) != -1.0 or len(A.mass) != 2:
        sys.exit("error: the limit row expects the two-DOF compact (input, output)")
    n = m.n_dof
    p = [A.mass[i_fl], *A.el_k[e], *A.el_s[e], A.el_damp[e], coef[i_in], st0.y[n + i_in], st0.u[i_fl]]
    y0 = [st0.y[i_in], st0.y[i_fl], st0.y[n + i_in], st0.y[n + i_fl]]
    sc = [A.pos_scale[i_in], A.pos_scale[i_fl], A.vel_scale[i_in], A.vel_scale[i_fl]]
    return [np.ascontiguousarray(x, dtype=np.float64) for x in (p, y0, sc)]


def limit_library(tmp):
    """benchmarks/limit_dopri5.c compiled with the core's flags, loaded with ctypes."""
    so = Path(tmp) / "limit_dopri5.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared",
                    str(HERE / "limit_dopri5.c"), "-lm", "-o", str(so)], check=True)
    lib = ctypes.CDLL(str(so))
    # raw addresses: the limit's call costs no more than the engine's
    vp, dbl = ctypes.c_void_p, ctypes.c_double
    lib.limit_dopri5.argtypes = [vp, vp, vp, dbl, dbl, dbl, vp]
    lib.limit_dopri5.restype = ctypes.c_long
    return lib


def paired_runs(m, st0, tol, T, repeats, lib):
    """The limit and the engine (one C-core call for the whole interval, as an
    FMU calls it) timed alternately, so that both see the same machine load.
    Returns per-run wall times of each, their step counts and final states."""
    p, y0, sc = limit_case(m, st0)
    core = core_of(m)
    y_lim = np.empty(4)
    args = (p.ctypes.data, y0.ctypes.data, sc.ctypes.data, m.h_max, tol, T, y_lim.ctypes.data)
    t_lim, t_eng = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        lim_steps = lib.limit_dopri5(*args)
        t_lim.append(time.perf_counter() - t0)
        st = st0.copy()
        ws = Workspace(core)
        t0 = time.perf_counter()
        res = core.advance(ws, st.y, st.u, 0.0, T, tol, 0.0, m.h_max, 10**8, st.Q, st.el)
        t_eng.append(time.perf_counter() - t0)
    return np.array(t_lim), np.array(t_eng), lim_steps, res[3], y_lim, st.y


def engine_per_output_step(m, st0, tol, T, dt):
    st = st0.copy()
    t0 = time.perf_counter()
    for _ in range(int(round(T / dt))):
        step(m, st, dt, tol=tol)
    return st.n_steps, time.perf_counter() - t0


RADAU_DT = 1e-3


def lapack_pointers():
    """Addresses of scipy's LAPACK dgetrf, dgetrs, zgetrf, zgetrs (the
    capsules scipy.linalg.cython_lapack exports for C callers)."""
    from scipy.linalg import cython_lapack
    name = ctypes.pythonapi.PyCapsule_GetName
    name.restype, name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    ptr = ctypes.pythonapi.PyCapsule_GetPointer
    ptr.restype, ptr.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    caps = cython_lapack.__pyx_capi__
    return [ptr(caps[f], name(caps[f])) for f in ("dgetrf", "dgetrs", "zgetrf", "zgetrs")]


class LimitProblem(ctypes.Structure):
    """limit_problem of benchmarks/limit_radau.c."""
    _fields_ = [(f, ctypes.c_void_p) for f in ("model", "rhs", "stiffness", "dgetrf", "dgetrs", "zgetrf",
                                                "zgetrs")] + \
               [(f, ctypes.c_long) for f in ("n", "m", "n_el_out")] + \
               [(f, ctypes.c_void_p) for f in ("minv", "C", "u", "scale", "coef")] + \
               [("tol", ctypes.c_double), ("h_max", ctypes.c_double)]


def radau_limit(tmp, m, st0, tol):
    """limit_radau.c compiled with the core's flags and its problem for the
    model at st0: a function (T) -> (wall_s, q at every RADAU_DT, steps, stats)."""
    so = Path(tmp) / "limit_radau.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared",
                    str(HERE / "limit_radau.c"), "-lm", "-o", str(so)], check=True)
    lib = ctypes.CDLL(str(so))
    lib.limit_radau.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, ctypes.c_long,
                                ctypes.c_void_p, ctypes.c_void_p]
    lib.limit_radau.restype = ctypes.c_long
    n, A = m.n_dof, m.arrays
    free = A.prescribed == 0
    minv = A.minv if A.mfull.shape[0] > 0 else np.diag(np.where(free, 1.0 / A.mass, 0.0))
    C = A.lin_C if A.lin_C.shape[0] > 0 else np.zeros((n, n))
    core = core_of(m)
    keep = [np.ascontiguousarray(x, dtype=np.float64) for x in
            (minv, C, st0.u, np.concatenate([A.pos_scale, A.vel_scale]), radau_coefficients())]
    core_lib = ccore.lib()
    P = LimitProblem(core.address, ctypes.cast(core_lib.rc_rhs, ctypes.c_void_p).value,
                     ctypes.cast(core_lib.rc_elastic_stiffness, ctypes.c_void_p).value, *lapack_pointers(),
                     n, m.n_state, len(m.element_names) * N_EL_OUT, *(k.ctypes.data for k in keep), tol, m.h_max)

    def run(T):
        n_out = int(round(T / RADAU_DT))
        y = st0.y.copy()
        q = np.zeros((n_out + 1, n))
        q[0] = y[:n]
        stats = np.zeros(3, dtype=np.int64)
        t0 = time.perf_counter()
        steps = lib.limit_radau(ctypes.byref(P), y.ctypes.data, RADAU_DT, n_out, q[1:].ctypes.data,
                                stats.ctypes.data)
        wall = time.perf_counter() - t0
        if steps < 0:
            raise RuntimeError(f"the limit Radau failed ({steps})")
        return wall, q, steps, stats
    run.keep = (keep, P, lib, core)
    return run


def stiff_limit(reducer, T, repeats):
    spec = reducers.get(reducer)
    tol = spec.default_tol
    m, st0 = engine_bench(spec, spec.default_speed_rpm, spec.default_load_nm)
    mx, sx = engine_bench(spec, spec.default_speed_rpm, spec.default_load_nm, integrator="dopri5")
    print(f"{m.name} bench: reference (DOPRI5, tol 1e-9) ...", file=sys.stderr, flush=True)
    _, q_ref, _ = engine_run(mx, sx, 1e-9, T, RADAU_DT)

    def te(q):
        return q[:, m.ports["flange"]] - q[:, m.ports["input"]] / m.ratio

    with tempfile.TemporaryDirectory() as tmp:
        limit = radau_limit(tmp, m, st0, tol)
        limit(2 * RADAU_DT)
        engine_run(m, st0, tol, 2 * RADAU_DT, RADAU_DT)           # compile outside the timings
        t_lim, t_eng = [], []
        for _ in range(repeats):
            w, q_lim, lim_steps, stats = limit(T)
            t_lim.append(w)
            w, q_eng, eng_steps = engine_run(m, st0, tol, T, RADAU_DT)
            t_eng.append(w)
    err_lim = float(np.abs(te(q_lim) - te(q_ref)).max())
    err_eng = float(np.abs(te(q_eng) - te(q_ref)).max())
    lim, eng = min(t_lim), min(t_eng)
    ratio = np.array(t_eng) / np.array(t_lim)
    print(f"{m.name}, {spec.default_speed_rpm:g} rpm / {spec.default_load_nm:g} N*m, {T:g} s simulated at tol "
          f"{tol:g}, step limit {m.h_max:g} s, dense output every {RADAU_DT:g} s; {repeats} alternating runs "
          "(best of each)")
    print(f"  limit, hand-written Radau IIA + LAPACK: {lim_steps} steps ({stats[0]} rejected, {stats[1]} "
          f"factorisations, {stats[2]} Jacobians), {1e3 * lim:.1f} ms, TE error {err_lim:.2e} rad")
    print(f"  engine, trajectory():                   {eng_steps} steps, {1e3 * eng:.1f} ms, "
          f"TE error {err_eng:.2e} rad = {eng / lim:.2f}x the limit (target <= 2)")
    if len(ratio) > 1:
        print(f"  engine / limit of paired runs: median {np.median(ratio):.2f}x, "
              f"range {ratio.min():.2f}-{ratio.max():.2f}x")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reducer", default="compact", choices=("compact", "planetary", "ddr"))
    ap.add_argument("--tol", type=float, default=1e-6, help="tolerance of the compact row")
    ap.add_argument("--duration", type=float, default=1.0, help="simulated time of a stiff reducer's row [s]")
    ap.add_argument("--repeats", type=int, default=None, help="alternating runs (default 200 compact, 3 others)")
    args = ap.parse_args()
    if args.reducer != "compact":
        if not 0.01 <= args.duration <= 10.0:
            ap.error(f"--duration {args.duration!r} must be in [0.01, 10] s")
        stiff_limit(args.reducer, args.duration, args.repeats or 3)
        return
    args.repeats = args.repeats or 200
    spec = reducers.get("compact")
    m, st0 = engine_bench(spec, spec.default_speed_rpm, spec.default_load_nm, LINEAR)
    T = 1.0
    with tempfile.TemporaryDirectory() as tmp:
        lib = limit_library(tmp)
        t_lim, t_eng, lim_steps, eng_steps, y_lim, y_eng = paired_runs(m, st0, args.tol, T, args.repeats, lib)
    py_steps, py_wall = engine_per_output_step(m, st0, args.tol, T, 1e-4)
    i_fl = m.ports["flange"]
    dq = abs(y_eng[i_fl] - y_lim[1]) / m.arrays.pos_scale[i_fl]
    ratio = t_eng / t_lim
    lim, eng = t_lim.min(), t_eng.min()
    print(f"CompactReducer, linear bench (1000 rpm / 30 N*m), {T:g} s simulated at tol {args.tol:g}, "
          f"{args.repeats} alternating runs (best of each)")
    print(f"  limit, hand-written C DOPRI5: {lim_steps} steps, {1e3 * lim:.3f} ms "
          f"({1e6 * lim / lim_steps:.2f} us/step)")
    print(f"  engine, one C-core call:      {eng_steps} steps, {1e3 * eng:.3f} ms "
          f"({1e6 * eng / eng_steps:.2f} us/step) = {eng / lim:.2f}x the limit (target <= 2)")
    q10, q50, q90 = np.percentile(ratio, [10, 50, 90])
    print(f"  engine / limit of paired runs: median {q50:.2f}x, 10-90 % {q10:.2f}-{q90:.2f}x")
    print(f"  engine, step() per 0.1 ms:    {py_steps} steps, {1e3 * py_wall:.1f} ms "
          f"= {py_wall / lim:.0f}x the limit (Python call per output step)")
    print(f"  final output angles differ by {dq:.2g} deflection scales (the same solution)")


if __name__ == "__main__":
    main()
