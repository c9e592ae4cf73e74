"""What a stored result was made with: a digest of the package's own code, for the stores that
outlive a process (a sweep's Zarr store, the trace store of :mod:`trirotor.traces`)."""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

__all__ = ["source_digest"]

_PACKAGE = Path(__file__).resolve().parent


@functools.cache
def source_digest(root: Path = _PACKAGE) -> str:
    """A digest of the code and data of the package at ``root`` (its ``.py`` and ``.toml``
    files, by path and content; 10 ms, once per process): a development checkout changes
    without a new version number, and a stored result is used only with the code that made it."""
    digest = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.suffix in (".py", ".toml")):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()[:20]
