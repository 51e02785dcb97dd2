"""``folmi simulate``: CSV layout, members, initial states, bad input (exit 2, nothing written)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import folmi.cli as cli
from folmi.io import load_controller, load_plant
from folmi.models import closed_loop
from folmi.simulation import simulate
from folmi.stability import matignon_margin

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
P1 = str(EXAMPLES / "paper-example-1.toml")
P2 = str(EXAMPLES / "paper-example-2.toml")
K1_0 = str(EXAMPLES / "paper-table-1-nc0.toml")
K1_1 = str(EXAMPLES / "paper-table-1-nc1.toml")
K2_0 = str(EXAMPLES / "paper-table-2-nc0.toml")


def run(*argv: str) -> int:
    return cli.main(["simulate", *argv])


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    lines = path.read_text().splitlines()
    return lines[0].split(","), np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def test_example_1_static_gain(tmp_path, capsys):
    out, js = tmp_path / "out.csv", tmp_path / "out.json"
    code = run(P1, K1_0, "--t-final", "10", "--csv", str(out), "--json", str(js))
    assert code == 0
    header, data = read_csv(out)
    assert header == ["t", "x1", "x2", "x3", "y1", "u1"]
    assert data.shape == (1001, 6)
    assert np.allclose(data[:, 0], np.linspace(0, 10, 1001), rtol=0, atol=1e-15)
    plant, ctrl = load_plant(P1), load_controller(K1_0)
    A0, B0 = plant.nominal()
    Acl = closed_loop(A0, B0, plant.C, ctrl)
    ref = simulate(Acl, alpha=0.75, t_final=10, steps=1000, x0=np.ones(3), method="exact")
    assert np.array_equal(data[:, 1:4], np.asarray(ref.states).T)  # %.17g round-trips
    assert np.allclose(data[:, 4], data[:, 1] + data[:, 3], rtol=0, atol=1e-14)  # y = x1 + x3
    assert np.allclose(data[:, 5], ctrl.D_C[0, 0] * data[:, 4], rtol=1e-14, atol=1e-13)  # u = K y
    summary = json.loads(js.read_text())
    assert summary["simulation"]["method"] == "exact"
    assert summary["simulation"]["ml_route"] == "eig"
    assert summary["simulation"]["member"] == "nominal"
    assert summary["simulation"]["columns"] == header
    assert summary["simulation"]["margin"] > 0
    norms = np.linalg.norm(data[:, 1:4], axis=1)  # Euclidean norm of the plant state
    assert summary["simulation"]["max_plant_state_norm"] == pytest.approx(norms.max(), rel=1e-15)
    assert summary["simulation"]["final_plant_state_norm"] == pytest.approx(norms[-1], rel=1e-15)
    text = capsys.readouterr().out
    assert "exact" in text
    assert (f"plant state, Euclidean norm: max_t |x(t)| = {norms.max():.4g}, "
            f"|x(T)| = {norms[-1]:.4g}") in text
    assert norms.max() < np.max(np.abs(data[:, 1:4])) * np.sqrt(3) + 1e-12


def test_without_csv_prints_the_summary_only(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    js = tmp_path / "s.json"
    assert run(P1, K1_1, "--t-final", "2", "--steps", "50", "--json", str(js)) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["s.json"]  # no CSV anywhere
    out = capsys.readouterr().out
    assert "Euclidean norm" in out and "wrote" not in out
    sim = json.loads(js.read_text())["simulation"]
    assert sim["csv"] is None and sim["columns"] == ["t", "x1", "x2", "x3", "xc1", "y1", "u1"]


def test_x0_commas_or_spaces_and_help(tmp_path, capsys):
    a, b, c = tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "c.csv"
    grid = ["--t-final", "1", "--steps", "20"]
    assert run(P1, K1_1, *grid, "--x0=-1,0,2", "--csv", str(a)) == 0
    assert run(P1, K1_1, *grid, "--x0", "-1 0 2", "--csv", str(b)) == 0
    assert run(P1, K1_1, *grid, "--x0", " -1, 0  2 ", "--csv", str(c)) == 0
    assert a.read_text() == b.read_text() == c.read_text()
    assert np.array_equal(read_csv(a)[1][0, 1:5], [-1.0, 0.0, 2.0, 0.0])
    capsys.readouterr()
    with pytest.raises(SystemExit):
        run("--help")
    text = " ".join(capsys.readouterr().out.split())
    assert '--x0=-1,0,2 or --x0 "-1 0 2"' in text and "commas or spaces" in text
    assert "u1..ul" in text


def test_dynamic_controller_columns_and_x0(tmp_path):
    out = tmp_path / "o.csv"
    code = run(P1, K1_1, "--t-final", "2", "--steps", "50", "--x0", "1,-1,0.5", "--csv", str(out))
    assert code == 0
    header, data = read_csv(out)
    assert header == ["t", "x1", "x2", "x3", "xc1", "y1", "u1"]
    assert np.array_equal(data[0, 1:5], [1.0, -1.0, 0.5, 0.0])  # controller state starts at 0
    out2 = tmp_path / "o2.csv"
    code = run(
        P1, K1_1, "--t-final", "2", "--steps", "50", "--x0", "1,-1,0.5,2", "--csv", str(out2)
    )
    assert code == 0
    assert read_csv(out2)[1][0, 4] == 2.0


def test_example_2_dx0_and_method(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    common = [P2, K2_0, "--t-final", "5", "--steps", "1000", "--dx0", "1,0,-1"]
    assert run(*common, "--csv", str(a)) == 0
    assert run(*common, "--method", "trapezoid", "--csv", str(b)) == 0
    xa, xb = read_csv(a)[1][:, 1:4], read_csv(b)[1][:, 1:4]  # the plant states
    assert np.max(np.abs(xa - xb)) < 2e-3  # trapezoid vs exact, h = 0.005: measured 9e-4
    assert np.max(np.abs(xa - xb)) > 0  # really two different methods


def test_members(tmp_path):
    plant, ctrl = load_plant(P1), load_controller(K1_0)
    A7, B7 = plant.vertex(7)
    for spec in ("vertex:7", "sample:3", "worst"):
        out, js = tmp_path / "m.csv", tmp_path / "m.json"
        argv = [P1, K1_0, "--t-final", "1", "--steps", "20", "--member", spec]
        assert run(*argv, "--samples", "200", "--csv", str(out), "--json", str(js)) == 0
        sim = json.loads(js.read_text())["simulation"]
        A, B = np.array(sim["A"]), np.array(sim["B"])
        assert plant.contains(A, B)
        if spec == "vertex:7":
            assert np.array_equal(A, A7) and np.array_equal(B, B7)
        if spec == "sample:3":
            As, Bs = plant.sample(1, seed=3)
            assert np.array_equal(A, As[0]) and np.array_equal(B, Bs[0])
        if spec == "worst":  # no larger margin than the nominal member or any vertex
            assert sim["member"].startswith("worst: ") and sim["member"].endswith(" rad")
            Av, Bv = plant.vertices()
            margins = [
                matignon_margin(closed_loop(a, b, plant.C, ctrl), 0.75)
                for a, b in zip(Av, Bv, strict=True)
            ]
            assert sim["margin"] <= min(margins) + 1e-12


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--t-final", "0"], "--t-final: must be > 0"),
        (["--t-final", "nan"], "--t-final: must be finite"),
        (["--t-final", "1", "--steps", "0"], "--steps: must be >= 1"),
        (["--t-final", "1", "--x0", "1,2"], "--x0: needs 3 (plant) or 3"),
        (["--t-final", "1", "--x0", "1,a,2"], "--x0: expected numbers separated by commas or"),
        (["--t-final", "1", "--x0", "1,,2"], "--x0: expected numbers separated by commas or"),
        (["--t-final", "1", "--x0", "1,inf,2"], "--x0: values must be finite"),
        (["--t-final", "1", "--x0", "1e200 0 0"], "--x0: values must be finite with |x| <="),
        (["--t-final", "1", "--dx0", "1,0,0"], "only an initial condition for 1 < alpha < 2"),
        (["--t-final", "1", "--member", "vertex:5000"], "vertex index must be in [0, 2047]"),
        (["--t-final", "1", "--member", "corner"], "--member: member must be nominal, vertex:I, "
                                                   "worst or sample:SEED"),
        (["--t-final", "1", "--member", "sample:-2"], "--member: sample seed must be >= 0"),
        (["--t-final", "1", "--member", "sample:x"], "sample seed must be an integer"),
    ],
)
def test_bad_input_exit_2_nothing_written(tmp_path, capsys, extra, message):
    out, js = tmp_path / "o.csv", tmp_path / "o.json"
    assert run(P1, K1_0, *extra, "--csv", str(out), "--json", str(js)) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_bad_files_exit_2(tmp_path, capsys):
    out = tmp_path / "o.csv"
    assert run(str(tmp_path / "missing.toml"), K1_0, "--t-final", "1", "--csv", str(out)) == 2
    bad = tmp_path / "k.toml"
    bad.write_text("order = 0\nD_C = [[1.0, 2.0]]\n")
    out.unlink(missing_ok=True)
    assert run(P1, str(bad), "--t-final", "1", "--csv", str(out)) == 2
    assert run(P1, K1_0, "--t-final", "1", "--csv", str(tmp_path / "no" / "o.csv")) == 2
    assert not out.exists()
    assert len(capsys.readouterr().err.strip().splitlines()) == 3


def test_output_over_an_input_refused(tmp_path, capsys):
    plant = tmp_path / "p.toml"
    plant.write_text(Path(P1).read_text())
    before = plant.read_text()
    assert run(str(plant), K1_0, "--t-final", "1", "--csv", str(plant)) == 2
    assert "is an input file" in capsys.readouterr().err
    assert plant.read_text() == before


def test_argparse_errors_exit_2(tmp_path):
    with pytest.raises(SystemExit) as exc:
        run(P1, K1_0)  # --t-final missing
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        run(P1, K1_0, "--t-final", "1", "--method", "euler", "--csv", str(tmp_path / "o.csv"))
    assert exc.value.code == 2
    assert list(tmp_path.iterdir()) == []
