"""The same engine code runs uncompiled (NUMBA_DISABLE_JIT=1) and gives the
same results as the numba-compiled kernel."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

SCRIPT = """
import json, sys
sys.path.insert(0, {tests!r})
from helpers import bench_compact, speed_brake
from reducer_fmu.engine import stepping
m = bench_compact()
res = speed_brake(m, 100.0, 30.0, 0.004, dt=1e-4)
print(json.dumps({{"q": res.q.tolist(), "v": res.v.tolist(), "force": res.force.tolist(),
                  "work": res.work_diss.tolist(), "steps": int(res.n_steps),
                  "compiled": hasattr(stepping.advance, "py_func")}}))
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
    assert jit["steps"] == py["steps"]
    for key in ("q", "v", "force", "work"):
        a, b = np.array(jit[key]), np.array(py[key])
        scale = np.abs(a).max()
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12 * scale)
    assert np.abs(np.array(jit["force"])).max() > 1.0   # the run loaded the mesh
