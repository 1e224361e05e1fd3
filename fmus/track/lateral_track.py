"""Lateral rail dynamics composed with a vertical track model (FMI-free): the track's optional lateral ports.

The lateral model of a track is a second instance of its own vertical model class with the rail's
lateral properties and the lateral support (no new numerics): the lateral plane of a straight track
is the same structure as the vertical one, a rail bending on pads, sleepers and ballast, with the
rail's bending stiffness about the vertical axis EI_z and the lateral pad, sleeper and ballast
springs and dashpots. The two planes are uncoupled (no rail roll, no cross-receptance): the rail
head's lateral motion under a wheel follows the lateral force alone.

Signs (docs/interface.md): ``wheel[i].Fy`` is the lateral force of the rail on wheel i, positive to
the right (the wheel-rail FMU's creep force output); the rail carries -Fy. ``rail[i].y`` and
``rail[i].vy`` are the rail head's lateral displacement and velocity under wheel i, positive to the
right, from the unloaded track.

Lateral parameters (per rail seat, sources in docs/track_models.md):

* rail bending about the vertical axis: EI_z = E I_z = 2.1e11 N/m^2 x 513 cm^4 = 1.077e6 N m^2
  (UIC60, reference sheet section 2), rotary inertia rho I_z = 7850 x 5.13e-6 = 0.0403 kg m;
  lateral shear stiffness kappa_z G A with kappa_z 0.5 [estimate, the flanges carry the lateral
  shear], G 8.1e10 N/m^2, A 76.7 cm^2: 3.1e8 N;
* fastening (pad, clip and shoulder) lateral stiffness 40 MN/m, damping 50 kN s/m; lateral
  sleeper mass 150 kg (half sleeper, as vertically); ballast lateral stiffness 50 MN/m, damping
  60 kN s/m [estimates, unverified: recalled as the order of the lateral track models in Thompson's
  Railway Noise and Vibration, ch. 3, and Zhai's vehicle-track coupled dynamics, no readable source
  found (docs/track_models.md, "Lateral sources checked")].

The lumped track's lateral oscillator is calibrated from the same per-seat set as its vertical part
(fmus/track/lumped_periodic_model.py): the continuous-support static stiffness 2k/beta of the
lateral rail (k the per-seat series stiffness over l_s, beta = (k/4EI_z)^(1/4)) gives the effective
number of seats, the effective rail mass is 1.5 m'/beta, and the sleeper-periodic drop is that of
the discrete_beam lateral rail from over a sleeper to mid-span (tests/fmus/track/test_lateral_track.py).
"""
from __future__ import annotations

import numpy as np

from fmus.parameters import ParameterSpec, non_negative, positive

# the per-rail-seat lateral set (module docstring)
RAIL_EI_Z = 2.1e11 * 513e-8
RAIL_KGA_Z = 0.5 * 8.1e10 * 76.7e-4
RAIL_RHO_I_Z = 7850.0 * 513e-8
SEAT = {"pad_stiffness_N_per_m": 40e6, "pad_damping_N_s_per_m": 50e3, "sleeper_mass_kg": 150.0,
        "ballast_stiffness_N_per_m": 50e6, "ballast_damping_N_s_per_m": 60e3}
LUMPED_STIFFNESS_VARIATION = 0.0430  # discrete_beam lateral: mid-span static stiffness 4.30 % below over a sleeper
PREFIX = "lateral."


def _support_specs(scale: float) -> dict[str, ParameterSpec]:
    """Lateral pad, sleeper and ballast parameters, per rail seat (scale 1) or per wheel (effective seats)."""
    per = "per rail seat" if scale == 1 else "effective, under each wheel"
    return {
        PREFIX + "pad_stiffness_N_per_m": positive(SEAT["pad_stiffness_N_per_m"] * scale, "N/m",
                                                   f"lateral stiffness of the fastening (pad, clips), {per}"),
        PREFIX + "pad_damping_N_s_per_m": non_negative(SEAT["pad_damping_N_s_per_m"] * scale, "N.s/m",
                                                       f"lateral viscous damping of the fastening, {per}"),
        PREFIX + "sleeper_mass_kg": positive(SEAT["sleeper_mass_kg"] * scale, "kg",
                                             f"sleeper mass moving laterally, {per}"),
        PREFIX + "ballast_stiffness_N_per_m": positive(SEAT["ballast_stiffness_N_per_m"] * scale, "N/m",
                                                       f"lateral ballast stiffness, {per}"),
        PREFIX + "ballast_damping_N_s_per_m": non_negative(SEAT["ballast_damping_N_s_per_m"] * scale, "N.s/m",
                                                           f"lateral ballast viscous damping, {per}"),
    }


def beam_lateral_parameter_specs() -> dict[str, ParameterSpec]:
    """The discrete_beam track's lateral parameters (rail bending about the vertical axis, lateral supports)."""
    return {
        PREFIX + "rail_EI_N_m2": positive(RAIL_EI_Z, "N.m2", "bending stiffness EI_z of one rail about its vertical axis"),
        PREFIX + "rail_kGA_N": positive(RAIL_KGA_Z, "N", "lateral shear stiffness kGA of one rail (Timoshenko)"),
        PREFIX + "rail_rotary_inertia_kg_m": non_negative(
            RAIL_RHO_I_Z, "kg.m", "rotary inertia rho I_z of the rail cross-section per metre, lateral bending"),
    } | _support_specs(1.0)


def lumped_lateral_defaults(rail_mass_per_m: float = 60.2, sleeper_spacing: float = 0.6) -> dict[str, float]:
    """Effective rail mass and seat count of the lumped lateral oscillator (module docstring)."""
    kp, kb = SEAT["pad_stiffness_N_per_m"], SEAT["ballast_stiffness_N_per_m"]
    seat = kp * kb / (kp + kb)
    k = seat / sleeper_spacing
    beta = (k / (4 * RAIL_EI_Z)) ** 0.25
    return {"n_eff": 2 * k / beta / seat, "rail_mass_kg": 1.5 * rail_mass_per_m / beta}


def lumped_lateral_parameter_specs() -> dict[str, ParameterSpec]:
    """The lumped_periodic track's lateral parameters (one lateral oscillator under each wheel)."""
    d = lumped_lateral_defaults()
    return {
        PREFIX + "rail_mass_kg": positive(d["rail_mass_kg"], "kg", "effective rail mass moving laterally with each wheel"),
    } | _support_specs(d["n_eff"]) | {
        PREFIX + "stiffness_variation": ParameterSpec(
            LUMPED_STIFFNESS_VARIATION, "", "relative drop of the lateral pad and ballast stiffness from over a "
            "sleeper to mid-span", low=0.0, high=1.0, high_open=True),
    }


def lateral_parameters(params: dict, specs: dict[str, ParameterSpec]) -> dict:
    """The vertical model's parameter dict with the lateral values in place of their vertical namesakes."""
    out = dict(params)
    for name in specs:
        if name in params:
            out[name[len(PREFIX):]] = params[name]
    return {k: v for k, v in out.items() if not k.startswith(PREFIX)}


class TrackWithLateral:
    """A vertical track model and its lateral twin side by side: the TrackModel protocol over both planes.

    Loads ``F`` are the track's inputs after the positions, [Fz (n), Fy (n)] (N) for the models' n wheels
    (``n_wheels``, the same in both planes): Fz pushes the rail down, the rail carries -Fy laterally.
    ``rail`` returns (z, vz, y, vy) under each wheel. ``state['x']`` is the vertical state followed by the
    lateral one; the models' other state entries are kept under 'vertical.' and 'lateral.' (complete for
    rollback).
    """

    def __init__(self, vertical, lateral):
        if vertical.n_wheels != lateral.n_wheels:
            raise ValueError(f"the vertical and the lateral track models must have the same wheels, got "
                             f"{vertical.n_wheels} and {lateral.n_wheels}")
        self.vertical, self.lateral = vertical, lateral
        self.n_wheels = vertical.n_wheels
        self._at_rest = np.zeros(self.n_wheels)  # the lateral outputs of an idle lateral plane (concatenated, never written)
        self._at_rest.flags.writeable = False
        self.n_vertical = vertical.state["x"].size
        self._state = None  # the combined view, built when asked for after a change (read-only for callers)

    @property
    def state(self) -> dict:
        if self._state is None:
            s = {"x": np.concatenate([self.vertical.state["x"], self.lateral.state["x"]])}
            for plane, model in (("vertical", self.vertical), ("lateral", self.lateral)):
                s.update({f"{plane}.{k}": v for k, v in model.state.items() if k != "x"})
            self._state = s
        return self._state

    @state.setter
    def state(self, s: dict) -> None:
        n = self.n_vertical
        for plane, model, x in (("vertical", self.vertical, s["x"][:n]), ("lateral", self.lateral, s["x"][n:])):
            head = plane + "."
            model.state = {"x": np.array(x), **{k[len(head):]: v for k, v in s.items() if k.startswith(head)}}
        self._state = None

    def _idle(self, y_lateral: np.ndarray, F_lateral) -> bool:
        """Whether the lateral plane is at rest and unloaded (F_lateral None: the lateral model's last loads).
        Its outputs and rates are then exactly 0 (a linear system), so it is not evaluated: a vertical-only
        run does not pay for the lateral model. A skipped advance leaves the lateral state as it is: both
        models' advance starts from state['x'] (zero) and the step's inputs alone."""
        if F_lateral is None:
            F_lateral = self.lateral.state.get("F")
        return not (y_lateral.any() or (F_lateral is not None and F_lateral.any()))

    def initialize(self, x: np.ndarray, F: np.ndarray) -> None:
        """Static equilibrium in both planes under the loads [Fz, Fy] at wheel positions x."""
        F = np.asarray(F, float)
        self.vertical.initialize(x, F[:self.n_wheels])
        self.lateral.initialize(x, -F[self.n_wheels:])
        self._state = None

    def rail(self, y: np.ndarray, x: np.ndarray, F: np.ndarray | None = None,
             v: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(z, vz, y, vy) under each wheel for state y; loads F as in initialize (None: the models' last)."""
        n = self.n_vertical
        z, vz = self.vertical.rail(y[:n], x, None if F is None else F[:self.n_wheels], v)
        Fy = None if F is None else F[self.n_wheels:]
        if self._idle(y[n:], Fy):
            return z, vz, self._at_rest, self._at_rest
        return (z, vz, *self.lateral.rail(y[n:], x, None if Fy is None else -Fy, v))

    def derivative(self, t: float, y: np.ndarray, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        n = self.n_vertical
        Fy = F[self.n_wheels:]
        lateral = np.zeros(y.size - n) if self._idle(y[n:], Fy) else self.lateral.derivative(t, y[n:], x, -Fy)
        return np.concatenate([self.vertical.derivative(t, y[:n], x, F[:self.n_wheels]), lateral])

    def advance(self, t: float, h: float, x0: np.ndarray, x1: np.ndarray, F0: np.ndarray, F1: np.ndarray) -> None:
        """Advance both planes by h (s), positions and loads linear across the step."""
        n = self.n_wheels
        self.vertical.advance(t, h, x0, x1, F0[:n], F1[:n])
        Fy0, Fy1 = F0[n:], F1[n:]
        if Fy0.any() or Fy1.any() or self.lateral.state["x"].any():
            self.lateral.advance(t, h, x0, x1, -Fy0, -Fy1)
        self._state = None
