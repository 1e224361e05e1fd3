"""The FMI-free models of the built-in FMUs, seen through their FMUs' ports: the blocks of the monolithic reference.

A block carries its FMU's port tables and vectors in the adapter's order: ``input_names`` (with
``start``, the start values) and ``output_names``, port names ``body[i].name`` as in the FMU's
modelDescription (wheel i = 1..n_wheels, the FMU's wheel count). It follows the adapters' lifecycle and calls the same
model methods, on flat vectors u (inputs) and y (state):

* ``initial_outputs(t, u)``: outputs before initialization (they may depend on the inputs);
* ``initialize(t, u)``: the model's initial (static-equilibrium) state; returns the outputs;
* ``state0``: the flat initial state after ``initialize`` (size 0 for a stateless block);
* ``outputs(t, y, u, speed)`` and ``derivative(t, y, u)``; ``speed`` holds the rates of the
  ``wheel[i].x`` inputs (the wheels' speeds along the track, m/s) for convective terms;
* ``feedthrough``: whether the outputs depend on the inputs directly (not only on t and y).

A track whose structure changes while it steps (``discrete_beam_window`` moves its window) gives the
reference a fixed equivalent through ``make_reference_model`` in its adapter module; the others' blocks
use ``make_model``.

A port added to an FMU is added to its block here (tests/railway/test_monolithic.py checks that every
block has exactly its FMU's ports); the reference then wires it from the scenario like any other.
"""
from __future__ import annotations

from types import ModuleType

import numpy as np

from fmus.fmu_runtime import DEFAULT_WHEELS


def wheel_ports(table, n_wheels: int, body: str = "wheel") -> list[str]:
    """Port names body[i].key of an adapter table (first column: key), key by key, wheel by wheel."""
    return [f"{body}[{i}].{row[0]}" for row in table for i in range(1, n_wheels + 1)]


def wheel_starts(table, n_wheels: int, column: int = 1) -> np.ndarray:
    """Start values of an adapter input table, key by key, wheel by wheel."""
    return np.repeat([float(row[column]) for row in table], n_wheels)


class Block:
    """Common part: port names, start values and the initial state."""

    role = ""
    feedthrough = True

    def __init__(self, input_names: list[str], start: np.ndarray, output_names: list[str], state0: np.ndarray,
                 n_wheels: int):
        self.input_names, self.start, self.output_names, self.state0 = input_names, start, output_names, state0
        self.n_wheels = n_wheels


class VehicleBlock(Block):
    """A vehicle model (fmus.model_protocols.VehicleModel) with its adapter's ``inputs``/``outputs`` tables."""

    role = "vehicle"
    feedthrough = False  # outputs from the state and time alone

    def __init__(self, module: ModuleType, params: dict, n_wheels: int):
        from fmus.vehicle.vehicle_adapter import VehicleAdapter

        adapter = next(c for c in vars(module).values()
                       if isinstance(c, type) and issubclass(c, VehicleAdapter) and c is not VehicleAdapter)
        self.model = module.make_model(params, n_wheels)
        self.keys = [k for k, _ in adapter.outputs]
        super().__init__(wheel_ports(adapter.inputs, n_wheels), wheel_starts(adapter.inputs, n_wheels),
                         wheel_ports(adapter.outputs, n_wheels), self.model.state["x"].copy(), n_wheels)

    def outputs(self, t, y, u, speed=None):
        out = self.model.outputs(t, y)
        return np.concatenate([out[k] for k in self.keys])

    def initial_outputs(self, t, u):
        return self.outputs(t, self.state0, u)

    initialize = initial_outputs

    def derivative(self, t, y, u):
        return self.model.derivative(t, y, u)


class TrackBlock(Block):
    """A track model (fmus.model_protocols.TrackModel) with its TrackAdapter's ports: wheel x, Fz (and Fy) in;
    rail z, vz (and y, vy) out, the model built as the adapter builds it (vertical, with its lateral twin)."""

    role = "track"
    maps = (("x", "Fz"), ("z", "vz"))  # the vertical ports this block passes to the model, in the adapter's order
    lateral_maps = (("Fy",), ("y", "vy"))  # the lateral ports, after the vertical ones

    def __init__(self, module: ModuleType, params: dict, n_wheels: int):
        from fmus.build import slave_class
        from fmus.track.track_adapter import INPUTS, LATERAL_INPUTS, LATERAL_OUTPUTS, OUTPUTS, build_track_model, \
            port_tables

        ports = (tuple(row[0] for row in INPUTS), tuple(row[0] for row in OUTPUTS))
        lateral = (tuple(row[0] for row in LATERAL_INPUTS), tuple(row[0] for row in LATERAL_OUTPUTS))
        if ports != self.maps or lateral != self.lateral_maps:  # the input slicing below assumes this order
            raise RuntimeError(f"the track FMUs have ports {ports} and {lateral}, but TrackBlock "
                               f"(railway/reference_blocks.py) slices its inputs as {self.maps} and {self.lateral_maps}")
        adapter = slave_class(module)
        self.feedthrough = adapter.direct_feedthrough  # a quasi-static part of the deflection in the present loads
        # a track that changes its structure while stepping (a moving window) names a fixed equivalent
        reference = getattr(module, "make_reference_model", None)
        self.model = reference(params, n_wheels) if reference else build_track_model(adapter, params, n_wheels)
        inputs, outputs = port_tables(adapter)
        super().__init__(wheel_ports(inputs, n_wheels), wheel_starts(inputs, n_wheels),
                         wheel_ports(outputs, n_wheels, "rail"), np.zeros(0), n_wheels)

    def outputs(self, t, y, u, speed=None):
        n = self.n_wheels
        return np.concatenate(self.model.rail(y, u[:n], u[n:], speed))

    def initial_outputs(self, t, u):
        n = self.n_wheels
        self.model.initialize(u[:n], u[n:])
        self.state0 = self.model.state["x"].copy()
        return np.concatenate(self.model.rail(self.state0, u[:n]))

    initialize = initial_outputs

    def derivative(self, t, y, u):
        n = self.n_wheels
        return self.model.derivative(t, y, u[:n], u[n:])


class ContactBlock(Block):
    """The wheel-rail contact (normal and tangential), stateless in the ODE, evaluated by the FMU's own functions."""

    role = "wheel_rail"

    def __init__(self, module: ModuleType, params: dict, n_wheels: int):
        from fmus.wheel_rail.contact_parameters import make_tangential

        self.module = module
        self.normal, self.tangential = module.make_model(params, n_wheels), make_tangential(params)
        names = [name for body, key, _, _ in module.INPUTS for name in wheel_ports([(key,)], n_wheels, body)]
        super().__init__(names, wheel_starts(module.INPUTS, n_wheels, 2), wheel_ports(module.OUTPUTS, n_wheels),
                         np.zeros(0), n_wheels)

    def outputs(self, t, y, u, speed=None):
        return self.module.contact_outputs(self.normal, self.tangential, u,
                                           np.zeros(self.n_wheels) if speed is None else speed)

    def initial_outputs(self, t, u):
        return self.module.contact_initial_outputs(u)

    def initialize(self, t, u):
        return self.module.initialize_contact(self.normal, self.tangential, u)

    def derivative(self, t, y, u):
        return np.zeros(0)


BLOCKS = {"vehicle": VehicleBlock, "track": TrackBlock, "wheel_rail": ContactBlock}


def make_block(role: str, builtin: str, params: dict, n_wheels: int = DEFAULT_WHEELS) -> Block:
    """The block of built-in FMU ``builtin`` (role ``role``, ``n_wheels`` wheels) with the scenario's parameters
    over the defaults."""
    from fmus.build import adapter_module
    from fmus.fmu_runtime import single_threaded_blas

    module = adapter_module(builtin)
    with single_threaded_blas():
        return BLOCKS[role](module, module.default_parameters() | params, n_wheels)
