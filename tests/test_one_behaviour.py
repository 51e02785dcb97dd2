"""One behaviour in Python and on the command line: ``folmi simulate --member M`` and
``folmi.simulate_closed_loop(plant, controller, member=M)`` give the same trajectory, with
the same defaults (initial state, worst-member search), through one member parser."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import folmi
import folmi.cli as cli
import folmi.simulation as simulation
from folmi.cli import simulate as cli_simulate
from folmi.io import load_controller, load_plant

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
P2 = str(EXAMPLES / "paper-example-2.toml")
K2_1 = str(EXAMPLES / "paper-table-2-nc1.toml")
GRID = {"t_final": 2.0, "steps": 100}


@pytest.fixture(scope="module")
def loop():
    plant = load_plant(P2)
    return plant, load_controller(K2_1, plant)


def cli_csv(tmp_path: Path, member: str) -> tuple[list[str], np.ndarray]:
    out = tmp_path / f"{member.replace(':', '-')}.csv"
    code = cli.main(["simulate", P2, K2_1, "--t-final", "2", "--steps", "100",
                     "--member", member, "--csv", str(out)])
    assert code == 0
    lines = out.read_text().splitlines()
    return lines[0].split(","), np.loadtxt(out, delimiter=",", skiprows=1, ndmin=2)


@pytest.mark.parametrize("member", ["nominal", "worst", "vertex:3", "sample:5"])
def test_cli_csv_equals_python(tmp_path, loop, member):
    plant, ctrl = loop
    header, data = cli_csv(tmp_path, member)
    res = folmi.simulate_closed_loop(plant, ctrl, member=member, **GRID)  # defaults only
    assert header == ["t", "x1", "x2", "x3", "xc1", "y1", "u1"]
    want = np.column_stack([res.time, res.states.T, res.outputs.reshape(1, -1).T,
                            res.inputs.reshape(1, -1).T])
    assert np.array_equal(data, want)  # %.17g round-trips: the very same numbers
    assert data[0, 1:5].tolist() == [1.0, 1.0, 1.0, 0.0]  # plant ones, controller zero


def test_members_are_the_named_ones(loop):
    plant, ctrl = loop
    A3, B3 = plant.vertex(3)
    As, Bs = plant.sample(1, seed=5)
    v = folmi.verify(plant, ctrl, samples=folmi.defaults.SAMPLES, seed=0)
    for member, (A, B), label in [
        ("nominal", plant.nominal(), "nominal"),
        ("vertex:3", (A3, B3), "vertex 3"),
        ("sample:5", (As[0], Bs[0]), "sample (seed 5)"),
        ("worst", v.worst_member, f"worst: {v.worst_kind}, margin {v.worst_margin:.4g} rad"),
    ]:
        res = folmi.simulate_closed_loop(plant, ctrl, member=member, **GRID)
        given = folmi.simulate_closed_loop(plant, ctrl, member=(A, B), **GRID)
        assert res.info["member"] == label and given.info["member"] == "given"
        assert np.array_equal(res.states, given.states)
    assert v.worst_margin < v.nominal_margin  # "worst" is not the nominal member here
    assert cli_simulate.DEFAULT_SAMPLES == folmi.defaults.SAMPLES  # the same search


def test_default_initial_state_documented(loop):
    plant, ctrl = loop
    res = folmi.simulate_closed_loop(plant, ctrl, **GRID)
    assert res.states[:, 0].tolist() == [1.0, 1.0, 1.0, 0.0]
    doc = " ".join(folmi.simulate_closed_loop.__doc__.split())
    assert "ones for the plant states and zeros for the controller states" in doc


def test_one_parser(tmp_path, loop, monkeypatch):
    plant, ctrl = loop
    calls = []
    real = simulation.resolve_member

    def spy(*args, **kw):
        calls.append(args[2])
        return real(*args, **kw)

    monkeypatch.setattr(simulation, "resolve_member", spy)
    cli_csv(tmp_path, "vertex:3")
    folmi.plot_response(plant, ctrl, member="sample:5", t_final=1.0, steps=10)
    named = [c for c in calls if isinstance(c, str)]  # simulate_closed_loop sees (A, B) too
    assert named == ["vertex:3", "sample:5"]  # the CLI and the figures call the one parser
    for bad, message in [("vertex:x", "vertex index must be an integer"),
                         ("vertex:99999", "vertex index"), ("sample:-1", "must be >= 0"),
                         ("worst:1", "member must be nominal, vertex:I, worst or sample:SEED"),
                         ((np.eye(2), np.ones((2, 1))), "member A must have 3 rows")]:
        with pytest.raises(ValueError, match=message):
            folmi.simulate_closed_loop(plant, ctrl, member=bad, **GRID)
