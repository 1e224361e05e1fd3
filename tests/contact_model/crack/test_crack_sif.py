"""Stress intensity factors from the displacement-correlation regression on the seam mesh.

The regression on regular P2 elements converges like √(tip element size); the tip sizes here (0.01 and
0.005 mm) are those at which it is inside 1 %.

Independent references: (1) edge crack in a semi-infinite plate under remote tension,
K_I = 1.1215 σ√(πa) (Tada, Paris & Irwin, The Stress Analysis of Cracks Handbook, 2.10), multiplied by
the finite-width ratio F(a/W)/F(0) of Tada's polynomial F = 1.12 − 0.231(a/W) + 10.55(a/W)² − 21.72(a/W)³
+ 30.39(a/W)⁴ (a/W = 0.025 here: +0.04 %); (2) slanted centre crack of half-length a in an infinite
plate under uniaxial tension σ at angle β to the crack, K_I = σ√(πa) sin²β, K_II = σ√(πa) sinβ cosβ
(plate 20× the crack length; Feddersen's width factor √sec(πa/W) = 1.0015 is applied).
"""

import dataclasses
import math

import numpy as np
import pytest

from contact_model.crack import fe, geometry, sif
from contact_model.crack.config import CrackConfig

E, NU, SIGMA = 210e9, 0.3, 100e6


def traction_load(model, facets, traction):
    from skfem import FacetBasis, LinearForm, ElementTriP2, ElementVector

    fb = FacetBasis(model.basis.mesh, ElementVector(ElementTriP2()), facets=facets, intorder=4)

    @LinearForm
    def load(v, w):
        return traction[0] * v[0] + traction[1] * v[1]

    return load.assemble(fb)


def boundary_facets(model, where):
    m = model.basis.mesh
    bf = m.boundary_facets()
    mid = m.p[:, m.facets[:, bf]].mean(axis=1)
    return bf[where(mid)]


def face_jumps(model, rail, u):
    pairs = fe.crack_pairs(model, rail)
    jumps = pairs.B.T @ u
    n = len(pairs.r)
    return pairs.r, jumps[:n], jumps[n:]


def test_edge_crack_under_remote_tension():
    a, W = 5e-3, 200e-3
    cfg = CrackConfig().with_(crack_length=a, crack_angle=math.pi / 2, prism_depth=W, prism_length=0.4,
                              surface_size=1e-3, step=0.5e-3, x_start=0.0, x_end=0.0, contact_halfwidth=3e-3,
                              tip_size=0.01e-3, face_size=0.1e-3, sif_fit_radius=2e-3)
    _, rail = geometry.mesh_rail(cfg)
    model = fe.assemble(rail.mesh, E, NU, np.zeros(0, dtype=np.int64))
    p = rail.mesh.p
    bl = int(np.argmin(np.hypot(p[0] - rail.x_left, p[1] + W)))
    br = int(np.argmin(np.hypot(p[0] - rail.x_right, p[1] + W)))
    model = dataclasses.replace(model, fixed=np.array([*model.vertex_dofs([bl])[0], model.vertex_dofs([br])[0][1]]))
    F = (traction_load(model, boundary_facets(model, lambda x: np.isclose(x[0], rail.x_right)), (SIGMA, 0.0))
         + traction_load(model, boundary_facets(model, lambda x: np.isclose(x[0], rail.x_left)), (-SIGMA, 0.0)))
    u = fe.factorise(model).solve(F)
    r, du_n, du_t = face_jumps(model, rail, u)
    KI, KII = sif.stress_intensity(r, du_n, du_t, E, NU, cfg.sif_fit_radius, cfg.sif_fit_inner)
    aw = a / W
    F_w = (1.12 - 0.231 * aw + 10.55 * aw ** 2 - 21.72 * aw ** 3 + 30.39 * aw ** 4) / 1.12
    K_ref = 1.1215 * SIGMA * math.sqrt(math.pi * a) * F_w
    print(f"edge crack: K_I/K_ref - 1 = {KI / K_ref - 1:+.4%}, K_II/K_ref = {KII / K_ref:+.2e}")
    assert KI == pytest.approx(K_ref, rel=0.01)
    assert abs(KII) < 0.005 * K_ref


def centre_crack_mesh(half, theta, plate, tip_size, face_size):
    gmsh = geometry.gmsh_session()
    geo = gmsh.model.geo
    e = np.array([math.cos(theta), math.sin(theta)])
    corners = [geo.addPoint(x, y, 0.0) for x, y in [(-plate, -plate), (plate, -plate), (plate, plate), (-plate, plate)]]
    sq = geo.addPlaneSurface([geo.addCurveLoop([geo.addLine(corners[i], corners[(i + 1) % 4]) for i in range(4)])])
    t1 = geo.addPoint(*(-half * e), 0.0)
    t2 = geo.addPoint(*(half * e), 0.0)
    crack = geo.addLine(t1, t2)
    geo.synchronize()
    gmsh.model.mesh.embed(1, [crack], 2, sq)
    fields = []
    for pts, smin, dmin in (([t1, t2], tip_size, 4 * tip_size),):
        d = gmsh.model.mesh.field.add("Distance")
        gmsh.model.mesh.field.setNumbers(d, "PointsList", pts)
        fields.append((d, smin, dmin))
    d = gmsh.model.mesh.field.add("Distance")
    gmsh.model.mesh.field.setNumbers(d, "CurvesList", [crack])
    gmsh.model.mesh.field.setNumber(d, "Sampling", 400)
    fields.append((d, face_size, 0.3e-3))
    ths = []
    for d, smin, dmin in fields:
        th = gmsh.model.mesh.field.add("Threshold")
        for k, v in (("InField", d), ("SizeMin", smin), ("SizeMax", plate / 5), ("DistMin", dmin), ("DistMax", dmin + 4 * plate / 5)):
            gmsh.model.mesh.field.setNumber(th, k, v)
        ths.append(th)
    mn = gmsh.model.mesh.field.add("Min")
    gmsh.model.mesh.field.setNumbers(mn, "FieldsList", ths)
    gmsh.model.mesh.field.setAsBackgroundMesh(mn)
    gmsh.model.mesh.generate(2)
    p, t, new_of_tag = geometry.extract_mesh(gmsh)
    verts = geometry.curve_vertices(gmsh, 1, crack, new_of_tag)
    gmsh.clear()
    verts = verts[np.argsort(p[:, verts].T @ e)]
    seam = verts[1:-1]
    normal = np.array([-e[1], e[0]])
    split, plus = geometry.split_seam(geometry.TriMesh(p, t), seam, np.zeros(2), normal)
    rail = geometry.RailMesh(split, seam, plus, int(verts[-1]), 0.0, 0.0, -plate, plate, 2 * plate, e, normal, True)
    return rail


def test_slanted_centre_crack_under_uniaxial_tension():
    half, theta, plate = 5e-3, math.radians(25.0), 100e-3
    tip = 0.005e-3
    rail = centre_crack_mesh(half, theta, plate, tip_size=tip, face_size=0.1e-3)
    model = fe.assemble(rail.mesh, E, NU, np.zeros(0, dtype=np.int64))
    p = rail.mesh.p
    bl = int(np.argmin(np.hypot(p[0] + plate, p[1] + plate)))
    br = int(np.argmin(np.hypot(p[0] - plate, p[1] + plate)))
    model = dataclasses.replace(model, fixed=np.array([*model.vertex_dofs([bl])[0], model.vertex_dofs([br])[0][1]]))
    F = (traction_load(model, boundary_facets(model, lambda x: np.isclose(x[1], plate)), (0.0, SIGMA))
         + traction_load(model, boundary_facets(model, lambda x: np.isclose(x[1], -plate)), (0.0, -SIGMA)))
    u = fe.factorise(model).solve(F)
    r, du_n, du_t = face_jumps(model, rail, u)
    KI, KII = sif.stress_intensity(r, du_n, du_t, E, NU, 0.4 * half, 5 * tip)
    beta = math.pi / 2 - theta  # load (z) to crack angle
    K0 = SIGMA * math.sqrt(math.pi * half) * math.sqrt(1 / math.cos(math.pi * half / (2 * plate)))  # Feddersen
    KI_ref, KII_ref = K0 * math.sin(beta) ** 2, K0 * math.sin(beta) * math.cos(beta)
    print(f"slanted crack: K_I err {KI / KI_ref - 1:+.4%}, K_II err {KII / KII_ref - 1:+.4%}")
    assert KI == pytest.approx(KI_ref, rel=0.01)
    assert KII == pytest.approx(KII_ref, rel=0.01)


def test_too_few_pairs_is_a_clear_error():
    with pytest.raises(ValueError, match="sif_fit_radius_mm"):
        sif.fit_matrix(np.array([1e-4, 2e-4, 3e-4]), 1e-3, 0.5e-4)
