"""The paper's experiments as data: scenario TOML files, loaded, overridden, built and run.

A scenario names the airframe and conventions, the reference (set-point h1, spiral h2, circle h3,
optionally switched), the controller weights, the initial state (the airframe's spinning hover,
moved and tilted), the duration and the solver, and optionally a rotor fault (``[fault]``) and
the supervisor that recovers from it (``controller.kind = "recovery"``; docs/failure.md). The
shipped ones live in ``trirotor/scenarios/`` (``list_scenarios()``); any file with the same keys
works.
"""

from __future__ import annotations

import copy
import os
import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np

from trirotor.analysis.equilibria import Equilibrium, find_relative_equilibrium
from trirotor.analysis.failure import check_failed
from trirotor.control.faults import Faulted, Supervisor, stopped_motors
from trirotor.control.output_zeroing import check_gains, output_zeroing
from trirotor.control.outputs import PositionOutput
from trirotor.control.recovery import RecoveryDesign, recovery_hover
from trirotor.control.references import Circle, Reference, SetPoint, Spiral, Switched
from trirotor.control.relaxed_hover import (
    BrysonLimits,
    Design,
    relaxed_hover,
    stabilized_output_zeroing,
)
from trirotor.errors import InputError, check_number
from trirotor.model.airframe import Airframe, resolve_airframe
from trirotor.model.conventions import REACTIONS, ROTOR_DRAGS, Conventions
from trirotor.model.dynamics import QuaternionModel
from trirotor.model.faults import Fault, LossOfEffectiveness, PropellerLost
from trirotor.model.rotation import quaternion_from_euler
from trirotor.simulation import simulate
from trirotor.simulation.runs import options_of
from trirotor.trajectory import Trajectory

__all__ = ["Scenario", "ScenarioError", "Setup", "list_scenarios", "load_scenario"]


class ScenarioError(InputError):
    """A scenario file or override is invalid; the message names the key."""


_SCHEMA: dict[str, Any] = {
    "name": str, "description": str, "airframe": str, "reaction": str, "rotor_drag": str,
    "duration": float, "saveat": int,
    "reference": {
        "kind": str, "center": list, "radius": float, "frequency": float, "rho": float,
        "delta": float,
        "switch": {"time": float, "center": list, "shaping": str, "duration": float},
    },
    "controller": {
        "kind": str, "weights": list, "poles": list, "input_weight": float, "max_error": float,
        "delay": float,
        "limits": {
            "position": float, "velocity": float, "tilt": float, "tilt_rate": float,
            "yaw_rate": float, "rotor_speed_fraction": float, "torque_fraction": float,
            "jerk": float,
        },
    },
    "initial": {"position": list, "velocity": list, "tilt_deg": list, "spinning": bool},
    "fault": {"kind": str, "rotors": list, "time": float, "torque": float, "factor": float},
    "solver": {
        "solver": str, "rtol": float, "atol": float, "dt": float, "max_steps": int,
        "rotor_margin": float,
    },
}  # fmt: skip
_REQUIRED = ("name", "airframe", "duration", "reference")
_MOTOR_FAULTS = ("stopped", "stuck")
"""Fault kinds that act in the law (:class:`~trirotor.control.faults.MotorFault`); the others
change the plant (:mod:`trirotor.model.faults`)."""
_TORQUE_LAWS = ("relaxed_hover", "recovery")
"""Controller kinds whose laws give torques directly, which a motor fault needs."""
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")


def _check(data: dict[str, Any], schema: dict[str, Any], where: str) -> None:
    for key, value in data.items():
        path = f"{where}{key}"
        if key not in schema:
            raise ScenarioError(f"{path}: unknown key; valid keys here are {sorted(schema)}")
        kind = schema[key]
        if isinstance(kind, dict):
            if not isinstance(value, dict):
                raise ScenarioError(f"{path}: expected a table")
            _check(value, kind, path + ".")
        elif kind is float and isinstance(value, int) and not isinstance(value, bool):
            continue
        elif kind is bool:
            if not isinstance(value, bool):
                raise ScenarioError(f"{path}: expected true or false, got {value!r}")
        elif not isinstance(value, kind) or isinstance(value, bool):
            raise ScenarioError(f"{path}: expected {kind.__name__}, got {value!r}")


def _vector(value: Any, key: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(f"{key}: expected 3 finite numbers, got {value!r}") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ScenarioError(f"{key}: expected 3 finite numbers, got {value!r}")
    return arr


@dataclass(frozen=True)
class Setup:
    """What :meth:`Scenario.setup` builds."""

    model: QuaternionModel
    controller: Any
    x0: np.ndarray
    hover: Equilibrium
    design: Design | None
    """The relaxed-hover / stabilized-output-zeroing design (for ``recovery``, the nominal
    law's); None for output zeroing."""
    recovery: RecoveryDesign | None = None
    """The recovery law's design (``controller.kind = "recovery"``)."""
    faults: tuple[Fault, ...] = ()
    """The plant faults of the run (``fault.kind`` propeller_lost, loss_of_effectiveness)."""


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario; :meth:`run` simulates it."""

    data: dict[str, Any]
    source: str

    @property
    def name(self) -> str:
        return self.data["name"]

    def with_overrides(self, overrides: dict[str, Any]) -> Scenario:
        """A copy with dotted keys set, e.g. ``{"reference.frequency": 0.5}``."""
        data = copy.deepcopy(self.data)
        for dotted, value in overrides.items():
            *parents, leaf = dotted.split(".")
            node = data
            for p in parents:
                node = node.setdefault(p, {})
                if not isinstance(node, dict):
                    raise ScenarioError(f"{dotted}: {p} is not a table")
            node[leaf] = value
        return _validated(data, f"{self.source} (with overrides)")

    def reference(self) -> Reference:
        r = self.data["reference"]
        kind = r.get("kind", "setpoint")
        center = _vector(r.get("center", [0.0, 0.0, 0.0]), "reference.center")

        def build(c: np.ndarray) -> Reference:
            if kind == "setpoint":
                return SetPoint(c)
            if kind == "spiral":
                return Spiral(
                    c,
                    r.get("radius", 0.5),
                    r.get("frequency", 0.2),
                    r.get("rho", 0.5),
                    r.get("delta", 10.0),
                )
            if kind == "circle":
                return Circle(c, r.get("radius", 0.5), r.get("frequency", 0.2))
            raise ScenarioError(f"reference.kind: must be setpoint, spiral or circle, got {kind!r}")

        ref = build(center)
        if "switch" in r:
            s = r["switch"]
            after = build(_vector(s.get("center", center), "reference.switch.center"))
            try:
                ref = Switched(
                    ref,
                    after,
                    s.get("time", 50.0),
                    shaping=s.get("shaping", "step"),
                    duration=s.get("duration", 10.0),
                )
            except ValueError as exc:
                raise ScenarioError(f"reference.switch.{exc}") from None
        return ref

    def build(self) -> tuple[QuaternionModel, Any, np.ndarray]:
        """(plant, controller, x0): x0 is the airframe's spinning hover, moved and tilted."""
        setup = self.setup()
        return setup.model, setup.controller, setup.x0

    def setup(self, airframe: Airframe | None = None) -> Setup:
        """Plant, controller, initial state and, for the hover-stabilizing kinds, the design
        (linearization and closed-loop spectrum); ``airframe`` replaces the scenario's own (a
        sweep's parameter point)."""
        d = self.data
        af = airframe if airframe is not None else resolve_airframe(d["airframe"])
        try:
            conventions = Conventions(
                d.get("reaction", "physical"), d.get("rotor_drag", "absolute")
            )
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
        model = QuaternionModel.from_conventions(af, conventions)
        hover = find_relative_equilibrium(model)
        if not hover.exists:
            raise ScenarioError(f"airframe {af.name!r}: {hover.message}")
        init = d.get("initial", {})
        tilt = np.radians(_vector(init.get("tilt_deg", [0.0, 0.0, 0.0]), "initial.tilt_deg"))
        eta = np.array([*hover.attitude, 0.0]) + tilt
        x0 = np.array(hover.quaternion_state)
        x0[0:3] = _vector(init.get("position", [0.0, 0.0, 0.0]), "initial.position")
        x0[3:6] = _vector(init.get("velocity", [0.0, 0.0, 0.0]), "initial.velocity")
        x0[6:10] = np.asarray(quaternion_from_euler(jnp.asarray(eta)))
        if not init.get("spinning", True):
            x0[10:13] = 0.0  # start without the hover's spin
        c = d.get("controller", {})
        kind = c.get("kind", "output_zeroing")
        reference = self.reference()
        design = recovery = None
        fault = d.get("fault")
        if kind == "recovery":  # first: where no hover remains, say so before other work
            try:
                recovery = recovery_hover(model, fault["rotors"], reference)
            except ValueError as exc:
                raise ScenarioError(f"fault.rotors: {exc}") from None
        if kind == "output_zeroing":
            try:
                controller = output_zeroing(
                    model,
                    PositionOutput(reference),
                    jnp.asarray(x0),
                    weights=c.get("weights"),
                    poles=c.get("poles"),
                    input_weight=c.get("input_weight", 1.0),
                )
            except InputError as exc:
                raise ScenarioError(f"controller.{exc}") from None
        elif kind in ("relaxed_hover", "stabilized_output_zeroing", "recovery"):
            make = (
                stabilized_output_zeroing if kind == "stabilized_output_zeroing" else relaxed_hover
            )
            design = make(
                model,
                reference,
                limits=BrysonLimits(**c.get("limits", {})),
                max_error=c.get("max_error", 3.0),
                equilibrium=hover,
            )
            controller = design.controller
        else:
            raise ScenarioError(
                "controller.kind: must be output_zeroing, relaxed_hover, "
                f"stabilized_output_zeroing or recovery, got {kind!r}"
            )
        if recovery is not None:
            controller = Supervisor(
                reference=reference,
                nominal=controller,
                recovery=recovery.controller,
                switch_time=fault["time"] + c.get("delay", 0.05),
            )
        if fault is not None and fault["kind"] in _MOTOR_FAULTS:
            held = [fault.get("torque", 0.0)] * model.n_inputs
            motors = stopped_motors(model.n_inputs, fault["rotors"], fault["time"], held)
            controller = Faulted(controller, motors)
        return Setup(model, controller, x0, hover, design, recovery, _plant_faults(fault))

    def run(
        self, *, progress: bool = False, backend: str = "jax", setup: Setup | None = None
    ) -> Trajectory:
        """Simulate the scenario (``backend`` as in :func:`~trirotor.simulation.simulate`);
        ``setup`` reuses a :meth:`setup` made before."""
        setup = setup or self.setup()
        model, controller, x0 = setup.model, setup.controller, setup.x0
        d = self.data
        fault = {"fault": d["fault"]} if "fault" in d else {}
        return simulate(
            model,
            controller,
            x0,
            (0.0, float(d["duration"])),
            saveat=int(d.get("saveat", 1001)),
            progress=progress,
            backend=backend,
            settings={"scenario": self.name, "source": self.source, **fault},
            faults=setup.faults,
            **dict(d.get("solver", {})),
        )


def _plant_faults(fault: dict[str, Any] | None) -> tuple[Fault, ...]:
    """The ``[fault]`` table's plant faults, one per failed rotor (none for a motor fault)."""
    if fault is None or fault["kind"] in _MOTOR_FAULTS:
        return ()
    if fault["kind"] == "propeller_lost":
        return tuple(PropellerLost(i, fault["time"]) for i in fault["rotors"])
    return tuple(LossOfEffectiveness(i, fault["time"], fault["factor"]) for i in fault["rotors"])


def _validated(data: dict[str, Any], source: str) -> Scenario:
    _check(data, _SCHEMA, "")
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise ScenarioError(f"{source}: missing key(s) {missing}")
    try:
        _check_values(data)
    except ScenarioError:
        raise
    except InputError as exc:
        raise ScenarioError(f"{exc}") from None
    return Scenario(data=data, source=source)


_CHOICES = {
    ("reaction",): REACTIONS, ("rotor_drag",): ROTOR_DRAGS,
    ("reference", "kind"): ("setpoint", "spiral", "circle"),
    ("reference", "switch", "shaping"): ("step", "minimum_jerk"),
    ("controller", "kind"): (
        "output_zeroing", "relaxed_hover", "stabilized_output_zeroing", "recovery",
    ),
    ("fault", "kind"): (*_MOTOR_FAULTS, "propeller_lost", "loss_of_effectiveness"),
}  # fmt: skip
_INF = float("inf")
_NUMBERS = {
    ("duration",): (0.0, 1e9, True), ("saveat",): (2, 1e7, False),
    ("reference", "radius"): (0.0, 1e6, False), ("reference", "frequency"): (-1e3, 1e3, False),
    ("reference", "rho"): (-1e6, 1e6, False), ("reference", "delta"): (-1e9, 1e9, False),
    ("reference", "switch", "time"): (-1e9, 1e9, False),
    ("reference", "switch", "duration"): (0.0, 1e9, True),
    ("controller", "max_error"): (0.0, 1e6, True), ("controller", "delay"): (0.0, 1e9, False),
}  # fmt: skip
"""Valid ranges of the scenario's own numbers: (low, high, low end open)."""
_VECTORS = (("reference", "center"), ("reference", "switch", "center"), ("initial", "position"),
            ("initial", "velocity"), ("initial", "tilt_deg"))  # fmt: skip


def _get(data: dict[str, Any], keys: tuple[str, ...]) -> Any:
    for k in keys:
        if not isinstance(data, dict) or k not in data:
            return None
        data = data[k]
    return data


def _check_values(data: dict[str, Any]) -> None:
    """Every value in its range before any work: names, choices, numbers, vectors, the airframe,
    the controller's gains and limits, the solver options (each by its own library check)."""
    if not _NAME.fullmatch(data["name"]):
        raise ScenarioError(
            f"name: must be letters, digits, '.', '_' or '-' (it names the output file), got "
            f"{data['name']!r}"
        )
    for keys, choices in _CHOICES.items():
        value = _get(data, keys)
        if value is not None and value not in choices:
            raise ScenarioError(f"{'.'.join(keys)}: must be one of {list(choices)}, got {value!r}")
    for keys, (low, high, low_open) in _NUMBERS.items():
        value = _get(data, keys)
        if value is not None:
            check_number(
                value, ".".join(keys), low=low, high=high, low_open=low_open,
                integer=keys == ("saveat",),
            )  # fmt: skip
    for keys in _VECTORS:
        value = _get(data, keys)
        if value is not None:
            _vector(value, ".".join(keys))
    _check_fault(data, resolve_airframe(data["airframe"]).n_rotors)
    c = data.get("controller", {})
    try:
        check_gains(c.get("weights"), c.get("poles"), c.get("input_weight", 1.0))
        BrysonLimits(**c.get("limits", {}))
    except InputError as exc:
        raise ScenarioError(f"controller.{exc}") from None
    try:
        options_of(data.get("solver", {}))
    except InputError as exc:
        raise ScenarioError(f"solver.{exc}") from None


_FAULT_EXTRAS = {"stuck": "torque", "loss_of_effectiveness": "factor"}
"""The ``[fault]`` key each kind needs besides kind, rotors and time (no other kind takes it)."""


def _check_fault(data: dict[str, Any], n_rotors: int) -> None:
    """The ``[fault]`` table against the airframe's rotors, the duration and the controller."""
    kind = _get(data, ("controller", "kind")) or "output_zeroing"
    if kind != "recovery" and _get(data, ("controller", "delay")) is not None:
        raise ScenarioError(
            "controller.delay: only controller.kind = 'recovery' has a detection delay"
        )
    f = data.get("fault")
    if f is None:
        if kind == "recovery":
            raise ScenarioError(
                "controller.kind: 'recovery' needs a [fault] table (what it recovers from)"
            )
        return
    extra = _FAULT_EXTRAS.get(f.get("kind", ""))
    for key in ("kind", "rotors", "time", *([extra] if extra else [])):
        if key not in f:
            raise ScenarioError(
                f"fault.{key}: missing; a [fault] table needs kind, rotors and time (and torque "
                "for a stuck motor, factor for a loss of effectiveness)"
            )
    for k, key in _FAULT_EXTRAS.items():
        if key in f and f["kind"] != k:
            raise ScenarioError(f"fault.{key}: only a {k} fault takes it, not {f['kind']!r}")
    rotors = f["rotors"]
    if not all(isinstance(i, int) and not isinstance(i, bool) for i in rotors):
        raise ScenarioError(
            f"fault.rotors: expected rotor numbers in 1..{n_rotors} (1-based), got {rotors!r}"
        )
    try:
        check_failed(n_rotors, rotors)
    except InputError as exc:
        raise ScenarioError(f"fault.rotors: {str(exc).removeprefix('failed: ')}") from None
    check_number(f["time"], "fault.time (s)", low=0.0, high=float(data["duration"]), high_open=True)
    if "torque" in f:
        check_number(f["torque"], "fault.torque (N m)")
    if "factor" in f:
        check_number(f["factor"], "fault.factor", low=0.0, high=1.0, low_open=True, high_open=True)
    if f["kind"] in _MOTOR_FAULTS and kind not in _TORQUE_LAWS:
        raise ScenarioError(
            f"fault.kind: a {f['kind']} motor acts on commanded torques, which controller.kind "
            f"{kind!r} does not give; use one of {list(_TORQUE_LAWS)}"
        )


def _shipped() -> dict[str, Path]:
    folder = resources.files("trirotor.scenarios")
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if str(p).endswith(".toml")}


def list_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package."""
    return sorted(_shipped())


def load_scenario(spec: str | os.PathLike[str]) -> Scenario:
    """A shipped scenario by name, or a scenario TOML file."""
    shipped = _shipped()
    path = shipped.get(str(spec), Path(spec))
    if not path.exists():
        raise ScenarioError(
            f"scenario {str(spec)!r}: neither a shipped scenario ({sorted(shipped)}) nor a file"
        )
    if path.is_dir():
        raise ScenarioError(f"scenario {str(spec)!r}: is a folder; give a scenario TOML file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read scenario file: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a scenario TOML file (not UTF-8 text)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    return _validated(data, str(path))
