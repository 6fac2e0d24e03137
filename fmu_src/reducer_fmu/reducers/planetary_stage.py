"""One planetary stage laid out with the engine's components: Lin & Parker's
translational-torsional model, written in the frame that turns with the
carrier's *actual* angle.

Coordinates of a stage with prefix ``p`` (all added to one ModelBuilder):

- rotations ``p.sun.th``, ``p.carrier.th``, ``p.ring.th``, ``p.planetN.th``:
  absolute angles [rad], counter-clockwise positive for every member;
- translations ``*.x``, ``*.y`` [m] of each member's centre in the carrier
  frame; planet translations are measured from their pins.

Mesh deflections (compression positive, transverse plane; planet n at
position angle psi_n, transverse working pressure angles a of the sun pair
and a_r of the ring pair, cos a_r = (r_br - r_bp)/R at the planets' orbit
radius R). The unit vectors
are the directions in which sun and ring push the planet, and the rotation
terms follow from the contact points' motion:

    sun-planet   d = -(x_s - x_n) sin(psi_n - a) + (y_s - y_n) cos(psi_n - a)
                     + r_bs (th_s - th_c) + r_bp (th_n - th_c)
    ring-planet  d = -(x_r - x_n) sin(psi_n + a_r) + (y_r - y_n) cos(psi_n + a_r)
                     + r_br (th_r - th_c) - r_bp (th_n - th_c)

With the ring held, rigid kinematics give w_s / w_c = 1 + r_br / r_bs
(= 1 + z_r / z_s), and under load both meshes of a planet carry the same force.
Each member's rotation enters relative to the carrier, r (th - th_c), so the
driving side's speed that the mesh-loss law sees (the terms marked as
driving: the sun in the sun mesh, the planet in the ring mesh) is its speed in
the carrier frame, where the mesh power flows: the stage then has Willis'
efficiency (1 + eta_sp eta_rp z_r/z_s)/(1 + z_r/z_s) (tested).

Inertia in the turning frame: the carrier's rotation carries the planets'
orbital inertia N m_p R^2, and each planet's tangential translation is coupled
to it by the constant mass m_p R (the Euler and Coriolis reactions of the
orbit); the engine adds Coriolis and centrifugal forces from the actual
carrier speed (docs/engine.md, rotating frames). The mean mesh stiffnesses
passed here are transverse values. With ``axial`` each member also moves
along the axis (z, absolute): a helix turns an axial shift of a member into a
shift of its flanks, so the sun mesh gains +tan(beta_b) (z_s - z_p) and the
ring mesh -tan(beta_b) (z_r - z_p) (beta_b signed by the sun's hand; the
planet has the other hand, the ring the planet's); the mesh force then
thrusts each member axially by F tan(beta_b), and axial supports carry it.
Tilting is not modelled.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..engine.builder import Curve, ModelBuilder, rectangular_mesh_stiffness
from .gear_geometry import contact_line_ripple
from .tooth_contact import MicroGeometry, crowned_mesh


@dataclass
class StageSpec:
    """Physical data of one stage (SI units)."""

    n_planets: int
    r_bs: float                 # base radii [m] (r_br = r_bs + 2 r_bp for standard gearing)
    r_bp: float
    r_br: float
    alpha_t: float              # transverse working pressure angle [rad]
    m_s: float                  # masses [kg]
    m_p: float
    m_c: float
    m_r: float
    I_s: float                  # inertias about the own axis [kg m^2]
    I_p: float
    I_c: float
    I_r: float
    k_sp: float                 # mean transverse mesh stiffness [N/m]
    k_rp: float
    k_bearing: float            # carrier-planet bearing [N/m]
    k_sun: float                # sun centre support [N/m]
    k_carrier: float            # carrier centre support [N/m]
    k_ring: float               # ring-housing support, translation [N/m]
    k_ring_tors: float          # ring-housing support, rotation [N m/rad]
    k_sun_tors: float = 0.0     # sun-housing rotation [N m/rad] (0: free)
    k_carrier_tors: float = 0.0
    z_s: int = 0                # teeth (for mesh phases; 0 = no stiffness ripple)
    z_r: int = 0
    zeta_mesh: float = 0.0      # mesh damping ratio
    zeta_bearing: float = 0.0   # bearing/support damping ratio (on the member's mass)
    backlash: float = 0.0       # along the line of action [m]
    helix_slope: float = 0.0    # helix slope deviation, the meshes' contact onset width [m]
    contact_ratio_sp: float = 0.0   # transverse contact ratio eps_alpha (0: constant stiffness)
    contact_ratio_rp: float = 0.0
    overlap_sp: float = 0.0     # overlap ratio eps_beta (0: spur, rectangular wave)
    overlap_rp: float = 0.0
    n_harmonics: int = 6
    te_amp: float = 0.0         # transmission error, first mesh harmonic, every mesh [m]
    te_gamma_sr: float = 0.0    # ring-mesh TE phase against the sun meshes [rad]
    te_stage_phase: float = 0.0  # TE phase of the whole stage [rad]
    planet_angles: tuple = ()   # default: equally spaced
    pin_errors: tuple = ()      # per planet (dx, dy) of the pin in the carrier frame [m]
    # geometric eccentricities [m] of the pitch circles against the rotation
    # axes, at their phase on the member (angle from the member's zero) [rad]
    ecc_sun: float = 0.0
    ecc_sun_phase: float = 0.0
    ecc_ring: float = 0.0
    ecc_ring_phase: float = 0.0
    ecc_planet: float = 0.0     # every planet alike, each at its own phase
    ecc_planet_phase: float = 0.0
    ecc_carrier: float = 0.0    # pin circle off the carrier's axis: every pin shifted alike
    ecc_carrier_phase: float = 0.0
    # cumulative pitch deviation over a turn, p-p on the reference circle [m]
    # (the long wave: F_p/2 sin(tooth angle + phase) on the member's own angle)
    pitch_sun: float = 0.0
    pitch_sun_phase: float = 0.0
    pitch_ring: float = 0.0
    pitch_ring_phase: float = 0.0
    pitch_planet: float = 0.0   # every planet alike
    pitch_planet_phase: float = 0.0
    # flank micro-geometry of the sun-planet and ring-planet meshes
    # (tooth_contact; a stiffening curve, its ripple taken at force_ref [N])
    micro_sp: MicroGeometry = field(default_factory=MicroGeometry)
    micro_rp: MicroGeometry = field(default_factory=MicroGeometry)
    force_ref: float = 0.0
    # housing section around the ring (0: rigid housing, the ring supported on
    # the ground): mass [kg], translation mounting to the ground [N/m] and
    # its damping ratio on the section's mass; its rotation is the DOF
    # ``housing_th`` that add_stage is given (shared by the stages)
    m_housing: float = 0.0
    k_mount: float = 0.0
    zeta_mount: float = 0.0
    # axial motion (z of every member, along the axis; with axial=True): the
    # helix's axial mesh force through tan(helix_base) [rad, signed by the
    # sun's hand], axial supports of sun, carrier, ring to the housing and of
    # each planet on its pin [N/m]
    axial: bool = False
    helix_base: float = 0.0
    k_axial_sun: float = 0.0
    k_axial_carrier: float = 0.0
    k_axial_ring: float = 0.0
    k_axial_planet: float = 0.0
    efficiency: float = 1.0
    sun_prescribed: bool = False
    carrier_prescribed: bool = False

    @property
    def orbit_radius(self) -> float:
        return (self.r_bs + self.r_bp) / math.cos(self.alpha_t)

    @property
    def angles(self) -> list:
        return list(self.planet_angles) or [2 * math.pi * n / self.n_planets for n in range(self.n_planets)]


@dataclass
class StageDofs:
    sun: tuple
    carrier: tuple
    ring: tuple
    planets: list
    meshes_sp: list = field(default_factory=list)
    meshes_rp: list = field(default_factory=list)
    housing: tuple | None = None     # housing section (x, y in the carrier frame, shared rotation)
    axial: dict | None = None        # member name -> its z DOF (with StageSpec.axial)


def mesh_stiffness_wave(k_mean: float, contact_ratio: float, n_harmonics: int, phase: float,
                        overlap: float = 0.0):
    """Mesh stiffness over the mesh cycle with the mean ``k_mean``: for a
    helical pair (``overlap`` = eps_beta > 0, ``contact_ratio`` = eps_alpha)
    in proportion to the total contact-line length
    (gear_geometry.contact_line_ripple); for a spur pair the rectangular wave
    between floor(eps) and floor(eps)+1 tooth pairs. Returns (k_mean, ripple)
    for ModelBuilder.element."""
    if contact_ratio <= 0.0:
        return k_mean, []
    if overlap > 0.0:
        return k_mean, contact_line_ripple(contact_ratio, overlap, n_harmonics, phase)
    n = math.floor(contact_ratio)
    frac = contact_ratio - n
    if frac == 0.0:
        return k_mean, []
    k_pair = k_mean / contact_ratio
    km, ripple = rectangular_mesh_stiffness(1.0 + frac, n * k_pair, (n + 1) * k_pair, n_harmonics, phase)
    return km, ripple


def add_stage(b: ModelBuilder, prefix: str, s: StageSpec, housing_th: int | None = None) -> StageDofs:
    """Lay out one stage; returns its DOF indices ((x, y, th) per member).
    With ``s.m_housing`` > 0 the ring sits in a housing section (x, y in the
    carrier frame like every member, on its mounting to the ground) whose
    rotation is ``housing_th``; else on the ground."""
    def member(name, m, I, prescribed=False):
        return (b.body(f"{prefix}.{name}.x", m), b.body(f"{prefix}.{name}.y", m),
                b.body(f"{prefix}.{name}.th", I, prescribed=prescribed))

    N, R, psis = s.n_planets, s.orbit_radius, s.angles
    sun = member("sun", s.m_s, s.I_s, s.sun_prescribed)
    carrier = member("carrier", s.m_c, s.I_c + N * s.m_p * R ** 2, s.carrier_prescribed)
    ring = member("ring", s.m_r, s.I_r)
    planets = [member(f"planet{n + 1}", s.m_p, s.I_p) for n in range(N)]
    th_c = carrier[2]
    frame = [(th_c, 1.0)]
    for (x, y, _), m in ((sun, s.m_s), (carrier, s.m_c), (ring, s.m_r)):
        b.rotating_frame(x, y, m, frame)
    for (x, y, _), psi in zip(planets, psis):
        b.rotating_frame(x, y, s.m_p, frame, at=(R * math.cos(psi), R * math.sin(psi)))
        b.mass_coupling(th_c, x, -s.m_p * R * math.sin(psi))   # orbit's tangential direction
        b.mass_coupling(th_c, y, s.m_p * R * math.cos(psi))

    def c(k, m):
        return 2.0 * s.zeta_bearing * math.sqrt(k * m)

    # the centre members' supports are housing-fixed while their translations
    # are measured in the carrier frame: damped on the inertial velocity
    b.radial_bearing(f"{prefix}.sun.support", [(sun[0], 1.0)], [(sun[1], 1.0)], s.k_sun,
                     damping=c(s.k_sun, s.m_s), frame=frame)
    b.radial_bearing(f"{prefix}.carrier.support", [(carrier[0], 1.0)], [(carrier[1], 1.0)],
                     s.k_carrier, damping=c(s.k_carrier, s.m_c), frame=frame)
    housing = None
    if s.m_housing > 0.0:
        if housing_th is None:
            raise ValueError(f"{prefix}: a housing section needs the housing rotation DOF")
        housing = (b.body(f"{prefix}.housing.x", s.m_housing), b.body(f"{prefix}.housing.y", s.m_housing),
                   housing_th)
        b.rotating_frame(housing[0], housing[1], s.m_housing, frame)
        b.radial_bearing(f"{prefix}.housing.mount", [(housing[0], 1.0)], [(housing[1], 1.0)], s.k_mount,
                         damping=2.0 * s.zeta_mount * math.sqrt(s.k_mount * s.m_housing), frame=frame)
    # ring on the housing (or the ground): relative deflection, damped on the
    # relative inertial velocity (the frame term of a pair in one turning frame)
    hx = [(housing[0], -1.0)] if housing else []
    hy = [(housing[1], -1.0)] if housing else []
    b.radial_bearing(f"{prefix}.ring.support", [(ring[0], 1.0)] + hx, [(ring[1], 1.0)] + hy, s.k_ring,
                     damping=c(s.k_ring, s.m_r), frame=frame)
    b.element(f"{prefix}.ring.torsion", [(ring[2], 1.0, True)] + ([(housing_th, -1.0, False)] if housing else []),
              Curve.linear(s.k_ring_tors), damping=2.0 * s.zeta_bearing * math.sqrt(s.k_ring_tors * s.I_r))
    if s.k_sun_tors > 0 and not s.sun_prescribed:
        b.element(f"{prefix}.sun.torsion", [(sun[2], 1.0, True)], Curve.linear(s.k_sun_tors))
    if s.k_carrier_tors > 0 and not s.carrier_prescribed:
        b.element(f"{prefix}.carrier.torsion", [(th_c, 1.0, True)], Curve.linear(s.k_carrier_tors))

    # the planet sits at the sun pair's centre distance R, so the ring pair
    # works at the pressure angle of that distance: cos a_rp = (r_br - r_bp)/R
    # (= alpha_t only for r_br = r_bs + 2 r_bp, i.e. without profile shift)
    if not s.r_br - s.r_bp < R:
        raise ValueError(f"{prefix}: ring base radius {s.r_br!r} m leaves no involute contact at the "
                         f"planets' orbit radius {R!r} m (need r_br - r_bp < R)")
    alpha_rp = math.acos((s.r_br - s.r_bp) / R)
    errs = list(s.pin_errors) or [(0.0, 0.0)] * N
    cx, cy = s.ecc_carrier * math.cos(s.ecc_carrier_phase), s.ecc_carrier * math.sin(s.ecc_carrier_phase)
    errs = [(ex + cx, ey + cy) for ex, ey in errs]
    z = _axial(b, prefix, s) if s.axial else {}
    dofs = StageDofs(sun, carrier, ring, planets, housing=housing, axial=z or None)
    tb = math.tan(s.helix_base)
    m_eq_sp = 1.0 / (s.r_bs ** 2 / s.I_s + s.r_bp ** 2 / s.I_p)
    m_eq_rp = s.I_p / s.r_bp ** 2
    for n, ((xp, yp, thp), psi, (ex, ey)) in enumerate(zip(planets, psis, errs), start=1):
        # a pin error puts the pin (ex, ey) off its nominal place in the carrier frame
        b.radial_bearing(f"{prefix}.planet{n}.bearing", [(xp, 1.0), (carrier[0], -1.0)],
                         [(yp, 1.0), (carrier[1], -1.0)], s.k_bearing, offset=(-ex, -ey),
                         damping=c(s.k_bearing, s.m_p))
        sa, ca = math.sin(psi - s.alpha_t), math.cos(psi - s.alpha_t)
        sr, cr = math.sin(psi + alpha_rp), math.cos(psi + alpha_rp)
        # mesh phases [rad of mesh cycle]: teeth passing relative to the carrier;
        # planet n at psi_n meets the sun's teeth z_s psi_n later in the sun
        # meshes' phase z_s (th_s - th_c) and the ring's z_r psi_n earlier in the
        # ring meshes' phase z_r (th_c - th_r): opposite senses (Parker & Lin)
        curve_sp, rip_sp, te_mg_sp = _mesh_law(f"{prefix}.sun_planet{n}", s.k_sp, s.contact_ratio_sp, s.overlap_sp,
                                               s.micro_sp, s, s.z_s, s.z_s * psi)
        curve_rp, rip_rp, te_mg_rp = _mesh_law(f"{prefix}.ring_planet{n}", s.k_rp, s.contact_ratio_rp, s.overlap_rp,
                                               s.micro_rp, s, s.z_r, -s.z_r * psi)
        k_sp, k_rp = curve_sp.k[-1], curve_rp.k[-1]
        ph_sp = [(sun[2], float(s.z_s)), (th_c, -float(s.z_s))]
        ph_rp = [(th_c, float(s.z_r)), (ring[2], -float(s.z_r))]
        # TE: a sin(local mesh phase + phases)
        te_sp = [(ph_sp, 1.0, s.te_amp, -s.z_s * psi + s.te_stage_phase)] if s.te_amp > 0 and s.z_s else []
        te_rp = [(ph_rp, 1.0, s.te_amp, s.z_r * psi + s.te_gamma_sr + s.te_stage_phase)] \
            if s.te_amp > 0 and s.z_r else []
        te_sp += [(ph_sp, o, a, ph) for o, a, ph in te_mg_sp]
        te_rp += [(ph_rp, o, a, ph) for o, a, ph in te_mg_rp]
        # each member's rotation relative to the carrier
        rel_s, rel_r, rel_p = [(sun[2], 1.0), (th_c, -1.0)], [(ring[2], 1.0), (th_c, -1.0)], [(thp, 1.0), (th_c, -1.0)]
        te_sp += _eccentric_te(s.ecc_sun, s.ecc_sun_phase, rel_s, psi - s.alpha_t, 0.0)
        te_sp += _eccentric_te(s.ecc_planet, s.ecc_planet_phase, rel_p, psi - s.alpha_t, math.pi)
        te_rp += _eccentric_te(s.ecc_ring, s.ecc_ring_phase, rel_r, psi + alpha_rp, 0.0)
        te_rp += _eccentric_te(s.ecc_planet, s.ecc_planet_phase, rel_p, psi + alpha_rp, math.pi)
        # pitch deviations on the reference circle, along the line of action x cos(alpha_t)
        cos_at = math.cos(s.alpha_t)
        te_sp += _pitch_te(s.pitch_sun * cos_at, s.pitch_sun_phase, rel_s, psi, 1.0)
        te_sp += _pitch_te(s.pitch_planet * cos_at, s.pitch_planet_phase, rel_p, psi + math.pi, 1.0)
        te_rp += _pitch_te(s.pitch_ring * cos_at, s.pitch_ring_phase, rel_r, psi, 1.0)
        te_rp += _pitch_te(s.pitch_planet * cos_at, s.pitch_planet_phase, rel_p, psi, -1.0)
        # helix: an axial shift of a member is a rotation of its flanks; the
        # sun's hand gives +tan(beta_b) (z_s - z_p) in the sun mesh, the ring
        # (the planet's hand) -tan(beta_b) (z_r - z_p) in the ring mesh
        ax_sp = [(z["sun"], tb, False), (z[f"planet{n}"], -tb, False)] if z else []
        ax_rp = [(z["ring"], -tb, False), (z[f"planet{n}"], tb, False)] if z else []
        dofs.meshes_sp.append(b.element(
            f"{prefix}.sun_planet{n}",
            [(sun[0], -sa, True), (sun[1], ca, True), (xp, sa, False), (yp, -ca, False),
             (sun[2], s.r_bs, True), (th_c, -s.r_bs, True), (thp, s.r_bp, False), (th_c, -s.r_bp, False)]
            + ax_sp,
            curve_sp, backlash=s.backlash, efficiency=s.efficiency, onset=s.helix_slope,
            damping=2 * s.zeta_mesh * math.sqrt(k_sp * m_eq_sp),
            phase=ph_sp if rip_sp else None, ripple=rip_sp, te=te_sp, deflection_scale=1e-6))
        dofs.meshes_rp.append(b.element(
            f"{prefix}.ring_planet{n}",
            [(ring[0], -sr, False), (ring[1], cr, False), (xp, sr, True), (yp, -cr, True),
             (ring[2], s.r_br, False), (th_c, -s.r_br, False), (thp, -s.r_bp, True), (th_c, s.r_bp, True)]
            + ax_rp,
            curve_rp, backlash=s.backlash, efficiency=s.efficiency, onset=s.helix_slope,
            damping=2 * s.zeta_mesh * math.sqrt(k_rp * m_eq_rp),
            phase=ph_rp if rip_rp else None, ripple=rip_rp, te=te_rp, deflection_scale=1e-6))
    return dofs


def _axial(b: ModelBuilder, prefix: str, s: StageSpec) -> dict:
    """Axial DOFs (z [m], absolute: the carrier frame turns about z) of every
    member with their supports: sun, carrier and ring to the housing, each
    planet on its pin (relative to the carrier); damped by zeta_bearing on the
    member's mass."""
    masses = {"sun": s.m_s, "carrier": s.m_c, "ring": s.m_r}
    masses.update({f"planet{n + 1}": s.m_p for n in range(s.n_planets)})
    z = {name: b.body(f"{prefix}.{name}.z", m) for name, m in masses.items()}
    for name, k in (("sun", s.k_axial_sun), ("carrier", s.k_axial_carrier), ("ring", s.k_axial_ring)):
        if not k > 0:
            raise ValueError(f"{prefix}: axial support k_axial_{name} = {k!r} N/m must be > 0")
        b.element(f"{prefix}.{name}.axial", [(z[name], 1.0, True)], Curve.linear(k),
                  damping=2 * s.zeta_bearing * math.sqrt(k * masses[name]))
    if not s.k_axial_planet > 0:
        raise ValueError(f"{prefix}: k_axial_planet = {s.k_axial_planet!r} N/m must be > 0")
    for n in range(1, s.n_planets + 1):
        b.element(f"{prefix}.planet{n}.axial", [(z[f"planet{n}"], 1.0, True), (z["carrier"], -1.0, False)],
                  Curve.linear(s.k_axial_planet), damping=2 * s.zeta_bearing * math.sqrt(s.k_axial_planet * s.m_p))
    return z


def _mesh_law(name, k_mean, contact_ratio, overlap, micro, s, z, phase):
    """(curve, ripple, micro-geometry TE) of one mesh: the linear curve with
    the contact-line (or rectangular) wave for unmodified flanks, else the
    slice model of tooth_contact.crowned_mesh at the stage's force_ref."""
    if micro.is_zero:
        k, ripple = mesh_stiffness_wave(k_mean, contact_ratio if z else 0.0, s.n_harmonics, phase, overlap)
        return Curve.linear(k), ripple, []
    if not (z and contact_ratio >= 1.0):
        raise ValueError(f"{name}: flank micro-geometry needs the teeth and a contact ratio >= 1 "
                         f"(z = {z!r}, contact ratio = {contact_ratio!r})")
    if not s.force_ref > 0.0:
        raise ValueError(f"{name}: flank micro-geometry needs force_ref > 0 N (got {s.force_ref!r})")
    mc = crowned_mesh(k_mean, contact_ratio, overlap, micro, s.n_harmonics, phase, force_ref=s.force_ref)
    return mc.curve, mc.ripple, mc.te


def _pitch_te(f_p: float, phase: float, angle, direction: float, sign: float) -> list:
    """A member's cumulative pitch deviation (p-p ``f_p`` over a turn, along
    the line of action) as a once-per-turn TE of one mesh: the tooth at the
    member's own angle phi is displaced f_p/2 sin(phi + phase) in its
    direction of rotation (counter-clockwise). The tooth in contact lies in
    the carrier-frame ``direction`` from the member's centre, i.e. at
    phi = direction - rel, rel the member's rotation relative to the carrier
    (``angle``). A ccw displacement compresses the mesh when the member's
    rotation enters it positively (``sign`` +1: sun, ring, planet in the sun
    mesh), relieves it in the planet's ring mesh (-1).
    sign f_p/2 sin(direction - rel + phase) = f_p/2 sin(rel - direction - phase + pi (sign > 0))."""
    if f_p == 0.0:
        return []
    return [(angle, 1.0, 0.5 * f_p, -direction - phase + (math.pi if sign > 0 else 0.0))]


def _eccentric_te(e: float, phase: float, angle, direction: float, sign: float) -> list:
    """A member's eccentricity e [m] as a once-per-turn TE of one mesh: its
    pitch circle is offset by e (cos, sin)(angle + phase) in the carrier frame
    (``angle`` the member's rotation relative to the carrier), which moves the
    contact along the mesh's line of action, whose direction in the carrier
    frame is (-sin, cos)(``direction``): e sin(angle + phase - direction),
    negated (``sign`` = pi) for the planet, the pushed member."""
    if e == 0.0:
        return []
    return [(angle, 1.0, e, phase - direction + sign)]


def rigid_speeds(s: StageSpec, dofs: StageDofs, w_sun: float) -> dict:
    """Rigid-kinematic speeds of the stage's rotations with the ring held."""
    w_c = w_sun / (1.0 + s.r_br / s.r_bs)
    w_prel = -(s.r_bs / s.r_bp) * (w_sun - w_c)
    out = {dofs.sun[2]: w_sun, dofs.carrier[2]: w_c, dofs.ring[2]: 0.0}
    for p in dofs.planets:
        out[p[2]] = w_c + w_prel
    return out
