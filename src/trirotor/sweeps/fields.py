"""Sweep field paths: what an axis varies, parsed once and applied to a run's parameters.

Three namespaces:

- ``airframe.<path>``: a number of the airframe's TOML schema (:meth:`Airframe.to_dict`), e.g.
  ``airframe.mass``, ``airframe.inertia[0][0]`` (an off-diagonal entry sets both (i, j) and
  (j, i): the matrix stays symmetric), ``airframe.body_drag[*]`` (every diagonal entry: D_r = d_r I
  for an isotropic airframe), ``airframe.rotors[1].drag``, ``airframe.rotors[*].drag`` (every
  rotor);
- ``state.<name>``: an offset of the initial state from the scenario's: ``roll_deg``,
  ``pitch_deg``, ``yaw_deg`` (added to the scenario's ``initial.tilt_deg`` about the hover
  attitude), ``position[i]`` and ``velocity[i]`` (m, m/s), ``rotor_speed[k]`` or
  ``rotor_speed[*]`` (rad/s);
- any other dotted key is a number of the scenario (``reference.frequency``,
  ``controller.limits.tilt``, ...), checked by the scenario's own schema.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from trirotor.errors import InputError

__all__ = [
    "FIXED_KEYS",
    "STATE_FIELDS",
    "Field",
    "SweepError",
    "get_number",
    "parse_field",
    "set_airframe",
]


class SweepError(InputError):
    """A sweep specification or store is invalid; the message names the field."""


STATE_FIELDS = ("roll_deg", "pitch_deg", "yaw_deg", "position", "velocity", "rotor_speed")
"""The ``state.`` fields; the last three take an index."""
FIXED_KEYS = (
    "name", "description", "airframe", "reaction", "rotor_drag", "duration", "saveat", "solver",
    "controller.kind", "reference.kind", "initial",
)  # fmt: skip
"""Scenario keys no axis may vary: the kernels, the time grid or the initial state (use
``state.`` axes) of every run of a sweep are shared."""

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+|\*)\]|\.")


@dataclass(frozen=True)
class Field:
    """A parsed field path: its namespace and the steps below it (names, indices, ``*``)."""

    path: str
    namespace: str  # "airframe", "state" or "scenario"
    steps: tuple[str | int, ...]

    @property
    def is_state(self) -> bool:
        return self.namespace == "state"


def _steps(path: str) -> tuple[str | int, ...]:
    steps: list[str | int] = []
    pos = 0
    while pos < len(path):
        m = _TOKEN.match(path, pos)
        if m is None:
            raise SweepError(f"{path}: not a field path (names, [index] or [*], joined by '.')")
        if m.group(1):
            steps.append(m.group(1))
        elif m.group(2):
            steps.append("*" if m.group(2) == "*" else int(m.group(2)))
        pos = m.end()
    return tuple(steps)


def parse_field(path: str, airframe: dict[str, Any], scenario: dict[str, Any]) -> Field:
    """The field ``path`` checked against the base airframe's dict and scenario data.

    Raises:
        SweepError: naming the path and what is valid there.
    """
    steps = _steps(path)
    head, rest = steps[0], steps[1:]
    if head == "airframe" and rest:
        _check_airframe(path, rest, airframe)
        return Field(path, "airframe", rest)
    if head == "state":
        _check_state(path, rest, len(airframe["rotors"]))
        return Field(path, "state", rest)
    if any(not isinstance(s, str) for s in steps):
        raise SweepError(f"{path}: scenario keys take no index; vary a number")
    dotted = ".".join(str(s) for s in steps)
    for fixed in FIXED_KEYS:
        if dotted == fixed or dotted.startswith(fixed + "."):
            raise SweepError(
                f"{path}: cannot be swept (every run of a sweep shares the kernels, time grid and "
                f"initial state); the fixed keys are {list(FIXED_KEYS)}; sweep initial states "
                f"with state.<field>, fields {list(STATE_FIELDS)}"
            )
    return Field(path, "scenario", steps)


_MATRICES = ("inertia", "body_drag")


def _check_airframe(path: str, steps: tuple[str | int, ...], data: Any) -> None:
    if steps[0] in _MATRICES and "*" in steps:
        if steps[1:] == ("*",):
            return  # the diagonal
        raise SweepError(f"{path}: airframe.{steps[0]} takes [i][j] or [*] (the diagonal)")
    node = data
    for i, step in enumerate(steps):
        where = "airframe" + "".join(
            f"[{s}]" if not isinstance(s, str) or s == "*" else f".{s}" for s in steps[:i]
        )
        if isinstance(node, dict):
            if not isinstance(step, str) or step not in node or step == "name":
                valid = sorted(k for k in node if k != "name")
                raise SweepError(f"{path}: {where} has no field {step!r}; valid fields are {valid}")
            node = node[step]
        elif isinstance(node, list):
            if step == "*":
                node = node[0]
            elif isinstance(step, int) and 0 <= step < len(node):
                node = node[step]
            else:
                raise SweepError(
                    f"{path}: {where} takes an index in 0..{len(node) - 1} or [*], got {step!r}"
                )
        else:
            raise SweepError(f"{path}: {where} is a number; it takes no {step!r}")
    if isinstance(node, bool) or not isinstance(node, float | int):
        raise SweepError(f"{path}: not a number of the airframe (give an index into it)")
    if steps[-1] == "handedness":
        raise SweepError(f"{path}: handedness is a sign (+1 or -1), not a sweep parameter")


def _check_state(path: str, steps: tuple[str | int, ...], n_rotors: int) -> None:
    if not steps or steps[0] not in STATE_FIELDS:
        raise SweepError(f"{path}: unknown state field; valid fields are {list(STATE_FIELDS)}")
    name = steps[0]
    if name.endswith("_deg"):
        if len(steps) != 1:
            raise SweepError(f"{path}: {name} takes no index")
        return
    size = n_rotors if name == "rotor_speed" else 3
    ok = len(steps) == 2 and (
        steps[1] == "*" or (isinstance(steps[1], int) and 0 <= steps[1] < size)
    )
    if not ok or (steps[1] == "*" and name != "rotor_speed"):
        star = " or [*]" if name == "rotor_speed" else ""
        raise SweepError(f"{path}: state.{name} takes one index in 0..{size - 1}{star}")


def set_airframe(data: dict[str, Any], steps: tuple[str | int, ...], value: float) -> None:
    """Set the airframe dict's number at ``steps`` (``rotors[*]``: every rotor, ``inertia[*]``:
    every diagonal entry; a matrix stays symmetric)."""
    if steps[0] == "rotors" and steps[1] == "*":
        for rotor in data["rotors"]:
            set_airframe(rotor, steps[2:], value)
        return
    if steps[0] == "rotors":
        set_airframe(data["rotors"][steps[1]], steps[2:], value)
        return
    if len(steps) == 2 and steps[0] in _MATRICES:
        for i in range(len(data[steps[0]])):
            data[steps[0]][i][i] = value
        return
    if len(steps) == 3 and steps[0] in _MATRICES:
        i, j = steps[1], steps[2]
        data[steps[0]][i][j] = value
        data[steps[0]][j][i] = value
        return
    node = data
    for step in steps[:-1]:
        node = node[step]
    node[steps[-1]] = value


def get_number(data: Any, steps: tuple[str | int, ...]) -> Any:
    """The number at ``steps`` (``*``: the first; a matrix's ``[*]``: its first diagonal entry),
    or None where the data has no value."""
    if len(steps) == 2 and steps[0] in _MATRICES and steps[1] == "*" and isinstance(data, dict):
        steps = (steps[0], 0, 0)
    node = data
    for step in steps:
        if isinstance(node, dict) and isinstance(step, str) and step in node:
            node = node[step]
        elif isinstance(node, list) and step == "*":
            node = node[0]
        elif isinstance(node, list) and isinstance(step, int) and step < len(node):
            node = node[step]
        else:
            return None
    return node
