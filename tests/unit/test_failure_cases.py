"""The reproduction's failure cases, dealt to several processes and gathered back in order."""

from __future__ import annotations

import pytest

from trirotor.reproduce.failures import FAILURE_PRESETS, dealt, failure_cases, gathered


@pytest.mark.parametrize("n", [1, 2, 3, 7, 70])
def test_dealt_cases_gather_back_in_their_order(n):
    cases = failure_cases(3)
    parts = dealt(cases, n)
    assert len(parts) == n and max(map(len, parts)) - min(map(len, parts)) <= 1
    assert gathered(parts) == cases
    assert gathered([[f"value of {c}" for c in part] for part in parts]) == [
        f"value of {c}" for c in cases
    ]


def test_the_cases_are_every_failure_set_of_each_preset():
    singles = failure_cases(1)
    assert [name for name, _ in singles] == ["paper"] * 3 + ["quadrotor"] * 4 + ["hexarotor"] * 6
    assert {name for name, _ in failure_cases(3)} == set(FAILURE_PRESETS)
    # singles, pairs and triples of 3, 4 and 6 rotors; never every rotor of the trirotor
    assert len(failure_cases(3)) == (3 + 3) + (4 + 6 + 4) + (6 + 15 + 20)
