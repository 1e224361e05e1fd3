"""Result files of a rolling run: CSV profiles, the NPZ history, and the plots of the paper's Figs 4–5.

Layout under the output directory: ``<variant>/dz.csv`` (``x_m,dz_m``: x from the crack mouth in m, dip
positive downward in m, directly usable as a rail irregularity profile), ``<variant>/sif.csv``
(``x_m,KI_Pa_sqrt_m,KII_Pa_sqrt_m``), ``history.npz`` (every model's per-position arrays, keys
``<model>/<field>``, the surface tractions ``<model>/pressure`` and ``<model>/traction`` in Pa recovered
from the nodal forces, and the configuration), ``sif.png`` (Fig. 4) and ``dz.png`` (Fig. 5).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .config import CrackConfig
from .fe import nodal_pressure
from .rolling import Result


def write_csvs(out: Path, result: Result) -> list[Path]:
    """dz.csv and sif.csv per variant; returns the written paths."""
    paths = []
    for v in result.dz:
        d = out / v
        d.mkdir(parents=True, exist_ok=True)
        np.savetxt(d / "dz.csv", np.column_stack([result.x, result.dz[v]]), delimiter=",", header="x_m,dz_m",
                   comments="", fmt="%.9e")
        np.savetxt(d / "sif.csv", np.column_stack([result.x, result.KI[v], result.KII[v]]), delimiter=",",
                   header="x_m,KI_Pa_sqrt_m,KII_Pa_sqrt_m", comments="", fmt="%.9e")
        paths += [d / "dz.csv", d / "sif.csv"]
    return paths


def write_history(path: Path, result: Result, cfg: CrackConfig) -> Path:
    """All per-position arrays of every model (tied included) in one compressed NPZ."""
    arrays = {f"config/{k}": np.asarray(v) for k, v in dataclasses.asdict(cfg).items()}
    for name, h in result.histories.items():
        for field in dataclasses.fields(h):
            value = getattr(h, field.name)
            if isinstance(value, np.ndarray):
                arrays[f"{name}/{field.name}"] = value
        arrays[f"{name}/pressure"] = nodal_pressure(h.p.T, cfg.surface_size).T
        arrays[f"{name}/traction"] = nodal_pressure(h.q.T, cfg.surface_size).T
    for v in result.dz:
        arrays[f"{v}/dz"] = result.dz[v]
    _savez_deflated(path, arrays)
    return path


def _savez_deflated(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """The file np.savez_compressed writes (np.load reads it), at zlib level 1: half the time for these
    mostly-zero float arrays, the same size within 1 %."""
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for name, a in arrays.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.asanyarray(a), allow_pickle=False)


def plot(out: Path, result: Result, cfg: CrackConfig) -> list[Path]:
    """sif.png (K_I, K_II vs x, paper Fig. 4) and dz.png (Δz vs x, paper Fig. 5)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x_mm = result.x * 1e3
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    for v in result.dz:
        axes[0].plot(x_mm, result.KI[v] / 1e6, label=f"{v}")
        axes[1].plot(x_mm, result.KII[v] / 1e6, label=f"{v}")
    axes[0].set_ylabel("K_I (MPa√m)")
    axes[1].set_ylabel("K_II (MPa√m)")
    axes[1].set_xlabel("wheel-centre position x from the crack mouth (mm)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend()
    axes[0].set_title(f"Crack a = {cfg.crack_length * 1e3:g} mm at {np.degrees(cfg.crack_angle):g}°, "
                      f"{cfg.load / 1e6:g} kN/mm, μ = {cfg.mu:g}, μ_s = {cfg.mu_faces:g}")
    fig.tight_layout()
    p_sif = out / "sif.png"
    fig.savefig(p_sif, dpi=130)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 3.8))
    for v in result.dz:
        ax.plot(x_mm, result.dz[v] * 1e6, label=v)
    ax.set_xlabel("wheel-centre position x from the crack mouth (mm)")
    ax.set_ylabel("Δz (µm, downward)")
    ax.set_title(f"Wheel-centre dip vs the tied model, R = {cfg.wheel_radius * 1e3:g} mm")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    p_dz = out / "dz.png"
    fig.savefig(p_dz, dpi=130)
    plt.close(fig)
    return [p_sif, p_dz]
