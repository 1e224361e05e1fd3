"""Finite-element model of a flexible wheelset: rotating stepped shaft plus rigid rings on membranes (FMI-free).

Frame (the track frame): x along travel, y lateral to the right, z downward; right-handed. The axle
lies along y. Small rotations are rotation vectors (theta_x, theta_y, theta_z) about +x, +y, +z.

Axle: Euler-Bernoulli beam elements (Hermite cubics) in the two bending planes, optionally with the
rotary inertia of the cross-sections (Rayleigh beam) or as Timoshenko elements (shear deformation and
rotary inertia, interdependent interpolation), and linear torsion elements. Node DOFs, in
order: ``ux`` (m), ``ux'`` = dux/dy (-), ``uz`` (m), ``uz'`` = duz/dy (-), ``phi`` (rad, torsion
about +y). The cross-section rotations are theta_x = uz' and theta_z = -ux' (with Timoshenko
elements ``ux'`` and ``uz'`` are these section rotations, no longer the slopes). The axle is axially
rigid (as in the source paper): one lateral DOF ``y_axle`` (m) for the whole shaft.

Wheels: a rigid ring (rim plus outer web) per wheel with three own DOFs ``y`` (axial translation, m),
``theta_x``, ``theta_z`` (rotations about diameters, rad); it follows its hub node radially
(ux, uz) and in torsion (phi), and is tied to it by a massless membrane: a rotational spring
about each diameter (k_theta, on theta_ring - theta_hub_node) and an axial spring (k_axial, on
y_ring - y_axle). The hub part of the wheel (hub plus inner web) is lumped rigidly at the hub node.

Rotation: the wheelset spins about +y at omega_s (rad/s; omega_s = -V/R for forward running,
see flexible_bogie_model). For every spinning inertia (axle sections, hubs, rings) with polar
moment I_p the linearised gyroscopic moments are, per unit omega_s, the skew matrix
G1 = I_p (Rz^T Rx - Rx^T Rz) on the rotation maps Rx (theta_x) and Rz (theta_z); equations
M q'' + (C + omega_s G1) q' + (K + tau omega_s KR) q = f. Material damping is Kelvin-Voigt with
retardation time tau acting on the strain rate seen in the spinning material: it gives the
damping tau*KV (KV the elastic stiffness of the spinning parts) plus the circulatory stiffness
tau*omega_s*KR (KR skew, from the rotation of the bending planes: (d/dt)_rot u = u' - omega x u).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

DOFS_PER_NODE = 5
UX, SX, UZ, SZ, PHI = range(DOFS_PER_NODE)  # ux, ux', uz, uz', phi within a node


# --------------------------------------------------------------------------- element matrices
def bending_element(L: float, EI: float, rho_A: float, kGA: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(K, M, P) of a beam element of length L on (w1, t1, w2, t2).

    Euler-Bernoulli (``kGA`` None): Hermite cubics, t = w' (slope). K = EI int N''^T N'',
    M = rho_A int N^T N (consistent translational mass), P = int N'^T N' (times rho*I the rotary
    inertia, times rho*I_p*omega the gyroscopic coupling).
    Timoshenko (shear rigidity ``kGA``, N): the interdependent interpolation of Friedman & Kosmatka
    (Comput. Struct. 47, 1993), exact for a static element, t = cross-section rotation, with
    Phi = 12 EI / (kGA L^2); P is then int N_t^T N_t of the rotation field. Phi = 0 gives the
    Euler-Bernoulli matrices.
    """
    F = 0.0 if kGA is None else 12 * EI / (kGA * L * L)
    L2, L3 = L * L, L ** 3
    K = EI / ((1 + F) * L3) * np.array([[12, 6 * L, -12, 6 * L],
                                        [6 * L, (4 + F) * L2, -6 * L, (2 - F) * L2],
                                        [-12, -6 * L, 12, -6 * L],
                                        [6 * L, (2 - F) * L2, -6 * L, (4 + F) * L2]])
    a, b = 70 * F * F + 147 * F + 78, (35 * F * F + 77 * F + 44) * L / 4
    c, d = 35 * F * F + 63 * F + 27, (35 * F * F + 63 * F + 26) * L / 4
    e, g = (7 * F * F + 14 * F + 8) * L2 / 4, (7 * F * F + 14 * F + 6) * L2 / 4
    M = rho_A * L / (210 * (1 + F) ** 2) * np.array([[a, b, c, -d],
                                                     [b, e, d, -g],
                                                     [c, d, a, -b],
                                                     [-d, -g, -b, e]])
    h, k, m = (3 - 15 * F) * L, (10 * F * F + 5 * F + 4) * L2, (5 * F * F - 5 * F - 1) * L2
    P = 1 / (30 * (1 + F) ** 2 * L) * np.array([[36, h, -36, h],
                                                [h, k, -h, m],
                                                [-36, -h, 36, -h],
                                                [h, m, -h, k]])
    return K, M, P


def torsion_element(L: float, GJ: float, rho_J: float) -> tuple[np.ndarray, np.ndarray]:
    """(K, M) of a linear torsion element on (phi1, phi2)."""
    K = GJ / L * np.array([[1.0, -1.0], [-1.0, 1.0]])
    M = rho_J * L / 6 * np.array([[2.0, 1.0], [1.0, 2.0]])
    return K, M


# --------------------------------------------------------------------------- geometry
@dataclass(frozen=True)
class ShaftSegment:
    """A cylindrical axle section from y0 to y1 (m) of outer diameter d (m)."""

    y0: float
    y1: float
    d: float


def mesh_nodes(segments: list[ShaftSegment], max_element_length: float, required: tuple[float, ...] = ()) -> np.ndarray:
    """Node positions: segment ends and ``required`` points, each interval split evenly to <= max length."""
    points = sorted({round(float(v), 12) for s in segments for v in (s.y0, s.y1)} | {round(float(v), 12) for v in required})
    nodes = [points[0]]
    for a, b in itertools.pairwise(points):
        n = max(1, int(np.ceil((b - a) / max_element_length - 1e-9)))
        nodes.extend(a + (b - a) * np.arange(1, n + 1) / n)
    return np.array(nodes)


def segment_diameter(segments: list[ShaftSegment], y: float) -> float:
    for s in segments:
        if s.y0 - 1e-12 <= y <= s.y1 + 1e-12:
            return s.d
    raise ValueError(f"y = {y} m lies outside the axle segments")


@dataclass(frozen=True)
class Material:
    E: float  # Pa
    nu: float
    rho: float  # kg/m^3

    @property
    def G(self) -> float:
        return self.E / (2 * (1 + self.nu))


@dataclass(frozen=True)
class Ring:
    """A rigid wheel ring on a membrane at hub position y_hub (m)."""

    y_hub: float
    mass: float  # kg
    I_diametral: float  # kg m^2
    I_polar: float  # kg m^2
    k_theta: float  # N m/rad, membrane, about each diameter
    k_axial: float  # N/m, membrane, axial
    hub_mass: float = 0.0  # kg, rigid on the axle at the hub node
    hub_I_diametral: float = 0.0
    hub_I_polar: float = 0.0


@dataclass
class WheelsetFE:
    """Assembled wheelset matrices (local DOF numbering) and index maps; see the module docstring."""

    nodes: np.ndarray
    M: np.ndarray
    K: np.ndarray  # elastic stiffness (axle + membranes)
    KV: np.ndarray  # stiffness of the visco-elastic (Kelvin-Voigt) parts: here equal to K
    G1: np.ndarray  # gyroscopic matrix per unit spin (skew)
    KR: np.ndarray  # circulatory stiffness per unit spin and unit retardation time (skew)
    rings: list[Ring]
    ring_dofs: list[tuple[int, int, int]]  # (y, theta_x, theta_z) of each ring
    hub_nodes: list[int]
    y_axle: int
    labels: list[str] = field(default_factory=list)

    @property
    def n(self) -> int:
        return self.M.shape[0]

    def node_dof(self, j: int, comp: int) -> int:
        return j * DOFS_PER_NODE + comp

    def node_index(self, y: float) -> int:
        j = int(np.argmin(np.abs(self.nodes - y)))
        if abs(self.nodes[j] - y) > 1e-9:
            raise ValueError(f"no axle node at y = {y} m")
        return j

    def row(self, pairs) -> np.ndarray:
        r = np.zeros(self.n)
        for dof, value in pairs:
            r[dof] += value
        return r

    def node_rotation_rows(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """Maps q -> theta_x and q -> theta_z of the axle cross-section at node j."""
        return self.row([(self.node_dof(j, SZ), 1.0)]), self.row([(self.node_dof(j, SX), -1.0)])

    def contact_rows(self, ring: int, R: float, e: float) -> dict[str, np.ndarray]:
        """Displacement maps of the wheel material point at the contact (bottom of ring ``ring``).

        The point sits at (0, e, R) from the ring centre (e lateral offset of the contact from the
        ring centre, R radius). Returns rows 'x', 'y', 'z' (displacement of the material point, m)
        and 'theta_x', 'theta_z' (ring rotations, rad).
        """
        j = self.hub_nodes[ring]
        iy, itx, itz = self.ring_dofs[ring]
        return {
            "x": self.row([(self.node_dof(j, UX), 1.0), (self.node_dof(j, PHI), R), (itz, -e)]),
            "y": self.row([(iy, 1.0), (itx, -R)]),
            "z": self.row([(self.node_dof(j, UZ), 1.0), (itx, e)]),
            "theta_x": self.row([(itx, 1.0)]),
            "theta_z": self.row([(itz, 1.0)]),
        }

    def rotating_unbalance(self, ring: int, static_kg_m: float, static_angle: float,
                           couple_kg_m2: float, couple_angle: float) -> np.ndarray:
        """n x 2 loads [P_c, P_s] of the unbalance of wheel ``ring`` per unit spin squared.

        With the spin omega_s about +y the generalised force is f(t) = omega_s^2 (P_c cos(omega_s t) +
        P_s sin(omega_s t)). Static unbalance U = m e (kg m): a mass whose direction from the axis is
        the rotation about +y by chi = omega_s t + ``static_angle`` of the downward vertical, u = (sin chi,
        0, cos chi); its centrifugal force U omega_s^2 u acts on the hub node (the ring moves radially
        with it). Couple unbalance U_c (kg m^2): equal and opposite masses on either side of the wheel
        plane, the one on the +y side at angle ``couple_angle``; its moment U_c omega_s^2 (e_y x u) =
        U_c omega_s^2 (cos chi, 0, -sin chi) acts on the ring's tilts (theta_x, theta_z).
        """
        j = self.hub_nodes[ring]
        _, itx, itz = self.ring_dofs[ring]

        def sin_chi(a):  # sin(omega_s t + a) = sin a cos(omega_s t) + cos a sin(omega_s t): coefficients
            return np.array([np.sin(a), np.cos(a)])

        def cos_chi(a):
            return np.array([np.cos(a), -np.sin(a)])

        P = np.zeros((self.n, 2))
        P[self.node_dof(j, UX)] += static_kg_m * sin_chi(static_angle)
        P[self.node_dof(j, UZ)] += static_kg_m * cos_chi(static_angle)
        P[itx] += couple_kg_m2 * cos_chi(couple_angle)
        P[itz] -= couple_kg_m2 * sin_chi(couple_angle)
        return P

    def rigid_translation(self, axis: str) -> np.ndarray:
        """q of a unit rigid translation along 'x', 'y' or 'z'."""
        q = np.zeros(self.n)
        if axis == "y":
            q[self.y_axle] = 1.0
            for iy, _, _ in self.ring_dofs:
                q[iy] = 1.0
        else:
            q[[self.node_dof(j, UX if axis == "x" else UZ) for j in range(len(self.nodes))]] = 1.0
        return q


def _add(A: np.ndarray, idx, block: np.ndarray) -> None:
    A[np.ix_(idx, idx)] += block


def shear_coefficient(nu: float) -> float:
    """Timoshenko shear coefficient of a solid circular section (Cowper 1966): 6(1 + nu)/(7 + 6 nu)."""
    return 6 * (1 + nu) / (7 + 6 * nu)


def assemble_wheelset(nodes: np.ndarray, segments: list[ShaftSegment], material: Material, rings: list[Ring],
                      rotary_inertia: bool = True, extra_masses: dict[int, float] | None = None,
                      shear_deformation: bool = False) -> WheelsetFE:
    """Assemble axle (elements between ``nodes``), rings, hubs and lumped ``extra_masses`` {node: kg}.

    ``shear_deformation``: Timoshenko elements (the rotation DOFs are then the cross-section rotations).
    """
    nn = len(nodes)
    n = nn * DOFS_PER_NODE + 1 + 3 * len(rings)
    M, K, G1, KR = (np.zeros((n, n)) for _ in range(4))
    y_axle = nn * DOFS_PER_NODE
    m_axle = 0.0
    for j in range(nn - 1):
        L = nodes[j + 1] - nodes[j]
        d = segment_diameter(segments, 0.5 * (nodes[j] + nodes[j + 1]))
        A, I = np.pi * d ** 2 / 4, np.pi * d ** 4 / 64
        J = 2 * I
        kGA = shear_coefficient(material.nu) * material.G * A if shear_deformation else None
        Kb, Mb, P = bending_element(L, material.E * I, material.rho * A, kGA)
        if rotary_inertia:
            Mb = Mb + material.rho * I * P
        Kt, Mt = torsion_element(L, material.G * J, material.rho * J)
        a, b = j * DOFS_PER_NODE, (j + 1) * DOFS_PER_NODE
        ix = [a + UX, a + SX, b + UX, b + SX]
        iz = [a + UZ, a + SZ, b + UZ, b + SZ]
        it = [a + PHI, b + PHI]
        for idx in (ix, iz):
            _add(M, idx, Mb)
            _add(K, idx, Kb)
        _add(M, it, Mt)
        _add(K, it, Kt)
        # circulatory (rotating Kelvin-Voigt) coupling of the two bending planes: f_x += tau w Kb u_z, f_z -= tau w Kb u_x
        KR[np.ix_(ix, iz)] += -Kb
        KR[np.ix_(iz, ix)] += Kb
        # gyroscopic: theta_x = N' a_z, theta_z = -N' a_x: G1 = rho I_p (Rz^T Rx - Rx^T Rz) = rho J (S_z^T P S_x - S_x^T P S_z)
        G1[np.ix_(iz, ix)] += material.rho * J * P
        G1[np.ix_(ix, iz)] -= material.rho * J * P
        m_axle += material.rho * A * L
    M[y_axle, y_axle] += m_axle  # axially rigid shaft

    fe = WheelsetFE(nodes=np.asarray(nodes, float), M=M, K=K, KV=K, G1=G1, KR=KR, rings=list(rings),
                    ring_dofs=[], hub_nodes=[], y_axle=y_axle)
    for j, mass in (extra_masses or {}).items():
        for c in (UX, UZ):
            M[fe.node_dof(j, c), fe.node_dof(j, c)] += mass
        M[y_axle, y_axle] += mass

    def gyro(Rx: np.ndarray, Rz: np.ndarray, Ip: float) -> np.ndarray:
        return Ip * (np.outer(Rz, Rx) - np.outer(Rx, Rz))

    for r, ring in enumerate(rings):
        base = nn * DOFS_PER_NODE + 1 + 3 * r
        iy, itx, itz = base, base + 1, base + 2
        fe.ring_dofs.append((iy, itx, itz))
        j = fe.node_index(ring.y_hub)
        fe.hub_nodes.append(j)
        # ring: radial translation and spin with the hub node, own axial translation and tilts
        for c in (UX, UZ):
            M[fe.node_dof(j, c), fe.node_dof(j, c)] += ring.mass + ring.hub_mass
        M[fe.node_dof(j, PHI), fe.node_dof(j, PHI)] += ring.I_polar + ring.hub_I_polar
        M[iy, iy] += ring.mass
        M[y_axle, y_axle] += ring.hub_mass
        M[itx, itx] += ring.I_diametral
        M[itz, itz] += ring.I_diametral
        Rx_n, Rz_n = fe.node_rotation_rows(j)
        M += ring.hub_I_diametral * (np.outer(Rx_n, Rx_n) + np.outer(Rz_n, Rz_n))
        Rx_r, Rz_r = fe.row([(itx, 1.0)]), fe.row([(itz, 1.0)])
        G1 += gyro(Rx_r, Rz_r, ring.I_polar) + gyro(Rx_n, Rz_n, ring.hub_I_polar)
        # membrane
        dx, dz = Rx_r - Rx_n, Rz_r - Rz_n
        da = fe.row([(iy, 1.0), (y_axle, -1.0)])
        K += ring.k_theta * (np.outer(dx, dx) + np.outer(dz, dz)) + ring.k_axial * np.outer(da, da)
        KR += ring.k_theta * (np.outer(dz, dx) - np.outer(dx, dz))
    fe.KV = K.copy()
    fe.labels = dof_labels(fe)
    return fe


def dof_labels(fe: WheelsetFE) -> list[str]:
    names = ("ux", "ux'", "uz", "uz'", "phi")
    labels = [f"node{j}.{names[c]}" for j in range(len(fe.nodes)) for c in range(DOFS_PER_NODE)]
    labels.append("y_axle")
    for r in range(len(fe.ring_dofs)):
        labels += [f"ring{r}.y", f"ring{r}.theta_x", f"ring{r}.theta_z"]
    return labels


def uniform_free_free_frequencies(length: float, diameter: float, material: Material, n_elements: int,
                                  n_modes: int = 3) -> np.ndarray:
    """Lowest elastic bending frequencies (Hz) of a uniform free-free Euler-Bernoulli shaft (one plane)."""
    from scipy.linalg import eigh

    nodes = np.linspace(0.0, length, n_elements + 1)
    fe = assemble_wheelset(nodes, [ShaftSegment(0.0, length, diameter)], material, [], rotary_inertia=False)
    iz = [fe.node_dof(j, c) for j in range(len(nodes)) for c in (UZ, SZ)]
    w2 = eigh(fe.K[np.ix_(iz, iz)], fe.M[np.ix_(iz, iz)], eigvals_only=True)
    w2 = np.sort(w2)[2:2 + n_modes]  # two rigid-body modes (translation, rotation)
    return np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)
