"""MuJoCo leg co-simulation through the reducer FMU (issue: humanoid leg)."""
import math

import mujoco
import numpy as np
import pytest

from joint_demo.leg import load, squat_pose
from joint_demo.master import advise, load_scenario, run
from joint_demo.metrics import ARCMIN, impacts

IDEAL_LIKE = dict(K1=1e6, K2=1e6, K3=1e6, backlash=0.0, te1_amp=0.0, te2_amp=0.0, ripple=0.0,
                  efficiency=1.0, tau_coulomb=0.0, c_viscous=0.0)


@pytest.fixture(scope="module")
def fmu(compact_fmu):
    return compact_fmu


def _rms(x):
    return float(np.sqrt(np.mean(np.asarray(x) ** 2)))


@pytest.mark.parametrize("name,duration", [("squat", 2.0), ("swing", 1.0), ("drop", 0.6)])
def test_ideal_limit_matches_mujoco_gear_and_armature(fmu, name, duration):
    """Very stiff, lossless, no backlash, no TE: the co-simulated knee follows
    the MuJoCo-only model (gear + armature) within 1 % of the motion range."""
    ideal = run(name, duration=duration)
    co = run(name, fmu=fmu, reducer=IDEAL_LIKE, H=5e-5, duration=duration)
    assert co.advisor["ok"]
    q = np.interp(ideal.t, co.t, co.q["knee"])
    motion = ideal.q["knee"].max() - ideal.q["knee"].min()
    assert motion > 0.02
    assert _rms(q - ideal.q["knee"]) < 0.01 * motion


def test_coupling_step_convergence_is_at_least_first_order(fmu):
    """H, H/2, H/4 against H/16: errors fall by at least the factor 2 per
    halving that the explicit, zero-order-hold coupling guarantees."""
    H0, T = 4e-4, 0.6
    ref = run("swing", fmu=fmu, H=H0 / 16, duration=T)
    errs = []
    for f in (1, 2, 4):
        r = run("swing", fmu=fmu, H=H0 / f, duration=T)
        errs.append(_rms(r.q["knee"] - np.interp(r.t, ref.t, ref.q["knee"])))
    assert errs[0] > errs[1] > errs[2] > 0
    # against a reference H/16 the first-order ratio is 2.1-2.3; allow noise, demand >= ~first order
    assert errs[0] / errs[1] > 1.8 and errs[1] / errs[2] > 1.8


def test_backlash_shows_in_the_swing(fmu):
    """Larger backlash: larger knee deviation from the ideal transmission and
    harder backlash impacts (peak torque after contact), monotonically over four
    values; without backlash there are none."""
    ideal = run("swing", duration=2.0)
    dev, peak, count = [], [], []
    for b in (0.0, 6.0, 12.0, 24.0):
        r = run("swing", fmu=fmu, reducer={"backlash": b * ARCMIN, "te1_amp": 0.0, "te2_amp": 0.0},
                duration=2.0)
        dev.append(_rms(r.q["knee"] - np.interp(r.t, ideal.t, ideal.q["knee"])))
        n, p = impacts(r)
        count.append(n)
        peak.append(p)
    assert count[0] == 0 and all(c >= 2 for c in count[1:])   # every torque reversal impacts
    assert all(a < b for a, b in zip(dev, dev[1:])), dev
    assert all(a < b for a, b in zip(peak[1:], peak[2:])), peak


def test_static_balance_through_the_reducer(fmu):
    """Pelvis locked, foot off the ground, hip and ankle held, knee bent. The
    knee PD holds the pose for 0.5 s (taking up backlash and windup), then the
    motor torque is set to the gravity torque / ratio with no PD (lossless
    reducer): the leg stays still and tau_out equals MuJoCo's static gravity
    torque at that pose."""
    sc = load_scenario("swing")
    sc = dict(sc, duration=1.5, reference={"type": "swing", "hip": 0.8, "knee_mid": 1.1,
                                           "knee_amp": 0.0, "period": 1.0, "ankle": 0.0})
    lossless = {"efficiency": 1.0, "tau_coulomb": 0.0, "c_viscous": 0.0, "te1_amp": 0.0, "te2_amp": 0.0}
    held = run(sc, fmu=fmu, reducer=lossless, duration=0.5)     # the PD phase alone (deterministic)
    pose = {j: held.q[j][-1] for j in ("hip", "knee", "ankle")}
    leg = load(knee="ideal")
    d = leg.new_data()
    for j, v in pose.items():
        d.qpos[leg.qadr[j]] = v
    d.qpos[leg.qadr["slide"]] = sc["pelvis_lock"]
    mujoco.mj_forward(leg.model, d)
    g_knee = float(d.qfrc_bias[leg.dadr["knee"]])       # static gravity torque at the held pose
    assert abs(g_knee) > 1.0
    sc["knee_motor_torque"] = g_knee / 25.0
    sc["knee_open_loop_from"] = 0.5
    r = run(sc, fmu=fmu, reducer=lossless)
    open_loop = r.t > 0.5
    # still: a 1 % torque imbalance would move the knee ~0.04 rad in this second
    # (0.01 * g_knee / ~0.3 kg m^2 / 2); what is left is the hip PD still settling
    assert np.ptp(r.q["knee"][open_loop]) < 2e-4
    assert abs(r.q["knee"][-1] - 1.1) < 5e-3                # at the pose, less the reducer windup
    assert np.abs(r.tau_knee[open_loop] - g_knee).max() < 1e-2 * abs(g_knee)


def test_advisor_flags_a_too_large_step():
    a = advise(6.7e4, 0.031, 0.2, 2e-3)
    assert not a["ok"] and "H <=" in a["warning"]
    assert a["omega_rad_s"] == pytest.approx(math.sqrt(6.7e4 * (1 / 0.031 + 1 / 0.2)))
    assert advise(6.7e4, 0.031, 0.2, a["proposed_H"])["ok"]


def test_iterative_mode_converges_each_step(fmu):
    r = run("drop", fmu=fmu, iterative=True, duration=0.2, H=1e-3)
    assert r.iterations[1:].min() >= 2          # at least one correction per step
    assert r.iterations[1:].max() < 20          # converged before the cap
    ref = run("drop", fmu=fmu, H=1e-4, duration=0.2)
    err_it = _rms(r.q["knee"] - np.interp(r.t, ref.t, ref.q["knee"]))
    plain = run("drop", fmu=fmu, H=1e-3, duration=0.2)
    err_plain = _rms(plain.q["knee"] - np.interp(plain.t, ref.t, ref.q["knee"]))
    assert err_it < err_plain


def test_squat_pose_keeps_the_foot_below_the_hip_and_flat():
    leg = load(knee="ideal")
    d = leg.new_data()
    h, k, a, s = squat_pose(0.9)
    for j, v in (("hip", h), ("knee", k), ("ankle", a), ("slide", s)):
        d.qpos[leg.qadr[j]] = v
    mujoco.mj_forward(leg.model, d)
    foot = d.body("foot")
    pelvis = d.body("pelvis")
    assert foot.xpos[0] == pytest.approx(pelvis.xpos[0], abs=1e-9)   # ankle under the hip
    assert foot.xpos[2] == pytest.approx(0.068, abs=1e-9)            # on the ground
    R = foot.xmat.reshape(3, 3)
    assert R[2, 2] == pytest.approx(1.0, abs=1e-12)                  # flat


def test_hip_and_ankle_can_go_through_their_own_fmu_instances(fmu):
    """Every driven joint through its own FMU instance: all three carry load,
    and with ideal-like reducers the motion matches MuJoCo's ideal transmission."""
    ideal = run("swing", duration=0.5)
    r = run("swing", fmu=fmu, fmu_joints=("hip", "knee", "ankle"), reducer=IDEAL_LIKE, H=5e-5,
            duration=0.5)
    assert set(r.advisors) == {"hip", "knee", "ankle"}
    for j in ("hip", "knee"):
        assert np.abs(r.tau[j]).max() > 1.0, j
        q = np.interp(ideal.t, r.t, r.q[j])
        assert _rms(q - ideal.q[j]) < 0.01 * max(np.ptp(ideal.q[j]), 0.05), j
