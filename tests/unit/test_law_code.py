"""The code a generated law module is keyed on (``law_code``): a law edited since its kernel was
cached gets a new module, the same code the cached one, wherever the law is defined."""

from __future__ import annotations

import textwrap

import numpy as np

from tests.helpers import user_module
from trirotor.control.base import Controller, Law
from trirotor.control.references import Reference, SetPoint
from trirotor.simulation.fast.lowering import law_code, law_key

LAW = """
import numpy as np
from tests.helpers import user_module
from trirotor.control.base import Controller, Law
from trirotor.control.references import Reference


def _scale(x):
    return {helper}


class Push(Controller):
    reference: Reference | None
    gain: np.ndarray

    def law(self, xp, t, x, signals):
        return Law(M=None, w={torques}, y=x[0:3])
"""


def _push(folder, torques: str, helper: str = "x") -> tuple[str, str]:
    """(law_key, law_code) of ``Push`` from a module ``user_laws`` in ``folder`` (a user's file,
    imported anew, as by another process)."""
    with user_module(folder / "user_laws.py", LAW.format(torques=torques, helper=helper)) as m:
        push = m.Push(reference=SetPoint([0.0, 0.0, 0.0]), gain=np.ones(3))
        return law_key(push), law_code(push)


def test_a_law_edited_in_its_file_has_another_code_the_same_file_the_same(tmp_path):
    first = _push(tmp_path / "a", "self.gain * x[13:]")
    again = _push(tmp_path / "b", "self.gain * x[13:]")
    edited = _push(tmp_path / "c", "-self.gain * x[13:]")
    helper = _push(tmp_path / "d", "self.gain * x[13:]", helper="2 * x")
    assert first[0] == edited[0] == helper[0]  # one structure
    assert first[1] == again[1]
    assert len({first[1], edited[1], helper[1]}) == 3


def _factory(gain: float) -> type[Controller]:
    class Scaled(Controller):
        reference: Reference | None

        def law(self, xp, t, x, signals):
            return Law(M=None, w=gain * x[13:], y=x[0:3])

    return Scaled


def test_a_law_made_by_a_factory_is_keyed_on_the_values_it_closes_over():
    ref = SetPoint([0.0, 0.0, 0.0])
    one, two, other = (_factory(g)(reference=ref) for g in (1.0, 1.0, 2.0))
    assert law_code(one) == law_code(two) != law_code(other)


def test_a_law_without_source_is_keyed_on_its_bytecode():
    def made(torques: str) -> Controller:
        namespace = {"Controller": Controller, "Law": Law, "Reference": Reference}
        exec(
            textwrap.dedent(f"""
            class Bare(Controller):
                reference: Reference | None

                def law(self, xp, t, x, signals):
                    return Law(M=None, w={torques}, y=x[0:3])
            """),
            namespace,
        )
        namespace["Bare"].__module__ = "no_such_module"
        return namespace["Bare"](reference=SetPoint([0.0, 0.0, 0.0]))

    assert law_code(made("x[13:]")) == law_code(made("x[13:]")) != law_code(made("-x[13:]"))
