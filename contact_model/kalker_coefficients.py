"""Kalker's creep coefficients C11, C22, C23 for an elliptic Hertzian contact patch.

Source: J.J. Kalker, *Three-dimensional elastic bodies in rolling contact*, Kluwer 1990, Table E.3,
as tabulated in the open-source CONTACT program (Vollebregt, Apache-2.0) and copied into
``/work/shared/reference/vehicle_track_data.md`` section 5. The values hold for two bodies of the
same elastic material (shear modulus G, Poisson's ratio nu).

Geometry: ``a`` is the semi-axis along the rolling direction x, ``b`` the lateral semi-axis (m).
The table has two branches that meet at a = b:

* a <= b: argument g = a/b, nodes g = 0.1, 0.2, ..., 1.0;
* a >  b: argument g = b/a, nodes g = 0.1, 0.2, ..., 1.0;

so the valid range is 0.1 <= a/b <= 10. Columns are nu = 0, 0.25, 0.5.

Interpolation (as the reference sheet prescribes, and as CONTACT's ``linrol`` does): linear in g
for each nu column, then the quadratic (Lagrange) polynomial through the three columns in 1/C,
evaluated at nu. Outside the table this module raises ``ValueError``; it does not extrapolate
(CONTACT switches to Kalker's g -> 0 asymptotes there; those are not implemented here).

Public API: :func:`creep_coefficients`; the raw table as :data:`G_NODES`, :data:`NU_NODES`,
:data:`TABLE_A_LE_B`, :data:`TABLE_A_GT_B` (for tests and plots).
"""
from __future__ import annotations

import math

# g nodes, shared by both branches.
G_NODES: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
# Poisson's ratio columns.
NU_NODES: tuple[float, float, float] = (0.0, 0.25, 0.5)

# TABLE[row][coefficient][nu column]; row i <-> G_NODES[i]; coefficient 0, 1, 2 = C11, C22, C23.
TABLE_A_LE_B: tuple[tuple[tuple[float, float, float], ...], ...] = (
    ((2.51, 3.31, 4.85), (2.51, 2.52, 2.53), (0.334, 0.473, 0.731)),
    ((2.59, 3.37, 4.81), (2.59, 2.63, 2.66), (0.483, 0.603, 0.809)),
    ((2.68, 3.44, 4.80), (2.68, 2.75, 2.81), (0.607, 0.715, 0.889)),
    ((2.78, 3.53, 4.82), (2.78, 2.88, 2.98), (0.720, 0.823, 0.977)),
    ((2.88, 3.62, 4.83), (2.88, 3.01, 3.14), (0.827, 0.929, 1.07)),
    ((2.98, 3.72, 4.91), (2.98, 3.14, 3.31), (0.930, 1.03, 1.18)),
    ((3.09, 3.81, 4.97), (3.09, 3.28, 3.48), (1.03, 1.14, 1.29)),
    ((3.19, 3.91, 5.05), (3.19, 3.41, 3.65), (1.13, 1.25, 1.40)),
    ((3.29, 4.01, 5.12), (3.29, 3.54, 3.82), (1.23, 1.36, 1.51)),
    ((3.40, 4.12, 5.20), (3.40, 3.67, 3.98), (1.33, 1.47, 1.63)),
)
TABLE_A_GT_B: tuple[tuple[tuple[float, float, float], ...], ...] = (
    ((10.7, 11.7, 12.9), (10.7, 12.8, 16.0), (12.2, 14.6, 18.0)),
    ((6.96, 7.78, 8.82), (6.96, 8.14, 9.79), (5.72, 6.63, 7.89)),
    ((5.57, 6.34, 7.34), (5.57, 6.40, 7.51), (3.79, 4.32, 5.01)),
    ((4.84, 5.57, 6.57), (4.84, 5.48, 6.31), (2.88, 3.24, 3.70)),
    ((4.37, 5.10, 6.11), (4.37, 4.90, 5.56), (2.35, 2.62, 2.96)),
    ((4.06, 4.78, 5.80), (4.06, 4.50, 5.04), (2.01, 2.23, 2.50)),
    ((3.82, 4.54, 5.58), (3.82, 4.21, 4.67), (1.76, 1.95, 2.18)),
    ((3.65, 4.36, 5.42), (3.65, 3.99, 4.39), (1.58, 1.75, 1.94)),
    ((3.51, 4.22, 5.30), (3.51, 3.81, 4.16), (1.44, 1.59, 1.77)),
    ((3.40, 4.12, 5.20), (3.40, 3.67, 3.98), (1.33, 1.47, 1.63)),
)

G_MIN = G_NODES[0]
A_OVER_B_MIN = G_MIN          # a <= b branch, g = a/b >= 0.1
A_OVER_B_MAX = 1.0 / G_MIN    # a > b branch, g = b/a >= 0.1
NU_MIN, NU_MAX = NU_NODES[0], NU_NODES[-1]
# Relative slack on the range checks so that a/b = 0.1 or 10 computed in floating point is accepted.
_RANGE_TOL = 1e-12


def _lagrange_weights(nu: float) -> tuple[float, float, float]:
    """Quadratic Lagrange weights on the nodes nu = 0, 0.25, 0.5 (they sum to 1)."""
    n0, n1, n2 = NU_NODES
    w0 = (nu - n1) * (nu - n2) / ((n0 - n1) * (n0 - n2))
    w1 = (nu - n0) * (nu - n2) / ((n1 - n0) * (n1 - n2))
    w2 = (nu - n0) * (nu - n1) / ((n2 - n0) * (n2 - n1))
    return w0, w1, w2


def creep_coefficients(a: float, b: float, nu: float) -> tuple[float, float, float]:
    """Kalker's linear-theory creep coefficients for an elliptic contact patch.

    Contract: a > 0 (semi-axis along rolling, m), b > 0 (lateral semi-axis, m), with
    0.1 <= a/b <= 10, and 0 <= nu <= 0.5 (Poisson's ratio, both bodies the same material).
    Returns ``(C11, C22, C23)``, dimensionless, to be used as
    ``Fx = -G c^2 C11 xi``, ``Fy = -G c^2 C22 eta - G c^3 C23 phi`` with c = sqrt(a b)
    (see :mod:`contact_model.creep_linear`). Exact (to the table's printed digits) at the table
    nodes; linear in g between nodes, quadratic in 1/C over nu. Continuous at a = b, where the
    two branches share their last row.

    Raises ValueError naming the offending argument and the valid range; no extrapolation.
    """
    if not (math.isfinite(a) and a > 0.0):
        raise ValueError(f"creep_coefficients: a (semi-axis along rolling, m) must be a positive finite number, got {a!r}")
    if not (math.isfinite(b) and b > 0.0):
        raise ValueError(f"creep_coefficients: b (lateral semi-axis, m) must be a positive finite number, got {b!r}")
    if not (math.isfinite(nu) and NU_MIN - _RANGE_TOL <= nu <= NU_MAX + _RANGE_TOL):
        raise ValueError(
            f"creep_coefficients: nu = {nu!r} is outside the table's range {NU_MIN} <= nu <= {NU_MAX} "
            "(Kalker 1990 Table E.3 columns nu = 0, 0.25, 0.5)"
        )
    ratio = a / b
    if not (A_OVER_B_MIN * (1 - _RANGE_TOL) <= ratio <= A_OVER_B_MAX * (1 + _RANGE_TOL)):
        raise ValueError(
            f"creep_coefficients: a/b = {ratio:.6g} (a = {a!r} m, b = {b!r} m) is outside the table's range "
            f"{A_OVER_B_MIN:g} <= a/b <= {A_OVER_B_MAX:g} (Kalker 1990 Table E.3, g = min(a/b, b/a) >= {G_MIN:g})"
        )
    if ratio <= 1.0:
        table, g = TABLE_A_LE_B, ratio
    else:
        table, g = TABLE_A_GT_B, 1.0 / ratio
    g = min(max(g, G_MIN), 1.0)

    # Row interval [i, i+1] on the uniform 0.1 grid and the linear weight t in [0, 1].
    s = (g - G_MIN) * 10.0
    i = min(int(s), len(G_NODES) - 2)
    t = s - i
    lo, hi = table[i], table[i + 1]
    w = _lagrange_weights(nu)

    out = []
    for k in range(3):
        inv_c = 0.0
        for j in range(3):
            c_g = (1.0 - t) * lo[k][j] + t * hi[k][j]
            inv_c += w[j] / c_g
        out.append(1.0 / inv_c)
    return out[0], out[1], out[2]
