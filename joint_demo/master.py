"""Co-simulation master: MuJoCo leg + reducer FMU at a fixed communication step H.

Each communication step (Gauss-Seidel, FMU first): read the knee's q, q_dot
from MuJoCo -> the controller computes the motor torque from the motor-side
encoder -> FMU doStep over H -> write the FMU's tau_out to the knee motor's
ctrl -> mj_step through H. Two couplings (``coupling=``):

- ``"interface"`` (default): the FMU runs in load_mode 2. It holds the link's
  inertia J_link as the joint sees it (from MuJoCo's joint-space inertia at
  the start pose), starts each step at the link's q, q_dot and moves the link
  under its own reducer torque plus ``tau_link``, the rest of the link's
  torque, estimated from the last step as J_link (q_dot_new - q_dot_old) / H
  - tau_out. It returns the step's mean torque, which MuJoCo then applies over
  the same step. The stiff reducer mode (input side against the link) is
  integrated inside the FMU, so H no longer has to resolve it: the knee
  armature in MuJoCo is zero, all reducer inertia is in the FMU.
- ``"motion"``: the FMU's flange follows the link's q, q_dot (load_mode 0)
  and returns the instantaneous torque; explicit, stable only for
  w*H <~ 1 with w the reducer mode (``advise``). The output member's inertia
  is the knee armature.

With ``iterative=True`` each step is repeated from saved FMU and MuJoCo
states (fmi2Get/SetFMUstate, mj_get/setState) with the link's mean speed over
the step until tau_out converges.

Without an FMU (``fmu=None``) the same scenario runs on MuJoCo's own ideal
transmission (knee motor gear = ratio, armature = the reducer's reflected
inertia at the output).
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

from .fmu_io import FMI2_WARNING, ReducerFMU
from .leg import DEFAULT_ARMATURE, DEFAULT_RATIO, Leg, link_inertia, load, squat_pose, squat_slide_rate

SCENARIOS = Path(__file__).with_name("scenarios")
JOINTS = ("hip", "knee", "ankle")
COUPLINGS = ("interface", "motion")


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


def reference_pose(sc: dict):
    """The scenario's pose as a function of time: t -> (hip, knee, ankle, slide)."""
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
    return pose


def reference(sc: dict, t: float, pose=None):
    """Joint references (q, q_dot) and the slide position for the pose at
    ``t`` (``pose``: the scenario's :func:`reference_pose`, made once per run)."""
    pose = pose or reference_pose(sc)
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
    advisor: dict = field(default_factory=dict)     # the knee's (or first FMU joint's)
    iterations: np.ndarray | None = None
    fmu_params: dict = field(default_factory=dict)
    fmu_joints: tuple = ()
    tau: dict = field(default_factory=dict)         # joint -> drive torque on the joint
    advisors: dict = field(default_factory=dict)    # joint -> coupling advice
    contract: dict = field(default_factory=dict)    # the FMU's contract figures (FMU runs)

    @property
    def knee_error(self):
        return self.q["knee"] - self.q_ref["knee"]

    @property
    def real_time_factor(self):
        return (self.t[-1] - self.t[0]) / self.wall_s if self.wall_s > 0 else math.inf


def advise(k: float, J_motor: float, J_link: float, H: float, coupling: str = "motion",
           limit: float = 1.0) -> dict:
    """Coupling-step advice for the reducer spring k between the input-side
    inertia J_motor (reflected to the output) and the link inertia J_link
    (output member included): w = sqrt(k (1/J_motor + 1/J_link)).

    Motion coupling (explicit, one step of delay) needs w*H <= ``limit``; it
    proposes H = 0.5/w otherwise. The limit 1 is measured, not assumed: with
    the default CompactReducer (w = 1575 rad/s) the swing and squat scenarios
    run stable and converge at w*H = 0.76 and still run at 1.5. Interface
    coupling integrates that mode inside the FMU: any w*H is ok (the
    convergence tests show its accuracy at the scenarios' H)."""
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling = {coupling!r}; allowed: {', '.join(COUPLINGS)}")
    w = math.sqrt(k * (1.0 / J_motor + 1.0 / J_link))
    ok = coupling == "interface" or w * H <= limit
    out = {"coupling": coupling, "omega_rad_s": w, "omega_H": w * H, "H": H, "limit": limit,
           "proposed_H": H if ok else 0.5 / w, "ok": ok}
    if not ok:
        out["warning"] = (f"motion coupling at H = {H:g} s gives w*H = {w * H:.2f} > {limit} for the "
                          f"reducer mode at {w / (2 * math.pi):.0f} Hz; use H <= {0.5 / w:.3g} s, "
                          "the interface coupling or the iterative mode")
    return out


def advised_H(H: float, advice: dict) -> float:
    """The largest whole fraction of ``H`` the advice accepts."""
    if advice["ok"]:
        return H
    return H / math.ceil(H / advice["proposed_H"])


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
            tau += data.qfrc_bias[leg.dadr["slide"]] * squat_slide_rate(k)
    return tau


def _foot_contact(leg: Leg, data) -> bool:
    return data.ncon > 0


class _Drive:
    """One actuated joint: a reducer FMU instance or MuJoCo's ideal gear."""

    def __init__(self, joint, inst=None, J_link: float = 0.0):
        self.joint = joint
        self.inst = inst
        self.J_link = J_link          # interface coupling: the link inertia inside the FMU
        self.tau_link = 0.0           # interface coupling: estimate of the rest of the link's torque
        self.out = inst.outputs() if inst is not None else None

    def measure_tau_link(self, leg, d, w_start: float, H: float, tau_out: float) -> None:
        """Interface coupling: the rest of the link's torque over the step just
        taken, J_link (w_end - w_start) / H - tau_out, for the next step."""
        self.tau_link = self.J_link * (d.qvel[leg.dadr[self.joint]] - w_start) / H - tau_out


def _posed(leg: Leg, sc: dict, q0, qd0, slide0):
    m = leg.model
    d = leg.new_data()
    for j in JOINTS:
        d.qpos[leg.qadr[j]] = q0[j]
        d.qvel[leg.dadr[j]] = qd0[j]
    d.qpos[leg.qadr["slide"]] = slide0
    lock = sc.get("pelvis_lock")
    if lock is not None:
        eq = m.equality("pelvis_lock").id
        m.eq_data[eq, 0] = lock
        d.eq_active[eq] = 1
        d.qpos[leg.qadr["slide"]] = lock
    mujoco.mj_forward(m, d)
    return d


def link_inertias(scenario, fmu_joints=("knee",)) -> dict:
    """{joint: J_link [kg m^2]}: the link inertia each joint sees at the
    scenario's start pose, what an interface-coupled reducer FMU carries as
    J_load (a native FMU that has it built in is baked with ``reducer-fmu
    build --native MODEL --set J_load=...``)."""
    sc = load_scenario(scenario) if not isinstance(scenario, dict) else scenario
    q0, qd0, slide0 = reference(sc, 0.0)
    probe = load(fmu_joints=tuple(fmu_joints), timestep=float(sc["H"]))
    d = _posed(probe, sc, q0, qd0, slide0)
    return {j: link_inertia(probe, d, j) for j in JOINTS}


def run(scenario, *, fmu=None, H: float | None = None, reducer: dict | None = None,
        fmu_joints=("knee",), coupling: str = "interface", iterative: bool = False,
        iter_tol: float = 1e-6, max_iter: int = 20, duration: float | None = None,
        progress: bool = False, ratio: float = DEFAULT_RATIO,
        armature: float = DEFAULT_ARMATURE) -> CosimResult:
    """Run a scenario (name, path or dict). With ``fmu`` (path to any reducer
    FMU of the contract) each joint in ``fmu_joints`` gets its own instance,
    coupled by ``coupling`` ("interface" or "motion", see the module doc); the
    other joints, and every joint with ``fmu=None``, use MuJoCo's ideal
    transmission with ``ratio`` and ``armature`` [kg m^2], which an FMU run
    takes from the FMU's contract instead."""
    sc = load_scenario(scenario) if not isinstance(scenario, dict) else scenario
    H = float(H if H is not None else sc["H"])
    T = float(duration if duration is not None else sc["duration"])
    if not (H > 0 and math.isfinite(H)):
        raise ValueError(f"H = {H!r} must be a finite number > 0")
    if not (T > 0 and math.isfinite(T)):
        raise ValueError(f"duration = {T!r} must be a finite number > 0")
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling = {coupling!r}; allowed: {', '.join(COUPLINGS)}")
    overrides = dict(sc.get("reducer", {}))
    overrides.update(reducer or {})
    for k in ("load_mode", "J_load", "drive_mode"):
        if k in overrides:
            raise ValueError(f"reducer parameter {k!r} is set by the master (coupling="
                             f"{coupling!r}); choose the coupling instead")
    n_sub = max(1, int(math.ceil(H / 5e-4 - 1e-9)))
    q0, qd0, slide0 = reference(sc, 0.0)
    fmu_joints = tuple(fmu_joints) if fmu is not None else ()

    drives = {}
    try:
        # the link inertia a joint sees does not depend on the armatures elsewhere
        J = link_inertias(sc, fmu_joints)
        for j in JOINTS:
            inst, J_link = None, J[j]
            if j in fmu_joints:
                params = dict(overrides, load_mode=2 if coupling == "interface" else 0)
                if coupling == "interface":
                    params["J_load"] = J_link
                    # the inputs are held over H anyway; the implicit integrators
                    # need not cut it shorter (DOPRI5 keeps its stability limit)
                    params.setdefault("max_step", H)
                inst = ReducerFMU(fmu, params=params, name=f"{j}_reducer", phi_out0=q0[j],
                                  w_out0=qd0[j])
            drives[j] = _Drive(j, inst, J_link)
        contract = drives[fmu_joints[0]].inst.contract() if fmu_joints else None
        if contract is not None:
            ratio = contract["ratio"]
            armature = contract["input_inertia"] + contract["flange_inertia"]
        fmu_armature = contract["flange_inertia"] if coupling == "motion" and contract else 0.0
        leg = load(fmu_joints=fmu_joints, ratio=ratio, armature=armature, fmu_armature=fmu_armature,
                   timestep=H / n_sub)
        d = _posed(leg, sc, q0, qd0, slide0)

        advice = {}
        for j in fmu_joints:
            drv = drives[j]
            a = advise(contract["output_stiffness"], contract["input_inertia"],
                       drv.J_link + contract["flange_inertia"], H, coupling)
            advice[j] = a
            if not a["ok"]:
                print(f"warning: {j}: {a['warning']}", file=sys.stderr)
            # the rest of the link's torque at the start: what accelerates it without a drive
            drv.tau_link = drv.J_link * float(d.qacc[leg.dadr[j]])
        n = int(round(T / H))
        rec = _Recorder(n, leg, d)
        t_wall = time.perf_counter()
        iters = _loop(sc, leg, d, drives, n, H, n_sub, ratio, iterative, iter_tol, max_iter, rec,
                      progress)
        wall = time.perf_counter() - t_wall
        for j in fmu_joints:   # the FMUs' own warnings (e.g. an overload), once each
            for msg in dict.fromkeys(m for st, m in drives[j].inst.log if st == FMI2_WARNING):
                print(f"warning: {j} reducer: {msg}", file=sys.stderr)
    finally:
        for drv in drives.values():
            if drv.inst is not None:
                drv.inst.close()
    if progress:
        sys.stderr.write("\r" + " " * 40 + "\r")
    knee_adv = advice.get("knee") or (next(iter(advice.values())) if advice else {})
    params = drives[fmu_joints[0]].inst.params if fmu_joints else {}
    return CosimResult(sc["name"], "fmu" if "knee" in fmu_joints else "ideal", H, rec.t, rec.q,
                       rec.q_ref, rec.tau["knee"], rec.tau_motor, rec.te, rec.contact.astype(int),
                       rec.phi_in, wall, knee_adv, iters, params, fmu_joints, rec.tau, advice,
                       contract or {})


class _Recorder:
    def __init__(self, n, leg, d):
        self.leg, self.d = leg, d
        self.t = np.zeros(n + 1)
        self.q = {j: np.zeros(n + 1) for j in JOINTS}
        self.q_ref = {j: np.zeros(n + 1) for j in JOINTS}
        self.tau = {j: np.zeros(n + 1) for j in JOINTS}
        self.tau_motor, self.te, self.phi_in = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)
        self.contact = np.ones(n + 1)

    def __call__(self, k, t, q_ref, drives, tau, tau_motor_knee):
        leg, d = self.leg, self.d
        self.t[k] = t
        for j in JOINTS:
            self.q[j][k] = d.qpos[leg.qadr[j]]
            self.q_ref[j][k] = q_ref[j]
            self.tau[j][k] = tau[j]
        knee = drives["knee"]
        self.tau_motor[k] = tau_motor_knee
        if knee.inst is not None:
            self.te[k] = knee.out["te"]
            self.contact[k] = knee.out.get("contact", 1)
            self.phi_in[k] = knee.out["phi_in"]
        else:
            self.phi_in[k] = leg.ratio * d.qpos[leg.qadr["knee"]]


def _loop(sc, leg, d, drives, n, H, n_sub, ratio, iterative, iter_tol, max_iter, rec, progress):
    m = leg.model
    iters = np.zeros(n + 1, dtype=int) if iterative else None
    fmu_drives = [drv for drv in drives.values() if drv.inst is not None]
    mj_state = np.zeros(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)) if iterative else None
    pose = reference_pose(sc)
    q_ref, qd_ref, _ = reference(sc, 0.0, pose)
    tau = {j: (drv.out["tau_out"] if drv.inst is not None else 0.0) for j, drv in drives.items()}
    rec(0, 0.0, q_ref, drives, tau, 0.0)
    last_print = time.perf_counter()
    for k in range(n):
        t = k * H
        q_ref, qd_ref, _ = reference(sc, t, pose)
        support = _foot_contact(leg, d)
        # open loop from t_open on: a constant knee motor torque instead of the knee PD
        fixed_knee = sc.get("knee_motor_torque") if t >= sc.get("knee_open_loop_from", 0.0) else None
        q_link = {j: d.qpos[leg.qadr[j]] for j in JOINTS}
        qd_link = {j: d.qvel[leg.dadr[j]] for j in JOINTS}
        tau_m = {}
        for j, drv in drives.items():
            if drv.inst is not None:   # PD on the motor-side encoder, through the ratio
                enc, enc_d = drv.out["phi_in"] / ratio, drv.out["w_in"] / ratio
            else:
                enc, enc_d = q_link[j], qd_link[j]
            tau_m[j] = _pd(sc, leg, d, q_ref, qd_ref, j, enc, enc_d, support) / ratio
        if fixed_knee is not None:
            tau_m["knee"] = fixed_knee
        for j, drv in drives.items():
            if drv.inst is None:
                d.ctrl[leg.act[j]] = tau_m[j]
                tau[j] = tau_m[j] * ratio
        if not iterative:
            _advance(leg, d, fmu_drives, t, H, n_sub, tau_m, q_link, qd_link, tau)
        else:
            iters[k + 1] = _iterate(leg, d, fmu_drives, t, H, n_sub, tau_m, q_link, qd_link, tau,
                                    mj_state, iter_tol, max_iter)
        for drv in fmu_drives:
            if drv.inst.link_mode:
                drv.measure_tau_link(leg, d, qd_link[drv.joint], H, tau[drv.joint])
        rec(k + 1, t + H, q_ref, drives, tau, tau_m["knee"])
        if not np.isfinite(d.qpos).all():
            raise RuntimeError(f"MuJoCo state diverged at t = {t:.4g} s (H = {H:g} s)")
        if progress and time.perf_counter() - last_print > 1.0:
            last_print = time.perf_counter()
            sys.stderr.write(f"\r{sc['name']} {100 * (k + 1) / n:5.1f}%")
            sys.stderr.flush()
    return iters


def _advance(leg, d, fmu_drives, t, H, n_sub, tau_m, q_link, w_link, tau):
    """One communication step: each FMU over H with its flange following the
    link at speed ``w_link``, its tau_out into the joint's ctrl, then MuJoCo
    through H."""
    for drv in fmu_drives:
        j = drv.joint
        drv.out = drv.inst.step(t, H, tau_m[j], q_link[j], w_link[j], drv.tau_link)
        d.ctrl[leg.act[j]] = tau[j] = drv.out["tau_out"]
    for _ in range(n_sub):
        mujoco.mj_step(leg.model, d)


def _iterate(leg, d, fmu_drives, t, H, n_sub, tau_m, q_link, qd_link, tau, mj_state, tol, max_iter):
    """Repeat one communication step from saved FMU and MuJoCo states until
    every tau_out changes by less than tol * (1 + |tau_out|), feeding each FMU
    what the previous try measured: with motion coupling the link's mean
    speed over the step, with interface coupling the rest of the link's
    torque over it. Returns the number of tries."""
    m = leg.model
    saved = [drv.inst.get_state() for drv in fmu_drives]
    mujoco.mj_getState(m, d, mj_state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    w_est = {drv.joint: qd_link[drv.joint] for drv in fmu_drives}
    prev = None
    it = 0
    while True:
        it += 1
        _advance(leg, d, fmu_drives, t, H, n_sub, tau_m, q_link, w_est, tau)
        now = [drv.out["tau_out"] for drv in fmu_drives]
        done = prev is not None and all(abs(a - b) <= tol * (1.0 + abs(a)) for a, b in zip(now, prev))
        if done or it >= max_iter:
            break
        prev = now
        for drv in fmu_drives:
            j = drv.joint
            if drv.inst.link_mode:
                drv.measure_tau_link(leg, d, qd_link[j], H, tau[j])
            else:
                w_est[j] = (d.qpos[leg.qadr[j]] - q_link[j]) / H
        for drv, st in zip(fmu_drives, saved):
            drv.inst.set_state(st)
        mujoco.mj_setState(m, d, mj_state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    for drv, st in zip(fmu_drives, saved):
        drv.inst.free_state(st)
    return it
