"""Build pipeline: package every railcosim FMU into fmus/build/<name>.fmu, byte-reproducibly.

An FMU holds, besides pythonfmu's runtime (its Python files and prebuilt binaries, renamed to the model
identifier; on Linux, when a C compiler is present, the host loader of fmus/host_loader.py in front of
pythonfmu's library, so that non-Python hosts can load it too):

* its adapter script as the slave module and the railcosim sources it imports (found by following its
  imports within ``fmus`` and ``contact_model``), both under a private package name
  ``railcosim_<name>_<digest>`` with their imports rewritten to it, so that the copy never shadows the
  installed packages nor collides with another FMU's copy (or another version of the same FMU) in the
  one interpreter pythonfmu runs them in;
* ``resources/railcosim_manifest.json``: the sha256 of every shipped source;
* ``modelDescription.xml`` written by fmus/model_description.py from the adapter's declarations, with a
  GUID that is a digest of the shipped files and that document;
* ``documentation/index.html``: what a host needs to run it.

The archive's entries are sorted, with fixed timestamps and permissions, so identical sources give
identical bytes. An FMU is stale when the digest of its sources, of pythonfmu's version and of this
build code (with the loader's source) and of the build environment the loader records (compiler,
python, libpython) differs from the one recorded at its last build.
"""
from __future__ import annotations

import ast
import contextlib
import dataclasses
import functools
import hashlib
import html
import importlib
import json
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path

from fmus.host_loader import (
    REAL_LIBRARY_SUFFIX,
    BuildEnvironment,
    build_environment,
    host_documentation,
    linux_binaries,
)

REPO_ROOT = Path(__file__).resolve().parent.parent
BUILD_DIR = Path(__file__).resolve().parent / "build"
SHIPPED_PACKAGES = ("fmus", "contact_model")
MANIFEST_NAME = "railcosim_manifest.json"
DEFAULT_SCENARIO = REPO_ROOT / "orchestrator" / "scenarios" / "default.toml"
BUILD_CODE = tuple(Path(__file__).with_name(f) for f in ("build.py", "model_description.py", "host_loader.py",
                                                          "host_loader.c"))
GUID_PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"
ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # the earliest a zip entry can carry: no build time in the archive


STRUCTURE_KEYS = ("wheels",)  # the structural (build-time) parameters a built-in FMU can take


@dataclass(frozen=True)
class FmuSpec:
    """A buildable FMU: its name, role, adapter script and structural parameters (sorted (key, value) pairs; none:
    the adapter's defaults). The .fmu file stem is the name with the structure, e.g. lumped_modal_8wheels."""

    name: str
    role: str  # vehicle | track | wheel_rail
    script: Path
    summary: str
    structure: tuple[tuple[str, int], ...] = ()

    @property
    def stem(self) -> str:
        return self.name + "".join(f"_{value}{key}" for key, value in self.structure)


def discover_fmus() -> dict[str, FmuSpec]:
    """Every adapter fmus/<role>/<name>_fmu.py, read (not imported) for FMU_NAME, FMU_ROLE, FMU_SUMMARY."""
    specs: dict[str, FmuSpec] = {}
    for script in sorted((REPO_ROOT / "fmus").glob("*/*_fmu.py")):
        consts = {}
        for node in ast.parse(script.read_text(), str(script)).body:
            if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name) \
                    and node.targets[0].id in ("FMU_NAME", "FMU_ROLE", "FMU_SUMMARY") \
                    and isinstance(node.value, ast.Constant):
                consts[node.targets[0].id] = node.value.value
        if "FMU_NAME" in consts:
            name = consts["FMU_NAME"]
            if name in specs:
                raise RuntimeError(f"two FMU adapters declare FMU_NAME = {name!r}: {specs[name].script} and {script}")
            specs[name] = FmuSpec(name, consts.get("FMU_ROLE", script.parent.name), script, consts.get("FMU_SUMMARY", ""))
    return specs


FMU_SPECS: dict[str, FmuSpec] = discover_fmus()


def adapter_module(name: str):
    """The imported adapter module of a built-in FMU (its default_parameters and make_model)."""
    rel = FMU_SPECS[name].script.relative_to(REPO_ROOT).with_suffix("")
    return importlib.import_module(".".join(rel.parts))


def slave_class(module):
    """The adapter module's concrete RailcosimSlave class (the class pythonfmu builds the FMU from)."""
    import inspect

    from fmus.fmu_runtime import RailcosimSlave

    found = [c for _, c in inspect.getmembers(module, inspect.isclass)
             if issubclass(c, RailcosimSlave) and not inspect.isabstract(c) and c.__module__ == module.__name__]
    if len(found) != 1:
        raise RuntimeError(f"expected one concrete RailcosimSlave class in {module.__name__}, found {found}")
    return found[0]


def default_wheels(name: str) -> int:
    """The wheel count of the built-in FMU ``name`` built without a structure."""
    return slave_class(adapter_module(name)).default_wheels


def wheel_count(spec: FmuSpec) -> int:
    """The wheel count (ports wheel[1..N]) of an FMU built from ``spec``."""
    return dict(spec.structure).get("wheels", default_wheels(spec.name))


def wheel_count_problem(name: str, n_wheels: int) -> str | None:
    """Why the built-in FMU ``name`` cannot be built with ``n_wheels`` wheels (None if it can): the adapter
    module's own ``wheel_count_problem``, else wheels in pairs per wheelset (even, >= 2)."""
    module = adapter_module(name)
    if hasattr(module, "wheel_count_problem"):
        return module.wheel_count_problem(n_wheels)
    return None if n_wheels >= 2 and n_wheels % 2 == 0 else f"wheels come in pairs per wheelset: an even number >= 2, not {n_wheels}"


def structured(name: str, structure: dict) -> FmuSpec:
    """The spec of built-in FMU ``name`` with structural parameters ``structure`` (e.g. {"wheels": 8}); raises
    ValueError naming the key and what is expected. A value equal to the adapter's default gives the plain FMU."""
    spec = FMU_SPECS[name]
    problems = [f"unknown structural parameter {key!r}; known: {', '.join(STRUCTURE_KEYS)}"
                for key in structure if key not in STRUCTURE_KEYS]
    wheels = structure.get("wheels")
    if wheels is not None:
        if isinstance(wheels, bool) or not isinstance(wheels, int):
            problems.append(f"wheels must be a whole number, got {wheels!r}")
        elif (text := wheel_count_problem(name, wheels)) is not None:
            problems.append(f"wheels = {wheels}: {name}: {text}")
    if problems:
        raise ValueError("; ".join(problems))
    if wheels is None or wheels == default_wheels(name):
        return spec
    return dataclasses.replace(spec, structure=(("wheels", wheels),))


def _module_file(module: str) -> Path | None:
    """Source file of a railcosim module name, or None if it is not ours."""
    if module.split(".")[0] not in SHIPPED_PACKAGES:
        return None
    base = REPO_ROOT.joinpath(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"module {module} imported by an FMU has no source under {REPO_ROOT}")


def _imports(path: Path) -> tuple[ast.Import | ast.ImportFrom, ...]:
    """Every import statement of a source file, nested ones included (parsed once per file version)."""
    st = path.stat()
    return _parsed_imports(path, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=None)
def _parsed_imports(path: Path, mtime_ns: int, size: int) -> tuple[ast.Import | ast.ImportFrom, ...]:
    found, pending = [], list(ast.parse(path.read_text(), str(path)).body)
    while pending:  # statements only: an import is a statement, so expressions need no visit
        node = pending.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            found.append(node)
        for field in ("body", "orelse", "finalbody", "handlers", "cases"):
            pending.extend(getattr(node, field, ()))
    return tuple(sorted(found, key=lambda n: (n.lineno, n.col_offset)))


IMPORT_CACHE_NAME = "imported_names.json"  # in BUILD_DIR: sha256 of a source -> the names its imports may name
IMPORT_CACHE_ENTRIES = 1000  # source versions remembered (each a few hundred bytes)
_import_cache: dict[str, list[str]] | None = None


def _names_in(path: Path) -> list[str]:
    """The absolute module names that the imports of ``path`` may name (a name after ``from m import`` may be
    a module or an attribute), in statement order."""
    names = []
    for node in _imports(path):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif node.module and node.level == 0:
            names += [node.module] + [f"{node.module}.{a.name}" for a in node.names]
    return names


def imported_names(path: Path) -> list[str]:
    """_names_in(path), remembered across processes by the sha256 of the file's bytes (parsing the shipped
    sources is most of a staleness check: 0.1 s on every run)."""
    global _import_cache
    cache_file = BUILD_DIR / IMPORT_CACHE_NAME
    if _import_cache is None:
        try:
            _import_cache = json.loads(cache_file.read_text())
        except (OSError, ValueError):
            _import_cache = {}
    key = hashlib.sha256(path.read_bytes()).hexdigest()
    if not isinstance(_import_cache.get(key), list):
        _import_cache[key] = _names_in(path)
        for old in list(_import_cache)[:max(0, len(_import_cache) - IMPORT_CACHE_ENTRIES)]:  # oldest first
            del _import_cache[old]
        with contextlib.suppress(OSError):  # a cache that cannot be written is only slower
            BUILD_DIR.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile("w", dir=BUILD_DIR, suffix=".tmp", delete=False) as fh:
                json.dump(_import_cache, fh)
            Path(fh.name).replace(cache_file)
    return _import_cache[key]


def shipped_sources(script: Path) -> list[Path]:
    """Repository files the adapter ``script`` needs: transitive imports plus package __init__ files."""
    found: set[Path] = set()
    pending = [script]
    while pending:
        path = pending.pop()
        for name in imported_names(path):
            parts = name.split(".")
            for k in range(1, len(parts) + 1):
                try:
                    f = _module_file(".".join(parts[:k]))
                except FileNotFoundError:
                    if k < len(parts):
                        raise
                    f = None  # "from pkg.mod import name": name is an attribute, not a module
                if f is not None and f not in found:
                    found.add(f)
                    pending.append(f)
    found.discard(script)
    return sorted(found)


def third_party_imports(script: Path) -> list[str]:
    """Top-level packages outside railcosim and the standard library that the FMU's code imports."""
    roots: set[str] = set()
    for path in [script, *shipped_sources(script)]:
        for node in _imports(path):
            if isinstance(node, ast.Import):
                roots |= {a.name.split(".")[0] for a in node.names}
            elif node.module and node.level == 0:
                roots.add(node.module.split(".")[0])
    return sorted(r for r in roots if r not in SHIPPED_PACKAGES and r not in sys.stdlib_module_names
                  and r != "__future__")


def default_experiment():
    """Start, stop and step of the shipped default scenario (the FMUs' DefaultExperiment)."""
    from fmus.model_description import DefaultExperiment

    sim = tomllib.loads(DEFAULT_SCENARIO.read_text())["simulation"]
    return DefaultExperiment(float(sim.get("start_time", 0.0)), float(sim["stop_time"]), float(sim["step"]))


def source_digest(spec: FmuSpec) -> str:
    """sha256 over the adapter, its shipped sources, the build code, the default experiment, pythonfmu's version
    and the build environment."""
    import pythonfmu

    h = hashlib.sha256(f"pythonfmu {pythonfmu.__version__}\n{default_experiment()}\n{build_environment()}\n"
                       f"{spec.structure or ''}".encode())
    for f in [spec.script, *shipped_sources(spec.script), *BUILD_CODE]:
        h.update(str(f.relative_to(REPO_ROOT)).encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


def private_package(spec: FmuSpec, digest: str) -> str:
    """The package name the FMU's copy of the railcosim sources lives under."""
    return f"railcosim_{spec.stem}_{digest[:12]}"


def rewrite_imports(path: Path, package: str) -> str:
    """Source of ``path`` with every import of fmus/contact_model moved under ``package``.

    ``from fmus.x import y`` becomes ``from <package>.fmus.x import y``; ``import fmus.x`` would bind the
    name ``fmus`` and is refused (write ``from fmus import x`` or ``import fmus.x as name``)."""
    lines = path.read_text().splitlines(keepends=True)
    for node in _imports(path):
        if isinstance(node, ast.ImportFrom):
            modules = [node.module] if node.module and node.level == 0 else []
        else:
            modules = [a.name for a in node.names]
            if any(a.name.split(".")[0] in SHIPPED_PACKAGES and a.asname is None for a in node.names):
                raise RuntimeError(f"{path}:{node.lineno}: 'import {node.names[0].name}' in code shipped in an FMU: "
                                   "use 'from ... import ...' or an alias, so the private package rewrite keeps names")
        for module in modules:
            root = module.split(".")[0]
            if root not in SHIPPED_PACKAGES:
                continue
            row = node.lineno - 1
            keyword = "from" if isinstance(node, ast.ImportFrom) else "import"
            pattern = re.compile(rf"\b{keyword}(\s+){re.escape(module)}\b")
            lines[row], n = pattern.subn(rf"{keyword}\g<1>{package}.{module}", lines[row], count=1)
            if n != 1:
                raise RuntimeError(f"{path}:{node.lineno}: cannot rewrite the import of {module} (one line per import)")
    return "".join(lines)


def fmu_path(stem: str) -> Path:
    return BUILD_DIR / f"{stem}.fmu"


def _digest_path(stem: str) -> Path:
    return BUILD_DIR / f"{stem}.sha256"


def is_stale(spec: FmuSpec) -> bool:
    """True if the FMU is missing or was built from other sources."""
    digest_file = _digest_path(spec.stem)
    return not (fmu_path(spec.stem).is_file() and digest_file.is_file()
                and digest_file.read_text().strip() == source_digest(spec))


def _stage_sources(spec: FmuSpec, package: str, resources: Path) -> str:
    """Write the slave module, the private package and the manifest into ``resources``; the slave module name."""
    slave_module = f"{package}_slave"
    manifest = {}
    for f in shipped_sources(spec.script):
        rel = f.relative_to(REPO_ROOT)
        target = resources / package / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(rewrite_imports(f, package))
        manifest[rel.as_posix()] = hashlib.sha256(target.read_bytes()).hexdigest()
    (resources / package / "__init__.py").write_text(f'"""railcosim sources shipped in the FMU {spec.name}."""\n')
    (resources / f"{slave_module}.py").write_text(rewrite_imports(spec.script, package))
    (resources / MANIFEST_NAME).write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    (resources / "slavemodule.txt").write_text(slave_module)
    if spec.structure:
        from fmus.fmu_runtime import STRUCTURE_FILE

        (resources / STRUCTURE_FILE).write_text(json.dumps(dict(spec.structure), sort_keys=True) + "\n")
    import pythonfmu

    runtime = resources / "pythonfmu"
    runtime.mkdir()
    for f in sorted(Path(pythonfmu.__file__).parent.glob("*.py")):
        shutil.copyfile(f, runtime / f.name)
    return slave_module


_DESCRIBE = """
import json, sys
sys.path.insert(0, sys.argv[1])
import importlib, inspect
from pythonfmu import Fmi2Slave
from fmus.model_description import model_description
from fmus.build import default_experiment
module = importlib.import_module(sys.argv[2])
classes = [c for _, c in inspect.getmembers(module, inspect.isclass)
           if issubclass(c, Fmi2Slave) and not inspect.isabstract(c) and c.__module__ == module.__name__]
if len(classes) != 1:
    raise SystemExit(f"expected one concrete Fmi2Slave class in {sys.argv[2]}, found {classes}")
slave = classes[0](instance_name="describe", resources=sys.argv[1])
xml = model_description(slave, slave.modelName, sys.argv[3], default_experiment(), type(slave).description)
sys.stdout.write(json.dumps({"model_identifier": slave.modelName, "xml": xml.decode()}))
"""


_COMPILE = """
import pathlib, py_compile, sys
from importlib.util import cache_from_source
resources, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
for source in sorted(resources.rglob("*.py")):
    relative = source.relative_to(resources)
    py_compile.compile(str(source), cfile=cache_from_source(str(out / relative)), dfile=str(relative), doraise=True,
                       invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
"""


def _bytecode(resources: Path, out: Path) -> dict[str, bytes]:
    """Archive entries resources/**/__pycache__/*.pyc: every Python source under ``resources`` compiled by this
    interpreter, checked against the source's hash (PEP 552), so a host on the same Python imports them from a
    fresh unpack without compiling (0.07 s a run; a zip carries no usable timestamps, and other Pythons compile
    the source as before). Compiled in a fresh isolated interpreter: marshal's output depends on the state of
    the process that writes it, and a quiet one writes the same bytes every time."""
    proc = subprocess.run([sys.executable, "-I", "-c", _COMPILE, str(resources), str(out)], check=False,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling the FMU's sources failed:\n{proc.stderr.strip()}")
    return {f"resources/{f.relative_to(out).as_posix()}": f.read_bytes() for f in sorted(out.rglob("*.pyc"))}


def _describe(resources: Path, slave_module: str, guid: str) -> tuple[str, bytes]:
    """(model identifier, modelDescription.xml) of the staged FMU, from a fresh interpreter (pythonfmu's
    imports and the staged modules stay out of this one)."""
    proc = subprocess.run([sys.executable, "-c", _DESCRIBE, str(resources), slave_module, guid],
                          check=False, capture_output=True, text=True, cwd=resources)
    if proc.returncode != 0:
        raise RuntimeError(f"describing FMU module {slave_module} failed:\n{proc.stderr.strip()}")
    out = json.loads(proc.stdout)
    return out["model_identifier"], out["xml"].encode()


def _documentation(spec: FmuSpec, model_identifier: str, env: BuildEnvironment, loader: bool) -> bytes:
    text = f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{html.escape(spec.name)}</title></head><body>
<h1>railcosim FMU {html.escape(spec.name)} ({html.escape(model_identifier)})</h1>
<p>{html.escape(spec.summary)}.</p>
{host_documentation(model_identifier, env, loader, third_party_imports(spec.script))}
<h2>Initialisation</h2>
<p>Outputs are <code>initial="calculated"</code>: in initialization mode set the parameters, then get
and set the connected variables in the order of the <code>InitialUnknowns</code> dependencies (one pass
reaches the static equilibrium for any parameter set), then exit initialization mode. Inputs set before
<code>fmi2DoStep(t, h)</code> are the values at t, held over the step (FMI standard); railcosim's implicit
coupling sets the parameter <code>input_interpolation = "linear"</code> instead (end-of-step values,
interpolated), as the vendor annotation in modelDescription.xml says.</p>
</body></html>
"""
    return text.encode()


def _binaries(model_identifier: str, env: BuildEnvironment) -> dict[str, bytes]:
    """pythonfmu's prebuilt libraries, named after the model identifier, per platform folder; linux64 with the
    host loader in front when ``env`` can build it."""
    import pythonfmu

    source = Path(pythonfmu.__file__).parent / "resources" / "binaries"
    out = {}
    for f in sorted(source.rglob("*")):
        if f.suffix in (".so", ".dll", ".dylib"):
            platform = f.parent.relative_to(source).as_posix()
            if platform == "linux64":
                out |= linux_binaries(model_identifier, f.read_bytes(), env)
            else:
                out[f"binaries/{platform}/{model_identifier}{f.suffix}"] = f.read_bytes()
    return out


def _write_zip(path: Path, entries: dict[str, bytes]) -> None:
    """A zip with sorted entries, fixed timestamps and permissions (identical input, identical bytes)."""
    with zipfile.ZipFile(path, "w") as zf:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.external_attr = 0o644 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, entries[name], compresslevel=9)


def content_guid(entries: dict[str, bytes], draft: bytes) -> str:
    """The GUID of a railcosim FMU: a digest of every archive entry but modelDescription.xml and of that
    description with GUID_PLACEHOLDER as its guid (so an importer can check that they belong together)."""
    content = hashlib.sha256()
    for name in sorted(entries):
        content.update(name.encode() + b"\0" + hashlib.sha256(entries[name]).digest())
    content.update(draft)
    return "{" + str(uuid.UUID(bytes=content.digest()[:16], version=5)) + "}"


def build_fmu(spec: FmuSpec) -> Path:
    """Build one FMU into fmus/build/<stem>.fmu (atomically: a failed build leaves the old file)."""
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    digest = source_digest(spec)
    package = private_package(spec, digest)
    with tempfile.TemporaryDirectory(prefix=f"railcosim_{spec.stem}_") as tmp:
        root = Path(tmp) / "fmu"
        resources = root / "resources"
        resources.mkdir(parents=True)
        slave_module = _stage_sources(spec, package, resources)
        entries = {f"resources/{f.relative_to(resources).as_posix()}": f.read_bytes()
                   for f in sorted(resources.rglob("*")) if f.is_file() and "__pycache__" not in f.parts}
        entries |= _bytecode(resources, Path(tmp) / "bytecode")
        model_identifier, draft = _describe(resources, slave_module, GUID_PLACEHOLDER)
        env = build_environment()
        entries |= _binaries(model_identifier, env)
        loader = f"binaries/linux64/{model_identifier}{REAL_LIBRARY_SUFFIX}" in entries
        entries["documentation/index.html"] = _documentation(spec, model_identifier, env, loader)
        guid = content_guid(entries, draft)
        entries["modelDescription.xml"] = draft.replace(f'guid="{GUID_PLACEHOLDER}"'.encode(), f'guid="{guid}"'.encode(), 1)
        staged = Path(tmp) / f"{spec.stem}.fmu"
        _write_zip(staged, entries)
        shutil.move(str(staged), fmu_path(spec.stem))
    _digest_path(spec.stem).write_text(digest + "\n")
    return fmu_path(spec.stem)


def ensure_built(targets: list[str | FmuSpec] | None = None, force: bool = False) -> dict[str, tuple[Path, bool]]:
    """Build the FMUs (names of built-in FMUs or specs with a structure; all plain ones by default) if stale or
    forced; returns file stem (the name, for a plain FMU) -> (path, rebuilt)."""
    result = {}
    for target in targets or list(FMU_SPECS):
        spec = FMU_SPECS[target] if isinstance(target, str) else target
        rebuilt = force or is_stale(spec)
        result[spec.stem] = (build_fmu(spec) if rebuilt else fmu_path(spec.stem), rebuilt)
    return result
