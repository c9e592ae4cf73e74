"""Where the kernel modules live: the kernel cache, each module's name (a hash of everything that
generates it) and which of its entry points numba has cached, known without generating or
importing the module (:mod:`trirotor.simulation.fast.kernels` generates and imports them)."""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import os
from pathlib import Path

import numba
import numpy as np

from trirotor.files import user_cache_dir
from trirotor.model.dynamics import Reaction, RotorDrag

__all__ = ["cache_dir", "cached_entries", "module_path", "read_source"]

GENERATOR_VERSION = 4
_HERE = Path(__file__).parent
# What generates a kernel module, names and imports it (numba's cache records the module's name)
# or is compiled into it: a change to any of them is a new key.
_MODEL = _HERE.parents[1] / "model"
_SOURCES = (
    "codegen", "kernel_cache", "kernels", "linalg", "lowering", "references", "tableaus",
    "template",
)  # fmt: skip
_MODEL_SOURCES = ("algebra", "newton_euler", "parameters", "rotation")
_CONTROL = _HERE.parents[1] / "control"
_CONTROL_SOURCES = ("base", "output_zeroing", "outputs", "references", "relaxed_hover")


def cache_dir() -> Path:
    """The kernel cache: ``$TRIROTOR_CACHE_DIR`` if set, else ``~/.cache/trirotor/kernels``."""
    env = os.environ.get("TRIROTOR_CACHE_DIR")
    return Path(env) if env else user_cache_dir() / "kernels"


def read_source(name: str, folder: Path = _HERE) -> str:
    """The text of a source that generates a kernel module (default folder: this package)."""
    return (folder / f"{name}.py").read_text(encoding="utf-8")


def _key(n_rotors: int, reaction: str, rotor_drag: str, extra: tuple[str, ...], code: str) -> str:
    inputs = {
        "generator": GENERATOR_VERSION,
        "n_rotors": n_rotors,
        "reaction": reaction,
        "rotor_drag": rotor_drag,
        "numba": numba.__version__,
        "numpy": np.__version__,
        "sympy": importlib.metadata.version("sympy"),  # not imported: a cached module needs none
        "sources": {name: read_source(name) for name in _SOURCES}
        | {name: read_source(name, _MODEL) for name in _MODEL_SOURCES}
        | {f"control.{name}": read_source(name, _CONTROL) for name in _CONTROL_SOURCES},
        "extra_laws": list(extra),
        "extra_law_code": code,
    }
    text = json.dumps(inputs, sort_keys=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:20]


def module_path(
    n_rotors: int,
    reaction: Reaction,
    rotor_drag: RotorDrag,
    folder: Path | None = None,
    extra: tuple[str, ...] = (),
    code: str = "",
) -> Path:
    """Where the kernel module of a rotor count and conventions is, or will be, generated: in
    ``folder`` (default :func:`cache_dir`), named by its key (the generator's inputs)."""
    key = _key(n_rotors, reaction, rotor_drag, extra, code)
    folder = cache_dir() if folder is None else folder
    return folder / f"trirotor_kernels_n{n_rotors}_{reaction}_{rotor_drag}_{key}.py"


def cached_entries(path: Path) -> set[str]:
    """The entry points of the kernel module at ``path`` that have machine code in numba's cache
    (an index file beside the module), without importing it."""
    names = (p.name for p in (path.parent / "__pycache__").glob(f"{path.stem}.*.nbi"))
    return {n[len(path.stem) + 1 :].partition("-")[0] for n in names}
