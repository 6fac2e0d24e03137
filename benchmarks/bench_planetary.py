"""Performance of the multi-body reducers (PlanetaryReducer,
DoubleDifferentialReducer, RingPlateReducer), as ratios against baselines
measured in the same run.

    python benchmarks/bench_planetary.py [--reducer planetary|ddr|ringplate] [--json] [--window 0.02]

Bench: the reducer's own bench (planetary: 1000 rpm speed source at the input,
30 N*m brake; ddr: 200 rpm, 200 N*m; ringplate: 1500 rpm, 4 kN*m on its
0.5 kg*m^2 bench flywheel), started from the static equilibrium under the
brake (as the FMU's start_loaded = 1).

1. Engine vs scipy.integrate.solve_ivp on the same equations at matched
   accuracy: the planetary's and the DDR's as a plain numpy right-hand side
   (benchmarks/numpy_rhs.py, checked equal to the kernel to 1e-11 first); the
   ring-plate's (eccentric, unbalance and orbit-mesh kinds, which that
   baseline does not write out) as the engine's own compiled right-hand side
   called from solve_ivp. Each solve_ivp method's rtol is tightened until its
   TE error against a tight engine reference (DOPRI5, tol 1e-9) is no larger
   than the engine's at its default tolerance (the reducer's own integrator:
   Radau IIA for the planetary and the DDR, DOPRI5 for the ring-plate). Both
   are timed over the same ``--window`` of simulated time (default 20 ms) and
   the ratio of their wall times is the speed-up. Target: >= 50.
2. One simulated second at the bench speed on the engine, outputs every
   1e-4 s through trajectory() (Radau IIA and DOPRI5: their dense output;
   ROS2: a step ending on each output): wall time at the default tolerance, with
   Radau's steps also limited to the output spacing, at a looser tolerance,
   and with the other implicit method (ROS2; Radau for the ring-plate), each
   with its TE and housing peak-to-peak (the reducer's first housing output,
   as the FMU reports it; the DDR has none) over the last three quarters
   against a DOPRI5 run at tol 1e-9. Target (issue 26): >= 5x real time with
   both within 0.5 %.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).parent))
from numpy_rhs import make_rhs, tighten_until_matched  # noqa: E402

from reducer_fmu import reducers, trajectory  # noqa: E402
from reducer_fmu.reducers.contract import engine_bench  # noqa: E402
from reducer_fmu.engine.ccore import core_of  # noqa: E402
from reducer_fmu.engine.codes import N_EL_OUT  # noqa: E402

DT = 1e-4


def start(spec, integrator=None):
    """The reducer's own bench (``integrator`` None: the reducer's own) at the
    static equilibrium (reducer_fmu.reducers.contract.engine_bench)."""
    return engine_bench(spec, spec.default_speed_rpm, spec.default_load_nm, integrator=integrator)


def compiled_rhs(m, u):
    """The engine's compiled right-hand side as a solve_ivp function of (q, v)."""
    n = m.n_dof
    y = np.zeros(m.n_state)
    dy = np.zeros(m.n_state)
    Q = np.zeros(n)
    el = np.zeros((len(m.element_names), N_EL_OUT))
    rhs = core_of(m).bound_rhs(y, np.ascontiguousarray(u, dtype=float), dy, Q, el)

    def f(t, x):
        y[:2 * n] = x
        rhs()
        return dy[:2 * n].copy()
    return f


def baseline_rhs(m, u):
    """numpy_rhs where it covers the model's element kinds, else the compiled kernel."""
    try:
        return make_rhs(m, u), "numpy right-hand side (benchmarks/numpy_rhs.py)"
    except NotImplementedError:
        return compiled_rhs(m, u), "the engine's compiled right-hand side"


def te(m, q):
    return q[..., m.ports["flange"]] - q[..., m.ports["input"]] / m.ratio


def engine_run(m, st0, tol, t_end, dt=DT, h_max=None):
    """The engine's trajectory() at every output point dt (Radau IIA and
    DOPRI5: their dense output; ROS2: a step ending on each point): (wall_s, the
    state vectors at every point from t = 0, steps)."""
    st = st0.copy()
    n_out = int(round(t_end / dt))
    t0 = time.perf_counter()
    Y = trajectory(m, st, dt * np.arange(1, n_out + 1), tol=tol, h_max=h_max)
    return time.perf_counter() - t0, np.vstack([st0.y, Y]), st.n_steps


def scipy_run(m, st0, method, rtol, t_end):
    n = m.n_dof
    rhs, _ = baseline_rhs(m, st0.u.copy())
    A = m.arrays
    atol = np.concatenate([A.pos_scale, A.vel_scale]) * rtol
    t_eval = np.linspace(0.0, t_end, int(round(t_end / DT)) + 1)
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, t_end), st0.y[:2 * n].copy(), method=method, rtol=rtol, atol=atol,
                    t_eval=t_eval)
    wall = time.perf_counter() - t0
    if sol.status != 0:
        return wall, None, sol.nfev
    return wall, sol.y[:n].T, sol.nfev


def check_baseline(m, st0):
    n = m.n_dof
    rhs, _ = baseline_rhs(m, st0.u.copy())
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(5):
        y = st0.y.copy()
        y[:n] += rng.normal(0.0, 3e-5, n) * m.arrays.pos_scale
        y[n:2 * n] += rng.normal(0.0, 1e-3, n)
        dy = np.zeros(m.n_state)
        core_of(m).rhs(y, st0.u, dy, np.zeros(n), np.zeros((len(m.element_names), N_EL_OUT)))
        r = rhs(0.0, y[:2 * n])
        worst = max(worst, float(np.max(np.abs(r - dy[:2 * n])) / np.max(np.abs(dy[:2 * n]))))
    if worst > 1e-11:
        raise AssertionError(f"numpy baseline differs from the kernel by {worst:.2e} (relative)")
    return worst


def bench_solve_ivp(report, window, spec):
    tol = spec.default_tol
    m, st0 = start(spec)
    report["baseline"] = baseline_rhs(m, st0.u.copy())[1]
    report["baseline_max_rel_difference"] = check_baseline(m, st0)
    engine_run(m, st0, tol, 2 * DT)   # compile outside the timing
    mx, sx = start(spec, "dopri5")
    _, q_ref, _ = engine_run(mx, sx, 1e-9, window)
    te_ref = te(m, q_ref)
    t_eng, q_eng, n_eng = engine_run(m, st0, tol, window)
    err_eng = float(np.abs(te(m, q_eng) - te_ref).max())
    report["window_s"] = window
    report["engine"] = {"tol": tol, "wall_s": t_eng, "steps": n_eng, "te_error_rad": err_eng}
    print(f"engine ({m.integrator}, tol {tol:g}) over {window:g} s: {t_eng:.3f} s wall, {n_eng} steps, "
          f"TE error {err_eng:.2e} rad", file=sys.stderr)
    ladder = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)     # every peer searched from 1e-3 down
    methods = [("Radau", ladder), ("BDF", ladder), ("RK45", ladder)]
    if m.method == "dopri5":       # a non-stiff model: the high-order explicit pair is a user's choice too
        methods.append(("DOP853", ladder))
    for method, rtols in methods:
        def run(rtol, method=method):
            wall, q, nfev = scipy_run(m, st0, method, rtol, window)
            return wall, (float(np.abs(te(m, q) - te_ref).max()) if q is not None else float("inf")), nfev

        tries, matched = tighten_until_matched(run, rtols, err_eng, f"solve_ivp {method}")
        report[f"solve_ivp_{method}"] = {"tries": tries, "matched": matched,
                                         "speedup": tries[-1]["wall_s"] / t_eng}
    matched = [k for k in report if k.startswith("solve_ivp_") and report[k]["matched"]]
    fastest = min(matched, key=lambda k: report[k]["tries"][-1]["wall_s"]) if matched else None
    report["speedup_vs_fastest_matched_solve_ivp"] = report[fastest]["speedup"] if fastest else None
    report["fastest_matched_solve_ivp"] = fastest
    report["speedup_target"] = 50.0


def housing_output(spec):
    """The reducer's first housing output (None if it has none)."""
    return next((o for o in spec.outputs if o.name.startswith("housing")), None)


def housing_series(m, st0, out, Y):
    """``out`` at every row of the state vectors Y (rows dt apart from st0) as
    the FMU reports it: a rate output as its step mean over each interval."""
    st = st0.copy()
    core = core_of(m)
    vals = []
    for y in Y:
        st.y[:] = y
        core.internal_forces(st.y, st.Q, st.el)
        vals.append(out.rate_of(m, st) if out.rate_of else out.value(m, st))
    vals = np.array(vals)
    return np.diff(vals) / DT if out.rate_of else vals[1:]


def bench_one_second(report, spec):
    """One simulated second at the bench: wall time, TE p-p and housing p-p
    (over the last three quarters) against a tight reference (DOPRI5 at tol
    1e-9), each at the default tolerance, a looser one and the other
    implicit method."""
    out = housing_output(spec)
    mx, sx = start(spec, "dopri5")
    print(f"{spec.fmu_name}: 1 s reference (DOPRI5, tol 1e-9) ...", file=sys.stderr, flush=True)
    _, Y_ref, _ = engine_run(mx, sx, 1e-9, 1.0)
    k0 = len(Y_ref) // 4

    def pp(m, st0, Y):
        tx = float(np.ptp(te(m, Y[k0:, :m.n_dof])))
        hx = float(np.ptp(housing_series(m, st0, out, Y)[k0:])) if out else None
        return tx, hx

    te_ref, h_ref = pp(mx, sx, Y_ref)
    rows = []
    own = start(spec)[0].method
    cases = [(own, spec.default_tol, None), (own, 10 * spec.default_tol, None),
             ("radau" if own == "dopri5" else "ros2", 1e-5, None)]
    if own == "radau":        # its steps no longer than the output spacing
        cases.insert(1, (own, spec.default_tol, DT))
    for integ, tol, h_max in cases:
        m, st0 = start(spec, integ)
        engine_run(m, st0, tol, 2 * DT, h_max=h_max)
        wall, Y, n_steps = engine_run(m, st0, tol, 1.0, h_max=h_max)
        tx, hx = pp(m, st0, Y)
        row = {"integrator": m.integrator, "tol": tol, "h_max": h_max or m.h_max, "simulated_s": 1.0,
               "wall_s": wall, "steps": n_steps,
               "real_time_factor": 1.0 / wall, "te_pp_arcmin": tx * 180 * 60 / math.pi,
               "te_pp_error": abs(tx - te_ref) / te_ref}
        if out:
            row.update({"housing": out.name, "housing_pp": hx, "housing_unit": out.unit,
                        "housing_pp_error": abs(hx - h_ref) / h_ref})
        rows.append(row)
        print(f"1 s simulated, {m.integrator}, tol {tol:g}, h_max {row['h_max']:g} s: {wall:.2f} s wall ({1.0 / wall:.2f}x real "
              f"time), {n_steps} steps, TE p-p {row['te_pp_arcmin']:.4f} arcmin", file=sys.stderr)
    report["one_second"] = rows
    report["one_second_reference"] = {"te_pp_arcmin": te_ref * 180 * 60 / math.pi,
                                      **({"housing": out.name, "housing_pp": h_ref} if out else {})}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reducer", default="planetary", choices=("planetary", "ddr", "ringplate"))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--window", type=float, default=0.02, help="simulated time of the solve_ivp "
                    "comparison [s]")
    args = ap.parse_args(argv)
    if not (0.0 < args.window <= 1.0):
        ap.error(f"--window {args.window!r} must be in (0, 1] s")
    spec = reducers.get(args.reducer)
    report = {"reducer": spec.fmu_name}
    bench_solve_ivp(report, args.window, spec)
    bench_one_second(report, spec)
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"\n{spec.fmu_name}, {spec.default_speed_rpm:g} rpm / {spec.default_load_nm:g} N·m "
          "(this machine, one run)")
    e = report["engine"]
    print(f"engine vs solve_ivp over {args.window:g} s simulated (engine tol {e['tol']:g}, "
          f"{e['wall_s']:.3f} s wall; baseline: {report['baseline']}):")
    for k in [k for k in report if k.startswith("solve_ivp_") and isinstance(report[k], dict)]:
        r = report[k]
        b = r["tries"][-1]
        print(f"  {k[10:]:6s}: {b['wall_s']:.2f} s at rtol {b['rtol']:g} -> {r['speedup']:.0f}x"
              + ("" if r["matched"] else "  (accuracy not matched: speed-up not counted)"))
    s = report["speedup_vs_fastest_matched_solve_ivp"]
    print(f"  speed-up vs the fastest matched solve_ivp: "
          f"{'n/a' if s is None else f'{s:.0f}x'} (target >= 50)")
    ref = report["one_second_reference"]
    print(f"one simulated second, outputs every {DT:g} s (target: >= 5x real time with TE and housing p-p "
          f"within 0.5 % of the reference: TE p-p {ref['te_pp_arcmin']:.4f} arcmin"
          + (f", {ref['housing']} p-p {ref['housing_pp']:.4g}" if "housing" in ref else "") + "):")
    for r in report["one_second"]:
        print(f"  {r['integrator']}, tol {r['tol']:g}, h_max {r['h_max']:g} s: simulated 1.0 s in {r['wall_s']:.2f} s wall "
              f"({r['real_time_factor']:.2f}x real time), {r['steps']} steps, TE p-p {r['te_pp_arcmin']:.4f} "
              f"arcmin ({100 * r['te_pp_error']:.3f} % off)"
              + (f", {r['housing']} p-p {r['housing_pp']:.4g} {r['housing_unit']} "
                 f"({100 * r['housing_pp_error']:.3f} % off)" if "housing" in r else ""))


if __name__ == "__main__":
    main()
