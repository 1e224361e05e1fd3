"""Where Part I keeps its compliance matrices (rail and wheel): contact_model.array_cache in the folder ``crack``.

``railcosim crack --cache-dir DIR`` names another folder for one run, ``--no-cache`` (or
``RAILCOSIM_NO_CACHE=1``) disables it; see contact_model/array_cache.py for the guarantees of an entry.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from types import ModuleType

from contact_model.array_cache import FORMAT, ArrayCache, cache_root

FOLDER = "crack"


def default_root() -> Path | None:
    """The compliance cache folder from the environment; None when RAILCOSIM_NO_CACHE is set."""
    return cache_root(FOLDER)


def resolve(cache_dir: str | Path | None) -> ArrayCache | None:
    """'auto' -> the default location (or None if disabled), None -> no cache, a path -> that folder."""
    if cache_dir is None:
        return None
    root = default_root() if cache_dir == "auto" else Path(cache_dir)
    return ArrayCache(root) if root is not None else None


def code_version(*modules: ModuleType) -> str:
    """SHA-256 of the source of ``modules`` (the code that computes a cached entry) and the format."""
    h = hashlib.sha256(f"format {FORMAT}".encode())
    for m in modules:
        h.update(Path(m.__file__).read_bytes())
    return h.hexdigest()
