"""Linearised modal analysis: (K - w^2 M) phi = 0 at the mean mesh stiffness.

K is assembled from every element's deflection combination (including the
constant part of any DOF coupling) at the initial slope of its curve, with the
stiffness ripple at its mean (factor 1) and backlash closed (teeth in contact).
Prescribed DOFs are held (removed), so for the FMU's co-simulation layout the
output flange is clamped and the input is free.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from . import elements
from .model import Model


@dataclass
class Modes:
    frequencies_hz: np.ndarray   # ascending, rigid-body modes included as 0
    shapes: np.ndarray           # columns = mass-normalised mode shapes over all DOFs
    free_dofs: np.ndarray        # indices of the DOFs that were free
    dof_names: tuple


def stiffness_matrix(model: Model) -> np.ndarray:
    """Linearised stiffness at the assembly (elements.stiffness_matrix)."""
    return elements.stiffness_matrix(model.arrays)


def modes(model: Model, hold=None) -> Modes:
    """Natural frequencies and mass-normalised mode shapes.

    hold: DOF indices to clamp; default = the model's prescribed DOFs.
    """
    A = model.arrays
    n = model.n_dof
    held = set(np.flatnonzero(A.prescribed).tolist() if hold is None else hold)
    free = np.array([i for i in range(n) if i not in held], dtype=int)
    K = stiffness_matrix(model)[np.ix_(free, free)]
    M = A.mfull[np.ix_(free, free)] if A.mfull.shape[0] > 0 else np.diag(A.mass[free])
    w2, phi = scipy.linalg.eigh(K, M)
    w2 = np.clip(w2, 0.0, None)
    f = np.sqrt(w2) / (2 * np.pi)
    f[f < 1e-6 * max(f.max(), 1.0)] = 0.0
    shapes = np.zeros((n, len(free)))
    shapes[free, :] = phi
    return Modes(f, shapes, free, model.dof_names)


def damping_ratios(model: Model, md: Modes) -> list:
    """Each mode's damping ratio while running, phi^T C phi / (2 w) with the
    mass-normalised shape phi (Coulomb friction, constant away from
    standstill, adds none): the diagonal of the modal damping matrix, exact
    for proportional damping, an estimate otherwise; None for a rigid-body
    mode."""
    C = elements.damping_matrix(model.arrays, coulomb=False)
    return [float(md.shapes[:, k] @ C @ md.shapes[:, k] / (4 * np.pi * f)) if f > 0 else None
            for k, f in enumerate(md.frequencies_hz)]


def _element_projections(model: Model, md: Modes) -> np.ndarray:
    """(g . phi)^2 summed over each element's deflection gradients g at the
    assembly, for every mode: an array (elements, modes)."""
    A = model.arrays
    q = np.zeros(model.n_dof)
    G = np.zeros((A.el_kind.shape[0], md.shapes.shape[1]))
    for e in range(A.el_kind.shape[0]):
        for g in elements.gradients(A, e, q):
            G[e] += (g @ md.shapes) ** 2
    return G


def _column_shares(parts: np.ndarray, md: Modes) -> np.ndarray:
    """Each row's share of its column's sum; NaN for a rigid-body mode or a
    column that sums to 0."""
    total = parts.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        shares = parts / total
    shares[:, (md.frequencies_hz <= 0.0) | (total <= 0.0)] = np.nan
    return shares


def strain_energy_shares(model: Model, md: Modes) -> np.ndarray:
    """Each element's share of each mode's strain energy, K1_e (g . phi)^2
    summed over the element's deflection gradients g at the assembly and
    divided by phi^T K phi (the same stiffness as :func:`modes`): an array
    (elements, modes) whose columns sum to 1, NaN for a rigid-body mode. The
    elements holding a mode's strain energy are the ones whose damping
    damps it: a mode gets sum_e zeta_e s_e w / w_e from element dampers
    c_e = 2 zeta_e k_e / w_e, so a low mode whose energy sits in stiff
    elements defined on their own high w_e is damped far below zeta_e."""
    return _column_shares(model.arrays.el_k[:, :1] * _element_projections(model, md), md)


def damping_shares(model: Model, md: Modes) -> tuple:
    """Each damper's share of each mode's damping ratio: c (g . phi)^2 /
    phi^T C phi with the damping matrix of :func:`damping_ratios` (element
    dampers along their gradients, frictions' viscous parts), so a mode's
    zeta splits into the dampers that give it, each set by a parameter with
    its source. Returns (names, shares): the element names then the friction
    names, and an array (dampers, modes) whose columns sum to 1, NaN for a
    rigid-body mode or an undamped one."""
    A = model.arrays
    fr = [A.fr_cv[r] * (elements.friction_gradient(A, r) @ md.shapes) ** 2 for r in range(A.fr_cv.shape[0])]
    parts = np.vstack([A.el_damp[:, None] * _element_projections(model, md), *fr])
    return tuple(model.element_names) + tuple(model.friction_names), _column_shares(parts, md)
