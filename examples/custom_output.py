"""Output zeroing of your own output, on both backends: altitude and two attitude angles.

The output h = [z - z_ref, phi - phi*, theta - theta*] (altitude, and roll and pitch about the
spinning hover's attitude) is written as sympy expressions of the state and of R; its relative
degree, (3, 2, 2) from motor torque, is found at the hover, and the same law runs in JAX
(diffrax) and on the numba fast path, whose kernel is generated from it. The script prints the
relative degree and the largest difference between the two runs' states.

Run: ``python examples/custom_output.py``
"""

from __future__ import annotations

import numpy as np

import trirotor as tr


def altitude_and_attitude(model: tr.QuaternionModel, hover, climb: float) -> tr.SymbolicOutput:
    """h = [z - climb, phi - phi*, theta - theta*] about the hover's attitude (phi*, theta*)."""
    s = tr.state_symbols(model.n_inputs)
    phi, theta, _ = s.euler
    return tr.SymbolicOutput(
        [s.xi[2] - climb, phi - hover.attitude[0], theta - hover.attitude[1]], s
    )


def design(climb: float = 0.5) -> tuple[tr.QuaternionModel, tr.OutputZeroing, np.ndarray]:
    """(model, controller, initial state at the hover) on the stable trirotor."""
    model = tr.QuaternionModel(tr.preset("stable"))
    hover = tr.find_relative_equilibrium(model)
    x0 = np.asarray(hover.quaternion_state)
    controller = tr.output_zeroing(model, altitude_and_attitude(model, hover, climb), x0)
    return model, controller, x0


def main(duration: float = 5.0) -> dict:
    model, controller, x0 = design()
    runs = {
        backend: tr.simulate(
            model, controller, x0, (0.0, duration), solver="rk4", dt=1e-3, backend=backend
        )
        for backend in ("jax", "numba")
    }
    jax_run, fast_run = runs["jax"], runs["numba"]
    result = {
        "degrees": controller.degrees,
        "status": (jax_run.status, fast_run.status),
        "final_altitude_error": float(jax_run.output[-1, 0]),
        "largest_state_difference": float(np.abs(jax_run.x - fast_run.x).max()),
    }
    print(f"relative degree {result['degrees']}")
    print(f"jax: {jax_run.status}, numba: {fast_run.status}")
    print(f"altitude error after {duration} s: {result['final_altitude_error']:.3e} m")
    print(
        f"largest state difference between the backends: {result['largest_state_difference']:.3e}"
    )
    return result


if __name__ == "__main__":
    main()
