"""Parameters of the Part I model, read from a TOML file over documented defaults.

Contract: :func:`load_config` returns a validated, frozen :class:`CrackConfig`; every problem in the
file (unknown section or key, wrong type, value out of range) is collected and raised together as one
``ValueError`` naming the file and the dotted key, unknown names listing the valid ones. Lengths in the
TOML file are in millimetres (keys end in ``_mm``), stresses/moduli in the unit their key names; the
dataclass stores SI (m, Pa, N/m).

Defaults follow the source paper (seed 000, section 2) and the reference sheet, section 1.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

# key -> (default in file units, type, check, help). File units: mm, GPa, kN/mm, um.
_SCHEMA: dict[str, dict[str, tuple[object, type, str, str]]] = {
    "material": {
        "E_GPa": (210.0, float, "positive", "Young's modulus of wheel and rail"),
        "nu": (0.3, float, "poisson", "Poisson's ratio of wheel and rail"),
    },
    "crack": {
        "length_mm": (20.3, float, "positive", "crack length a along its line"),
        "angle_deg": (25.0, float, "angle", "inclination of the crack to the running surface"),
        "mu_faces": (0.0, float, "nonnegative", "Coulomb friction between the crack faces (mu_s)"),
        "gap_mouth_um": (15.0, float, "nonnegative", "unloaded face gap at the mouth in the 'gap' variant (linear to 0 at the tip)"),
        "tip_size_mm": (0.01, float, "positive", "element size at the crack tip"),
        "face_size_mm": (0.25, float, "positive", "element size along the crack faces"),
        "sif_fit_radius_mm": (2.0, float, "positive", "face pairs with 5 tip sizes < r <= this distance from the tip enter the K regression"),
    },
    "wheel": {
        "radius_mm": (420.0, float, "positive", "wheel (cylinder) radius"),
        "hub_radius_mm": (90.0, float, "positive", "radius of the clamped hub of the FE wheel"),
        "load_kN_per_mm": (9.0, float, "positive", "normal load per unit thickness"),
        "mu": (0.4, float, "nonnegative", "Coulomb friction wheel-rail (mu_p)"),
    },
    "prism": {
        "length_mm": (400.0, float, "positive", "prism length (x), centred on the rolling window"),
        "depth_mm": (172.0, float, "positive", "prism depth (UIC60 rail height); base clamped"),
        "coarse_size_mm": (20.0, float, "positive", "largest element size far from the contact path"),
    },
    "rolling": {
        "step_mm": (0.125, float, "positive", "wheel travel between stored positions"),
        "x_start_mm": (-30.0, float, "any", "first wheel-centre position (x from the crack mouth)"),
        "x_end_mm": (60.0, float, "any", "last wheel-centre position"),
        "surface_size_mm": (0.25, float, "positive", "P2 element length along the contact path (node spacing is half)"),
        "contact_halfwidth_mm": (12.0, float, "positive", "candidate contact nodes lie within this distance of the wheel centre"),
    },
    "solver": {
        "max_iterations": (60, int, "positive", "active-set iterations per position"),
    },
}

_CHECKS = {
    "positive": (lambda v: v > 0, "must be > 0"),
    "nonnegative": (lambda v: v >= 0, "must be >= 0"),
    "poisson": (lambda v: -1.0 < v < 0.5, "must lie in (-1, 0.5)"),
    "angle": (lambda v: 0.0 < v <= 90.0, "must lie in (0, 90] degrees"),
    "any": (lambda v: True, ""),
}


@dataclasses.dataclass(frozen=True)
class CrackConfig:
    """Validated model parameters in SI units (m, Pa, N/m per unit thickness, rad)."""

    E: float = 210e9
    nu: float = 0.3
    crack_length: float = 20.3e-3
    crack_angle: float = math.radians(25.0)
    mu_faces: float = 0.0
    gap_mouth: float = 15e-6
    tip_size: float = 0.01e-3
    face_size: float = 0.25e-3
    sif_fit_radius: float = 2.0e-3
    wheel_radius: float = 0.42
    hub_radius: float = 0.09
    load: float = 9e6
    mu: float = 0.4
    prism_length: float = 0.4
    prism_depth: float = 0.172
    coarse_size: float = 20e-3
    step: float = 0.125e-3
    x_start: float = -30e-3
    x_end: float = 60e-3
    surface_size: float = 0.25e-3
    contact_halfwidth: float = 12e-3
    max_iterations: int = 60

    @property
    def node_spacing(self) -> float:
        """Spacing of P2 surface nodes along the contact path (m)."""
        return 0.5 * self.surface_size

    @property
    def sif_fit_inner(self) -> float:
        """Inner radius of the K regression (m): 5 tip-element sizes."""
        return 5.0 * self.tip_size

    @property
    def positions(self) -> "list[float]":
        """Wheel-centre positions (m), integer multiples of the step, from x_start to x_end."""
        n0 = math.ceil(self.x_start / self.step - 1e-9)
        n1 = math.floor(self.x_end / self.step + 1e-9)
        return [n * self.step for n in range(n0, n1 + 1)]

    def with_(self, **changes) -> "CrackConfig":
        """Copy with fields replaced, re-validated (same rules as the file)."""
        new = dataclasses.replace(self, **changes)
        new.validate("<with_>")
        return new

    def validate(self, source: str) -> None:
        """Cross-field checks; raise ValueError naming ``source``."""
        problems = []
        ratio = self.step / self.node_spacing
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            problems.append(
                f"rolling.step_mm={self.step * 1e3:g} must be a positive integer multiple of the surface node "
                f"spacing rolling.surface_size_mm/2={self.node_spacing * 1e3:g} (node-to-node contact)")
        if self.x_end < self.x_start:
            problems.append("rolling.x_end_mm must be >= rolling.x_start_mm")
        margin = self.contact_halfwidth + 10 * self.surface_size
        tip_x = self.crack_length * math.cos(self.crack_angle)
        lo, hi = min(self.x_start, 0.0) - margin, max(self.x_end, tip_x) + margin
        if hi - lo >= self.prism_length:
            problems.append(
                f"prism.length_mm={self.prism_length * 1e3:g} too short for the contact path "
                f"[{lo * 1e3:g}, {hi * 1e3:g}] mm; make it longer or the rolling window shorter")
        if self.crack_length * math.sin(self.crack_angle) >= 0.8 * self.prism_depth:
            problems.append("crack.length_mm: the crack tip must stay well inside the prism depth")
        if self.tip_size > self.face_size:
            problems.append("crack.tip_size_mm must not exceed crack.face_size_mm")
        if self.hub_radius >= 0.8 * self.wheel_radius:
            problems.append("wheel.hub_radius_mm must be well below wheel.radius_mm")
        if self.sif_fit_radius <= 10 * self.tip_size:
            problems.append("crack.sif_fit_radius_mm must exceed 10 crack.tip_size_mm (the fit starts at 5)")
        if self.sif_fit_radius > 0.5 * self.crack_length:
            problems.append("crack.sif_fit_radius_mm must not exceed half the crack length")
        if problems:
            raise ValueError(f"{source}: invalid crack configuration:\n  " + "\n  ".join(problems))


_FIELD_OF = {
    ("material", "E_GPa"): ("E", 1e9), ("material", "nu"): ("nu", 1.0),
    ("crack", "length_mm"): ("crack_length", 1e-3), ("crack", "angle_deg"): ("crack_angle", math.pi / 180),
    ("crack", "mu_faces"): ("mu_faces", 1.0), ("crack", "gap_mouth_um"): ("gap_mouth", 1e-6),
    ("crack", "tip_size_mm"): ("tip_size", 1e-3), ("crack", "face_size_mm"): ("face_size", 1e-3),
    ("crack", "sif_fit_radius_mm"): ("sif_fit_radius", 1e-3),
    ("wheel", "radius_mm"): ("wheel_radius", 1e-3), ("wheel", "hub_radius_mm"): ("hub_radius", 1e-3),
    ("wheel", "load_kN_per_mm"): ("load", 1e6), ("wheel", "mu"): ("mu", 1.0),
    ("prism", "length_mm"): ("prism_length", 1e-3), ("prism", "depth_mm"): ("prism_depth", 1e-3),
    ("prism", "coarse_size_mm"): ("coarse_size", 1e-3),
    ("rolling", "step_mm"): ("step", 1e-3), ("rolling", "x_start_mm"): ("x_start", 1e-3),
    ("rolling", "x_end_mm"): ("x_end", 1e-3), ("rolling", "surface_size_mm"): ("surface_size", 1e-3),
    ("rolling", "contact_halfwidth_mm"): ("contact_halfwidth", 1e-3),
    ("solver", "max_iterations"): ("max_iterations", 1),
}


def default_toml() -> str:
    """The default configuration as TOML text (file units), with one comment per key."""
    lines = []
    for section, keys in _SCHEMA.items():
        lines.append(f"[{section}]")
        for key, (default, _typ, _check, help_) in keys.items():
            lines.append(f"{key} = {default!r}  # {help_}")
        lines.append("")
    return "\n".join(lines)


def config_from_mapping(data: dict, source: str = "<mapping>", **overrides) -> CrackConfig:
    """Validate a TOML-shaped mapping ({section: {key: value}}) and convert it to SI.

    ``overrides`` (CrackConfig field names, SI values, e.g. from the command line) replace file values
    before the cross-field checks.
    """
    problems: list[str] = []
    values: dict[str, object] = {}
    for section, table in data.items():
        if section not in _SCHEMA:
            problems.append(f"unknown section [{section}]; valid sections: {', '.join(_SCHEMA)}")
            continue
        if not isinstance(table, dict):
            problems.append(f"[{section}] must be a table")
            continue
        for key, value in table.items():
            if key not in _SCHEMA[section]:
                problems.append(f"unknown key {section}.{key}; valid keys: {', '.join(_SCHEMA[section])}")
                continue
            _default, typ, check, _help = _SCHEMA[section][key]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or (typ is int and not isinstance(value, int)):
                problems.append(f"{section}.{key} = {value!r}: expected {'an integer' if typ is int else 'a number'}")
                continue
            ok, msg = _CHECKS[check]
            if not math.isfinite(value) or not ok(value):
                problems.append(f"{section}.{key} = {value!r}: {msg or 'must be finite'}")
                continue
            field, scale = _FIELD_OF[(section, key)]
            values[field] = typ(value) * scale if typ is float else value
    if problems:
        raise ValueError(f"{source}: invalid crack configuration:\n  " + "\n  ".join(problems))
    values.update(overrides)
    cfg = CrackConfig(**values)
    cfg.validate(source)
    return cfg


def load_config(path: str | Path | None, **overrides) -> CrackConfig:
    """Read and validate a TOML config file; ``None`` gives the validated defaults; ``overrides`` as in
    :func:`config_from_mapping`."""
    if path is None:
        return config_from_mapping({}, "<defaults>", **overrides)
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"crack config file {path} not found (write one with the keys of "
                                f"contact_model.crack.config.default_toml(), or omit --config for the defaults)")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from exc
    return config_from_mapping(data, str(path), **overrides)
