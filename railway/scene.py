"""3D scene of a run for Foxglove's 3D panel, written into the McapObserver's MCAP file.

Topics (docs/logging.md conventions: log_time = publish_time = T0 + simulation time, and every
``timestamp`` field carries the same instant):

- ``/scene/track`` (foxglove.SceneUpdate, one message at the initial point): rails, sleepers and a
  red marker over the rail irregularity (the crack) with a text label, in frame ``world``.
- ``/tf`` (foxglove.FrameTransforms, every ``every_s`` of simulated time): ``world`` -> ``bogie``,
  ``world`` -> ``wheelset_1``, ``world`` -> ``wheelset_2``. Wheelsets translate with the wheel
  positions, bounce and roll with their contact-point heights and spin at v/r about their axles.
- ``/scene/bogie`` (foxglove.SceneUpdate, same instants): the bogie frame and wheelsets (frame-locked
  to their TF frames) and one contact-force arrow per wheel in ``world``, pointing up from the
  rail top, its length proportional to the force (``arrow_m_per_N``), its colour blue below the static
  load, grey at it, red above.

Scene axes (Foxglove/ROS): x along the track (m, the models' x), y to the left, z up. Wheel 1, 3
(right) at y = -half gauge, 2, 4 (left) at +half gauge. The models' vertical displacements are tens of
micrometres, so heights are drawn magnified by ``vertical_scale`` (default 1000: 10 µm -> 1 cm); the
factor is in each entity's metadata and in the label over the crack. The frame pose is the mean of
the two wheelset poses (bounce, pitch from their height difference, roll): the vehicle FMU outputs
only contact-point kinematics, so the primary suspension deflection is not drawn.

Use: ``mcap = McapObserver(path); observers = [mcap, SceneObserver(mcap, scenario)]`` (after the MCAP
observer, whose context must exist when this observer starts). Ports are found by their FMI names:
the vehicle is the instance with outputs ``wheel[i].x`` and ``wheel[i].z``, the contact the one with
output ``wheel[i].Fz``, the track (optional) the one with output ``rail[i].z``. A run without them logs
only the track.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orchestrator.observers import Observer, RunInfo

N_WHEELS = 4
RAIL_HEIGHT_M = 0.172  # UIC60
RAIL_HEAD_WIDTH_M = 0.072
SLEEPER_SIZE_M = (0.25, 2.6, 0.22)
WHEEL_WIDTH_M = 0.135


@dataclass
class SceneGeometry:
    """Dimensions and placement of what the scene draws (SI). ``crack_regions``: (rail, x0, x1, label)."""

    x_min_m: float = -5.0
    x_max_m: float = 10.0
    half_gauge_m: float = 0.75
    wheel_radius_m: float = 0.46
    wheelbase_m: float = 1.8
    sleeper_spacing_m: float = 0.6
    first_sleeper_x_m: float = 0.0
    static_load_N: float = 115e3
    crack_regions: list[tuple[str, float, float, str]] = field(default_factory=list)


def _full_parameters(entry) -> dict:
    """Defaults of a built-in FMU overlaid with the scenario's parameters (just the latter otherwise)."""
    if entry.builtin is None:
        return dict(entry.parameters)
    from fmus.build import adapter_module

    return adapter_module(entry.builtin).default_parameters() | dict(entry.parameters)


def irregularity_regions(params: dict, threshold: float = 0.05) -> list[tuple[str, float, float, str]]:
    """Where each rail's irregularity is deeper than ``threshold`` of its maximum: (rail, x0, x1, label)."""
    from fmus.wheel_rail.contact_parameters import irregularity_from_parameters

    regions = []
    for rail in ("right", "left"):
        if params.get(f"irregularity.{rail}.kind", "none") == "none":
            continue
        irr = irregularity_from_parameters(params, rail)
        centre = float(params[f"irregularity.{rail}.position_m"])
        x = np.linspace(centre - 1.0, centre + 1.0, 20001)
        r = irr(x)
        if not np.any(r > 0):
            continue
        deep = np.flatnonzero(r >= threshold * r.max())
        kind = params[f"irregularity.{rail}.kind"]
        source = Path(str(params.get(f"irregularity.{rail}.file", ""))).name if kind == "file" else kind
        label = f"{rail} rail: {source}, max depth {r.max() * 1e6:.1f} µm"
        regions.append((rail, float(x[deep[0]]), float(x[deep[-1]]), label))
    return regions


def geometry_from_scenario(scenario) -> SceneGeometry:
    """Scene dimensions from a scenario: vehicle gauge, wheelbase, travel; sleepers; wheel; crack."""
    g = SceneGeometry()
    roles = {}
    for name, entry in scenario.fmus.items():
        try:
            roles[name] = _full_parameters(entry)
        except Exception:  # a foreign FMU or a model without defaults: keep the generic geometry
            roles[name] = dict(entry.parameters)
    duration = (scenario.stop_ns - scenario.start_ns) * 1e-9
    for params in roles.values():
        if "speed_m_per_s" in params and "wheelbase_m" in params:
            g.wheelbase_m = float(params["wheelbase_m"])
            g.half_gauge_m = float(params.get("contact_half_gauge_m", g.half_gauge_m))
            g.static_load_N = float(params.get("static_wheel_load_N", g.static_load_N))
            x0 = float(params.get("leading_wheelset_x0_m", 0.0)) + float(params["speed_m_per_s"]) * scenario.start_ns * 1e-9
            g.x_min_m = x0 - g.wheelbase_m - 3.0
            g.x_max_m = x0 + float(params["speed_m_per_s"]) * duration + 3.0
        if "sleeper_spacing_m" in params:
            g.sleeper_spacing_m = float(params["sleeper_spacing_m"])
            g.first_sleeper_x_m = float(params.get("first_sleeper_x_m", 0.0))
        if "wheel_radius_m" in params:
            g.wheel_radius_m = float(params["wheel_radius_m"])
        if any(k.startswith("irregularity.") for k in params):
            try:
                g.crack_regions = irregularity_regions(params)
            except (ValueError, KeyError, OSError):
                g.crack_regions = []
    return g


def _timestamp(lt: int):
    from foxglove.messages import Timestamp

    return Timestamp(sec=lt // 1_000_000_000, nsec=lt % 1_000_000_000)


def _quat(roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0):
    """Quaternion of intrinsic z-y'-x'' (yaw, pitch, roll) rotations."""
    from foxglove.messages import Quaternion

    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return Quaternion(x=sr * cp * cy - cr * sp * sy, y=cr * sp * cy + sr * cp * sy,
                      z=cr * cp * sy - sr * sp * cy, w=cr * cp * cy + sr * sp * sy)


def _pose(x: float, y: float, z: float, roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0):
    from foxglove.messages import Pose, Vector3

    return Pose(position=Vector3(x=x, y=y, z=z), orientation=_quat(roll, pitch, yaw))


def _color(r: float, g: float, b: float, a: float = 1.0):
    from foxglove.messages import Color

    return Color(r=r, g=g, b=b, a=a)


def _cube(x, y, z, sx, sy, sz, color, roll=0.0, pitch=0.0):
    from foxglove.messages import CubePrimitive, Vector3

    return CubePrimitive(pose=_pose(x, y, z, roll, pitch), size=Vector3(x=sx, y=sy, z=sz), color=color)


def _cylinder_y(x, y, z, diameter, length, color):
    """A cylinder whose axis is the y axis (the flat faces of Foxglove's cylinder are normal to its z)."""
    from foxglove.messages import CylinderPrimitive, Vector3

    return CylinderPrimitive(pose=_pose(x, y, z, roll=math.pi / 2), size=Vector3(x=diameter, y=diameter, z=length),
                             bottom_scale=1.0, top_scale=1.0, color=color)


def _text(x, y, z, text, size=0.08):
    from foxglove.messages import TextPrimitive

    return TextPrimitive(pose=_pose(x, y, z), billboard=True, font_size=size, scale_invariant=False,
                         color=_color(1, 1, 1), text=text)


def _entity(lt: int, frame_id: str, entity_id: str, frame_locked: bool, metadata: dict[str, str], **primitives):
    from foxglove.messages import Duration, KeyValuePair, SceneEntity

    lists = {k: list(primitives.get(k, [])) for k in
             ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")}
    return SceneEntity(timestamp=_timestamp(lt), frame_id=frame_id, id=entity_id, lifetime=Duration(sec=0, nsec=0),
                       frame_locked=frame_locked,
                       metadata=[KeyValuePair(key=k, value=v) for k, v in metadata.items()], **lists)


def _find(info: RunInfo, *ports: str) -> tuple[str, list[int]] | None:
    """(instance, output indices of ``port.format(i)`` for i = 1..4) of the first instance with all ports."""
    for name, inst in info.instances.items():
        names = [p.name for p in inst.outputs]
        wanted = [port.format(i=i) for port in ports for i in range(1, N_WHEELS + 1)]
        if all(w in names for w in wanted):
            return name, [names.index(w) for w in wanted]
    return None


class SceneObserver(Observer):
    """Writes /scene/track once and /tf, /scene/bogie every ``every_s`` of simulated time (see module doc)."""

    def __init__(self, mcap_observer, scenario=None, every_s: float = 1e-3, vertical_scale: float = 1000.0,
                 arrow_m_per_N: float = 0.6 / 115e3, geometry: SceneGeometry | None = None):
        self.mcap = mcap_observer
        self.geometry = geometry or (geometry_from_scenario(scenario) if scenario is not None else SceneGeometry())
        self.every_ns = max(int(round(every_s * 1e9)), 1)
        self.vertical_scale = float(vertical_scale)
        self.arrow_m_per_N = float(arrow_m_per_N)
        self._next_ns = None
        self._active = False
        self.messages_written = 0

    # -- events -------------------------------------------------------------------------------------
    def on_start(self, info: RunInfo) -> None:
        from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel

        ctx = self.mcap.context
        if ctx is None:
            raise RuntimeError("SceneObserver must come after its McapObserver in the observer list")
        self.t0 = info.t0_ns
        self._track = SceneUpdateChannel("/scene/track", context=ctx)
        self._tf = FrameTransformsChannel("/tf", context=ctx)
        self._bogie = SceneUpdateChannel("/scene/bogie", context=ctx)
        self._vehicle = _find(info, "wheel[{i}].x", "wheel[{i}].z")
        self._contact = _find(info, "wheel[{i}].Fz")
        self._rail = _find(info, "rail[{i}].z")
        self._static = _find(info, "wheel[{i}].Fz_static")
        self._active = True
        self._track_written = False

    def on_step(self, t_ns, values, report):
        if not self._active:
            return
        lt = self.t0 + t_ns
        if not self._track_written:
            self._track.log(self.track_scene(lt), log_time=lt)
            self._track_written = True
            self.messages_written += 1
        if self._vehicle is None:
            return
        if self._next_ns is not None and t_ns < self._next_ns:
            return
        self._next_ns = t_ns + self.every_ns
        name, idx = self._vehicle
        y = values[name][1]
        x, z = y[idx[:N_WHEELS]], y[idx[N_WHEELS:]]
        F = values[self._contact[0]][1][self._contact[1]] if self._contact else None
        rail_z = values[self._rail[0]][1][self._rail[1]] if self._rail else np.zeros(N_WHEELS)
        F_static = (values[self._static[0]][1][self._static[1]] if self._static
                    else np.full(N_WHEELS, self.geometry.static_load_N))
        self._tf.log(self.transforms(lt, x, z), log_time=lt)
        self._bogie.log(self.bogie_scene(lt, x, rail_z, F, F_static), log_time=lt)
        self.messages_written += 2

    def close(self) -> None:
        self._active = False  # the McapObserver owns and closes the writer

    # -- messages -----------------------------------------------------------------------------------
    def _meta(self) -> dict[str, str]:
        return {"vertical_scale": f"{self.vertical_scale:g}", "arrow_m_per_N": f"{self.arrow_m_per_N:.6g}",
                "axes": "x along track, y left, z up; heights magnified by vertical_scale"}

    def track_scene(self, lt: int):
        """The static scene: two rails, the sleepers, the crack marker(s)."""
        from foxglove.messages import SceneUpdate

        g = self.geometry
        length = g.x_max_m - g.x_min_m
        xc = 0.5 * (g.x_min_m + g.x_max_m)
        steel = _color(0.62, 0.64, 0.68)
        rails = [_cube(xc, side * g.half_gauge_m, -RAIL_HEIGHT_M / 2, length, RAIL_HEAD_WIDTH_M, RAIL_HEIGHT_M, steel)
                 for side in (-1, 1)]
        n0 = math.ceil((g.x_min_m - g.first_sleeper_x_m) / g.sleeper_spacing_m)
        n1 = math.floor((g.x_max_m - g.first_sleeper_x_m) / g.sleeper_spacing_m)
        n1 = min(n1, n0 + 5000)
        concrete = _color(0.55, 0.55, 0.5)
        sx, sy, sz = SLEEPER_SIZE_M
        sleepers = [_cube(g.first_sleeper_x_m + n * g.sleeper_spacing_m, 0.0, -RAIL_HEIGHT_M - sz / 2, sx, sy, sz, concrete)
                    for n in range(n0, n1 + 1)]
        entities = [_entity(lt, "world", "rails", False, self._meta(), cubes=rails),
                    _entity(lt, "world", "sleepers", False, {"spacing_m": f"{g.sleeper_spacing_m:g}"}, cubes=sleepers)]
        for k, (rail, x0, x1, label) in enumerate(g.crack_regions):
            y = (-1 if rail == "right" else 1) * g.half_gauge_m
            w = max(x1 - x0, 0.01)
            marker = _cube(0.5 * (x0 + x1), y, 0.004, w, RAIL_HEAD_WIDTH_M * 1.3, 0.01, _color(1.0, 0.1, 0.1, 0.9))
            text = _text(0.5 * (x0 + x1), y, 0.35, f"crack ({label}); heights x{self.vertical_scale:g}")
            entities.append(_entity(lt, "world", f"crack_{k}", False,
                                    {"rail": rail, "x_start_m": f"{x0:.6g}", "x_end_m": f"{x1:.6g}", "label": label},
                                    cubes=[marker], texts=[text]))
        return SceneUpdate(deletions=[], entities=entities)

    def _wheelset_pose(self, x: np.ndarray, z: np.ndarray, k: int) -> tuple[float, float, float, float]:
        """(x, z up in the scene, roll, spin) of wheelset k = 0, 1 from its right/left contact points."""
        g = self.geometry
        right, left = 2 * k, 2 * k + 1
        zc = -0.5 * (z[right] + z[left]) * self.vertical_scale  # model z is positive downward
        # right side lower (z_right > z_left, downward) is a rotation about +x by +angle in the scene
        roll = math.atan2((z[right] - z[left]) * self.vertical_scale, 2 * g.half_gauge_m)
        xw = 0.5 * (x[right] + x[left])
        return xw, g.wheel_radius_m + zc, roll, xw / g.wheel_radius_m

    def transforms(self, lt: int, x: np.ndarray, z: np.ndarray):
        """world -> wheelset_1, wheelset_2 (translation, roll, spin) and world -> bogie (mean pose)."""
        from foxglove.messages import FrameTransform, FrameTransforms, Vector3

        ts = _timestamp(lt)
        out = []
        poses = [self._wheelset_pose(x, z, k) for k in (0, 1)]
        for k, (xw, zw, roll, spin) in enumerate(poses):
            out.append(FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id=f"wheelset_{k + 1}",
                                      translation=Vector3(x=xw, y=0.0, z=zw), rotation=_quat(roll=roll, pitch=spin)))
        (x1, z1, r1, _), (x2, z2, r2, _) = poses
        # pitch about +y: the leading (wheelset 1, larger x) end lower means a positive rotation about +y
        pitch = math.atan2(z2 - z1, x1 - x2)
        out.append(FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id="bogie",
                                  translation=Vector3(x=0.5 * (x1 + x2), y=0.0, z=0.5 * (z1 + z2) + 0.25),
                                  rotation=_quat(roll=0.5 * (r1 + r2), pitch=pitch)))
        return FrameTransforms(transforms=out)

    def bogie_scene(self, lt: int, x: np.ndarray, rail_z: np.ndarray, F: np.ndarray | None, F_static: np.ndarray):
        """Frame and wheelsets (frame-locked) and the contact-force arrows (world)."""
        from foxglove.messages import ArrowPrimitive, SceneUpdate

        g = self.geometry
        meta = self._meta()
        frame_color = _color(0.2, 0.35, 0.6, 0.85)
        frame = _entity(lt, "bogie", "bogie_frame", True, meta, cubes=[
            _cube(0.0, side * g.half_gauge_m, 0.0, g.wheelbase_m + 0.9, 0.16, 0.3, frame_color) for side in (-1, 1)
        ] + [_cube(0.0, 0.0, 0.0, 0.3, 2 * g.half_gauge_m, 0.25, frame_color)])
        entities = [frame]
        wheel_color, axle_color, mark_color = _color(0.3, 0.3, 0.32), _color(0.5, 0.5, 0.52), _color(1.0, 0.85, 0.1)
        d = 2 * g.wheel_radius_m
        for k in (1, 2):
            cylinders = [_cylinder_y(0.0, 0.0, 0.0, 0.18, 2 * g.half_gauge_m + 0.4, axle_color)]
            cubes = []
            for side in (-1, 1):
                cylinders.append(_cylinder_y(0.0, side * g.half_gauge_m, 0.0, d, WHEEL_WIDTH_M, wheel_color))
                # a spoke across each wheel face, so that the rotation is visible
                cubes.append(_cube(0.0, side * (g.half_gauge_m + WHEEL_WIDTH_M / 2 + 0.005), 0.0, d * 0.95, 0.01, 0.06,
                                   mark_color))
            entities.append(_entity(lt, f"wheelset_{k}", f"wheelset_{k}", True, meta, cylinders=cylinders, cubes=cubes))
        if F is not None:
            arrows = []
            for i in range(N_WHEELS):
                side = -1 if i % 2 == 0 else 1  # wheels 1, 3 right (y < 0)
                dev = float(np.clip((F[i] - F_static[i]) / (0.1 * F_static[i]), -1.0, 1.0)) if F_static[i] else 0.0
                color = _color(0.5 + 0.5 * dev, 0.5 - 0.3 * abs(dev), 0.5 - 0.5 * dev)  # blue - grey - red
                length = max(float(F[i]) * self.arrow_m_per_N, 0.0)
                arrows.append(ArrowPrimitive(
                    pose=_pose(float(x[i]), side * (g.half_gauge_m + 0.12), -float(rail_z[i]) * self.vertical_scale,
                               pitch=-math.pi / 2),  # +x rotated to +z: the force on the wheel points up
                    shaft_length=0.8 * length, shaft_diameter=0.03, head_length=0.2 * length, head_diameter=0.07,
                    color=color))
            entities.append(_entity(lt, "world", "contact_forces", False,
                                    meta | {f"wheel_{i + 1}_Fz_N": f"{float(F[i]):.1f}" for i in range(N_WHEELS)},
                                    arrows=arrows))
        return SceneUpdate(deletions=[], entities=entities)


def scene_observers(mcap_observer, scenario) -> list[Observer]:
    """The observers that add the 3D scene to a run's MCAP (the ``log_extras`` of orchestrator.sweep)."""
    return [SceneObserver(mcap_observer, scenario)]
