"""Rotor-failure recovery of the quadrotor, as issue 15 states its acceptance.

Hovering on the nominal LQR, rotor 1 (or rotors 1 and 3) stops at t_f; after a detection delay
the supervisor switches to the gain-scheduled recovery of trirotor.control.recovery, which
holds position while the spin builds. A run *recovers* when it completes, holds the position
within 0.5 m from t_f + 5 s to t_f + 8 s, and no working rotor's thrust goes negative. The
Monte Carlo draws t_f uniform in [1, 2] s, the delay uniform in [0, 100] ms and an initial
attitude perturbation of up to 5 deg about a uniformly random axis (seeded), and prints the
recovered fraction and the worst hold error.

The runs fly on the numba kernels (``--backend numba``, the default): the supervised law's kernel
module is compiled on a machine's first run (about 45 s) and loaded from its cache after, when
the 100 runs take about 3 s; ``--backend jax`` flies them as one vmapped diffrax solve (about
15 s in every process, compile included).

Run: ``python examples/rotor_failure_recovery.py [--runs 100] [--failed 1] [--seed 0]
[--backend numba|jax]``
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

import trirotor as tr
from trirotor.control.faults import Faulted, Supervisor, stopped_motors
from trirotor.control.recovery import RecoveryDesign, recovery_hover
from trirotor.control.relaxed_hover import Design, relaxed_hover
from trirotor.simulation import simulate_ensemble

HOLD = 0.5
"""Largest position error (m) of a recovered run from t_f + SETTLE to t_f + UNTIL."""
SETTLE, UNTIL = 5.0, 8.0


@dataclass(frozen=True)
class Case:
    """One run: failure time t_f (s), detection delay (s), initial attitude (quaternion)."""

    t_f: float
    delay: float
    attitude: np.ndarray


@dataclass(frozen=True)
class Outcome:
    """What a run did: its status, hold error (m), least working thrust (N), final spin."""

    case: Case
    status: str
    hold_error: float
    least_thrust: float
    spin: float

    @property
    def recovered(self) -> bool:
        return self.status == "completed" and self.hold_error < HOLD and self.least_thrust >= 0


def designs(
    failed: list[int],
) -> tuple[tr.QuaternionModel, Design, RecoveryDesign]:
    """The quadrotor, its nominal hover LQR and the recovery for rotors ``failed`` stopped."""
    model = tr.QuaternionModel(tr.preset("quadrotor"))
    return model, relaxed_hover(model), recovery_hover(model, failed)


def fly(
    model: tr.QuaternionModel,
    nominal: Design,
    recovery: RecoveryDesign,
    cases: list[Case],
    *,
    samples_per_second: int = 20,
    backend: str = "numba",
) -> tuple[list[Outcome], list[tr.Trajectory]]:
    """Every case in one ensemble call on ``backend``, from the nominal hover tilted to the
    case's attitude."""
    failed = list(recovery.analysis.failed)
    laws = [
        Faulted(
            Supervisor(
                reference=nominal.controller.reference,
                nominal=nominal.controller,
                recovery=recovery.controller,
                switch_time=c.t_f + c.delay,
            ),
            stopped_motors(model.n_inputs, failed, c.t_f),
        )
        for c in cases
    ]
    x0 = np.tile(nominal.equilibrium.quaternion_state, (len(cases), 1))
    x0[:, 6:10] = [c.attitude for c in cases]
    t_end = max(c.t_f for c in cases) + UNTIL
    runs = simulate_ensemble(
        [model] * len(cases),
        laws,
        x0,
        (0.0, t_end),
        saveat=round(t_end * samples_per_second) + 1,
        rotor_margin=1e-12,
        backend=backend,
    )
    working = [i for i in range(model.n_inputs) if i + 1 not in recovery.stopped]
    return [_outcome(model, run, c, working) for run, c in zip(runs, cases, strict=True)], runs


def _outcome(model: tr.QuaternionModel, run: tr.Trajectory, case: Case, working) -> Outcome:
    t, x = np.asarray(run.t), np.asarray(run.x)
    held = (t >= case.t_f + SETTLE) & (t <= case.t_f + UNTIL)
    error = float(np.linalg.norm(x[held, 0:3], axis=1).max()) if held.any() else np.inf
    thrust = np.asarray(model.thrusts(x[:, 13:]))[:, working]
    return Outcome(case, run.status, error, float(thrust.min()), float(x[-1, 12]))


def draw_cases(runs: int, seed: int) -> list[Case]:
    """t_f ~ U[1, 2] s, delay ~ U[0, 0.1] s, attitude: up to 5 deg about a random axis."""
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(runs):
        axis = rng.normal(size=3)
        angle = np.radians(5.0) * rng.uniform()
        attitude = np.concatenate(
            [[np.cos(angle / 2)], np.sin(angle / 2) * axis / np.linalg.norm(axis)]
        )
        cases.append(Case(1.0 + rng.uniform(), 0.1 * rng.uniform(), attitude))
    return cases


def main(argv: list[str] | None = None) -> list[Outcome]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--failed", default="1", help="rotors stopped, 1-based, e.g. 1 or 1,3")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--backend", choices=("numba", "jax"), default="numba")
    args = parser.parse_args(argv)
    failed = [int(i) for i in args.failed.split(",")]
    model, nominal, recovery = designs(failed)
    outcomes, _ = fly(
        model, nominal, recovery, draw_cases(args.runs, args.seed), backend=args.backend
    )
    ok = sum(o.recovered for o in outcomes)
    worst = max(o.hold_error for o in outcomes)
    print(
        f"rotors {failed} failed: {ok}/{len(outcomes)} recovered ({ok / len(outcomes):.0%}); "
        f"worst hold error {worst:.3f} m (limit {HOLD} m, from t_f + {SETTLE:g} s to "
        f"t_f + {UNTIL:g} s); least working thrust {min(o.least_thrust for o in outcomes):.4f} N"
    )
    return outcomes


if __name__ == "__main__":
    main()
