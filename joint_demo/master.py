"""Co-simulation master: MuJoCo leg + reducer FMU at a fixed communication step H.

Each communication step (Gauss-Seidel, explicit, one step of coupling delay):
read the knee's q, q_dot from MuJoCo -> the controller computes the motor
torque from the motor-side encoder -> FMU doStep over H with the flange
following the knee (phi_out, w_out) -> write the FMU's tau_out to the knee
motor's ctrl -> mj_step through H. With ``iterative=True`` each step is
repeated from saved FMU and MuJoCo states (fmi2Get/SetFMUstate,
mj_get/setState) with the link's mean speed over the step until tau_out
converges.

Without an FMU (``fmu=None``) the same scenario runs on MuJoCo's own ideal
transmission (knee motor gear = ratio, armature = rotor inertia x ratio^2).
"""
from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from .fmu_io import ReducerFMU
from .leg import Leg, link_inertia, load, squat_pose

SCENARIOS = Path(__file__).with_name("scenarios")
JOINTS = ("hip", "knee", "ankle")


def load_scenario(name_or_path) -> dict:
    p = Path(name_or_path)
    if not p.suffix:
        p = SCENARIOS / f"{name_or_path}.json"
    if not p.exists():
        known = ", ".join(sorted(q.stem for q in SCENARIOS.glob("*.json")))
        raise FileNotFoundError(f"scenario {name_or_path!r} not found; known: {known}")
    sc = json.loads(p.read_text())
    for key in ("name", "duration", "H", "reference", "gains"):
        if key not in sc:
            raise KeyError(f"scenario {p.name} lacks {key!r}")
    return sc


def reference(sc: dict, t: float):
    """Joint references (q, q_dot) and the slide position for the pose."""
    r = sc["reference"]
    kind = r["type"]
    if kind == "squat":
        w = 2 * math.pi / r["period"]

        def pose(tt):
            return squat_pose(r["knee_mid"] - r["knee_amp"] * math.cos(w * tt))
    elif kind == "swing":
        w = 2 * math.pi / r["period"]

        def pose(tt):
            return (r["hip"], r["knee_mid"] + r["knee_amp"] * math.sin(w * tt), r["ankle"], 0.0)
    elif kind == "hold":
        def pose(tt):
            h, k, a, s = squat_pose(r["knee"])
            return h, k, a, s + r.get("drop_height", 0.0)
    else:
        raise ValueError(f"reference type {kind!r}; allowed: squat, swing, hold")
    dt = 1e-5
    p0, p1, p2 = pose(t - dt), pose(t), pose(t + dt)
    q = dict(zip(JOINTS, p1[:3]))
    qd = {j: (p2[i] - p0[i]) / (2 * dt) for i, j in enumerate(JOINTS)}
    return q, qd, p1[3]


@dataclass
class CosimResult:
    scenario: str
    mode: str                 # "fmu" or "ideal"
    H: float
    t: np.ndarray
    q: dict                   # joint -> angle series
    q_ref: dict
    tau_knee: np.ndarray      # torque on the knee joint from its drive [N m]
    tau_motor: np.ndarray     # motor torque [N m]
    te: np.ndarray            # reducer transmission error (0 for ideal) [rad]
    contact: np.ndarray       # reducer contact state (+1/0/-1; 1 for ideal)
    phi_in: np.ndarray        # motor angle [rad]
    wall_s: float
    advisor: dict = field(default_factory=dict)
    iterations: np.ndarray | None = None
    fmu_params: dict = field(default_factory=dict)

    @property
    def knee_error(self):
        return self.q["knee"] - self.q_ref["knee"]

    @property
    def real_time_factor(self):
        return (self.t[-1] - self.t[0]) / self.wall_s if self.wall_s > 0 else math.inf


def advise(k: float, J_motor: float, J_link: float, H: float, limit: float = 1.0) -> dict:
    """Coupling-step advice for the explicit, one-step-delay coupling of the
    reducer spring k between the motor-side inertia J_motor (reflected to the
    output) and the link inertia J_link: w = sqrt(k (1/J_motor + 1/J_link)).

    Warns when w*H > ``limit`` and proposes H = 0.5/w. The limit 1 is measured,
    not assumed: with the default CompactReducer (w = 1575 rad/s) the swing and
    squat scenarios run stable and converge at w*H = 0.76 (H = 5e-4 s, knee
    error against H/16 ~1e-4 rad RMS) and still run at 1.5; stiffer or less
    damped reducers should stay lower or use the iterative mode."""
    w = math.sqrt(k * (1.0 / J_motor + 1.0 / J_link))
    out = {"omega_rad_s": w, "omega_H": w * H, "H": H, "limit": limit,
           "proposed_H": 0.5 / w, "ok": w * H <= limit}
    if not out["ok"]:
        out["warning"] = (f"coupling step H = {H:g} s gives w*H = {w * H:.2f} > {limit} for the "
                          f"reducer mode at {w / (2 * math.pi):.0f} Hz; use H <= {0.5 / w:.3g} s "
                          "or the iterative mode")
    return out


def _pd(sc, leg, data, q_ref, qd_ref, joint, q_meas, qd_meas, support: bool):
    kp, kd = sc["gains"][joint]
    tau = kp * (q_ref[joint] - q_meas) + kd * (qd_ref[joint] - qd_meas)
    if sc.get("gravity_compensation", True):
        i = leg.dadr[joint]
        tau += data.qfrc_bias[i]
        if support and joint == "knee":
            # foot on the ground: along the squat manifold the knee also carries
            # the pelvis weight, d(slide)/d(knee) x the slide's bias force
            k = min(max(q_meas, 1e-3), 2.3)
            ds = (squat_pose(k + 1e-5)[3] - squat_pose(k - 1e-5)[3]) / 2e-5
            tau += data.qfrc_bias[leg.dadr["slide"]] * ds
    return tau


def _foot_contact(leg: Leg, data) -> bool:
    return data.ncon > 0


def run(scenario, *, fmu=None, H: float | None = None, reducer: dict | None = None,
        iterative: bool = False, iter_tol: float = 1e-6, max_iter: int = 20,
        duration: float | None = None, progress: bool = False, ratio: float | None = None,
        J_in: float | None = None, J_out: float | None = None) -> CosimResult:
    """Run a scenario (name, path or dict) with the knee through ``fmu`` (path)
    or, with ``fmu=None``, through MuJoCo's ideal transmission."""
    sc = load_scenario(scenario) if not isinstance(scenario, dict) else scenario
    H = float(H if H is not None else sc["H"])
    T = float(duration if duration is not None else sc["duration"])
    if not (H > 0 and math.isfinite(H)):
        raise ValueError(f"H = {H!r} must be a finite number > 0")
    overrides = dict(sc.get("reducer", {}))
    overrides.update(reducer or {})
    n_sub = max(1, int(math.ceil(H / 5e-4 - 1e-9)))
    q0, qd0, slide0 = reference(sc, 0.0)

    inst = None
    if fmu is not None:
        inst = ReducerFMU(fmu, params=overrides, phi_out0=q0["knee"], w_out0=qd0["knee"])
        p = inst.params
        ratio = p["ratio"]
        J_in, J_out = p.get("J_in", 4.96e-5), p.get("J_out", 0.0)
        leg = load(knee="fmu", ratio=ratio, J_in=J_in, J_out=J_out, timestep=H / n_sub)
    else:
        ratio = 25.0 if ratio is None else ratio
        J_in = 0.0251 / 22.5 ** 2 if J_in is None else J_in
        J_out = 144.21e-6 if J_out is None else J_out
        leg = load(knee="ideal", ratio=ratio, J_in=J_in, J_out=J_out, timestep=H / n_sub)
    m = leg.model
    d = leg.new_data()
    for j in JOINTS:
        d.qpos[leg.qadr[j]] = q0[j]
        d.qvel[leg.dadr[j]] = qd0[j]
    d.qpos[leg.qadr["slide"]] = slide0
    lock = sc.get("pelvis_lock")
    eq = m.equality("pelvis_lock").id
    if lock is not None:
        m.eq_data[eq, 0] = lock
        d.eq_active[eq] = 1
        d.qpos[leg.qadr["slide"]] = lock
    mujoco.mj_forward(m, d)

    advice = {}
    if inst is not None:
        k = inst.params.get("K1", math.nan)
        if not math.isfinite(k):
            k = inst.outputs().get("k_mesh", math.nan)
        advice = advise(k, J_in * ratio ** 2, link_inertia(leg, d) + J_out, H)
        if not advice["ok"]:
            print(f"warning: {advice['warning']}", file=sys.stderr)

    n = int(round(T / H))
    rec = {k: np.zeros(n + 1) for k in ("t", "tau_knee", "tau_motor", "te", "contact", "phi_in")}
    qs = {j: np.zeros(n + 1) for j in JOINTS}
    qr = {j: np.zeros(n + 1) for j in JOINTS}
    iters = np.zeros(n + 1, dtype=int) if iterative else None
    out = inst.outputs() if inst is not None else None
    mj_state = np.zeros(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)) if iterative else None
    t_wall = time.perf_counter()

    def record(k, t, q_ref, tau_knee, tau_motor, te, contact, phi_in):
        rec["t"][k] = t
        for j in JOINTS:
            qs[j][k] = d.qpos[leg.qadr[j]]
            qr[j][k] = q_ref[j]
        rec["tau_knee"][k], rec["tau_motor"][k], rec["te"][k] = tau_knee, tau_motor, te
        rec["contact"][k], rec["phi_in"][k] = contact, phi_in

    q_ref, qd_ref, _ = reference(sc, 0.0)
    if inst is not None:
        record(0, 0.0, q_ref, out["tau_out"], 0.0, out["te"], out.get("contact", 1), out["phi_in"])
    else:
        record(0, 0.0, q_ref, 0.0, 0.0, 0.0, 1, ratio * d.qpos[leg.qadr["knee"]])
    try:
        _loop(sc, leg, m, d, inst, n, H, n_sub, ratio, iterative, iter_tol, max_iter, mj_state,
              record, iters, progress, advice, out)
    finally:
        if inst is not None:
            params = inst.params
            inst.close()
        else:
            params = {}
    wall = time.perf_counter() - t_wall
    if progress:
        sys.stderr.write("\r" + " " * 40 + "\r")
    return CosimResult(sc["name"], "fmu" if inst is not None else "ideal", H, rec["t"], qs, qr,
                       rec["tau_knee"], rec["tau_motor"], rec["te"], rec["contact"].astype(int),
                       rec["phi_in"], wall, advice, iters, params)


def _loop(sc, leg, m, d, inst, n, H, n_sub, ratio, iterative, iter_tol, max_iter, mj_state,
          record, iters, progress, advice, out):
    i_k = leg.act["knee"]
    last_print = time.perf_counter()
    for k in range(n):
        t = k * H
        q_ref, qd_ref, _ = reference(sc, t)
        support = _foot_contact(leg, d)
        for j in ("hip", "ankle"):
            tau = _pd(sc, leg, d, q_ref, qd_ref, j, d.qpos[leg.qadr[j]], d.qvel[leg.dadr[j]], support)
            d.ctrl[leg.act[j]] = tau / leg.gear[j]
        q_k, qd_k = d.qpos[leg.qadr["knee"]], d.qvel[leg.dadr["knee"]]
        # open loop from t_open on: a constant motor torque instead of the knee PD
        fixed_motor = sc.get("knee_motor_torque") if t >= sc.get("knee_open_loop_from", 0.0) else None
        if inst is None:
            tau_j = _pd(sc, leg, d, q_ref, qd_ref, "knee", q_k, qd_k, support)
            tau_m = tau_j / ratio if fixed_motor is None else fixed_motor
            d.ctrl[i_k] = tau_m
            for _ in range(n_sub):
                mujoco.mj_step(m, d)
            record(k + 1, t + H, q_ref, tau_m * ratio, tau_m, 0.0, 1, ratio * d.qpos[leg.qadr["knee"]])
        else:
            # PD on the motor-side encoder, through the ratio
            tau_j = _pd(sc, leg, d, q_ref, qd_ref, "knee", out["phi_in"] / ratio, out["w_in"] / ratio,
                        support)
            tau_m = tau_j / ratio if fixed_motor is None else fixed_motor
            if not iterative:
                out = inst.step(t, H, tau_m, q_k, qd_k)
                d.ctrl[i_k] = out["tau_out"]
                for _ in range(n_sub):
                    mujoco.mj_step(m, d)
            else:
                fs = inst.get_state()
                mujoco.mj_getState(m, d, mj_state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
                w_est, tau_prev, it = qd_k, None, 0
                while True:
                    it += 1
                    out = inst.step(t, H, tau_m, q_k, w_est)
                    d.ctrl[i_k] = out["tau_out"]
                    for _ in range(n_sub):
                        mujoco.mj_step(m, d)
                    w_new = (d.qpos[leg.qadr["knee"]] - q_k) / H
                    done = tau_prev is not None and abs(out["tau_out"] - tau_prev) <= \
                        iter_tol * (1.0 + abs(out["tau_out"]))
                    if done or it >= max_iter:
                        break
                    tau_prev = out["tau_out"]
                    w_est = w_new
                    inst.set_state(fs)
                    mujoco.mj_setState(m, d, mj_state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
                inst.free_state(fs)
                iters[k + 1] = it
            record(k + 1, t + H, q_ref, out["tau_out"], tau_m, out["te"], out.get("contact", 1),
                   out["phi_in"])
        if not np.isfinite(d.qpos).all():
            raise RuntimeError(f"MuJoCo state diverged at t = {t:.4g} s (H = {H:g} s; "
                               f"{advice.get('warning', '')})")
        if progress and time.perf_counter() - last_print > 1.0:
            last_print = time.perf_counter()
            sys.stderr.write(f"\r{sc['name']} {'fmu' if inst else 'ideal'} {100 * (k + 1) / n:5.1f}%")
            sys.stderr.flush()
