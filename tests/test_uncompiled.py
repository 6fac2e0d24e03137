"""The numba engine code runs uncompiled (NUMBA_DISABLE_JIT=1) and gives the
same results as compiled (tests/test_ccore.py then holds the C core to the
compiled kernel bit for bit)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

SCRIPT = """
import json, sys
import numpy as np
sys.path.insert(0, {tests!r})
from helpers import bench_compact
from reducer_fmu.engine import kernel, stepping
from reducer_fmu.engine.simulate import assembled_state
m = bench_compact()
st = assembled_state(m, 0.0, 100.0 / m.ratio)
st.u[m.ports["flange"]] = -30.0            # brake torque; the input turns at 100 rad/s
Q, el = np.zeros(m.n_dof), np.zeros((len(m.element_names), kernel.N_EL_OUT))
r = stepping.advance_packed(*m.packed, st.y, st.u, 0.0, 0.004, 1e-6, 0.0, m.h_max, 10**7, Q, el)
print(json.dumps({{"y": st.y.tolist(), "force": el[:, kernel.EL_FORCE].tolist(), "status": int(r[0]),
                  "steps": int(r[3]), "compiled": hasattr(stepping.advance, "py_func")}}))
"""


def run(disable_jit: bool) -> dict:
    env = dict(os.environ)
    env["NUMBA_DISABLE_JIT"] = "1" if disable_jit else "0"
    code = SCRIPT.format(tests=str(Path(__file__).parent))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_uncompiled_and_compiled_kernels_agree():
    jit, py = run(False), run(True)
    assert jit["compiled"] and not py["compiled"]
    assert jit["status"] == py["status"] == 0 and jit["steps"] == py["steps"]
    for key in ("y", "force"):
        a, b = np.array(jit[key]), np.array(py[key])
        scale = np.abs(a).max()
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12 * scale)
    assert np.abs(np.array(jit["force"])).max() > 1.0   # the run loaded the mesh
