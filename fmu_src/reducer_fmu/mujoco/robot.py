"""Reducers on named joints of any MuJoCo robot, run in two scenarios, through
the actuator plugin or through reducer FMUs (the co-simulation master's
interface coupling at H = MuJoCo's timestep).

Scenarios, about the model's first keyframe (qpos0 without one):

- ``hold``: every hinge and slide joint held at its reference;
- ``sine``: the reducer joints move q0 + amplitude sin(2 pi f t), the others held.

A reference outside a joint's range (e.g. a knee whose qpos0 sits beyond
its limit) is moved to the nearest end of the range, the start pose with it
(the run starts at its references), and the result says so.

Control: a reducer joint's motor torque is tau_joint / ratio with tau_joint
= kp (q_ref - q_enc) + kd (qd_ref - qd_enc) + J qdd_ref + qfrc_bias -
qfrc_spring, q_enc = phi_in / ratio the motor-side encoder (gravity,
Coriolis and the joint springs compensated through the reducer, no integral
action; joint damping and friction left to act); a joint without a reducer gets the
same law on its own angle as an ideal joint torque (qfrc_applied), its motors
unused. Gains: :class:`_Controller`.

With ``servo=True`` the reducer joints' PD runs inside the reducer as the
drive's position loop (the layer's drive_mode 2, sampled at ``servo_rate``
inside each MuJoCo step): the master gives it the motor angle reference
ratio x q_ref and the feedforward (qfrc_bias - qfrc_spring) / ratio at the
step start, its gains the same law's on the motor side (/ ratio^2), limited
by the loop's sampling instead of the timestep; the plugin's control is then
q_ref (MJCF config drive_mode 2, gravcomp 1). Disturbed at light load, a PD
sampled at a robot's timestep (2-5 ms) can fall into hunting across a
lightly damped reducer's backlash; the loop inside the drive does not.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from .. import reducers
from ..progress import Progress
from ..units import ARCMIN
from ..fmu.host import ReducerFMU
from ..fmu.ports import SERVO_RATE
from .attach import Reducer, attach, contract as plugin_contract, drives as plugin_drives
from .joint_drives import FmuDrive, PluginDrive
from .plugin import link_inertia

SCENARIOS = ("hold", "sine")
MODES = ("plugin", "fmu")
KD_SAMPLING = 0.5           # kd H / J_min at most; chosen: a quarter of the sampled-data limit 2
DEFAULT_BANDWIDTH = 30.0     # rad/s; chosen: well below every reducer mode (>= 200 Hz), humanoid-joint range
# MuJoCo replaces a diverged state instead of returning it, and counts a warning
INSTABILITY = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC", "mjWARN_BADCTRL")


@dataclass
class JointTrace:
    """One reducer joint's record, per step k (SI): angle, reference, the
    reducer's torque on the joint (the step's mean), transmission error,
    motor angle, motor torque, and the torque a drive must hold statically
    (qfrc_bias - qfrc_spring on the joint: gravity, Coriolis, joint springs)."""
    q: np.ndarray
    q_ref: np.ndarray
    tau_out: np.ndarray
    te: np.ndarray
    phi_in: np.ndarray
    tau_motor: np.ndarray
    tau_static: np.ndarray
    ratio: float

    def summary(self) -> dict:
        return {"te_pp_arcmin": float(np.ptp(self.te) / ARCMIN),
                "tau_out_max_Nm": float(np.max(np.abs(self.tau_out))),
                "tracking_rms_rad": float(np.sqrt(np.mean((self.q - self.q_ref) ** 2))),
                "windup_arcmin": float(self.te[-1] / ARCMIN),
                "tau_out_final_Nm": float(self.tau_out[-1])}


@dataclass
class RobotResult:
    mode: str
    scenario: str
    timestep: float
    t: np.ndarray
    joints: dict
    wall_s: float
    warnings: dict = field(default_factory=dict)     # MuJoCo instability warnings raised during the run
    failed: list = field(default_factory=list)       # reducer joints whose step failed
    reference_moved: list = field(default_factory=list)   # joints whose start lay outside their range
    gains_limited: list = field(default_factory=list)     # joints whose gains the timestep limited

    @property
    def real_time_factor(self) -> float:
        return (self.t[-1] - self.t[0]) / self.wall_s if self.wall_s > 0 else math.inf

    @property
    def stable(self) -> bool:
        return not self.failed and not any(self.warnings.values())

    def summary(self) -> dict:
        return {"mode": self.mode, "scenario": self.scenario, "timestep": self.timestep,
                "duration": float(self.t[-1] - self.t[0]), "real_time_factor": self.real_time_factor,
                "stable": self.stable, "warnings": self.warnings, "failed": self.failed,
                "reference_moved_into_range": self.reference_moved, "gains_limited_by_timestep": self.gains_limited,
                "joints": {j: tr.summary() for j, tr in self.joints.items()}}


def robot_spec(xml, *, fix_base: bool = False) -> mujoco.MjSpec:
    """The robot's spec; ``fix_base``: every free joint removed (its body
    welded to the world where the model puts it), keyframes shortened to match."""
    spec = xml if isinstance(xml, mujoco.MjSpec) else mujoco.MjSpec.from_file(str(xml))
    if not fix_base:
        return spec
    free = [j for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_FREE]
    if not free:
        raise ValueError("--fix-base: the model has no free joint")
    m = spec.compile()
    cut_q = [range(m.jnt_qposadr[m.joint(j.name).id], m.jnt_qposadr[m.joint(j.name).id] + 7)
             for j in free] if all(j.name for j in free) else None
    if cut_q is None:
        raise ValueError("--fix-base: a free joint without a name cannot be located in the keyframes")
    cut_v = [range(m.jnt_dofadr[m.joint(j.name).id], m.jnt_dofadr[m.joint(j.name).id] + 6) for j in free]
    qi = [i for r in cut_q for i in r]
    vi = [i for r in cut_v for i in r]
    keys = [(key, np.asarray(key.qpos), np.asarray(key.qvel)) for key in spec.keys]
    for key in spec.keys:          # the joint's delete checks the keyframes against the shortened model
        key.qpos, key.qvel = [], []
    for j in free:
        spec.delete(j)
    for key, qpos, qvel in keys:
        if qpos.size:
            key.qpos = np.delete(qpos, qi)
        if qvel.size:
            key.qvel = np.delete(qvel, vi)
    return spec


def _fmu_joints(spec, joints) -> None:
    """FMU mode: each reducer joint's first motor becomes a gear-1 motor whose
    control is the FMU's tau_out, other motors on it removed, armature 0."""
    for joint in joints:
        j = spec.joint(joint)
        if j is None:
            raise KeyError(f"the model has no joint {joint!r}")
        motors = [a for a in spec.actuators if a.trntype == mujoco.mjtTrn.mjTRN_JOINT and a.target == joint]
        for a in motors[1:]:
            spec.delete(a)
        a = motors[0] if motors else spec.add_actuator(name=f"{joint}_reducer", target=joint)
        a.set_to_motor()
        a.gear = [1.0, 0, 0, 0, 0, 0]
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
        j.armature = 0.0


def _fmu_path(value: str, build_dir: Path) -> Path:
    p = Path(value)
    if p.suffix == ".fmu":
        return p
    p = build_dir / "native" / f"{reducers.get(value).fmu_name}.fmu"
    if not p.exists():
        raise FileNotFoundError(f"{p} not found: build it with `reducer-fmu build --native {value}` or give "
                                "the FMU's path")
    return p


class _Controller:
    """The joints' PD laws with gravity compensation and, for the sine, the
    reference's inertia feedforward; gains critically damped at the bandwidth
    w (kp = J w^2, kd = 2 J w, J the joint's diagonal inertia plus the
    reducer's reflected inertia) unless the sampling limits them: the law is
    held over a timestep H, so kd <= 0.5 J_min / H with J_min the smallest
    inertia it can act on alone: a reducer's reflected input inertia (the
    motor side moves alone when the backlash is open) or, for a joint without
    reducer, its apparent inertia 1 / (M^-1)_ii (the other joints free);
    then kd = 0.5 J_min / H and kp = kd^2 / (4 J)."""

    def __init__(self, m, d, names, drive_inertia, extra_inertia, bandwidth, H, sampling=None):
        """``sampling``: {joint: the law's sample period} where it is not H."""
        self.dof, self.gain, self.J, self.limited = {}, {}, {}, []
        sampling = sampling or {}
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        apparent = 1.0 / np.diag(np.linalg.inv(M))
        for n in names:
            dof = int(m.jnt_dofadr[m.joint(n).id])
            J = M[dof, dof] + extra_inertia.get(n, 0.0)
            kd, kd_max = 2.0 * J * bandwidth, KD_SAMPLING * drive_inertia.get(n, apparent[dof]) / sampling.get(n, H)
            if kd > kd_max:
                kd = kd_max
                self.limited.append(n)
            self.dof[n], self.J[n] = dof, J
            self.gain[n] = (kd * kd / (4.0 * J), kd)

    def torque(self, n, q_ref, qd_ref, qdd_ref, q, qd, bias) -> float:
        kp, kd = self.gain[n]
        return kp * (q_ref - q) + kd * (qd_ref - qd) + self.J[n] * qdd_ref + bias[self.dof[n]]


def _check_args(mode, scenario, duration, bandwidth, amplitude, frequency, joints) -> None:
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r}; allowed: {', '.join(MODES)}")
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario = {scenario!r}; allowed: {', '.join(SCENARIOS)}")
    for name, x, lo in (("duration", duration, "> 0"), ("bandwidth", bandwidth, "> 0"),
                        ("amplitude", amplitude, ">= 0"), ("frequency", frequency, ">= 0")):
        if not (math.isfinite(x) and (x > 0 if lo == "> 0" else x >= 0)):
            raise ValueError(f"{name} = {x!r}; allowed: a finite number {lo}")
    if not joints and mode == "fmu":
        raise ValueError("no joint given a reducer FMU (--joint JOINT=FMU)")


def _compile(spec, joints, mode, values, build_dir, servo=None):
    """(model, joints, plugin drives, plugin contracts, FMU paths) of the run:
    the plugin attached (joints empty: the model's own plugin actuators), or
    the joints' motors made gear-1 motors for FMUs. ``servo``: {joint: the
    plugin's servo config} (drive_mode 2)."""
    if mode == "plugin":
        servo = servo or {}
        m = attach(spec, {j: Reducer(v.model, {**values, **v.set, **servo.get(j, {})}) if isinstance(v, Reducer)
                          else Reducer(str(v), {**values, **servo.get(j, {})}) for j, v in joints.items()})
        found = plugin_drives(m)
        if not joints:
            joints = {j: drv.model_file for j, drv in found.items()}
            if not joints:
                raise ValueError("no joint given a reducer (--joint JOINT=MODEL) and the model has no "
                                 "reducer_fmu.reducer actuator")
        return m, joints, found, {j: plugin_contract(found[j].model_file) for j in joints}, {}
    _fmu_joints(spec, joints)
    return spec.compile(), joints, {}, {}, {j: _fmu_path(str(v), build_dir) for j, v in joints.items()}


def _started(xml, fix_base, timestep, joints, mode, values, build_dir, servo=None):
    """(model, data at its first keyframe or qpos0, moved into the joints'
    ranges, after mj_forward, joints, plugin drives, contracts, FMU paths,
    references (_references)): the robot ``xml`` with the reducers attached
    (_compile)."""
    spec = robot_spec(xml, fix_base=fix_base)
    if timestep is not None:
        spec.option.timestep = float(timestep)
    m, joints, found, contracts, paths = _compile(spec, joints, mode, values, Path(build_dir), servo)
    d = mujoco.MjData(m)
    if m.nkey:
        mujoco.mj_resetDataKeyframe(m, d, 0)
    refs = _references(m, d)
    mujoco.mj_forward(m, d)
    return m, d, joints, found, contracts, paths, refs


def _controller(m, d, held, contracts, bandwidth, servo_rate=None):
    """The PD law of the joints ``held`` (_Controller), each reducer joint's
    inertias from its contract; sampled at the timestep, or with
    ``servo_rate`` [Hz] the reducer joints at the drive loop's period."""
    extra = {j: c["input_inertia"] + c["flange_inertia"] for j, c in contracts.items()}
    sampling = {j: 1.0 / servo_rate for j in contracts} if servo_rate else None
    return _Controller(m, d, held, {j: c["input_inertia"] for j, c in contracts.items()}, extra, bandwidth,
                       float(m.opt.timestep), sampling)


def _references(m, d):
    """(hinge and slide joints, their references: the pose in d, moved into
    the joint's range where it lies outside; the joints so moved). The pose
    in d moves with them: the run starts at its references, not
    against a limit that MuJoCo's constraint would first push it back from."""
    held = [m.joint(i).name for i in range(m.njnt)
            if int(m.jnt_type[i]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))]
    q0, moved = {}, []
    for n in held:
        jid = m.joint(n).id
        q = float(d.qpos[m.jnt_qposadr[jid]])
        if m.jnt_limited[jid]:
            lo, hi = map(float, m.jnt_range[jid])
            if not lo <= q <= hi:
                q = min(max(q, lo), hi)
                d.qpos[m.jnt_qposadr[jid]] = q
                moved.append(n)
        q0[n] = q
    return held, q0, moved


def run_robot(xml, joints: dict, *, mode: str = "plugin", fix_base: bool = False, scenario: str = "hold",
              amplitude: float = 0.1, frequency: float = 1.0, duration: float = 2.0,
              timestep: float | None = None, bandwidth: float = DEFAULT_BANDWIDTH, values: dict | None = None,
              servo: bool = False, servo_rate: float = SERVO_RATE, build_dir=Path("build"),
              progress: bool = False) -> RobotResult:
    """Run ``scenario`` on the robot ``xml`` (path or MjSpec) with a reducer on
    each joint of ``joints`` ({joint: reducer name, plugin model file or, with
    mode="fmu", an FMU path}; empty with the plugin: the model's own plugin
    actuators); ``values``: parameters for every reducer attached here
    (Reducer.set; with FMUs start values of their tunables); ``servo``: the
    reducer joints' PD as the drive's position loop at ``servo_rate`` [Hz]
    (module docstring)."""
    _check_args(mode, scenario, duration, bandwidth, amplitude, frequency, joints)
    if servo and not (math.isfinite(servo_rate) and servo_rate > 0):
        raise ValueError(f"servo_rate = {servo_rate!r}; allowed: a finite number > 0 [Hz]")
    values = dict(values or {})
    if servo and ({"drive_mode", "kp_servo", "kd_servo", "servo_rate", "gravcomp"} & set(values)):
        raise ValueError("with servo the run sets drive_mode, kp_servo, kd_servo, servo_rate and gravcomp")
    if servo and not joints:
        raise ValueError("servo needs the reducer joints named (--joint JOINT=MODEL); a model's own plugin "
                         "actuators take drive_mode 2 and their gains in their MJCF config")
    servo_cfg = _servo_config(xml, fix_base, timestep, joints, mode, values, build_dir, bandwidth, servo_rate) \
        if servo else None        # before robot_spec, which changes a given MjSpec
    m, d, joints, found, contracts, paths, (held, q0, moved) = _started(
        xml, fix_base, timestep, joints, mode, values, build_dir, servo_cfg if mode == "plugin" else None)
    H = float(m.opt.timestep)
    qadr = {n: int(m.jnt_qposadr[m.joint(n).id]) for n in held}
    dadr = {n: int(m.jnt_dofadr[m.joint(n).id]) for n in held}

    fmus, drive = {}, {}
    try:
        if mode == "fmu":
            for j in joints:
                J = link_inertia(m, d, dadr[j])       # as the plugin takes it
                params = dict(values, load_mode=2, J_load=J, **(servo_cfg[j] if servo else {}))
                params.pop("gravcomp", None)      # the master gives the feedforward
                params.setdefault("max_step", H)
                fmus[j] = ReducerFMU(paths[j], params=params, name=f"{j}_reducer", phi_out0=float(d.qpos[qadr[j]]),
                                     w_out0=float(d.qvel[dadr[j]]))
                contracts[j] = fmus[j].contract()
                drive[j] = FmuDrive(fmus[j], J, dadr[j])
                drive[j].start(d)
        else:
            for j in joints:
                drive[j] = PluginDrive(m, found[j])
                drive[j].read(d)
        ratios = {j: contracts[j]["ratio"] for j in joints}
        ctl = _controller(m, d, held, contracts, bandwidth, servo_rate if servo else None)
        n = int(round(duration / H))
        rec = {j: np.zeros((7, n + 1)) for j in joints}
        act = {j: _motor(m, j) for j in joints} if mode == "fmu" else {}
        out = {j: drive[j].out for j in joints}
        w = 2 * math.pi * frequency
        others = [n_ for n_ in held if n_ not in joints]
        warned = {k: d.warning[getattr(mujoco.mjtWarning, k)].number for k in INSTABILITY}
        failed = []
        bar = Progress(n, f"{scenario} ({mode})", after=1.0) if progress else None
        for j in joints:
            rec[j][:, 0] = (d.qpos[qadr[j]], q0[j], 0.0, out[j]["te"], out[j]["phi_in"], 0.0,
                            d.qfrc_bias[dadr[j]] - d.qfrc_spring[dadr[j]])
        t_wall = time.perf_counter()
        for k in range(n):
            t = k * H
            bias = (d.qfrc_bias - d.qfrc_spring).tolist()   # what holds each joint statically
            ff = bias
            if servo and mode == "fmu":     # the feedforward at the step start's state, as the plugin takes it
                mujoco.mj_forward(m, d)
                ff = (d.qfrc_bias - d.qfrc_spring).tolist()
            s = math.sin(w * t) if scenario == "sine" else 0.0
            c = w * math.cos(w * t) if scenario == "sine" else 0.0
            a = -w * w * s
            tau_m = {}      # per reducer: its motor torque; with servo the plugin's q_ref or an FMU's feedforward
            for j in joints:
                r = ratios[j]
                if servo:       # the loop inside the drive: its reference (and an FMU's feedforward)
                    q_ref = q0[j] + amplitude * s
                    if mode == "fmu":
                        fmus[j].set_inputs(phi_in_ref=r * q_ref, w_in_ref=0.0)
                        tau_m[j] = ff[dadr[j]] / r
                    else:
                        tau_m[j] = q_ref
                    continue
                tau = ctl.torque(j, q0[j] + amplitude * s, amplitude * c, amplitude * a, out[j]["phi_in"] / r,
                                 out[j]["w_in"] / r, bias)
                tau_m[j] = tau / r
            for n_ in others:
                d.qfrc_applied[dadr[n_]] = ctl.torque(n_, q0[n_], 0.0, 0.0, d.qpos[qadr[n_]], d.qvel[dadr[n_]],
                                                      bias)
            w_start = {j: float(d.qvel[dadr[j]]) for j in joints}
            if mode == "plugin":
                for j in joints:
                    drive[j].command(d, tau_m[j])
                mujoco.mj_step(m, d)
                for j in joints:
                    out[j] = drive[j].read(d)
                    if out[j]["status"] == 2 and j not in failed:
                        failed.append(j)
            else:
                for j in joints:    # on MuJoCo's clock, as the plugin: its communication points bit for bit
                    out[j] = drive[j].step(d.time, H, tau_m[j], d.qpos[qadr[j]], w_start[j])
                    d.ctrl[act[j]] = out[j]["tau_out"]
                mujoco.mj_step(m, d)
                for j in joints:
                    drive[j].measure(d.qvel[dadr[j]], w_start[j], H)
            for j in joints:
                o = out[j]
                rec[j][:, k + 1] = (d.qpos[qadr[j]], q0[j] + amplitude * s, o["tau_out"], o["te"], o["phi_in"],
                                    o["tau_motor"] if servo else tau_m[j],
                                    d.qfrc_bias[dadr[j]] - d.qfrc_spring[dadr[j]])
            if bar:
                bar(k + 1)
            if failed or any(d.warning[getattr(mujoco.mjtWarning, x)].number > warned[x] for x in INSTABILITY):
                n = k + 1           # MuJoCo has reset the state or a reducer failed: the run ends here
                rec = {j: r[:, :n + 1] for j, r in rec.items()}
                print(f"error: the run became unstable at t = {(k + 1) * H:.6g} s; stopped", file=sys.stderr)
                break
        wall = time.perf_counter() - t_wall
        if bar:
            bar.close()
    finally:
        for f in fmus.values():
            f.close()
    warnings = {k: d.warning[getattr(mujoco.mjtWarning, k)].number - warned[k] for k in INSTABILITY}
    tt = H * np.arange(n + 1)
    traces = {j: JointTrace(*rec[j], ratio=ratios[j]) for j in joints}
    return RobotResult(mode, scenario, H, tt, traces, wall, warnings, failed, moved, ctl.limited)


def _servo_config(xml, fix_base, timestep, joints, mode, values, build_dir, bandwidth, servo_rate) -> dict:
    """{joint: drive_mode 2 settings}: the PD law's gains (_Controller, at the
    loop's sample period) on the motor side, from the robot with the reducers
    attached as torque drives (their inertias and ratios)."""
    m, d, joints, _, contracts, paths, (held, _, _) = _started(
        xml.copy() if isinstance(xml, mujoco.MjSpec) else xml, fix_base, timestep, joints, mode, values, build_dir)
    for j in paths:       # FMU mode: the contracts as the run's FMUs give them
        J = link_inertia(m, d, int(m.jnt_dofadr[m.joint(j).id]))
        f = ReducerFMU(paths[j], params=dict(values, load_mode=2, J_load=J), name=f"{j}_probe")
        try:
            contracts[j] = f.contract()
        finally:
            f.close()
    ctl = _controller(m, d, held, contracts, bandwidth, servo_rate)
    out = {}
    for j in joints:
        kp, kd = ctl.gain[j]
        r2 = contracts[j]["ratio"] ** 2
        out[j] = {"drive_mode": 2, "kp_servo": kp / r2, "kd_servo": kd / r2, "servo_rate": float(servo_rate),
                  "gravcomp": 1}
    return out


def _motor(m, joint) -> int:
    """The actuator on ``joint`` (FMU mode: the one _fmu_joints left)."""
    jid = m.joint(joint).id
    return next(a for a in range(m.nu)
                if int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT) and m.actuator_trnid[a, 0] == jid)


def robot_plots(res: RobotResult, out_dir, *, title: str) -> list:
    """Per reducer joint: angle and reference, the reducer torque, TE against
    time and TE against torque (the lost motion shows where the torque
    crosses zero). Returns the written paths."""
    from ..analysis.plots import pyplot
    plt = pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = list(res.joints)
    fig, ax = plt.subplots(len(names), 3, figsize=(13, 2.6 * len(names) + 0.6), squeeze=False)
    for i, j in enumerate(names):
        tr = res.joints[j]
        ax[i, 0].plot(res.t, tr.q, label="q")
        ax[i, 0].plot(res.t, tr.q_ref, "--", label="reference")
        ax[i, 0].set_ylabel(f"{j}\nangle [rad]")
        ax[i, 1].plot(res.t, tr.tau_out)
        ax[i, 1].set_ylabel("reducer torque [N m]")
        ax[i, 2].plot(tr.tau_out, tr.te / ARCMIN, lw=0.8)
        ax[i, 2].set_ylabel("TE [arcmin]")
        ax[i, 0].legend(loc="best", fontsize=7)
    ax[-1, 0].set_xlabel("t [s]")
    ax[-1, 1].set_xlabel("t [s]")
    ax[-1, 2].set_xlabel("reducer torque [N m]")
    fig.suptitle(f"{title}: {res.scenario} through the {res.mode}, {res.real_time_factor:.1f}x real time"
                 f"{'' if res.stable else ', UNSTABLE'}")
    fig.tight_layout()
    path = out_dir / f"robot_{res.scenario}_{res.mode}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


def print_summary(res: RobotResult, file=sys.stdout) -> None:
    s = res.summary()
    print(f"{s['scenario']} through the {s['mode']}: {s['duration']:g} s at timestep {s['timestep']:g} s, "
          f"{s['real_time_factor']:.1f}x real time, {'stable' if s['stable'] else 'UNSTABLE'}", file=file)
    if not s["stable"]:
        print(f"  MuJoCo warnings {s['warnings']}; failed reducers {s['failed']}", file=file)
    if res.reference_moved:
        print(f"  references moved into the joint range: {', '.join(res.reference_moved)}", file=file)
    if res.gains_limited:
        print(f"  gains limited by their sampling, the timestep or the servo rate (below the bandwidth): "
              f"{', '.join(res.gains_limited)}", file=file)
    print(f"  {'joint':<18}{'TE p-p':>10}{'windup':>10}{'|tau| max':>11}{'tracking':>11}", file=file)
    print(f"  {'':<18}{'[arcmin]':>10}{'[arcmin]':>10}{'[N m]':>11}{'rms [rad]':>11}", file=file)
    for j, v in s["joints"].items():
        print(f"  {j:<18}{v['te_pp_arcmin']:>10.3f}{v['windup_arcmin']:>10.3f}{v['tau_out_max_Nm']:>11.3f}"
              f"{v['tracking_rms_rad']:>11.2e}", file=file)


def _sweep_task(xml, joints, name, value, kw) -> dict:
    values = dict(kw.pop("values", None) or {})
    values[name] = value
    return run_robot(xml, joints, values=values, **kw).summary()


def sweep_robot(xml, joints: dict, name: str, points, *, scheduler: str | None = None,
                workers: int | None = None, progress: bool = False, **run_kw) -> dict:
    """:func:`run_robot` at each value in ``points`` of the reducers'
    parameter ``name`` (e.g. a study scale; ``run_kw["values"]``, the other
    parameters, stay), one Dask task per value on an embedded LocalCluster
    (``workers`` processes) or the cluster at ``scheduler``. ``xml`` is a
    path (tasks get the file, not a spec). Returns {"name", "values",
    "runs": [summary per value]}."""
    from ..analysis.tasks import dask_client
    points = [float(v) for v in points]
    if not points:
        raise ValueError(f"no values to sweep {name} over")
    if isinstance(xml, mujoco.MjSpec):
        raise TypeError("sweep_robot takes the MJCF's path (a spec cannot be sent to the tasks)")
    xml = str(Path(xml).resolve())
    kw = dict(run_kw, progress=False)
    with dask_client(scheduler, workers) as client:
        futures = [client.submit(_sweep_task, xml, dict(joints), name, v, dict(kw), pure=False)
                   for v in points]
        bar = Progress(len(futures), f"sweep {name}", after=1.0) if progress else None
        from dask.distributed import as_completed
        for k, _ in enumerate(as_completed(futures), 1):
            if bar:
                bar(k)
        if bar:
            bar.close()
        runs = client.gather(futures)
    return {"name": name, "values": points, "runs": runs}


def sweep_plots(sweep: dict, out_dir, *, title: str) -> list:
    """Per reducer joint, TE p-p, peak reducer torque and tracking RMS against
    the swept value (unstable runs marked x). Returns the written paths."""
    from ..analysis.plots import pyplot
    plt = pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    x = np.array(sweep["values"])
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    keys = (("te_pp_arcmin", "TE p-p [arcmin]"), ("tau_out_max_Nm", "|reducer torque| max [N m]"),
            ("tracking_rms_rad", "tracking RMS [rad]"))
    joints = list(sweep["runs"][0]["joints"])
    stable = np.array([r["stable"] for r in sweep["runs"]])
    for j in joints:
        for a, (k, label) in zip(ax, keys):
            y = np.array([r["joints"][j][k] for r in sweep["runs"]])
            line, = a.plot(x, y, "o-", label=j)
            if (~stable).any():
                a.plot(x[~stable], y[~stable], "x", color=line.get_color(), ms=10)
            a.set_xlabel(sweep["name"])
            a.set_ylabel(label)
    ax[0].legend(fontsize=7)
    fig.suptitle(f"{title}: {sweep['runs'][0]['scenario']} over {sweep['name']}")
    fig.tight_layout()
    path = out_dir / f"sweep_{sweep['name']}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


def motor_power(res: RobotResult, joint: str) -> np.ndarray:
    """The motor's mechanical power [W] on ``joint``'s reducer, tau_motor x the
    motor speed (d phi_in / dt, central differences); positive driving."""
    tr = res.joints[joint]
    return tr.tau_motor * np.gradient(tr.phi_in, res.t)


def compare_robot(xml, joints, models, **run_kw) -> dict:
    """:func:`run_robot` once per reducer in ``models`` (names, catalogue units
    or plugin model files), the same model on every joint in ``joints``, the
    rest of the run as ``run_kw`` says. Returns {model: RobotResult} in order."""
    models = list(models)
    if len(models) < 2:
        raise ValueError(f"compare needs two or more reducers, got {models!r}")
    if len(set(models)) != len(models):
        raise ValueError(f"compare: a reducer is listed twice in {models!r}")
    if not joints:
        raise ValueError("compare: name the joints the reducers go on")
    return {model: run_robot(xml, {j: model for j in joints}, **run_kw) for model in models}


def compare_summary(results: dict) -> dict:
    """Per reducer: the run's summary with, per joint, the motor's peak power
    and the energy it delivered and took back [J]."""
    out = {}
    for model, res in results.items():
        s = res.summary()
        dt = np.diff(res.t, prepend=res.t[0])
        for j in res.joints:
            p = motor_power(res, j)
            s["joints"][j].update(motor_power_max_W=float(np.max(np.abs(p))),
                                  motor_energy_out_J=float(np.sum(np.clip(p, 0.0, None) * dt)),
                                  motor_energy_back_J=float(-np.sum(np.clip(p, None, 0.0) * dt)))
        out[model] = s
    return out


def compare_plots(results: dict, out_dir, *, title: str) -> list:
    """One figure per joint, one line per reducer: tracking error, reducer
    torque, TE against time, TE against torque (lost motion and hysteresis
    where it crosses zero) and motor power. Returns the written paths."""
    from ..analysis.plots import pyplot
    plt = pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    first = next(iter(results.values()))
    for j in first.joints:
        fig, ax = plt.subplots(1, 5, figsize=(20, 3.8))
        for model, res in results.items():
            tr = res.joints[j]
            label = f"{model}{'' if res.stable else ' (UNSTABLE)'}"
            ax[0].plot(res.t, tr.q - tr.q_ref, lw=0.9, label=label)
            ax[1].plot(res.t, tr.tau_out, lw=0.9)
            ax[2].plot(res.t, tr.te / ARCMIN, lw=0.9)
            ax[3].plot(tr.tau_out, tr.te / ARCMIN, lw=0.7)
            ax[4].plot(res.t, motor_power(res, j), lw=0.9)
        for a, (xl, yl) in zip(ax, (("t [s]", "tracking error [rad]"), ("t [s]", "reducer torque [N m]"),
                                    ("t [s]", "TE [arcmin]"), ("reducer torque [N m]", "TE [arcmin]"),
                                    ("t [s]", "motor power [W]"))):
            a.set_xlabel(xl)
            a.set_ylabel(yl)
        ax[0].legend(fontsize=7)
        fig.suptitle(f"{title}: {j}, {first.scenario} through the {first.mode}")
        fig.tight_layout()
        path = out_dir / f"compare_{j}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
