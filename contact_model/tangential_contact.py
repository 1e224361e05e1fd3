"""Tangential forces at four wheels from a chosen creep law (FMI-free dispatch over contact_model's laws).

Creepages from the wheel kinematics: xi = vx_slip/V, eta = vy/V, phi = omega_z/V (V > 0 the running
speed, see contact_model.creep_result for the frame and signs); patch semi-axes and normal force
from the normal contact. Forces act on the wheel. A wheel out of contact, or with all creepages
zero, carries no tangential force (the laws are not called: it costs nothing on a vertical-only
run).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from contact_model.creep_linear import kalker_linear
from contact_model.fastsim import fastsim
from contact_model.kalker_coefficients import creep_coefficients
from contact_model.shen_hedrick_elkins import shen_hedrick_elkins

CREEP_LAWS = {"none": None, "linear": kalker_linear, "fastsim": fastsim, "she": shen_hedrick_elkins}


@dataclass(frozen=True)
class TangentialResult:
    """Per wheel: Fx, Fy (N), Mz (N m; 0 where the law gives none), creepages xi, eta (-), phi (1/m), adhesion (-)."""

    Fx: np.ndarray
    Fy: np.ndarray
    Mz: np.ndarray
    xi: np.ndarray
    eta: np.ndarray
    phi: np.ndarray
    adhesion: np.ndarray


class TangentialContact:
    """Creep forces of four wheels with one law, friction coefficient and material."""

    def __init__(self, law: str, mu: float, E: float, nu: float, axis_ratio: float):
        if law not in CREEP_LAWS:
            raise ValueError(f"creep law must be one of {tuple(CREEP_LAWS)}, got {law!r}")
        if not mu >= 0:
            raise ValueError(f"friction coefficient must be >= 0, got {mu!r}")
        self.law, self.mu, self.nu = law, mu, nu
        self.G = E / (2 * (1 + nu))
        # the Hertz ellipse keeps its shape at every load: the table look-up is done once
        self.coefficients = creep_coefficients(axis_ratio, 1.0, nu)

    def evaluate(self, a, b, N, vx_slip, vy, omega_z, V) -> TangentialResult:
        V = np.asarray(V, float)
        n = len(V)
        N = np.asarray(N, float)
        adhesion = np.where(N <= 0, 0.0, 1.0)  # what a wheel without creep forces reports
        moving = V > 0
        if not moving.any():  # standing still, or the speed left unconnected (a vertical-only run): no creepage
            return TangentialResult(Fx=np.zeros(n), Fy=np.zeros(n), Mz=np.zeros(n), xi=np.zeros(n), eta=np.zeros(n),
                                    phi=np.zeros(n), adhesion=adhesion)
        inv_V = np.where(moving, 1.0 / np.where(moving, V, 1.0), 0.0)
        xi, eta, phi = np.asarray(vx_slip) * inv_V, np.asarray(vy) * inv_V, np.asarray(omega_z) * inv_V
        Fx, Fy, Mz = np.zeros(n), np.zeros(n), np.zeros(n)
        law = CREEP_LAWS[self.law]
        active = [] if law is None else np.flatnonzero(~(N <= 0) & ((xi != 0) | (eta != 0) | (phi != 0))).tolist()
        for i in active:
            r = law(float(a[i]), float(b[i]), float(N[i]), float(xi[i]), float(eta[i]), float(phi[i]),
                    self.G, self.nu, self.mu, coefficients=self.coefficients)
            Fx[i], Fy[i], adhesion[i] = r.Fx, r.Fy, r.adhesion
            Mz[i] = r.Mz if r.Mz is not None and math.isfinite(r.Mz) else 0.0
        return TangentialResult(Fx=Fx, Fy=Fy, Mz=Mz, xi=xi, eta=eta, phi=phi, adhesion=adhesion)
