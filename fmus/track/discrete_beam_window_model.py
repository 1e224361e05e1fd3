"""A window of discretely supported rail that moves with the vehicle (track model ``discrete_beam_window``).

The rail is the ``discrete_beam`` rail (same parameters, same engine, same modes), but only a window
of ``n_bays`` sleeper bays around the wheels is modelled: the cost per step does not depend on how
far the vehicle has travelled, and any distance can be run.

Window. At ``initialize`` the window is placed on the sleeper grid with its centre sleeper nearest the
mean wheel position. After every step, once the mean wheel position is a whole sleeper spacing (or
more) away from the window centre, the window moves by that many whole bays. The window is the same
rail in its own (local) coordinates whatever its position, so the modes, the step coefficients and
the residual flexibility are computed once.

State carried over a shift by one bay forward. The physical state of the window (nodal
displacements and velocities of the rail and of the sleepers) is relabelled: local rail node j and
sleeper s of the new window take the state of node j + (elements per bay) and sleeper s + 1 of the
old one. This is exact for every bay the two windows share (the structure is periodic); the bay
leaving at the back is dropped, and the bay entering at the front starts at rest and undeflected
(the rail there, 10 m or more ahead of the wheels with the default 40 bays, has a static deflection
below 1e-7 of that under a wheel; 2e-4 at 5 m). The relabelled state is projected on the window's
retained modes by the mass-orthogonal projection q_new = Phi^T M S Phi q_old (the same matrix for q and q'), so in
the complex modal coordinates of the engine a shift is one constant matrix per direction,
W = V^-1 diag(T, T) V, computed once and applied once per bay (every 18 ms at 120 km/h), not per
step. What is approximate, and measured in docs/track_models.md: the entering bay (truth: not
exactly at rest), the free ends of the window (they stay at the same distance from the wheels,
within one bay), and the part of the relabelled state outside the retained modes (the projection
drops it; 2e-5 to 3.4e-5 of the static deflection under the wheels for the static field).

Wheels. ``n_wheels`` wheels (odd: right rail, even: left), all those of a rail superposed on it. With the
mean wheel position up to a bay off the window centre before a shift, the window leaves at the least
n_bays l_s / 2 - max|x_i - mean x| - l_s of rail beyond the outermost wheels; ``initialize`` refuses a window
that leaves less than END_MARGIN_M (7 m, what the default fixed rail keeps) and names n_bays and the value
needed (``window_bays_needed``): 29 bays for a bogie (the default 40 leave 10.5 m), 52 for an 8-wheel wagon
(wheels over 16 m), 86 for two such wagons (36 m), 92 for 40 m. Why a margin and not only the wheels held:
a wagon under moving loads (120 km/h over 6 m, +-10 kN at 60 Hz, +-5 kN at 470 Hz) departs from a fixed
100-bay rail by 88 / 0.27 / 0.10 / 0.057 / 0.019 um with 30 / 40 / 50 / 60 / 80 bays (0.4 / 3.4 / 6.4 / 9.4 /
15.4 m left), out of a 184 um range. Held fixed (``window_moves = false``), the window need only hold the
wheels where ``initialize`` puts it.

The state (engine state plus the window's position, ``state['window']``, in bays from the sleeper
at ``first_sleeper_x_m``) is complete: rollback is bit-identical. Positions inside the engine's
state are the window's local ones.
"""
from __future__ import annotations

import math

import numpy as np

from fmus.parameters import ParameterSpec, count, defaults, flag, require_valid
from fmus.track.discrete_beam_model import END_MARGIN_M, DiscreteBeamTrack, discrete_beam_parameter_specs
from fmus.track.wheels import DEFAULT_WHEELS, require_wheel_arrays

__all__ = ["WindowedDiscreteBeamTrack", "discrete_beam_window_parameter_specs", "discrete_beam_window_parameters",
           "window_bays_needed"]

#: the fixed rail's extent, which the window replaces
_FIXED_EXTENT = ("track_start_x_m", "n_bays")


def discrete_beam_window_parameter_specs() -> dict[str, ParameterSpec]:
    """discrete_beam's rail and support parameters, with a window length instead of the fixed rail's extent."""
    specs = {k: v for k, v in discrete_beam_parameter_specs().items() if k not in _FIXED_EXTENT}
    return specs | {
        "n_bays": count(40, "number of sleeper bays of the window that moves with the vehicle"),
        "window_moves": flag(True, "move the window with the vehicle (false: a fixed rail placed at initialization)"),
    }


def discrete_beam_window_parameters() -> dict[str, float | int | bool]:
    """Default discrete_beam_window track (units in the keys)."""
    return defaults(discrete_beam_window_parameter_specs())


def window_bays_needed(x: np.ndarray, spacing: float, moves: bool = True) -> int:
    """Fewest bays of a window for wheels at positions x (m), sleeper spacing ``spacing`` (m). Moving: END_MARGIN_M
    of rail beyond the outermost wheels at every moment (the window is centred on the mean wheel position, which
    drifts up to a bay from its centre before the window moves). Fixed: the wheels held where initialize puts
    the window (its centre within half a bay of the mean wheel position)."""
    x = np.asarray(x, float)
    reach = float(np.max(np.abs(x - np.mean(x))))
    half = reach + spacing + END_MARGIN_M if moves else reach + 0.5 * spacing
    return math.ceil(2 * half / spacing - 1e-9)


class WindowedDiscreteBeamTrack:
    """Two discretely supported Timoshenko rails, modelled over a window of bays that follows the wheels.

    TrackModel protocol (fmus.model_protocols) in track coordinates x (m) for ``n_wheels`` wheels; the
    engine (``self.beam``, a DiscreteBeamTrack in the window's local coordinates) does the dynamics.
    """

    model_name = "discrete_beam_window"

    def __init__(self, params: dict, n_wheels: int = DEFAULT_WHEELS):
        p = {**discrete_beam_window_parameters(), **params}
        require_valid(p, discrete_beam_window_parameter_specs(), "discrete_beam_window")
        self.p = p
        self.spacing = float(p["sleeper_spacing_m"])
        self.n_bays = int(p["n_bays"])
        beam_keys = discrete_beam_parameter_specs()
        local = {k: v for k, v in p.items() if k in beam_keys} | {"track_start_x_m": p["first_sleeper_x_m"]}
        self.beam = DiscreteBeamTrack(local, n_wheels)
        self.n_wheels = self.beam.n_wheels
        self.moves = bool(p["window_moves"])
        self._local_centre = self.beam.mesh.x_start + 0.5 * self.n_bays * self.spacing
        self.shift_matrices = self._shift_matrices() if self.moves else {}
        self.beam.state["window"] = np.zeros(1, dtype=np.int64)

    # ------------------------------------------------------------------ the shift
    def _relabelling(self, bays: int) -> np.ndarray:
        """For each DOF of the window moved by ``bays`` (+1 forward, -1 back), the DOF of the old window
        holding its state, or -1 for the bay that enters (rail DOFs 2 j, 2 j + 1; after the rail the
        support DOFs: one per sleeper, or with sleeper passing off one per rail node)."""
        nr = self.beam.mesh.n_dof
        epb = int(self.p["elements_per_bay"])
        n_support = self.beam.K.shape[0] - nr
        per_bay = 1 if self.p["sleeper_passing"] else epb
        rail = np.arange(nr) + 2 * epb * bays
        support = np.arange(n_support) + per_bay * bays
        old = np.concatenate([np.where((rail >= 0) & (rail < nr), rail, -1),
                              np.where((support >= 0) & (support < n_support), nr + support, -1)])
        return old

    def _shift_matrices(self) -> dict[int, np.ndarray]:
        """W (2n x 2n complex) per direction: complex modal coordinates of the window moved by one bay."""
        b = self.beam
        n = b.n_modes
        Vinv = np.linalg.inv(b.V)
        out = {}
        for bays in (1, -1):
            old = self._relabelling(bays)
            S_Phi = np.where(old[:, None] >= 0, b.Phi[np.maximum(old, 0)], 0.0)  # S Phi, S the relabelling
            T = b.Phi.T @ (b.M @ S_Phi)  # mass-orthogonal projection on the retained modes
            D = np.zeros((2 * n, 2 * n))
            D[:n, :n] = D[n:, n:] = T
            out[bays] = Vinv @ D @ b.V
        return out

    def _shift(self, bays: int) -> None:
        """Move the window by ``bays`` whole bays (the engine's complex modal state carried over)."""
        b = self.beam
        S = b._complex(b.state["x"])
        W = self.shift_matrices[int(math.copysign(1, bays))]
        for _ in range(abs(bays)):
            S = np.einsum("ij,rj->ri", W, S)  # elementwise C loops: no BLAS threads on the stepping path
        b.state["x"] = b._real(S)
        b.state["window"] = b.state["window"] + bays

    @property
    def offset(self) -> float:
        """Position (m) of the window's local origin in track coordinates."""
        return float(self.beam.state["window"][0]) * self.spacing

    def window_extent(self) -> tuple[float, float]:
        """(start, end) of the modelled rail (m) in track coordinates."""
        return self.beam.mesh.x_start + self.offset, self.beam.mesh.x_end + self.offset

    def _bays_off_centre(self, x: np.ndarray) -> int:
        """Whole bays between the mean wheel position and the window centre (0 within one bay)."""
        d = (float(np.mean(x)) - self.offset - self._local_centre) / self.spacing
        return int(math.trunc(d))

    # ------------------------------------------------------------------ TrackModel protocol
    @property
    def state(self) -> dict:
        return self.beam.state

    @state.setter
    def state(self, value: dict) -> None:
        self.beam.state = value

    def local(self, x) -> np.ndarray:
        """Track positions x (m) in the window's local coordinates."""
        return np.asarray(x, float) - self.offset

    def initialize(self, x: np.ndarray, F: np.ndarray) -> None:
        """Window centred on the wheels (sleeper grid), static equilibrium under loads F at positions x; ValueError
        naming n_bays and the value needed if the window is too short for the wheels (window_bays_needed)."""
        x = np.asarray(x, float)
        require_wheel_arrays(self.model_name, self.n_wheels, x=x, F=np.asarray(F))
        needed = window_bays_needed(x, self.spacing, self.moves)
        if self.n_bays < needed:
            why = (f"to keep {END_MARGIN_M:g} m of rail beyond the outermost wheels while it follows them (it moves once "
                   "the mean wheel position is a bay off its centre)") if self.moves else "to hold them"
            raise ValueError(f"{self.model_name}: the wheels spread over {np.ptp(x):g} m (from {x.min():g} to "
                             f"{x.max():g} m) need a window of n_bays >= {needed} {why}; n_bays is {self.n_bays}")
        d = (float(np.mean(x)) - self._local_centre) / self.spacing
        window = np.array([math.floor(d + 0.5)], dtype=np.int64)
        self.beam.state["window"] = window
        self.beam.initialize(self.local(x), F)
        self.beam.state["window"] = window

    def derivative(self, t: float, y: np.ndarray, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """d state['x']/dt, the window held where it is."""
        return self.beam.derivative(t, y, self.local(x), F)

    def rail(self, y: np.ndarray, x: np.ndarray, F: np.ndarray | None = None,
             v: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Rail displacement (m) and rate (m/s) under each wheel (DiscreteBeamTrack.rail, window coordinates)."""
        return self.beam.rail(y, self.local(x), F, v)

    def correction(self, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """Quasi-static part of the displacement under each wheel (m), as DiscreteBeamTrack.correction."""
        return self.beam.correction(self.local(x), F)

    def advance(self, t: float, h: float, x0: np.ndarray, x1: np.ndarray, F0: np.ndarray, F1: np.ndarray) -> None:
        """One exact step of the window (DiscreteBeamTrack.advance), then the window moved if the wheels
        are a bay or more off its centre; the engine's positions are then those of the moved window."""
        x0, x1 = np.asarray(x0, float), np.asarray(x1, float)
        window = self.beam.state["window"]
        self.beam.advance(t, h, self.local(x0), self.local(x1), F0, F1)
        self.beam.state["window"] = window
        bays = self._bays_off_centre(x1) if self.moves else 0
        if bays:
            self._shift(bays)
            self.beam.state["xw"] = self.local(x1)
            self.beam.state["x_prev"] = self.local(x0)

    # ------------------------------------------------------------------ statics and receptance
    def flexibility(self, x: float) -> float:
        """Exact static point flexibility (m/N) of one rail at x in the present window."""
        return self.beam.flexibility(float(self.local(x)))

    def static_stiffness(self, x: float) -> float:
        """Static stiffness (N/m) under one wheel at x in the present window (full FE)."""
        return 1.0 / self.flexibility(x)

    def receptance(self, x: float, freqs: np.ndarray, method: str = "full") -> np.ndarray:
        """Direct point receptance (m/N, complex) at x in the present window (DiscreteBeamTrack.receptance)."""
        return self.beam.receptance(float(self.local(x)), freqs, method)
