"""A Python FMU needs only what its resources/requirements.txt lists: every
reducer's FMU is instantiated and stepped in a fresh virtual environment that
holds fmpy and exactly those packages (no reducer_fmu, no system packages)."""
import json
import math
import subprocess
import sys
import venv
import zipfile

import pytest

SCRIPT = r"""
import json, math, sys
from fmpy import simulate_fmu
out = {}
for path, w, tau in json.loads(sys.argv[1]):
    r = simulate_fmu(path, stop_time=2e-3, step_size=1e-4, output_interval=1e-4,
                     start_values={"drive_mode": 1, "load_mode": 1, "start_loaded": 1, "w_in_ref": w,
                                   "tau_load": tau},
                     output=["tau_out", "w_load"])
    out[path] = [float(r["time"][-1]), float(r["tau_out"][-1]), float(r["w_load"][-1])]
print("RESULT " + json.dumps(out), flush=True)
"""


@pytest.fixture(scope="module")
def fresh_env(tmp_path_factory, reducer_fmus):
    """A virtual environment with fmpy and the FMUs' requirements.txt (all
    FMUs list the same); its python."""
    reqs = {zipfile.ZipFile(p).read("resources/requirements.txt").decode() for p in reducer_fmus.values()}
    assert len(reqs) == 1
    d = tmp_path_factory.mktemp("fresh_env")
    (d / "requirements.txt").write_text(reqs.pop())
    venv.create(d / "venv", with_pip=True)
    py = d / "venv" / "bin" / "python"
    proc = subprocess.run([str(py), "-m", "pip", "install", "-q", "fmpy", "-r", str(d / "requirements.txt")],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.fail(f"pip could not set up the fresh environment:\n{proc.stderr[-2000:]}")
    return py


def test_every_python_fmu_steps_with_only_its_requirements(fresh_env, reducer_fmus):
    from reducer_fmu.units import RPM
    from reducer_fmu.reducers import get
    cases = []
    for name, path in reducer_fmus.items():
        spec = get(name)
        ratio = spec.build({}).ratio
        cases.append((str(path), spec.default_speed_rpm * RPM, math.copysign(spec.default_load_nm, ratio)))
    listed = subprocess.run([str(fresh_env), "-c", "import importlib.util as u; "
                             "print(u.find_spec('reducer_fmu'), u.find_spec('matplotlib'))"],
                            capture_output=True, text=True)
    assert listed.stdout.split() == ["None", "None"], listed.stdout    # nothing but the requirements
    fresh, here = (_run(py, cases) for py in (fresh_env, sys.executable))
    for path, w, tau in cases:
        t_end, tau_out, w_load = fresh[path]
        # the loaded start: the flange carries the brake torque, turning at w_in / ratio
        assert t_end == pytest.approx(2e-3) and tau_out * tau > 0.5 * tau * tau and w_load * tau > 0.0
    assert fresh == here          # the same engine, bundled or installed


def _run(python, cases) -> dict:
    proc = subprocess.run([str(python), "-c", SCRIPT, json.dumps(cases)], capture_output=True, text=True)
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    # pythonfmu's export library may abort while the process unloads it (PythonFMU
    # issue #228), after the results are printed; anything else is a failure
    assert line and (proc.returncode == 0 or proc.returncode in (-6, 134)), (proc.returncode, proc.stderr[-3000:])
    return json.loads(line[0][len("RESULT "):])
