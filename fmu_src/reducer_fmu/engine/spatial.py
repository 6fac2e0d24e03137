"""3-D builder components: spatial gear bodies, 3-D bearings and a gear mesh
whose line of action is given by direction cosines (bevel and spiral-bevel
meshes). They lay out ordinary LINEAR and RADIAL elements: a small-motion
mesh deflection is linear in the coordinates, so no new element kind is
needed.

Conventions: a fixed frame (x, y, z); a :class:`Body3D` has translations
``x, y, z`` [m] of its centre and a rotation ``th`` [rad] about its own axis
(a unit vector along one frame axis), positive by the right-hand rule.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .builder import Curve, ModelBuilder

AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0]),
        "-x": np.array([-1.0, 0.0, 0.0]), "-y": np.array([0.0, -1.0, 0.0]), "-z": np.array([0.0, 0.0, -1.0])}


@dataclass(frozen=True)
class Body3D:
    name: str
    x: int
    y: int
    z: int
    th: int
    axis: str                 # "x", "y", "z" or "-x", "-y", "-z": the rotation axis

    @property
    def translations(self) -> tuple:
        return (self.x, self.y, self.z)

    @property
    def axis_vector(self) -> np.ndarray:
        return AXES[self.axis]


def body3d(b: ModelBuilder, name: str, mass: float, inertia: float, axis: str = "z", *,
           prescribed: bool = False) -> Body3D:
    """A gear body: three translations (mass [kg]) and the rotation about
    ``axis`` (inertia [kg m^2], optionally prescribed)."""
    if axis not in AXES:
        raise ValueError(f"axis = {axis!r}; allowed: {', '.join(map(repr, AXES))}")
    ix = b.body(f"{name}.x", mass)
    iy = b.body(f"{name}.y", mass)
    iz = b.body(f"{name}.z", mass)
    ith = b.body(f"{name}.th", inertia, prescribed=prescribed)
    return Body3D(name, ix, iy, iz, ith, axis)


def bearing3d(b: ModelBuilder, name: str, body: Body3D, k_radial: float, k_axial: float, *,
              damping_radial: float = 0.0, damping_axial: float = 0.0, clearance: float = 0.0,
              frame=None) -> tuple:
    """A body's bearing to the housing: an isotropic RADIAL bearing on the two
    translations across its axis (optional radial clearance) and a LINEAR
    axial spring along it. ``frame`` (terms of the frame angle) when the body's
    translations are measured in a frame turning about its axis while the
    bearing is housing-fixed (``ModelBuilder.radial_bearing``). Returns the
    element indices (radial, axial)."""
    line = body.axis[-1]
    across = [i for i, a in zip(body.translations, "xyz") if a != line]
    along = body.translations["xyz".index(line)]
    r = b.radial_bearing(f"{name}.radial", [(across[0], 1.0)], [(across[1], 1.0)], k_radial,
                         damping=damping_radial, clearance=clearance, frame=frame)
    a = b.element(f"{name}.axial", [(along, 1.0, True)], Curve.linear(k_axial), damping=damping_axial,
                  deflection_scale=1e-6)
    return r, a


def mesh_coefficients(body: Body3D, normal, point) -> list:
    """Rate of the deflection along the unit ``normal`` of the contact point
    at ``point`` (relative to the body's centre) [m]: n . (v + w a x r)."""
    n = np.asarray(normal, dtype=float)
    terms = [(dof, float(c)) for dof, c in zip(body.translations, n)]
    terms.append((body.th, float(n @ np.cross(body.axis_vector, np.asarray(point, dtype=float)))))
    return terms


def mesh3d(b: ModelBuilder, name: str, drive: Body3D | None, driven: Body3D, normal, point_drive, point_driven,
           curve: Curve, *, frame: int | None = None, **element_kw) -> int:
    """A gear mesh with its line of action along the unit vector ``normal``
    (direction cosines, the direction in which the driving gear pushes the
    driven one) through the contact point, given relative to each body's
    centre. Deflection (compression positive)
    ``n . (u_drive + th_drive a_drive x r_drive) - n . (u_driven + th_driven a_driven x r_driven)``.
    With ``frame`` (the DOF of a frame turning about z, e.g. a carrier) the
    coordinates are that frame's: bodies turning about z enter with their
    rotation relative to it (th - th_frame), bodies on other axes (planets
    carried by the frame) with their spin in it; ``drive=None`` is a
    housing-fixed gear on the frame's axis, which in frame coordinates turns
    by -th_frame. ``element_kw`` as :meth:`ModelBuilder.element` (backlash,
    damping, TE, ripple)."""
    n = np.asarray(normal, dtype=float)
    if abs(np.linalg.norm(n) - 1.0) > 1e-9:
        raise ValueError(f"{name}: normal {tuple(n)} is not a unit vector (|n| = {np.linalg.norm(n):.6g})")
    terms = []
    for body, sign, point in ((drive, 1.0, point_drive), (driven, -1.0, point_driven)):
        if body is None:
            if frame is None or sign < 0:
                raise ValueError(f"{name}: only the driving gear may be housing-fixed (drive=None), "
                                 "and only in a turning frame (frame=DOF)")
            terms.append((frame, -float(n @ np.cross(AXES["z"], np.asarray(point, dtype=float))), True))
            continue
        for d, c in mesh_coefficients(body, n, point):
            terms.append((d, sign * c, sign > 0))
        if frame is not None and body.axis[-1] == "z":     # rotation relative to the frame
            terms.append((frame, -terms[-1][1] * body.axis_vector[2], sign > 0))
    return b.element(name, terms, curve, **element_kw)


def bevel_normal(axis, point, alpha_n: float, beta: float, hand: int = 1) -> np.ndarray:
    """Unit normal along which a spiral-bevel gear turning positively about
    ``axis`` (unit vector through the cone apex at the origin) pushes its mate
    at the pitch point ``point`` (relative to the apex) [m]. In the gear's
    local frame (tangential t, cone generator g, cone normal m outward of its
    axis) the normal is (cos a cos b, h cos a sin b, sin a): the tangential
    share carries the torque, the rest gives the axial and radial thrusts of
    the textbook (AGMA 2005) formulas; ``hand`` +1/-1 picks the spiral's sense."""
    a = np.asarray(axis, dtype=float)
    p = np.asarray(point, dtype=float)
    t = np.cross(a, p)
    if np.linalg.norm(t) == 0.0:
        raise ValueError(f"pitch point {tuple(p)} lies on the gear's axis {tuple(a)}")
    t /= np.linalg.norm(t)
    g = p / np.linalg.norm(p)
    rho = p - (p @ a) * a
    m = np.cross(g, t)
    m = m if m @ rho > 0 else -m
    c, s = math.cos(alpha_n), math.sin(alpha_n)
    normal = c * math.cos(beta) * t + hand * c * math.sin(beta) * g + s * m
    return normal / np.linalg.norm(normal)


def bevel_contact(z_drive: int, z_driven: int, m_mean: float, alpha_n: float, beta: float,
                  hand: int = 1):
    """Contact point and normal of a spiral-bevel pair at 90 deg shaft angle:
    drive gear turning about +z, driven gear about +x, cones' apex at the
    origin, mean normal module ``m_mean`` [m], normal pressure angle
    ``alpha_n``, mean spiral angle ``beta`` [rad] (``hand`` +1/-1 picks the
    spiral's sense). Pitch cone angles from tan(delta_drive) = z_drive /
    z_driven. Returns ``(normal, r_drive, r_driven, delta_drive)``: the unit
    normal along which the drive gear pushes (:func:`bevel_normal`), and the
    contact point relative to each gear's centre (both centres at the apex)."""
    delta = math.atan2(z_drive, z_driven)
    R1 = m_mean * z_drive / (2.0 * math.cos(beta))      # mean pitch radius (normal module)
    R2 = m_mean * z_driven / (2.0 * math.cos(beta))
    # the pitch point: radius R1 from the drive's axis z, R2 from the driven's axis x
    p = np.array([R1, 0.0, R2])
    return bevel_normal(AXES["z"], p, alpha_n, beta, hand), p, p, delta
