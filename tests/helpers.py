"""Bench helpers for the physics tests: drive a compact reducer model through
the engine API exactly as a test stand would."""
import subprocess
import sys

import numpy as np

from reducer_fmu import State, reducers, simulate

QUIET = {"ripple": 0.0, "te1_amp": 0.0, "te2_amp": 0.0}   # no parametric excitation
LOSSLESS = {"efficiency": 1.0, "tau_coulomb": 0.0, "c_viscous": 0.0}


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
