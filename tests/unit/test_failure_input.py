"""Failure sets: bad input is refused with one line naming it (no analysis runs)."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from trirotor.analysis.failure import FailureError, check_failed, failure_sets
from trirotor.cli import app
from trirotor.control.faults import stopped_motors
from trirotor.errors import InputError


@pytest.mark.parametrize(
    ("failed", "words"),
    [
        ((5,), "do not exist; valid rotors are 1..4"),
        ((0,), "do not exist"),
        ((1, 1), "named more than once"),
        ((1, 2, 3, 4), "all 4 rotors failed"),
        ((), "at least one rotor"),
    ],
)
def test_check_failed_rejects_bad_sets(failed, words):
    with pytest.raises(FailureError, match=words):
        check_failed(4, failed)


@pytest.mark.parametrize(
    ("time", "held", "words"),
    [
        (float("nan"), None, r"time: the fault time must be finite \(s\)"),
        (float("inf"), None, r"time: the fault time must be finite \(s\)"),
        (1.0, [0.0, 1e-4], r"held: expected 4 finite torques \(N m\)"),
        (1.0, [0.0, 0.0, float("nan"), 0.0], r"held: expected 4 finite torques \(N m\)"),
    ],
)
def test_motor_fault_rejects_bad_time_and_torques(time, held, words):
    with pytest.raises(InputError, match=words):
        stopped_motors(4, [1], time, held)


def test_check_failed_sorts():
    assert check_failed(6, [4, 1]) == (1, 4)


def test_failure_sets_are_every_single_pair_and_triple():
    sets = failure_sets(4)
    assert len(sets) == 4 + 6 + 4 and (1, 3) in sets and (1, 2, 3) in sets
    assert failure_sets(3) == [(1,), (2,), (3,), (1, 2), (1, 3), (2, 3)]  # one must work


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--failed", "5"], "valid rotors are 1..4"),
        (["--failed", "1,1"], "named more than once"),
        (["--failed", "1,2,3,4"], "all 4 rotors failed"),
        (["--failed", "one"], "expected 1-based rotor numbers"),
        (["--failures", "some"], "the only value is 'all'"),
        (["--failed", "1", "--failures", "all"], "give one of them"),
    ],
)
def test_cli_bad_failure_sets_exit_2_with_one_line(args, words):
    result = CliRunner().invoke(app, ["analyze", "quadrotor", *args])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0]
