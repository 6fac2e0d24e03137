"""PlanetaryReducer: the two-stage helical planetary reducer of paper B
(type 90AF25-750T3WL; Lin et al. 2025, Machines 13(3) 245), 36 DOF (41 with
the housing on its mounting, 48 with axial motion).

Layout: per stage sun (input), three planets at 120 deg, ring held by support
springs to the housing, carrier (output); stage-1 carrier drives the stage-2
sun through a torsional spring (interference fit); the stage-2 carrier is the
output flange. Each stage is ``planetary_stage.add_stage`` (Lin & Parker
model in the carrier-fixed frame; see that module for the equations).

Preset: Table 1 as printed (masses, inertias, teeth, module, angles,
bearings), odd values flagged; values the paper does not give are chosen and
say why. Mesh geometry (base radii, pressure angle, contact ratios) is
computed from teeth, module and angles, not from the table's "base circle
diameters" (which are pitch diameters for sun and planet and inconsistent for
the rings).
"""
from __future__ import annotations

import math

import numpy as np

from ..engine.builder import Curve, ModelBuilder
from ..engine.checks import ParameterError
from ..engine.codes import EL_FORCE
from ..params import Param, resolve
from ..engine.model import Excitation
from ..units import DEG, G, KGMM2
from .base import (add_bench_damping, check_ratings, compile_with_windup_damper, CONTRACT_PARAMS, element_output,
                   flange_free, Output, point_acceleration, ReducerSpec, scales, share, torque_ratings, windup_param,
                   WINDUP_SOURCE, BEARING_DAMPING_SOURCE, helix_slope_param, tune_helix_slope)
from .gear_geometry import GearPair, iso1328_tolerances, planetary_ratio
from .planetary_stage import StageSpec, add_stage
from .tooth_contact import MicroGeometry

T1 = "Lin et al. 2025, Machines 13(3) 245, Table 1"

PARAMS = (
    # ---- geometry (both stages) ------------------------------------------------
    Param("m_n", 0.8e-3, "m", "normal module (both stages)", T1, lo=1e-4, hi=0.02),
    Param("alpha_n", 20 * DEG, "rad", "normal pressure angle", T1, lo=10 * DEG, hi=30 * DEG, display="deg"),
    Param("beta", 20 * DEG, "rad", "helix angle", T1, lo=0.0, hi=40 * DEG, display="deg"),
    Param("z_s1", 18, "", "stage-1 sun teeth", T1, lo=8, hi=200, integer=True),
    Param("z_p1", 27, "", "stage-1 planet teeth", T1, lo=8, hi=200, integer=True),
    Param("z_r1", 72, "", "stage-1 ring teeth (= z_s1 + 2 z_p1 for standard gearing)", T1, lo=20, hi=400,
          integer=True),
    Param("z_s2", 21, "", "stage-2 sun teeth", T1, lo=8, hi=200, integer=True),
    Param("z_p2", 31, "", "stage-2 planet teeth", T1, lo=8, hi=200, integer=True),
    Param("z_r2", 84, "", "stage-2 ring teeth (= z_s2 + 2 z_p2 + 1: 84 vs 83, a profile-shifted "
          "ring in the paper; the mesh geometry here uses standard centre distances)", T1,
          lo=20, hi=400, integer=True),
    Param("b1", 8e-3, "m", "stage-1 face width", "chosen: the paper gives none; b ~ 10 m_n, compact "
          "robot planetary", lo=1e-3, hi=0.1),
    Param("b2", 12e-3, "m", "stage-2 face width", "chosen: the paper gives none; b ~ 15 m_n for the "
          "higher-torque stage", lo=1e-3, hi=0.1),
    # ---- masses and inertias (Table 1 as printed) ------------------------------
    Param("m_c1", 135.65 * G, "kg", "stage-1 carrier mass", T1, lo=0.0, lo_open=True),
    Param("m_s1", 22.06 * G, "kg", "stage-1 sun mass", T1, lo=0.0, lo_open=True),
    Param("m_p1", 18.97 * G, "kg", "stage-1 planet mass", T1, lo=0.0, lo_open=True),
    Param("m_r1", 99.90 * G, "kg", "stage-1 ring mass", T1, lo=0.0, lo_open=True),
    Param("I_c1", 0.4878 * KGMM2, "kg.m2", "stage-1 carrier inertia (FLAG: as printed; too small for "
          "its 135.65 g - a 20 mm carrier would be ~30 kg mm^2)", T1, lo=0.0, lo_open=True, display="kg.mm2"),
    Param("I_s1", 0.4849 * KGMM2, "kg.m2", "stage-1 sun inertia", T1, lo=0.0, lo_open=True, display="kg.mm2"),
    Param("I_p1", 1.5319 * KGMM2, "kg.m2", "stage-1 planet inertia", T1, lo=0.0, lo_open=True,
          display="kg.mm2"),
    Param("I_r1", 48.817 * KGMM2, "kg.m2", "stage-1 ring inertia", T1, lo=0.0, lo_open=True, display="kg.mm2"),
    Param("m_c2", 485.64 * G, "kg", "stage-2 carrier mass", T1, lo=0.0, lo_open=True),
    Param("m_s2", 47.53 * G, "kg", "stage-2 sun mass", T1, lo=0.0, lo_open=True),
    Param("m_p2", 56.96 * G, "kg", "stage-2 planet mass", T1, lo=0.0, lo_open=True),
    Param("m_r2", 465.52 * G, "kg", "stage-2 ring mass", T1, lo=0.0, lo_open=True),
    Param("I_c2", 144.21 * KGMM2, "kg.m2", "stage-2 carrier inertia", T1, lo=0.0, lo_open=True,
          display="kg.mm2"),
    Param("I_s2", 1.6813 * KGMM2, "kg.m2", "stage-2 sun inertia", T1, lo=0.0, lo_open=True, display="kg.mm2"),
    Param("I_p2", 5.4764 * KGMM2, "kg.m2", "stage-2 planet inertia", T1, lo=0.0, lo_open=True,
          display="kg.mm2"),
    Param("I_r2", 143.92 * KGMM2, "kg.m2", "stage-2 ring inertia", T1, lo=0.0, lo_open=True, display="kg.mm2"),
    Param("J_in_extra", 0.0251 / 22.5 ** 2, "kg.m2", "motor rotor inertia on the stage-1 sun (in "
          "drive_mode 1 the speed source holds the input whatever its inertia)",
          "MuJoCo Menagerie unitree_g1 knee: armature 0.0251 kg*m^2 / N^2 with N = 22.5, the "
          "compact reducer's J_in: the same motor on every reducer of the leg", lo=0.0,
          display="kg.mm2"),
    # ---- stiffness, damping, errors -------------------------------------------
    Param("c_gamma", 20e9, "N/m2", "mesh stiffness per unit face width (transverse, x cos(beta))",
          "ISO 6336-1 c_gamma 17-21 N/(mm um) for steel; chosen mid-range", lo=1e8, hi=1e12,
          display="N/(mm.um)"),
    Param("k_bearing", 5.5e9, "N/m", "carrier-planet bearing radial stiffness", "paper B prints "
          "5.5e9 'N/mm'; read as N/m (N/mm would be 5.5e12, far stiffer than any needle bearing)",
          lo=1e5, hi=1e13),
    Param("k_carrier", 7.0e9, "N/m", "carrier (output shaft)-housing radial stiffness", "paper B prints "
          "7.0e9 'N/mm'; read as N/m", lo=1e5, hi=1e13),
    Param("k_sun", 5.0e8, "N/m", "sun centre support stiffness (both stages)", "chosen: a floating-ish "
          "sun on its shaft, softer than the bearings", lo=1e5, hi=1e13),
    Param("k_ring", 1.0e9, "N/m", "ring-housing support, radial", "chosen: bolted ring; the paper is "
          "unclear", lo=1e5, hi=1e13),
    Param("k_ring_tors", 1.0e6, "N.m/rad", "ring-housing support, torsional", "chosen: stiff against the "
          "mesh torsional stiffness 3 r_br^2 k_rp ~ 5e5 N m/rad", lo=1e2, hi=1e10),
    Param("k_coupling", 1.0e4, "N.m/rad", "stage-1 carrier to stage-2 sun torsional stiffness "
          "(interference fit)", "chosen: a 10 mm x 10 mm steel shaft, G J / L = 7.8e3 N m/rad",
          lo=1e1, hi=1e9),
    Param("zeta_coupling", 0.02, "1", "damping ratio of the stage-1 carrier to stage-2 sun coupling, "
          "referred to the output-side inertia it carries", "continuous metal structures 2-4 % (Adams & "
          "Askenazi 1999), the low end for a shrink-fit joint; referred to the carried inertia so that the "
          "bench's load mode is damped by it (against the stage-2 sun alone it gave that mode zeta = 0.001)",
          lo=0.0, hi=1.0),
    Param("zeta_mesh", 0.05, "1", "mesh damping ratio", "typical 0.05 (Kahraman & Singh 1990)",
          lo=0.0, hi=1.0),
    Param("zeta_bearing", 0.02, "1", "bearing and support damping ratio", BEARING_DAMPING_SOURCE,
          lo=0.0, hi=1.0),
    windup_param(0.05, WINDUP_SOURCE),
    Param("backlash", 20e-6, "m", "backlash along the line of action, every mesh", "chosen: ISO 1328 "
          "order of j_bn for m_n 0.8 mm (20-50 um)", lo=0.0, hi=1e-3),
    helix_slope_param(),
    Param("te_amp", 1.0e-6, "m", "transmission error amplitude per mesh (first mesh harmonic)", "chosen: "
          "~1 um, ISO 1328 grade-5 gears (the grade the double-differential reducer's paper machines to)", lo=0.0, hi=1e-4),
    Param("gamma_sr", 0.0, "rad", "phase between ring and sun mesh TE (section B's gamma_sr)",
          "chosen: 0", lo=-2 * math.pi, hi=2 * math.pi),
    Param("stage_phase", 0.0, "rad", "TE phase of stage 2 against stage 1 (section B's Gamma)",
          "chosen: 0", lo=-2 * math.pi, hi=2 * math.pi),
    Param("n_harmonics", 6, "", "Fourier terms of the mesh-stiffness fluctuation (contact-line length)", "chosen", lo=0,
          hi=40, integer=True),
    *(Param(f"pin_{d}{k}{n}", 0.0, "m", f"{what} position error of stage-{k} planet {n}'s pin (positive "
            f"{'outward' if d == 'r' else 'in the direction of rotation'})", "chosen: 0 (a manufacturing-"
            "error study parameter)", lo=-1e-3, hi=1e-3, display="um")
      for k in (1, 2) for n in (1, 2, 3) for d, what in (("r", "radial"), ("t", "tangential"))),
    *(Param(f"ecc_{member}{k}", 0.0, "m", f"stage-{k} {what} eccentricity: pitch circle off the rotation "
            "axis (a once-per-turn error of every mesh of it)", "chosen: 0 (a manufacturing-error study "
            "parameter)", lo=0.0, hi=1e-3, display="um")
      for k in (1, 2) for member, what in (("sun", "sun"), ("ring", "ring"), ("planet", "planet (every planet)"),
                                           ("carrier", "carrier (pin circle off its axis; every pin alike)"))),
    *(Param(f"ecc_{member}{k}_phase", 0.0, "rad", f"angle of the stage-{k} {member} eccentricity on the member",
            "chosen: 0", lo=-2 * math.pi, hi=2 * math.pi, display="deg")
      for k in (1, 2) for member in ("sun", "ring", "planet", "carrier")),
    *(Param(f"{kind}_s{k}", 0.0, "m", f"stage-{k} sun {what} (signed), every sun-planet mesh of the stage: "
            f"{where} (tooth_contact slice model: a stiffening mesh law and a no-load TE)",
            "chosen: 0 (unmodified involute); Lin et al. 2025 modify the suns by -0.8 um helix, 1.8 um "
            "profile (stage 1) and 1.2 um helix, -1.8 um profile (stage 2) without saying whether as "
            "crowning or slope (benchmarks/planetary_microgeometry.py runs both readings)",
            lo=-20e-6, hi=20e-6, display="um")
      for k in (1, 2) for kind, what, where in (
          ("profile_crown", "profile crowning", "separation at the start and end of the path of contact "
                                                "against its middle; negative: a hollow flank"),
          ("lead_crown", "lead (helix) crowning", "separation at the face ends against the face middle"),
          ("profile_slope", "profile slope modification", "separation's change from the start to the end "
                                                          "of the path of contact"),
          ("lead_slope", "helix slope modification", "separation's change across the face"))),
    Param("mg_torque_ref", 135.0, "N.m", "output torque at which the modified meshes' stiffness fluctuation "
          "over the mesh cycle is taken (the slice model's force ripple at the approach that carries it; "
          "the stiffening curve holds at every load)", "chosen: the rated torque 135 N m (the 90AF25 "
          "catalogue value in Lin et al. 2025): the load a modification is designed for",
          lo=0.0, hi=1e4, lo_open=True),
    *(Param(f"pitch_{member}{k}", 0.0, "m", f"stage-{k} {what} cumulative pitch deviation F_p: p-p over a "
            "turn on the reference circle, as the once-per-turn long wave (F_p/2) sin(tooth angle + phase)",
            "chosen: 0 (a manufacturing-error study parameter; iso_grade sets it)", lo=0.0, hi=1e-3,
            display="um")
      for k in (1, 2) for member, what in (("sun", "sun"), ("ring", "ring"), ("planet", "planet (every planet)"))),
    *(Param(f"pitch_{member}{k}_phase", 0.0, "rad", f"angle of the stage-{k} {member}'s pitch-deviation wave on "
            "the member", "chosen: 0", lo=-2 * math.pi, hi=2 * math.pi, display="deg")
      for k in (1, 2) for member in ("sun", "ring", "planet")),
    Param("iso_grade", 0, "", "ISO 1328-1:2013 accuracy grade of every gear (1-11; 0: none): sets each "
          "cumulative pitch deviation pitch_* that is 0 to the grade's F_pT and each gear eccentricity "
          "ecc_sun/ring/planet* that is 0 to half its runout tolerance F_rT/2 (F_rT = 0.9 F_pT); "
          "nonzero values stay as given", "chosen: 0 (errors off); ISO 1328-1:2013 eq. 5, 6",
          lo=0, hi=11, integer=True),
    Param("axial", 0, "", "1: axial motion of every member (z DOFs), the helical meshes' axial force "
          "(F tan beta_b) and the axial supports; 0: the transverse-plane model (36 DOF)",
          "chosen: 0 (the paper's transverse-plane reading; 48 DOF with it)", lo=0, hi=1, integer=True),
    Param("helix_hand", 1, "", "hand of the suns' helix: +1 right, -1 left (planets the opposite, rings "
          "as the planets); sets the direction of the axial mesh forces", "chosen: +1 (the paper does "
          "not say)", lo=-1, hi=1, integer=True),
    Param("k_axial_planet", 1.0e9, "N/m", "carrier-planet bearing axial stiffness (with axial = 1)",
          "paper B prints 1.0e9 'N/mm'; read as N/m like the radial values", lo=1e5, hi=1e13),
    Param("k_axial_carrier", 4.5e9, "N/m", "carrier (output shaft)-housing axial stiffness (both stages)",
          "paper B prints 4.5e9 'N/mm' for the output shaft; read as N/m; the same for the stage-1 carrier "
          "(chosen)", lo=1e5, hi=1e13),
    Param("k_axial_sun", 5.0e8, "N/m", "sun-housing axial support stiffness (both stages)", "chosen: as k_sun",
          lo=1e5, hi=1e13),
    Param("k_axial_ring", 1.0e9, "N/m", "ring-housing axial support stiffness", "chosen: as k_ring",
          lo=1e5, hi=1e13),
    Param("drag_in", 0.0, "N.m", "bench loss at the input shaft: bearing and seal drag (Coulomb, "
          "regularised over 0.1 rad/s)", "chosen: 0 (lossless, as paper B's model); a calibration "
          "parameter for the bench's no-load response", lo=0.0, hi=50.0),
    Param("drag_out", 0.0, "N.m", "bench loss at the output shaft: bearing and seal drag (Coulomb)",
          "chosen: 0; a calibration parameter", lo=0.0, hi=500.0),
    Param("churning", 0.0, "N.m.s/rad", "oil churning loss on the intermediate shaft (stage-1 carrier "
          "and stage-2 sun), viscous", "chosen: 0; a calibration parameter", lo=0.0, hi=10.0),
    Param("efficiency", 1.0, "1", "mesh efficiency of every mesh (1 = lossless)", "chosen: lossless; "
          "bench losses are not part of paper B's model", lo=0.5, hi=1.0, lo_open=False),
    *(Param(f"m_housing{k}", 0.0, "kg", f"mass of the housing section around the stage-{k} ring, on its "
            "mounting (0: a rigid housing, the ring supported on the ground)", "chosen: 0 (the paper's "
            "model has no housing); a 90 mm-frame housing is of the order of 1 kg per stage", lo=0.0, hi=100.0)
      for k in (1, 2)),
    Param("k_mount", 1.0e8, "N/m", "radial stiffness of each housing section's mounting to the test "
          "stand (with m_housingK > 0)", "chosen: a bolted flange on a steel stand; a calibration "
          "parameter", lo=1e4, hi=1e12),
    Param("k_mount_tors", 1.0e6, "N.m/rad", "torsional stiffness of the housing's mounting (the "
          "housing rotation, shared by both sections)", "chosen: as k_ring_tors; a calibration parameter",
          lo=1e2, hi=1e10),
    Param("zeta_mount", 0.05, "1", "damping ratio of the mounting (on each section's mass and on the "
          "housing's rotation inertia)", "metal structures with joints 3-7 % (Adams & Askenazi 1999): "
          "the mid-range for a bolted mounting; a calibration parameter", lo=0.0, hi=2.0),
    Param("r_accel", 45e-3, "m", "radius of the housing accelerometer (on top of each stage's "
          "ring/housing section)", "chosen: half the 90 mm frame size of the 90AF25 series",
          lo=0.0, hi=1.0),
    Param("ratio", 25.0, "1", "signed ratio (calculated from the tooth counts; a value that disagrees "
          "is an error)", "= (1 + z_r1/z_s1)(1 + z_r2/z_s2) = 25 (Lin et al. 2025, Machines 13(3) 245)", lo=-1e4, hi=1e4),
) + torque_ratings(
    135.0, "rated output torque 135 N*m (Lin et al. 2025, Machines 13(3) 245, test conditions)",
    405.0, "chosen: 3 x rated, the emergency-stop torque servo planetary catalogues give (2-3 x "
    "nominal); a rated load applied as a step overshoots to about 2 x")


# Lin et al. 2025's tooth modification of the suns (stage 1: -0.8 um helix,
# 1.8 um profile; stage 2: 1.2 um helix, -1.8 um profile) in the two readings
# the paper leaves open: as crowning or as slope modifications
_LIN2025_AMOUNTS = {("lead", 1): -0.8e-6, ("profile", 1): 1.8e-6, ("lead", 2): 1.2e-6, ("profile", 2): -1.8e-6}
LIN2025_MODIFICATION = {reading: {f"{kind}_{reading}_s{k}": v for (kind, k), v in _LIN2025_AMOUNTS.items()}
                        for reading in ("crown", "slope")}


def _stage(p, k, prescribed_carrier):
    z_s, z_p, z_r, b = p[f"z_s{k}"], p[f"z_p{k}"], p[f"z_r{k}"], p[f"b{k}"]
    sp = GearPair(z_s, z_p, p["m_n"], p["alpha_n"], p["beta"], b)
    rp = GearPair(z_p, z_r, p["m_n"], p["alpha_n"], p["beta"], b, internal=True)
    k_mesh = p["c_gamma"] * b * math.cos(p["beta"])
    r_bs = sp.base_radius(z_s)
    # the suns' torque at the output torque mg_torque_ref (stage 2's sun turns
    # with stage 1's carrier), over three planets' base radii: the meshes'
    # force at which a modified flank's fluctuation is taken
    i2 = planetary_ratio(p["z_s2"], p["z_r2"])
    sun_torque = p["mg_torque_ref"] / (i2 * planetary_ratio(z_s, z_r) if k == 1 else i2)
    spec = StageSpec(
        n_planets=3, r_bs=r_bs, r_bp=sp.base_radius(z_p), r_br=rp.base_radius(z_r),
        alpha_t=sp.alpha_t, m_s=p[f"m_s{k}"], m_p=p[f"m_p{k}"], m_c=p[f"m_c{k}"], m_r=p[f"m_r{k}"],
        I_s=p[f"I_s{k}"] + (p["J_in_extra"] if k == 1 else 0.0), I_p=p[f"I_p{k}"], I_c=p[f"I_c{k}"],
        I_r=p[f"I_r{k}"], k_sp=k_mesh, k_rp=k_mesh, k_bearing=p["k_bearing"], k_sun=p["k_sun"],
        k_carrier=p["k_carrier"], k_ring=p["k_ring"], k_ring_tors=p["k_ring_tors"], z_s=z_s, z_r=z_r,
        zeta_mesh=p["zeta_mesh"], zeta_bearing=p["zeta_bearing"], backlash=p["backlash"], helix_slope=p["helix_slope"],
        contact_ratio_sp=sp.transverse_contact_ratio, contact_ratio_rp=rp.transverse_contact_ratio,
        overlap_sp=sp.overlap_ratio, overlap_rp=rp.overlap_ratio,
        n_harmonics=p["n_harmonics"], efficiency=p["efficiency"],
        pin_errors=_pin_errors(p, k),
        te_amp=p["te_amp"], te_gamma_sr=p["gamma_sr"], te_stage_phase=p["stage_phase"] if k == 2 else 0.0,
        ecc_sun_phase=p[f"ecc_sun{k}_phase"], ecc_ring_phase=p[f"ecc_ring{k}_phase"],
        ecc_planet_phase=p[f"ecc_planet{k}_phase"], ecc_carrier=p[f"ecc_carrier{k}"],
        pitch_sun_phase=p[f"pitch_sun{k}_phase"], pitch_ring_phase=p[f"pitch_ring{k}_phase"],
        pitch_planet_phase=p[f"pitch_planet{k}_phase"], **gear_errors(p, k),
        ecc_carrier_phase=p[f"ecc_carrier{k}_phase"],
        m_housing=p[f"m_housing{k}"], k_mount=p["k_mount"], zeta_mount=p["zeta_mount"],
        axial=bool(p["axial"]), helix_base=p["helix_hand"] * sp.base_helix_angle,
        k_axial_sun=p["k_axial_sun"], k_axial_carrier=p["k_axial_carrier"], k_axial_ring=p["k_axial_ring"],
        k_axial_planet=p["k_axial_planet"],
        micro_sp=MicroGeometry(p[f"profile_crown_s{k}"], p[f"lead_crown_s{k}"], p[f"profile_slope_s{k}"],
                               p[f"lead_slope_s{k}"]),
        force_ref=sun_torque / (3 * r_bs), carrier_prescribed=prescribed_carrier)
    return spec, sp, rp


def gear_errors(p, k) -> dict:
    """Stage k's gear eccentricities and cumulative pitch deviations [m] as
    StageSpec fields: the parameters as given, those at 0 from iso_grade's
    ISO 1328-1:2013 tolerances (F_pT; e = F_rT/2) for each gear's reference
    diameter z m_n / cos(beta) when iso_grade > 0."""
    out = {}
    for member in ("sun", "ring", "planet"):
        ecc, pitch = p[f"ecc_{member}{k}"], p[f"pitch_{member}{k}"]
        if p["iso_grade"] > 0:
            z = p[f"z_{member[0]}{k}"]
            tol = iso1328_tolerances(p["m_n"], z * p["m_n"] / math.cos(p["beta"]), p["iso_grade"])
            ecc = ecc or 0.5 * tol.runout
            pitch = pitch or tol.cumulative_pitch
        out[f"ecc_{member}"], out[f"pitch_{member}"] = ecc, pitch
    return out


def _pin_errors(p, k):
    """(dx, dy) of each stage-k pin in the carrier frame from its radial and
    tangential errors (three equally spaced planets, planet 1 on +x)."""
    out = []
    for n in (1, 2, 3):
        psi = 2 * math.pi * (n - 1) / 3
        r, t = p[f"pin_r{k}{n}"], p[f"pin_t{k}{n}"]
        out.append((r * math.cos(psi) - t * math.sin(psi), r * math.sin(psi) + t * math.cos(psi)))
    return tuple(out)


def build(values: dict | None = None, *, integrator: str = "radau"):
    """Compile the two-stage planetary (SI parameter overrides).

    ``integrator``: "radau" (Radau IIA, the default: Table 1's stiff bearings
    against the tiny I_c1 put the fastest mode at 3.6e6 rad/s, far above the
    dynamics of interest), "ros2" (order 2) or "dopri5" (explicit,
    resolves every mode: ~100x slower here; for reference solutions)."""
    p = resolve(PARAMS + CONTRACT_PARAMS, values)
    check_ratings(p)
    i1 = planetary_ratio(p["z_s1"], p["z_r1"])
    i2 = planetary_ratio(p["z_s2"], p["z_r2"])
    ratio = i1 * i2
    if abs(p["ratio"] - ratio) > 1e-9 * ratio:
        raise ParameterError("ratio", p["ratio"], f"{{{ratio:g}}} (calculated from the tooth counts)")
    if p["helix_hand"] == 0:
        raise ParameterError("helix_hand", 0, "{-1, 1}")
    lm1 = flange_free(p)
    b = ModelBuilder("PlanetaryReducer", scales(p))
    s1, sp1, _ = _stage(p, 1, False)
    s2, sp2, _ = _stage(p, 2, not lm1)
    if lm1:
        s2.I_c += p["J_load"]
    s1.sun_prescribed = p["drive_mode"] == 1
    housing_th = None
    if s1.m_housing > 0 or s2.m_housing > 0:
        # one rigid housing rotation; its inertia that of the sections as thin
        # shells at the accelerometer radius
        I_h = (s1.m_housing + s2.m_housing) * p["r_accel"] ** 2
        if not I_h > 0:
            raise ParameterError("r_accel", p["r_accel"], "(0, 1] m (a housing needs its radius)")
        housing_th = b.body("housing.th", I_h)
        b.element("housing.mount.torsion", [(housing_th, 1.0, True)], Curve.linear(p["k_mount_tors"]),
                  damping=2.0 * p["zeta_mount"] * math.sqrt(p["k_mount_tors"] * I_h))
    d1 = add_stage(b, "stage1", s1, housing_th)
    d2 = add_stage(b, "stage2", s2, housing_th)
    if lm1:
        b.mark_load_inertia(d2.carrier[2], p["J_load"])
    # inertia the coupling carries: the stage-2 sun plus the output side reflected through stage 2
    I_carried = s2.I_s + s2.I_c / i2 ** 2
    I_c0 = s2.I_c - (p["J_load"] if lm1 else 0.0)
    b.element("coupling", [(d1.carrier[2], 1.0, True), (d2.sun[2], -1.0, False)], Curve.linear(p["k_coupling"]),
              damping=2 * p["zeta_coupling"] * math.sqrt(p["k_coupling"] * I_carried),
              damping_inertia=(s2.I_s + I_c0 / i2 ** 2, 1.0 / i2 ** 2, 1.0, 0.0) if lm1 else None)
    # bench losses against the housing: they load the gears at 0 N*m too
    if p["drag_in"] > 0:
        b.tunable("drag_in", p["drag_in"], "fr_tc", b.friction([(d1.sun[2], 1.0)], coulomb=p["drag_in"],
                                                                 speed_eps=0.1, name="drag_in"))
    if p["drag_out"] > 0:
        b.tunable("drag_out", p["drag_out"], "fr_tc", b.friction([(d2.carrier[2], 1.0)], coulomb=p["drag_out"],
                                                                   speed_eps=0.1, name="drag_out"))
    if p["churning"] > 0:
        b.tunable("churning", p["churning"], "fr_cv",
                  b.friction([(d1.carrier[2], 1.0)], viscous=p["churning"], name="churning"))
    for d in (d1, d2):
        for e in (*d.meshes_sp, *d.meshes_rp):
            b.tunable("efficiency", p["efficiency"], "el_eta", e)
        tune_helix_slope(b, p, (*d.meshes_sp, *d.meshes_rp))
    add_bench_damping(b, p, d1.sun[2], d2.carrier[2], ratio)
    return compile_with_windup_damper(
        b, p, ports={"input": d1.sun[2], "flange": d2.carrier[2]}, ratio=ratio,
        integrator=integrator, kinematics=_kinematics(b, s1, s2, d1, d2, ratio), excitations=_orders(p, i1, i2),
        params=p, layout=(d1, d2))


def _kinematics(b, s1, s2, d1, d2, ratio):
    """Speed of every DOF per unit output speed under rigid kinematics."""
    from .planetary_stage import rigid_speeds
    w_out = 1.0
    w_s2 = w_out * planetary_ratio(s2.z_s, s2.z_r)
    w = {}
    w.update(rigid_speeds(s1, d1, ratio * w_out))
    w.update(rigid_speeds(s2, d2, w_s2))
    n = len(b._dofs)
    return [w.get(i, 0.0) for i in range(n)]


def _orders(p, i1, i2):
    """Excitation orders per input (stage-1 sun) revolution."""
    zs1, zs2 = p["z_s1"], p["z_s2"]
    m1 = zs1 * (1 - 1 / i1)                    # (n_s - n_c) z_s / n_s
    m2 = zs2 * (1 - 1 / i2) / i1
    return [Excitation("sun rotation", 1.0), Excitation("stage-1 mesh", m1),
            Excitation("stage-2 mesh", m2), Excitation("stage-1 carrier rotation", 1 / i1),
            Excitation("output rotation", 1 / (i1 * i2))]


def _mesh_force(stage, kind, n):
    def element(model):
        d = model.layout[stage - 1]
        return (d.meshes_sp if kind == "sp" else d.meshes_rp)[n - 1]
    return element_output(element, EL_FORCE)


def _share(stage, n):
    def group(model):
        return model.layout[stage - 1].meshes_sp
    return share(lambda model: group(model)[n - 1], group, EL_FORCE, 3.0)


def _accel_body(stage):
    """What stage ``stage``'s accelerometer sits on: the housing section (with
    m_housingK > 0) or else the ring, as its (x, y) DOFs in the carrier frame,
    its rotation DOF, the carrier DOF and the accelerometer radius r_accel."""
    def body(model):
        d = model.layout[stage - 1]
        xy, rot = (d.housing[:2], d.housing[2]) if d.housing else (d.ring[:2], d.ring[2])
        return (*xy, rot, d.carrier[2], model.params["r_accel"])
    return body


def classify_planetary(model, md, stages, tol: float = 1e-8) -> list:
    """Lin & Parker's families for each mode of a planetary model: "rotational"
    (central members only rotate), "translational" (central members only
    translate), "planet" (central members at rest) or "mixed". ``stages`` are
    the StageDofs of the model; energy shares below ``tol`` count as zero."""
    A = model.arrays
    M = A.mfull if A.mfull.shape[0] > 0 else np.diag(A.mass)
    central_t = [i for d in stages for m in (d.sun, d.carrier, d.ring) for i in m[:2]]
    central_r = [m[2] for d in stages for m in (d.sun, d.carrier, d.ring)]
    out = []
    for k in range(md.shapes.shape[1]):
        phi = md.shapes[:, k]
        e = np.abs(phi * (M @ phi))
        total = e.sum()
        ct, cr = e[central_t].sum() / total, e[central_r].sum() / total
        if ct < tol and cr < tol:
            out.append("planet")
        elif ct < tol:
            out.append("rotational")
        elif cr < tol:
            out.append("translational")
        else:
            out.append("mixed")
    return out


OUTPUTS = tuple(
    Output(f"stage{k}.{'sun' if kind == 'sp' else 'ring'}_planet{n}.F", "N",
           f"stage-{k} {'sun' if kind == 'sp' else 'ring'}-planet {n} mesh force along the line of action",
           _mesh_force(k, kind, n))
    for k in (1, 2) for kind in ("sp", "rp") for n in (1, 2, 3)
) + tuple(
    Output(f"stage{k}.load_sharing{n}", "1", f"stage-{k} planet {n} load-sharing factor "
           "(3 x its sun-mesh force / sum; 1 = equal share)", _share(k, n))
    for k in (1, 2) for n in (1, 2, 3)
) + tuple(
    Output(f"housing{k}.a{ax}", "m/s2", f"stage-{k} housing acceleration at the accelerometer on top of "
           f"the housing section (of the ring with m_housing{k} = 0; radius r_accel), fixed {ax} direction ({'horizontal' if ax == 'x' else 'vertical'}); "
           "the mean over the last communication step (velocity change / step: a boxcar "
           "anti-alias filter, as a sampled accelerometer channel), instantaneous at the start",
           point_acceleration(_accel_body(k), ax))
    for k in (1, 2) for ax in ("x", "y")
)

SPEC = ReducerSpec(
    name="planetary", fmu_name="PlanetaryReducer",
    description="Two-stage helical planetary reducer of paper B (90AF25-750T3WL): 36-DOF "
                "translational-torsional model in the carrier frames (options: housing on its mounting, "
                "axial motion), 12 helical meshes with stiffness from the contact-line length or a "
                "modified-flank contact, TE, gear errors, backlash, bearings and supports",
    params=PARAMS, build=build, outputs=OUTPUTS,
    default_tol=1e-5,
    default_tol_source="measured (Radau IIA) against DOPRI5 at 1000 rpm, 30 and 100 N m: TE p-p, "
                       "both housing accelerations p-p and RMS within 0.5 %; in the rattling "
                       "regime (5 N m) use 1e-6 (docs/planetary.md)",
    bench_outputs=("housing1.ax", "housing1.ay", "housing2.ax", "housing2.ay"),
    mode_families=lambda model, md: classify_planetary(model, md, model.layout),
)
