"""3D scene and readout of a run for Foxglove, written into the McapObserver's MCAP file.

Topics (docs/logging.md conventions: log_time = publish_time = T0 + simulation time, and every
``timestamp`` field carries the same instant):

- ``/scene/track`` (foxglove.SceneUpdate, once, at the initial point): rails, sleepers, a ground grid
  under the whole travelled track, and a red marker over each rail irregularity (the crack) with a
  label above the scene, beside the rail, in frame ``world``.
- ``/scene/vehicle`` (foxglove.SceneUpdate, once): the bogie frames and the wheelsets (semi-transparent,
  so that the force arrows show through), frame-locked to their TF frames, and a legend above the
  leading bogie that explains the arrows' scale and colours.
- ``/tf`` (foxglove.FrameTransforms, every ``every_s`` of simulated time): ``world`` -> ``bogie`` (the
  leading bogie: wheelsets 1 and 2), ``world`` -> ``bogie_b`` for further bogies (b = 2, ...: a wagon's
  trailing bogie, wheelsets 2b - 1 and 2b), ``world`` -> ``wheelset_k``. Wheelsets translate with the wheel positions, bounce and roll with
  their contact-point heights and spin at v/r about their axles.
- ``/scene/contact`` (foxglove.SceneUpdate, same instants, frame ``world``): under each wheel a short
  piece of rail head at the rail's height, and the contact-force arrow drawn up from it: length
  ``arrow_static_m`` at the wheel's static load plus ``arrow_m_per_N`` per newton of change (so
  +-10 kN is +-0.3 m), dark grey at the static load, redder above it and bluer below (full colour at
  +-5 kN).
- ``/railway/display`` (flat protobuf record, every ``display_every_s``, 0.5 ms by default, which keeps
  the default run's force extremes to the newton): what the layout's plots show, in the unit an
  engineer reads it in and rounded to what is worth reading, because viewers print a legend value
  with all its digits: ``wheel_<i>_Fz_N`` (to 1 N);
  heights to 1 nm: ``wheel_<i>_height_um`` and ``rail_<i>_height_um``, both from the initial static
  equilibrium (positive downward), ``wheel_<i>_minus_rail_um`` (their difference: where the dip
  shows, without the rail's much larger sleeper-passing motion), ``wheel_<i>_penetration_change_um``
  and ``wheel_<i>_dip_um`` (the rail irregularity under the wheel); ``coupling_residual_ratio`` (the
  largest residual over its tolerance of the step logged then, to 0.001). A display topic: the exact
  signals are in /cosim/fmu/* and /cosim/coupling.

Scene axes (Foxglove/ROS): x along the track (m, the models' x), y to the left, z up. Odd wheels
(right) at y = -half gauge, even ones (left) at +half gauge. Heights are tens of micrometres, so they
are drawn magnified by ``vertical_scale`` (default 1000: 10 um -> 1 cm), measured from the initial
static equilibrium for the wheels and the rails alike, so that a wheel sits on its rail head; the
factor is in each entity's metadata and in the labels. A bogie's pose is the mean of its wheelset
poses (bounce, pitch, roll): the vehicle FMU outputs only contact-point kinematics, so the primary
suspension deflection is not drawn.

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
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    CylinderPrimitive,
    Duration,
    FrameTransform,
    FrameTransforms,
    KeyValuePair,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from orchestrator.observers import Observer, PortInfo, RunInfo

WHEELS_PER_BOGIE = 4  # two wheelsets; also the wheel count assumed when a run has no wheel[i].x outputs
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
        label = f"{rail} rail, {source}\nmax depth {r.max() * 1e6:.1f} µm"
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


def _timestamp(lt: int) -> Timestamp:
    return Timestamp(sec=lt // 1_000_000_000, nsec=lt % 1_000_000_000)


def _quat(roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0) -> Quaternion:
    """Quaternion of intrinsic z-y'-x'' (yaw, pitch, roll) rotations."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return Quaternion(x=sr * cp * cy - cr * sp * sy, y=cr * sp * cy + sr * cp * sy,
                      z=cr * cp * sy - sr * sp * cy, w=cr * cp * cy + sr * sp * sy)


_IDENTITY = _quat()
_HEAD_SIZE = Vector3(x=0.3, y=RAIL_HEAD_WIDTH_M + 0.004, z=0.02)  # a piece of rail head under a wheel
_HEAD_COLOR = Color(r=0.85, g=0.87, b=0.9, a=1.0)
_UP = _quat(pitch=-math.pi / 2)  # an arrow's +x turned to +z


def _pose(x: float, y: float, z: float, roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0,
          orientation: Quaternion | None = None) -> Pose:
    if orientation is None:
        orientation = _quat(roll, pitch, yaw) if roll or pitch or yaw else _IDENTITY
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=orientation)


def _color(r: float, g: float, b: float, a: float = 1.0) -> Color:
    return Color(r=r, g=g, b=b, a=a)


def _cube(x, y, z, sx, sy, sz, color, roll=0.0, pitch=0.0) -> CubePrimitive:
    return CubePrimitive(pose=_pose(x, y, z, roll, pitch), size=Vector3(x=sx, y=sy, z=sz), color=color)


def _cylinder_y(x, y, z, diameter, length, color) -> CylinderPrimitive:
    """A cylinder whose axis is the y axis (the flat faces of Foxglove's cylinder are normal to its z)."""
    return CylinderPrimitive(pose=_pose(x, y, z, roll=math.pi / 2), size=Vector3(x=diameter, y=diameter, z=length),
                             bottom_scale=1.0, top_scale=1.0, color=color)


def _text(x, y, z, text, pixels=15.0) -> TextPrimitive:
    """A label that faces the camera at a fixed size on screen, so it is readable at any zoom."""
    return TextPrimitive(pose=_pose(x, y, z), billboard=True, font_size=pixels, scale_invariant=True,
                         color=_color(1, 1, 1), text=text)


def _lines(points: list[tuple[float, float, float]], color, thickness=1.0) -> LinePrimitive:
    """Segments between consecutive pairs of points, ``thickness`` in screen pixels."""
    return LinePrimitive(type=LinePrimitiveLineType.LineList, pose=_pose(0.0, 0.0, 0.0), thickness=thickness,
                         scale_invariant=True, points=[Point3(x=x, y=y, z=z) for x, y, z in points], color=color,
                         colors=[], indices=[])


def _entity(lt: int, frame_id: str, entity_id: str, frame_locked: bool, metadata: dict[str, str], **primitives):
    lists = {k: list(primitives.get(k, [])) for k in
             ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")}
    return SceneEntity(timestamp=_timestamp(lt), frame_id=frame_id, id=entity_id, lifetime=Duration(sec=0, nsec=0),
                       frame_locked=frame_locked,
                       metadata=[KeyValuePair(key=k, value=v) for k, v in metadata.items()], **lists)


def _round(values: np.ndarray, decimals: np.ndarray) -> np.ndarray:
    """values rounded to decimals[k] places each (round half to even, as numpy.round)."""
    scale = 10.0 ** decimals
    return np.round(values * scale) / scale


def wheel_count(info: RunInfo) -> int:
    """Number of wheels of the run: consecutive ``wheel[i].x`` outputs of some instance, i = 1, 2, ..."""
    best = 0
    for inst in info.instances.values():
        names = {p.name for p in inst.outputs}
        n = 0
        while f"wheel[{n + 1}].x" in names:
            n += 1
        best = max(best, n)
    return best or WHEELS_PER_BOGIE


def _find(info: RunInfo, n_wheels: int, *ports: str) -> tuple[str, list[int]] | None:
    """(instance, output indices of ``port.format(i=i)`` for each port, i = 1..n) of the first instance with all."""
    for name, inst in info.instances.items():
        names = [p.name for p in inst.outputs]
        wanted = [port.format(i=i) for port in ports for i in range(1, n_wheels + 1)]
        if all(w in names for w in wanted):
            return name, [names.index(w) for w in wanted]
    return None


# (name, description, unit, decimals kept): one field per wheel i = 1..n
DISPLAY_QUANTITIES = (("wheel_{i}_Fz", "wheel {i} normal contact force", "N", 0),
                      ("wheel_{i}_height", "wheel {i} contact-point height from the static equilibrium, downward", "um", 3),
                      ("rail_{i}_height", "rail height under wheel {i} from the initial static equilibrium, downward", "um", 3),
                      ("wheel_{i}_minus_rail", "wheel {i} contact-point height minus the rail's under it, downward", "um", 3),
                      ("wheel_{i}_penetration_change", "contact penetration of wheel {i} minus its initial value", "um", 3),
                      ("wheel_{i}_dip", "rail irregularity depth under wheel {i}, a dip positive", "um", 3))
COUPLING_DISPLAY = ("coupling_residual_ratio", "largest |residual|/tolerance of the step (0 at the initial point)", "1", 3)


class SceneObserver(Observer):
    """Writes /scene/track and /scene/vehicle once, /tf and /scene/contact every ``every_s`` and
    /railway/display every ``display_every_s`` of simulated time (at logged steps; see the module doc)."""

    def __init__(self, mcap_observer, scenario=None, every_s: float = 1e-3, display_every_s: float = 5e-4,
                 vertical_scale: float = 1000.0,
                 arrow_static_m: float = 0.35, arrow_m_per_N: float = 0.3 / 10e3,
                 geometry: SceneGeometry | None = None):
        self.mcap = mcap_observer
        self.geometry = geometry or (geometry_from_scenario(scenario) if scenario is not None else SceneGeometry())
        self.every_ns = max(round(every_s * 1e9), 1)
        self.vertical_scale = float(vertical_scale)
        self.arrow_static_m = float(arrow_static_m)
        self.arrow_m_per_N = float(arrow_m_per_N)
        self.display_every_ns = max(round(display_every_s * 1e9), 1)
        self._next_ns = self._next_display_ns = None
        self._active = False
        self.messages_written = 0

    # -- events -------------------------------------------------------------------------------------
    def on_start(self, info: RunInfo) -> None:
        from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel

        ctx = self.mcap.context
        if ctx is None:
            raise RuntimeError("SceneObserver must come after its McapObserver in the observer list")
        self.t0 = info.t0_ns
        self.n = n = wheel_count(info)
        self._track = SceneUpdateChannel("/scene/track", context=ctx)
        self._vehicle_scene = SceneUpdateChannel("/scene/vehicle", context=ctx)
        self._tf = FrameTransformsChannel("/tf", context=ctx)
        self._contact_scene = SceneUpdateChannel("/scene/contact", context=ctx)
        self._vehicle = _find(info, n, "wheel[{i}].x", "wheel[{i}].z")
        self._contact = _find(info, n, "wheel[{i}].Fz")
        self._rail = _find(info, n, "rail[{i}].z")
        self._static = _find(info, n, "wheel[{i}].Fz_static")
        self._penetration = _find(info, n, "wheel[{i}].penetration")
        self._dip = _find(info, n, "wheel[{i}].irregularity")
        quantities = [(q.format(i=i), d.format(i=i), u, k) for q, d, u, k in DISPLAY_QUANTITIES for i in range(1, n + 1)]
        quantities.append(COUPLING_DISPLAY)
        self._display = self.mcap.record_channel("/railway/display", "railway.display",
                                                 [PortInfo(q, d, u) for q, d, u, _ in quantities])
        self._display_decimals = np.array([k for *_, k in quantities])
        self.display_fields = self._display.names
        self._initial = None
        self._nan, self._zeros, self._static_default = np.full(n, np.nan), np.zeros(n), np.full(n, self.geometry.static_load_N)
        self._active = True
        self._track_written = False

    def _outputs(self, values, found, default):
        return values[found[0]][1][found[1]] if found else default

    def on_step(self, t_ns, values, report):
        if not self._active:
            return
        lt = self.t0 + t_ns
        if not self._track_written:
            if self._vehicle is not None:  # the ground under the whole vehicle, however long (a wagon: 16 m)
                name, idx = self._vehicle
                self.geometry.x_min_m = min(self.geometry.x_min_m, float(np.min(values[name][1][idx[:self.n]])) - 3.0)
            self._track.log(self.track_scene(lt), log_time=lt)
            self._vehicle_scene.log(self.vehicle_scene(lt), log_time=lt)
            self._track_written = True
            self.messages_written += 2
        if self._vehicle is None:
            return
        initial = self._initial is None
        logged = self.mcap.logs_step(t_ns, report is None)  # display and scene only at logged points
        show = logged and (self._next_display_ns is None or t_ns >= self._next_display_ns)
        draw = logged and (self._next_ns is None or t_ns >= self._next_ns)
        if not (initial or show or draw):
            return
        n = self.n
        name, idx = self._vehicle
        y = values[name][1]
        x, z = y[idx[:n]], y[idx[n:]]
        nan = self._nan
        rail_z = self._outputs(values, self._rail, self._zeros)
        penetration = self._outputs(values, self._penetration, nan)
        if initial:
            self._initial = (rail_z.copy(), penetration.copy())
        rail_h = rail_z - self._initial[0]
        F = self._outputs(values, self._contact, nan)
        if show:
            self._next_display_ns = t_ns + self.display_every_ns
            ratio = 0.0 if report is None else report.residual_max_ratio
            display = np.concatenate([F, z * 1e6, rail_h * 1e6, (z - rail_h) * 1e6,
                                      (penetration - self._initial[1]) * 1e6, self._outputs(values, self._dip, nan) * 1e6,
                                      [ratio]])
            self._display.add(_round(display, self._display_decimals), lt)
        if draw:
            self._next_ns = t_ns + self.every_ns
            F_static = self._outputs(values, self._static, self._static_default)
            self._tf.log(self.transforms(lt, x, z), log_time=lt)
            self._contact_scene.log(self.contact_scene(lt, x, rail_h, F, F_static), log_time=lt)
            self.messages_written += 2

    def close(self) -> None:
        self._active = False  # the McapObserver owns and closes the writer

    # -- messages -----------------------------------------------------------------------------------
    def _meta(self) -> dict[str, str]:
        return {"vertical_scale": f"{self.vertical_scale:g}", "arrow_static_m": f"{self.arrow_static_m:g}",
                "arrow_m_per_N": f"{self.arrow_m_per_N:.6g}",
                "axes": "x along track, y left, z up; heights from the static equilibrium, magnified by vertical_scale"}

    def track_scene(self, lt: int) -> SceneUpdate:
        """The static scene: two rails, the sleepers, a ground grid, the crack marker(s) and labels."""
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
        ground = -RAIL_HEIGHT_M - sz - 0.01
        xs = np.arange(math.floor(g.x_min_m), math.ceil(g.x_max_m) + 1.0)[:5001]
        ys = np.arange(-2.0, 2.01, 0.5)
        grid = [p for y in ys for p in ((xs[0], y, ground), (xs[-1], y, ground))]
        grid += [p for x in xs for p in ((x, ys[0], ground), (x, ys[-1], ground))]
        entities = [_entity(lt, "world", "rails", False, self._meta(), cubes=rails),
                    _entity(lt, "world", "sleepers", False, {"spacing_m": f"{g.sleeper_spacing_m:g}"}, cubes=sleepers),
                    _entity(lt, "world", "ground_grid", False, {"spacing_m": "1 along x, 0.5 across"},
                            lines=[_lines(grid, _color(0.14, 0.56, 1.0, 0.35))])]
        for k, (rail, x0, x1, label) in enumerate(g.crack_regions):
            y = (-1 if rail == "right" else 1) * g.half_gauge_m
            w = max(x1 - x0, 0.01)
            xm = 0.5 * (x0 + x1)
            marker = _cube(xm, y, 0.004, w, RAIL_HEAD_WIDTH_M * 1.3, 0.01, _color(1.0, 0.1, 0.1, 0.9))
            # short lines: a billboard text starts at its position and runs right, so a long line is cut at
            # the panel's edge when the crack is at the side of the view; the label and the top of its leader
            # stand outside the rail, so that the leader does not run along the arrow of the wheel on the crack
            y_label = y + math.copysign(CRACK_LABEL_OFFSET_M, y)
            text = _text(xm, y_label, CRACK_LABEL_HEIGHT_M, f"crack at x = {xm:.2f} m\n{label}")
            leader = _lines([(xm, y, 0.01), (xm, y_label, CRACK_LABEL_HEIGHT_M - 0.05)], _color(1.0, 0.1, 0.1, 0.9), 2.0)
            entities.append(_entity(lt, "world", f"crack_{k}", False,
                                    {"rail": rail, "x_start_m": f"{x0:.6g}", "x_end_m": f"{x1:.6g}", "label": label},
                                    cubes=[marker], texts=[text], lines=[leader]))
        return SceneUpdate(deletions=[], entities=entities)

    def vehicle_scene(self, lt: int) -> SceneUpdate:
        """Bogie frame and wheelsets, frame-locked to their TF frames, and the legend over the bogie."""
        g = self.geometry
        meta = self._meta()
        frame_color = _color(0.2, 0.35, 0.6, 0.6)
        frames = [_entity(lt, frame_id, frame_id.replace("bogie", "bogie_frame"), True, meta, cubes=[
            _cube(0.0, side * g.half_gauge_m, 0.0, g.wheelbase_m + 0.9, 0.16, 0.3, frame_color) for side in (-1, 1)
        ] + [_cube(0.0, 0.0, 0.0, 0.3, 2 * g.half_gauge_m, 0.25, frame_color)]) for frame_id in self._bogie_frames()]
        legend = (f"contact force arrows: {self.arrow_static_m:g} m = static load {g.static_load_N * 1e-3:.0f} kN, "
                  f"+-{self.arrow_m_per_N * 10e3:.2g} m per +-10 kN\ndark grey at it, red above, blue below "
                  f"(full at +-{ARROW_FULL_COLOUR_N * 1e-3:g} kN); "
                  f"heights x{self.vertical_scale:g} from the static equilibrium")
        # over the bogie and clear of the crack label (CRACK_LABEL_HEIGHT_M) when the bogie passes the crack
        entities = frames + [_entity(lt, "bogie", "legend", True, meta, texts=[_text(0.0, 0.0, 1.1, legend, 13.0)])]
        wheel_color, axle_color, mark_color = _color(0.3, 0.3, 0.32, 0.35), _color(0.5, 0.5, 0.52), _color(1.0, 0.85, 0.1)
        d = 2 * g.wheel_radius_m
        for k in range(1, self.n // 2 + 1):
            cylinders = [_cylinder_y(0.0, 0.0, 0.0, 0.18, 2 * g.half_gauge_m + 0.4, axle_color)]
            cubes = []
            for side in (-1, 1):
                cylinders.append(_cylinder_y(0.0, side * g.half_gauge_m, 0.0, d, WHEEL_WIDTH_M, wheel_color))
                # a spoke across each wheel face, so that the rotation is visible
                cubes.append(_cube(0.0, side * (g.half_gauge_m + WHEEL_WIDTH_M / 2 + 0.005), 0.0, d * 0.95, 0.01, 0.06,
                                   mark_color))
            entities.append(_entity(lt, f"wheelset_{k}", f"wheelset_{k}", True, meta, cylinders=cylinders, cubes=cubes))
        return SceneUpdate(deletions=[], entities=entities)

    def _wheelset_pose(self, x: np.ndarray, z: np.ndarray, k: int) -> tuple[float, float, float, float]:
        """(x, z up in the scene, roll, spin) of wheelset k = 0, 1, ... from its right/left contact points."""
        g = self.geometry
        right, left = 2 * k, 2 * k + 1
        zc = -0.5 * (z[right] + z[left]) * self.vertical_scale  # model z is positive downward
        # right side lower (z_right > z_left, downward) is a rotation about +x by +angle in the scene
        roll = math.atan2((z[right] - z[left]) * self.vertical_scale, 2 * g.half_gauge_m)
        xw = 0.5 * (x[right] + x[left])
        return xw, g.wheel_radius_m + zc, roll, xw / g.wheel_radius_m

    def transforms(self, lt: int, x: np.ndarray, z: np.ndarray) -> FrameTransforms:
        """world -> wheelset_k (translation, roll, spin) and world -> bogie (mean pose)."""
        ts = _timestamp(lt)
        x, z = x.tolist(), z.tolist()
        out = []
        poses = [self._wheelset_pose(x, z, k) for k in range(len(x) // 2)]
        for k, (xw, zw, roll, spin) in enumerate(poses):
            out.append(FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id=f"wheelset_{k + 1}",
                                      translation=Vector3(x=xw, y=0.0, z=zw), rotation=_quat(roll=roll, pitch=spin)))
        per_bogie = max(len(poses) // len(self._bogie_frames()), 1)
        for b, frame_id in enumerate(self._bogie_frames()):
            own = poses[b * per_bogie:(b + 1) * per_bogie]
            (x1, z1, _, _), (x2, z2, _, _) = own[0], own[-1]
            # pitch about +y: the leading (wheelset 1, larger x) end lower means a positive rotation about +y
            pitch = math.atan2(z2 - z1, x1 - x2) if x1 != x2 else 0.0
            out.append(FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id=frame_id,
                                      translation=Vector3(x=0.5 * (x1 + x2), y=0.0, z=sum(p[1] for p in own) / len(own) + 0.25),
                                      rotation=_quat(roll=sum(p[2] for p in own) / len(own), pitch=pitch)))
        return FrameTransforms(transforms=out)

    def _bogie_frames(self) -> list[str]:
        """TF frames of the bogies, two wheelsets each from the front: ``bogie`` (the leading one, which the
        layout's 3D view follows), then ``bogie_2``, ``bogie_3``, ... (a wagon's trailing bogie, further wagons)."""
        return ["bogie"] + [f"bogie_{b}" for b in range(2, self.n // WHEELS_PER_BOGIE + 1)]

    def arrow_length(self, F: float, F_static: float) -> float:
        """Drawn length (m) of a force F (N): arrow_static_m at the static load, arrow_m_per_N per newton off it."""
        if not math.isfinite(F):
            return 0.0
        return min(max(self.arrow_static_m + (F - F_static) * self.arrow_m_per_N, 0.02), 3 * self.arrow_static_m)

    def rail_head_z(self, rail_height: float) -> float:
        """Scene z (up) of the rail head under a wheel whose rail is rail_height (m, downward) off equilibrium."""
        return -rail_height * self.vertical_scale

    def contact_scene(self, lt: int, x: np.ndarray, rail_height: np.ndarray, F: np.ndarray,
                      F_static: np.ndarray) -> SceneUpdate:
        """Rail head pieces under the wheels and the contact-force arrows drawn up from them (world)."""
        y0 = self.geometry.half_gauge_m
        x, rail_height, F, F_static = x.tolist(), rail_height.tolist(), F.tolist(), F_static.tolist()
        arrows, heads = [], []
        for i in range(len(x)):
            y = -y0 if i % 2 == 0 else y0  # odd wheels (1, 3, ...) right (y < 0)
            z_head = self.rail_head_z(rail_height[i])
            dev = min(max((F[i] - F_static[i]) / ARROW_FULL_COLOUR_N, -1.0), 1.0) if math.isfinite(F[i]) else 0.0
            length = self.arrow_length(F[i], F_static[i])
            heads.append(CubePrimitive(pose=_pose(x[i], y, z_head - 0.01), size=_HEAD_SIZE, color=_HEAD_COLOR))
            arrows.append(ArrowPrimitive(
                pose=_pose(x[i], y, z_head, orientation=_UP), shaft_length=0.75 * length, shaft_diameter=0.05,
                head_length=0.25 * length, head_diameter=0.12,
                color=_color(0.35 + 0.65 * max(dev, 0.0), 0.35 * (1 - abs(dev)), 0.35 + 0.65 * max(-dev, 0.0))))
        return SceneUpdate(deletions=[], entities=[_entity(lt, "world", "contact", False, {}, arrows=arrows,
                                                           cubes=heads)])


ARROW_FULL_COLOUR_N = 5e3  # an arrow is full red (blue) at this much above (below) the static load, dark grey at it
CRACK_LABEL_HEIGHT_M = 1.35  # above the bogie (its top is about 0.9 m over the rail), so nothing hides it
CRACK_LABEL_OFFSET_M = 0.4  # outward from the cracked rail, beside the wheels


def scene_observers(mcap_observer, scenario) -> list[Observer]:
    """The observers that add the 3D scene to a run's MCAP (the ``log_extras`` of orchestrator.sweep)."""
    return [SceneObserver(mcap_observer, scenario)]
