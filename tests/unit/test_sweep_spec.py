"""Sweep specs: TOML and dataclasses agree, every bad spec is refused before any work, naming
the field, and a store refuses a spec that is not its own without being touched. Nothing here
compiles a kernel or runs a simulation."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from trirotor.cli import app
from trirotor.sweeps import Grid, Metrics, Random, SweepError, SweepSpec, Values, spec_from_toml
from trirotor.sweeps.plan import make_plan
from trirotor.sweeps.store import SweepStore, open_sweep

ROOT = Path(__file__).resolve().parents[2]

BASE = """
name = "t"
scenario = "relaxed-hover"
runs_per_chunk = 6

[overrides]
duration = 2.0
saveat = 201
"""

AXES = """
[[axes]]
field = "state.roll_deg"
start = -20.0
stop = 20.0
num = 3

[[axes]]
name = "inertia_error"
fields = ["airframe.inertia[0][0]", "airframe.inertia[1][1]", "airframe.inertia[2][2]"]
samples = 4
seed = 3
relative = 0.2

[[axes]]
field = "airframe.rotors[*].drag"
values = [1.8e-6, 3.6e-6]

[metrics]
keep = ["status", "final_tilt_deg", "outcome"]
trajectory_samples = 11
"""


def test_toml_and_dataclasses_are_the_same_spec():
    spec = spec_from_toml(BASE + AXES)
    same = SweepSpec(
        scenario="relaxed-hover",
        axes=(
            Grid("state.roll_deg", -20.0, 20.0, 3),
            Random(
                ("airframe.inertia[0][0]", "airframe.inertia[1][1]", "airframe.inertia[2][2]"),
                samples=4, seed=3, relative=0.2, name="inertia_error",
            ),
            Values("airframe.rotors[*].drag", (1.8e-6, 3.6e-6)),
        ),
        overrides={"duration": 2.0, "saveat": 201},
        metrics=Metrics(keep=("status", "final_tilt_deg", "outcome"), trajectory_samples=11),
        runs_per_chunk=6,
        name="t",
    )  # fmt: skip
    assert spec == same
    assert spec_from_toml(spec.to_toml()) == spec


def test_the_plan_orders_parameters_first_and_draws_seeded_samples():
    plan = make_plan(spec_from_toml(BASE + AXES))
    assert [d.name for d in plan.dims] == ["inertia_error", "drag", "roll_deg"]
    assert plan.shape == (4, 2, 3) and plan.runs == 24
    assert plan.chunk_shape == (1, 2, 3) and plan.grid == (4, 1, 1)
    J = plan.dims[0].values
    assert np.all(np.abs(J / 5e-4 - 1) <= 0.2) and len(np.unique(J)) == 12
    assert np.array_equal(make_plan(spec_from_toml(BASE + AXES)).dims[0].values, J)
    scenario, airframe = plan.point((1, 1))
    assert float(airframe.inertia[1, 1]) == J[1, 1]
    assert [float(r.drag) for r in airframe.rotors] == [3.6e-6] * 3
    assert scenario is plan.scenario


def test_an_off_diagonal_entry_keeps_the_matrix_symmetric():
    spec = spec_from_toml(BASE + '[[axes]]\nfield = "airframe.inertia[0][1]"\nvalues = [1e-5]\n')
    _, airframe = make_plan(spec).point((0,))
    assert float(airframe.inertia[0, 1]) == float(airframe.inertia[1, 0]) == 1e-5


def test_a_matrix_star_sets_the_diagonal():
    text = BASE + '[[axes]]\nfield = "airframe.body_drag[*]"\nvalues = [1e-2]\n'
    text += '[[axes]]\nfields = ["airframe.inertia[*]"]\n' + RANDOM + "0.2\n"
    plan = make_plan(spec_from_toml(text))
    j = plan.dims[1].values[2, 0]
    assert abs(j / 5e-4 - 1) <= 0.2  # drawn about the paper preset's J_r = 5e-4 I
    _, airframe = plan.point((0, 2))
    assert np.array_equal(np.asarray(airframe.body_drag), 1e-2 * np.eye(3))
    assert np.array_equal(np.asarray(airframe.inertia), j * np.eye(3))


def test_scenario_keys_are_swept_through_the_scenario():
    spec = spec_from_toml(BASE + '[[axes]]\nfield = "controller.max_error"\nvalues = [2.0, 4.0]\n')
    plan = make_plan(spec)
    scenario, airframe = plan.point((1,))
    assert scenario.data["controller"]["max_error"] == 4.0 and airframe is None


def axis(text: str) -> str:
    return BASE + "[[axes]]\n" + text + "\n"


MASS = 'field = "airframe.mass"\n'
RANDOM = "samples = 4\nseed = 0\nrelative = "
ONE = axis(MASS + "values = [0.1]")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (BASE, "axes: a sweep needs at least one axis"),
        ("colour = 1\n" + BASE + AXES, r"unknown key\(s\) \['colour'\]"),
        (axis(MASS + "values = []"), r"axes\[0\].values: an axis needs"),
        (axis(MASS + "start = 0.1\nstop = 0.2\nnum = 0"), r"axes\[0\].num: must be >= 1"),
        (axis(MASS + "start = 0.1\nstop = 0.2"), r"missing key\(s\) \['num'\]"),
        (axis(MASS + "values = [0.1]\nstep = 2"), r"unknown key\(s\) \['step'\]"),
        (axis('field = "airframe.massive"\nvalues = [0.1]'), "no field 'massive'; valid fields"),
        (axis('field = "airframe.rotors[3].drag"\nvalues = [0.1]'), r"index in 0..2"),
        (axis(MASS + "values = [-0.1]"), r"point mass\[0\]: mass: must be > 0"),
        (axis('field = "state.roll"\nvalues = [1.0]'), "unknown state field; valid fields"),
        (axis('field = "state.position[3]"\nvalues = [1.0]'), r"takes one index in 0..2"),
        (axis('field = "reference.colour"\nvalues = [1.0]'), "reference.colour: unknown key"),
        (axis('field = "duration"\nvalues = [1.0]'), "duration: cannot be swept"),
        (axis('fields = ["airframe.mass"]\n' + RANDOM + "1.5"), r"relative: must be in \(0, 1\)"),
        (axis('fields = ["reference.frequency"]\n' + RANDOM + "0.1"), "no nominal value"),
        (ONE + '[metrics]\nkeep = ["tilt"]\n', r"unknown metric\(s\) \['tilt'\]"),
        (ONE + "[metrics]\ntrajectory_samples = 7\n", "do not divide"),
        (ONE + "[[axes]]\n" + MASS + "values = [0.2]\n", "'mass' is also axes"),
        (axis("fields = []\n" + RANDOM + "0.1"), r"fields: a random axis needs at least one"),
        (
            axis('fields = ["airframe.mass"]\nsamples = 0\nseed = 0\nrelative = 0.1'),
            r"axes\[0\].samples: must be >= 1",
        ),
        (
            axis('field = "airframe.inertia[*][0]"\nvalues = [1e-4]'),
            r"airframe.inertia takes \[i\]\[j\] or \[\*\] \(the diagonal\)",
        ),
    ],
)
def test_a_bad_spec_is_refused_naming_the_field(text, message):
    with pytest.raises(SweepError, match=message):
        make_plan(spec_from_toml(text))


def test_the_cli_refuses_a_bad_spec_in_one_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(axis('field = "airframe.massive"\nvalues = [0.1]'))
    result = CliRunner().invoke(app, ["sweep", str(path), "--out", str(tmp_path / "s.zarr")])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: axes[0].field: airframe.massive")
    assert not (tmp_path / "s.zarr").exists()


def _tree(path: Path) -> dict[str, str]:
    return {
        str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(path.rglob("*"))
        if p.is_file()
    }


def test_a_store_refuses_another_spec_and_is_left_as_it_was(tmp_path):
    plan = make_plan(spec_from_toml(BASE + AXES))
    store = SweepStore.create(tmp_path / "s.zarr", plan, n_states=16)
    ds = open_sweep(store.path)
    sizes = {"inertia_error": 4, "drag": 2, "roll_deg": 3, "time": 11, "state": 16}
    assert dict(ds.sizes) == sizes
    assert "[[axes]]" in ds.attrs["spec"] and '"inertia_error": 3' in ds.attrs["seeds"]
    assert not store.done().any()
    before = _tree(store.path)
    other = make_plan(spec_from_toml((BASE + AXES).replace("num = 3", "num = 5")))
    with pytest.raises(SweepError, match=r"spec differs from the store's: axes\[0\].num: 3 in"):
        SweepStore.resume(store.path, other)
    moved = make_plan(spec_from_toml((BASE + AXES).replace("duration = 2.0", "duration = 3.0")))
    with pytest.raises(SweepError, match=r"overrides\.duration: 2\.0 in the store, 3\.0 now"):
        SweepStore.resume(store.path, moved)
    with pytest.raises(SweepError, match="exists; resume it"):
        SweepStore.create(store.path, plan, n_states=16)
    assert _tree(store.path) == before
    assert SweepStore.resume(store.path, plan).done().shape == plan.grid
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.zarr"]  # no temporary left


def test_a_store_of_other_numeric_packages_is_refused_and_left_as_it_was(tmp_path):
    import json

    import zarr

    from trirotor.sweeps.store import versions

    plan = make_plan(spec_from_toml(BASE + AXES))
    store = SweepStore.create(tmp_path / "s.zarr", plan, n_states=16)
    stored = json.loads(open_sweep(store.path).attrs["versions"])
    assert stored == versions() and stored["numpy"] == np.__version__
    group = zarr.open_group(str(store.path), mode="r+")
    group.attrs["versions"] = json.dumps(stored | {"numpy": "0.0.1"}, sort_keys=True)
    before = _tree(store.path)
    with pytest.raises(
        SweepError,
        match=rf"written with numpy 0\.0\.1, this is numpy "
        rf"{re.escape(np.__version__)}; .* start a new store",
    ):
        SweepStore.resume(store.path, plan)
    assert _tree(store.path) == before
    group.attrs["versions"] = json.dumps(stored | {"dask": "0.0.1"}, sort_keys=True)
    assert SweepStore.resume(store.path, plan).done().shape == plan.grid  # recorded, not checked
    group.attrs["versions"] = json.dumps(stored | {"trirotor source": "0" * 20}, sort_keys=True)
    with pytest.raises(
        SweepError,
        match=r"written by other trirotor code \(source digest 0{20}, "
        r"this is [0-9a-f]{20}\)",
    ):
        SweepStore.resume(store.path, plan)
    del stored["trirotor source"]  # a store of the code before the digest was recorded
    group.attrs["versions"] = json.dumps(stored, sort_keys=True)
    with pytest.raises(SweepError, match=r"source digest not recorded"):
        SweepStore.resume(store.path, plan)


def test_the_source_digest_follows_the_code_and_data_alone(tmp_path):
    from trirotor.provenance import source_digest

    (tmp_path / "model").mkdir()
    (tmp_path / "model" / "a.py").write_text("x = 1\n")
    (tmp_path / "presets.toml").write_text("mass = 1.0\n")
    first = source_digest(tmp_path)
    assert source_digest.__wrapped__(tmp_path) == first
    (tmp_path / "model" / "__pycache__").mkdir()
    (tmp_path / "model" / "__pycache__" / "a.cpython-311.pyc").write_bytes(b"\0")
    (tmp_path / "viewer.js").write_text("let x;\n")
    assert source_digest.__wrapped__(tmp_path) == first  # neither code nor data of the package
    (tmp_path / "presets.toml").write_text("mass = 1.5\n")
    edited = source_digest.__wrapped__(tmp_path)
    (tmp_path / "model" / "a.py").rename(tmp_path / "model" / "b.py")
    moved = source_digest.__wrapped__(tmp_path)
    assert len({first, edited, moved}) == 3


def _cli(*args: str):
    return CliRunner().invoke(app, ["sweep", *map(str, args)])


def test_the_cli_refuses_another_spec_s_store_and_leaves_it_as_it_was(tmp_path):
    """Another spec, a bad spec, no --resume against a store, bad --workers, or a --plot the
    store could not give: one line naming what is wrong, exit 2, before any work (nothing
    compiles, no store is made), and not a byte of the existing store changes."""
    store = SweepStore.create(tmp_path / "s.zarr", make_plan(spec_from_toml(BASE + AXES)), 16)
    before = _tree(store.path)
    other, bad, same = tmp_path / "other.toml", tmp_path / "bad.toml", tmp_path / "same.toml"
    other.write_text((BASE + AXES).replace("num = 3", "num = 5"))
    bad.write_text((BASE + AXES).replace('"state.roll_deg"', '"state.roll"'))
    same.write_text(BASE + AXES)
    three = tmp_path / "three.toml"  # no random axis, three dimensions: no figure for --plot
    three.write_text(
        BASE
        + "".join(
            f'[[axes]]\nfield = "state.{a}"\nvalues = [0.0, 5.0]\n'
            for a in ("roll_deg", "pitch_deg")
        )
        + '[[axes]]\nfield = "airframe.rotors[*].drag"\nvalues = [1.8e-6]\n'
    )
    for args, message in [
        ((other, "--out", store.path, "--resume"),
         r"s.zarr: the spec differs from the store's: axes\[0\].num: 3 in the store, 5 now"),
        ((bad, "--out", store.path, "--resume"), r"axes\[0\].field: state.roll: unknown state"),
        ((same, "--out", store.path), "s.zarr: exists; resume it"),
        ((same, "--out", store.path, "--resume", "--workers", "-1"), "workers: -1; give >= 1"),
        ((same, "--scheduler", "tcp://127.0.0.1:1", "--workers", "0"), "workers: 0; give >= 1"),
        ((same, "--out", tmp_path / "p.zarr", "--plot"), "Monte Carlo histograms need one of"),
        ((three, "--out", tmp_path / "p.zarr", "--plot"),
         r"--plot: draws a store .* this one has \['drag', 'roll_deg', 'pitch_deg'\]"),
    ]:  # fmt: skip
        result = _cli(*args)
        assert result.exit_code == 2, result.output
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and re.match(f"error: .*{message}", lines[0]), lines
    assert _tree(store.path) == before
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".zarr") == ["s.zarr"]


def test_the_example_spec_is_valid():
    from trirotor.sweeps import load_spec

    plan = make_plan(load_spec(ROOT / "examples" / "basin.toml"))
    assert plan.runs >= 16


def test_state_axes_move_the_initial_state():
    from types import SimpleNamespace

    import jax.numpy as jnp

    from trirotor.model.rotation import quaternion_from_euler
    from trirotor.sweeps.chunk import initial_states

    offsets = [("position[1]", 0.5), ("rotor_speed[*]", 10.0), ("rotor_speed[2]", 1.0),
               ("roll_deg", 30.0), ("velocity[2]", -1.0)]  # fmt: skip
    text = BASE + "".join(
        f'[[axes]]\nname = "a{i}"\nfield = "state.{f}"\nvalues = [{v}]\n'
        for i, (f, v) in enumerate(offsets)
    )
    plan = make_plan(spec_from_toml(text))
    x0 = np.arange(16.0)
    hover = SimpleNamespace(attitude=np.array([0.1, -0.2]))
    (X,) = initial_states(plan, [SimpleNamespace(x0=x0, hover=hover)], [(0, 0, 0, 0, 0)])
    assert X[1] == 1.5 and X[5] == 4.0 and X[0] == 0.0
    assert np.array_equal(X[13:], x0[13:] + np.array([10.0, 10.0, 11.0]))
    # relaxed-hover starts 14 deg rolled and -14 deg pitched from the hover; the axis adds 30
    eta = np.array([0.1, -0.2, 0.0]) + np.radians([14.0 + 30.0, -14.0, 0.0])
    assert np.allclose(X[6:10], np.asarray(quaternion_from_euler(jnp.asarray(eta))), atol=1e-15)


def test_the_docs_spec_is_valid():
    text = re.search(r"```toml\n(.+?)```", (ROOT / "docs" / "sweeps.md").read_text(), re.S)[1]
    plan = make_plan(spec_from_toml(text))
    assert [d.name for d in plan.dims] == ["drag", "inertia_error", "roll_deg"]
