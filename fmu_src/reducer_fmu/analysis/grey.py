"""Grey relational grade between a reference (measured) and a compared
(simulated) series, as used in the planetary paper to validate its model
(Lin et al. 2025, Machines 13(3) 245):

    rho_i = (D_min + xi D_max) / (D_i + xi D_max),   r = mean(rho_i),

with D_i = |x0_i - x1_i| after dividing each series by its first value
(initial-value normalisation, the usual first step of grey relational
analysis), D_min / D_max the smallest / largest D_i and xi = 0.5. r > 0.5
counts as correlated.
"""
from __future__ import annotations

import numpy as np


def grey_relational_grade(reference, compared, *, xi: float = 0.5, normalise: str = "initial") -> float:
    x0 = np.asarray(reference, dtype=float)
    x1 = np.asarray(compared, dtype=float)
    if x0.shape != x1.shape or x0.ndim != 1 or x0.size < 2:
        raise ValueError(f"need two 1-D series of equal length >= 2, got {x0.shape} and {x1.shape}")
    if not 0.0 < xi <= 1.0:
        raise ValueError(f"xi = {xi!r} is outside the allowed range (0, 1]")
    if not (np.isfinite(x0).all() and np.isfinite(x1).all()):
        raise ValueError("series must be finite")
    if normalise == "initial":
        if x0[0] == 0.0 or x1[0] == 0.0:
            raise ValueError("initial-value normalisation needs non-zero first values")
        x0, x1 = x0 / x0[0], x1 / x1[0]
    elif normalise == "mean":
        x0, x1 = x0 / x0.mean(), x1 / x1.mean()
    elif normalise != "none":
        raise ValueError(f"normalise = {normalise!r}; allowed: 'initial', 'mean', 'none'")
    d = np.abs(x0 - x1)
    d_min, d_max = d.min(), d.max()
    if d_max == 0.0:
        return 1.0
    return float(np.mean((d_min + xi * d_max) / (d + xi * d_max)))
