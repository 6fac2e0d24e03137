"""The limit row: the engine against a minimal hand-written C DOPRI5 of the
same equations with the same error norm, measured in the same run.

    python benchmarks/bench_limit.py [--tol 1e-6] [--repeats 20]

Case: the linear compact bench (1000 r/min, 30 N*m, no ripple, TE or
backlash; from the static equilibrium), one simulated second at tol 1e-6.
The limit (benchmarks/limit_dopri5.c, compiled here with gcc -O2) integrates
the output's equation of motion with DOPRI5 and the engine's error norm and
step control, without event location and energy accumulators. The engine is
timed the way an FMU calls it over one long step (one C-core call for the
whole second) and the way the Python API is used per 0.1 ms output step.
Target (issue #12): the engine within 3x of the limit. Best of ``--repeats``.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from reducer_fmu import reducers, step
from reducer_fmu.bench import engine_bench
from reducer_fmu.engine.ccore import Workspace, core_of

HERE = Path(__file__).resolve().parent
LINEAR = {"te_scale": 0.0, "backlash_scale": 0.0, "ripple": 0.0}


def limit_run(m, st0, tol, T, repeats):
    A = m.arrays
    i_in, i_fl = m.ports["input"], m.ports["flange"]
    e = m.element("mesh")
    if A.el_gap[e] != 0.0 or np.any(A.te_amp != 0.0) or np.any(A.rp_amp != 0.0):
        sys.exit("error: the limit row is written for the linear compact case (no backlash, TE, ripple)")
    coef = dict(zip(A.el_dof[A.el_ptr[e]:A.el_ptr[e + 1]], A.el_coef[A.el_ptr[e]:A.el_ptr[e + 1]]))
    if coef.get(i_fl) != -1.0 or len(A.mass) != 2:
        sys.exit("error: the limit row expects the two-DOF compact (input, output)")
    n = m.n_dof
    args = [A.mass[i_fl], *A.el_k[e], *A.el_s[e], A.el_damp[e], coef[i_in], st0.y[n + i_in],
            st0.u[i_fl], st0.y[i_in], st0.y[i_fl], st0.y[n + i_fl], A.pos_scale[i_in], A.pos_scale[i_fl],
            A.vel_scale[i_in], A.vel_scale[i_fl], m.h_max, tol, T, repeats]
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "limit_dopri5"
        subprocess.run(["gcc", "-std=c99", "-O2", "-D_POSIX_C_SOURCE=199309L", str(HERE / "limit_dopri5.c"),
                        "-lm", "-o", str(exe)], check=True)
        out = subprocess.run([str(exe), *map(repr, map(float, args[:-1])), str(repeats)],
                             capture_output=True, text=True, check=True).stdout.split()
    steps, wall = int(out[0]), float(out[1])
    return steps, wall, np.array([float(x) for x in out[2:]])


def engine_one_call(m, st0, tol, T, repeats):
    core = core_of(m)
    best, res, y = np.inf, None, None
    for _ in range(repeats):
        st = st0.copy()
        ws = Workspace(core)
        t0 = time.perf_counter()
        res = core.advance(ws, st.y, st.u, 0.0, T, tol, 0.0, m.h_max, 10**8, st.Q, st.el)
        best = min(best, time.perf_counter() - t0)
        y = st.y
    return res[3], best, y


def engine_per_output_step(m, st0, tol, T, dt):
    st = st0.copy()
    t0 = time.perf_counter()
    for _ in range(int(round(T / dt))):
        step(m, st, dt, tol=tol)
    return st.n_steps, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    spec = reducers.get("compact")
    m, st0 = engine_bench(spec, spec.default_speed_rpm, spec.default_load_nm, LINEAR)
    T = 1.0
    lim_steps, lim_wall, y_lim = limit_run(m, st0, args.tol, T, args.repeats)
    eng_steps, eng_wall, y_eng = engine_one_call(m, st0, args.tol, T, args.repeats)
    py_steps, py_wall = engine_per_output_step(m, st0, args.tol, T, 1e-4)
    i_fl = m.ports["flange"]
    dq = abs(y_eng[i_fl] - y_lim[1]) / m.arrays.pos_scale[i_fl]
    print(f"CompactReducer, linear bench (1000 rpm / 30 N*m), {T:g} s simulated at tol {args.tol:g}, "
          f"best of {args.repeats}")
    print(f"  limit, hand-written C DOPRI5: {lim_steps} steps, {1e3 * lim_wall:.3f} ms "
          f"({1e6 * lim_wall / lim_steps:.2f} us/step)")
    print(f"  engine, one C-core call:      {eng_steps} steps, {1e3 * eng_wall:.3f} ms "
          f"({1e6 * eng_wall / eng_steps:.2f} us/step) = {eng_wall / lim_wall:.2f}x the limit (target <= 3)")
    print(f"  engine, step() per 0.1 ms:    {py_steps} steps, {1e3 * py_wall:.1f} ms "
          f"= {py_wall / lim_wall:.0f}x the limit (Python call per output step)")
    print(f"  final output angles differ by {dq:.2g} deflection scales (the same solution)")


if __name__ == "__main__":
    main()
