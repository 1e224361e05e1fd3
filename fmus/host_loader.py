"""The Linux binary of a railcosim FMU: the host loader (host_loader.c) when it can be compiled, else
pythonfmu's plain library.

pythonfmu's library runs the model in the host's Python interpreter, so only a Python host can load
it. The loader, compiled at build time, makes the FMU load in any FMI host on the same platform: it
starts the Python of the environment the FMU was built from (or of ``$RAILCOSIM_FMU_PYTHON``) when the
host has none, then forwards every fmi2 call to pythonfmu's library, shipped beside it as
``<id>_pythonfmu.so`` (see host_loader.c for the contract). It is built when this is Linux, a C
compiler (gcc or cc) is on PATH, this Python has a shared libpython and its C headers, and fmpy's FMI 2
headers are present; otherwise the FMU gets pythonfmu's library alone, as a Python host needs, and
``describe_binary`` says why.

The compile is deterministic: fixed flags, the source named relative to its folder, symbols stripped,
so the same source, compiler and build environment give the same bytes.
"""
from __future__ import annotations

import html
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

LOADER_SOURCE = Path(__file__).with_name("host_loader.c")
PYTHON_VARIABLE = "RAILCOSIM_FMU_PYTHON"
REAL_LIBRARY_SUFFIX = "_pythonfmu.so"  # pythonfmu's library beside the loader: <id>_pythonfmu.so
COMPILE_FLAGS = ("-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-s", "-Wall")
_NOT_IN_C_STRING = ('"', "\\", "\n", "\r")  # a recorded path is a plain C string literal


@dataclass(frozen=True)
class BuildEnvironment:
    """What the loader is compiled with and for; ``missing`` says why it cannot be ('' when it can)."""

    compiler: str | None
    python: str  # the build environment's python executable (environment_python)
    libpython: str | None  # absolute path of its shared libpython
    python_include: str | None  # folder of Python.h
    fmi_include: str | None  # folder of fmi2Functions.h (fmpy's c-code)
    missing: str


def build_environment() -> BuildEnvironment:
    """The compiler, interpreter and headers of this build (the digest of a build includes it)."""
    import fmpy

    compiler = shutil.which("gcc") or shutil.which("cc")
    libdir, soname = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    libpython = Path(libdir, soname) if sysconfig.get_config_var("Py_ENABLE_SHARED") and libdir and soname else None
    python_include = Path(sysconfig.get_paths()["include"])
    fmi_include = Path(fmpy.__file__).parent / "c-code"
    python = environment_python()
    unrecordable = [p for p in (python, str(libpython)) if any(c in p for c in _NOT_IN_C_STRING)]
    if not sys.platform.startswith("linux"):
        missing = f"the host loader is for Linux (this is {sys.platform})"
    elif compiler is None:
        missing = "no C compiler (gcc or cc) on PATH"
    elif libpython is None or not libpython.is_file():
        missing = f"{sys.executable} has no shared libpython (a Python built without --enable-shared)"
    elif not (python_include / "Python.h").is_file():
        missing = f"no Python.h in {python_include} (install this Python's development headers)"
    elif not (fmi_include / "fmi2Functions.h").is_file():
        missing = f"no FMI 2 headers in {fmi_include}"
    elif unrecordable:
        missing = f"the path {unrecordable[0]!r} has a quote, backslash or newline, which the loader cannot record"
    else:
        missing = ""
    return BuildEnvironment(compiler, python, str(libpython) if libpython else None,
                            str(python_include), str(fmi_include), missing)


def environment_python() -> str:
    """This environment's python executable under one name, however it was started (python, python3,
    a console script): <prefix>/bin/pythonX.Y when it exists (a venv's own, not resolved), else sys.executable."""
    named = Path(sys.prefix, "bin", f"python{sys.version_info.major}.{sys.version_info.minor}")
    return str(named) if named.is_file() else sys.executable


def _c_string(text: str) -> str:
    """A C string literal of a path that build_environment accepted (no character needs escaping)."""
    assert not any(c in text for c in _NOT_IN_C_STRING), text
    return f'"{text}"'


def compile_loader(env: BuildEnvironment) -> bytes:
    """The loader library for ``env`` (which must have ``missing == ''``); RuntimeError with the compiler's
    output if it fails."""
    with tempfile.TemporaryDirectory(prefix="railcosim_loader_") as tmp:
        out = Path(tmp) / "loader.so"
        cmd = [env.compiler, *COMPILE_FLAGS, "-I", env.python_include, "-I", env.fmi_include,
               f"-DRAILCOSIM_PYTHON={_c_string(env.python)}", f"-DRAILCOSIM_LIBPYTHON={_c_string(env.libpython)}",
               LOADER_SOURCE.name, "-o", str(out), "-ldl", "-pthread"]
        proc = subprocess.run(cmd, check=False, cwd=LOADER_SOURCE.parent, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling {LOADER_SOURCE} failed:\n{proc.stderr.strip()}")
        return out.read_bytes()


def linux_binaries(model_identifier: str, pythonfmu_library: bytes, env: BuildEnvironment) -> dict[str, bytes]:
    """The files of binaries/linux64/: the loader <id>.so with pythonfmu's library beside it, or (when ``env``
    lacks something, or the compile fails: a warning) pythonfmu's library alone as <id>.so."""
    folder = "binaries/linux64"
    plain = {f"{folder}/{model_identifier}.so": pythonfmu_library}
    if env.missing:
        return plain
    try:
        loader = compile_loader(env)
    except RuntimeError as exc:
        warnings.warn(f"{exc}\nthe FMU gets pythonfmu's plain binary (Python hosts only)", stacklevel=2)
        return plain
    return {f"{folder}/{model_identifier}.so": loader, f"{folder}/{model_identifier}{REAL_LIBRARY_SUFFIX}": pythonfmu_library}


def has_loader(fmu: Path) -> bool:
    """True if the built FMU's Linux binary is the host loader."""
    with zipfile.ZipFile(fmu) as z:
        return any(n.startswith("binaries/linux64/") and n.endswith(REAL_LIBRARY_SUFFIX) for n in z.namelist())


def describe_binary(fmu: Path, env: BuildEnvironment) -> str:
    """One line for ``railcosim build``: which Linux binary the FMU built in ``env`` got, and why."""
    if has_loader(fmu):
        return f"host loader: any FMI host, Python of {env.python}"
    reason = env.missing or "the host loader did not compile (see the warning at its build)"
    return f"plain pythonfmu binary: Python hosts only, {reason}"


def host_documentation(model_identifier: str, env: BuildEnvironment, loader: bool, packages: list[str]) -> str:
    """The "What a host needs" section of the FMU's documentation/index.html (HTML)."""
    e = html.escape
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    common = f"""<h2>What a host needs</h2>
<p>An FMI 2.0 co-simulation FMU made with pythonfmu 0.7.0: its binary runs the model in a CPython
{version} interpreter that can import {e(', '.join(packages))}. The FMU ships its own copy of the
railcosim sources under a private package name, so it needs no railcosim installation and does not
interfere with one. The resource location passed to <code>fmi2Instantiate</code> must be a
<code>file://</code> URI (<code>file:///path/to/unzipped/resources</code>); pythonfmu reports Python
errors through the logger only when <code>loggingOn</code> is true.</p>
<p><b>Python hosts</b> (fmpy, railcosim): the model runs in the host's own interpreter, which must be
such a one.</p>
<p><b>Files it writes</b>: none in the FMU's folders. Set-up results that scipy computes from the
parameters (matrix exponentials, eigen decompositions, the Hertz ellipse) are kept in a cache folder,
<code>$RAILCOSIM_CACHE_DIR/models</code> or else <code>$XDG_CACHE_HOME/railcosim/models</code>
(<code>~/.cache/railcosim/models</code>), so that a later instantiation with the same parameters
reuses them bit for bit without importing scipy; every entry is checked on read and written
atomically, the folder keeps its most recently used entries within 1 GiB, a folder that cannot be
written only costs time, and <code>RAILCOSIM_NO_CACHE=1</code> turns it off. Deleting the folder is
always safe.</p>
"""
    if not loader:
        reason = env.missing or "the host loader did not compile"
        return common + f"""<p><b>Other hosts</b>: this FMU was built without railcosim's host loader
({e(reason)}), so binaries/linux64/{e(model_identifier)}.so is pythonfmu's library alone, which needs
a Python interpreter already running in the host process. Rebuild it where a C compiler and a shared
libpython are present (<code>railcosim build --force</code>) to run it in any FMI host.
binaries/win64 is pythonfmu's library alone in any case.</p>
"""
    return common + f"""<p><b>Other hosts</b> (a C program, another tool's simulator) on Linux x86_64:
binaries/linux64/{e(model_identifier)}.so is railcosim's host loader, and pythonfmu's library is
beside it as {e(model_identifier)}{REAL_LIBRARY_SUFFIX}. The host needs nothing else: no LD_PRELOAD,
no PYTHONPATH. At the first <code>fmi2Instantiate</code> in a process without a running Python, the
loader loads <code>{e(env.libpython)}</code> and starts it as the python of the environment this FMU
was built from, <code>{e(env.python)}</code>, whose site-packages hold the packages above.</p>
<p>To use another environment (the build one moved or gone, another machine), set the environment
variable <code>{PYTHON_VARIABLE}</code> to its python executable: CPython {version} with a shared
libpython and the packages above. The loader runs that python once to ask where its libpython is
(sysconfig's LIBDIR and INSTSONAME) and refuses one of another version.</p>
<p>The interpreter is isolated (PYTHON* variables and the user site are ignored), installs no signal
handler, takes the GIL in every call (so any host thread may make them), and is never finalised: it
ends with the process. If the loader cannot start Python or load pythonfmu's library,
<code>fmi2Instantiate</code> logs why (status fmi2Fatal, category <code>railcosim-loader</code>) and
returns NULL. In a Python host the loader only forwards the calls and {PYTHON_VARIABLE} has no
effect. binaries/win64 is pythonfmu's library alone: Python hosts only.</p>
"""
