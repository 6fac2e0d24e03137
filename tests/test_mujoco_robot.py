"""Reducers on a humanoid nobody here wrote (Gymnasium's humanoid.xml, MIT,
tests/data/gymnasium): hold and sine through the plugin and through native
FMUs, the static windup against the reducer's torsion curve, and the lost
motion where the torque crosses zero."""
import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from reducer_fmu import reducers
from reducer_fmu.mujoco.robot import run_robot
from reducer_fmu.reducers.contract import lost_motion, torsion_angle
from reducer_fmu.units import ARCMIN

HUMANOID = Path(__file__).parent / "data" / "gymnasium" / "humanoid.xml"
KNEES = ("left_knee", "right_knee")
HIPS = tuple(f"{s}_hip_{a}" for s in ("left", "right") for a in "xyz")
JOINTS = KNEES + HIPS
# the stiffness curve alone: no TE harmonics, no mesh-stiffness ripple
CURVE_ONLY = {"te_scale": 0.0, "ripple": 0.0}


def crouched() -> mujoco.MjSpec:
    """The humanoid with its first keyframe bent at knees and hips (its qpos0
    has straight knees, where the gravity torque is nearly 0)."""
    spec = mujoco.MjSpec.from_file(str(HUMANOID))
    m = spec.compile()
    q = m.qpos0.copy()
    for j, v in {"left_knee": -0.9, "right_knee": -0.9, "left_hip_y": -0.45, "right_hip_y": -0.45}.items():
        q[m.jnt_qposadr[m.joint(j).id]] = v
    spec.keys[0].qpos = q
    return spec


@pytest.mark.parametrize("scenario", ["hold", "sine"])
def test_hold_and_sine_through_plugin_and_native_fmus(scenario, native_fmus):
    """Both knees and all six hip joints, 2 s at the model's own timestep
    (3 ms, RK4), the base welded: stable through both hosts, and the two
    agree (hold) or carry the same torques (sine, where backlash impacts
    amplify rounding differences)."""
    plug = run_robot(crouched(), {j: "compact" for j in JOINTS}, fix_base=True, scenario=scenario,
                     duration=2.0)
    fmu = run_robot(crouched(), {j: native_fmus["compact"] for j in JOINTS}, mode="fmu", fix_base=True,
                    scenario=scenario, duration=2.0)
    for r in (plug, fmu):
        assert r.stable and r.timestep == 0.003 and r.t[-1] == pytest.approx(2.0, abs=0.003)
    for j in JOINTS:
        a, b = plug.joints[j].summary(), fmu.joints[j].summary()
        assert a["tau_out_max_Nm"] == pytest.approx(b["tau_out_max_Nm"], rel=0.25)
        assert a["tracking_rms_rad"] == pytest.approx(b["tracking_rms_rad"], rel=0.25)
        if scenario == "hold":
            assert np.max(np.abs(plug.joints[j].q - fmu.joints[j].q)) < 1e-6


def test_static_windup_is_the_torsion_curve_at_the_gravity_torque():
    """Held crouched, each knee's reducer carries the joint's static torque
    (gravity, springs) and twists as the reducer's torsion curve says at that
    torque: TE = theta(-tau), theta from the static equilibrium with the
    input held. At 1 ms the coupled reducers settle to rest."""
    spec = reducers.get("compact")
    r = run_robot(crouched(), {j: "compact" for j in JOINTS}, fix_base=True, scenario="hold", duration=2.0,
                  timestep=1e-3, values=CURVE_ONLY)
    assert r.stable
    for j in KNEES:
        tr = r.joints[j]
        assert tr.tau_out[-1] == pytest.approx(tr.tau_static[-1], rel=1e-4)
        assert abs(tr.tau_static[-1]) > 3.0               # the shank and foot hang off the knee
        theta = torsion_angle(spec, -tr.tau_static[-1], CURVE_ONLY)
        assert tr.te[-1] == pytest.approx(theta, rel=1e-4)
        # more than half the lost motion: the backlash is taken up on one flank
        assert abs(tr.te[-1]) > 0.5 * lost_motion(spec)


def test_a_start_outside_the_range_starts_at_rest_at_the_moved_reference():
    """The humanoid's qpos0 has straight knees, beyond their range: the
    references move to the range's end and so does the start pose, so the
    held knee moves by no more than the reducer's lost motion and its twist
    at the gravity torque (at the straight knee a fraction of a N m) instead
    of falling from outside its range onto the limit."""
    spec = reducers.get("compact")
    r = run_robot(HUMANOID, {j: "compact" for j in KNEES}, fix_base=True, scenario="hold", duration=0.3)
    assert set(KNEES) <= set(r.reference_moved) and r.stable
    m = mujoco.MjModel.from_xml_path(str(HUMANOID))
    for j in KNEES:
        tr = r.joints[j]
        lo, hi = m.jnt_range[m.joint(j).id]
        assert tr.q_ref[0] in (lo, hi) and tr.q[0] == tr.q_ref[0]
        bound = lost_motion(spec) + abs(torsion_angle(spec, np.max(np.abs(tr.tau_static))))
        assert np.max(np.abs(tr.q - tr.q_ref)) < bound


def test_sine_across_zero_torque_shows_the_lost_motion():
    """The hips' torque changes sign over the sine: the TE jumps between the
    flanks by the reducer's lost motion (plus the elastic twist of the
    torque band used, below 1 % of it)."""
    spec = reducers.get("compact")
    lm = lost_motion(spec, CURVE_ONLY)
    r = run_robot(crouched(), {j: "compact" for j in HIPS}, fix_base=True, scenario="sine", duration=2.0,
                  amplitude=0.1, frequency=1.0, values=CURVE_ONLY)
    assert r.stable
    crossed = 0
    for j in HIPS:
        tr = r.joints[j]
        pos, neg = tr.te[tr.tau_out > 0.5], tr.te[tr.tau_out < -0.5]
        if pos.size > 20 and neg.size > 20:
            crossed += 1
            assert abs(np.median(neg) - np.median(pos)) == pytest.approx(lm, rel=0.03)
    assert crossed >= 4


def test_cli_json(tmp_path):
    out = subprocess.run([sys.executable, "-m", "reducer_fmu.cli", "mujoco", str(HUMANOID), "--joint",
                          "left_knee=compact", "--joint", "right_knee=compact", "--fix-base", "--scenario", "sine",
                          "--duration", "0.3", "--json", "--plot", str(tmp_path)],
                         capture_output=True, text=True, check=True)
    s = json.loads(out.stdout)
    assert s["stable"] and s["real_time_factor"] > 0
    for j in KNEES:
        assert {"te_pp_arcmin", "tau_out_max_Nm", "tracking_rms_rad"} <= set(s["joints"][j])
    assert (tmp_path / "robot_sine_plugin.png").exists()


def test_cli_errors():
    def run(*args):
        return subprocess.run([sys.executable, "-m", "reducer_fmu.cli", "mujoco", str(HUMANOID), *args],
                              capture_output=True, text=True)
    p = run("--joint", "elbow=compact", "--duration", "0.1")
    assert p.returncode != 0 and "no joint 'elbow'" in p.stderr
    p = run("--joint", "left_knee=compact", "--duration", "-1")
    assert p.returncode != 0 and "duration" in p.stderr
    p = run("--joint", "left_knee=compact", "--duration", "0.1", "--fmu", "--build-dir", "/nonexistent")
    assert p.returncode != 0 and "reducer-fmu build --native compact" in p.stderr


def test_sweep_of_the_stiffness_scale_as_dask_tasks(tmp_path):
    """The crouched hold at two stiffness scales, one Dask task each: each knee's
    windup is the torsion curve of its scale at its torque, and the elastic
    part (the windup beyond half the lost motion) scales as 1 / stiffness_scale."""
    from reducer_fmu.mujoco.robot import sweep_robot
    spec = reducers.get("compact")
    xml = tmp_path / "crouched.xml"
    xml.write_text(crouched().to_xml())
    sw = sweep_robot(xml, {j: "compact" for j in KNEES}, "stiffness_scale", [0.5, 2.0], workers=2,
                     fix_base=True, scenario="hold", duration=1.0, timestep=1e-3, values=CURVE_ONLY)
    assert sw["values"] == [0.5, 2.0] and all(r["stable"] for r in sw["runs"])
    half_lm = 0.5 * lost_motion(spec, CURVE_ONLY)
    elastic = {}
    for s, r in zip(sw["values"], sw["runs"]):
        for j in KNEES:
            m = r["joints"][j]
            theta = torsion_angle(spec, -m["tau_out_final_Nm"], {**CURVE_ONLY, "stiffness_scale": s})
            assert m["windup_arcmin"] * ARCMIN == pytest.approx(theta, rel=1e-3)
            elastic[s, j] = (abs(m["windup_arcmin"] * ARCMIN) - half_lm) / abs(m["tau_out_final_Nm"])
    for j in KNEES:
        assert elastic[0.5, j] / elastic[2.0, j] == pytest.approx(4.0, rel=0.02)


def test_compare_runs_each_reducer_as_its_own_run_and_plots(tmp_path):
    """--compare: each reducer's record is the one run_robot gives for it
    alone (bit for bit), one figure per joint, and the motor's energy out
    less back is its power's integral."""
    from reducer_fmu.mujoco.robot import compare_plots, compare_robot, compare_summary, motor_power
    kw = dict(fix_base=True, scenario="sine", duration=0.3)
    joints = ["left_knee", "right_knee"]
    res = compare_robot(str(HUMANOID), joints, ["CHA-25A-100", "compact"], **kw)
    assert list(res) == ["CHA-25A-100", "compact"]
    alone = run_robot(str(HUMANOID), {j: "CHA-25A-100" for j in joints}, **kw)
    for j in joints:
        np.testing.assert_array_equal(res["CHA-25A-100"].joints[j].tau_out, alone.joints[j].tau_out)
    s = compare_summary(res)
    r = res["compact"]
    p = motor_power(r, "left_knee")
    m = s["compact"]["joints"]["left_knee"]
    assert m["motor_energy_out_J"] - m["motor_energy_back_J"] == pytest.approx(
        float(np.sum(p * np.diff(r.t, prepend=r.t[0]))), rel=1e-12)
    paths = compare_plots(res, tmp_path, title="humanoid")
    assert [p.name for p in paths] == ["compare_left_knee.png", "compare_right_knee.png"]
    for bad in (["compact"], ["compact", "compact"]):
        with pytest.raises(ValueError, match="compare"):
            compare_robot(str(HUMANOID), joints, bad, **kw)
