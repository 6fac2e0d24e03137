"""drive_mode 2: the drive's position loop inside the co-simulation layer,
sampled at servo_rate within each communication step; through the MuJoCo
plugin (control = the joint angle reference) and through native FMUs."""
from pathlib import Path

import mujoco
import numpy as np
import pytest

from reducer_fmu import reducers
from reducer_fmu.engine import cosim
from reducer_fmu.fmu.native import built_model_bytes
from reducer_fmu.mujoco import Reducer, attach
from reducer_fmu.mujoco.robot import run_robot

HUMANOID = Path(__file__).parent / "data" / "gymnasium" / "humanoid.xml"
# no losses, no TE: the static torque ratio is exactly the ratio
IDEAL = {"efficiency": 1.0, "tau_coulomb": 0.0, "c_viscous": 0.0, "te_scale": 0.0}


def bench(load_mode=1, **drive):
    """The compact reducer's layer, drive_mode 2, with the drive settings."""
    spec = reducers.get("compact")
    m = spec.build({**IDEAL, "drive_mode": 2, "load_mode": load_mode})
    c = cosim.Cosim(cosim.CosimModel(built_model_bytes(spec, m, {"tolerance": 1e-8, "max_step": 0.0, **drive})))
    return m, c, c.model.index


def test_the_loop_holds_the_motor_where_its_stiffness_balances_the_load():
    """At rest under a brake torque T the loop's torque carries it through
    the ratio r: phi_in = phi_in_ref - T / (r kp) and tau_motor = T / r;
    with the feedforward tau_in = T / r the motor sits on its reference."""
    kp, T = 2.0, 20.0
    for ff in (0.0, 1.0):
        m, c, k = bench(kp_servo=kp, kd_servo=0.02)
        r = m.ratio
        c.set(k["tau_load"], T)
        c.set(k["phi_in_ref"], 0.3)
        c.set(k["tau_in"], ff * T / r)
        assert c.init() == cosim.OK
        for n in range(3000):
            assert c.step(n * 1e-3, 1e-3) == cosim.OK
        assert c.get(k["phi_in"]) == pytest.approx(0.3 - (1 - ff) * T / (r * kp), abs=1e-9)
        assert c.get(k["tau_motor"]) == pytest.approx(T / r, rel=1e-9)


def test_the_motor_torque_is_the_loop_sampled_at_the_step_start():
    """One sample per step (servo_rate = 1 / H): the step's motor torque is
    tau_in + kp (phi_in_ref - phi_in) + kd (w_in_ref - w_in) at its start."""
    kp, kd, H = 1.5, 0.01, 1e-3
    m, c, k = bench(load_mode=0, kp_servo=kp, kd_servo=kd, servo_rate=1 / H)
    c.set(k["phi_in_ref"], 0.2)
    c.set(k["w_in_ref"], 3.0)
    c.set(k["tau_in"], 0.05)
    assert c.init() == cosim.OK
    for n in range(20):
        phi, w = c.get(k["phi_in"]), c.get(k["w_in"])
        assert c.step(n * H, H) == cosim.OK
        assert c.get(k["tau_motor"]) == pytest.approx(0.05 + kp * (0.2 - phi) + kd * (3.0 - w), rel=1e-12)


def test_the_sampled_loop_converges_to_the_continuous_one_at_first_order():
    """A reference step from rest: the motor angle after 20 ms approaches the
    finely sampled loop's at first order in the sample period (a held
    torque lags the continuous law by half a period)."""
    def after(rate):
        m, c, k = bench(load_mode=1, kp_servo=2.0, kd_servo=0.05, servo_rate=rate)
        c.set(k["phi_in_ref"], 0.5)
        assert c.init() == cosim.OK
        for n in range(20):
            assert c.step(n * 1e-3, 1e-3) == cosim.OK
        return c.get(k["phi_in"])

    ref = after(1e6)
    err = [abs(after(rate) - ref) for rate in (1e3, 1e4, 1e5)]
    assert err[0] > 1e-6                              # the sampling shows
    assert err[0] / err[1] > 5 and err[1] / err[2] > 5


def test_the_plugin_servo_is_the_fmu_servo_bit_for_bit(native_fmus):
    """The humanoid's knee through the plugin with drive_mode 2 (control: the
    joint angle reference, feedforward from qfrc_bias at the step start) and
    through the native FMU with the same inputs from the master."""
    kw = dict(fix_base=True, scenario="sine", duration=0.3, servo=True, amplitude=0.1, frequency=2.0)
    a = run_robot(HUMANOID, {"left_knee": "compact"}, mode="plugin", **kw).joints["left_knee"]
    b = run_robot(HUMANOID, {"left_knee": native_fmus["compact"]}, mode="fmu", **kw).joints["left_knee"]
    for x in ("q", "tau_out", "te", "tau_motor"):
        np.testing.assert_array_equal(getattr(a, x), getattr(b, x))


def test_the_loop_inside_the_drive_settles_where_a_pd_at_the_timestep_hunts():
    """The planetary without its windup damper (zeta_windup = 0: the windup
    mode at the element dampers' 0.1 %) on the humanoid's right knee, hold at
    the model's 3 ms, the knee started at 0.1 rad/s (the same kick for both):
    the motor PD sampled at the timestep falls into hunting across the
    backlash (the reducer torque jumps by more than the static torque from
    step to step, between contact and free flight); the same law inside the
    drive at 2 kHz settles: no step-to-step jump beyond 1 % of it."""
    light = {"right_knee": Reducer("planetary", {"zeta_windup": 0.0})}
    spec = mujoco.MjSpec.from_file(str(HUMANOID))
    m = spec.compile()
    qvel = np.zeros(m.nv)
    qvel[m.jnt_dofadr[m.joint("right_knee").id]] = 0.1
    spec.keys[0].qvel = qvel
    pd = run_robot(spec.copy(), light, fix_base=True, scenario="hold", duration=1.0)
    sv = run_robot(spec, light, fix_base=True, scenario="hold", duration=1.0, servo=True)
    for r in (pd, sv):
        assert r.stable and r.timestep == pytest.approx(0.003)
    late = slice(len(pd.t) // 2, None)
    static = abs(np.mean(sv.joints["right_knee"].tau_static[late]))
    jump = {name: np.abs(np.diff(r.joints["right_knee"].tau_out[late])).max() for name, r in (("pd", pd), ("sv", sv))}
    assert jump["pd"] > 1.0 * static
    assert jump["sv"] < 0.01 * static


def test_bad_servo_settings_are_refused_by_name():
    spec = mujoco.MjSpec.from_file(str(HUMANOID))
    with pytest.raises(ValueError, match=r"drive_mode = 1.*allowed drive_mode values \{0, 2\}"):
        attach(spec, {"left_knee": Reducer("compact", {"drive_mode": 1})})
    spec = mujoco.MjSpec.from_file(str(HUMANOID))
    with pytest.raises(ValueError, match=r"gravcomp = 2(\.0)? is outside the allowed values \{0, 1\}"):
        attach(spec, {"left_knee": Reducer("compact", {"drive_mode": 2, "gravcomp": 2})})
    spec = mujoco.MjSpec.from_file(str(HUMANOID))
    with pytest.raises(ValueError, match=r"servo_rate = 0 is outside the allowed range \(0"):
        attach(spec, {"left_knee": Reducer("compact", {"drive_mode": 2, "servo_rate": 0})})
    with pytest.raises(ValueError, match="servo_rate"):
        run_robot(HUMANOID, {"left_knee": "compact"}, fix_base=True, duration=0.1, servo=True, servo_rate=0.0)
    with pytest.raises(ValueError, match="servo needs the reducer joints named"):
        run_robot(Path(__file__).parents[1] / "docs" / "examples" / "reducer_pendulum.xml", {}, duration=0.1, servo=True)
    with pytest.raises(ValueError, match="with servo the run sets"):
        run_robot(HUMANOID, {"left_knee": "compact"}, fix_base=True, duration=0.1, servo=True,
                  values={"kp_servo": 1.0})


def test_the_servo_settles_on_the_same_torque_with_every_integrator():
    """Euler, RK4 and implicitfast: the plugin computes its step once from the
    step's start state, so the held knee settles on the same mean torque
    (within 0.1 %) without step-to-step jumps under any of them."""
    means = {}
    for integ in ("mjINT_EULER", "mjINT_RK4", "mjINT_IMPLICITFAST"):
        spec = mujoco.MjSpec.from_file(str(HUMANOID))
        spec.option.integrator = getattr(mujoco.mjtIntegrator, integ)
        r = run_robot(spec, {"right_knee": "planetary"}, fix_base=True, scenario="hold", duration=1.0, servo=True)
        tr = r.joints["right_knee"]
        late = slice(len(r.t) // 2, None)
        assert r.stable
        assert np.abs(np.diff(tr.tau_out[late])).max() < 0.01 * abs(np.mean(tr.tau_static[late]))
        means[integ] = np.mean(tr.tau_out[late])
    for v in means.values():
        assert v == pytest.approx(means["mjINT_RK4"], rel=1e-3)
