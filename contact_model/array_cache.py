"""On-disk cache of numpy arrays computed from other arrays, so that a later run reuses them.

Contract: an entry is a set of named numpy arrays stored under a key, a SHA-256 over everything the
arrays were computed from (the caller passes the parts: arrays, numbers, strings, and the versions of
the code that computed them). Entries are written atomically (a temporary file in the same folder,
fsync'd, then renamed over the final name), so a process killed mid-write leaves at most a stray
``*.tmp`` file, never a truncated entry. Every entry carries its key and a SHA-256 of its arrays, both
checked on read; an entry that fails the check (or cannot be read) is reported, deleted and recomputed.
A cache that cannot be written only costs time. :meth:`ArrayCache.prune` keeps a folder within a size, deleting
the least recently used entries first (a load refreshes an entry's modification time).

Two users: Part I's compliance matrices (contact_model.crack.cache, folder ``crack``) and the derived
matrices of the co-simulation models (:func:`memoized`, folder ``models``: matrix exponentials, eigen
decompositions, the Hertz ellipse), so that a run whose models are cached neither imports scipy nor
repeats those solves; that folder is pruned to ``MODELS_MAX_BYTES`` after every new entry.

Location (:func:`cache_root`): ``$RAILCOSIM_CACHE_DIR/<folder>`` when that variable is set, otherwise
``$XDG_CACHE_HOME/railcosim/<folder>`` (``~/.cache/railcosim/<folder>``). ``RAILCOSIM_NO_CACHE=1``
disables both. Deleting the folders is always safe.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import tempfile
import warnings
import zipfile
from pathlib import Path
from typing import Callable

import numpy as np

FORMAT = 1  # bump when the entry layout changes
_KEY_FIELD = "__key__"
_CHECKSUM_FIELD = "__sha256__"


def cache_root(folder: str) -> Path | None:
    """The cache folder ``folder`` from the environment (see the module doc); None when RAILCOSIM_NO_CACHE is set."""
    if os.environ.get("RAILCOSIM_NO_CACHE", "").strip() not in ("", "0"):
        return None
    base = os.environ.get("RAILCOSIM_CACHE_DIR")
    if base:
        return Path(base) / folder
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "railcosim" / folder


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


class ArrayCache:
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
            with contextlib.suppress(OSError):  # its modification time is its last use (prune keeps the recent)
                os.utime(path)
            return arrays
        warnings.warn(f"cache entry {path} ignored and deleted: {problem}", stacklevel=2)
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
            warnings.warn(f"cache {self.root} not written ({exc}); the run goes on without it",
                          stacklevel=2)
            return None
        return path

    def prune(self, max_bytes: int) -> list[Path]:
        """Delete the least recently used entries (by modification time: a store or a load) until the folder's
        entries take at most ``max_bytes``; returns the deleted paths. Entries another process removes meanwhile
        are skipped."""
        entries = []
        for path in self.root.glob("*.npz"):
            with contextlib.suppress(OSError):
                st = path.stat()
                entries.append((st.st_mtime_ns, st.st_size, path))
        total = sum(size for _, size, _ in entries)
        deleted = []
        for _, size, path in sorted(entries):
            if total <= max_bytes:
                break
            with contextlib.suppress(OSError):
                path.unlink()
                deleted.append(path)
            total -= size
        return deleted


MODELS_FOLDER = "models"
MODELS_MAX_BYTES = 1 << 30  # the models folder keeps its most recently used entries within 1 GiB (two wagons: 31 MB)


def memoized(kind: str, parts: tuple, compute: Callable[[], dict[str, np.ndarray]],
             library: str = "scipy") -> dict[str, np.ndarray]:
    """compute() (named arrays, a pure function of ``parts``) unless the models cache holds its entry; a computed
    entry is stored. The key takes ``kind``, the entry format, the versions of numpy and of ``library`` (the
    package whose routine compute() calls, read without importing it) and ``parts``, so a cached result is the
    one compute() gives, bit for bit. Never raises for the cache's sake: without a usable cache it computes."""
    root = cache_root(MODELS_FOLDER)
    if root is None:
        return compute()
    entry_key = key(kind, FORMAT, f"numpy {np.__version__}", f"{library} {_version(library)}", *parts)
    store = ArrayCache(root)
    arrays = store.load(kind, entry_key)
    if arrays is None:
        arrays = compute()
        if store.store(kind, entry_key, arrays) is not None:
            store.prune(MODELS_MAX_BYTES)
    return arrays


@functools.lru_cache(maxsize=None)
def _version(distribution: str) -> str:
    """The installed version of a distribution, read from its metadata (without importing it; once per process)."""
    from importlib import metadata

    return metadata.version(distribution)
