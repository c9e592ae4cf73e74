"""`import trirotor as tr` gives the curated public API, cheaply."""

from __future__ import annotations

import subprocess
import sys
import types

import pytest

import trirotor as tr
from trirotor.model.airframe import Airframe
from trirotor.simulation import simulate
from trirotor.sweeps import sweep
from trirotor.viz import plots
from trirotor.viz.viewer import view


@pytest.mark.parametrize("name", tr.__all__)
def test_every_public_name_resolves(name):
    value = getattr(tr, name)
    assert value is not None
    assert name in dir(tr)


def test_public_names_are_the_package_objects():
    assert tr.Airframe is Airframe
    assert tr.simulate is simulate
    assert tr.view is view
    assert tr.sweep is sweep
    assert isinstance(tr.plots, types.ModuleType) and tr.plots is plots
    assert sorted(tr.__all__) == sorted(set(tr.__all__))


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no_such_name"):
        tr.no_such_name  # noqa: B018


def test_import_trirotor_stays_light():
    """The CLI imports trirotor for every command: the controllers, simulator, scenarios and
    plotting (matplotlib) load only when used."""
    code = (
        "import sys, trirotor; "
        "print(' '.join(m for m in ('trirotor.control', 'trirotor.simulation', "
        "'trirotor.scenarios', 'trirotor.sweeps', 'trirotor.viz.plots', 'trirotor.viz.viewer', "
        "'matplotlib', 'diffrax', 'distributed', 'zarr') if m in sys.modules))"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == ""
