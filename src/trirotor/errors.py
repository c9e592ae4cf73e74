"""The one exception type for bad input, and the one check of a number's range.

Every check of user input (airframes, scenario files, states, solver settings, controller gains,
result files, output paths) raises :class:`InputError` or a subclass, with a message that names
the field and its valid range. The command line turns exactly these into one line and exit code 2;
anything else is an internal error (exit code 1).
"""

from __future__ import annotations

import math
import numbers
from typing import Any

__all__ = ["InputError", "check_number"]


class InputError(ValueError):
    """Bad input: the message names the field and the valid range."""


def check_number(
    value: Any,
    field: str,
    *,
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = False,
    high_open: bool = False,
    integer: bool = False,
) -> float:
    """``value`` as a finite number in the interval [low, high] (open ends as asked), or
    :class:`InputError` naming ``field`` and the interval."""
    lo = "(" if low_open or low == -math.inf else "["
    hi = ")" if high_open or high == math.inf else "]"
    kind = "an integer" if integer else "a finite number"
    interval = f"{lo}{low:g}, {high:g}{hi}"
    if hasattr(value, "ndim") and getattr(value, "ndim", None) == 0 and hasattr(value, "item"):
        value = value.item()  # a 0-d numpy or JAX array
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{field}: must be {kind} in {interval}, got {value!r}")
    if integer and not float(value).is_integer():
        raise InputError(f"{field}: must be {kind} in {interval}, got {value!r}")
    x = float(value)
    below = x <= low if low_open else x < low
    above = x >= high if high_open else x > high
    if not math.isfinite(x) or below or above:
        raise InputError(f"{field}: must be {kind} in {interval}, got {value!r}")
    return int(x) if integer else x
