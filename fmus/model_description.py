"""modelDescription.xml of a railcosim FMU, written from the adapter's own declarations (FMI 2.0).

What pythonfmu 0.7.0 writes is not enough for a strict importer (no units, every output
``initial="exact"``, no dependencies, no InitialUnknowns, a time-based GUID). This module writes the
whole document from a built ``RailcosimSlave`` instance (fmus/fmu_runtime.py):

* every variable with pythonfmu's value reference (registration order), its description and, for
  Reals, a declared type carrying quantity and SI unit (``<TypeDefinitions>``/``<UnitDefinitions>`` with
  the base-unit exponents); inputs and outputs with their ``nominal`` where declared; parameters with
  the ``min``/``max`` of their ParameterSpec (FMI bounds are closed: an open bound is written as its
  closure, the spec check in the FMU refuses the end point itself);
* outputs ``initial="calculated"`` (computed in initialization mode from parameters and inputs), listed
  in ``<Outputs>`` with their direct dependencies at communication points and in ``<InitialUnknowns>``
  with their dependencies in initialization mode (inputs and every parameter), ``dependenciesKind``
  "dependent" throughout;
* ``<DefaultExperiment>`` from the default scenario; no generation time, so that identical sources give
  identical bytes; the GUID is given by the caller (a digest of the shipped files and this document);
* a railcosim vendor annotation naming the parameter that switches the FMU to end-of-step input values
  with linear interpolation (the semantics of railcosim's implicit coupling); a standard master ignores it.

Document order follows fmiModelDescription.xsd.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement, indent, tostring

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_SYMBOLS: dict[str, dict[str, int]] = {
    "kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "A": {"A": 1}, "K": {"K": 1}, "mol": {"mol": 1},
    "cd": {"cd": 1}, "rad": {"rad": 1}, "N": {"kg": 1, "m": 1, "s": -2}, "Pa": {"kg": 1, "m": -1, "s": -2},
    "Hz": {"s": -1}, "J": {"kg": 1, "m": 2, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3}, "g": {"kg": 1},
}
_FACTORS = {"g": 1e-3}
QUANTITIES = {  # unit -> quantity name of its declared type (names as in the Modelica Standard Library)
    "m": "Length", "m/s": "Velocity", "m/s2": "Acceleration", "s": "Time", "kg": "Mass", "N": "Force",
    "N.m": "Torque", "Pa": "Pressure", "Hz": "Frequency", "rad": "Angle", "rad/s": "AngularVelocity",
    "1/m": "Curvature", "N/m": "TranslationalSpringConstant", "N.s/m": "TranslationalDampingConstant",
    "N.m/rad": "RotationalSpringConstant", "kg.m2": "Inertia", "kg/m3": "Density", "kg/m": "MassPerLength",
    "kg.m": "MassTimesLength", "N.m2": "BendingStiffness", "N/m2": "FoundationModulus",
    "N.s/m2": "FoundationDampingCoefficient",
}
_TOKEN = re.compile(r"^([A-Za-z]+)(-?\d+)?$")


@dataclass(frozen=True)
class DefaultExperiment:
    start_time: float
    stop_time: float
    step_size: float


def base_unit(unit: str) -> tuple[dict[str, int], float]:
    """Exponents of the SI base units and the factor of an FMI unit name such as 'N.s/m' or 'kg.m2'."""
    exponents: dict[str, int] = {}
    factor = 1.0
    numerator, _, denominator = unit.partition("/")
    for sign, part in ((1, numerator), (-1, denominator)):
        for token in filter(None, part.split(".")):
            if token == "1":
                continue
            m = _TOKEN.match(token)
            if not m or m.group(1) not in _SYMBOLS:
                raise ValueError(f"unit {unit!r}: unknown symbol {token!r} (known: {', '.join(_SYMBOLS)})")
            power = sign * int(m.group(2) or 1)
            for base, e in _SYMBOLS[m.group(1)].items():
                exponents[base] = exponents.get(base, 0) + e * power
            factor *= _FACTORS.get(m.group(1), 1.0) ** power
    return {b: e for b, e in exponents.items() if e}, factor


def type_name(unit: str) -> str:
    """Name of the declared Real type of a unit (its quantity, or 'Real_<unit>' where none is tabulated)."""
    return QUANTITIES.get(unit) or "Real_" + re.sub(r"[^0-9A-Za-z]+", "_", unit).strip("_")


def _number(value: float) -> str:
    """The shortest text that reads back as the same double."""
    return repr(float(value))


def _xml_value(var, value) -> str:
    kind = type(var).__name__
    if kind == "Real":
        return _number(value)
    if kind == "Integer":
        return str(int(value))
    if kind == "Boolean":
        return "true" if value else "false"
    return str(value)


def model_description(slave, model_identifier: str, guid: str, experiment: DefaultExperiment | None,
                      description: str, input_interpolation_parameter: str | None = "input_interpolation") -> bytes:
    """The modelDescription.xml bytes of an instantiated RailcosimSlave (see the module docstring)."""
    variables = [slave.vars[vr] for vr in sorted(slave.vars)]
    specs = getattr(slave, "parameter_specs", {})
    units: dict[str, str] = {}  # variable name -> unit, Reals only
    for var in variables:
        if type(var).__name__ != "Real":
            continue
        port = slave.ports.get(var.name)
        spec = specs.get(var.name)
        units[var.name] = port.unit if port is not None else getattr(spec, "unit", "") or ""

    info = {key: getattr(type(slave), key, None) for key in ("author", "version", "license", "copyright")}
    root = Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": slave.modelName, "guid": guid, "description": description,
        **{k: v for k, v in info.items() if v}, "generationTool": "railcosim (pythonfmu 0.7.0 runtime)",
        "variableNamingConvention": "structured", "numberOfEventIndicators": "0"})
    SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false"})

    used_units = sorted({u for u in units.values() if u})
    if used_units:
        unit_defs = SubElement(root, "UnitDefinitions")
        for unit in used_units:
            exponents, factor = base_unit(unit)
            attrs = {b: str(exponents[b]) for b in BASE_UNITS if b in exponents}
            if factor != 1.0:
                attrs["factor"] = repr(factor)
            SubElement(SubElement(unit_defs, "Unit", {"name": unit}), "BaseUnit", attrs)
        type_defs = SubElement(root, "TypeDefinitions")
        for unit in used_units:
            attrs = {"unit": unit}
            if unit in QUANTITIES:
                attrs = {"quantity": QUANTITIES[unit], "unit": unit}
            SubElement(SubElement(type_defs, "SimpleType", {"name": type_name(unit)}), "Real", attrs)

    if experiment is not None:
        SubElement(root, "DefaultExperiment", {"startTime": _number(experiment.start_time),
                                               "stopTime": _number(experiment.stop_time),
                                               "stepSize": _number(experiment.step_size)})
    if input_interpolation_parameter is not None:
        tool = SubElement(SubElement(root, "VendorAnnotations"), "Tool", {"name": "railcosim"})
        SubElement(tool, "InputInterpolation", {"parameter": input_interpolation_parameter, "endOfStep": "linear",
                                                "standard": "hold"})

    model_vars = SubElement(root, "ModelVariables")
    index = {var.name: k + 1 for k, var in enumerate(variables)}  # 1-based, document order
    for var in variables:
        kind = type(var).__name__
        causality = var.causality.name
        attrs = {"name": var.name, "valueReference": str(var.value_reference)}
        port = slave.ports.get(var.name)
        text = (port.description if port is not None else var.description) or ""
        if text:
            attrs["description"] = text
        attrs["causality"] = causality
        attrs["variability"] = var.variability.name
        if causality == "output":
            attrs["initial"] = "calculated"
        scalar = SubElement(model_vars, "ScalarVariable", attrs)
        type_attrs = {}
        if kind == "Real" and units.get(var.name):
            type_attrs["declaredType"] = type_name(units[var.name])
            type_attrs["unit"] = units[var.name]
        if kind == "Real" and port is not None and port.nominal is not None:
            type_attrs["nominal"] = _number(port.nominal)
        spec = specs.get(var.name)
        if kind in ("Real", "Integer") and spec is not None:  # FMI bounds are closed: an open one is written
            for attr, bound in (("min", spec.low), ("max", spec.high)):  # as its closure (still a true limit)
                if bound is not None:
                    type_attrs[attr] = _xml_value(var, bound)
        if causality != "output":
            type_attrs["start"] = _xml_value(var, var.getter() if port is None else port.start)
        SubElement(scalar, kind, type_attrs)

    structure = SubElement(root, "ModelStructure")
    outputs = [v for v in variables if v.causality.name == "output"]
    parameters = [index[v.name] for v in variables if v.causality.name == "parameter"]
    if outputs:
        out_node = SubElement(structure, "Outputs")
        init_node = SubElement(structure, "InitialUnknowns")
        for var in outputs:
            port = slave.ports[var.name]
            step = sorted(index[n] for n in port.step_dependencies)
            SubElement(out_node, "Unknown", _dependencies(index[var.name], step))
        for var in outputs:  # InitialUnknowns must be ordered by index, as Outputs are here
            port = slave.ports[var.name]
            initial = sorted({index[n] for n in port.initial_dependencies} | set(parameters))
            SubElement(init_node, "Unknown", _dependencies(index[var.name], initial))
    indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="unicode").encode() + b"\n"


def _dependencies(index: int, known: list[int]) -> dict[str, str]:
    return {"index": str(index), "dependencies": " ".join(map(str, known)),
            "dependenciesKind": " ".join(["dependent"] * len(known))}
