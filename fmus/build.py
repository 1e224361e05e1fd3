"""Build pipeline: package every railcosim FMU with pythonfmu into fmus/build/.

Each FMU ships its adapter script (a module name unique across FMUs) plus the railcosim source
files the adapter imports, found by following its imports within the ``fmus`` and
``contact_model`` packages, and a manifest.json of their sha256 digests. An FMU is stale when
the digest of those sources (and of pythonfmu's version) differs from the one recorded at its
last build.
"""
from __future__ import annotations

import ast
import hashlib
import importlib
import json
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
BUILD_DIR = Path(__file__).resolve().parent / "build"
SHIPPED_PACKAGES = ("fmus", "contact_model")
MANIFEST_NAME = "railcosim_manifest.json"


@dataclass(frozen=True)
class FmuSpec:
    """A buildable FMU: its name (also the .fmu file stem), role and adapter script."""

    name: str
    role: str  # vehicle | track | wheel_rail
    script: Path
    summary: str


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


def _module_file(module: str) -> Path | None:
    """Source file of a railcosim module name, or None if it is not ours."""
    if module.split(".")[0] not in SHIPPED_PACKAGES:
        return None
    base = REPO_ROOT.joinpath(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"module {module} imported by an FMU has no source under {REPO_ROOT}")


def shipped_sources(script: Path) -> list[Path]:
    """Repository files the adapter ``script`` needs: transitive imports plus package __init__ files."""
    found: set[Path] = set()
    pending = [script]
    while pending:
        path = pending.pop()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            for name in names:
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


def source_digest(spec: FmuSpec) -> str:
    """sha256 over the adapter, its shipped sources (paths and contents) and pythonfmu's version."""
    import pythonfmu

    h = hashlib.sha256(f"pythonfmu {pythonfmu.__version__}\n".encode())
    for f in [spec.script, *shipped_sources(spec.script)]:
        h.update(str(f.relative_to(REPO_ROOT)).encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


def fmu_path(name: str) -> Path:
    return BUILD_DIR / f"{name}.fmu"


def _digest_path(name: str) -> Path:
    return BUILD_DIR / f"{name}.sha256"


def is_stale(spec: FmuSpec) -> bool:
    """True if the FMU is missing or was built from other sources."""
    digest_file = _digest_path(spec.name)
    return not (fmu_path(spec.name).is_file() and digest_file.is_file()
                and digest_file.read_text().strip() == source_digest(spec))


def build_fmu(spec: FmuSpec) -> Path:
    """Build one FMU (in a subprocess, so pythonfmu's imports stay out of this interpreter)."""
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"railcosim_{spec.name}_") as tmp:
        stage = Path(tmp) / "stage"
        manifest = {}
        for f in shipped_sources(spec.script):
            rel = f.relative_to(REPO_ROOT)
            (stage / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, stage / rel)
            manifest[rel.as_posix()] = hashlib.sha256(f.read_bytes()).hexdigest()
        (stage / MANIFEST_NAME).write_text(json.dumps(manifest, indent=1, sort_keys=True))
        project_files = [str(p) for p in sorted(stage.iterdir())]
        out = Path(tmp) / "out"
        code = ("import sys; from pythonfmu.builder import FmuBuilder; "
                "FmuBuilder.build_FMU(sys.argv[1], dest=sys.argv[2], project_files=sys.argv[3:], "
                "canGetAndSetFMUstate=True)")
        proc = subprocess.run([sys.executable, "-c", code, str(spec.script), str(out), *project_files],
                              cwd=tmp, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"building FMU {spec.name} from {spec.script} failed:\n{proc.stderr.strip()}")
        built = list(out.glob("*.fmu"))
        if len(built) != 1:
            raise RuntimeError(f"building FMU {spec.name}: expected one .fmu in {out}, found {built}")
        shutil.move(str(built[0]), fmu_path(spec.name))
    _digest_path(spec.name).write_text(source_digest(spec) + "\n")
    return fmu_path(spec.name)


def ensure_built(names: list[str] | None = None, force: bool = False) -> dict[str, tuple[Path, bool]]:
    """Build the named FMUs (all by default) if stale or forced; returns name -> (path, rebuilt)."""
    result = {}
    for name in names or list(FMU_SPECS):
        spec = FMU_SPECS[name]
        rebuilt = force or is_stale(spec)
        result[name] = (build_fmu(spec) if rebuilt else fmu_path(name), rebuilt)
    return result
