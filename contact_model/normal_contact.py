"""Wheel-rail normal contact at four wheels with rail irregularities (FMI-free).

Approach of wheel i: c_i = d_i + z_wheel_i - z_rail_i (m, heights positive downward), with the
closure d_i fixed at initialization so that the wheel carries its static load. Odd wheels run on
the right rail, even wheels on the left; r(x) is the irregularity depth (positive = dip). Models:

* ``hertz``: point contact, penetration delta = c - r(x), F = C_H delta^1.5 (0 when delta <= 0).
* ``hertz_filtered``: as hertz with r replaced by its average over the static contact length,
  weighted by the Hertz pressure sqrt(1 - s^2/a0^2): the patch filters wavelengths shorter than it.
* ``winkler_strip``: a distributed (Winkler-bedding) contact along the rolling direction. Strips at
  offsets s carry q(s) = c_s (c - A' s^2 - r(x + s))_+ per unit length, with halved radii
  (A' = 2A, Remington and Webb 1996) so that the contact length matches Hertz, and
  c_s = (3/4) C_H sqrt(A') so that on a smooth rail F = C_H c^1.5 exactly (integrate the parabola).
  Short dips and the loss of contact over part of the patch come out of the strips themselves.

Optional viscous contact damping adds c_d d(delta)/dt while in contact (the force stays >= 0).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from contact_model.hertz import HertzGeometry, hertz_contact
from contact_model.irregularity import Irregularity

DEFAULT_WHEELS = 4  # one bogie
NORMAL_MODELS = ("hertz", "hertz_filtered", "winkler_strip")
SLOPE_STEP_M = 1e-5  # central-difference step for the irregularity slope in the damping term
WINDOW_HALF_LENGTHS = 3.0  # strips span +-3 static half-lengths: loads up to ~27x static stay inside


@dataclass(frozen=True)
class ContactResult:
    """Per-wheel contact quantities: force (N), penetration (m), semi-axes a, b (m), peak pressure (Pa), and
    the irregularity depth r(x) under each wheel (m)."""

    force: np.ndarray
    penetration: np.ndarray
    a: np.ndarray
    b: np.ndarray
    p0: np.ndarray
    irregularity: np.ndarray


class WheelRailNormalContact:
    """Normal contact of ``n_wheels`` wheels on two rails (odd wheels right, even left), each rail with its own
    irregularity."""

    def __init__(self, geometry: HertzGeometry, right: Irregularity, left: Irregularity, model: str = "hertz",
                 damping: float = 0.0, n_points: int = 121, n_wheels: int = DEFAULT_WHEELS):
        if model not in NORMAL_MODELS:
            raise ValueError(f"normal contact model must be one of {NORMAL_MODELS}, got {model!r}")
        if not damping >= 0:
            raise ValueError(f"contact damping must be >= 0 N s/m, got {damping!r}")
        if n_points < 11:
            raise ValueError(f"contact n_points must be >= 11, got {n_points!r}")
        if n_wheels < 2 or n_wheels % 2:
            raise ValueError(f"the wheel count must be even and >= 2 (wheels in pairs per wheelset), got {n_wheels!r}")
        self.n_wheels = n_wheels
        self._unit = hertz_contact(geometry, 1.0)  # a, b, p0 scale with P^(1/3)
        self.C_H = self._unit.C_H
        self.A_strip = 2.0 * geometry.curvatures[0]
        self.strip_constant = 0.75 * self.C_H * math.sqrt(self.A_strip)
        self.model, self.damping, self.n_points = model, damping, n_points
        self.rails = (right, left)
        self.state = {"closure": np.zeros(n_wheels), "offsets": np.zeros((n_wheels, n_points)),
                      "weights": np.zeros((n_wheels, n_points))}  # weights: patch average of hertz_filtered

    # ------------------------------------------------------------------ irregularity
    def irregularity(self, x: np.ndarray) -> np.ndarray:
        """Irregularity depth (m) under each wheel at positions x (m); x may carry extra trailing axes."""
        x = np.asarray(x, float)
        r = np.empty_like(x)
        r[0::2] = self.rails[0](x[0::2])
        r[1::2] = self.rails[1](x[1::2])
        return r

    def seen_irregularity(self, x: np.ndarray) -> np.ndarray:
        """The irregularity the contact force responds to: r(x), or its patch average (hertz_filtered)."""
        if self.model != "hertz_filtered":
            return self.irregularity(x)
        s, w = self.state["offsets"], self.state["weights"]
        return np.sum(w * self.irregularity(np.asarray(x)[:, None] + s), axis=1)

    # ------------------------------------------------------------------ set-up
    def initialize(self, z_wheel, z_rail, x, F_static) -> None:
        """Fix the closures d_i so that the contact force equals F_static (N) in the present position."""
        F_static = np.asarray(F_static, float)
        if np.any(F_static <= 0):
            raise ValueError(f"static wheel loads must be positive (N), got {F_static}")
        x = np.asarray(x, float)
        delta0 = (F_static / self.C_H) ** (2 / 3)
        if self.model == "hertz_filtered":
            a0 = self._unit.a * np.cbrt(F_static)
            t = np.linspace(-1.0, 1.0, self.n_points)
            w = np.sqrt(np.clip(1 - t**2, 0, None))
            self.state["offsets"] = a0[:, None] * t[None, :]
            self.state["weights"] = np.tile(w / w.sum(), (self.n_wheels, 1))
        elif self.model == "winkler_strip":
            half = np.sqrt(delta0 / self.A_strip) * WINDOW_HALF_LENGTHS
            t = np.linspace(-1.0, 1.0, self.n_points)
            self.state["offsets"] = half[:, None] * t[None, :]
        approach_wanted = self._approach_for(F_static, x)
        self.state["closure"] = approach_wanted - (np.asarray(z_wheel) - np.asarray(z_rail))

    def _approach_for(self, F: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Approach c giving force F at position x (static, no damping)."""
        if self.model != "winkler_strip":
            return (F / self.C_H) ** (2 / 3) + self.seen_irregularity(x)
        from scipy.optimize import brentq  # here: scipy.optimize costs 0.15 s to import, the Hertz models need none

        out = np.empty(self.n_wheels)
        for i in range(self.n_wheels):
            def residual(c, i=i):
                return self._strip_forces(np.full(self.n_wheels, c), x)[0][i] - F[i]
            hi = 10 * (F[i] / self.C_H) ** (2 / 3) + 1e-3
            out[i] = brentq(residual, -1e-2, hi, xtol=1e-16, rtol=1e-14)
        return out

    # ------------------------------------------------------------------ evaluation
    def _strip_forces(self, c: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Winkler strips: force (N), local penetration per strip (m), half contact length (m).

        The penetration is interpolated linearly between strip points and its positive part is
        integrated exactly, so the contact edges fall between points without a kink error.
        """
        s = self.state["offsets"]
        d = c[:, None] - self.A_strip * s**2 - self.irregularity(x[:, None] + s)
        d0, d1 = d[:, :-1], d[:, 1:]
        ds = s[:, 1:] - s[:, :-1]
        both = (d0 > 0) & (d1 > 0)
        one = (d0 > 0) ^ (d1 > 0)
        pos = np.maximum(d0, d1)
        jump = np.where(one, np.abs(d1 - d0), 1.0)
        area = np.where(both, 0.5 * (d0 + d1) * ds, np.where(one, 0.5 * pos**2 / jump * ds, 0.0))
        length = np.where(both, ds, np.where(one, pos / jump * ds, 0.0))
        return self.strip_constant * area.sum(axis=1), d, 0.5 * length.sum(axis=1)

    def evaluate(self, z_wheel, vz_wheel, z_rail, vz_rail, x, speed) -> ContactResult:
        """Contact forces and patch data for wheel/rail heights (m), velocities (m/s), positions (m), speed (m/s)."""
        x = np.asarray(x, float)
        c = self.state["closure"] + np.asarray(z_wheel) - np.asarray(z_rail)
        r = self.irregularity(x)
        if self.model == "winkler_strip":
            F, d, half = self._strip_forces(c, x)
            delta = np.max(d, axis=1)
            in_contact = F > 0
        else:
            delta = c - (r if self.model == "hertz" else self.seen_irregularity(x))
            in_contact = delta > 0
            F = self.C_H * np.where(in_contact, delta, 0.0) ** 1.5
        if self.damping:
            slope = (self.seen_irregularity(x + SLOPE_STEP_M) - self.seen_irregularity(x - SLOPE_STEP_M)) / (2 * SLOPE_STEP_M)
            ddelta = np.asarray(vz_wheel) - np.asarray(vz_rail) - slope * np.asarray(speed)
            F = np.where(in_contact, np.maximum(F + self.damping * ddelta, 0.0), 0.0)
        cube = np.cbrt(F)
        a = half if self.model == "winkler_strip" else self._unit.a * cube
        return ContactResult(force=F, penetration=delta, a=a, b=self._unit.b * cube, p0=self._unit.p0 * cube,
                             irregularity=r)
