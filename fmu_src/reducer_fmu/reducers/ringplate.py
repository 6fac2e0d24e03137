"""RingPlateReducer: the double-ring-plate reducer, a 21-DOF planar
elasto-dynamic model (docs/ringplate.md).

Housing frame: z along the shafts, the output axis at the origin, the input
crankshaft at (-A, 0), the support crankshaft at (+A_s, 0); plate 1 in the
plane z = -s/2, plate 2 at +s/2. Geometry and rigid parts:
:mod:`.ringplate_mechanism`.

==================  ===========================================  ====
body                DOFs                                         n
==================  ===========================================  ====
input crankshaft    rotation; x, y at its two housing bearings    5
support crankshaft  rotation; x, y at its two housing bearings    5
ring-plate 1, 2     x, y of the internal gear's centre (from the  6
                    assembly position), rotation
output shaft        rotation; x, y at its two housing bearings    5
==================  ===========================================  ====

Each plate rides on one eccentric of each crankshaft (ECCENTRIC elements at
the actual crank angles, the bearing, crankshaft bending and plate compliance
in series); its internal gear meshes the output gear through an ORBIT_MESH
element, whose line of action turns with the actual line of centres and whose
backlash follows the actual centre distance. Counterweights are UNBALANCE
elements at the crankshafts' bearing planes.
"""
from __future__ import annotations

import math

import numpy as np

from ..engine.builder import Curve, ModelBuilder
from ..engine.checks import ParameterError
from ..engine.codes import EL_FORCE, EL_FX, EL_FY
from ..engine.model import Excitation, Orbit
from ..params import Param, resolve
from ..units import DEG, RPM
from .base import (add_bench_damping, angle, check_ratings, compile_with_windup_damper, CONTRACT_PARAMS,
                   element_output, element_sum, flange_free, Output, peak_share, ReducerSpec, scales, torque_ratings,
                   windup_param, WINDUP_SOURCE, BEARING_DAMPING_SOURCE, helix_slope_param, tune_helix_slope)
from .ringplate_mechanism import InternalPair, counterweights, dead_point_margin, phase_difference

T1 = "the source's Table 1, our reading (docs/ringplate.md)"
STEEL_E, RHO_STEEL, G = 2.06e11, 7850.0, 9.81
DEAD_POINT_MARGIN = 1e-3     # smallest allowed singular value of the rigid linkage over a revolution

PARAMS = (
    Param("z1", 51, "", "output (external) gear teeth", T1, lo=8, hi=400, integer=True),
    Param("z2", 53, "", "ring-plate internal gear teeth", T1, lo=9, hi=400, integer=True),
    Param("ratio", -25.5, "1", "signed ratio w_in / w_out (calculated from the tooth counts; a value that "
          "disagrees is an error)", "= -z1/(z2 - z1) of the preset teeth", lo=-1e4, hi=1e4),
    Param("module", 4e-3, "m", "module", T1, lo=5e-4, hi=0.05, display="mm"),
    Param("alpha", 20 * DEG, "rad", "standard pressure angle", "chosen: ISO 53 standard 20 deg",
          lo=10 * DEG, hi=30 * DEG, display="deg"),
    Param("x1", 0.662, "1", "profile shift of the output gear", T1, lo=-1.0, hi=3.0),
    Param("x2", 1.164, "1", "profile shift of the internal gear", T1, lo=-1.0, hi=3.0),
    Param("e", 5.2e-3, "m", "eccentricity of every eccentric (the plates' orbit radius and the internal "
          "pair's centre distance)", T1, lo=1e-4, hi=0.05, display="mm"),
    Param("phase_teeth", 0.5, "1", "phase difference of the two parallelograms short of 180 deg, in tooth "
          "angles of the internal gear: 180 deg - phase_teeth * 360 deg / z2 (0: exactly 180 deg, a "
          "singular linkage, refused)", "the source: half a tooth angle, 176.6038 deg", lo=0.0, hi=100.0),
    Param("theta0", 90 * DEG, "rad", "crank angle at the assembly (t = 0), from plate 1's eccentrics pointing "
          "at the support crankshaft", "chosen: halfway between the dead points, where the linkage is stiffest, "
          "so that a loaded start is well posed", lo=0.0, hi=2 * math.pi, display="deg"),
    Param("A", 0.2, "m", "centre distance input crankshaft - output shaft", T1, lo=0.02, hi=2.0, display="mm"),
    Param("A_s", 0.2, "m", "centre distance support crankshaft - output shaft",
          "chosen: symmetric to the input (not in the table)", lo=0.02, hi=2.0, display="mm"),
    Param("s_plates", 0.06, "m", "axial distance between the two plates' mid-planes",
          "chosen: two 30 mm plates with a 30 mm gap (not in the table)", lo=0.0, hi=1.0, display="mm"),
    Param("L_crank", 0.2, "m", "housing-bearing span of each crankshaft (the counterweight planes I, II)",
          "chosen: not in the table", lo=0.01, hi=2.0, display="mm"),
    Param("L_out", 0.2, "m", "housing-bearing span of the output shaft", "chosen: not in the table",
          lo=0.01, hi=2.0, display="mm"),
    Param("r_crank", 0.04, "m", "crankshaft radius at the eccentrics (bending)", T1 + ": about 40 mm",
          lo=0.005, hi=0.3, display="mm"),
    Param("m_plate", 29.8, "kg", "ring-plate mass", T1, lo=0.0, lo_open=True),
    Param("J_plate", 0.973, "kg.m2", "ring-plate inertia about its axis (z)", T1, lo=0.0, lo_open=True),
    Param("m_bearing", 3.52, "kg", "eccentric-bearing ('tumbler') mass, one per plate and crank: its "
          "centre orbits at e", T1, lo=0.0),
    Param("m_out", 38.76, "kg", "output shaft mass with its gear", T1, lo=0.0, lo_open=True),
    Param("J_out", 0.194, "kg.m2", "output shaft inertia about its axis", T1, lo=0.0, lo_open=True),
    Param("J_out_tilt", 0.191, "kg.m2", "output shaft inertia about a transverse axis (tilting)", T1,
          lo=0.0, lo_open=True),
    Param("J_crank", 0.0005, "kg.m2", "crankshaft inertia about its axis (each; the table lists the support "
          "shaft's)", T1 + "; flagged: a solid 40 mm radius shaft would have about 16x more", lo=0.0, lo_open=True),
    Param("J_in_extra", 0.005, "kg.m2", "motor rotor inertia on the input crankshaft",
          "chosen: a servo motor of about 15 kW (the rated 4 kN*m at 1500/25.5 r/min)", lo=0.0),
    Param("counterweights", 1, "", "1: the four counterweights of the two-plane balance (reducer-fmu "
          "counterweights ringplate); 0: none", "the source balances with four counterweights",
          lo=0, hi=1, integer=True),
    Param("m_counterweight", 1.52, "kg", "mass of each counterweight (the radius follows from the balance)",
          T1, lo=0.0, lo_open=True),
    Param("k_mesh", 1.4e9, "N/m", "mean mesh stiffness of each internal pair along the line of action", T1,
          lo=1e6, hi=1e12),
    Param("k_var", 0.1, "1", "mesh-stiffness fluctuation amplitude over the mesh cycle (fraction of the mean)",
          "chosen: the table gives only the mean", lo=0.0, hi=0.9),
    helix_slope_param(),
    Param("te_amp", 3e-6, "m", "static transmission error of each internal pair, amplitude at the mesh "
          "frequency (along the line of action)", "chosen: about half the tooth-to-tooth composite error "
          "of an ISO 1328 grade-6 gear of module 4", lo=0.0, hi=1e-4, display="um"),
    Param("backlash_extra", 0.0, "m", "backlash from tooth-thickness tolerances, on top of the geometric "
          "backlash of the centre distance e against the zero-backlash distance of x1, x2",
          "chosen: 0 (the table's profile shifts already give about 34 um)", lo=0.0, hi=1e-3, display="um"),
    Param("zeta_mesh", 0.05, "1", "mesh damping ratio", "typical mesh damping ratio 0.05 (Kahraman & Singh "
          "1990)", lo=0.0, hi=1.0),
    Param("k_ecc_bearing", 5e8, "N/m", "eccentric (planetary) bearing stiffness", T1, lo=1e5, hi=1e12),
    Param("k_plate", 2e9, "N/m", "ring-plate compliance between a bearing bore and the gear, as a stiffness",
          "chosen: a 30 mm steel web, E A / L over 100 mm", lo=1e5, hi=1e13),
    Param("k_housing", 5e8, "N/m", "housing-bearing stiffness of each crankshaft bearing",
          "chosen: the eccentric bearings' class (not in the table)", lo=1e5, hi=1e12),
    Param("k_out_bearing", 3e8, "N/m", "housing-bearing stiffness of each output-shaft bearing",
          T1 + ": uncertain, 0.9e8-9e8; chosen near the geometric mean", lo=1e5, hi=1e12),
    Param("zeta_bearing", 0.02, "1", "bearing damping ratio", BEARING_DAMPING_SOURCE, lo=0.0, hi=1.0),
    windup_param(0.05, WINDUP_SOURCE),
    Param("de_in1", 0.0, "m", "run-out error of the input crank's plate-1 eccentric (radius error)",
          "chosen: 0 (an error study parameter)", lo=-1e-3, hi=1e-3, display="um"),
    Param("de_in2", 0.0, "m", "run-out error of the input crank's plate-2 eccentric", "chosen: 0",
          lo=-1e-3, hi=1e-3, display="um"),
    Param("de_s1", 0.0, "m", "run-out error of the support crank's plate-1 eccentric", "chosen: 0",
          lo=-1e-3, hi=1e-3, display="um"),
    Param("de_s2", 0.0, "m", "run-out error of the support crank's plate-2 eccentric", "chosen: 0",
          lo=-1e-3, hi=1e-3, display="um"),
    Param("dphi_s1", 0.0, "rad", "indexing error of the support crank's plate-1 eccentric", "chosen: 0",
          lo=-0.1, hi=0.1, display="deg"),
    Param("dphi_s2", 0.0, "rad", "indexing error of the support crank's plate-2 eccentric", "chosen: 0",
          lo=-0.1, hi=0.1, display="deg"),
    Param("gravity", 0, "", "1: gravity along -y on every body; 0: off", "chosen: off (the source's model "
          "has no gravity)", lo=0, hi=1, integer=True),
) + torque_ratings(
    4000.0, "rated output torque about 4.0 kN*m (double-ring-plate reducer, Trans. Tianjin Univ. 2007, Table 1)",
    12000.0, "chosen: 3 x rated, as for the planetaries (a rated load applied as a step overshoots "
    "to about 2 x)")


def pair(p: dict) -> InternalPair:
    return InternalPair(p["z1"], p["z2"], p["module"], p["alpha"], p["x1"], p["x2"])


def phases(p: dict) -> tuple:
    """Eccentric phases of plates 1 and 2 (on both crankshafts) from the
    crank angle's zero, plate 1's eccentrics pointing at the support crank [rad]."""
    return 0.0, phase_difference(p["z2"], p["phase_teeth"])


def check(p: dict) -> InternalPair:
    """The checks of a parameter set that the ranges cannot make: the ratio
    against the teeth, a centre distance with involute contact and no
    interference, and a linkage that is not singular anywhere in a revolution."""
    gp = pair(p)
    if p["z2"] - p["z1"] < 1:
        raise ParameterError("z2", p["z2"], f"> z1 = {p['z1']} (an internal gear with more teeth)")
    if abs(p["ratio"] - gp.ratio) > 1e-9 * abs(gp.ratio):
        raise ParameterError("ratio", p["ratio"], f"{{{gp.ratio:.12g}}} (calculated from the tooth counts)")
    rb1, rb2 = gp.base_radii
    if p["e"] <= (rb2 - rb1) * 1.0001:
        raise ParameterError("e", p["e"], f"> r_b2 - r_b1 = {(rb2 - rb1) * 1e3:.4g} mm (involute contact)")
    a0 = gp.zero_backlash_centre_distance
    if p["e"] > a0:
        raise ParameterError("e", p["e"], f"<= {a0 * 1e3:.5g} mm, the zero-backlash centre distance of "
                             "x1, x2 (beyond it the teeth interfere)")
    sigma, theta = dead_point_margin(phases(p), p["A"], p["A_s"])
    if sigma < DEAD_POINT_MARGIN:
        raise ParameterError(
            "phase_teeth", p["phase_teeth"],
            f"a phase difference that keeps the two parallelograms' dead points apart: at "
            f"{math.degrees(phases(p)[1]):.4f} deg the rigid linkage is singular at crank angle "
            f"{math.degrees(theta):.2f} deg (smallest singular value {sigma:.2e} < {DEAD_POINT_MARGIN:g}: "
            f"both plates at a dead point, the support crankshaft undetermined)")
    return gp


class Layout(dict):
    """Named DOFs and elements of the built model (see the module docstring)."""


def _shaft(b, name, m, J_tilt, L, J_rot, prescribed=False):
    """A rigid shaft: its rotation and the x, y of its two bearing stations
    (a at z = -L/2, b at +L/2). In station coordinates the lateral mass is
    m/4 + J_tilt/L^2 on each station and m/4 - J_tilt/L^2 between them."""
    th = b.body(name, J_rot, prescribed=prescribed)
    st = {k: b.body(f"{name}.{k}", m / 4 + J_tilt / L ** 2) for k in ("xa", "ya", "xb", "yb")}
    b.mass_coupling(st["xa"], st["xb"], m / 4 - J_tilt / L ** 2)
    b.mass_coupling(st["ya"], st["yb"], m / 4 - J_tilt / L ** 2)
    return th, st


def _at(st, z, L):
    """Terms of a shaft's lateral displacement at axial position z from its
    stations: ([(x_a, .), (x_b, .)], [(y_a, .), (y_b, .)])."""
    ca, cb = (L / 2 - z) / L, (z + L / 2) / L
    return ([(st["xa"], ca), (st["xb"], cb)], [(st["ya"], ca), (st["yb"], cb)])


def _bending_stiffness(p):
    """Crankshaft bending at an eccentric: a simply supported shaft of radius
    r_crank over L_crank loaded at the plate's plane, 3 E I L / (a^2 b^2)."""
    L, r = p["L_crank"], p["r_crank"]
    a = L / 2 - p["s_plates"] / 2
    I = math.pi * r ** 4 / 4
    return 3 * STEEL_E * I * L / (a * a * (L - a) ** 2)


def series(*k):
    return 1.0 / sum(1.0 / x for x in k)


def build(values: dict | None = None, *, integrator: str = "dopri5"):
    """Compile the ring-plate model from parameter overrides (SI units)."""
    p = resolve(PARAMS + CONTRACT_PARAMS, values)
    check_ratings(p)
    gp = check(p)
    for name, lo in (("s_plates", p["L_crank"]), ("s_plates", p["L_out"])):
        if p["s_plates"] >= lo:
            raise ParameterError(name, p[name], f"< {lo:g} m (the plates lie between the bearings)")
    lm1 = flange_free(p)
    e = p["e"]
    phi = tuple(ph + p["theta0"] for ph in phases(p))     # the crank DOF is zero at the assembly
    z_pl = (-p["s_plates"] / 2, p["s_plates"] / 2)
    rb1, rb2 = gp.base_radii
    b = ModelBuilder("RingPlateReducer", scales(p))
    lay = Layout()
    m_crank = math.pi * p["r_crank"] ** 2 * p["L_crank"] * RHO_STEEL
    J_crank_tilt = m_crank * (3 * p["r_crank"] ** 2 + p["L_crank"] ** 2) / 12
    th_in, st_in = _shaft(b, "input", m_crank, J_crank_tilt, p["L_crank"], p["J_crank"] + p["J_in_extra"],
                          prescribed=p["drive_mode"] == 1)
    th_s, st_s = _shaft(b, "support", m_crank, J_crank_tilt, p["L_crank"], p["J_crank"])
    m_pl = p["m_plate"] + 2 * p["m_bearing"]       # the bearings' centres move with the plate's bores
    J_pl = p["J_plate"] + p["m_bearing"] * (p["A"] ** 2 + p["A_s"] ** 2)
    plates = []
    for k in (1, 2):
        plates.append(tuple(b.body(f"plate{k}.{c}", mm) for c, mm in (("x", m_pl), ("y", m_pl), ("g", J_pl))))
    J_fl = p["J_out"] + (p["J_load"] if lm1 else 0.0)
    th_o, st_o = _shaft(b, "output", p["m_out"], p["J_out_tilt"], p["L_out"], J_fl, prescribed=not lm1)
    if lm1:
        b.mark_load_inertia(th_o, p["J_load"])
    lay.update(input=th_in, support=th_s, output=th_o, stations={"input": st_in, "support": st_s,
                                                                  "output": st_o}, plates=plates)
    zb = p["zeta_bearing"]
    housing = []
    for name, st, k, m_st in (("input", st_in, p["k_housing"], m_crank / 2),
                              ("support", st_s, p["k_housing"], m_crank / 2),
                              ("output", st_o, p["k_out_bearing"], p["m_out"] / 2)):
        for side in ("a", "b"):
            housing.append(b.radial_bearing(f"{name}.bearing_{side}", [(st["x" + side], 1.0)],
                                            [(st["y" + side], 1.0)], k, damping=2 * zb * math.sqrt(k * m_st)))
    lay["housing"] = tuple(housing)
    k_ecc = series(p["k_ecc_bearing"], _bending_stiffness(p), p["k_plate"])
    ecc = {}
    for k, ((X, Y, gam), ph, z) in enumerate(zip(plates, phi, z_pl), start=1):
        for crank, th, st, arm, de, dph in (("in", th_in, st_in, -p["A"], p[f"de_in{k}"], 0.0),
                                            ("s", th_s, st_s, p["A_s"], p[f"de_s{k}"], p[f"dphi_s{k}"])):
            sx, sy = _at(st, z, p["L_crank"])
            # bore centre relative to the crank axis: (X, Y + arm gamma) + e (cos, sin) phase
            ecc[f"{crank}{k}"] = b.eccentric(
                f"ecc.{crank}{k}", [(X, 1.0)] + [(d, -c) for d, c in sx],
                [(Y, 1.0), (gam, arm)] + [(d, -c) for d, c in sy], th, e + de, k_ecc,
                phase=ph + dph, offset=(e * math.cos(ph), e * math.sin(ph)),
                damping=2 * zb * math.sqrt(k_ecc * m_pl / 2))
    lay["ecc"] = ecc
    k_mean = p["k_mesh"]
    m_e = 1.0 / (1.0 / m_pl + rb1 ** 2 / J_fl)
    # m_e = m_pl J_fl / (J_fl + rb1^2 m_pl) with J_fl = J_out + J_load
    m_e_law = (m_pl * p["J_out"], m_pl, p["J_out"] + rb1 ** 2 * m_pl, 1.0) if lm1 else None
    meshes = []
    for k, ((X, Y, gam), ph, z) in enumerate(zip(plates, phi, z_pl), start=1):
        ox, oy = _at(st_o, z, p["L_out"])
        phase_terms = [(th_in, float(p["z2"])), (gam, -float(p["z2"]))]
        ripple = [(1.0, p["k_var"], 0.0)] if p["k_var"] > 0 else []
        te = [(phase_terms, 1.0, p["te_amp"], 0.0)] if p["te_amp"] > 0 else []
        meshes.append(b.orbit_mesh(
            f"mesh{k}", [(th_o, rb1), (gam, -rb2)],
            ([(X, 1.0)] + [(d, -c) for d, c in ox], e * math.cos(ph)),
            ([(Y, 1.0)] + [(d, -c) for d, c in oy], e * math.sin(ph)),
            ([(th_in, 1.0)], ph), (rb1, rb2), e, Curve.linear(k_mean),
            backlash=gp.backlash(e) + p["backlash_extra"], damping=2 * p["zeta_mesh"] * math.sqrt(k_mean * m_e),
            damping_inertia=m_e_law, phase=phase_terms, order=float(p["z2"]), ripple=ripple, te=te, deflection_scale=1e-6,
            onset=p["helix_slope"]))
    lay["meshes"] = tuple(meshes)
    tune_helix_slope(b, p, meshes)
    cws, cw_stations = [], []
    for cw in counterweight_set(p) if p["counterweights"] else ():
        th, st = (th_in, st_in) if cw.crank == "input" else (th_s, st_s)
        side = "a" if cw.plane == "I" else "b"
        cws.append(b.unbalance(f"cw.{cw.crank}.{cw.plane}", th, cw.mass, cw.radius, phase=cw.phase + p["theta0"],
                               centre=(st["x" + side], st["y" + side])))
        cw_stations.append((st["y" + side], cw.mass))
    lay["counterweights"] = tuple(cws)
    if p["gravity"]:
        for X, Y, gam in plates:
            b.constant_force(Y, -m_pl * G)
        for st, m in ((st_in, m_crank), (st_s, m_crank), (st_o, p["m_out"])):
            b.constant_force(st["ya"], -m * G / 2)
            b.constant_force(st["yb"], -m * G / 2)
        for y_station, m in cw_stations:
            b.constant_force(y_station, -m * G)
    N = gp.ratio
    kin = np.zeros(b.n_dof)
    kin[th_in] = kin[th_s] = N
    kin[th_o] = 1.0
    orbits = [Orbit(X, Y, th_in, e, ph) for (X, Y, _), ph in zip(plates, phi)]
    excitations = [Excitation("input rotation", 1.0), Excitation("output rotation", 1.0 / abs(N)),
                   Excitation("mesh", float(p["z2"]))]
    add_bench_damping(b, p, th_in, th_o, N)
    return compile_with_windup_damper(b, p, ports={"input": th_in, "flange": th_o}, ratio=N,
                                      kinematics=kin, excitations=excitations, params=p, layout=lay,
                                      integrator=integrator, orbits=orbits)


def counterweight_set(p: dict) -> list:
    """The four counterweights of resolved parameters ``p`` (two-plane balance)."""
    return counterweights(m_plate=p["m_plate"], m_bearing=p["m_bearing"], e=p["e"], phases=phases(p),
                          z_plates=(-p["s_plates"] / 2, p["s_plates"] / 2), z_I=-p["L_crank"] / 2,
                          z_II=p["L_crank"] / 2, mass=p["m_counterweight"])


def balance(values: dict | None = None, speed_rpm: float = 1500.0) -> dict:
    """The two-plane balance of resolved parameters: each plate's rotating
    inertia force per crank at ``speed_rpm``, the four counterweights (SI and
    display units) and the resultant force and moment left on each crank."""
    p = resolve(PARAMS + CONTRACT_PARAMS, values)
    check(p)
    w = speed_rpm * RPM
    ph = phases(p)
    z_pl = (-p["s_plates"] / 2, p["s_plates"] / 2)
    m_k = 0.5 * p["m_plate"] + p["m_bearing"]
    forces = [{"plate": k + 1, "z_mm": 1e3 * z, "phase_deg": math.degrees(a), "mass_kg": m_k,
               "force_N": m_k * p["e"] * w * w} for k, (a, z) in enumerate(zip(ph, z_pl))]
    cws = counterweight_set(p)
    rows = [{"crank": c.crank, "plane": c.plane, "z_mm": 1e3 * c.z, "mass_kg": c.mass,
             "radius_mm": 1e3 * c.radius, "phase_deg": math.degrees(c.phase), "m_r_kg_mm": 1e3 * c.moment,
             "force_N": c.moment * w * w} for c in cws]
    residual = []
    for crank in ("input", "support"):
        F = sum(m_k * p["e"] * np.exp(1j * a) for a in ph) + \
            sum(c.moment * np.exp(1j * c.phase) for c in cws if c.crank == crank)
        M = sum(m_k * p["e"] * np.exp(1j * a) * z for a, z in zip(ph, z_pl)) + \
            sum(c.moment * np.exp(1j * c.phase) * c.z for c in cws if c.crank == crank)
        residual.append({"crank": crank, "force_N": abs(F) * w * w, "moment_Nm": abs(M) * w * w})
    return {"speed_rpm": speed_rpm, "phase_difference_deg": math.degrees(ph[1]),
            "inertia_forces_per_crank": forces, "counterweights": rows, "residual": residual}


# ---- outputs --------------------------------------------------------------
def _force(key, i=None):
    return element_output(lambda model: model.layout[key] if i is None else model.layout[key][i], EL_FORCE)


def _ecc_force(name):
    return element_output(lambda model: model.layout["ecc"][name], EL_FORCE)


def _housing(i):
    return element_output(lambda model: model.layout["housing"][i], EL_FORCE)


def _housing_z(model):
    p = model.params
    return [z for L in (p["L_crank"], p["L_crank"], p["L_out"]) for z in (-L / 2, L / 2)]


def _housing_list(model):
    return list(model.layout["housing"])


def _shaking(column, weights):
    """A resultant of the housing-bearing reactions on the housing about the
    housing origin (plates' mid-plane on the output axis): force x, y
    (weights 1) or moment about x (-z F_y) and y (z F_x)."""
    return element_sum(_housing_list, column, weights)


SHAKING = (("Fx", "N", "shaking force on the housing, x", _shaking(EL_FX, lambda m: [1.0] * 6)),
           ("Fy", "N", "shaking force on the housing, y", _shaking(EL_FY, lambda m: [1.0] * 6)),
           ("Mx", "N.m", "shaking moment on the housing about x",
            _shaking(EL_FY, lambda m: [-z for z in _housing_z(m)])),
           ("My", "N.m", "shaking moment on the housing about y", _shaking(EL_FX, _housing_z)))


def shaking(model, state) -> tuple:
    """(F_x, F_y, M_x, M_y) [N, N*m] at ``state``: the four SHAKING outputs."""
    return tuple(out(model, state) for *_, out in SHAKING)


load_sharing = peak_share(lambda m: list(m.layout["meshes"]), EL_FORCE)
crank_angle = angle(lambda m: m.layout["input"], lambda m: m.params["theta0"])


OUTPUTS = (
    Output("mesh1.F", "N", "plate 1 mesh force along the line of action (positive: forward drive flank)",
           _force("meshes", 0)),
    Output("mesh2.F", "N", "plate 2 mesh force along the line of action", _force("meshes", 1)),
    *(Output(f"ecc.{n}.F", "N", f"eccentric-bearing reaction, {'input' if n[0] == 'i' else 'support'} crank, "
             f"plate {n[-1]} (magnitude)", _ecc_force(n)) for n in ("in1", "in2", "s1", "s2")),
    *(Output(f"housing.{s}.F", "N", f"housing-bearing reaction, {s.replace('_', ' ')} (magnitude)", _housing(i))
      for i, s in enumerate(("input_a", "input_b", "support_a", "support_b", "output_a", "output_b"))),
    *(Output(f"shaking.{n}", unit, text, out) for n, unit, text, out in SHAKING),
    Output("load_sharing", "1", "load-sharing factor: larger plate mesh force / mean of both", load_sharing),
    Output("crank_angle", "rad", "input crank angle, 0..2 pi (plate 1's eccentrics towards the support crank "
           "at 0)", crank_angle, display="deg"),
)

BENCH_OUTPUTS = tuple(o.name for o in OUTPUTS)

SPEC = ReducerSpec(
    name="ringplate", fmu_name="RingPlateReducer",
    description="Double-ring-plate reducer: two parallelograms of ring-plates on input and support "
                "crankshafts, internal involute meshes whose line of action turns with the crank, "
                "eccentric and housing bearings, crankshaft bending, counterweights; 21-DOF planar model",
    params=PARAMS, build=build, outputs=OUTPUTS,
    default_speed_rpm=1500.0, default_load_nm=4000.0,
    bench_outputs=BENCH_OUTPUTS,
    bench_J_load=0.5,
    bench_J_load_source="chosen: a bench flywheel; the reducer reflects about 5 kg*m^2 to its output, and "
                        "with the contract's 0.05 kg*m^2 the light flange rattles in the backlash at the dead "
                        "points without settling (docs/ringplate.md)",
    bench_start=2,
    bench_start_source="chosen: the periodic steady state; from the static equilibrium the plates' inertia "
                       "forces at speed ring for over 1 s and overload the reducer at its rated bench "
                       "(12.3 kN*m against a 12 kN*m peak)",
    default_tol=1e-5,
    default_tol_source="measured (DOPRI5) against DOPRI5 at tol 1e-9 over the rated bench's second (1500 rpm, "
                       "4 kN m) and at 300 rpm: TE and every output's p-p within 0.02 %, each output within "
                       "0.2 % of its p-p at every 0.1 ms; at light load (400 N m) the plates rattle and no "
                       "tolerance follows the trajectory (1e-6 and 1e-5 both 8-10 % off in TE p-p over "
                       "0.5 s) (docs/performance.md)",
    balance=balance,
)
