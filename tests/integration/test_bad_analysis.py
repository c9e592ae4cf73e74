"""Analyses of degenerate or extreme airframes answer with a clear statement: "no equilibrium
exists" only with a reason that proves it, "the search did not converge" otherwise, and no
numerical exception (rows of the bad-input catalogue, tests/bad_input.py)."""

from __future__ import annotations

import re
import warnings

import pytest

from tests.bad_input import case
from trirotor import Airframe, EulerModel, QuaternionModel, preset
from trirotor.analysis.equilibria import find_equilibrium, find_relative_equilibrium
from trirotor.analysis.report import analyze
from trirotor.analysis.stabilizability import stabilizability


def _airframe(name: str, mass: float | None = None, k: float | None = None) -> Airframe:
    data = preset(name).to_dict()
    if mass is not None:
        data["mass"] = mass
    if k is not None:
        for rotor in data["rotors"]:
            rotor["thrust_coefficient"] = k
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Airframe.from_dict(data)


# fmt: off
EQUILIBRIA = [
    case("analyses", "no-thrust-no-equilibrium", ("paper", None, 0.0), find_equilibrium, True, r"no equilibrium exists for these parameters: no rotor has thrust \(every thrust coefficient is 0\)"),
    case("analyses", "no-thrust-no-relative-equilibrium", ("stable", None, 0.0), find_relative_equilibrium, True, r"no relative equilibrium exists for these parameters: no rotor has thrust"),
    case("analyses", "paper-theorem-1-proven", ("paper", None, None), find_equilibrium, True, r"no equilibrium exists for these parameters: the symmetric trirotor hovers only spinning, at psi_dot\* = 28\.\d+ rad/s \(closed form; paper Theorem 1"),
    case("analyses", "heavy-search-did-not-converge", ("stable", 1e300, None), find_relative_equilibrium, False, r"the relative equilibrium search did not converge: .*which does not prove that none exists", marks=[pytest.mark.slow]),
    case("analyses", "heavy-paper-theorem-1-still-proven", ("paper", 1e300, None), find_equilibrium, True, r"no equilibrium exists for these parameters: the symmetric trirotor hovers only spinning"),
]
# fmt: on


@pytest.mark.parametrize(("airframe", "search", "proven", "match"), EQUILIBRIA)
def test_no_equilibrium_only_when_proven(airframe, search, proven, match):
    eq = search(QuaternionModel(_airframe(*airframe)))
    assert not eq.exists and eq.proven is proven
    assert re.search(match, eq.message), eq.message


def test_an_unconverged_search_leaves_the_verdict_undecided():
    verdict = stabilizability(EulerModel(_airframe("balanced", mass=1e300)))
    if verdict.equilibrium.proven:  # the closed form decides it (Theorem 1)
        assert verdict.verdict == "not LAS: no equilibrium exists"
    else:
        assert verdict.verdict == "undecided: the equilibrium search did not converge"


def test_analysis_of_a_thrustless_trirotor_is_a_statement_not_an_exception():
    report = analyze(EulerModel(_airframe("paper", k=0.0)))
    assert report.closed_form is None  # Omega* = sqrt(m g / 0): no finite closed form
    assert report.verdict.verdict == "not LAS: no equilibrium exists"
    assert "no rotor has thrust" in report.to_dict()["equilibrium"]["message"]
