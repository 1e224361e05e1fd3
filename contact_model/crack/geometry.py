"""Meshes (gmsh, headless) of the cracked prism and the FE wheel, and the crack seam split.

Coordinates in metres; the running surface of the prism is z = 0 with the material below (z < 0); x is
measured from the crack mouth. The crack runs from the mouth (0, 0) into the material at angle α to the
surface, towards +x: tip = a (cos α, −sin α). Face "+" is the wedge between the crack and the surface
at x > 0 (the side its unit normal n = (sin α, cos α) points to); face "−" is the bulk.

Contract: :func:`mesh_rail` returns the tied (unsplit) mesh and the cracked one with the same vertex
coordinates plus duplicated crack vertices; the contact path [x_lo, x_hi] on z = 0 carries a uniform
transfinite division with element length ``cfg.surface_size`` (the mouth is a vertex). :func:`mesh_wheel`
returns a disk with a clamped hub whose bottom arc has the same uniform division.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .config import CrackConfig


@dataclasses.dataclass(frozen=True)
class TriMesh:
    """Linear triangle mesh (vertices only; P2 nodes are added by the FE layer).

    p: (2, n_vertices) coordinates in m; t: (3, n_triangles) vertex indices.
    """

    p: np.ndarray
    t: np.ndarray


@dataclasses.dataclass(frozen=True)
class RailMesh:
    """Prism mesh with its crack bookkeeping.

    crack_minus: crack vertices mouth → tip (excluding the tip) on face −; crack_plus: the matching
    vertices on face + (equal to crack_minus in the tied mesh); tip: tip vertex; x_lo, x_hi: contact
    path ends (m); x_left, x_right, depth: prism extents (m); e_t: unit vector mouth → tip; n: unit normal
    pointing into face +.
    """

    mesh: TriMesh
    crack_minus: np.ndarray
    crack_plus: np.ndarray
    tip: int
    x_lo: float
    x_hi: float
    x_left: float
    x_right: float
    depth: float
    e_t: np.ndarray
    n: np.ndarray
    cracked: bool


@dataclasses.dataclass(frozen=True)
class WheelMesh:
    """FE wheel: disk of radius R centred at (0, R) touching z = 0 at the origin, hub clamped.

    bottom: vertices of the uniform bottom arc sorted by x (the bottom point is a vertex, index
    ``bottom[len(bottom)//2]``); hub: vertices on the hub circle.
    """

    mesh: TriMesh
    bottom: np.ndarray
    hub: np.ndarray
    radius: float


def gmsh_session():
    """Initialised, cleared headless gmsh module with the size options the meshes here rely on."""
    import gmsh

    if not gmsh.isInitialized():
        gmsh.initialize(readConfigFiles=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", 1)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    gmsh.option.setNumber("Mesh.Algorithm", 6)
    gmsh.clear()
    return gmsh


def _threshold(gmsh, field_in: int, size_min: float, size_max: float, d_min: float, d_max: float) -> int:
    f = gmsh.model.mesh.field.add("Threshold")
    gmsh.model.mesh.field.setNumber(f, "InField", field_in)
    gmsh.model.mesh.field.setNumber(f, "SizeMin", size_min)
    gmsh.model.mesh.field.setNumber(f, "SizeMax", size_max)
    gmsh.model.mesh.field.setNumber(f, "DistMin", d_min)
    gmsh.model.mesh.field.setNumber(f, "DistMax", d_max)
    return f


def _distance(gmsh, curves=(), points=(), sampling: int = 400) -> int:
    f = gmsh.model.mesh.field.add("Distance")
    if curves:
        gmsh.model.mesh.field.setNumbers(f, "CurvesList", list(curves))
        gmsh.model.mesh.field.setNumber(f, "Sampling", sampling)
    if points:
        gmsh.model.mesh.field.setNumbers(f, "PointsList", list(points))
    return f


def extract_mesh(gmsh) -> tuple[np.ndarray, np.ndarray, dict[int, int]]:
    """(p, t, index_of_tag) of the current gmsh model's triangles: vertices renumbered 0..n-1 in tag
    order, unreferenced nodes (e.g. arc centres) dropped, triangles counter-clockwise."""
    tags, coords, _ = gmsh.model.mesh.getNodes()
    xyz = coords.reshape(-1, 3)
    _, _, node_tags = gmsh.model.mesh.getElements(2)
    tri_tags = np.concatenate([np.asarray(nt, dtype=np.int64) for nt in node_tags]).reshape(-1, 3)
    used = np.unique(tri_tags)
    new_of_tag = {int(tg): i for i, tg in enumerate(used)}
    pos_of_tag = {int(tg): i for i, tg in enumerate(tags)}
    p = np.array([xyz[pos_of_tag[int(tg)], :2] for tg in used]).T
    t = np.vectorize(new_of_tag.__getitem__)(tri_tags).T
    # orient counter-clockwise
    a, b, c = p[:, t[0]], p[:, t[1]], p[:, t[2]]
    area2 = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    flip = area2 < 0
    t[1, flip], t[2, flip] = t[2, flip].copy(), t[1, flip].copy()
    return p, t.astype(np.int64), new_of_tag


def curve_vertices(gmsh, dim: int, tag: int, new_of_tag: dict[int, int]) -> np.ndarray:
    """Sorted renumbered vertices on entity (dim, tag), its boundary included."""
    node_tags, _, _ = gmsh.model.mesh.getNodes(dim, tag, includeBoundary=True)
    return np.array(sorted({new_of_tag[int(n)] for n in node_tags if int(n) in new_of_tag}))


def contact_path(cfg: CrackConfig) -> tuple[float, float]:
    """Ends (x_lo, x_hi) of the uniformly meshed contact path, multiples of the surface element length."""
    h = cfg.surface_size
    tip_x = cfg.crack_length * math.cos(cfg.crack_angle)
    margin = cfg.contact_halfwidth + 4 * h
    lo = math.floor((min(cfg.x_start, 0.0) - margin) / h) * h
    hi = math.ceil((max(cfg.x_end, tip_x) + margin) / h) * h
    return lo, hi


def mesh_rail(cfg: CrackConfig) -> tuple[RailMesh, RailMesh]:
    """Mesh the prism once; return (tied, cracked) meshes sharing vertex coordinates."""
    gmsh = gmsh_session()
    geo = gmsh.model.geo
    h, hc = cfg.surface_size, cfg.coarse_size
    x_lo, x_hi = contact_path(cfg)
    centre = 0.5 * (x_lo + x_hi)
    x_left, x_right = centre - 0.5 * cfg.prism_length, centre + 0.5 * cfg.prism_length
    depth = cfg.prism_depth
    e_t = np.array([math.cos(cfg.crack_angle), -math.sin(cfg.crack_angle)])
    n = np.array([math.sin(cfg.crack_angle), math.cos(cfg.crack_angle)])
    tip_xy = cfg.crack_length * e_t

    pts = [geo.addPoint(x, z, 0.0) for x, z in
           [(x_left, 0.0), (x_lo, 0.0), (0.0, 0.0), (x_hi, 0.0), (x_right, 0.0), (x_right, -depth), (x_left, -depth)]]
    p_tip = geo.addPoint(float(tip_xy[0]), float(tip_xy[1]), 0.0)
    lines = [geo.addLine(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))]
    loop = geo.addCurveLoop(lines)
    surf = geo.addPlaneSurface([loop])
    crack = geo.addLine(pts[2], p_tip)
    geo.synchronize()
    gmsh.model.mesh.embed(1, [crack], 2, surf)
    gmsh.model.mesh.setTransfiniteCurve(lines[1], int(round(-x_lo / h)) + 1)
    gmsh.model.mesh.setTransfiniteCurve(lines[2], int(round(x_hi / h)) + 1)

    f_path = _threshold(gmsh, _distance(gmsh, curves=lines[1:3], sampling=4 * int((x_hi - x_lo) / h)),
                        h, hc, 1.5e-3, 1.5e-3 + 4.0 * (hc - h))
    f_face = _threshold(gmsh, _distance(gmsh, curves=[crack], sampling=4 * int(cfg.crack_length / cfg.tip_size)),
                        cfg.face_size, hc, 0.5e-3, 0.5e-3 + 4.0 * (hc - cfg.face_size))
    f_tip = _threshold(gmsh, _distance(gmsh, points=[p_tip]), cfg.tip_size, hc,
                       4 * cfg.tip_size, 4 * cfg.tip_size + 4.0 * (hc - cfg.tip_size))
    f_far = gmsh.model.mesh.field.add("MathEval")
    gmsh.model.mesh.field.setString(f_far, "F", repr(hc))
    f_min = gmsh.model.mesh.field.add("Min")
    gmsh.model.mesh.field.setNumbers(f_min, "FieldsList", [f_path, f_face, f_tip, f_far])
    gmsh.model.mesh.field.setAsBackgroundMesh(f_min)
    gmsh.model.mesh.generate(2)

    p, t, new_of_tag = extract_mesh(gmsh)
    crack_vertices = curve_vertices(gmsh, 1, crack, new_of_tag)
    gmsh.clear()

    s = (p[:, crack_vertices].T @ e_t)
    order = crack_vertices[np.argsort(s)]
    tip = int(order[-1])
    if np.linalg.norm(p[:, tip] - tip_xy) > 1e-9:
        raise RuntimeError("crack tip vertex not found at the expected position")
    minus = order[:-1]
    tied_mesh = TriMesh(p, t)
    common = dict(tip=tip, x_lo=x_lo, x_hi=x_hi, x_left=x_left, x_right=x_right, depth=depth, e_t=e_t, n=n)
    tied = RailMesh(tied_mesh, minus, minus, cracked=False, **common)
    split, plus = split_seam(tied_mesh, minus, origin=np.zeros(2), normal=n)
    cracked = RailMesh(split, minus, plus, cracked=True, **common)
    return tied, cracked


def split_seam(mesh: TriMesh, seam: np.ndarray, origin: np.ndarray, normal: np.ndarray) -> tuple[TriMesh, np.ndarray]:
    """Open a straight crack along existing mesh edges.

    Every vertex in ``seam`` (the crack vertices except the tip(s)) is duplicated; triangles using a seam
    vertex whose centroid lies on the side ``(x − origin)·normal > 0`` are renumbered to the duplicates.
    Returns the new mesh and the duplicate indices (face +), aligned with ``seam`` (face −).
    """
    p, t = mesh.p, mesh.t.copy()
    n_v = p.shape[1]
    plus = np.arange(n_v, n_v + len(seam))
    dup_of = np.full(n_v, -1, dtype=np.int64)
    dup_of[seam] = plus
    centroid = p[:, t].mean(axis=1)
    side = (centroid - origin[:, None]).T @ normal > 0
    touches = (dup_of[t] >= 0)
    for k in range(3):
        sel = touches[k] & side
        t[k, sel] = dup_of[t[k, sel]]
    p_new = np.hstack([p, p[:, seam]])
    return TriMesh(p_new, t), plus


def mesh_wheel(cfg: CrackConfig, half_arc: float) -> WheelMesh:
    """Mesh the wheel disk; the bottom arc (half-length ``half_arc`` in m) is uniformly divided."""
    gmsh = gmsh_session()
    geo = gmsh.model.geo
    R, r_hub, h, hc = cfg.wheel_radius, cfg.hub_radius, cfg.surface_size, 4 * cfg.coarse_size
    n_half = int(math.ceil(half_arc / h))
    theta = n_half * h / R
    c = geo.addPoint(0.0, R, 0.0)

    def on(radius, angle):
        return geo.addPoint(radius * math.cos(angle), R + radius * math.sin(angle), 0.0)

    outer_angles = [-math.pi / 2 - theta, -math.pi / 2 + theta, 0.0, math.pi / 2, math.pi]
    op = [on(R, a) for a in outer_angles]
    outer = [geo.addCircleArc(op[i], c, op[(i + 1) % len(op)]) for i in range(len(op))]
    ip = [on(r_hub, a) for a in (-math.pi / 2, 0.0, math.pi / 2, math.pi)]
    inner = [geo.addCircleArc(ip[i], c, ip[(i + 1) % len(ip)]) for i in range(len(ip))]
    surf = geo.addPlaneSurface([geo.addCurveLoop(outer), geo.addCurveLoop(inner)])
    geo.synchronize()
    gmsh.model.mesh.setTransfiniteCurve(outer[0], 2 * n_half + 1)
    f_rim = _threshold(gmsh, _distance(gmsh, curves=[outer[0]], sampling=8 * n_half),
                       h, hc, 1.5e-3, 1.5e-3 + 4.0 * (hc - h))
    gmsh.model.mesh.field.setAsBackgroundMesh(f_rim)
    gmsh.model.mesh.generate(2)
    p, t, new_of_tag = extract_mesh(gmsh)
    bottom = curve_vertices(gmsh, 1, outer[0], new_of_tag)
    hub = np.unique(np.concatenate([curve_vertices(gmsh, 1, k, new_of_tag) for k in inner]))
    gmsh.clear()
    bottom = bottom[np.argsort(p[0, bottom])]
    return WheelMesh(TriMesh(p, t), bottom, hub, R)
