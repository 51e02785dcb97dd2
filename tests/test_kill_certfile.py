"""Certificate files (folmi.certfile): what a file says, what parse refuses, what check re-proves.

Small hand-made plants and certificates, so every test runs in milliseconds; the facts used
are analytic (a scalar loop a + b·k, an upper-triangular 2 x 2 loop whose A + Aᵀ is negative
definite iff |a| < 2), not outputs of a solver.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

import folmi.certfile as cf
import folmi.defaults
from folmi import Controller, IntervalMatrix, IntervalPlant
from folmi.certfile import FORMAT, certificate_dict, check
from folmi.certfile import parse as _parse
from folmi.certificates import Certificate
from folmi.errors import InputError


def parse(data, src="<certificate>"):
    """The proof data only: these tests check the proof steps on loops other than the one a
    file names (binding to the named loop is tested in tests/test_outputs.py)."""
    return _parse(data, src, bind=False)


K0 = Controller.static([[-1.0]])


def scalar(alpha: float = 0.5, a=(-2.0, -1.0), b=(0.5, 1.0)) -> IntervalPlant:
    """a ∈ [a], b ∈ [b], C = 1: with u = −y the closed loop is a − b (a real eigenvalue)."""
    return IntervalPlant(alpha, IntervalMatrix([[a[0]]], [[a[1]]]),
                         IntervalMatrix([[b[0]]], [[b[1]]]), [[1.0]])


def triangular(lo: float, hi: float, alpha: float = 1.0) -> IntervalPlant:
    """A = [[-1, a], [0, -1]], a ∈ [lo, hi], B = 0: A + Aᵀ ≺ 0 iff |a| < 2, so X = I is a
    Lyapunov matrix exactly for |a| < 2, and X = diag(3, 1) for |a| < √12."""
    A = IntervalMatrix([[-1.0, lo], [0.0, -1.0]], [[-1.0, hi], [0.0, -1.0]])
    return IntervalPlant(alpha, A, IntervalMatrix.certain([[0.0], [0.0]]), [[1.0, 0.0]])


KZ = Controller.static([[0.0]])


def xd(M, imag=None) -> dict:
    return {"real": np.asarray(M, dtype=float).tolist(),
            "imag": None if imag is None else np.asarray(imag, dtype=float).tolist()}


def vfile(X=((1.0,),), **extra) -> dict:
    return {"format": FORMAT, "kind": "vertex-lmi", "X": xd(X), **extra}


def tfile(tree, kind="partition-lmi", **extra) -> dict:
    return {"format": FORMAT, "kind": kind, "tree": tree, **extra}


def via_json(d: dict) -> dict:
    return json.loads(json.dumps(d))


def refused(data, key: str):
    with pytest.raises(InputError) as exc:
        parse(data, "f.json")
    assert exc.value.key == key, exc.value
    assert exc.value.source == "f.json"
    return exc.value


# ---------------------------------------------------------------- writing a file
def test_vertex_certificate_file_records_the_certificate():
    p, X = scalar(), np.array([[2.0 + 0j]])
    cert = Certificate("vertex-lmi", True, max_eig=-1.0, min_eig_P=2.0, P=X, solver="S",
                       rigorous=True, bound=1e-14)
    d = certificate_dict(p, K0, cert, stability_margin=0.25, decay=0.125)
    assert d["format"] == FORMAT and d["kind"] == "vertex-lmi" and d["alpha"] == 0.5
    assert d["covers"] == {"vertices": "all", "count": 4}
    assert d["region"] == {"stability_margin": 0.25, "decay": 0.125}
    assert d["bounds"] == {"rigorous": True, "shift": 1e-14, "max_eig": -1.0, "min_eig_X": 2.0}
    assert d["solver"] == "S" and d["multiplier"] is None
    assert d["plant"] == p.to_dict() and d["controller"] == K0.to_dict()
    assert d["X"] == {"real": [[2.0]], "imag": [[0.0]]}
    assert isinstance(d["folmi_version"], str)
    back = parse(via_json(d))
    assert back["region"] == (0.25, 0.125) and back["alpha"] == 0.5
    assert back["X"].dtype == complex and back["X"][0, 0] == 2.0
    assert check(p, K0, back).holds


def test_real_and_complex_x_are_written_exactly():
    Xc = np.array([[2.0, 0.5 + 0.25j], [0.5 - 0.25j, 3.0]])
    p = scalar()
    d = certificate_dict(p, K0, Certificate("vertex-lmi", True, P=Xc))
    assert d["X"] == {"real": [[2.0, 0.5], [0.5, 3.0]], "imag": [[0.0, 0.25], [-0.25, 0.0]]}
    assert np.array_equal(parse(via_json(d))["X"], Xc)
    Xr = np.array([[2.0, 0.5], [0.5, 3.0]])
    d = certificate_dict(p, K0, Certificate("vertex-lmi", True, P=Xr))
    assert d["X"]["imag"] is None and np.array_equal(parse(via_json(d))["X"], Xr)
    assert not np.iscomplexobj(parse(via_json(d))["X"])


def test_norm_bound_file_records_the_multiplier_and_rechecks():
    p = scalar(1.5)
    lam = np.array([1.0, 1.0, 1.0, 1.0])
    cert = Certificate("norm-bound-lmi", True, P=np.array([[1.0]]), multiplier=lam)
    d = certificate_dict(p, K0, cert)
    assert d["kind"] == "norm-bound-lmi" and d["multiplier"] == [1.0, 1.0, 1.0, 1.0]
    assert d["covers"] == {"box": "whole box, norm bound with a diagonal multiplier"}
    back = parse(via_json(d))
    assert np.array_equal(back["multiplier"], lam) and back["kind"] == "norm-bound-lmi"
    r = check(p, K0, back)
    assert r.holds and r.checked == 1
    # the same file for a controller that makes a − b·k > 0 at some member
    assert not check(p, Controller.static([[4.0]]), back).holds
    # a closed loop of another size: X does not fit
    r = check(p, Controller(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]),
                            np.array([[-1.0]])), back)
    assert not r.holds and "1 x 1" in r.note and "2 x 2" in r.note


def test_nothing_to_write_is_refused():
    p = scalar()
    with pytest.raises(ValueError, match="no certificate to write"):
        certificate_dict(p, K0, Certificate("vertex-lmi", True, P=None))
    d = certificate_dict(p, K0, Certificate("vertex-lmi", True, P=np.eye(1)))
    assert d["region"] == {"stability_margin": 0.0, "decay": 0.0}
    with pytest.raises(ValueError):
        certificate_dict(p, K0, Certificate("lyapunov-lmi", True, P=np.eye(1)))
    with pytest.raises(ValueError):  # a tree kind without its partition
        certificate_dict(p, K0, Certificate("partition-lmi", True, P=None))


def test_partition_file_round_trip():
    """A split tree with X leaves (real and complex) and one with zero-exclusion leaves."""
    p = triangular(0.0, 3.0, alpha=0.8)
    X1, X2 = np.eye(2, dtype=complex), np.diag([3.0, 1.0]).astype(complex)
    tree = {"entry": 0, "at": 1.5, "low": {"X": X1}, "high": {"X": X2}}
    part = SimpleNamespace(tree=tree, leaves=2)
    cert = Certificate("partition-lmi", True, partition=part, rigorous=True, solver="S")
    d = certificate_dict(p, KZ, cert, 0.0, 0.0)
    assert d["kind"] == "partition-lmi" and d["alpha"] == 0.8 and d["solver"] == "S"
    assert d["covers"] == {"partition": "whole box", "leaves": 2}
    assert d["bounds"] == {"rigorous": True} and d["plant"] == p.to_dict()
    assert d["controller"] == KZ.to_dict() and isinstance(d["folmi_version"], str)
    assert d["region"] == {"stability_margin": 0.0, "decay": 0.0}
    assert d["tree"]["entry"] == 0 and d["tree"]["at"] == 1.5
    assert d["tree"]["low"] == {"X": {"real": [[1.0, 0.0], [0.0, 1.0]],
                                      "imag": [[0.0, 0.0], [0.0, 0.0]]}}
    back = parse(via_json(d))
    assert back["kind"] == "partition-lmi" and back["alpha"] == 0.8
    t = back["tree"]
    assert t["entry"] == 0 and t["at"] == 1.5
    assert np.array_equal(t["low"]["X"], X1) and np.array_equal(t["high"]["X"], X2)
    r = check(p, KZ, back)
    assert r.holds and r.checked == 2 and r.failed == 0
    real = {"entry": 0, "at": 1.5, "low": {"X": np.eye(2)}, "high": {"X": 3 * np.eye(2)}}
    d = certificate_dict(p, KZ, Certificate("partition-lmi", True,
                                             partition=SimpleNamespace(tree=real, leaves=2)))
    assert d["tree"]["high"] == {"X": {"real": [[3.0, 0.0], [0.0, 3.0]], "imag": None}}
    assert d["region"] == {"stability_margin": 0.0, "decay": 0.0}
    ztree = {"entry": 0, "at": 1.0, "low": {"zero_exclusion": 3}, "high": {"zero_exclusion": 5}}
    d = certificate_dict(p, KZ, Certificate("zero-exclusion", True,
                                             partition=SimpleNamespace(tree=ztree, leaves=2)))
    assert d["tree"] == ztree and d["kind"] == "zero-exclusion"
    assert parse(via_json(d))["tree"] == ztree


# ---------------------------------------------------------------- parse refuses
@pytest.mark.parametrize("data,key", [
    ([1], ""),
    ({"kind": "vertex-lmi"}, "format"),
    ({"format": "folmi-certificate/2", "kind": "vertex-lmi"}, "format"),
    ({"format": FORMAT, "kind": "lyapunov-lmi"}, "kind"),
    ({"format": FORMAT}, "kind"),
    ({"format": FORMAT, "kind": "vertex-lmi"}, "X"),
    ({"format": FORMAT, "kind": "vertex-lmi", "X": [[1.0]]}, "X"),
    ({"format": FORMAT, "kind": "vertex-lmi", "X": {"imag": None}}, "X"),
    ({"format": FORMAT, "kind": "vertex-lmi", "X": {"real": [[1.0, 2.0]]}}, "X.real"),
    ({"format": FORMAT, "kind": "vertex-lmi", "X": {"real": [[1.0, "a"]]}}, "X.real"),
    ({"format": FORMAT, "kind": "vertex-lmi", "X": {"real": [[1.0, 2.0], [2.5, 1.0]]}},
     "X.real"),
    ({"format": FORMAT, "kind": "vertex-lmi",
      "X": {"real": [[1.0, 0.0], [0.0, 1.0]], "imag": [[0.0, 1.0], [1.0, 0.0]]}}, "X.imag"),
    ({"format": FORMAT, "kind": "vertex-lmi",
      "X": {"real": [[1.0, 0.0], [0.0, 1.0]], "imag": [[0.0]]}}, "X.imag"),
    ({"format": FORMAT, "kind": "vertex-lmi",
      "X": {"real": [[1.0, 0.0], [0.0, 1.0]], "imag": [[0.5, 0.0], [0.0, 0.0]]}}, "X.imag"),
    ({"format": FORMAT, "kind": "norm-bound-lmi", "X": {"real": [[1.0]]}}, "multiplier"),
    ({"format": FORMAT, "kind": "norm-bound-lmi", "X": {"real": [[1.0]]}, "multiplier": []},
     "multiplier"),
    ({"format": FORMAT, "kind": "norm-bound-lmi", "X": {"real": [[1.0]]}, "multiplier": 1.0},
     "multiplier"),
    ({"format": FORMAT, "kind": "norm-bound-lmi", "X": {"real": [[1.0]]},
      "multiplier": [1.0, "x"]}, "multiplier"),
    ({"format": FORMAT, "kind": "vertex-lmi", "X": {"real": [[1.0]]}, "alpha": 2.0}, "alpha"),
    ({"format": FORMAT, "kind": "vertex-lmi", "X": {"real": [[1.0]]}, "alpha": "x"}, "alpha"),
    ({"format": FORMAT, "kind": "vertex-lmi", "X": {"real": [[1.0]]}, "region": [0.1]},
     "region"),
    ({"format": FORMAT, "kind": "vertex-lmi", "X": {"real": [[1.0]]},
      "region": {"stability_margin": -0.1}}, "region.stability_margin"),
    ({"format": FORMAT, "kind": "vertex-lmi", "X": {"real": [[1.0]]},
      "region": {"decay": -0.5}}, "region.decay"),
    ({"format": FORMAT, "kind": "vertex-lmi", "X": {"real": [[1.0]]},
      "region": {"decay": "fast"}}, "region.decay"),
    ({"format": FORMAT, "kind": "zero-exclusion", "tree": {"X": xd([[1.0]])}}, "tree"),
    ({"format": FORMAT, "kind": "partition-lmi", "tree": {"zero_exclusion": 1}}, "tree"),
    ({"format": FORMAT, "kind": "partition-lmi", "tree": None}, "tree"),
    ({"format": FORMAT, "kind": "zero-exclusion", "tree": {"zero_exclusion": -1}},
     "tree.zero_exclusion"),
    ({"format": FORMAT, "kind": "zero-exclusion", "tree": {"zero_exclusion": 1.0}},
     "tree.zero_exclusion"),
    ({"format": FORMAT, "kind": "zero-exclusion", "tree": {"zero_exclusion": False}},
     "tree.zero_exclusion"),
    ({"format": FORMAT, "kind": "partition-lmi", "tree": {"X": {"real": [[1.0, 2.0]]}}},
     "tree.X.real"),
])
def test_malformed_files_are_refused_with_the_key(data, key):
    refused(data, key)


def test_messages_name_the_problem():
    with pytest.raises(InputError) as exc:
        parse([])
    assert exc.value.source == "<certificate>" and exc.value.key == ""
    for lam in (1.0, {"a": 1.0}, "ab"):
        e = refused({"format": FORMAT, "kind": "norm-bound-lmi", "X": {"real": [[1.0]]},
                     "multiplier": lam}, "multiplier")
        assert e.problem == "expected a non-empty list of numbers"
    e = refused(vfile(region={"decay": -0.5}), "region.decay")
    assert e.problem == "must be >= 0, got -0.5"
    e = refused(vfile(region={"stability_margin": "a"}), "region.stability_margin")
    assert e.problem.startswith("must be a real number")
    e = refused(vfile(alpha=2.5), "alpha")
    assert e.problem.startswith("must satisfy 0 < alpha < 2")
    refused(tfile({"zero_exclusion": 0}, "zero-exclusion", alpha=3.0), "alpha")
    refused(tfile({"zero_exclusion": 0}, "zero-exclusion", region={"decay": -1.0}),
            "region.decay")
    e = refused({"format": FORMAT, "kind": "vertex-lmi", "X": {"real": [[1.0, 2.0]]}}, "X.real")
    assert "square" in e.problem
    e = refused({"format": FORMAT, "kind": "vertex-lmi",
                 "X": {"real": [[1.0, 0.0], [0.0, 1.0]], "imag": [[0.0]]}}, "X.imag")
    assert "2 x 2" in e.problem and "1 x 1" in e.problem
    e = refused({"format": FORMAT, "kind": "zero-exclusion", "tree": {"X": xd([[1.0]])}}, "tree")
    assert "another kind" in e.problem and "{X}" in e.problem
    e = refused({"format": FORMAT, "kind": "partition-lmi", "tree": {"low": {}}}, "tree")
    assert "another kind" not in e.problem
    e = refused({"format": FORMAT, "kind": "vertex-lmi", "X": {"real": [[1.0, "a"]]}},
                "X.real")
    assert e.problem == "must hold real numbers, got strings"  # validate's, without the key
    e = refused({"format": FORMAT, "kind": "vertex-lmi", "X": {"real": [[1.0, float("nan")]]}},
                "X.real")
    assert e.problem == "has a non-finite entry (NaN or Inf)"


def split(entry=0, at=1.0, low=None, high=None):
    leaf = {"zero_exclusion": 0}
    return {"entry": entry, "at": at, "low": leaf if low is None else low,
            "high": leaf if high is None else high}


@pytest.mark.parametrize("tree,key", [
    (split(entry=-1), "tree.entry"),
    (split(entry=True), "tree.entry"),
    (split(entry=1.0), "tree.entry"),
    (split(entry=None), "tree.entry"),
    (split(at=True), "tree.at"),
    (split(at="1"), "tree.at"),
    (split(at=float("inf")), "tree.at"),
    (split(at=float("nan")), "tree.at"),
    (split(at=None), "tree.at"),
    (split(low=[]), "tree.low"),
    (split(high=split(high={"zero_exclusion": -2})), "tree.high.high.zero_exclusion"),
    ({"entry": 0, "at": 1.0, "low": {"zero_exclusion": 0}}, "tree.high"),
])
def test_malformed_splits_are_refused(tree, key):
    refused(tfile(tree, "zero-exclusion"), key)


def test_split_values_are_read_as_given():
    t = parse(tfile(split(entry=0, at=2), "zero-exclusion"))["tree"]
    assert t == {"entry": 0, "at": 2.0, "low": {"zero_exclusion": 0},
                 "high": {"zero_exclusion": 0}}
    assert isinstance(t["at"], float)


def test_tree_depth_limit():
    def chain(depth):
        node = {"zero_exclusion": 0}
        for _ in range(depth):
            node = split(low=node)
        return node

    assert parse(tfile(chain(200), "zero-exclusion"))["tree"]["entry"] == 0
    e = refused(tfile(chain(201), "zero-exclusion"), "tree" + ".low" * 201)
    assert "200" in e.problem

    def hchain(depth):
        node = {"zero_exclusion": 0}
        for _ in range(depth):
            node = split(high=node)
        return node

    assert parse(tfile(hchain(200), "zero-exclusion"))["tree"]["entry"] == 0
    refused(tfile(hchain(201), "zero-exclusion"), "tree" + ".high" * 200 + ".low")


def test_parse_defaults():
    d = parse(vfile())
    assert d == {"kind": "vertex-lmi", "X": d["X"], "multiplier": None, "alpha": None,
                 "region": (0.0, 0.0)}
    assert parse(vfile(region=None))["region"] == (0.0, 0.0)
    assert parse(vfile(region={"decay": 0.5}))["region"] == (0.0, 0.5)
    assert parse(vfile(alpha=0.5))["alpha"] == 0.5
    t = parse(tfile({"zero_exclusion": 2}, "zero-exclusion", region={"stability_margin": 0.1}))
    assert t == {"kind": "zero-exclusion", "tree": {"zero_exclusion": 2}, "alpha": None,
                 "region": (0.1, 0.0)}


# ---------------------------------------------------------------- check re-proves
def test_vertex_file_holds_only_for_a_stable_box():
    p = scalar()  # a − b ∈ [−3, −1.5]
    r = check(p, K0, parse(vfile()))
    assert r.holds and r.checked == 4 and r.failed == 0 and r.note == ""
    assert 0 < r.bound < 1e-10
    bad = check(scalar(a=(-2.0, 1.5)), K0, parse(vfile()))  # a − b = 1 > 0 at a vertex
    assert bad.holds is False and bad.failed == 2 and bad.checked == 4
    assert bad.note.endswith("vertices not proved")
    assert bad.note.startswith(f"{bad.failed} of 4")


def test_decay_is_part_of_the_claim():
    """σ shifts the loop: a − b + σ ∈ [−3 + σ, −1.5 + σ] is stable iff σ < 1.5 (α = 0.5)."""
    p = scalar()
    assert check(p, K0, parse(vfile(region={"decay": 1.25}))).holds
    assert not check(p, K0, parse(vfile(region={"decay": 1.75}))).holds
    z = {"zero_exclusion": 0}
    assert check(p, K0, parse(tfile(z, "zero-exclusion", region={"decay": 1.25}))).holds
    assert not check(p, K0, parse(tfile(z, "zero-exclusion", region={"decay": 1.75}))).holds
    x = {"X": xd([[1.0]])}
    assert check(p, K0, parse(tfile(x, region={"decay": 1.25}))).holds
    assert not check(p, K0, parse(tfile(x, region={"decay": 1.75}))).holds
    q = scalar(1.5)
    nb = {"format": FORMAT, "kind": "norm-bound-lmi", "X": xd([[1.0]]),
          "multiplier": [1.0, 1.0, 1.0, 1.0]}
    assert check(q, K0, parse(nb)).holds
    assert not check(q, K0, parse({**nb, "region": {"decay": 1.75}})).holds


def rotation(w: float, alpha: float = 0.5) -> IntervalPlant:
    """A certain loop with eigenvalues −1 ± i·w: |arg λ| = π − atan(w)."""
    A = IntervalMatrix.certain([[-1.0, w], [-w, -1.0]])
    return IntervalPlant(alpha, A, IntervalMatrix.certain([[0.0], [0.0]]), [[1.0, 0.0]])


def test_stability_margin_is_part_of_the_claim():
    """Eigenvalues −1 ± i: |arg λ| = 3π/4 > απ/2 + δ iff δ < π/2 (α = 0.5); X = I is a
    Lyapunov matrix of this normal matrix for every such δ."""
    p, X = rotation(1.0), np.eye(2)
    assert check(p, KZ, parse(vfile(X, region={"stability_margin": 1.5}))).holds
    assert not check(p, KZ, parse(vfile(X, region={"stability_margin": 1.65}))).holds
    z = {"zero_exclusion": 0}
    assert check(p, KZ, parse(tfile(z, "zero-exclusion",
                                     region={"stability_margin": 1.5}))).holds
    assert not check(p, KZ, parse(tfile(z, "zero-exclusion",
                                         region={"stability_margin": 1.65}))).holds
    with pytest.raises(InputError) as exc:  # δ >= (2 − α)π/2 leaves no region
        check(p, KZ, parse(vfile(X, region={"stability_margin": 2.4})))
    assert exc.value.key == "region.stability_margin"
    assert not exc.value.problem.startswith("stability_margin")


def test_complex_x_is_refused_for_lemma_3():
    p = rotation(1.0, alpha=1.2)
    Xc = {"real": np.eye(2).tolist(), "imag": [[0.0, 0.5], [-0.5, 0.0]]}
    with pytest.raises(InputError) as exc:
        check(p, KZ, parse({"format": FORMAT, "kind": "vertex-lmi", "X": Xc}))
    assert exc.value.key == "X.imag" and exc.value.source == "certificate"
    with pytest.raises(InputError):  # from α = 1 on
        check(rotation(1.0, alpha=1.0), KZ, parse({"format": FORMAT, "kind": "vertex-lmi",
                                                   "X": Xc}))
    with pytest.raises(InputError):  # in a leaf of a tree as well
        check(p, KZ, parse(tfile(split(low={"X": Xc}, high={"X": xd(np.eye(2))}))))
    with pytest.raises(InputError):
        check(p, KZ, parse(tfile(split(low={"X": xd(np.eye(2))}, high={"X": Xc}))))
    # a zero imaginary part is a real X: allowed, and it proves this stable loop
    Xz = {"real": np.eye(2).tolist(), "imag": [[0.0, 0.0], [0.0, 0.0]]}
    assert check(p, KZ, parse({"format": FORMAT, "kind": "vertex-lmi", "X": Xz})).holds
    # and for α < 1 a complex X is what Lemma 2 takes
    assert check(rotation(1.0), KZ, parse({"format": FORMAT, "kind": "vertex-lmi",
                                           "X": Xc})).holds


def test_partition_needs_each_leaf_on_its_own_sub_box():
    """a ∈ [0, 3]: X = I proves [0, 1.5] (A + Aᵀ ≺ 0) but not [1.5, 3] (indefinite at a = 3),
    diag(3, 1) proves all of it.  The leaves apply to their halves, in order."""
    p = triangular(0.0, 3.0)
    Id, D = xd(np.eye(2)), xd(np.diag([3.0, 1.0]))
    r = check(p, KZ, parse(tfile(split(0, 1.5, {"X": Id}, {"X": D}))))
    assert r.holds and r.checked == 2 and r.failed == 0 and 0 < r.bound < 1e-10
    assert r.note == ""
    r = check(p, KZ, parse(tfile(split(0, 1.5, {"X": D}, {"X": Id}))))
    assert not r.holds and r.failed == 1 and r.checked == 2
    assert r.note == "1 of 2 sub-boxes not proved"
    r = check(p, KZ, parse(tfile({"X": Id})))
    assert not r.holds and r.checked == 1 and r.note == "1 of 1 sub-boxes not proved"
    # nested: [0, 0.75], [0.75, 1.5] by I, [1.5, 3] by diag(3, 1)
    nested = split(0, 1.5, split(0, 0.75, {"X": Id}, {"X": Id}), {"X": D})
    r = check(p, KZ, parse(tfile(nested)))
    assert r.holds and r.checked == 3
    nested = split(0, 1.5, {"X": Id}, split(0, 2.5, {"X": Id}, {"X": D}))
    r = check(p, KZ, parse(tfile(nested)))
    assert not r.holds and (r.checked, r.failed) == (3, 1)
    # the largest shift over the leaves is reported
    big = xd(np.diag([3e6, 1e6]))
    r1 = check(p, KZ, parse(tfile(split(0, 1.5, {"X": Id}, {"X": D}))))
    r2 = check(p, KZ, parse(tfile(split(0, 1.5, {"X": Id}, {"X": big}))))
    r3 = check(p, KZ, parse(tfile(split(0, 1.5, {"X": big}, {"X": D}))))
    assert r2.holds and r3.holds and r2.bound > 1e3 * r1.bound and r3.bound > 1e3 * r1.bound


def test_split_entries_are_numbered_a_then_b():
    """Uncertain entries: A's first (row-major), then B's.  Entry 0 is a ∈ [−2, −1], entry 1
    is b ∈ [0.5, 1]: a cut at 0.75 fits only entry 1."""
    p = scalar()
    z = {"zero_exclusion": 0}
    assert check(p, K0, parse(tfile(split(1, 0.75), "zero-exclusion"))).holds
    assert check(p, K0, parse(tfile(split(0, -1.5), "zero-exclusion"))).holds
    r = check(p, K0, parse(tfile(split(0, 0.75), "zero-exclusion")))
    assert not r.holds and r.bound == np.inf  # a cut outside the box covers nothing
    assert (r.checked, r.failed) == (1, 1) and r.note == "1 of 1 sub-boxes not proved"
    r = check(p, K0, parse(tfile(split(1, -1.5), "zero-exclusion")))
    assert not r.holds
    for e in (2, 3):  # there is no entry 2
        r = check(p, K0, parse(tfile(split(e, 0.75, z, z), "zero-exclusion")))
        assert not r.holds and r.failed == 1 and r.checked == 1 and r.bound == np.inf
    r = check(p, K0, parse(tfile(split(0, -1.5, split(2, 0.75), z), "zero-exclusion")))
    assert not r.holds and (r.checked, r.failed) == (2, 1)
    # B-only uncertainty: entry 0 is B's
    q = scalar(a=(-1.0, -1.0))
    assert check(q, K0, parse(tfile(split(0, 0.75), "zero-exclusion"))).holds


def test_cut_at_the_bound_is_inside_and_exactly_covers():
    p = scalar()
    assert check(p, K0, parse(tfile(split(1, 1.0), "zero-exclusion"))).holds
    assert check(p, K0, parse(tfile(split(1, 0.5), "zero-exclusion"))).holds
    assert not check(p, K0, parse(tfile(split(1, 1.0000001), "zero-exclusion"))).holds


def test_zero_exclusion_needs_a_stable_member():
    """a − b ∈ [1, 2.5]: no member reaches the boundary (zero exclusion holds) but every
    member is unstable; the file must not be accepted."""
    p = scalar(a=(1.5, 3.0))
    from folmi.valueset import zero_exclusion

    assert zero_exclusion(p, K0).holds
    r = check(p, K0, parse(tfile({"zero_exclusion": 0}, "zero-exclusion")))
    assert r.holds is False and r.bound == np.inf and (r.failed, r.checked) == (1, 1)
    assert r.note.startswith("the member at the lower bounds is not proved stable")
    # a partition-lmi file of an unstable box fails its leaves
    assert not check(p, K0, parse(tfile({"X": xd([[1.0]])}))).holds


def test_zero_exclusion_needs_a_stable_member_with_the_decay():
    """a − b + σ ∈ [1, 2.5] for σ = 4: every member is unstable in the shifted region and
    none reaches its boundary; without σ the member at the lower bounds is stable."""
    p = scalar()
    from folmi.valueset import zero_exclusion

    assert zero_exclusion(p, K0, 4.0).holds
    r = check(p, K0, parse(tfile({"zero_exclusion": 0}, "zero-exclusion",
                                  region={"decay": 4.0})))
    assert r.holds is False and "not proved stable" in r.note


def test_a_certificate_without_region_claims_no_margin_and_no_decay():
    """Eigenvalues −1 ± 5i: |arg λ| = π − atan 5 ≈ 1.768 > π/4 (α = 0.5), but not > π/4 + 1;
    and −0.5 + σ is stable only for σ < 0.5."""
    X = np.eye(2)
    assert check(rotation(5.0), KZ, {"kind": "vertex-lmi", "X": X}).holds
    assert not check(rotation(5.0), KZ, {"kind": "vertex-lmi", "X": X, "region": (1.0, 0.0)}).holds
    p = scalar(a=(0.0, 0.25), b=(0.75, 1.0))  # a − b ∈ [−1, −0.5]
    assert check(p, K0, {"kind": "vertex-lmi", "X": np.eye(1)}).holds
    assert not check(p, K0, {"kind": "vertex-lmi", "X": np.eye(1), "region": (0.0, 1.0)}).holds


def test_zero_exclusion_leaves_fail_on_a_box_that_crosses():
    p = scalar(a=(-2.0, 1.5))  # a − b reaches 1
    r = check(p, K0, parse(tfile(split(0, 0.0), "zero-exclusion")))
    assert not r.holds and r.failed >= 1
    r = check(p, K0, parse(tfile(split(0, -0.25), "zero-exclusion")))
    assert not r.holds and (r.checked, r.failed) == (2, 1) and r.bound == 0.0
    assert r.note == "1 of 2 sub-boxes not proved"


def test_vertex_limits(monkeypatch):
    p = scalar()  # 4 vertices
    d = parse(vfile())
    assert check(p, K0, d, vertex_limit=4).holds
    with pytest.raises(InputError) as exc:
        check(p, K0, d, vertex_limit=3)
    assert exc.value.key == "kind" and "2^2" in exc.value.problem and "3" in exc.value.problem
    assert exc.value.source == "certificate"
    monkeypatch.setattr(folmi.defaults, "ZERO_EXCLUSION_VERTEX_LIMIT", 4)
    z = parse(tfile({"zero_exclusion": 0}, "zero-exclusion"))
    assert check(p, K0, z).holds
    monkeypatch.setattr(folmi.defaults, "ZERO_EXCLUSION_VERTEX_LIMIT", 3)
    with pytest.raises(InputError) as exc:
        check(p, K0, z)
    assert exc.value.key == "tree" and "2^2" in exc.value.problem
    monkeypatch.setattr(cf, "CHECK_VERTEX_LIMIT", 3)
    with pytest.raises(InputError):
        check(p, K0, parse(tfile({"X": xd([[1.0]])})))
    monkeypatch.setattr(cf, "CHECK_VERTEX_LIMIT", 4)
    assert check(p, K0, parse(tfile({"X": xd([[1.0]])}))).holds


def test_wrong_size_x_proves_nothing():
    p = scalar()
    r = check(p, K0, parse(vfile(np.eye(2))))
    assert r.holds is False and r.bound == np.inf and (r.failed, r.checked) == (0, 0)
    assert r.note == "X is 2 x 2, the closed loop is 1 x 1"
    r = check(p, K0, parse(tfile({"X": xd(np.eye(2))})))
    assert not r.holds and r.bound == np.inf


def test_x_not_positive_definite_is_reported_as_such():
    p = scalar()
    r = check(p, K0, parse(vfile([[-1.0]])))
    assert not r.holds and r.note.startswith("X")
    r = check(p, K0, parse(vfile([[0.0]])))
    assert not r.holds and r.note.startswith("X")


def test_a_real_x_is_used_as_hermitian_for_lemma_2():
    """For α < 1 a real X is the Hermitian X with imaginary part 0; for α >= 1 it stays real."""
    assert cf._fit_x(scalar(), K0, np.eye(1)).dtype == complex
    assert cf._fit_x(scalar(1.5), K0, np.eye(1)).dtype == float
    assert cf._fit_x(scalar(1.0), K0, np.eye(1)).dtype == float  # Lemma 3 from α = 1 on
    Xc = np.eye(1, dtype=complex)
    assert cf._fit_x(scalar(1.5), K0, Xc) is Xc
    assert cf._fit_x(scalar(), K0, np.eye(2)) is None
    assert check(scalar(), K0, parse(vfile())).holds
    assert check(scalar(1.5), K0, parse(vfile())).holds


def test_matrices_lists_every_x():
    I1, I2, I3 = np.eye(1), 2 * np.eye(1), 3 * np.eye(1)
    tree = {"entry": 0, "at": 0.0, "low": {"X": I1},
            "high": {"entry": 1, "at": 0.0, "low": {"X": I2}, "high": {"X": I3}}}
    got = sorted(float(X[0, 0]) for X in cf._matrices({"tree": tree}))
    assert got == [1.0, 2.0, 3.0]
    assert [float(X[0, 0]) for X in cf._matrices({"X": I2, "tree": None})] == [2.0]
    assert list(cf._matrices({"X": None, "tree": {"zero_exclusion": 0}})) == []


def test_dynamic_controller_loop():
    """Order 1: the closed loop [[a, −b/2], [1, −2]] (Hurwitz: s² + (2 − a)s − 2a + b/2) is
    2 x 2; X must be 2 x 2 (a 1 x 1 X does not fit)."""
    p = scalar(a=(-2.0, -1.0), b=(0.5, 1.0))
    k = Controller([[-2.0]], [[1.0]], [[-0.5]], [[0.0]])  # u = −0.5 x_C, D^α x_C = −2 x_C + y
    r = check(p, k, parse(vfile(np.eye(2))))
    assert r.holds and r.checked == 4
    r = check(p, k, parse(vfile()))
    assert r.holds is False and r.note == "X is 1 x 1, the closed loop is 2 x 2"
