"""On-disk cache of the Part I compliance matrices (rail and wheel), so that a second run reuses them.

Contract: an entry is a set of named numpy arrays stored under a key, a SHA-256 over everything the
arrays were computed from (the caller passes the parts: mesh arrays, material constants, sizes, and
:func:`code_version`). Entries are written atomically (a temporary file in the same folder, fsync'd,
then renamed over the final name), so a run killed mid-write leaves at most a stray ``*.tmp`` file,
never a truncated entry. Every entry carries its key and a SHA-256 of its arrays, both checked on read;
an entry that fails the check (or cannot be read) is reported, deleted and recomputed.

Location (:func:`resolve`): ``$RAILCOSIM_CACHE_DIR/crack`` when that variable is set, otherwise
``$XDG_CACHE_HOME/railcosim/crack`` (``~/.cache/railcosim/crack``). ``RAILCOSIM_NO_CACHE=1`` (or
``railcosim crack --no-cache``) disables it. Deleting the folder is always safe.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import warnings
import zipfile
from pathlib import Path
from types import ModuleType

import numpy as np

FORMAT = 1  # bump when the entry layout changes
_KEY_FIELD = "__key__"
_CHECKSUM_FIELD = "__sha256__"


def default_root() -> Path | None:
    """The cache folder from the environment (see the module doc); None when RAILCOSIM_NO_CACHE is set."""
    if os.environ.get("RAILCOSIM_NO_CACHE", "").strip() not in ("", "0"):
        return None
    base = os.environ.get("RAILCOSIM_CACHE_DIR")
    if base:
        return Path(base) / "crack"
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "railcosim" / "crack"


def resolve(cache_dir: str | Path | None) -> ComplianceCache | None:
    """'auto' -> the default location (or None if disabled), None -> no cache, a path -> that folder."""
    if cache_dir is None:
        return None
    root = default_root() if cache_dir == "auto" else Path(cache_dir)
    return ComplianceCache(root) if root is not None else None


def code_version(*modules: ModuleType) -> str:
    """SHA-256 of the source of ``modules`` (the code that computes a cached entry) and the format."""
    h = hashlib.sha256(f"format {FORMAT}".encode())
    for m in modules:
        h.update(Path(m.__file__).read_bytes())
    return h.hexdigest()


def key(*parts) -> str:
    """SHA-256 over the parts: numpy arrays (dtype, shape and bytes), numbers and strings (by repr)."""
    h = hashlib.sha256()
    for part in parts:
        if isinstance(part, np.ndarray):
            a = np.ascontiguousarray(part)
            h.update(f"array {a.dtype.str} {a.shape}".encode())
            h.update(a.tobytes())
        elif isinstance(part, (str, int, float, bool, np.integer, np.floating, np.bool_)):
            h.update(f"{type(part).__name__} {part!r}".encode())
        else:
            raise TypeError(f"cache key part of type {type(part).__name__}: pass arrays, numbers or strings")
        h.update(b"\0")
    return h.hexdigest()


def _checksum(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name} {a.dtype.str} {a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


class ComplianceCache:
    """A folder of entries ``<kind>-<key>.npz``; see the module doc for the guarantees."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def path(self, kind: str, entry_key: str) -> Path:
        return self.root / f"{kind}-{entry_key}.npz"

    def load(self, kind: str, entry_key: str) -> dict[str, np.ndarray] | None:
        """The arrays stored under (kind, key), or None when absent or failing verification (then deleted)."""
        path = self.path(kind, entry_key)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {name: data[name] for name in data.files}
            stored_key = str(arrays.pop(_KEY_FIELD))
            stored_sum = str(arrays.pop(_CHECKSUM_FIELD))
            problem = ("it was stored under another key" if stored_key != entry_key
                       else "its checksum does not match its contents" if stored_sum != _checksum(arrays) else None)
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            problem = f"it cannot be read ({type(exc).__name__}: {exc})"
        if problem is None:
            return arrays
        warnings.warn(f"compliance cache entry {path} ignored and deleted: {problem}", stacklevel=2)
        path.unlink(missing_ok=True)
        return None

    def store(self, kind: str, entry_key: str, arrays: dict[str, np.ndarray]) -> Path | None:
        """Write the entry atomically; returns its path, or None (with a warning) if the folder is not
        writable, since a cache that cannot be written must not fail the computation."""
        path = self.path(kind, entry_key)
        payload = {name: np.asarray(a) for name, a in arrays.items()}
        checksum = _checksum(payload)
        payload[_KEY_FIELD] = np.array(entry_key)
        payload[_CHECKSUM_FIELD] = np.array(checksum)
        tmp = None
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=".tmp", dir=self.root)
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **payload)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except OSError as exc:
            if tmp is not None:
                Path(tmp).unlink(missing_ok=True)
            warnings.warn(f"compliance cache {self.root} not written ({exc}); the run goes on without it",
                          stacklevel=2)
            return None
        return path
