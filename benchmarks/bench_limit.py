"""The limit row: the engine against a minimal hand-written C DOPRI5 of the
same equations with the same error norm, measured in the same run.

    python benchmarks/bench_limit.py [--tol 1e-6] [--repeats 20]

Case: the linear compact bench (1000 r/min, 30 N*m, no ripple, TE or
backlash; from the static equilibrium), one simulated second at tol 1e-6.
The limit (benchmarks/limit_dopri5.c, compiled here with the core's flags) integrates
the output's equation of motion with DOPRI5 and the engine's error norm and
step control, without event location and energy accumulators. The engine is
timed the way an FMU calls it over one long step (one C-core call for the
whole second), alternating with the limit (both through ctypes) so that a
noisy machine loads both alike, and the way the Python API is used per
0.1 ms output step. Target (issue #12): the engine within 3x of the limit.
Printed: best of ``--repeats`` for each, and the spread of the paired ratios.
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
from reducer_fmu.engine.ccore import Workspace, core_of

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


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--repeats", type=int, default=200)
    args = ap.parse_args()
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
          f"({1e6 * eng / eng_steps:.2f} us/step) = {eng / lim:.2f}x the limit (target <= 3)")
    q10, q50, q90 = np.percentile(ratio, [10, 50, 90])
    print(f"  engine / limit of paired runs: median {q50:.2f}x, 10-90 % {q10:.2f}-{q90:.2f}x")
    print(f"  engine, step() per 0.1 ms:    {py_steps} steps, {1e3 * py_wall:.1f} ms "
          f"= {py_wall / lim:.0f}x the limit (Python call per output step)")
    print(f"  final output angles differ by {dq:.2g} deflection scales (the same solution)")


if __name__ == "__main__":
    main()
