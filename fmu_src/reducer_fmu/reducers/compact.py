"""CompactReducer: a catalogue-driven joint reducer in two or three rotational DOFs.

Layout (DOFs)::

    input  (rotor + input gear, J_in) --[reducer compliance]-- output (J_out)
           --[output shaft k_out_shaft, optional]-- flange

The reducer compliance is one torsional element expressed at the output:
deflection ``d = phi_in/ratio + TE - phi_out`` [rad], torque ``T(d)`` from the
catalogue curve with backlash, stiffness ripple locked to the input angle,
Modelica-ElastoBacklash damping, an optional Dahl hysteresis (the catalogue's
hysteresis loss, without backlash) and mesh efficiency on the input side. With
``k_out_shaft = 0`` the output member *is* the flange (2 DOFs); in load_mode 0
its inertia then moves with the load model and belongs to the link.
"""
from __future__ import annotations

import math

from ..engine.builder import Curve, ModelBuilder
from ..engine.checks import ParameterError
from ..engine.codes import EL_DEFLECTION, EL_SIDE, EL_STIFFNESS
from ..params import Param, resolve
from ..engine.model import Excitation
from ..units import ARCSEC
from .base import (CONTRACT_PARAMS, add_bench_damping, element_output, Output, ReducerSpec, check_ratings,
                   flange_free, scales, torque_ratings)

# Mesh stage-1 order of the paper-B planetary: f_m = (n_s - n_c) z_s / 60 with
# i_1 = 1 + z_r/z_s = 1 + 72/18 = 5, so per input revolution z_s (1 - 1/i_1) = 14.4.
MESH_ORDER = 18 * (1.0 - 1.0 / 5.0)

PARAMS = (
    Param("ratio", 25.0, "1", "signed ratio, w_in = ratio * w_out under rigid kinematics",
          "chosen: humanoid-knee planetary class; paper B's 90AF25 two-stage planetary has 25 "
          "(Lin et al. 2025, Machines 13(3) 245), Unitree G1 knee 22.5 (MuJoCo Menagerie unitree_g1)", lo=-1000.0, hi=1000.0),
    Param("efficiency", 0.95, "1", "mesh efficiency (1 = lossless), applied per power-flow direction",
          "chosen: typical catalogue efficiency of a two-stage planetary at rated load (0.90-0.97)",
          lo=0.0, hi=1.0, lo_open=True),
    Param("J_in", 0.0251 / 22.5 ** 2, "kg.m2", "inertia of motor rotor + input gear",
          "MuJoCo Menagerie unitree_g1 knee: armature 0.0251 kg*m^2 / N^2 with N = 22.5",
          lo=0.0, lo_open=True, display="kg.mm2"),
    Param("J_out", 144.21e-6, "kg.m2", "inertia of the output member (carrier)",
          "Lin et al. 2025, Machines 13(3) 245, Table 1: stage-2 carrier 144.21 kg*mm^2",
          lo=0.0, lo_open=True, display="kg.mm2"),
    Param("stiffness_curve", 1, "", "0: linear stiffness K1; 1: three-segment catalogue curve",
          "chosen: catalogue curve by default", lo=0, hi=1, integer=True),
    Param("K1", 6.7e4, "N.m/rad", "torsional stiffness at the output, first segment",
          "Harmonic-Drive-style three-segment catalogue curve, example values", lo=0.0, lo_open=True),
    Param("K2", 1.1e5, "N.m/rad", "torsional stiffness, second segment",
          "Harmonic-Drive-style three-segment catalogue curve, example values", lo=0.0, lo_open=True),
    Param("K3", 1.2e5, "N.m/rad", "torsional stiffness, third segment",
          "Harmonic-Drive-style three-segment catalogue curve, example values", lo=0.0, lo_open=True),
    Param("T1", 29.0, "N.m", "output torque where the slope changes from K1 to K2",
          "Harmonic-Drive-style three-segment catalogue curve, example values", lo=0.0, lo_open=True),
    Param("T2", 108.0, "N.m", "output torque where the slope changes from K2 to K3 (>= T1)",
          "Harmonic-Drive-style three-segment catalogue curve, example values", lo=0.0, lo_open=True),
    Param("backlash", 0.2 * math.pi / 180.0, "rad", "total backlash at the output",
          "chosen: planetary robot actuators are specified around +-0.1 deg backlash", lo=0.0, hi=0.1,
          display="arcmin"),
    Param("ripple", 0.05, "1", "stiffness ripple amplitude (fraction of the mean stiffness)",
          "chosen: a few percent; three phased planets average most of the contact-ratio variation",
          lo=0.0, hi=1.0, hi_open=True, display="%"),
    Param("ripple_order", MESH_ORDER, "1", "stiffness ripple cycles per input revolution",
          "stage-1 mesh order z_s(1 - 1/i_1) = 14.4 of Lin et al. 2025, Machines 13(3) 245", lo=0.0, hi=1e4),
    Param("ripple_phase", 0.0, "rad", "phase of the stiffness ripple", "chosen: 0",
          lo=-2 * math.pi, hi=2 * math.pi),
    Param("te1_amp", 10.0 * ARCSEC, "rad", "transmission-error harmonic 1 amplitude at the output",
          "chosen: once-per-output-revolution run-out, well inside a 1 arcmin catalogue accuracy",
          lo=0.0, hi=0.01, display="arcsec"),
    Param("te1_order", 1.0, "1", "TE harmonic 1 cycles per revolution of its reference shaft",
          "chosen: once per revolution", lo=0.0, hi=1e4),
    Param("te1_ref", 1, "", "TE harmonic 1 reference: 0 = per input revolution, 1 = per output "
          "revolution", "chosen: output (carrier run-out)", lo=0, hi=1, integer=True),
    Param("te1_phase", 0.0, "rad", "TE harmonic 1 phase", "chosen: 0", lo=-2 * math.pi, hi=2 * math.pi),
    Param("te2_amp", 3.0 * ARCSEC, "rad", "transmission-error harmonic 2 amplitude at the output",
          "chosen: mesh-frequency TE of a grade-5 gear stage, a few arcsec",
          lo=0.0, hi=0.01, display="arcsec"),
    Param("te2_order", MESH_ORDER, "1", "TE harmonic 2 cycles per revolution of its reference shaft",
          "stage-1 mesh order of Lin et al. 2025, Machines 13(3) 245", lo=0.0, hi=1e4),
    Param("te2_ref", 0, "", "TE harmonic 2 reference: 0 = per input revolution, 1 = per output "
          "revolution", "chosen: input (mesh order)", lo=0, hi=1, integer=True),
    Param("te2_phase", 0.0, "rad", "TE harmonic 2 phase", "chosen: 0", lo=-2 * math.pi, hi=2 * math.pi),
    Param("hysteresis_loss", 0.0, "rad", "width of the torsion loop at zero torque (Dahl hysteresis of the "
          "compliance; needs backlash = 0)", "chosen: 0, the planetary class preset's sources give no loop",
          lo=0.0, hi=0.01, display="arcmin"),
    Param("zeta", 0.05, "1", "damping ratio of the reducer compliance against a held output",
          "typical mesh damping ratio 0.05 (Kahraman & Singh 1990)", lo=0.0, hi=2.0),
    Param("tau_coulomb", 0.05, "N.m", "Coulomb friction torque at the input",
          "chosen: ~1 % of a 6 N*m knee motor (G1 knee 139 N*m / 22.5, MuJoCo Menagerie unitree_g1)", lo=0.0, hi=1e3),
    Param("c_viscous", 2e-5, "N.m.s/rad", "viscous friction at the input",
          "chosen: 2 mN*m at 100 rad/s", lo=0.0, hi=1e3),
    Param("tau_breakaway", 0.0, "N.m", "breakaway (starting) friction torque at the input, the Coulomb "
          "torque's rise toward standstill (Stribeck); 0: none, the motion starts at tau_coulomb "
          "(else >= tau_coulomb)", "chosen: 0, the planetary class preset's sources give no starting torque",
          lo=0.0, hi=1e3),
    Param("w_stribeck", 10.0, "rad/s", "Stribeck speed at the input: the breakaway's rise fades over it",
          "chosen: 100x w_eps, so the breakaway is reached before it fades (~100 rpm at the motor)",
          lo=0.0, lo_open=True, hi=1e4, display="rpm"),
    Param("w_eps", 0.1, "rad/s", "speed scale of the Coulomb friction regularisation (tanh)",
          "chosen: ~1 rpm at the motor, no stiffer than the reducer mode", lo=0.0, lo_open=True,
          hi=1e3, display="rpm"),
    Param("k_out_shaft", 0.0, "N.m/rad", "output shaft/flange stiffness; 0 = rigid (2 DOFs)",
          "chosen: rigid", lo=0.0, hi=1e12),
) + torque_ratings(
    135.0, "chosen: the rated output torque of the 90AF25 planetary whose class and ratio the preset "
    "follows (Lin et al. 2025, Machines 13(3) 245); the Unitree G1 knee actuator is limited to 139 N*m "
    "(MuJoCo Menagerie unitree_g1)",
    405.0, "chosen: 3 x rated, the emergency-stop torque servo planetary catalogues give (2-3 x "
    "nominal); a rated load applied as a step overshoots to about 2 x")


def curve_from(p: dict) -> Curve:
    if p["stiffness_curve"] == 0:
        return Curve.linear(p["K1"])
    if p["T2"] < p["T1"]:
        raise ParameterError("T2", p["T2"], f"[T1 = {p['T1']:g}, inf)")
    return Curve.catalogue(p["K1"], p["K2"], p["K3"], p["T1"], p["T2"])


def build(values: dict | None = None):
    """Compile a CompactReducer model from parameter overrides (SI units)."""
    p = resolve(PARAMS + CONTRACT_PARAMS, values)
    check_ratings(p)
    N = p["ratio"]
    if abs(N) < 1.0:
        raise ParameterError("ratio", N, "[-1000, -1] or [1, 1000]")
    lm1 = flange_free(p)
    rigid = p["k_out_shaft"] == 0.0
    b = ModelBuilder("CompactReducer", scales(p))
    curve = curve_from(p)      # as rated: the builder applies the study scales
    i_in = b.body("input", p["J_in"], prescribed=p["drive_mode"] == 1)
    j_out = p["J_out"] + (p["J_load"] if (rigid and lm1) else 0.0)
    i_out = b.body("output", j_out, prescribed=rigid and not lm1)
    i_fl = i_out if rigid else b.body("flange", p["J_load"], prescribed=not lm1)
    if lm1:
        b.mark_load_inertia(i_fl, p["J_load"])

    j_motor = p["J_in"] * N * N
    d_mesh = 2.0 * p["zeta"] * math.sqrt(curve.k_initial * j_motor)
    refs = {0: [(i_in, 1.0)], 1: [(i_out, 1.0)]}
    te = [(refs[p[f"te{k}_ref"]], p[f"te{k}_order"], p[f"te{k}_amp"], p[f"te{k}_phase"])
          for k in (1, 2) if p[f"te{k}_amp"] > 0.0]
    ripple = [(p["ripple_order"], p["ripple"], p["ripple_phase"])] if p["ripple"] > 0.0 else []
    if p["hysteresis_loss"] > 0.0 and p["backlash"] > 0.0:
        raise ParameterError("hysteresis_loss", p["hysteresis_loss"], "0 while backlash > 0 (the hysteresis "
                             "acts on a closed contact)")
    mesh = b.element("mesh", [(i_in, 1.0 / N, True), (i_out, -1.0, False)], curve,
              backlash=p["backlash"], damping=d_mesh, efficiency=p["efficiency"], hysteresis=p["hysteresis_loss"],
              phase=[(i_in, 1.0)], ripple=ripple, te=te,
              loss_force_eps=1e-3 * p["T1"], loss_speed_eps=1e-3)
    b.tunable("efficiency", p["efficiency"], "el_eta", mesh)
    if not rigid:
        j_red = p["J_out"] * p["J_load"] / (p["J_out"] + p["J_load"]) if lm1 else p["J_out"]
        b.element("out_shaft", [(i_out, 1.0, True), (i_fl, -1.0, False)], Curve.linear(p["k_out_shaft"]),
                  damping=2.0 * p["zeta"] * math.sqrt(p["k_out_shaft"] * j_red),
                  damping_inertia=(0.0, p["J_out"], p["J_out"], 1.0) if lm1 else None,
                  deflection_scale=curve.s[0] if curve.s[0] < math.inf else 1e-3)
    kin = [0.0] * b.n_dof
    kin[i_in] = N
    kin[i_out] = kin[i_fl] = 1.0
    if 0.0 < p["tau_breakaway"] < p["tau_coulomb"]:
        raise ParameterError("tau_breakaway", p["tau_breakaway"], f"0 or [tau_coulomb = {p['tau_coulomb']:g}, 1000]")
    breakaway = max(p["tau_breakaway"] - p["tau_coulomb"], 0.0)
    if p["tau_coulomb"] > 0.0 or p["c_viscous"] > 0.0 or breakaway > 0.0:
        fr = b.friction([(i_in, 1.0)], viscous=p["c_viscous"], coulomb=p["tau_coulomb"], speed_eps=p["w_eps"],
                        breakaway=breakaway, stribeck_speed=p["w_stribeck"], name="input friction")
        b.tunable("c_viscous", p["c_viscous"], "fr_cv", fr)
        b.tunable("tau_coulomb", p["tau_coulomb"], "fr_tc", fr)
    per_input_rev = {0: 1.0, 1: 1.0 / abs(N)}
    orders = [Excitation("input rotation", 1.0), Excitation("output rotation", 1.0 / abs(N))]
    if ripple:
        orders.append(Excitation("mesh (stiffness ripple)", p["ripple_order"]))
    for k in (1, 2):
        if p[f"te{k}_amp"] > 0.0:
            orders.append(Excitation(f"TE harmonic {k}", p[f"te{k}_order"] * per_input_rev[p[f"te{k}_ref"]]))
    add_bench_damping(b, p, i_in, i_fl, N)
    return b.compile(ports={"input": i_in, "output": i_out, "flange": i_fl}, ratio=N,
                     kinematics=kin, excitations=orders, params=p)


def _mesh(column):
    return element_output(lambda model: model.element("mesh"), column)


OUTPUTS = (
    Output("mesh_deflection", "rad", "reducer deflection at the output, phi_in/ratio + TE - phi_out "
           "(positive when the input drives forward)", _mesh(EL_DEFLECTION), display="arcmin"),
    Output("contact", "", "mesh contact state: +1 driving flank, 0 in the backlash gap, -1 reverse flank",
           _mesh(EL_SIDE), integer=True),
    Output("k_mesh", "N.m/rad", "current local torsional stiffness of the reducer at the output",
           _mesh(EL_STIFFNESS)),
)

SPEC = ReducerSpec(
    name="compact", fmu_name="CompactReducer",
    description="Compact catalogue-driven joint reducer: input inertia, nonlinear torsional "
                "compliance with backlash, stiffness ripple and transmission error, friction and "
                "mesh losses (humanoid-knee planetary class preset)",
    params=PARAMS, build=build, outputs=OUTPUTS,
    tables=(("stiffness_slopes", "K1, K2, K3: the torsion curve's slopes", ("K1", "K2", "K3")),
            ("stiffness_breaks", "T1, T2: the torques where the slope changes", ("T1", "T2")),
            ("te_amplitudes", "the TE harmonics' amplitudes", ("te1_amp", "te2_amp")),
            ("te_orders", "the TE harmonics' orders", ("te1_order", "te2_order")),
            ("te_phases", "the TE harmonics' phases", ("te1_phase", "te2_phase"))),
)
