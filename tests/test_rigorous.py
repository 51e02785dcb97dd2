"""Verdicts that survive rounding: rigorous certificates, exact counterexamples,
certificate files re-checked without a solver."""

from __future__ import annotations

import json
from fractions import Fraction

import numpy as np
import pytest
from conftest import EXAMPLES, paper_controller, paper_plant
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import folmi
from folmi import Controller, IntervalMatrix, IntervalPlant
from folmi.certfile import certificate_dict, check, parse
from folmi.certificates import rigorous_vertex_check
from folmi.cli import main
from folmi.exact import classify_matrix
from folmi.io import dump_controller_toml, dump_plant_toml
from folmi.lmi import recheck
from folmi.lmi.rigorous import ball, spd_proof
from folmi.models import closed_loop


def _cancellation_data() -> tuple[float, float, float, float, float]:
    """b1, b2, d1, d2, d3 of a scalar loop a_cl = b1 d1 + b2 d2 + d3 with terms near 3.6e4
    whose exact value is a tiny positive number (unstable) while the floating-point closed
    loop is negative (stable-looking): the rounding errors of b1 d1 and b2 d2 sum to more
    than the exact value.  Searched (seeded), so it holds for this machine's matmul."""
    rng = np.random.default_rng(7)
    for _ in range(5000):
        b1, b2 = rng.uniform(0.9, 1.0, 2)
        d1 = float(rng.uniform(3e4, 4e4))
        d2 = -(b1 * d1) / b2
        s12 = Fraction(b1) * Fraction(d1) + Fraction(b2) * Fraction(d2)
        err = Fraction(b1 * d1) + Fraction(b2 * d2) - s12  # e1 + e2
        if not err < -1e-13:
            continue
        d3 = float(-s12 + abs(err) / 4)
        exact = s12 + Fraction(d3)
        p = IntervalPlant(0.6, IntervalMatrix.certain([[0.0]]),
                          IntervalMatrix.certain([[b1, b2, 1.0]]), [[1.0]])
        if exact > 0 and closed_loop(*p.nominal(), p.C,
                                     Controller.static([[d1], [d2], [d3]]))[0, 0] < 0:
            return b1, b2, d1, d2, d3
    raise AssertionError("no cancelling loop found")


B1, B2, D1, D2, D3 = _cancellation_data()


def cancelling(d2: float = D2, alpha: float = 0.6) -> tuple[IntervalPlant, Controller]:
    p = IntervalPlant(alpha, IntervalMatrix.certain([[0.0]]),
                      IntervalMatrix.certain([[B1, B2, 1.0]]), [[1.0]], name="cancellation")
    return p, Controller.static([[D1], [d2], [D3]])


def test_the_constructed_loop_cancels_as_claimed():
    exact = Fraction(B1) * Fraction(D1) + Fraction(B2) * Fraction(D2) + Fraction(D3)
    p, k = cancelling()
    computed = closed_loop(*p.nominal(), p.C, k)[0, 0]
    assert exact > 0 and computed < 0


def test_cancellation_is_not_certified():
    p, k = cancelling()
    Av, Bv = p.vertices()
    Acl = folmi.closed_loop_batch(Av, Bv, p.C, k)
    X = np.array([[1.0 + 0j]])
    assert recheck(Acl, X, p.alpha).holds  # the plain re-check is fooled (before the fix)
    assert not rigorous_vertex_check(p, k, X, p.alpha).holds
    v = folmi.verify(p, k, samples=0)
    assert v.verdict == "violated"  # the exact closed loop +8.5e-16 is unstable
    assert v.counterexample["exact"] == "unstable" and v.worst_margin <= 0


def test_cancellation_with_room_is_still_certified():
    """Large, nearly cancelling terms whose exact sum is -1: rounding cannot hide that."""
    p, _ = cancelling()
    d2 = -(D1 * B1 + 1.0) / B2  # exact sum about -1
    assert Fraction(B1) * Fraction(D1) + Fraction(B2) * Fraction(d2) + Fraction(D3) < -0.99
    v = folmi.verify(p, Controller.static([[D1], [d2], [D3]]), samples=0)
    assert v.verdict == "certified" and v.certificate.rigorous
    assert 0 < v.certificate.bound < 1e-6


def test_interval_cancellation_case():
    """The same with genuine tiny intervals on B: still never certified."""
    eps = 1e-13
    p = IntervalPlant(1.3, IntervalMatrix.certain([[0.0]]),
                      IntervalMatrix([[B1, B2 - eps, 1.0]], [[B1, B2, 1.0]]), [[1.0]])
    v = folmi.verify(p, Controller.static([[D1], [D2], [D3]]), samples=200)
    assert v.verdict != "certified"


def companion(k: int) -> tuple[IntervalPlant, Controller]:
    """k integrators, C = I, and the gain whose closed loop is the companion of (s + 1)^k."""
    A = np.eye(k, k, 1)
    B = np.zeros((k, 1))
    B[-1, 0] = 1.0
    coeffs = np.poly(-np.ones(k))  # exact integers
    D = -coeffs[1:][::-1][None, :]
    return IntervalPlant(1.99, IntervalMatrix.certain(A), IntervalMatrix.certain(B),
                         np.eye(k)), Controller.static(D)


@pytest.mark.parametrize("k", [4, 5, 6, 7, 8])
def test_jordan_block_loops_are_never_violated(k):
    p, c = companion(k)
    Acl = closed_loop(*p.nominal(), p.C, c)
    assert np.allclose(np.poly(Acl), np.poly(-np.ones(k)))
    assert classify_matrix(Acl, 1.99).status == "stable"  # every eigenvalue is exactly -1
    v = folmi.verify(p, c, samples=0)
    assert v.verdict != "violated"


@pytest.mark.parametrize("A,alpha", [([[0.0, 1.0], [-1.0, 0.0]], 1.0),  # undamped oscillator
                                     ([[1.0, 1.0], [-1.0, 1.0]], 0.5),  # 1 ± i on the ray
                                     ([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]], 0.7),
                                     ([[1.0, -1.0], [1.0, -1.0]], 1.3)])  # nilpotent
def test_boundary_members_are_violated_not_inconclusive(A, alpha):
    """Matignon's condition is strict: an eigenvalue on the ray (or 0) is not stable."""
    n = len(A)
    p = IntervalPlant(alpha, IntervalMatrix.certain(A), IntervalMatrix.certain(np.zeros((n, 1))),
                      np.ones((1, n)))
    v = folmi.verify(p, samples=0)
    assert v.verdict == "violated" and v.counterexample["exact"] == "boundary"
    assert v.nominal_margin <= 0 and v.worst_margin <= 0


def test_a_member_just_inside_the_box_is_not_a_counterexample():
    """Upper bound -0.162, gain 0.16199999999999992: every real member is stable."""
    g = 0.16199999999999992
    p = IntervalPlant(0.8, IntervalMatrix([[-0.3]], [[-0.162]]), IntervalMatrix.certain([[1.0]]),
                      [[1.0]])
    v = folmi.verify(p, Controller.static([[g]]), samples=500)
    assert v.verdict != "violated"
    A, B = p.vertices()
    assert A.max() == -0.162  # the vertex is the bound itself, not midpoint + radius


@st.composite
def random_loops(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    n = draw(st.integers(1, 3))
    A0 = rng.normal(size=(n, n))
    rA = np.abs(rng.normal(size=(n, n))) * 0.3 * (rng.random((n, n)) < 0.7)
    B0 = rng.normal(size=(n, 1))
    rB = np.abs(rng.normal(size=(n, 1))) * 0.2
    p = IntervalPlant(float(rng.uniform(0.2, 1.8)), IntervalMatrix(A0 - rA, A0 + rA),
                      IntervalMatrix(B0 - rB, B0 + rB), rng.normal(size=(1, n)))
    return p, Controller.static(rng.normal(size=(1, 1)))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_loops())
def test_counterexamples_lie_inside_the_box_exactly(loop):
    p, k = loop
    v = folmi.verify(p, k, samples=300, certificate=False)
    if v.counterexample is not None:
        A, B = np.array(v.counterexample["A"]), np.array(v.counterexample["B"])
        assert np.all(p.A.lower <= A) and np.all(A <= p.A.upper)
        assert np.all(p.B.lower <= B) and np.all(B <= p.B.upper)
        assert classify_matrix(closed_loop(A, B, p.C, k), p.alpha).unstable


def test_spd_proof_is_tight_and_sound():
    I4 = np.eye(4)
    assert spd_proof(ball(I4)).ok[0]
    assert not spd_proof(ball(I4 - 2 * np.eye(4, k=0) * np.array([0, 0, 0, 1]))).ok[0]
    # a radius larger than the smallest eigenvalue defeats the proof
    assert not spd_proof(ball(np.diag([1.0, 1e-3]), np.full((2, 2), 1e-2))).ok[0]
    assert spd_proof(ball(np.diag([1.0, 1e-3]), np.full((2, 2), 1e-5))).ok[0]


def test_solver_fallback(monkeypatch):
    """When Clarabel fails, SCS is tried, and the result says which solver certified."""
    import folmi.certificates as certs

    real = certs._common_lyapunov

    def flaky(As, alpha, solver):
        if solver == "CLARABEL":
            return None, "solver_error: simulated failure"
        return real(As, alpha, solver)

    monkeypatch.setattr(certs, "_common_lyapunov", flaky)
    p, k = paper_plant(1), paper_controller(1, 0)
    v = folmi.verify(p, k, samples=200)
    assert v.verdict == "certified" and v.certificate.rigorous
    assert v.certificate.solver == "SCS" and v.certificate.solvers_tried == ["CLARABEL", "SCS"]


@pytest.mark.parametrize("plant_text,with_controller", [
    ('alpha = 0.5\nC = [[1.0]]\n[A]\nlower = [[-1.7e308]]\nupper = [[1.7e308]]\n'
     '[B]\nlower = [[1.0]]\nupper = [[1.0]]\n', False),
    ('alpha = 0.5\nC = [[1e200]]\nA = [[-1.0]]\nB = [[1e200]]\n', True),
])
def test_huge_values_are_refused(tmp_path, capsys, plant_text, with_controller):
    (tmp_path / "p.toml").write_text(plant_text)
    (tmp_path / "k.toml").write_text("order = 0\nD_C = [[-1.0]]\n")
    args = ["verify", str(tmp_path / "p.toml"), str(tmp_path / "k.toml")] if with_controller \
        else ["analyze", str(tmp_path / "p.toml")]
    code = main([*args, "--json", str(tmp_path / "o.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "too large" in err[0]
    assert not (tmp_path / "o.json").exists()


# ---------------------------------------------------------------- certificate files
def test_certificate_file_round_trip(tmp_path, capsys):
    P1, K1 = EXAMPLES / "paper-example-1.toml", EXAMPLES / "paper-table-1-nc1.toml"
    cert = tmp_path / "cert.json"
    assert main(["verify", str(P1), str(K1), "--samples", "300", "--certificate-out",
                 str(cert)]) == 0
    data = json.loads(cert.read_text())
    assert data["kind"] == "vertex-lmi" and data["bounds"]["rigorous"] is True
    assert main(["check-certificate", str(P1), str(K1), str(cert)]) == 0
    # a box wide enough to contain an unstable member: no certificate can hold there
    p = paper_plant(1)
    wide = folmi.uncertainty.scale_box(p, 3.0)
    k1 = paper_controller(1, 1)
    assert folmi.verify(wide, k1, samples=2000).verdict == "violated"
    (tmp_path / "wide.toml").write_text(dump_plant_toml(wide))
    assert main(["check-certificate", str(tmp_path / "wide.toml"), str(K1), str(cert)]) == 1
    # another controller of the same order
    other = Controller(k1.A_C, k1.B_C, k1.C_C, k1.D_C * 0.5)
    (tmp_path / "k.toml").write_text(dump_controller_toml(other))
    assert main(["check-certificate", str(P1), str(tmp_path / "k.toml"), str(cert)]) == 1
    # and a controller of another order (X has the wrong size)
    assert main(["check-certificate", str(P1), str(EXAMPLES / "paper-table-1-nc0.toml"),
                 str(cert)]) == 1
    capsys.readouterr()


@pytest.mark.parametrize("mutate", [
    lambda d: d.pop("X"),
    lambda d: d.update(kind="magic"),
    lambda d: d.update(format="other/1"),
    lambda d: d["X"].update(real=[[1.0, "x"]]),
    lambda d: d["X"].update(real=[[1.0, 2.0]]),
])
def test_malformed_certificate_exits_2(tmp_path, capsys, mutate):
    p, k = paper_plant(1), paper_controller(1, 0)
    v = folmi.verify(p, k, samples=100)
    d = json.loads(json.dumps(certificate_dict(p, k, v.certificate), default=float))
    mutate(d)
    (tmp_path / "c.json").write_text(json.dumps(d))
    code = main(["check-certificate", str(EXAMPLES / "paper-example-1.toml"),
                 str(EXAMPLES / "paper-table-1-nc0.toml"), str(tmp_path / "c.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1


def test_norm_bound_certificate_file_checks():
    p, k = paper_plant(1), paper_controller(1, 0)
    v = folmi.verify(p, k, samples=100, vertex_limit=1)  # forces the norm bound
    if v.certificate.holds:  # the norm bound may be too conservative here; then skip
        d = parse(json.loads(json.dumps(certificate_dict(p, k, v.certificate))))
        assert check(p, k, d).holds
    p2 = IntervalPlant(1.5, IntervalMatrix([[-2.0]], [[-1.0]]), IntervalMatrix([[0.5]], [[1.0]]),
                       [[1.0]])
    v2 = folmi.verify(p2, Controller.static([[-1.0]]), samples=100, vertex_limit=1)
    assert v2.verdict == "certified" and v2.certificate.kind == "norm-bound-lmi"
    assert v2.certificate.rigorous
    d2 = parse(json.loads(json.dumps(certificate_dict(p2, Controller.static([[-1.0]]),
                                                       v2.certificate))))
    assert check(p2, Controller.static([[-1.0]]), d2).holds
    assert not check(p2, Controller.static([[4.0]]), d2).holds  # a + b k > 0 somewhere


@pytest.mark.parametrize("tree", [
    {"zero_exclusion": -1},
    {"zero_exclusion": True},
    {"X": {"real": [[1.0]], "imag": None}},  # a partition-lmi leaf
    [1, 2],
    {"entry": 0, "at": 2.0, "low": {"zero_exclusion": 1}},  # a split with one child
])
def test_malformed_zero_exclusion_tree_exits_2(tmp_path, capsys, tree):
    p, k = paper_plant(1), paper_controller(1, 1)
    d = {"format": "folmi-certificate/1", "kind": "zero-exclusion", "alpha": p.alpha,
         "tree": tree, "covers": {}, "plant": p.to_dict(), "controller": k.to_dict(),
         "bounds": {"rigorous": True}}
    (tmp_path / "c.json").write_text(json.dumps(d))
    code = main(["check-certificate", str(EXAMPLES / "paper-example-1.toml"),
                 str(EXAMPLES / "paper-table-1-nc1.toml"), str(tmp_path / "c.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "tree" in err[0]


def test_zero_exclusion_file_of_the_given_box(tmp_path, capsys):
    """A single zero-exclusion leaf certifies the paper's box; the check re-proves it."""
    p, k = paper_plant(1), paper_controller(1, 1)
    d = {"format": "folmi-certificate/1", "kind": "zero-exclusion", "alpha": p.alpha,
         "tree": {"zero_exclusion": 0}, "covers": {}, "plant": p.to_dict(),
         "controller": k.to_dict(), "bounds": {"rigorous": True}}
    assert check(p, k, parse(d)).holds
    assert not check(folmi.uncertainty.scale_box(p, 1.3), k, parse(d)).holds
    Kbad = Controller(k.A_C, k.B_C, k.C_C, -k.D_C)  # the sign flipped: unstable loop
    assert not check(p, Kbad, parse(d)).holds


@pytest.mark.parametrize("alpha", [0.5, 1.0, 1.5])
def test_zero_exclusion_needs_a_stable_member(alpha):
    """Every member unstable, none on the boundary rays (the eigenvalue a in [1, 2] stays
    inside the unstable sector): zero exclusion alone holds on the box, so only the proof
    of one stable member keeps the certificate file from holding."""
    from folmi.valueset import zero_exclusion

    p = IntervalPlant(alpha, IntervalMatrix([[1.0]], [[2.0]]), IntervalMatrix.certain([[1.0]]),
                      [[1.0]])
    k = Controller.static([[0.0]])
    assert zero_exclusion(p, k).holds  # the value-set part proves nothing here by itself
    d = {"format": "folmi-certificate/1", "kind": "zero-exclusion", "alpha": alpha,
         "tree": {"zero_exclusion": 0}}
    r = check(p, k, parse(d, bind=False))
    assert not r.holds and "stable" in r.note


def _exactly_positive_definite(M: np.ndarray) -> bool:
    """Sylvester's criterion in exact rational arithmetic (every double is a rational)."""
    import flint

    n = M.shape[0]
    Q = flint.fmpq_mat(n, n, [flint.fmpq(*Fraction(float(x)).as_integer_ratio())
                              for x in M.ravel()])
    for k in range(1, n + 1):
        minor = flint.fmpq_mat(k, k, [Q[i, j] for i in range(k) for j in range(k)])
        if not minor.det() > 0:
            return False
    return True


def test_spd_proof_never_proves_a_matrix_that_is_not_definite():
    """2 x 2 symmetric matrices [[a, b], [b, c]] with c within 3 ulps of b²/a, so that the
    exact Schur complement c − b²/a has either sign by a rounding error: every matrix Rump's
    test proves is positive definite exactly (rationals).  Without the test's shift (its
    rounding term) about 1 in 2,000 indefinite ones would pass; the test sees both kinds,
    and proves those whose Schur complement is about 64 ulps,
    and random near-singular 2..6 x 6 matrices checked by Sylvester's criterion too."""
    import math

    rng = np.random.default_rng(5)
    mats, exact = [], []
    for _ in range(3000):
        a, b = float(rng.uniform(0.3, 1)), float(rng.uniform(-1, 1))
        root = Fraction(b) * Fraction(b) / Fraction(a)
        c = float(root)
        for _ in range(3):
            c = math.nextafter(c, -math.inf)
        for _ in range(7):
            mats.append([[a, b], [b, c]])
            exact.append(Fraction(c) > root)
            c = math.nextafter(c, math.inf)
        c += 64 * math.ulp(c)  # a Schur complement of about 64 ulps: provable
        mats.append([[a, b], [b, c]])
        exact.append(Fraction(c) > root)
    ok = spd_proof(ball(np.array(mats))).ok
    exact = np.array(exact)
    assert not np.any(ok & ~exact), "an indefinite matrix was proved positive definite"
    assert np.count_nonzero(ok) > 1000 and np.count_nonzero(~exact) > 1000
    for _ in range(100):
        n = int(rng.integers(2, 7))
        Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
        lam = np.abs(rng.standard_normal(n)) + 0.5
        lam[0] = rng.uniform(-4, 4) * 10 ** rng.uniform(-18, -15) * lam.max()
        M = (Q * lam) @ Q.T
        M = (M + M.T) / 2  # exactly symmetric
        assert _exactly_positive_definite(M) or not spd_proof(ball(M)).ok[0]
