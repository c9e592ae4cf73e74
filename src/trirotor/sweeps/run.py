"""``sweep``: a spec's runs as Dask tasks (one per chunk) on an embedded ``LocalCluster`` or an
existing cluster, each finished chunk written to the Zarr store; ``resume`` runs only the chunks
the store lacks."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr
from tqdm import tqdm

from trirotor.scenarios import ScenarioError, Setup
from trirotor.simulation import simulate_ensemble
from trirotor.sweeps.chunk import run_chunk
from trirotor.sweeps.fields import SweepError
from trirotor.sweeps.plan import Plan, make_plan
from trirotor.sweeps.spec import SweepSpec, load_spec

if TYPE_CHECKING:
    from distributed import Client
from trirotor.sweeps.store import SweepStore, open_sweep

__all__ = ["WORKER_ENV", "sweep"]

WORKER_ENV = {"NUMBA_NUM_THREADS": "1"}
"""The embedded cluster's worker environment: each single-threaded worker process runs its
chunk's lanes kernel on one numba thread (the workers share the cores between them)."""


def _identity(value: Plan | Setup | None) -> Plan | Setup | None:
    return value


def _warm_up(plan: Plan) -> Setup:
    """The nominal setup, and its kernels compiled (or loaded) here, into the disk cache the
    workers load them from."""
    try:
        setup = plan.scenario.setup()
    except ScenarioError as exc:
        raise SweepError(f"scenario: {exc}") from None
    data = plan.scenario.data
    span = (0.0, min(float(data["duration"]), 0.01))
    simulate_ensemble(  # two runs: the batch kernel (lanes at a fixed RK4 step)
        [setup.model] * 2, [setup.controller] * 2, np.stack([setup.x0] * 2), span, saveat=2,
        backend="numba", **dict(data.get("solver", {})),
    )  # fmt: skip
    return setup


@contextlib.contextmanager
def _client(scheduler: str | None, workers: int | None) -> Iterator[Client]:
    from distributed import Client, LocalCluster  # a sweep in process needs no Dask (0.4 s)

    if scheduler is not None:
        with Client(scheduler) as client:
            yield client
        return
    with (
        LocalCluster(
            n_workers=workers, threads_per_worker=1, host="127.0.0.1",
            dashboard_address="127.0.0.1:0", env=WORKER_ENV,
        ) as cluster,
        Client(cluster) as client,
    ):  # fmt: skip
        yield client


def _dashboard(client: Client) -> str:
    services = client.scheduler_info().get("services", {})
    return client.dashboard_link if "dashboard" in services else "none"


Results = Iterator[tuple[tuple[int, ...], dict[str, np.ndarray]]]


@contextlib.contextmanager
def _on_dask(
    plan: Plan, chunks: list[tuple[int, ...]], base: Setup | None, scheduler: str | None,
    workers: int | None,
) -> Iterator[tuple[str, Results]]:  # fmt: skip
    """The chunks as Dask tasks: (the dashboard's address, each finished chunk's metrics)."""
    from distributed import as_completed

    with _client(scheduler, workers) as client:
        prefix = f"trirotor-sweep-{plan.token}"
        plan_future = client.submit(_identity, plan, key=f"{prefix}-plan")
        base_future = client.submit(_identity, base, key=f"{prefix}-setup")
        futures = {
            client.submit(
                run_chunk, plan_future, c, base_future, key=f"{prefix}-{'-'.join(map(str, c))}"
            ): c
            for c in chunks
        }
        try:
            yield _dashboard(client), ((futures[f], f.result()) for f in as_completed(futures))
        finally:
            client.cancel(list(futures))


@contextlib.contextmanager
def _in_process(
    plan: Plan, chunks: list[tuple[int, ...]], base: Setup | None
) -> Iterator[tuple[str, Results]]:
    """The chunks one after the other in this process (the batch kernel uses every core)."""
    yield "none: in this process", ((c, run_chunk(plan, c, base)) for c in chunks)


def sweep(
    spec: SweepSpec | str | os.PathLike[str],
    out: str | os.PathLike[str] | None = None,
    *,
    scheduler: str | None = None,
    resume: bool = False,
    workers: int | None = None,
    progress: bool = False,
) -> xr.Dataset:
    """Run a sweep and return its store as an :class:`xarray.Dataset`.

    Args:
        spec: a :class:`SweepSpec` or a spec TOML file (:mod:`trirotor.sweeps.spec`).
        out: the Zarr store (default ``<name>.zarr``); it must not exist unless ``resume``.
        scheduler: a Dask scheduler's address; default an embedded ``LocalCluster`` on
            127.0.0.1 with ``workers`` single-threaded worker processes.
        resume: continue the store at ``out``: only the chunks it lacks are run; a store of
            another spec is refused, naming the difference, and left as it is.
        workers: 0 runs the chunks in this process, no cluster (the numba batch kernel uses
            every core; what ``trirotor reproduce`` does).
        progress: a progress bar (runs done, runs per second, the dashboard's address).

    Raises:
        SweepError: the spec or the store is invalid (nothing is run or written).
    """
    if workers is not None and (workers < 0 or (workers == 0 and scheduler is not None)):
        raise SweepError(
            f"workers: {workers}; give >= 1 worker processes for the embedded LocalCluster, or "
            "0 (no cluster: the chunks run in this process) without a scheduler"
        )
    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    plan = make_plan(spec)
    out = Path(out) if out is not None else Path(f"{spec.name}.zarr")
    store: SweepStore | None = None
    if resume:
        store = SweepStore.resume(out, plan)
        done = store.done().ravel()
        if done.all():
            return open_sweep(out)
    else:
        SweepStore.check_new(out)  # before the warm-up's compile
        done = np.zeros(int(np.prod(plan.grid)), dtype=bool)
    setup = _warm_up(plan)
    chunks = [c for c, d in zip(plan.chunks(), done, strict=True) if not d]
    sizes = {c: int(np.prod([s.stop - s.start for s in plan.region(c)])) for c in chunks}
    base = None if plan.parameter_dims else setup
    runner = (
        _in_process(plan, chunks, base)
        if workers == 0
        else _on_dask(plan, chunks, base, scheduler, workers)
    )
    with runner as (dashboard, results):  # the chunks are running: the new store meanwhile
        if store is None:
            store = SweepStore.create(out, plan, n_states=len(setup.x0))
        bar = tqdm(
            total=plan.runs, initial=plan.runs - sum(sizes.values()), unit="run",
            desc=f"{spec.name} (dashboard {dashboard})", disable=not progress, smoothing=0.1,
        )  # fmt: skip
        try:
            for chunk, values in results:
                store.write(chunk, values)
                bar.update(sizes[chunk])
        finally:
            bar.close()
    return open_sweep(out)
