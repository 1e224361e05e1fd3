"""Stress intensity factors by displacement correlation over several crack-face pairs.

Near the tip (plane strain, E′ = E/(1 − ν²)) the face displacement jumps are
  Δu_n(r) = (8/E′) K_I √(r/2π) + …,   Δu_t(r) = (8/E′) K_II √(r/2π) + …
with Δu = u₊ − u₋, n the normal pointing into face + and t the unit vector mouth → tip (the direction
ahead of the tip), so the signs follow the usual crack-tip frame (K_II > 0: face + moves towards the tip
relative to face −). K is the √r coefficient of a least-squares fit of a √r + b r + c r^1.5 to the pairs
with r_min < r ≤ r_fit. The regular (non-singular) P2 elements misrepresent the √r field within the first
few tip elements, so r_min excludes them (the caller passes 5 tip-element sizes); the regression is far
less sensitive to an unstructured tip mesh than two-node formulas.
"""

from __future__ import annotations

import math

import numpy as np


def fit_matrix(r: np.ndarray, r_fit: float, r_min: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(selection, L): the √r coefficient of the fit is L @ Δu[selection] (m^½ per m of jump)."""
    sel = np.flatnonzero((r > r_min) & (r <= r_fit))
    if len(sel) < 6:
        raise ValueError(f"only {len(sel)} crack-face pairs with {r_min:g} m < r <= {r_fit:g} m from the tip; "
                         "refine the crack mesh (crack.face_size_mm, crack.tip_size_mm) or enlarge "
                         "crack.sif_fit_radius_mm")
    rs = r[sel]
    X = np.column_stack([np.sqrt(rs), rs, rs ** 1.5])
    L = np.linalg.pinv(X)[0]
    return sel, L


def stress_intensity(r: np.ndarray, du_n: np.ndarray, du_t: np.ndarray, E: float, nu: float,
                     r_fit: float, r_min: float = 0.0) -> tuple[float, float]:
    """(K_I, K_II) in Pa√m from face jumps (m) at distances r (m) from the tip.

    du_n / du_t may be 2-D (pairs × cases); the result is then arrays over the cases. K_I comes out
    negative when the faces overlap (only possible where face contact is not enforced).
    """
    sel, L = fit_matrix(r, r_fit, r_min)
    scale = E / (1.0 - nu ** 2) / 8.0 * math.sqrt(2.0 * math.pi)
    return scale * (L @ np.asarray(du_n)[sel]), scale * (L @ np.asarray(du_t)[sel])
