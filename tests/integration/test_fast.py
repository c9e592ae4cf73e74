"""The numba backend (trirotor.simulation.fast) on its own: the code generator's hoisting, flop
counts and parameter layout, the controllers it rejects, batches against single runs, and the
kernel cache.

Its comparisons with the reference implementations (QuaternionModel.F, the JAX references and
laws, the diffrax simulator) are in tests/twins/test_fast.py. The kernel cache is a temporary
folder for this test run (the kernel_cache fixture in tests/conftest.py, every test's), so the
first use compiles from nothing and the subprocess test sees exactly this run's files.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from tests.helpers import near_hover_state
from trirotor import QuaternionModel, preset
from trirotor.scenarios import load_scenario
from trirotor.simulation import simulate, simulate_ensemble
from trirotor.simulation.fast import compile_model, parameter_names, parameter_vector


def test_invariants_substitute_back_to_the_programs():
    """Hoisting only renames: every kernel expression with its derived parameters substituted
    equals the expression before, and every derived entry depends on parameters alone."""
    import sympy as sp

    from trirotor.model.newton_euler import position_terms, symbolic_model
    from trirotor.simulation.fast.codegen import Invariants

    m = symbolic_model(3, "paper", "relative")
    invariants = Invariants("p", m.parameters)
    terms = position_terms(m)
    exprs = [e for _, e in terms.assignments] + list(terms.outputs)
    hoisted = [invariants.hoist(e) for e in exprs]
    values = {s: e for s, e in invariants.derived}
    assert len(values) > 0
    assert all(e.free_symbols <= set(m.parameters) for e in values.values())
    # equal as expressions (sympy may redistribute a number over a hoisted sum on the way back)
    assert all(
        h.xreplace(values) == e or sp.expand(h.xreplace(values) - e) == 0
        for h, e in zip(hoisted, exprs, strict=True)
    )
    assert sum(sp.count_ops(h) for h in hoisted) < sum(sp.count_ops(e) for e in exprs)


def test_flop_counts_and_parameter_layout():
    kernels = compile_model(3, "physical", "absolute")
    flops = kernels.flops
    laws = {f"law_{k}" for k in range(1, len(kernels.module.LAW_NAMES))}
    assert kernels.module.LAW_NAMES == (
        "none", "RelaxedHover", "OutputZeroing", "StabilizedOutputZeroing"
    )  # fmt: skip
    assert set(flops) == {"rhs", "position_terms"} | laws
    assert all(isinstance(v, int) and v > 0 for v in flops.values())
    af = preset("paper")
    p = parameter_vector(af)
    names = parameter_names(3)
    assert len(p) == len(names) == len(kernels.module.PARAMETER_NAMES)
    assert p[names.index("m")] == pytest.approx(0.10)
    assert p[names.index("kh_2")] == pytest.approx(1.5e-7)
    q = kernels.parameters(af)
    assert q.shape == (kernels.n_parameters,) and len(q) > len(p)
    np.testing.assert_array_equal(q[: len(p)], p)
    with pytest.raises(ValueError, match="rotors"):
        kernels.parameters(preset("quadrotor"))


def test_lower_rejects_unsupported_controllers():
    from trirotor.control.base import Feedback

    with pytest.raises(ValueError, match="Feedback has no law the numba backend can trace"):
        compile_model(3, controller=Feedback(lambda t, x: x[:3]))

    class Unknown:
        pass

    with pytest.raises(ValueError, match="Unknown has no law the numba backend can trace"):
        compile_model(3, controller=Unknown())
    plant = QuaternionModel(preset("paper"))
    with pytest.raises(ValueError, match="solver: 'dopri8' is not available"):
        simulate(plant, None, np.r_[np.zeros(6), 1, 0, 0, 0, np.zeros(3), np.ones(3)], (0, 1),
                 backend="numba", solver="dopri8")  # fmt: skip
    with pytest.raises(ValueError, match="backend"):
        simulate(plant, None, np.zeros(16), (0, 1), backend="torch")


@pytest.fixture(scope="module")
def h2_spiral():
    """(plant, output zeroing, x0) of the paper's spiral on the stable-zero-dynamics airframe."""
    return load_scenario("h2-spiral").build()


# --------------------------------------------------------------------------- batches, cache


@pytest.mark.slow
def test_batch_equals_single_runs(h2_spiral, rng):
    plant, controller, x0 = h2_spiral
    x0s = np.repeat(x0[None], 3, axis=0)
    x0s[:, 0:3] += rng.normal(size=(3, 3)) * 0.2
    batch = simulate(plant, controller, x0s, (0.0, 1.0), saveat=11, backend="numba", solver="rk4",
                     dt=1e-3)  # fmt: skip
    for x, run in zip(x0s, batch, strict=True):
        single = simulate(plant, controller, x, (0.0, 1.0), saveat=11, backend="numba",
                          solver="rk4", dt=1e-3)  # fmt: skip
        np.testing.assert_array_equal(run.x, single.x)
        np.testing.assert_array_equal(run.u, single.u)
        assert run.status == single.status
    # per-run parameters: airframes that differ in their numbers, each run with its own floor
    base = preset("paper")
    airframes = [
        base,
        eqx.tree_at(lambda a: a.mass, base, jnp.asarray(0.12)),
        eqx.tree_at(lambda a: a.body_drag, base, 1.5e-2 * jnp.eye(3)),
    ]
    plants = [QuaternionModel(af) for af in airframes]
    starts = [near_hover_state(rng, af) for af in airframes]
    runs = simulate_ensemble(plants, [None] * 3, starts, (0.0, 0.5), saveat=6, backend="numba",
                             solver="rk4", dt=1e-3)  # fmt: skip
    for p, x, run in zip(plants, starts, runs, strict=True):
        single = simulate(p, None, x, (0.0, 0.5), saveat=6, backend="numba", solver="rk4", dt=1e-3)
        np.testing.assert_array_equal(run.x, single.x)


@pytest.mark.slow
def test_a_jax_start_runs_on_the_kernel_a_numpy_start_compiled(h2_spiral):
    """x0 as a JAX array (``np.asarray`` of it is read-only, another numba signature) runs on the
    serial kernel a NumPy start compiled, with the same result: no second compile of the
    integrator (about 17 s); so does ``CompiledModel.F`` of JAX arrays."""
    plant, controller, x0 = h2_spiral
    options = {"saveat": 3, "backend": "numba", "solver": "rk4", "dt": 1e-3}
    own = simulate(plant, controller, np.array(x0), (0.0, 0.01), **options)
    serial = compile_model(plant).module.simulate_runs
    signatures = list(serial.overloads)
    shared = simulate(plant, controller, jnp.asarray(x0), (0.0, 0.01), **options)
    assert list(serial.overloads) == signatures
    np.testing.assert_array_equal(shared.x, own.x)
    kernels = compile_model(plant)  # and F(x, u; p) of JAX arrays: the rhs a NumPy call compiled
    x, u, p = np.array(x0), np.array([0.01, -0.02, 0.03]), kernels.parameters(plant.airframe)
    rate = kernels.F(x, u, p)
    rhs = list(kernels.rhs.overloads)
    np.testing.assert_array_equal(kernels.F(*map(jnp.asarray, (x, u, p))), rate)
    assert list(kernels.rhs.overloads) == rhs


@pytest.mark.slow  # the second process compiles the module unless the run has (~40 s)
def test_warming_up_compiles_in_a_second_process_and_is_killed_when_left(
    kernel_cache, tmp_path, monkeypatch
):
    """The second process of ``warming_up`` (reproduce starts it with the analyses) leaves
    the per-run and lanes kernels in the run's kernel cache, each reported as soon as it
    is there; once they are cached none is started; and a caller that leaves first kills it."""
    from trirotor.simulation.fast import WARM_UP_ORDER, compile_model, warming_up
    from trirotor.simulation.fast.kernel_cache import cached_entries

    kernels = compile_model(QuaternionModel(preset("paper")))
    assert kernels.path.parent == kernel_cache

    def cached(entry: str) -> bool:
        names = [p.name for p in (kernel_cache / "__pycache__").iterdir()]
        return any(n.startswith(f"{kernels.path.stem}.{entry}-") for n in names)

    with warming_up("paper") as compiling:
        for entry, _, _ in WARM_UP_ORDER:
            compiling.wait_for(entry)
            assert cached(entry), entry
        assert compiling.wait(timeout=300) == 0
    assert [e for e, _, _ in WARM_UP_ORDER] == ["simulate_runs", "simulate_lanes"]
    assert {"simulate_runs", "simulate_lanes", "rhs"} <= cached_entries(kernels.path)
    with warming_up("paper") as cached_already:
        assert cached_already.process is None  # nothing to compile: no process
        cached_already.wait_for("simulate_lanes")  # returns at once
        assert cached_already.wait() == 0
    monkeypatch.setenv("TRIROTOR_CACHE_DIR", str(tmp_path))  # an empty cache: a process ...
    with warming_up("paper") as left:
        assert left.process is not None
    assert left.process.returncode == -signal.SIGKILL  # ... killed when its caller left


_FIRST_RUN = """
import json
import os
import shutil
import pathlib
import time
import numpy as np
from trirotor import QuaternionModel, preset
from trirotor.simulation.fast import compile_model
plant = QuaternionModel(preset("paper"))
kernels = compile_model(plant)
barrier = pathlib.Path(os.environ["BARRIER"])  # both processes call the kernel at once
(barrier / str(os.getpid())).touch()
while len(list(barrier.iterdir())) < 2:
    time.sleep(0.005)
x = np.zeros(16)
x[6], x[13:] = 1.0, 300.0
out = np.empty(16)
kernels.run("rhs", x, np.zeros(3), kernels.parameters(plant.airframe), out)
stats = kernels.module.rhs.stats
print(json.dumps({"finite": bool(np.isfinite(out).all()),
                  "misses": sum(stats.cache_misses.values()),
                  "hits": sum(stats.cache_hits.values())}))
"""


@pytest.mark.slow  # two processes import the module, and one compiles its rhs kernel (~5 s)
def test_two_processes_compile_a_module_once(tmp_path, kernel_cache):
    """Two processes that first need the same kernel at the same time, from an empty numba
    cache: one compiles it, the other waits on the entry's lock (``CompiledModel.compiled``,
    the route of every simulation) and loads what it wrote. The rhs kernel stands for every
    entry: it compiles in about a second where the integrator takes twenty, so the
    processes meet at a barrier before they call it (without the lock, both compile). The
    module's source is this run's (generated once per run), copied to a folder of its own."""
    source = compile_model(QuaternionModel(preset("paper"))).path
    shutil.copy(source, tmp_path / source.name)
    (tmp_path / "barrier").mkdir()
    env = {**os.environ, "TRIROTOR_CACHE_DIR": str(tmp_path), "BARRIER": str(tmp_path / "barrier")}
    procs = [
        subprocess.Popen([sys.executable, "-c", _FIRST_RUN], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
        for _ in range(2)
    ]  # fmt: skip
    reports = []
    for proc in procs:
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        reports.append(json.loads(out.strip().splitlines()[-1]))
    assert [r["finite"] for r in reports] == [True] * 2
    assert sorted(r["misses"] > 0 for r in reports) == [False, True], reports
    assert all(r["hits"] >= 1 for r in reports if r["misses"] == 0), reports


@pytest.mark.slow
def test_second_process_loads_the_cached_kernels(kernel_cache):
    from trirotor.simulation.fast import warm_up

    plant = QuaternionModel(preset("paper"))
    kernels = warm_up(plant)  # compiled in this process by now
    stamp = kernels.path.stat().st_mtime_ns
    script = textwrap.dedent(
        """
        import json
        from trirotor import QuaternionModel, preset
        from trirotor.simulation.fast import warm_up
        k = warm_up(QuaternionModel(preset("paper")))
        names = ("simulate_runs", "simulate_lanes", "rhs")
        stats = {n: getattr(k.module, n).stats for n in names}
        print(json.dumps({
            "path": str(k.path), "generated": k.generated,
            "hits": {n: sum(s.cache_hits.values()) for n, s in stats.items()},
            "misses": {n: sum(s.cache_misses.values()) for n, s in stats.items()},
        }))
        """
    )
    env = {**os.environ, "TRIROTOR_CACHE_DIR": str(kernel_cache)}
    done = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["path"] == str(kernels.path)
    assert report["generated"] is False  # the generated source was reused ...
    assert kernels.path.stat().st_mtime_ns == stamp  # ... untouched
    assert all(report["hits"][n] >= 1 for n in report["hits"])  # and numba loaded machine code
    assert all(report["misses"][n] == 0 for n in report["misses"])
