"""SSP 1.0 (System Structure and Parameterization, Modelica Association 2019) in and out.

``export_ssp(scenario, out)`` writes a scenario as an SSP archive: SystemStructure.ssd (one System
of FMU Components with typed Connectors, explicit Connections, ParameterBindings, Units,
DefaultExperiment), one .ssv parameter set per component, and under resources/ the FMUs and the
files named by file parameters (names ending in ``file``). Settings that SSP 1.0 has no place for
(the step, [coupling], [log] without its path) go into an ``org.railcosim.scenario`` annotation
holding the scenario's own TOML. ``open_ssp(path)`` unpacks an SSP, ours or another tool's, into a
temporary folder for the duration of a ``with`` block and yields a Scenario that the master runs
unchanged; the scenario overrides of the command line apply as for TOML. What is read and what is
refused: docs/interface.md, section "SSP 1.0".
"""
from __future__ import annotations

import copy
import functools
import math
import os
import shutil
import tempfile
import tomllib
import urllib.parse
import warnings
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, fields
from pathlib import Path, PurePosixPath

from lxml import etree

from orchestrator.errors import InputWarning, ScenarioError
from orchestrator.scenario import (
    CONNECTION_KEYS,
    NS_PER_S,
    Scenario,
    apply_overrides,
    parse_scenario,
)

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
ANNOTATION_TYPE = "org.railcosim.scenario"
ANNOTATION_NS = "urn:org.railcosim:ssp:scenario:1"
CONNECTOR_KINDS = ("input", "output", "parameter", "calculatedParameter")
TRANSFORMATIONS = ("LinearTransformation", "BooleanMappingTransformation", "IntegerMappingTransformation",
                   "EnumerationMappingTransformation")
BASE_UNIT_KEYS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset")
CONNECTION_SETTINGS = CONNECTION_KEYS - {"from", "to"}  # what a Connection's annotation may set
FIXED_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # archives are byte-identical for identical content


@dataclass
class ExportSummary:
    path: Path
    components: int
    connections: int
    parameters: int
    files: int


# ------------------------------------------------------------------ shared helpers

def _q(prefix: str, local: str) -> str:
    return f"{{{NS[prefix]}}}{local}"


@functools.cache
def _schema(name: str) -> etree.XMLSchema:
    """One of the normative SSP 1.0 XML schemas, as shipped by fmpy (fmpy/ssp/schema)."""
    import fmpy.ssp

    return etree.XMLSchema(etree.parse(str(Path(fmpy.ssp.__file__).parent / "schema" / name)))


def _model_description(path: Path):
    import fmpy

    return fmpy.read_model_description(str(path), validate=False)


def _unit_of(md, var) -> tuple[str | None, tuple | None]:
    """(unit name, base-unit definition) of an FMU variable; (None, None) if it has none."""
    name = var.unit or (var.declaredType.unit if var.declaredType is not None else None)
    unit = next((u for u in md.unitDefinitions if u.name == name), None)
    base = unit.baseUnit if unit is not None else None
    return name, (tuple(float(getattr(base, k)) for k in BASE_UNIT_KEYS) if base is not None else None)


def _same_unit(a: tuple, b: tuple) -> bool:
    """True unless both units are known and differ in name and definition (SSP would then convert)."""
    return a[0] is None or b[0] is None or a[0] == b[0] or (a[1] is not None and a[1] == b[1])


def _xs_double(value: float) -> str:
    value = float(value)
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "INF" if value > 0 else "-INF"
    return repr(value)


def _enumeration_items(var) -> dict[str, int]:
    items = var.declaredType.items if var.declaredType is not None else []
    return {item.name: int(item.value) for item in items}


# ------------------------------------------------------------------ export

def _add_file(files: dict[str, bytes], filename: str, content: bytes) -> str:
    """Store a file under resources/ (one copy of identical files, a new name for a clash); its archive name."""
    stem, suffix = os.path.splitext(filename)
    name, k = f"resources/{filename}", 2
    while name in files and files[name] != content:
        name, k = f"resources/{stem}_{k}{suffix}", k + 1
    files[name] = content
    return name


def _uri(name: str) -> str:
    return urllib.parse.quote(name, safe="/")


def _xml(root) -> bytes:
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _ssv_value(var, value) -> str:
    """A parameter value as the .ssv writes it: xs:double, xs:int, xs:boolean, an enumeration item name, text."""
    if var.type == "Real":
        return _xs_double(value)
    if var.type == "Integer":
        return str(int(value))
    if var.type == "Boolean":
        return "true" if value else "false"
    if var.type == "Enumeration":
        names = {v: k for k, v in _enumeration_items(var).items()}
        if int(value) not in names:
            raise ValueError(f"{value!r} is not a value of the enumeration {var.declaredType.name}: "
                             + ", ".join(f"{k} = {v}" for v, k in names.items()))
        return names[int(value)]
    return str(value)


def _settings(scenario: Scenario) -> dict:
    """The scenario annotation: the step, every coupling setting and the log settings but the path."""
    def table(config, skip=()):
        return {f.name: getattr(config, f.name) for f in fields(config)
                if f.name not in skip and getattr(config, f.name) is not None}

    return {"simulation": {"step": scenario.step_ns / NS_PER_S}, "coupling": table(scenario.coupling),
            "log": table(scenario.log, skip=("path",))}


def _annotate(node, element: str, settings: dict) -> None:
    """Add the railcosim annotation to an SSD element: a railcosim:<element> holding ``settings`` as TOML."""
    import tomli_w

    annotation = etree.SubElement(etree.SubElement(node, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                                  type=ANNOTATION_TYPE)
    body = etree.SubElement(annotation, f"{{{ANNOTATION_NS}}}{element}", nsmap={"railcosim": ANNOTATION_NS})
    body.text = "\n" + tomli_w.dumps(settings)


class _SspWriter:
    """Builds SystemStructure.ssd and the archive's other files for one scenario."""

    def __init__(self, scenario: Scenario, paths: dict[str, Path], mds: dict, wiring):
        from importlib import metadata

        self.scenario, self.paths, self.mds, self.wiring = scenario, paths, mds, wiring
        self.connections = wiring.connections
        self.files: dict[str, bytes] = {}  # archive name -> content, resources only
        self.units: dict[str, tuple] = {}
        self.enumerations: dict[str, dict[str, int]] = {}
        self.root = etree.Element(_q("ssd", "SystemStructureDescription"), nsmap={"ssd": NS["ssd"], "ssc": NS["ssc"]},
                                  version="1.0", name=scenario.name,
                                  generationTool=f"railcosim {metadata.version('railcosim')}")

    def write(self) -> dict[str, bytes]:
        """Every file of the archive, SystemStructure.ssd first."""
        system = etree.SubElement(self.root, _q("ssd", "System"), name=self.scenario.name)
        elements = etree.SubElement(system, _q("ssd", "Elements"))
        for name in self.scenario.fmus:
            self.component(elements, name)
        if self.connections:
            node = etree.SubElement(system, _q("ssd", "Connections"))
            tolerances = self.wiring.tolerance or {}
            for src, output, dst, inp in self.connections:
                connection = etree.SubElement(node, _q("ssd", "Connection"), startElement=src, startConnector=output,
                                              endElement=dst, endConnector=inp)
                tolerance = tolerances.get(self.wiring.offsets[src] + self.wiring.outputs[src].index(output))
                if tolerance is not None:
                    _annotate(connection, "Connection", {"tolerance": tolerance})
        self.declarations()
        self.experiment()
        return {SSD_NAME: _xml(self.root), **self.files}

    def component(self, elements, name: str) -> None:
        """A Component: the FMU under resources/, its connectors, and a binding to its parameter set."""
        entry, md, path = self.scenario.fmus[name], self.mds[name], self.paths[name]
        source = _add_file(self.files, path.name, path.read_bytes())
        component = etree.SubElement(elements, _q("ssd", "Component"), name=name, type=FMU_TYPE, source=_uri(source),
                                     implementation="CoSimulation")
        connected = {inp for _, _, dst, inp in self.connections if dst == name}
        ports = [v for v in md.modelVariables if v.causality == "output" or (v.causality == "input" and v.name in connected)
                 or (v.causality == "parameter" and v.name in entry.parameters)]
        if ports:
            connectors = etree.SubElement(component, _q("ssd", "Connectors"))
            for var in ports:
                connector = etree.SubElement(connectors, _q("ssd", "Connector"), name=var.name, kind=var.causality)
                if var.description:
                    connector.set("description", var.description)
                self.connector_type(connector, md, var)
        if entry.parameters:
            ssv = self.parameter_set(name, {v.name: v for v in md.modelVariables})
            binding = etree.SubElement(etree.SubElement(component, _q("ssd", "ParameterBindings")),
                                       _q("ssd", "ParameterBinding"), type=PARAMETER_SET_TYPE)
            binding.set("source", _uri(_add_file(self.files, f"{name}.ssv", ssv)))

    def connector_type(self, connector, md, var) -> None:
        """The ssc type element of a connector; its unit and enumeration are declared once in the SSD."""
        typed = etree.SubElement(connector, _q("ssc", var.type))
        if var.type == "Real":
            unit, definition = _unit_of(md, var)
            if unit is not None and definition is not None:
                if self.units.setdefault(unit, definition) != definition:
                    raise ScenarioError([f"{self.scenario.file}: two FMUs define the unit '{unit}' differently: "
                                         + f"{self.units[unit]} and {definition}"])
                typed.set("unit", unit)
        elif var.type == "Enumeration" and var.declaredType is not None:
            typed.set("name", var.declaredType.name)
            self.enumerations.setdefault(var.declaredType.name, _enumeration_items(var))

    def parameter_set(self, instance: str, variables: dict) -> bytes:
        """The .ssv of one component; file parameters are packed under resources/ and name their archive path."""
        root = etree.Element(_q("ssv", "ParameterSet"), nsmap={"ssv": NS["ssv"]}, version="1.0", name=instance)
        parameters = etree.SubElement(root, _q("ssv", "Parameters"))
        for pname, value in self.scenario.fmus[instance].parameters.items():
            var = variables[pname]
            try:
                if var.type == "String" and pname.endswith("file") and value:
                    value = _add_file(self.files, Path(value).name, Path(value).read_bytes())
                text = _ssv_value(var, value)
            except (OSError, ValueError) as exc:
                raise ScenarioError([f"{self.scenario.file}: fmus.{instance}.parameters.{pname}: {exc}"]) from None
            typed = etree.SubElement(etree.SubElement(parameters, _q("ssv", "Parameter"), name=pname),
                                     _q("ssv", var.type), value=text)
            if var.type == "Enumeration":
                typed.set("name", var.declaredType.name)
        return _xml(root)

    def declarations(self) -> None:
        """The Enumerations and Units that connectors reference."""
        if self.enumerations:
            node = etree.SubElement(self.root, _q("ssd", "Enumerations"))
            for enum_name, items in self.enumerations.items():
                enum = etree.SubElement(node, _q("ssc", "Enumeration"), name=enum_name)
                for item, value in items.items():
                    etree.SubElement(enum, _q("ssc", "Item"), name=item, value=str(value))
        if self.units:
            node = etree.SubElement(self.root, _q("ssd", "Units"))
            for unit, definition in self.units.items():
                base = dict(zip(BASE_UNIT_KEYS, definition))
                attrs = {k: str(int(base[k])) for k in BASE_UNIT_KEYS[:8] if base[k]}
                attrs |= {k: _xs_double(base[k]) for k, default in (("factor", 1.0), ("offset", 0.0))
                          if base[k] != default}
                etree.SubElement(etree.SubElement(node, _q("ssc", "Unit"), name=unit), _q("ssc", "BaseUnit"), **attrs)

    def experiment(self) -> None:
        """DefaultExperiment with the start and stop times and the railcosim annotation."""
        s = self.scenario
        experiment = etree.SubElement(self.root, _q("ssd", "DefaultExperiment"),
                                      startTime=_xs_double(s.start_ns / NS_PER_S), stopTime=_xs_double(s.stop_ns / NS_PER_S))
        _annotate(experiment, "Scenario", _settings(s))


def export_ssp(scenario: Scenario, out: str | Path) -> ExportSummary:
    """Write ``scenario`` as an SSP 1.0 archive at ``out`` (a .ssp file, replaced only once complete)."""
    from orchestrator.execution import check_against_fmus, resolve_fmu_paths

    out = Path(out)
    if out.suffix.lower() != ".ssp":
        raise ScenarioError([f"{out}: an SSP archive's file name must end in .ssp"])
    paths = resolve_fmu_paths(scenario)
    mds = {name: _model_description(path) for name, path in paths.items()}
    wiring = check_against_fmus(scenario, mds)  # every connection, and every parameter name and value
    files = _SspWriter(scenario, paths, mds, wiring).write()
    _write_archive(out, files)
    return ExportSummary(out, len(scenario.fmus), len(wiring.connections),
                         sum(len(e.parameters) for e in scenario.fmus.values()),
                         sum(1 for f in files if f != SSD_NAME and not f.endswith((".fmu", ".ssv"))))


def _write_archive(out: Path, files: dict[str, bytes]) -> None:
    """Zip ``files`` (archive name -> content) next to ``out``, then move it into place."""
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w") as zf:
            for name, content in files.items():
                info = zipfile.ZipInfo(name, date_time=FIXED_ZIP_TIME)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                zf.writestr(info, content)
        os.replace(tmp, out)
    finally:
        Path(tmp).unlink(missing_ok=True)


# ------------------------------------------------------------------ import

def extract_archive(archive: Path, folder: Path) -> None:
    """Unpack the zip ``archive`` into ``folder``; refuses entries that would land outside it."""
    try:
        with zipfile.ZipFile(archive) as zf:
            for name in zf.namelist():
                parts = PurePosixPath(name.replace("\\", "/")).parts
                if name.startswith(("/", "\\")) or ".." in parts or (parts and ":" in parts[0]):
                    raise ScenarioError([f"{archive}: archive entry {name!r} is an absolute path or "
                                         + "leaves the archive ('..'); refused"])
            zf.extractall(folder)
    except (zipfile.BadZipFile, OSError) as exc:
        raise ScenarioError([f"{archive}: not a readable SSP archive (zip): {exc}"]) from None


@contextmanager
def open_ssp(path: str | Path, overrides: list[str] = (), track: str | None = None, stop_time: float | None = None,
             out: str | Path | None = None) -> Iterator[Scenario]:
    """The Scenario of an SSP archive, unpacked in a temporary folder that is removed when the block exits.

    Precedence: the command-line overrides, then the railcosim annotation, then the SSP (the smallest
    FMU DefaultExperiment stepSize for the step). Relative paths in overrides are relative to the
    working directory, as they are for a TOML scenario.
    """
    archive = Path(path)
    if not archive.is_file():
        raise ScenarioError([f"{archive}: SSP archive not found"])
    folder = Path(tempfile.mkdtemp(prefix="railcosim-ssp-")).resolve()
    try:
        extract_archive(archive, folder)
        data, text = _SspReader(archive, folder).read()
        origins = apply_overrides(data, archive, overrides, track, stop_time, out)
        if "step" not in data.get("simulation", {}):
            raise ScenarioError([f"{archive}: no step size: SSP 1.0 has none, the SSP has no {ANNOTATION_TYPE} "
                                 + "annotation and no FMU gives a DefaultExperiment stepSize; pass "
                                 + "--set simulation.step=SECONDS"])
        scenario = parse_scenario(data, archive, text, origins)
        for entry in scenario.fmus.values():
            if entry.path is not None and entry.path.is_relative_to(folder):
                entry.source = entry.path.relative_to(folder).as_posix()  # as the SSD names it
        yield scenario
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _child(node, prefix: str):
    """The first child element of ``node`` in namespace ``prefix`` (an ssc or ssv type element), or None."""
    return next(node.iterchildren(f"{{{NS[prefix]}}}*"), None)


def _annotation_key_allowed(section: str, key: str) -> bool:
    return section == "coupling" or (section == "simulation" and key == "step") or (section == "log" and key != "path")


@dataclass
class _Component:
    element: object
    source: Path
    md: object
    variables: dict
    declared: set[str] = field(default_factory=set)  # every connector name the SSD declares
    connectors: dict[str, str] = field(default_factory=dict)  # the valid ones: name -> kind
    parameters: dict = field(default_factory=dict)


def _undeclared_inputs(component: _Component) -> list[str]:
    """FMU inputs the SSD declares no connector for: outside the system, so they keep their start values
    (an input connector that is declared but not connected is still refused, as in a TOML scenario)."""
    return [n for n, v in component.variables.items() if v.causality == "input" and n not in component.declared]


class _SspReader:
    """SystemStructure.ssd and its parameter sets -> scenario data (the TOML structure); all problems at once."""

    def __init__(self, archive: Path, folder: Path):
        self.archive, self.folder = archive, folder
        self.problems: list[str] = []
        self.ssd_units: dict[str, tuple] = {}

    def where(self, file: str, node, what: str = "") -> str:
        line = f":{node.sourceline}" if node is not None and node.sourceline else ""
        return f"{self.archive}: {file}{line}: {what + ': ' if what else ''}"

    def inner(self, path: Path) -> str:
        return path.relative_to(self.folder).as_posix()

    def parse(self, name: str, schema: str):
        """The root of XML file ``name`` in the archive, checked against an SSP 1.0 schema (raises at once)."""
        file = self.folder / name
        if not file.is_file():
            raise ScenarioError([f"{self.archive}: no {name} in the archive (an SSP has it at its root)"])
        parser = etree.XMLParser(resolve_entities=False, no_network=True)
        try:
            tree = etree.parse(str(file), parser)
        except etree.XMLSyntaxError as exc:
            raise ScenarioError([f"{self.archive}: {name}: not well-formed XML: {exc}"]) from None
        self.validate(tree, name, schema)
        return tree.getroot()

    def validate(self, tree, name: str, schema: str) -> None:
        """Raise, listing the schema's complaints, unless ``tree`` (from file ``name``) is valid SSP 1.0."""
        validator = _schema(schema)
        if validator.validate(tree):
            return
        raise ScenarioError([f"{self.archive}: {name}:{e.line}: not valid SSP 1.0 ({schema}): {e.message}"
                             for e in list(validator.error_log)[:20]])

    def archive_path(self, uri: str, node, what: str) -> Path | None:
        """The file a relative URI in the SSD names inside the archive, or None with a problem."""
        parts = urllib.parse.urlsplit(uri)
        if parts.scheme or parts.netloc or parts.fragment or not parts.path:
            self.problems.append(self.where(SSD_NAME, node, what) + f"{uri!r}: only relative URIs of files inside "
                                 "the archive are supported")
            return None
        path = (self.folder / urllib.parse.unquote(parts.path)).resolve()
        if not path.is_relative_to(self.folder) or not path.is_file():
            self.problems.append(self.where(SSD_NAME, node, what) + f"{uri!r} is not in the archive")
            return None
        return path

    def read(self) -> tuple[dict, str]:
        root = self.parse(SSD_NAME, "SystemStructureDescription.xsd")
        text = (self.folder / SSD_NAME).read_text(encoding="utf-8", errors="replace")
        self.ssd_units = self.units(root.find("ssd:Units", NS))
        system = root.find("ssd:System", NS)
        for tag, what in (("ssd:Elements/ssd:System", "nested systems"),
                          ("ssd:Elements/ssd:SignalDictionaryReference", "signal dictionary references"),
                          ("ssd:SignalDictionaries", "signal dictionaries")):
            for node in system.findall(tag, NS):
                self.problems.append(self.where(SSD_NAME, node, etree.QName(node).localname) +
                                     f"{what} are not supported (railcosim reads one flat system of FMU components)")
        declared: set[str] = set()
        components: dict[str, _Component] = {}
        for node in system.findall("ssd:Elements/ssd:Component", NS):
            name = node.get("name")
            what = f"Component '{name}'"
            if name in declared:
                self.problems.append(self.where(SSD_NAME, node, what) + "a second element of that name")
            elif "." in name:
                self.problems.append(self.where(SSD_NAME, node, what) + "element names with '.' are not supported "
                                     "(railcosim names variables instance.variable)")
            elif (component := self.component(node, what)) is not None:
                components[name] = component
            declared.add(name)
        if not declared:
            self.problems.append(self.where(SSD_NAME, system, "System") + "no FMU components")
        for name, component in components.items():
            self.bindings(component.element, f"Component '{name}'", {"": component})
        self.bindings(system, f"System '{system.get('name')}'", components)
        data = {"simulation": self.experiment(root, components),
                "fmus": {name: {"fmu": str(c.source), "parameters": c.parameters,
                                "unconnected_inputs": _undeclared_inputs(c)} for name, c in components.items()},
                "connections": self.connections(system, declared, components)}
        self.scenario_settings(root, data)
        if self.problems:
            raise ScenarioError(self.problems)
        return data, text

    def units(self, node) -> dict[str, tuple]:
        units = {}
        for unit in (node.findall("ssc:Unit", NS) if node is not None else []):
            base = unit.find("ssc:BaseUnit", NS)
            defaults = {"factor": "1", "offset": "0"}
            units[unit.get("name")] = tuple(float(base.get(k, defaults.get(k, "0"))) for k in BASE_UNIT_KEYS)
        return units

    def component(self, node, what: str) -> _Component | None:
        kind = node.get("type", FMU_TYPE)
        if kind != FMU_TYPE:
            self.problems.append(self.where(SSD_NAME, node, what) + f"type {kind!r} is not supported (only FMUs, {FMU_TYPE})")
            return None
        if node.get("implementation", "any") == "ModelExchange":
            self.problems.append(self.where(SSD_NAME, node, what) + "implementation 'ModelExchange' is not supported "
                                 "(railcosim runs co-simulation FMUs)")
            return None
        path = self.archive_path(node.get("source"), node, f"{what}: source")
        if path is None:
            return None
        try:
            md = _model_description(path)
        except Exception as exc:  # noqa: BLE001  fmpy raises many kinds for a broken FMU
            self.problems.append(self.where(SSD_NAME, node, what) + f"{self.inner(path)} is not a readable FMU: {exc}")
            return None
        if md.fmiVersion != "2.0" or md.coSimulation is None:
            self.problems.append(self.where(SSD_NAME, node, what) + f"{self.inner(path)} is not an FMI 2.0 "
                                 f"co-simulation FMU (FMI {md.fmiVersion})")
            return None
        component = _Component(node, path, md, {v.name: v for v in md.modelVariables})
        for c in node.findall("ssd:Connectors/ssd:Connector", NS):
            self.connector(component, c, f"{what} Connector '{c.get('name')}'")
        return component

    def connector(self, component: _Component, node, what: str) -> None:
        name, kind = node.get("name"), node.get("kind")
        var = component.variables.get(name)
        typed = _child(node, "ssc")
        problem = None
        if name in component.declared:
            problem = "a second connector of that name"
        elif var is None:
            problem = f"the FMU {self.inner(component.source)} has no variable '{name}'"
        elif kind not in CONNECTOR_KINDS or kind != var.causality:
            problem = f"kind '{kind}' does not match the FMU variable's causality '{var.causality}'"
        elif typed is not None and etree.QName(typed).localname != var.type:
            problem = f"type {etree.QName(typed).localname} differs from the FMU variable's type {var.type}"
        elif typed is not None and typed.get("unit") is not None:
            problem = self.unit_problem((typed.get("unit"), self.ssd_units.get(typed.get("unit"))), component, var)
        component.declared.add(name)
        if problem:
            self.problems.append(self.where(SSD_NAME, node, what) + problem)
        else:
            component.connectors[name] = kind

    @staticmethod
    def unit_problem(unit: tuple, component: _Component, var) -> str | None:
        fmu_unit = _unit_of(component.md, var)
        if _same_unit(unit, fmu_unit):
            return None
        return f"unit '{unit[0]}' differs from the FMU variable's unit '{fmu_unit[0]}' (unit conversion is not supported)"

    def bindings(self, node, what: str, targets: dict[str, _Component]) -> None:
        """Apply the ParameterBindings of a component (targets {'': it}) or of the system (targets by name)."""
        for binding in node.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            here = self.where(SSD_NAME, binding, f"{what} ParameterBinding")
            if binding.get("type", PARAMETER_SET_TYPE) != PARAMETER_SET_TYPE:
                self.problems.append(here + f"type {binding.get('type')!r} is not supported ({PARAMETER_SET_TYPE} only)")
            elif binding.find("ssd:ParameterMapping", NS) is not None:
                self.problems.append(here + "parameter mappings are not supported")
            elif binding.get("sourceBase", "SSD") != "SSD":
                self.problems.append(here + "sourceBase 'component' is not supported (sources relative to the SSD only)")
            elif binding.get("source") is not None:
                path = self.archive_path(binding.get("source"), binding, f"{what} ParameterBinding source")
                if path is not None:
                    file = self.inner(path)
                    self.parameter_set(self.parse(file, "SystemStructureParameterValues.xsd"), file,
                                       binding.get("prefix", ""), targets)
            elif (inline := binding.find("ssd:ParameterValues/ssv:ParameterSet", NS)) is not None:
                self.validate(etree.ElementTree(copy.deepcopy(inline)), SSD_NAME, "SystemStructureParameterValues.xsd")
                self.parameter_set(inline, SSD_NAME, binding.get("prefix", ""), targets)

    def parameter_set(self, root, file: str, prefix: str, targets: dict[str, _Component]) -> None:
        units = self.units(root.find("ssv:Units", NS))
        seen = set()
        for p in root.findall("ssv:Parameters/ssv:Parameter", NS):
            here = self.where(file, p, f"Parameter '{p.get('name')}'")
            name = prefix + p.get("name")
            if name in seen:
                self.problems.append(here + "a second parameter of that name")
                continue
            seen.add(name)
            element, var_name = ("", name) if "" in targets else name.partition(".")[::2]
            component = targets.get(element)
            var = component.variables.get(var_name) if component is not None else None
            if var is None:
                warnings.warn(f"{here}matches no FMU variable; ignored, as SSP 1.0 specifies", InputWarning, stacklevel=2)
                continue
            value = self.parameter_value(_child(p, "ssv"), var, component, units, here)
            if value is not None:
                component.parameters[var_name] = value

    def parameter_value(self, typed, var, component: _Component, units: dict, here: str):
        """The Python value of a typed ssv parameter for FMU variable ``var``, or None with a problem."""
        type_name, text = etree.QName(typed).localname, typed.get("value")
        problem = None
        if var.causality != "parameter":
            problem = f"sets '{var.name}' of causality {var.causality}; railcosim sets parameters only"
        elif type_name != var.type:
            problem = f"type {type_name} differs from the FMU variable's type {var.type}"
        elif type_name == "Real" and typed.get("unit") is not None:
            problem = self.unit_problem((typed.get("unit"), units.get(typed.get("unit"))), component, var)
        elif type_name == "Enumeration" and text not in _enumeration_items(var):
            problem = f"{text!r} is not an item of {var.name}'s enumeration: {', '.join(_enumeration_items(var))}"
        elif type_name == "String" and var.name.endswith("file") and text and not Path(text).is_absolute():
            path = (self.folder / text).resolve()  # a file parameter: relative to the SSD, as an SSP's sources
            if not path.is_relative_to(self.folder) or not path.is_file():
                problem = f"names the file {text!r}, which is not in the archive"
            text = str(path)
        if problem:
            self.problems.append(here + problem)
            return None
        convert = {"Real": float, "Integer": int, "Boolean": lambda t: t.strip() in ("true", "1"),
                   "Enumeration": _enumeration_items(var).get}
        return convert.get(type_name, str)(text)

    def connections(self, system, declared: set[str], components: dict[str, _Component]) -> list[dict]:
        """Component-to-component connections as scenario connections, source (the output) first."""
        system_connectors = {c.get("name"): c.get("kind") for c in system.findall("ssd:Connectors/ssd:Connector", NS)}
        out = []
        for node in system.findall("ssd:Connections/ssd:Connection", NS):
            ends = [(node.get(f"{side}Element"), node.get(f"{side}Connector")) for side in ("start", "end")]
            here = self.where(SSD_NAME, node, "Connection " + " -> ".join(f"{e}.{c}" if e else c for e, c in ends))
            kinds = []
            for element, connector in ends:
                if element is None:
                    kind = system_connectors.get(connector)
                    problem = None if kind else f"the system has no connector '{connector}'"
                elif element not in declared:
                    kind, problem = None, f"no element '{element}' in the system"
                else:  # an element or connector that failed its own check is reported there
                    component = components.get(element)
                    kind = component.connectors.get(connector) if component is not None else None
                    declares = component is None or connector in component.declared
                    problem = None if declares else f"component '{element}' declares no connector '{connector}'"
                kinds.append(kind)
                if problem:
                    self.problems.append(here + problem)
            if None in kinds:
                continue
            if any(node.find(f"ssc:{t}", NS) is not None for t in TRANSFORMATIONS):
                self.problems.append(here + "connection transformations are not supported")
                continue
            on_system = [element is None for element, _ in ends]
            if any(on_system):
                if not all(on_system) and kinds == ["output", "output"]:
                    continue  # a component output exposed on the system: it is logged anyway
                self.problems.append(here + "connections to the system's own connectors are supported only from a "
                                     "component output to a system output (railcosim runs closed systems)")
                continue
            if sorted(kinds) != ["input", "output"]:
                self.problems.append(here + f"connects kind {kinds[0]} to kind {kinds[1]}; railcosim connects an "
                                     "output to an input (no parameter connections)")
                continue
            (src, src_con), (dst, dst_con) = ends if kinds[0] == "output" else ends[::-1]
            src_unit = _unit_of(components[src].md, components[src].variables[src_con])
            dst_unit = _unit_of(components[dst].md, components[dst].variables[dst_con])
            if node.get("suppressUnitConversion", "false") not in ("true", "1") and not _same_unit(src_unit, dst_unit):
                self.problems.append(here + f"units differ ({src_unit[0]} -> {dst_unit[0]}) and unit conversion is "
                                     "not supported (suppressUnitConversion=\"true\" if the values agree)")
                continue
            settings = self.annotation(node, "Connection", "Connection")
            if set(settings) - CONNECTION_SETTINGS:
                self.problems.append(here + f"annotation keys {', '.join(sorted(set(settings) - CONNECTION_SETTINGS))}: "
                                     f"a connection's annotation holds only {', '.join(sorted(CONNECTION_SETTINGS))}")
            out.append({"from": f"{src}.{src_con}", "to": f"{dst}.{dst_con}", **settings})
        return out

    def experiment(self, root, components: dict[str, _Component]) -> dict:
        """[simulation] from the DefaultExperiment; the step from the FMUs' DefaultExperiment (the smallest)."""
        simulation = {}
        node = root.find("ssd:DefaultExperiment", NS)
        for key, attr in (("start_time", "startTime"), ("stop_time", "stopTime")):
            if node is not None and node.get(attr) is not None:
                simulation[key] = float(node.get(attr))
        steps = [float(c.md.defaultExperiment.stepSize) for c in components.values()
                 if c.md.defaultExperiment is not None and c.md.defaultExperiment.stepSize is not None]
        if steps:
            simulation["step"] = min(steps)
        return simulation

    def annotation(self, node, element: str, here: str) -> dict:
        """The TOML of the railcosim annotation on ``node`` (a railcosim:<element>), {} if it has none."""
        settings: dict = {}
        for annotation in node.findall(f"ssd:Annotations/ssc:Annotation[@type='{ANNOTATION_TYPE}']", NS):
            body = annotation.find(f"{{{ANNOTATION_NS}}}{element}")
            where = self.where(SSD_NAME, annotation, f"{here} Annotation {ANNOTATION_TYPE}")
            if body is None:
                self.problems.append(where + f"expected a {element} element of namespace {ANNOTATION_NS}")
                continue
            try:
                settings |= tomllib.loads(body.text or "")
            except tomllib.TOMLDecodeError as exc:
                self.problems.append(where + f"not valid TOML: {exc}")
        return settings

    def scenario_settings(self, root, data: dict) -> None:
        """Merge the annotation on DefaultExperiment (simulation.step, [coupling], [log] but path) into ``data``."""
        node = root.find("ssd:DefaultExperiment", NS)
        settings = self.annotation(node, "Scenario", "DefaultExperiment") if node is not None else {}
        for section, table in settings.items():
            keys = sorted(table) if isinstance(table, dict) else []
            if not keys or not all(_annotation_key_allowed(section, k) for k in keys):
                self.problems.append(self.where(SSD_NAME, node, f"DefaultExperiment Annotation {ANNOTATION_TYPE}")
                                     + f"[{section}] {', '.join(keys)}: the annotation holds only simulation.step, "
                                     "[coupling] and [log] without path")
                continue
            data.setdefault(section, {}).update(table)
