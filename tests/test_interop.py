"""python-control interop: interval plants from StateSpace models and arrays, and back."""

from __future__ import annotations

import doctest
import math
from fractions import Fraction
from pathlib import Path

import control
import numpy as np
import pytest
from conftest import EXAMPLES, paper_controller, paper_plant
from hypothesis import given, settings
from hypothesis import strategies as st

import folmi
import folmi.interop
from folmi import Controller, IntervalMatrix, IntervalPlant
from folmi.io import dump_plant_toml, load_plant

A = np.array([[-1.0, 2.0, 0.0], [0.5, -4.0, 1.0], [0.0, -3.0, -2.0]])
B = np.array([[1.0], [-0.5], [0.0]])
C = np.array([[1.0, 0.0, -1.0]])


def _reload(plant: IntervalPlant, tmp_path: Path) -> IntervalPlant:
    path = tmp_path / "plant.toml"
    path.write_text(dump_plant_toml(plant))
    return load_plant(path)


def _exact_box(box: IntervalMatrix, nominal: np.ndarray, radius) -> None:
    """The box is a0 ± r exactly (rationals), its doubles the nearest ones."""
    for idx in np.ndindex(nominal.shape):
        a = Fraction(float(nominal[idx]))
        r = radius(a, idx)
        assert box.qlower[idx] == a - r and box.qupper[idx] == a + r, idx
        assert box.lower[idx] == float(a - r) and box.upper[idx] == float(a + r), idx
        assert box.uncertain_mask[idx] == (r > 0), idx


# ------------------------------------------------------------------ the box from a model


def test_relative_box_equals_the_handwritten_plant_file(tmp_path):
    """rel = 0.25 on entries whose bounds are doubles: exactly the bounds one would write."""
    text = """name = "three states"
alpha = 0.8
C = [[1.0, 0.0, -1.0]]

[A]
lower = [[-1.25, 1.5, 0.0], [0.375, -5.0, 0.75], [0.0, -3.75, -2.5]]
upper = [[-0.75, 2.5, 0.0], [0.625, -3.0, 1.25], [0.0, -2.25, -1.5]]

[B]
lower = [[0.75], [-0.625], [0.0]]
upper = [[1.25], [-0.375], [0.0]]
"""
    path = tmp_path / "plant.toml"
    path.write_text(text)
    from_file = load_plant(path)
    got = IntervalPlant.from_statespace(control.ss(A, B, C, 0), 0.8, rel=0.25,
                                        name="three states")
    assert got.A == from_file.A and got.B == from_file.B  # bounds that are doubles: equal
    assert got.uncertain_entries == 9  # the zero entries have no relative spread
    assert from_file.qalpha == Fraction(4, 5) and got.qalpha == Fraction(0.8)  # as written
    assert got == from_file.as_doubles()
    assert IntervalPlant.from_arrays(0.8, A, B, C, rel=0.25, name="three states") == got


def test_relative_box_rel_0_1_is_exact_and_its_file_reads_back_exactly(tmp_path):
    """rel = 0.1: a0 ± 0.1|a0| (the double 0.1) is not a double; the box is exactly that
    rational box, its doubles the nearest ones, and the plant file folmi writes for it
    (exact decimals) reads back as the same exact box."""
    G = control.ss(A, B, C, 0)
    got = IntervalPlant.from_statespace(G, 1.3, rel=0.1, name="tenth")
    tenth = Fraction(0.1)
    _exact_box(got.A, A, lambda a, _: tenth * abs(a))
    _exact_box(got.B, B, lambda a, _: tenth * abs(a))
    assert got.A.exact is not None  # some bounds are not doubles
    back = _reload(got, tmp_path)  # written as exact decimals (doubles as their shortest)
    assert back.A == got.A and back.B == got.B and back.alpha == got.alpha == 1.3
    assert np.array_equal(back.C, C)


def test_negative_entries_get_the_same_relative_spread():
    p = IntervalPlant.from_arrays(0.5, [[-2.0]], [[-4.0]], [[1.0]], rel=0.5)
    assert p.A.lower.tolist() == [[-3.0]] and p.A.upper.tolist() == [[-1.0]]
    assert p.B.lower.tolist() == [[-6.0]] and p.B.upper.tolist() == [[-2.0]]


def test_absolute_and_per_matrix_radii():
    p = IntervalPlant.from_arrays(0.9, A, B, C, abs={"A": 0.5})
    assert p.B.is_certain and np.array_equal(p.B.lower, B)
    assert np.array_equal(p.A.lower, A - 0.5) and np.array_equal(p.A.upper, A + 0.5)
    radii = np.zeros_like(A)
    radii[1, 2] = 0.25
    q = IntervalPlant.from_arrays(0.9, A, B, C, abs={"A": radii, "B": 0.125})
    assert q.A.uncertain_indices.tolist() == [[1, 2]]
    assert q.A.upper[1, 2] == 1.25 and q.B.upper.tolist() == [[1.125], [-0.375], [0.125]]
    r = IntervalPlant.from_arrays(0.9, A, B, C, rel={"B": [[0.5], [0.5], [0.0]]})
    assert r.A.is_certain and r.B.lower.tolist() == [[0.5], [-0.75], [0.0]]
    assert IntervalPlant.from_arrays(0.9, A, B, C).is_certain


def test_explicit_bounds_and_round_trip_through_the_nominal_statespace():
    plant = paper_plant(1)
    G = plant.nominal_statespace()
    back = IntervalPlant.from_statespace(
        G, plant.alpha, lower={"A": plant.A.lower, "B": plant.B.lower},
        upper={"A": plant.A.upper, "B": plant.B.upper}, name=plant.name)
    assert back == plant.as_doubles()  # a StateSpace carries doubles
    only_a = IntervalPlant.from_statespace(G, plant.alpha, lower={"A": plant.A.lower},
                                           upper={"A": plant.A.upper})
    assert only_a.A == plant.A.as_doubles() and only_a.B.is_certain
    assert np.array_equal(only_a.B.lower, plant.B.midpoint)


def test_name_from_the_statespace():
    named = control.ss(A, B, C, 0, name="motor")
    assert IntervalPlant.from_statespace(named, 1.0).name == "motor"
    assert IntervalPlant.from_statespace(named, 1.0, name="other").name == "other"
    assert IntervalPlant.from_statespace(control.ss(A, B, C, 0), 1.0).name == ""


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6, allow_subnormal=False), min_size=4, max_size=4),
       st.floats(0, 2, allow_subnormal=False), st.booleans())
def test_box_is_the_exact_box(entries, factor, relative):
    A0 = np.array(entries[:2] * 2).reshape(2, 2) + np.diag(entries[2:])
    B0 = np.array([[entries[0]], [entries[3]]])
    kw = {"rel": factor} if relative else {"abs": factor}
    p = folmi.interop.plant_from_arrays(0.7, A0, B0, [[1.0, 0.0]], **kw)
    s = Fraction(factor)
    radius = (lambda a, _: s * abs(a)) if relative else (lambda a, _: s)
    _exact_box(p.A, A0, radius)
    _exact_box(p.B, B0, radius)


# ------------------------------------------------------------------------ refused input


@pytest.mark.parametrize("kwargs, match", [
    ({"rel": 0.1, "abs": 0.1}, "one kind of uncertainty"),
    ({"rel": 0.1, "lower": {"A": A}}, "one kind of uncertainty"),
    ({"lower": {"A": A - 1}}, "given together"),
    ({"lower": {"A": A - 1}, "upper": {"B": B + 1}}, "same keys"),
    ({"lower": {"A": A + 1}, "upper": {"A": A + 2}}, r"nominal A\[1, 1\] = -1.0 is outside"),
    ({"rel": -0.1}, ">= 0"),
    ({"rel": math.inf}, "finite"),
    ({"rel": {"A": -np.ones((3, 3))}}, ">= 0 entry-wise"),
    ({"rel": {"A": np.ones((2, 2))}}, "3 rows"),
    ({"rel": {"C": 0.1}}, "unknown key 'C'"),
])
def test_bad_uncertainty_is_a_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        IntervalPlant.from_statespace(control.ss(A * 1e0, B, C, 0), 0.8, **kwargs)


def test_huge_nominal_entry_overflowing_the_bound():
    with pytest.raises(ValueError, match="overflows"):
        IntervalPlant.from_arrays(0.8, [[1.7e308]], [[1.0]], [[1.0]], rel=0.1)


@pytest.mark.parametrize("kwargs, error", [
    ({"rel": "10%"}, TypeError),
    ({"rel": [0.1, 0.2]}, TypeError),  # a bare list: for A or for B?
    ({"lower": [[0.0]], "upper": [[1.0]]}, TypeError),
    ({"name": 3}, TypeError),
])
def test_bad_kinds_are_type_errors(kwargs, error):
    with pytest.raises(error):
        IntervalPlant.from_arrays(0.8, A, B, C, **kwargs)


def test_statespace_must_be_continuous_strictly_proper_and_dynamic():
    with pytest.raises(ValueError, match="non-zero D"):
        IntervalPlant.from_statespace(control.ss(A, B, C, [[0.5]]), 0.8, rel=0.1)
    with pytest.raises(ValueError, match="continuous-time"):
        IntervalPlant.from_statespace(control.ss(A, B, C, 0, 0.1), 0.8)
    with pytest.raises(ValueError, match="no states"):
        IntervalPlant.from_statespace(control.ss([], [], [], [[0.0]]), 0.8)
    with pytest.raises(TypeError, match="control.StateSpace"):
        IntervalPlant.from_statespace(control.tf([1], [1, 1]), 0.8)
    with pytest.raises(ValueError, match="alpha"):
        IntervalPlant.from_statespace(control.ss(A, B, C, 0), 2.0)
    with pytest.raises(TypeError):
        folmi.interop.nominal_statespace(control.ss(A, B, C, 0))


# ------------------------------------------------------------ the loop in python-control


def test_nominal_statespace_is_the_midpoint_model():
    plant = paper_plant(2)
    G = plant.nominal_statespace()
    A0, B0 = plant.nominal()
    assert isinstance(G, control.StateSpace) and G.dt == 0
    assert np.array_equal(G.A, A0) and np.array_equal(G.B, B0) and np.array_equal(G.C, plant.C)
    assert np.array_equal(G.D, np.zeros((plant.m, plant.l)))
    assert G.input_labels == ["u1"] and G.output_labels == ["y1"]
    assert G.state_labels == ["x1", "x2", "x3"]
    again = IntervalPlant.from_statespace(G, plant.alpha)
    assert again.is_certain and np.array_equal(again.A.lower, A0)


@pytest.mark.parametrize("table, nc", [(1, 0), (1, 1), (1, 3), (2, 0), (2, 2)])
def test_controller_statespace_round_trip_is_the_identity(table, nc):
    k = paper_controller(table, nc)
    K = k.to_statespace()
    assert Controller.from_statespace(K) == k.as_doubles()  # a StateSpace carries doubles
    assert (K.nstates, K.ninputs, K.noutputs) == (k.order, k.inputs, k.outputs)


@pytest.mark.parametrize("table, nc", [(1, 0), (1, 1), (1, 2), (1, 3), (2, 1), (2, 3)])
def test_closed_loop_is_python_control_positive_feedback(table, nc):
    """folmi's loop u = K y: feedback(G, K, sign=+1) of the nominal plant, entry for entry."""
    plant = paper_plant(table)
    k = paper_controller(table, nc, plant)
    loop = control.feedback(plant.nominal_statespace(), k.to_statespace(), sign=+1)
    A0, B0 = plant.nominal()
    Acl = folmi.closed_loop(A0, B0, plant.C, k)
    assert np.array_equal(loop.A, Acl)
    negative = control.feedback(plant.nominal_statespace(), k.to_statespace(), sign=-1)
    assert not np.allclose(negative.A, Acl)  # the sign matters


def test_interop_docstring_examples(monkeypatch):
    monkeypatch.chdir(EXAMPLES.parent)  # the examples open examples/paper-example-1.toml
    result = doctest.testmod(folmi.interop, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted >= 8 and result.failed == 0


def test_plant_method_docstring_examples():
    finder, runner = doctest.DocTestFinder(), doctest.DocTestRunner()
    for method in (IntervalPlant.from_statespace, IntervalPlant.from_arrays,
                   IntervalPlant.nominal_statespace):
        for test in finder.find(method, method.__name__, globs={"IntervalPlant": IntervalPlant}):
            runner.run(test)
    assert runner.tries >= 6 and runner.failures == 0


NOMINAL_FILE = """\
alpha = 0.8
C = [[1.0, 0.0]]
[A]
nominal = [[0.0, 1.0], [-1.0, -0.1]]
relative = 0.1
[B]
nominal = [[0.0], [1.0]]
radius = [[0.0], [0.1]]
"""


def test_nominal_plant_file_equals_from_statespace(tmp_path):
    """The file's nominal ± 10 % form gives the same box as from_statespace(rel=0.1)."""
    (tmp_path / "p.toml").write_text(NOMINAL_FILE)
    p = folmi.load_plant(tmp_path / "p.toml")
    sys = control.ss([[0.0, 1.0], [-1.0, -0.1]], [[0.0], [1.0]], [[1.0, 0.0]], 0)
    q = folmi.IntervalPlant.from_statespace(sys, 0.8, rel=0.1)
    # the file's 0.1 is 1/10; the API's is the double 0.1 > 1/10, so about the nominal
    # entries that are doubles (0, 1, -1) the API's exact box contains the file's
    for i, j in ((0, 0), (0, 1), (1, 0)):
        assert q.A.qlower[i, j] <= p.A.qlower[i, j] and p.A.qupper[i, j] <= q.A.qupper[i, j]
    assert q.A.qlower[1, 0] < p.A.qlower[1, 0]  # strictly: the two boxes differ
    tenth = Fraction(1, 10)
    assert p.A.qlower[1, 0] == -1 - tenth and p.A.qupper[1, 0] == -1 + tenth  # negative entry
    assert p.A.qlower[1, 1] == Fraction(-11, 100) and p.B.qupper[1, 0] == 1 + tenth
    assert p.B.lower[0, 0] == 0.0 and not p.B.uncertain_mask[0, 0]


@pytest.mark.parametrize("table", [
    "nominal = [[1.0]]\nrelative = 0.1\nlower = [[0.0]]",
    "nominal = [[1.0]]",
    "nominal = [[1.0]]\nrelative = -0.1",
    "nominal = [[1.0]]\nrelative = 0.1\nradius = [[0.1]]",
    "nominal = [[1.0, 2.0]]\nradius = [[0.1]]",
])
def test_bad_nominal_forms_exit_2(tmp_path, capsys, table):
    (tmp_path / "p.toml").write_text(f"alpha = 0.5\nC = [[1.0]]\nB = [[1.0]]\n[A]\n{table}\n")
    from folmi.cli import main

    code = main(["analyze", str(tmp_path / "p.toml"), "--samples", "10"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "A" in err[0]
