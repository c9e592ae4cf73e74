"""Output zeroing of your own output, on both backends: altitude and two attitude angles.

The output h = [z - z_ref, phi - phi*, theta - theta*] (altitude, roll and pitch about the
spinning hover's attitude) is written as sympy expressions of the state; its relative degree,
(3, 2, 2) from motor torque, is found at the hover, and the same law runs in JAX (diffrax) and on
the numba fast path, whose kernel is generated from it. The script prints the relative degree and
the largest difference between the two runs' states.

Run: ``python examples/custom_output.py``
"""

from __future__ import annotations

import numpy as np

import trirotor as tr


def main(duration: float = 5.0, climb: float = 0.5) -> dict[str, float]:
    model = tr.QuaternionModel(tr.preset("stable"))
    hover = tr.find_relative_equilibrium(model)
    s = tr.state_symbols(model.n_inputs)
    phi, theta, _ = s.euler
    output = tr.SymbolicOutput(
        [s.xi[2] - climb, phi - hover.attitude[0], theta - hover.attitude[1]], s
    )
    x0 = np.asarray(hover.quaternion_state)
    controller = tr.output_zeroing(model, output, x0, weights=(1.0, 1.0, 1.0))
    runs = {
        backend: tr.simulate(
            model, controller, x0, (0.0, duration), solver="rk4", dt=1e-3, backend=backend
        )
        for backend in ("jax", "numba")
    }
    jax_run, fast_run = runs["jax"], runs["numba"]
    difference = float(np.abs(jax_run.x - fast_run.x).max())
    result = {
        "degrees": controller.degrees,
        "status_jax": jax_run.status,
        "status_numba": fast_run.status,
        "final_altitude_error": float(jax_run.output[-1, 0]),
        "largest_state_difference": difference,
    }
    print(f"relative degree {controller.degrees}")
    print(f"jax: {jax_run.status}, numba: {fast_run.status}")
    print(f"altitude error after {duration} s: {result['final_altitude_error']:.3e} m")
    print(f"largest state difference between the backends: {difference:.3e}")
    return result


if __name__ == "__main__":
    main()
