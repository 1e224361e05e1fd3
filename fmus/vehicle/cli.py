"""``railcosim modes vehicle``: natural frequencies and mode shapes of the vehicle models.

Wired by orchestrator/cli.py as a sub-command: ``add_arguments(parser)`` declares the options on
the ``vehicle`` parser and ``run(args)`` executes it (returns the exit code). Every mode is printed
as one line ``<index> <frequency> Hz  <description>``; ``--plot DIR`` writes one PNG per mode.
"""
from __future__ import annotations

import argparse
from pathlib import Path

MODELS = ("flexible_bogie", "rigid_bogie", "wagon")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", choices=MODELS, default="flexible_bogie", help="vehicle model (default flexible_bogie)")
    parser.add_argument("--max-frequency", type=float, default=1000.0, metavar="HZ",
                        help="list modes up to this frequency (default 1000 Hz)")
    parser.add_argument("--parameter-set", default="default",
                        help="flexible_bogie (and the wagon's bogies) parameter set: default, manchester, worn_wheels")
    parser.add_argument("--set", dest="params", action="append", default=[], metavar="NAME=VALUE",
                        help="override a numeric model parameter, e.g. web_thickness_m=0.03 (repeatable)")
    parser.add_argument("--speed", type=float, metavar="M_PER_S",
                        help="flexible_bogie: also list the damped gyroscopic modes of the reduced model at this speed")
    parser.add_argument("--plot", metavar="DIR", help="write a PNG of every listed mode shape into DIR")


def _parameters(args) -> dict:
    from fmus.vehicle.flexible_bogie_model import parameter_set
    from fmus.vehicle.rigid_bogie_model import freight_bogie_rigid_parameters
    from fmus.vehicle.wagon_model import resolve_wagon_parameters

    model = getattr(args, "model", "flexible_bogie")
    named = getattr(args, "parameter_set", "default")
    if model == "flexible_bogie":
        p = parameter_set(named)
    elif model == "wagon":
        p = resolve_wagon_parameters({"parameter_set": named})
    else:
        p = freight_bogie_rigid_parameters()
    for item in getattr(args, "params", None) or []:
        if "=" not in item:
            raise ValueError(f"--set {item!r}: expected NAME=VALUE")
        name, value = item.split("=", 1)
        name = name.strip()
        if name not in p:
            raise ValueError(f"--set {name}: unknown {model} parameter; valid: {', '.join(sorted(p))}")
        p[name] = float(value)
    return p


def run(args) -> int:
    from fmus.vehicle import modes as vm

    model = getattr(args, "model", "flexible_bogie")
    fmax = float(getattr(args, "max_frequency", 1000.0) or 1000.0)
    try:
        p = _parameters(args)
    except ValueError as exc:
        print(f"error: {exc}")
        return 2
    sections = []
    if model == "flexible_bogie":
        ring = vm.wheel_ring_frequencies(p)
        print(f"wheel web (annular plate, rim as a ring): k_theta {ring['k_theta_N_m_per_rad']:.4g} N m/rad, "
              f"k_axial {ring['k_axial_N_per_m']:.4g} N/m; wheel alone (hub clamped): one-nodal-diameter "
              f"{ring['one_nodal_diameter_Hz']:.2f} Hz (ring tilt), zero-nodal-diameter {ring['zero_nodal_diameter_Hz']:.2f} Hz (ring axial)")
        free = vm.wheelset_free_modes(p, max(fmax, 1000.0))
        print("wheel modes of the free wheelset (paper: one-nodal-diameter 80-100 Hz, zero-nodal-diameter 230-350 Hz):")
        for name, m in vm.paper_wheel_modes(free).items():
            print(f"  {name}: {m.frequency_Hz:.2f} Hz")
        sections = [("free-free wheelset (not rotating)", [m for m in free if m.frequency_Hz <= fmax]),
                    ("bogie on rigid supports (contact points pinned vertically, not rotating)", vm.bogie_supported_modes(p, fmax))]
        speed = getattr(args, "speed", None)
        if speed is not None:
            sections.append((f"reduced bogie running at {speed:g} m/s (wheels free, gyroscopic, damped)",
                             vm.running_modes(p, speed, fmax)))
    elif model == "wagon":
        if getattr(args, "plot", None):
            print("error: --plot draws wheelset and rigid-bogie shapes; it has no wagon view")
            return 2
        sections = [("one wagon on rigid supports (contact points pinned vertically, not rotating)",
                     vm.wagon_supported_modes(p, fmax))]
    else:
        all_modes = vm.rigid_bogie_modes(p, fmax)
        sections = [("rigid bogie on its suspension", [m for m in all_modes if m.system == "rigid_bogie_free"]),
                    ("rigid bogie on rigid supports", [m for m in all_modes if m.system == "rigid_bogie_supported"])]
    for title, modes in sections:
        print(f"{model}: {title}, modes up to {fmax:g} Hz")
        for k, m in enumerate(modes, 1):
            print(f"  {k:3d} {m.frequency_Hz:10.2f} Hz  {m.description}")
    plot_dir = getattr(args, "plot", None)
    if plot_dir:
        written = plot_modes(model, p, sections, Path(plot_dir))
        print(f"wrote {len(written)} mode-shape PNGs to {plot_dir}")
    return 0


def plot_modes(model: str, p: dict, sections, out: Path) -> list[Path]:
    """One PNG per mode: axle deflections (x and z) along the axle with the rim tilts, or DOF bars."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from fmus.vehicle.wheelset_beam import DOFS_PER_NODE, UX, UZ

    out.mkdir(parents=True, exist_ok=True)
    written = []
    fe_ws = fe_bogie = None
    if model == "flexible_bogie":
        from fmus.vehicle.flexible_bogie_model import build_bogie_fe, wheelset_fe
        fe_ws = wheelset_fe(p, with_axleboxes=False)
        fe_bogie = build_bogie_fe(p, speed=0.0)
    for s, (title, modes) in enumerate(sections):
        for k, m in enumerate(modes, 1):
            fig, ax = plt.subplots(figsize=(8, 3.6))
            if m.system in ("wheelset", "flexible_bogie_supported", "flexible_bogie_running"):
                parts = [(fe_ws, 0, "")] if m.system == "wheelset" else \
                    [(ws, fe_bogie.offsets[i], f"ws{i + 1} ") for i, ws in enumerate(fe_bogie.wheelsets)]
                shape = np.real(m.shape)
                scale = np.max(np.abs(shape)) or 1.0
                for fe, off, tag in parts:
                    q = shape[off:off + fe.n] / scale
                    y = fe.nodes
                    for comp, name in ((UZ, "z (vertical)"), (UX, "x (longitudinal)")):
                        ax.plot(y, q[[j * DOFS_PER_NODE + comp for j in range(len(y))]], label=f"{tag}u{name}")
                    for r, (iy, itx, itz) in enumerate(fe.ring_dofs):  # rims: segments across the axle, tilted
                        j = fe.hub_nodes[r]
                        yh = fe.nodes[j] + q[iy]
                        for th, comp, style in ((q[itx], UZ, "k-"), (-q[itz], UX, "k--")):
                            u = q[j * DOFS_PER_NODE + comp]
                            ax.plot([yh + 0.1 * th, yh - 0.1 * th], [u - 0.1, u + 0.1], style, lw=1.5)
                ax.set_xlabel("y along the axle (m)")
                ax.set_ylabel("normalised displacement")
                ax.legend(fontsize=7, loc="best")
            else:
                names = ["frame bounce", "frame pitch", "frame roll", "ws1 bounce", "ws1 roll", "ws2 bounce", "ws2 roll"]
                ax.bar(names, m.shape / (np.max(np.abs(m.shape)) or 1.0))
                ax.tick_params(axis="x", labelsize=7)
            ax.set_title(f"{m.frequency_Hz:.2f} Hz: {m.description[:90]}", fontsize=8)
            fig.tight_layout()
            path = out / f"{model}_{m.system}_{k:03d}_{m.frequency_Hz:.1f}Hz.png"
            fig.savefig(path, dpi=90)
            plt.close(fig)
            written.append(path)
    return written
