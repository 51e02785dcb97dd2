"""Robust stability margins: certified lower and upper bounds on the box scaling."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import EXAMPLES, paper_controller, paper_plant

import folmi
from folmi import Controller, IntervalMatrix, IntervalPlant
from folmi.certfile import certificate_dict, check, parse
from folmi.cli import main
from folmi.exact import classify_member
from folmi.margin import certify_partition, robust_margin
from folmi.uncertainty import scale_box


def scalar(alpha: float) -> tuple[IntervalPlant, Controller, float]:
    """a in [0.5, 1.5], b in [0.5, 1], u = -4 y: a + b k < 0 up to ρ* = 2 / 1.5."""
    p = IntervalPlant(alpha, IntervalMatrix([[0.5]], [[1.5]]), IntervalMatrix([[0.5]], [[1.0]]),
                      [[1.0]])
    return p, Controller.static([[-4.0]]), (1.0 - 0.75 * 4) / -(0.5 + 0.25 * 4)


def rotation() -> tuple[IntervalPlant, Controller, float]:
    """[[a, 2], [-2, d]], a, d in -1 ± 0.8, α = 1: trace -2 + 2ρ(0.8) < 0 iff ρ < 1.25."""
    A = IntervalMatrix([[-1.8, 2.0], [-2.0, -1.8]], [[-0.2, 2.0], [-2.0, -0.2]])
    p = IntervalPlant(1.0, A, IntervalMatrix.certain([[0.0], [0.0]]), [[1.0, 0.0]])
    return p, Controller.static([[0.0]]), 1.25


def _inside_and_unstable(plant, ctrl, m):
    cm = m.critical_member
    box = scale_box(plant, cm.scale)
    assert np.all(box.A.lower <= cm.A) and np.all(cm.A <= box.A.upper)
    assert np.all(box.B.lower <= cm.B) and np.all(cm.B <= box.B.upper)
    assert classify_member(cm.A, cm.B, plant.C, ctrl, plant.alpha).unstable


@pytest.mark.parametrize("alpha", [0.5, 1.5])
def test_scalar_margin_brackets_the_analytic_value(alpha):
    p, k, rho = scalar(alpha)
    m = robust_margin(p, k, budget=20)
    assert m.lower <= rho <= m.upper
    assert m.upper / m.lower - 1 < 0.01
    assert m.verdict == "certified"  # ρ* = 1.33 > 1
    _inside_and_unstable(p, k, m)


def test_oscillator_margin_brackets_the_analytic_value():
    p, k, rho = rotation()
    m = robust_margin(p, k, budget=20)
    assert m.lower <= rho <= m.upper and m.upper / m.lower - 1 < 0.01
    _inside_and_unstable(p, k, m)


def test_paper_table_1_margin_is_above_one():
    p, k = paper_plant(1), paper_controller(1, 1)
    m = robust_margin(p, k, budget=30)
    assert 1 <= m.lower <= m.upper and m.verdict == "certified"
    _inside_and_unstable(p, k, m)
    # bracketed within the 1 % tolerance, far above one common Lyapunov matrix (about 1.0)
    assert m.upper / m.lower - 1 < 0.01 and m.lower > 1.2 * m.common_p
    assert m.to_dict()["lower_certificate"] == "zero-exclusion"


@pytest.mark.parametrize("nc", [0, 1])
def test_paper_table_2_margins_are_below_one(nc):
    p, k = paper_plant(2), paper_controller(2, nc)
    m = robust_margin(p, k, budget=10)
    assert m.lower <= m.upper < 1 and m.verdict == "violated"
    _inside_and_unstable(p, k, m)


def test_branch_and_bound_certifies_beyond_one_common_matrix(tmp_path):
    """Between the common-P limit (about 1.0) and the true margin (about 1.28): certified
    by a partition, and the partition certificate file re-checks."""
    p, k = paper_plant(1), paper_controller(1, 1)
    wide = scale_box(p, 1.1)
    assert folmi.verify(wide, k, samples=200, budget=0).verdict == "inconclusive"
    v = folmi.verify(wide, k, samples=200, budget=30)
    assert v.verdict == "certified" and v.certificate.kind == "zero-exclusion"
    d = json.loads(json.dumps(certificate_dict(wide, k, v.certificate)))
    assert check(wide, k, parse(d)).holds
    assert not check(scale_box(p, 1.4), k, parse(d)).holds  # unstable members there
    split = json.loads(json.dumps(d))  # the same box as two leaves: still a cover
    lo, hi = wide.A.lower[0, 0], wide.A.upper[0, 0]
    split["tree"] = {"entry": 0, "at": (lo + hi) / 2, "low": {"zero_exclusion": 0},
                     "high": {"zero_exclusion": 0}}
    assert check(wide, k, parse(split)).holds
    split["tree"]["at"] = 1e9  # a cut outside the box covers nothing
    assert not check(wide, k, parse(split)).holds


def test_vertex_lmi_partition_file_rechecks():
    """The one-X-per-leaf partition (branch and bound on vertex LMIs) as a file."""
    p, k = paper_plant(1), paper_controller(1, 1)
    wide = scale_box(p, 1.1)
    part, _, bad = certify_partition(wide, k, method="vertex-lmi")
    assert part.complete and bad is None and part.leaves > 1
    from folmi.certificates import Certificate

    cert = Certificate("partition-lmi", True, rigorous=True, partition=part)
    d = json.loads(json.dumps(certificate_dict(wide, k, cert)))
    assert check(wide, k, parse(d)).holds
    bad = json.loads(json.dumps(d))
    bad["tree"]["at"] = 1e9  # a cut outside the box covers nothing
    assert not check(wide, k, parse(bad)).holds


def test_margin_cli_json_and_exit_codes(tmp_path, capsys):
    out = tmp_path / "m.json"
    code = main(["margin", str(EXAMPLES / "paper-example-2.toml"),
                 str(EXAMPLES / "paper-table-2-nc1.toml"), "--budget", "10", "--quiet",
                 "--samples", "200", "--json", str(out)])
    assert code == 1
    d = json.loads(out.read_text())
    m = d["margin"]
    assert set(m) >= {"lower", "upper", "tolerance", "critical_member", "nodes", "seconds"}
    assert m["lower"] <= m["upper"] < 1 and d["verification"]["verdict"] == "violated"
    assert set(m["critical_member"]) >= {"scale", "A", "B", "delta", "eigenvalue"}
    for args in (["--tolerance", "0"], ["--budget", "-1"], ["--tolerance", "nan"]):
        code = main(["margin", str(EXAMPLES / "paper-example-2.toml"),
                     str(EXAMPLES / "paper-table-2-nc1.toml"), *args])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1


def test_lower_never_exceeds_upper_on_random_plants():
    rng = np.random.default_rng(12)
    for _ in range(4):
        n = 2
        A0 = rng.normal(size=(n, n)) - 2 * np.eye(n)
        r = np.abs(rng.normal(size=(n, n))) * 0.3
        p = IntervalPlant(float(rng.uniform(0.4, 1.6)), IntervalMatrix(A0 - r, A0 + r),
                          IntervalMatrix.certain(np.ones((n, 1))), np.ones((1, n)))
        k = Controller.static([[float(rng.normal()) * 0.3]])
        m = robust_margin(p, k, budget=4)
        assert m.lower <= m.upper
        if m.critical_member is not None:
            _inside_and_unstable(p, k, m)


def test_verify_searches_beyond_the_vertex_limit_without_samples():
    """No vertex enumerated and no sample drawn: coordinate flips and gradient descent from
    the nominal member still find a member proved unstable, inside the box."""
    p, k = paper_plant(2), paper_controller(2, 1)
    v = folmi.verify(p, k, samples=0, vertex_limit=1, budget=0)
    assert v.vertices_checked == 0 and v.verdict == "violated"
    assert v.worst_kind.startswith("local search")
    ce = v.counterexample
    A, B = np.array(ce["A"]), np.array(ce["B"])
    assert np.all(p.A.lower <= A) and np.all(A <= p.A.upper)
    assert np.all(p.B.lower <= B) and np.all(B <= p.B.upper)
    assert classify_member(A, B, p.C, k, p.alpha).unstable
