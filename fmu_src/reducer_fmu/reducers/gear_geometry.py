"""Involute gear geometry for the reducer builders (SI units, angles in rad).

Formulas (standard involute gearing, no profile shift unless given):

- transverse module m_t = m_n / cos(beta), pressure angle
  alpha_t = atan(tan(alpha_n) / cos(beta))                     (ISO 21771 eq. 6, 8)
- pitch radius r = z m_t / 2, base radius r_b = r cos(alpha_t), tip radius
  r_a = r + m_n (external) or r - m_n (internal), addendum factor 1
- transverse base pitch p_bt = pi m_t cos(alpha_t)
- transverse contact ratio (ISO 21771 eq. 172 for external pairs, the internal
  form with the ring's tip circle inside its pitch circle):
      external  eps_a = (sqrt(ra1^2 - rb1^2) + sqrt(ra2^2 - rb2^2) - a sin(alpha_t)) / p_bt
      internal  eps_a = (sqrt(ra1^2 - rb1^2) - sqrt(ra2^2 - rb2^2) + a sin(alpha_t)) / p_bt
  with a the (standard) centre distance (r2 + r1) or (r2 - r1)
- overlap ratio eps_b = b sin(beta) / (pi m_n)                 (ISO 21771 eq. 173)
- mesh stiffness over the mesh cycle from the total length of the contact
  lines in the plane of action (contact_line_ripple): a line per tooth pair,
  inclined by the base helix angle, clipped to the zone of length eps_a p_bt and
  width b; stiffness proportional to the total length (ISO 6336-1's c_gamma is
  per unit face width of contact line)
- ISO 1328-1:2013 flank tolerances of accuracy grade A (1..11), d and m_n in
  mm, results in um: single pitch f_pT = (0.001 d + 0.4 m_n + 5) sqrt(2)^(A-5)
  (eq. 5), total cumulative pitch F_pT = (0.002 d + 0.55 sqrt(d) + 0.7 m_n + 12)
  sqrt(2)^(A-5) (eq. 6), runout F_rT = 0.9 F_pT
- planetary stage (sun input, ring fixed, carrier output): ratio 1 + z_r/z_s;
  mesh frequency f_m = (n_s - n_c) z_s / 60 [Hz, n in rpm] (Lin et al. 2025, Machines 13(3) 245).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..engine.checks import check_range


@dataclass(frozen=True)
class GearPair:
    z1: int            # pinion (external) teeth
    z2: int            # mating gear teeth (internal ring if internal=True)
    m_n: float         # normal module [m]
    alpha_n: float     # normal pressure angle [rad]
    beta: float = 0.0  # helix angle [rad]
    b: float = 0.0     # face width [m]
    internal: bool = False

    def __post_init__(self):
        check_range("z1", self.z1, 5, 10000)
        check_range("z2", self.z2, 5, 10000)
        check_range("m_n", self.m_n, 0.0, 1.0, lo_open=True)
        check_range("alpha_n", self.alpha_n, 0.0, math.radians(45), lo_open=True)
        check_range("beta", self.beta, 0.0, math.radians(45))
        check_range("b", self.b, 0.0, 10.0)
        if self.internal and self.z2 <= self.z1:
            raise ValueError(f"internal pair needs z2 > z1, got z1 = {self.z1}, z2 = {self.z2}")

    @property
    def m_t(self) -> float:
        return self.m_n / math.cos(self.beta)

    @property
    def alpha_t(self) -> float:
        return math.atan(math.tan(self.alpha_n) / math.cos(self.beta))

    def pitch_radius(self, z: int) -> float:
        return z * self.m_t / 2.0

    def base_radius(self, z: int) -> float:
        return self.pitch_radius(z) * math.cos(self.alpha_t)

    @property
    def base_helix_angle(self) -> float:
        return math.atan(math.tan(self.beta) * math.cos(self.alpha_t))

    @property
    def center_distance(self) -> float:
        r1, r2 = self.pitch_radius(self.z1), self.pitch_radius(self.z2)
        return r2 - r1 if self.internal else r1 + r2

    @property
    def transverse_contact_ratio(self) -> float:
        r1, r2 = self.pitch_radius(self.z1), self.pitch_radius(self.z2)
        rb1, rb2 = self.base_radius(self.z1), self.base_radius(self.z2)
        ra1 = r1 + self.m_n
        p_bt = math.pi * self.m_t * math.cos(self.alpha_t)
        a_sin = self.center_distance * math.sin(self.alpha_t)
        if self.internal:
            ra2 = r2 - self.m_n
            if ra2 < rb2:
                raise ValueError(f"ring tip circle {ra2:.6g} m inside its base circle {rb2:.6g} m")
            return (math.sqrt(ra1 ** 2 - rb1 ** 2) - math.sqrt(ra2 ** 2 - rb2 ** 2) + a_sin) / p_bt
        ra2 = r2 + self.m_n
        return (math.sqrt(ra1 ** 2 - rb1 ** 2) + math.sqrt(ra2 ** 2 - rb2 ** 2) - a_sin) / p_bt

    @property
    def overlap_ratio(self) -> float:
        return self.b * math.sin(self.beta) / (math.pi * self.m_n)

    @property
    def total_contact_ratio(self) -> float:
        return self.transverse_contact_ratio + self.overlap_ratio


@dataclass(frozen=True)
class FlankTolerances:
    """ISO 1328-1:2013 tolerances of one gear [m]."""

    single_pitch: float       # f_pT
    cumulative_pitch: float   # F_pT (total cumulative pitch deviation, p-p over a turn)
    runout: float             # F_rT


def iso1328_tolerances(m_n: float, d: float, grade: int) -> FlankTolerances:
    """Tolerances of accuracy ``grade`` (1..11) for normal module ``m_n`` and
    reference diameter ``d`` [m] (ISO 1328-1:2013 eq. 5, 6 and F_rT = 0.9
    F_pT; the standard's range m_n 0.5..70 mm, d 5..15000 mm)."""
    if int(grade) != grade or not 1 <= grade <= 11:
        raise ValueError(f"grade = {grade!r} must be a whole number in [1, 11] (ISO 1328-1:2013)")
    mn, dm = m_n * 1e3, d * 1e3
    check_range("m_n", mn, 0.5, 70.0)
    check_range("d", dm, 5.0, 15000.0)
    g = math.sqrt(2.0) ** (grade - 5)
    fp = (0.001 * dm + 0.4 * mn + 5.0) * g
    Fp = (0.002 * dm + 0.55 * math.sqrt(dm) + 0.7 * mn + 12.0) * g
    return FlankTolerances(fp * 1e-6, Fp * 1e-6, 0.9 * Fp * 1e-6)


def planetary_ratio(z_sun: int, z_ring: int) -> float:
    """Sun input, ring fixed, carrier output: w_sun / w_carrier = 1 + z_r / z_s."""
    return 1.0 + z_ring / z_sun


def planetary_mesh_frequency(n_sun_rpm: float, z_sun: int, z_ring: int) -> float:
    """Mesh frequency [Hz] of a stage with fixed ring: (n_s - n_c) z_s / 60."""
    n_c = n_sun_rpm / planetary_ratio(z_sun, z_ring)
    return (n_sun_rpm - n_c) * z_sun / 60.0


def contact_line_length(u, eps_alpha: float, eps_beta: float):
    """Total contact-line length over the mesh cycle, relative to its mean,
    at mesh position ``u`` (cycles, array or float; 0 at the centre of the
    cycle's most-loaded span). Line k of the pairs in contact sits at
    u + k - eta eps_beta base pitches along the path of contact, eta the
    position across the face (0..1); the part of it inside 0..eps_alpha is in
    contact. The mean over a cycle is eps_alpha lines of full width."""
    check_range("eps_alpha", eps_alpha, 1.0, math.inf)
    check_range("eps_beta", eps_beta, 0.0, math.inf)
    u = np.asarray(u, dtype=float) + 0.5 * (eps_alpha - 1.0 + eps_beta)
    total = np.zeros_like(u)
    for k in range(-int(math.ceil(eps_alpha + eps_beta)) - 2, int(math.ceil(eps_alpha + eps_beta)) + 3):
        x = (u % 1.0) + k
        if eps_beta == 0.0:
            total += ((x >= 0.0) & (x <= eps_alpha)).astype(float)
        else:
            lo = np.clip((x - eps_alpha) / eps_beta, 0.0, 1.0)
            hi = np.clip(x / eps_beta, 0.0, 1.0)
            total += hi - lo
    return total / eps_alpha


@functools.lru_cache(maxsize=64)
def _contact_line_spectrum(eps_alpha: float, eps_beta: float, samples: int) -> np.ndarray:
    """Fourier coefficients of contact_line_length over one cycle (every build
    of a planetary asks for the same few)."""
    u = np.arange(samples) / samples
    c = np.fft.rfft(contact_line_length(u, eps_alpha, eps_beta)) / samples
    c.setflags(write=False)
    return c


def contact_line_ripple(eps_alpha: float, eps_beta: float, n_harmonics: int, phase: float = 0.0,
                        samples: int = 8192):
    """Stiffness ripple [(order, amplitude, phase)] of the contact-line length
    over the mesh cycle (the first ``n_harmonics`` Fourier terms relative to
    the mean), centred on mesh phase ``phase`` as
    builder.rectangular_mesh_stiffness: for eps_beta = 0 it is that
    rectangular wave; for a whole-number eps_beta the length is constant."""
    c = _contact_line_spectrum(float(eps_alpha), float(eps_beta), int(samples))
    out = []
    for n in range(1, int(n_harmonics) + 1):
        a = 2.0 * abs(c[n])
        if a > 1e-9:
            out.append((float(n), float(a), float(np.angle(c[n])) - n * phase))
    return out
