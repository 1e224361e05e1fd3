"""Natural frequencies and one-line mode descriptions of the vehicle models (FMI-free).

* ``wheelset_free_modes``: one flexible wheelset, free-free (no axle boxes, no suspension), not rotating.
* ``bogie_supported_modes``: the flexible bogie on rigid supports (the four contact points pinned
  vertically), not rotating; the wheelset spin modes appear as rigid-body modes at 0 Hz.
* ``wagon_supported_modes``: one wagon (two flexible bogies under a rigid car body) on rigid supports.
* ``rigid_bogie_modes``: the rigid bogie on its suspension (free) and on rigid supports.
* ``wheel_ring_frequencies``: the wheel alone with its hub clamped: one-nodal-diameter (ring tilt,
  sqrt(k_theta / I_d)) and zero-nodal-diameter (ring axial, sqrt(k_axial / m_ring)).

Descriptions come from the share of each mode's kinetic energy per DOF group and, for bending,
from the number of sign changes (nodes) and the symmetry of the deflection along the axle.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fmus.vehicle.wheelset_beam import DOFS_PER_NODE, PHI, SX, SZ, UX, UZ, WheelsetFE

RIGID_HZ = 0.5  # below: rigid-body mode


@dataclass
class Mode:
    frequency_Hz: float
    description: str
    shape: np.ndarray  # mass-normalised physical coordinates of the system it came from
    system: str  # 'wheelset', 'flexible_bogie_supported', 'rigid_bogie_free', 'rigid_bogie_supported'


def _eig(K: np.ndarray, M: np.ndarray, N: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (Hz) and mass-normalised shapes; constrained to q = N r if N is given."""
    from scipy.linalg import eigh

    if N is None:
        w2, Phi = eigh(K, M)
    else:
        w2, R = eigh(N.T @ K @ N, N.T @ M @ N)
        Phi = N @ R
    return np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi), Phi


def _wheelset_groups(fe: WheelsetFE, offset: int = 0) -> dict[str, np.ndarray]:
    nn = len(fe.nodes)
    node = lambda comps: np.array([offset + j * DOFS_PER_NODE + c for j in range(nn) for c in comps])
    return {"vertical": node((UZ, SZ)), "longitudinal": node((UX, SX)), "torsion": node((PHI,)),
            "lateral": np.array([offset + fe.y_axle] + [offset + d[0] for d in fe.ring_dofs]),
            "rim tilt": np.array([offset + d for t in fe.ring_dofs for d in t[1:]])}


def _shares(shape: np.ndarray, M: np.ndarray, groups: dict[str, np.ndarray]) -> dict[str, float]:
    Mq = M @ shape
    total = float(shape @ Mq)
    return {g: float(shape[idx] @ Mq[idx]) / total for g, idx in groups.items()}


def _profile_text(fe: WheelsetFE, q: np.ndarray, comp: int) -> str:
    """'symmetric, 2 nodes' for the displacement component ``comp`` along the axle."""
    u = q[[j * DOFS_PER_NODE + comp for j in range(len(fe.nodes))]]
    amp = np.max(np.abs(u))
    if amp == 0:
        return ""
    s = np.sign(np.where(np.abs(u) > 1e-3 * amp, u, 0.0))
    s = s[s != 0]
    nodes = int(np.sum(s[1:] != s[:-1]))
    mirrored = u[::-1]
    sym = "symmetric" if np.linalg.norm(u - mirrored) < np.linalg.norm(u + mirrored) else "antisymmetric"
    return f"{sym}, {nodes} node{'s' if nodes != 1 else ''}"


def describe_wheelset_mode(fe: WheelsetFE, q: np.ndarray, f: float, offset: int = 0, M: np.ndarray | None = None) -> str:
    """One line for the wheelset part q (local coordinates) of a mode of frequency f (Hz)."""
    M = fe.M if M is None else M
    local = q[offset:offset + fe.n] if len(q) != fe.n else q
    shares = _shares(local, fe.M, _wheelset_groups(fe))
    dominant = max(shares, key=shares.get)
    tilt = shares["rim tilt"]
    if f < RIGID_HZ:
        kind = {"vertical": "vertical translation/rotation", "longitudinal": "longitudinal translation/yaw",
                "torsion": "spin about the axle", "lateral": "lateral translation", "rim tilt": "rotation"}[dominant]
        return f"rigid body: {kind}"
    rings = [local[t[0]] for t in fe.ring_dofs]
    if dominant == "lateral":
        ya = local[fe.y_axle]
        if max(abs(r - ya) for r in rings) < 0.2 * max(abs(r) for r in rings):
            return f"lateral translation of the wheelset (rims moving with the axle), {100 * shares['lateral']:.0f} % KE"
        phase = "in phase (axle moving against them)" if rings[0] * rings[1] > 0 else "in opposition (axle still)"
        return f"zero-nodal-diameter wheel mode: rims translating axially {phase}, {100 * shares['lateral']:.0f} % KE"
    if dominant == "torsion":
        return f"torsion ({_profile_text(fe, local, PHI)})"
    plane, comp = ("vertical", UZ) if shares["vertical"] + _tilt_share(fe, local, "x") >= \
        shares["longitudinal"] + _tilt_share(fe, local, "z") else ("horizontal", UX)
    u = local[[j * DOFS_PER_NODE + comp for j in range(len(fe.nodes))]]
    fit = np.polyval(np.polyfit(fe.nodes, u, 1), fe.nodes)
    if np.abs(u - fit).max() < 0.05 * max(np.abs(u).max(), 1e-300):  # straight axle: rigid motion on springs
        sym = "symmetric" in _profile_text(fe, local, comp).split(",")[0] and "anti" not in _profile_text(fe, local, comp)
        kind = {("vertical", True): "bounce", ("vertical", False): "roll",
                ("horizontal", True): "longitudinal translation", ("horizontal", False): "yaw"}[plane, sym]
        text = f"wheelset {kind} (axle straight)"
    else:
        text = f"{plane}-plane bending ({_profile_text(fe, local, comp)})"
    if tilt > 0.3:
        k = 1 if plane == "vertical" else 2
        tilts = [local[t[k]] for t in fe.ring_dofs]
        sense = "in the same sense" if tilts[0] * tilts[-1] > 0 else "in opposite senses"
        text = f"one-nodal-diameter wheel mode: rims tilting {sense} about the " \
               f"{'longitudinal' if plane == 'vertical' else 'vertical'} diameter ({100 * tilt:.0f} % KE), {text}"
    return text


def _tilt_share(fe: WheelsetFE, q: np.ndarray, axis: str) -> float:
    k = 1 if axis == "x" else 2
    idx = [t[k] for t in fe.ring_dofs]
    Mq = fe.M @ q
    return float(q[idx] @ Mq[idx]) / float(q @ Mq)


def wheelset_free_modes(params: dict | None = None, max_frequency: float = 2000.0) -> list[Mode]:
    """Free-free flexible wheelset (without axle boxes), not rotating."""
    from fmus.vehicle.flexible_bogie_model import parameter_set, wheelset_fe

    p = parameter_set("default") if params is None else params
    fe = wheelset_fe(p, with_axleboxes=False)
    f, Phi = _eig(fe.K, fe.M)
    return [Mode(float(f[k]), describe_wheelset_mode(fe, Phi[:, k], f[k]), Phi[:, k], "wheelset")
            for k in range(len(f)) if f[k] <= max_frequency]


def paper_wheel_modes(modes: list[Mode]) -> dict[str, Mode]:
    """The wheel modes the source paper names, from the free-free wheelset's modes (lowest of each kind).

    Keys: 'one-nodal-diameter, rims in opposite senses' (with the axle's first bending), 'one-nodal-diameter,
    rims in the same sense', 'zero-nodal-diameter, rims in opposition', 'zero-nodal-diameter, rims in phase'.
    """
    kinds = {"one-nodal-diameter, rims in opposite senses": ("one-nodal-diameter", "in opposite senses"),
             "one-nodal-diameter, rims in the same sense": ("one-nodal-diameter", "in the same sense"),
             "zero-nodal-diameter, rims in opposition": ("zero-nodal-diameter", "in opposition"),
             "zero-nodal-diameter, rims in phase": ("zero-nodal-diameter", "in phase")}
    found = {}
    for key, (family, pattern) in kinds.items():
        match = [m for m in modes if m.description.startswith(family) and pattern in m.description]
        if match:
            found[key] = min(match, key=lambda m: m.frequency_Hz)
    return found


def wheel_ring_frequencies(params: dict | None = None) -> dict[str, float]:
    """Wheel alone, hub clamped: ring tilt (one-nodal-diameter) and ring axial (zero-nodal-diameter), Hz."""
    from fmus.vehicle.flexible_bogie_model import parameter_set, wheel_inertias
    from fmus.vehicle.wheel_web import membrane_stiffness, web_geometry

    p = parameter_set("default") if params is None else params
    wi = wheel_inertias(p)
    k = membrane_stiffness(web_geometry(p))
    return {"one_nodal_diameter_Hz": float(np.sqrt(k["k_theta"] / wi["ring_I_diametral"]) / (2 * np.pi)),
            "zero_nodal_diameter_Hz": float(np.sqrt(k["k_axial"] / wi["ring_mass"]) / (2 * np.pi)),
            "k_theta_N_m_per_rad": k["k_theta"], "k_axial_N_per_m": k["k_axial"]}


def _null_space(Cn: np.ndarray) -> np.ndarray:
    from scipy.linalg import null_space

    return null_space(Cn)


def bogie_supported_modes(params: dict | None = None, max_frequency: float = 2000.0) -> list[Mode]:
    """Flexible bogie with its four contact points pinned vertically, not rotating."""
    from fmus.vehicle.flexible_bogie_model import (
        FRAME_DOFS,
        build_bogie_fe,
        parameter_set,
    )

    p = parameter_set("default") if params is None else params
    fe = build_bogie_fe(p, speed=0.0)
    f, Phi = _eig(fe.K, fe.M, _null_space(fe.rows["z"]))
    groups = {}
    for k, ws in enumerate(fe.wheelsets):
        for g, idx in _wheelset_groups(ws, fe.offsets[k]).items():
            groups[f"wheelset {k + 1} {g}"] = idx
    frame_names = {"x": "longitudinal", "y": "lateral", "z": "bounce", "roll": "roll", "pitch": "pitch", "yaw": "yaw"}
    for d, name in enumerate(FRAME_DOFS):
        groups[f"frame {frame_names[name]}"] = np.array([fe.frame + d])
    modes = []
    for k in range(len(f)):
        if f[k] > max_frequency:
            continue
        q = Phi[:, k]
        shares = _shares(q, fe.M, groups)
        top = sorted(shares, key=shares.get, reverse=True)[:2]
        ws_share = [sum(v for g, v in shares.items() if g.startswith(f"wheelset {w + 1}")) for w in range(2)]
        w = int(np.argmax(ws_share))
        detail = describe_wheelset_mode(fe.wheelsets[w], q[fe.offsets[w]:fe.offsets[w] + fe.wheelsets[w].n], f[k])
        phase = ""
        if min(ws_share) > 0.2:
            a, b = (q[fe.offsets[i]:fe.offsets[i] + fe.wheelsets[i].n] for i in range(2))
            phase = ", wheelsets in phase" if a @ b > 0 else ", wheelsets in opposition"
        lead = " + ".join(f"{g} {100 * shares[g]:.0f} %" for g in top if shares[g] > 0.05)
        text = f"{lead}; wheelset {w + 1}: {detail}{phase}" if max(ws_share) > 0.3 else lead
        modes.append(Mode(float(f[k]), text, q, "flexible_bogie_supported"))
    return modes


def wagon_supported_modes(params: dict | None = None, max_frequency: float = 2000.0) -> list[Mode]:
    """One wagon (fmus.vehicle.wagon_model) with its eight contact points pinned vertically, not rotating.

    Each mode is named by the DOF groups with the largest shares of its kinetic energy: the car body's
    bounce, roll and pitch, each bogie's frame DOFs and each wheelset.
    """
    from fmus.vehicle.flexible_bogie_model import CAR_BODY_DOFS, FRAME_DOFS
    from fmus.vehicle.wagon_model import build_wagon_fe, resolve_wagon_parameters

    p = resolve_wagon_parameters({}) if params is None else params
    fe = build_wagon_fe(p, speed=0.0)
    f, Phi = _eig(fe.K, fe.M, _null_space(fe.rows["z"]))
    names = {"x": "longitudinal", "y": "lateral", "z": "bounce", "roll": "roll", "pitch": "pitch", "yaw": "yaw"}
    groups = {f"car body {names[d]}": np.array([fe.car_bodies[0] + k]) for k, d in enumerate(CAR_BODY_DOFS)}
    for b, f0 in enumerate(fe.frames):
        groups |= {f"bogie {b + 1} frame {names[d]}": np.array([f0 + k]) for k, d in enumerate(FRAME_DOFS)}
    for k, (ws, off) in enumerate(zip(fe.wheelsets, fe.offsets)):
        groups[f"wheelset {k + 1}"] = np.arange(off, off + ws.n)
    modes = []
    for k in np.flatnonzero(f <= max_frequency):
        shares = _shares(Phi[:, k], fe.M, groups)
        top = [g for g in sorted(shares, key=shares.get, reverse=True)[:3] if shares[g] > 0.05]
        modes.append(Mode(float(f[k]), " + ".join(f"{g} {100 * shares[g]:.0f} %" for g in top), Phi[:, k],
                          "wagon_supported"))
    return modes


def rigid_bogie_modes(params: dict | None = None, max_frequency: float = 2000.0) -> list[Mode]:
    """Rigid bogie: modes on its suspension (free wheels) and with the contact points pinned."""
    from fmus.vehicle.rigid_bogie_model import (
        freight_bogie_rigid_parameters,
        rigid_bogie_system,
    )

    p = freight_bogie_rigid_parameters() if params is None else params
    sys = rigid_bogie_system(p)
    names = ["frame bounce", "frame pitch", "frame roll", "wheelset 1 bounce", "wheelset 1 roll",
             "wheelset 2 bounce", "wheelset 2 roll"]
    modes = []
    for system, N in (("rigid_bogie_free", None), ("rigid_bogie_supported", _null_space(sys.W))):
        f, Phi = _eig(sys.K, sys.M, N)
        label = "on suspension" if N is None else "on rigid supports"
        for k in range(len(f)):
            if f[k] > max_frequency:
                continue
            q = Phi[:, k]
            e = q * (sys.M @ q)
            e = e / e.sum()
            top = [i for i in np.argsort(e)[::-1][:2] if e[i] > 0.05]
            modes.append(Mode(float(f[k]), f"{label}: " + " + ".join(f"{names[i]} {100 * e[i]:.0f} %" for i in top), q, system))
    return modes


def running_modes(params: dict | None = None, speed: float | None = None, max_frequency: float = 2000.0) -> list[Mode]:
    """Damped, gyroscopic modes of the reduced flexible bogie as integrated (wheels free, at ``speed`` m/s).

    Frequencies are |Im(lambda)|/2pi of the state matrix; the description adds the damping ratio
    -Re(lambda)/|lambda| and the whirl split by the spin. Pairs of complex conjugates are listed once;
    overdamped and the two free spin modes (lambda = 0) are left out.
    """
    from fmus.vehicle.flexible_bogie_model import FlexibleBogie, parameter_set

    p = dict(parameter_set("default") if params is None else params)
    if speed is not None:
        p["speed_m_per_s"] = float(speed)
    model = FlexibleBogie(p)
    lam, vec = np.linalg.eig(model.A)
    m = model.n_coordinates
    fe = model.fe
    out = []
    for k in np.argsort(np.abs(lam.imag)):
        if lam[k].imag <= 1e-6 or abs(lam[k]) < 1e-2 or lam[k].imag / (2 * np.pi) > max_frequency:
            continue
        q = model.reduction.T @ vec[:m, k]
        q = q * np.exp(-1j * np.angle(q[np.argmax(np.abs(q))]))
        f = lam[k].imag / (2 * np.pi)
        zeta = -lam[k].real / abs(lam[k])
        shares = np.abs(q) ** 2 * np.diag(fe.M)
        w = int(np.argmax([shares[fe.offsets[i]:fe.offsets[i] + fe.wheelsets[i].n].sum() for i in range(2)]))
        ws_share = shares[fe.offsets[w]:fe.offsets[w] + fe.wheelsets[w].n].sum() / shares.sum()
        if ws_share > 0.3:
            text = f"wheelset {w + 1}: " + describe_wheelset_mode(fe.wheelsets[w], q.real[fe.offsets[w]:fe.offsets[w] + fe.wheelsets[w].n], f)
        else:
            names = ["longitudinal", "lateral", "bounce", "roll", "pitch", "yaw"]
            text = "frame " + names[int(np.argmax(shares[fe.frame:fe.frame + 6]))]
        out.append(Mode(float(f), f"damping {100 * zeta:.2f} %; {text}", q, "flexible_bogie_running"))
    return out
