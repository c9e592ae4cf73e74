"""JAX's persistent compilation cache for the command: where it is, how it is turned off, and that
it fills."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import jax
from typer.testing import CliRunner

from trirotor.cli import app
from trirotor.jax_cache import JAX_CACHE_ENV, enable_jax_cache, jax_cache_dir

COMPILE = (
    "import jax\n"
    "from trirotor.jax_cache import enable_jax_cache\n"
    "print(enable_jax_cache())\n"
    "jax.config.update('jax_persistent_cache_min_compile_time_secs', 0.0)\n"
    "jax.jit(lambda x: x * 2.0 + 1.0)(3.0).block_until_ready()\n"
)


def test_the_cache_fills_the_folder_the_environment_names(tmp_path):
    env = {**os.environ, JAX_CACHE_ENV: str(tmp_path / "jax")}
    run = subprocess.run(
        [sys.executable, "-c", COMPILE], env=env, capture_output=True, text=True, check=True
    )
    assert run.stdout.strip() == str(tmp_path / "jax")
    assert any((tmp_path / "jax").iterdir()), "no compiled computation was written"


def test_an_empty_setting_turns_the_cache_off(monkeypatch):
    before = jax.config.jax_compilation_cache_dir
    monkeypatch.setenv(JAX_CACHE_ENV, "")
    assert jax_cache_dir() is None and enable_jax_cache() is None
    assert jax.config.jax_compilation_cache_dir == before
    monkeypatch.delenv(JAX_CACHE_ENV)
    assert jax_cache_dir() == Path.home() / ".cache" / "trirotor" / "jax"  # on by default


def test_the_command_turns_it_on(tmp_path, monkeypatch):
    before = jax.config.jax_compilation_cache_dir
    monkeypatch.setenv(JAX_CACHE_ENV, str(tmp_path))
    try:
        result = CliRunner().invoke(app, ["animate", str(tmp_path / "absent.nc")])
        assert result.exit_code == 2
        assert jax.config.jax_compilation_cache_dir == str(tmp_path)
    finally:
        jax.config.update("jax_compilation_cache_dir", before)


IMPORT_EVERYTHING = (
    "import pkgutil, importlib, trirotor\n"
    "for m in pkgutil.walk_packages(trirotor.__path__, 'trirotor.'):\n"
    "    if m.name != 'trirotor.__main__':\n"
    "        importlib.import_module(m.name)\n"
    "from jax._src import xla_bridge\n"
    "print(xla_bridge.backends_are_initialized())\n"
)


def test_importing_trirotor_starts_no_jax_backend():
    """Every module imported, JAX's backend is still to start, so that a process can configure
    it after the imports: the rotor-failure processes turn off asynchronous CPU dispatch
    (``FAILURE_PROCESS_SETTINGS``), which JAX reads when its backend starts."""
    run = subprocess.run(
        [sys.executable, "-c", IMPORT_EVERYTHING], capture_output=True, text=True, check=True
    )
    assert run.stdout.strip() == "False", run.stdout
