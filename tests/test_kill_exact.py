"""Tests of folmi.exact (the exact stability of one member) written to kill the mutants that
tools/mutation.py found surviving.  Every verdict is checked against known eigenvalues or
the independent exact oracle of tests/oracle.py (its own closed loop, characteristic
polynomial, boundary-ray test and argument comparison)."""

from __future__ import annotations

import sys
from fractions import Fraction
from pathlib import Path

import flint
import numpy as np
import pytest

from folmi import Controller, IntervalMatrix, IntervalPlant
from folmi.exact import (
    _boundary_root,
    _classify_root,
    _on_boundary_exactly,
    _q,
    _qmat,
    classify_matrix,
    classify_member,
    classify_plant_member,
    exact_closed_loop,
)
from folmi.exactnum import Exact

sys.path.insert(0, str(Path(__file__).resolve().parent))
import oracle  # noqa: E402

F = Fraction


def _fr(x) -> Fraction:
    return F(int(x.p), int(x.q))


def _entries(M) -> list[list[Fraction]]:
    return [[_fr(M[i, j]) for j in range(M.ncols())] for i in range(M.nrows())]


def _companion(coeffs) -> flint.fmpq_mat:
    """The companion matrix of the monic λ^n + c_{n−1} λ^{n−1} + ... + c_0 (coeffs low first)."""
    n = len(coeffs)
    M = flint.fmpq_mat(n, n)
    for i in range(1, n):
        M[i, i - 1] = 1
    for i, c in enumerate(coeffs):
        q = F(c)
        M[i, n - 1] = flint.fmpq(-q.numerator, q.denominator)
    return M


def _poly(*roots_re_im) -> list[Fraction]:
    """Coefficients (low first, monic leading one dropped) of Π (λ − r) over real roots r and
    conjugate pairs (a ± bi), given as r or (a, b)."""
    p = [F(1)]
    for r in roots_re_im:
        if isinstance(r, tuple):
            a, b = F(r[0]), F(r[1])
            fac = [a * a + b * b, -2 * a, F(1)]
        else:
            fac = [-F(r), F(1)]
        out = [F(0)] * (len(p) + len(fac) - 1)
        for i, x in enumerate(p):
            for j, y in enumerate(fac):
                out[i + j] += x * y
        p = out
    return p[:-1]


def _fpoly(coeffs_with_leading) -> flint.fmpq_poly:
    return flint.fmpq_poly([flint.fmpq(F(c).numerator, F(c).denominator)
                            for c in coeffs_with_leading])


# ------------------------------------------------------------------------ exact numbers
def test_q_and_qmat_are_the_exact_rationals():
    assert _q(Exact("0.1")) == flint.fmpq(1, 10)
    assert _q(0.1) == flint.fmpq(*F(0.1).as_integer_ratio()) != flint.fmpq(1, 10)
    assert _q(F(2, 3)) == flint.fmpq(2, 3) and _q(-7) == flint.fmpq(-7)
    obj = np.array([[F(1, 3), F(-2, 7)], [F(5), F(1, 10)]], dtype=object)
    M = _qmat(obj)  # object arrays stay exact (not rounded to doubles)
    assert (M.nrows(), M.ncols()) == (2, 2)
    assert _entries(M) == [[F(1, 3), F(-2, 7)], [F(5), F(1, 10)]]
    Mf = _qmat(np.array([[0.1, 2.0, -3.5]]))
    assert _entries(Mf) == [[F(0.1), F(2), F(-7, 2)]]
    col = _qmat(np.array([0.5, 0.25]))  # a vector is a column
    assert (col.nrows(), col.ncols()) == (2, 1) and _entries(col) == [[F(1, 2)], [F(1, 4)]]
    one = _qmat(np.float64(3.0))  # a scalar is 1 x 1
    assert (one.nrows(), one.ncols()) == (1, 1) and _entries(one) == [[F(3)]]
    lst = _qmat([[F(1, 3)]])  # a list of Fractions is an object array too
    assert _entries(lst) == [[F(1, 3)]]


def test_exact_closed_loop_is_the_oracles():
    """A_cl (eq. 20) with l = 2 inputs, m = 1 output, n = 3 and a controller of order 2
    written exactly (1/3 is no double), against the oracle's [[A + B D_C C, B C_C],
    [B_C C, A_C]]; and a static controller."""
    rng = np.random.default_rng(3)

    def rat(shape):
        return np.array([[F(int(rng.integers(-9, 10)), int(rng.integers(1, 7)))
                          for _ in range(shape[1])] for _ in range(shape[0])], dtype=object)

    n, l, m, nc = 3, 2, 1, 2
    for _ in range(3):
        A, B, C = rat((n, n)), rat((n, l)), rat((m, n))
        AC, BC, CC, DC = rat((nc, nc)), rat((nc, m)), rat((l, nc)), rat((l, m))
        K = np.block([[DC, CC], [BC, AC]])
        ctrl = Controller(AC.astype(float), BC.astype(float), CC.astype(float),
                          DC.astype(float), exact=K)
        got = _entries(exact_closed_loop(A, B, C, ctrl))
        want = oracle.closed_loop(A.tolist(), B.tolist(), C.tolist(),
                                  oracle.Ctrl(DC.tolist(), AC.tolist(), BC.tolist(),
                                              CC.tolist()))
        assert got == want
    static = Controller(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((l, 0)),
                        DC.astype(float), exact=DC)
    got = _entries(exact_closed_loop(A, B, C, static))
    assert got == oracle.closed_loop(A.tolist(), B.tolist(), C.tolist(), oracle.Ctrl(DC.tolist()))


# ---------------------------------------------------------------- exact boundary rays
@pytest.mark.parametrize("alpha,roots,on", [
    (F(1, 2), [(2, 2)], True),  # 2 ± 2i: on arg = π/4
    (F(1, 2), [(-1, 1)], False),  # −1 ± i: on the ray's continuation through 0 (t < 0)
    (F(1, 2), [(1, 2)], False),
    (F(1), [(0, 3)], True),  # ±3i
    (F(1), [(0, 3), -1], True),
    (F(1), [(1, 3)], False),
    (F(3, 2), [(-3, 3)], True),  # −3 ± 3i: on arg = 3π/4
    (F(3, 2), [(2, 2)], False),
    (F(1, 2), [(-3, 3)], False),
    (F(1, 3), [(0, 3)], False),  # no rational direction: not decided here
    (None, [(0, 3)], False),  # a margin δ > 0: only λ = 0 can lie on the ray
    (F(1, 2), [0, (1, 2)], True),  # λ = 0 for every order
    (None, [0, -1], True),
    (F(1, 3), [0], True),
    # common non-real roots t = 1 ± 2i of Re p(t(1 + i)) and Im p(t(1 + i)): no real t
    (F(1, 2), [(-1, 3), (3, 1)], False),
    (F(1), [(2, 1), (-1, 2)], False),
])
def test_on_boundary_exactly_finds_roots_on_the_ray(alpha, roots, on):
    c = _poly(*roots)
    p = _fpoly(c + [1])
    assert _on_boundary_exactly(p, alpha) is on
    if alpha is not None:  # the oracle agrees
        direction = oracle._ray_direction(alpha / 2)
        if direction is not None and c[0] != 0:
            assert oracle._root_on_ray(p.numer(), direction) is on


def test_on_boundary_exactly_with_a_scaled_polynomial():
    """Non-monic, non-integer coefficients: the same roots, the same answer."""
    c = _poly((2, 2), -3)
    p = _fpoly([x * F(3, 7) for x in c + [1]])
    assert _on_boundary_exactly(p, F(1, 2))
    assert not _on_boundary_exactly(p, F(1))


# ---------------------------------------------------------------------- one root ball
def _z(re, im, rad=0):
    return flint.acb(flint.arb(re, rad), flint.arb(im, rad))


def test_classify_root_against_the_sector():
    flint.ctx.prec = 128
    try:
        pi = flint.arb.pi()
        # half_pi: the sign of the real part decides
        assert _classify_root(_z(-1e-30, 5), pi / 2, True) == "stable"
        assert _classify_root(_z(0, 5), pi / 2, True) == "unstable"
        assert _classify_root(_z(1, -5), pi / 2, True) == "unstable"
        assert _classify_root(_z(0, 5, 1e-9), pi / 2, True) == "undecided"
        # φ = π/4 < π/2 (tan φ = 1): unstable iff x >= 0 and |y| <= x
        phi = pi / 4
        assert _classify_root(_z(-1, 0), phi, False) == "stable"
        assert _classify_root(_z(2, 1), phi, False) == "unstable"
        assert _classify_root(_z(2, -1), phi, False) == "unstable"
        assert _classify_root(_z(1, 2), phi, False) == "stable"
        assert _classify_root(_z(1, -2), phi, False) == "stable"  # |y| is what counts
        assert _classify_root(_z(3, 0), phi, False) == "unstable"
        assert _classify_root(_z(0, 1e-3, 1e-6), phi, False) == "stable"  # y > t|x|
        assert _classify_root(_z(1, 1, 1e-9), phi, False) == "undecided"
        assert _classify_root(_z(1, 1), phi, False) == "undecided"  # tan(π/4) is a ball
        assert _classify_root(_z(0, 0, 1e-9), phi, False) == "undecided"
        # φ = 3π/4 > π/2: stable iff −x > 0 and |y| < −x (tan(π − φ) = 1)
        phi = 3 * pi / 4
        assert _classify_root(_z(-2, 1), phi, False) == "stable"
        assert _classify_root(_z(-2, -1), phi, False) == "stable"
        assert _classify_root(_z(-1, 2), phi, False) == "unstable"
        assert _classify_root(_z(-1, -2), phi, False) == "unstable"
        assert _classify_root(_z(1, 0), phi, False) == "unstable"
        assert _classify_root(_z(0, 0), phi, False) == "unstable"
        assert _classify_root(_z(1e-30, 5), phi, False) == "unstable"
        assert _classify_root(_z(-1, 1, 1e-9), phi, False) == "undecided"
        assert _classify_root(_z(0, 0, 1e-9), phi, False) == "undecided"  # meets both
        assert _classify_root(_z(-1, 0, 2), phi, False) == "undecided"
        # φ = 2π/3: tan(π/3) = √3
        phi = 2 * pi / 3
        assert _classify_root(_z(-1, 1.7), phi, False) == "stable"
        assert _classify_root(_z(-1, 1.8), phi, False) == "unstable"
        # φ = π/3: tan = √3
        phi = pi / 3
        assert _classify_root(_z(1, 1.7), phi, False) == "unstable"
        assert _classify_root(_z(1, 1.8), phi, False) == "stable"
        # φ that may be π/2 is not decided by the cones
        near = pi / 2 + flint.arb(0, 1e-20)
        assert _classify_root(_z(-1, 0), near, False) == "undecided"
        assert _classify_root(_z(1, 0), near, False) == "undecided"
    finally:
        flint.ctx.prec = 53


def test_classify_root_of_an_exact_zero():
    """λ = 0 lies in the closed unstable sector |arg λ| <= φ for every φ (it is not
    asymptotically stable): an exact zero ball is "unstable" in each branch."""
    flint.ctx.prec = 128
    try:
        pi = flint.arb.pi()
        zero = flint.acb(0)
        assert _classify_root(zero, pi / 2, True) == "unstable"
        for phi in (pi / 4, pi / 3, pi / 8, 2 * pi / 3, 3 * pi / 4):
            assert _classify_root(zero, phi, False) == "unstable"
        # a ball that touches 0 from the right half plane, inside the unstable cone
        assert _classify_root(_z(1e-3, 0, 1e-3), pi / 4, False) in ("unstable", "undecided")
    finally:
        flint.ctx.prec = 53


def test_classify_root_agrees_with_the_argument():
    """Point roots at random rationals, against the oracle's arg comparison (φ = kπ/8,
    k = 1..7, i.e. α = k/4 in (0, 2)): the verdict is the oracle's, and both decide,
    unless the root lies within 1e-6 of the ray."""
    import random

    rng = random.Random(7)
    flint.ctx.prec = 128
    try:
        for k in range(1, 8):
            phi = flint.arb(k) * flint.arb.pi() / 8
            for _ in range(40):
                re = F(rng.randint(-1000, 1000), rng.randint(1, 100))
                im = F(rng.randint(-1000, 1000), rng.randint(1, 100))
                z = flint.acb(flint.arb(flint.fmpq(re.numerator, re.denominator)),
                              flint.arb(flint.fmpq(im.numerator, im.denominator)))
                got = _classify_root(z, phi, k == 4)
                want = oracle._root_verdict(z, phi)
                if re == 0 and im == 0:
                    continue
                ang = abs(np.angle(complex(float(re), float(im))))
                if abs(ang - k * np.pi / 8) > 1e-6:
                    assert got == want != "undecided", (k, re, im, got, want)
    finally:
        flint.ctx.prec = 53


# ---------------------------------------------------------------------- whole matrices
@pytest.mark.parametrize("alpha,delta,roots,status", [
    (F(1, 2), 0, [-1], "stable"),
    (F(1, 2), 0, [(1, 2)], "stable"),  # arg 63° > 45°
    (F(1, 2), 0, [(2, 1)], "unstable"),
    (F(1, 2), 0, [(2, 2), -1], "boundary"),
    (F(1), 0, [(-1, 5), -2], "stable"),
    (F(1), 0, [(0, 5), -2], "boundary"),
    (F(1), 0, [(F(1, 2**80), 5), -2], "unstable"),  # needs more than 64 bits
    (F(1), 0, [(-F(1, 2**80), 5), -2], "stable"),
    (F(1), 0, [(-1, 20), 3], "unstable"),
    (F(3, 2), 0, [(-1, 2)], "unstable"),  # arg 117° < 135°
    (F(3, 2), 0, [(-2, 1), -1], "stable"),
    (F(3, 2), 0, [(-3, 3)], "boundary"),
    (F(7, 10), 0, [(-1, 2), (3, 2)], "unstable"),  # arg 34° < 63°
    (F(7, 10), 0, [(-1, 2), (1, 20)], "stable"),  # arg 87° > 63°
    (F(6, 5), 0, [(-1, 4)], "unstable"),  # arg 104° < 108°
    (F(6, 5), 0, [(-1, 2), (-1, F(1, 2))], "stable"),  # 117°, 153° > 108°
    (F(1, 3), 0, [0, -1], "boundary"),
    (F(1), F(1, 10), [(-1, 20)], "unstable"),  # arg 92.9° < 90° + 5.7°
    (F(1), F(1, 10), [(-1, 5)], "stable"),  # arg 101°
    (F(1), F(1, 10), [(0, 5)], "unstable"),  # on arg 90°: inside the margin, not on its ray
    (F(1, 2), F(1, 10), [(2, 2)], "unstable"),
    (F(1, 2), F(1, 10), [(1, 1), 0], "boundary"),
    (F(1, 2), F(1, 100), [(10, F(101, 10))], "unstable"),  # arg 45.28° < 45.57°
    (F(1, 2), F(1, 100), [(10, F(21, 2))], "stable"),  # arg 46.4° > 45.57°
])
def test_classify_matrix_against_the_oracle(alpha, delta, roots, status):
    M = _companion(_poly(*roots))
    want = oracle.classify(_entries(M), alpha, delta)
    res = classify_matrix(M, alpha, delta=delta)
    assert res.status == status
    assert res.unstable == (want == "unstable") and want != "undecided"
    assert res.roots == M.nrows()
    eig = np.linalg.eigvals(np.array(_entries(M), dtype=float))
    if status == "unstable":  # the deciding root is a root in the closed sector
        lam = complex(*res.eigenvalue)
        assert np.min(np.abs(eig - lam)) < 1e-6 * max(1.0, abs(lam))
        assert abs(np.angle(lam)) <= float(alpha) * np.pi / 2 + float(delta) + 1e-9
        assert res.precision > 0
    elif status == "boundary":
        lam = complex(*res.eigenvalue)
        assert abs(lam.real - eig.real.max()) < 1e-9  # the rightmost root
    else:
        assert res.eigenvalue is None and res.precision > 0


def test_a_root_on_an_irrational_ray_stays_marginal():
    """λ⁴ − 4λ² + 16 has the roots ±√3 ± i: √3 ± i lies exactly on arg λ = ±π/6, the
    boundary for α = 1/3, whose direction is not rational; no precision separates it."""
    M = _companion([16, 0, -4, 0])
    res = classify_matrix(M, F(1, 3), precisions=(64, 128))
    assert res.status == "marginal" and not res.unstable and res.precision == 128
    assert abs(res.eigenvalue[0] - 3**0.5) < 1e-9 and abs(abs(res.eigenvalue[1]) - 1) < 1e-9
    # the other roots (arg ±150°) decide: below that order the same matrix is unstable,
    # above it stable
    assert classify_matrix(M, F(1, 3) + F(1, 1000)).status == "unstable"
    assert classify_matrix(M, F(1, 3) - F(1, 1000)).status == "stable"
    # an undecided root and an unstable one (2 ± i, arg 26.6° < 30°): unstable wins
    c = _poly((2, 1))
    p = [F(0)] * 7
    for i, x in enumerate([16, 0, -4, 0, 1]):
        for j, y in enumerate(c + [1]):
            p[i + j] += x * y
    res = classify_matrix(_companion(p[:-1]), F(1, 3), precisions=(64, 128))
    assert res.status == "unstable" and abs(res.eigenvalue[0] - 2) < 1e-9
    assert abs(abs(res.eigenvalue[1]) - 1) < 1e-9


def test_classify_matrix_edge_cases():
    saved = flint.ctx.prec
    flint.ctx.prec = 77
    try:
        empty = classify_matrix(flint.fmpq_mat(0, 0), F(1, 2))
        assert empty.status == "stable" and empty.roots == 0 and not empty.unstable
        assert classify_matrix(np.array([[-1.0]]), 0.5).status == "stable"
        assert classify_matrix(np.array([[0.0, 1.0], [-1.0, 0.0]]), 1.0).status == "boundary"
        assert classify_matrix(np.array([[2.0 ** -60]]), Exact("0.5")).status == "unstable"
        with pytest.raises(ValueError):
            classify_matrix(np.array([[-1.0]]), 0.5, delta=-F(1, 10))
        assert flint.ctx.prec == 77  # the working precision is restored
        # α given as an Exact is its rational: 2 ± 2i is on the ray of α = 1/2 exactly
        M = _companion(_poly((2, 2)))
        assert classify_matrix(M, Exact("0.5")).status == "boundary"
        assert classify_matrix(M, 0.5 + 2.0**-52).status == "unstable"
        assert flint.ctx.prec == 77
    finally:
        flint.ctx.prec = saved


def test_boundary_root_is_the_rightmost():
    p = _fpoly(_poly(-5, (0, 2), 1) + [1])
    z = _boundary_root(p)
    assert z[0] == pytest.approx(1.0) and z[1] == pytest.approx(0.0, abs=1e-12)
    p = _fpoly(_poly(-5, (3, 2), 1) + [1])
    assert _boundary_root(p)[0] == pytest.approx(3.0)
    assert _boundary_root(flint.fmpq_poly([3])) is None


# ------------------------------------------------------------------- members, plants
def _exact_loop():
    """A 2-state plant (A, B, C as Fractions), a first-order controller with its exact
    matrix, and the oracle's rational closed loop."""
    A = np.array([[F(-1), F(1, 3)], [F(0), F(-2)]], dtype=object)
    B = np.array([[F(0)], [F(1)]], dtype=object)
    C = np.array([[F(1), F(0)]], dtype=object)
    K = np.array([[F(-1, 2), F(3, 10)], [F(1, 2), F(-2)]], dtype=object)
    ctrl = Controller([[-2.0]], [[0.5]], [[0.3]], [[-0.5]], exact=K)
    octrl = oracle.Ctrl([[F(-1, 2)]], [[F(-2)]], [[F(1, 2)]], [[F(3, 10)]])
    return A, B, C, ctrl, oracle.closed_loop(A.tolist(), B.tolist(), C.tolist(), octrl)


def test_classify_member_with_decay_and_margin():
    """A 2-state plant with a first-order controller, exactly: against the oracle, with a
    decay rate σ (the region shifted left) and a margin δ."""
    A, B, C, ctrl, Acl = _exact_loop()
    eig = np.linalg.eigvals(np.array(Acl, dtype=float))
    slowest = -eig.real.max()
    assert slowest > 0.5
    seen = set()
    for alpha in (F(1, 2), F(1), F(6, 5), F(3, 2)):
        for decay in (0, F(1, 2), F(2)):
            for delta in (0, F(1, 5)):
                res = classify_member(A, B, C, ctrl, alpha, decay, delta)
                want = oracle.classify(Acl, alpha, delta, decay)
                assert want != "undecided" and res.unstable == (want == "unstable")
                seen.add(want)
    assert seen == {"stable", "unstable"}
    # σ beyond the slowest mode moves it into the right half plane
    assert classify_member(A, B, C, ctrl, F(1), F(2)).unstable
    assert not classify_member(A, B, C, ctrl, F(1), 0).unstable


def test_classify_plant_member_takes_the_member_of_the_exact_box():
    """Doubles at a bound's double stand for the exact bound: a = 0.1 as written with
    b·k = −0.1 exactly gives A_cl = 0 (boundary), while the double 0.1 would not."""
    A = IntervalMatrix.from_exact([["-1"]], [["0.1"]])
    B = IntervalMatrix.from_exact([["1"]], [["1"]])
    p = IntervalPlant(Exact("0.5"), A, B, [[1.0]])
    k = Controller(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[-0.1]],
                   exact=[["-0.1"]])
    res, Aq, Bq = classify_plant_member(p, np.array([[0.1]]), np.array([[1.0]]), k)
    assert Aq[0, 0] == F(1, 10) and Bq[0, 0] == 1
    assert res.status == "boundary"
    res, Aq, _ = classify_plant_member(p, np.array([[-0.5]]), np.array([[1.0]]), k)
    assert res.status == "stable" and Aq[0, 0] == F(-1, 2)
    res, _, _ = classify_plant_member(p, np.array([[0.1]]), np.array([[1.0]]), k, decay=0.25)
    assert res.status == "unstable"
    pm = p.with_stability_margin(F(1, 10))
    res, _, _ = classify_plant_member(pm, np.array([[-0.5]]), np.array([[1.0]]), k)
    assert res.status == "stable"


def test_boundary_ray_with_rational_coefficients():
    """λ² − λ + 1/2 has the roots (1 ± i)/2, on the ray arg λ = π/4 at t = 1/2 (< 1):
    coefficients with different denominators (λ² − λ + 1, their numerators, has roots at
    ±60°)."""
    p = _fpoly([F(1, 2), -1, 1])
    assert _on_boundary_exactly(p, F(1, 2))
    assert not _on_boundary_exactly(_fpoly([1, -1, 1]), F(1, 2))
    M = _companion([F(1, 2), -1])
    assert classify_matrix(M, F(1, 2)).status == "boundary"
    assert classify_matrix(M, F(1, 3)).status == "stable"  # arg 45° > 30°
    # (1 ± i)/3 (on the ray at t = 1/3) and a stable real root −1/5
    M = _companion(_poly((F(1, 3), F(1, 3)), F(-1, 5)))
    assert _on_boundary_exactly(M.charpoly(), F(1, 2))


def test_marginal_reports_its_last_precision_and_degree():
    M = _companion([16, 0, -4, 0])
    res = classify_matrix(M, F(1, 3), precisions=(64, 96, 128))
    assert res.status == "marginal" and res.precision == 128 and res.roots == 4


def test_classify_root_straddling_the_stable_cone():
    """φ = 3π/4 (t = 1): −2 + 2i is on the boundary; a small ball about it is neither
    certainly stable nor certainly unstable."""
    flint.ctx.prec = 128
    try:
        phi = 3 * flint.arb.pi() / 4
        assert _classify_root(_z(-2, 2, 1e-9), phi, False) == "undecided"
        assert _classify_root(_z(-4, 4, 1e-9), phi, False) == "undecided"
        assert _classify_root(_z(-4, 3.9, 1e-9), phi, False) == "stable"
        assert _classify_root(_z(-4, 4.1, 1e-9), phi, False) == "unstable"
    finally:
        flint.ctx.prec = 53


def test_classify_member_decay_and_margin_decide():
    """The loop of test_classify_member_with_decay_and_margin has the eigenvalues −1.125
    and −1.937 ± 0.231i (arg ±173.2°): a decay 2/3 keeps it stable (4/3 would not), and
    α = 1.9 (171°) is stable without a margin, unstable with δ = 1/10 (176.7°)."""
    A, B, C, ctrl, Acl = _exact_loop()
    cases = [(F(1), F(2, 3), 0, "stable"), (F(1), F(4, 3), 0, "unstable"),
             (F(19, 10), 0, 0, "stable"), (F(19, 10), 0, F(1, 10), "unstable")]
    for alpha, decay, delta, want in cases:
        assert oracle.classify(Acl, alpha, delta, decay) == want
        res = classify_member(A, B, C, ctrl, alpha, decay, delta)
        assert res.unstable == (want == "unstable"), (alpha, decay, delta)


def test_classify_plant_member_uses_the_plants_margin():
    """A = [[−1, 2], [−2, −1]] (eigenvalues −1 ± 2i, arg 116.6°), α = 1.2 (108°): stable;
    with the margin δ = 1/5 (108° + 11.5°) unstable."""
    A = IntervalMatrix.from_exact([["-1", "2"], ["-2", "-1"]], [["-1", "2"], ["-2", "-1"]])
    B = IntervalMatrix.from_exact([["0"], ["1"]], [["0"], ["1"]])
    p = IntervalPlant(Exact("1.2"), A, B, [[1.0, 0.0]])
    k = Controller(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[0.0]])
    Am, Bm = np.array([[-1.0, 2.0], [-2.0, -1.0]]), np.array([[0.0], [1.0]])
    assert classify_plant_member(p, Am, Bm, k)[0].status == "stable"
    pm = p.with_stability_margin(F(1, 5))
    assert classify_plant_member(pm, Am, Bm, k)[0].status == "unstable"
