"""Wheel-rail normal contact at four wheels: Hertz law with rail irregularities (FMI-free).

Penetration of wheel i: delta_i = d_i + z_wheel_i - z_rail_i - r_rail(i)(x_i) (m), with heights
positive downward and r the irregularity depth of the rail wheel i runs on (odd i: right rail, even
i: left rail). d_i is the closure fixed at initialization so that the wheel carries its static
load: delta_i(0) = (F_static_i / C_H)^(2/3). Force F = C_H delta^1.5 + c d(delta)/dt when delta > 0
and the sum is positive, else 0 (loss of contact).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contact_model.hertz import HertzGeometry, hertz_contact
from contact_model.irregularity import Irregularity

N_WHEELS = 4
SLOPE_STEP_M = 1e-5  # central-difference step for the irregularity slope in the damping term


@dataclass(frozen=True)
class ContactResult:
    """Per-wheel contact quantities: force (N), penetration (m), semi-axes a, b (m), peak pressure (Pa)."""

    force: np.ndarray
    penetration: np.ndarray
    a: np.ndarray
    b: np.ndarray
    p0: np.ndarray


class HertzNormalContact:
    """Hertz normal contact for four wheels on two rails with an irregularity per rail."""

    def __init__(self, geometry: HertzGeometry, right: Irregularity, left: Irregularity, damping: float = 0.0):
        if not damping >= 0:
            raise ValueError(f"contact damping must be >= 0 N s/m, got {damping!r}")
        unit = hertz_contact(geometry, 1.0)  # a, b scale with P^(1/3), p0 with P^(1/3)
        self.C_H = unit.C_H
        self._unit = unit
        self.damping = damping
        self.rails = (right, left)
        self.state = {"closure": np.zeros(N_WHEELS)}

    def irregularity(self, x: np.ndarray) -> np.ndarray:
        """Irregularity depth (m) under each wheel at positions x (m)."""
        r = np.empty(N_WHEELS)
        r[0::2] = self.rails[0](x[0::2])
        r[1::2] = self.rails[1](x[1::2])
        return r

    def irregularity_slope(self, x: np.ndarray) -> np.ndarray:
        """dr/dx under each wheel (central difference of the C1 profile)."""
        return (self.irregularity(x + SLOPE_STEP_M) - self.irregularity(x - SLOPE_STEP_M)) / (2 * SLOPE_STEP_M)

    def initialize(self, z_wheel, z_rail, x, F_static) -> None:
        """Fix the closures d_i so that the contact force equals F_static (N) in the present position."""
        F_static = np.asarray(F_static, float)
        if np.any(F_static <= 0):
            raise ValueError(f"static wheel loads must be positive (N), got {F_static}")
        delta0 = (F_static / self.C_H) ** (2 / 3)
        self.state["closure"] = delta0 - (np.asarray(z_wheel) - np.asarray(z_rail) - self.irregularity(np.asarray(x)))

    def evaluate(self, z_wheel, vz_wheel, z_rail, vz_rail, x, speed) -> ContactResult:
        """Contact forces and patch data for wheel/rail heights (m), velocities (m/s), positions (m), speed (m/s)."""
        x = np.asarray(x, float)
        delta = self.state["closure"] + np.asarray(z_wheel) - np.asarray(z_rail) - self.irregularity(x)
        in_contact = delta > 0
        dpos = np.where(in_contact, delta, 0.0)
        F = self.C_H * dpos**1.5
        if self.damping:
            ddelta = np.asarray(vz_wheel) - np.asarray(vz_rail) - self.irregularity_slope(x) * speed
            F = np.where(in_contact, np.maximum(F + self.damping * ddelta, 0.0), 0.0)
        cube = np.cbrt(F)
        return ContactResult(force=F, penetration=delta, a=self._unit.a * cube, b=self._unit.b * cube,
                             p0=self._unit.p0 * cube)
