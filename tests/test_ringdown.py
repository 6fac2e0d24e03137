"""The held-output ring-down of the planetary decays as its modal analysis
says: the envelope of the output torque after a motor-torque step decays at
zeta_1 omega_1 of the lowest mode (reducer-fmu modes)."""
import math

import numpy as np
import pytest

from reducer_fmu import State, reducers, step
from reducer_fmu.engine.modes import damping_ratios, modes
from reducer_fmu.engine.simulate import flange_torque


@pytest.mark.parametrize("values, fit, window, t_end", [
    ({}, (0.02, 0.1), 0.01, 0.3),
    ({"zeta_windup": 0.0}, (0.2, 1.0), 0.05, 1.5),
    ({"zeta_windup": 0.0, "zeta_coupling": 0.2}, (0.1, 0.45), 0.05, 0.6)])
def test_held_output_ring_down_decays_at_the_lowest_modes_rate(values, fit, window, t_end):
    """Output held, TE off, a 1 N*m motor torque from the assembly: once the
    higher modes have decayed only the lowest mode rings; the log of its
    envelope (the largest swing in each ``window``) about the torque it
    settles to falls at zeta_1 omega_1 to 5 %: with the windup damper
    (zeta_1 = 0.051), with the element dampers alone (zeta_1 = 0.0011) and
    with a tenfold coupling damping."""
    m = reducers.get("planetary").build({"drive_mode": 0, "load_mode": 0, "te_scale": 0.0, **values})
    md = modes(m)
    zeta = damping_ratios(m, md)
    k = next(i for i, f in enumerate(md.frequencies_hz) if f > 0)
    sigma = zeta[k] * 2 * math.pi * md.frequencies_hz[k]
    st = State.initial(m)
    st.u[m.ports["input"]] = 1.0
    dt = 1e-4
    n = int(round(t_end / dt))
    tau = np.zeros(n)
    for i in range(n):
        assert step(m, st, dt) == 0
        tau[i] = flange_torque(m, st)
    t = np.arange(1, n + 1) * dt
    x = tau - np.mean(tau[t > fit[1]])         # about the torque it settles to
    windows = np.arange(fit[0], fit[1] - 1e-9, window)
    env = [np.abs(x[(t >= a) & (t < a + window)]).max() for a in windows]
    decay = -np.polyfit(windows + window / 2, np.log(env), 1)[0]
    assert decay == pytest.approx(sigma, rel=0.05)
