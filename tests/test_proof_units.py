"""Unit tests of the proof code, each against exact arithmetic (Fractions, flint's arb):
every ball encloses the exact value, every guard refuses what it must.  Small and fast, so
that mutation testing (tools/mutation.py) can run them for every mutant."""

from __future__ import annotations

from fractions import Fraction

import flint
import numpy as np
import pytest

from folmi import Controller, IntervalMatrix, IntervalPlant
from folmi.exactnum import (
    Exact,
    NotFinite,
    clamp,
    decimal_string,
    down,
    fraction,
    radius,
    up,
)
from folmi.lmi.rigorous import (
    ALPHA_REL,
    Ball,
    U,
    as_ball,
    ball,
    bmatmul,
    cos_sin_ball,
    hermitian_problem,
    scalar_ball,
)

RNG = np.random.default_rng(11)


def _q(x: float) -> Fraction:
    return Fraction(float(x))


def _inside(exact: Fraction, b_mid: float, b_rad: float) -> bool:
    return abs(exact - _q(b_mid)) <= _q(b_rad)


# --------------------------------------------------------------------- exact numbers
def test_exact_numbers_round_and_parse_exactly():
    tenth = Fraction(1, 10)
    assert fraction("0.1") == tenth and fraction(0.1) == Fraction(0.1) != tenth
    assert fraction("9007199254740993") == 2**53 + 1 and fraction("3/7") == Fraction(3, 7)
    assert _q(down(tenth)) < tenth < _q(up(tenth)) and up(tenth) == 0.1 > down(tenth)
    assert down(Fraction(1, 2)) == up(Fraction(1, 2)) == 0.5
    x = Exact("0.1")
    assert float(x) == 0.1 and x.q == tenth and fraction(x) == tenth
    for bad in ("nan", "inf", "1e999"):
        with pytest.raises(NotFinite):
            Exact(bad)
    with pytest.raises(TypeError):
        fraction(True)


def test_radius_bounds_the_distance_from_the_rational():
    q = np.array([[Fraction(1, 10), Fraction(1, 3)], [Fraction(2), Fraction(-7, 11)]],
                 dtype=object)
    f = np.vectorize(float)(q)
    r = radius(q, f)
    for idx in np.ndindex(q.shape):
        d = abs(q[idx] - _q(f[idx]))
        assert d <= _q(r[idx]) and (r[idx] == 0) == (d == 0)
        assert r[idx] <= 2 * U * abs(f[idx])  # and tight
    assert not radius(None, f).any()


def test_clamp_and_decimal_strings():
    lo = np.array([[Fraction(1, 10)]], dtype=object)
    hi = np.array([[Fraction(3, 10)]], dtype=object)
    lo_f, hi_f = np.array([[0.1]]), np.array([[0.3]])
    assert clamp(np.array([[0.1]]), lo, hi, lo_f, hi_f)[0, 0] == Fraction(1, 10)
    assert clamp(np.array([[0.3]]), lo, hi, lo_f, hi_f)[0, 0] == Fraction(3, 10)
    assert clamp(np.array([[0.05]]), lo, hi, lo_f, hi_f)[0, 0] == Fraction(1, 10)
    assert clamp(np.array([[0.2]]), lo, hi, lo_f, hi_f)[0, 0] == Fraction(0.2)
    assert decimal_string(Fraction(-1, 8)) == "-0.125"
    assert decimal_string(Fraction(3)) == "3" and decimal_string(Fraction(1, 3)) == "1/3"
    for v in (0.1, -2.5e-7, 1e22, 5e-324):
        assert Fraction(decimal_string(Fraction(v))) == Fraction(v)


# --------------------------------------------------------------------- balls
def test_scalar_ball_contains_the_rational():
    for text in ("0.1", "1e-30", "123.456", "-7.77", "0.5"):
        b = scalar_ball(Exact(text))
        assert _inside(Fraction(text), b.mid, b.rad)
        assert (b.rad == 0) == (Fraction(float(text)) == Fraction(text))
    b = scalar_ball(0.1)  # a double is exact as it is
    assert b.rad == 0 and b.mid == 0.1


def test_ball_arithmetic_encloses_exact_results():
    a = RNG.normal(size=(6, 4, 4)) * 10.0 ** RNG.integers(-5, 5, size=(6, 1, 1))
    b = RNG.normal(size=(6, 4, 4))
    ra = np.abs(a) * 1e-14
    A, B = Ball(a, ra), ball(b)
    S, P, D = A + B, bmatmul(A, B), A - B
    T = A.T
    for v in range(len(a)):
        for i in range(4):
            for j in range(4):
                # the exact members at the corners of A's ball (worst case for the radius)
                for sgn in (-1, 1):
                    x = _q(a[v, i, j]) + sgn * _q(ra[v, i, j])
                    assert _inside(x + _q(b[v, i, j]), S.mid[v, i, j], S.rad[v, i, j])
                    assert _inside(x - _q(b[v, i, j]), D.mid[v, i, j], D.rad[v, i, j])
                exact = sum(_q(a[v, i, k]) * _q(b[v, k, j]) for k in range(4))
                assert _inside(exact, P.mid[v, i, j], P.rad[v, i, j])
                assert T.mid[v, i, j] == a[v, j, i] and T.rad[v, i, j] == ra[v, j, i]
    s = scalar_ball(Exact("0.1"))
    Sc = A.scale(s)
    for idx in np.ndindex(a.shape):
        for sgn in (-1, 1):
            x = _q(a[idx]) + sgn * _q(ra[idx])
            assert _inside(x * Fraction(1, 10), Sc.mid[idx], Sc.rad[idx])
    assert as_ball(A) is A and not as_ball(b).rad.any()
    assert A[0].mid.shape == (4, 4) and (-A).rad is A.rad
    assert not Ball(np.array([np.inf]), np.zeros(1)).finite and A.finite


def test_scale_eye_is_the_scalar_times_identity():
    s = scalar_ball(Exact("0.3"))
    E = s.scale_eye((2, 3, 3))
    assert np.array_equal(E.mid, np.broadcast_to(0.3 * np.eye(3), (2, 3, 3)))
    assert np.array_equal(E.rad, np.broadcast_to(s.rad * np.eye(3), (2, 3, 3)))
    assert s.rad > 0


@pytest.mark.parametrize("alpha", [0.3, 0.75, 1.0, 1.2, 1.6])
def test_cos_sin_balls_contain_the_exact_angle_for_every_order_nearby(alpha):
    c, s = cos_sin_ball(alpha)
    flint.ctx.prec = 200
    try:
        for a in (alpha, alpha * (1 - ALPHA_REL), alpha * (1 + ALPHA_REL)):
            aq = flint.arb(flint.fmpq(*Fraction(a).as_integer_ratio()))
            pi = flint.arb.pi()
            th = (1 - aq) * pi / 2 if alpha < 1 else pi - aq * pi / 2
            for val, b in ((th.cos(), c), (th.sin(), s)):
                lo = flint.arb(flint.fmpq(*_q(b.mid - b.rad).as_integer_ratio()))
                hi = flint.arb(flint.fmpq(*_q(b.mid + b.rad).as_integer_ratio()))
                assert lo <= val <= hi
    finally:
        flint.ctx.prec = 53
    assert c.rad < 1e-13


def test_lemma_2_just_below_one_proves_nothing():
    c, s = cos_sin_ball(1 - 4 * U)
    assert np.isnan(c.mid) and np.isnan(s.rad)
    assert np.isfinite(cos_sin_ball(0.999)[0].mid)


def test_hermitian_problem_names_every_defect():
    S = np.array([[2.0, 1.0], [1.0, 3.0]])
    H = S + 1j * np.array([[0.0, 0.5], [-0.5, 0.0]])
    assert hermitian_problem(S, 1.2) == "" and hermitian_problem(S, 0.5) == ""
    assert hermitian_problem(H, 0.5) == ""
    assert hermitian_problem(S + 0j, 1.2) == ""  # complex type, zero imaginary part
    assert "symmetric" in hermitian_problem(S + np.array([[0, 1e-15], [0, 0]]), 1.2)
    assert "Hermitian" in hermitian_problem(S + np.array([[0, 1e-15], [0, 0]]), 0.5)
    assert "Hermitian" in hermitian_problem(S + 1j * np.array([[0, 0.5], [0.5, 0]]), 0.5)
    assert "complex" in hermitian_problem(H, 1.0)
    assert "complex" in hermitian_problem(H, 1.5)
    assert "finite" in hermitian_problem(np.array([[np.nan]]), 1.0)
    for bad in (np.zeros((2, 3)), np.zeros((0, 0)), np.zeros(3), np.zeros((2, 2, 2))):
        assert "square" in hermitian_problem(bad, 1.0)


# --------------------------------------------------------------------- models as written
def test_vertex_balls_contain_the_exact_vertices():
    A = IntervalMatrix.from_exact([["0.1", "-0.3"], ["1/3", "2"]],
                                  [["0.7", "-0.3"], ["0.4", "2"]])
    B = IntervalMatrix.from_exact([["0.2"], ["5e-324"]], [["0.2"], ["1e-323"]])
    p = IntervalPlant(0.8, A, B, [[1.0, 0.0]])
    assert p.uncertain_entries == 3 and A.uncertain_mask.tolist() == [[True, False],
                                                                      [True, False]]
    from folmi.models import sign_patterns

    signs = sign_patterns(p.uncertain_entries)
    Ab, Bb = p.vertex_balls(signs)
    kA = 2
    for v, sg in enumerate(signs):
        for X, box, sub in ((Ab, A, sg[:kA]), (Bb, B, sg[kA:])):
            unc = box.uncertain_indices.tolist()
            for i in range(box.shape[0]):
                for j in range(box.shape[1]):
                    if [i, j] in unc:
                        t = sub[unc.index([i, j])]
                        exact = box.qupper[i, j] if t > 0 else box.qlower[i, j]
                    else:
                        exact = box.qlower[i, j]
                    assert _inside(exact, X.mid[v, i, j], X.rad[v, i, j])


def test_scaled_and_split_boxes_are_exact():
    A = IntervalMatrix.from_exact([["0.1"]], [["0.3"]])
    half = A.scaled(0.5)
    assert half.qlower[0, 0] == Fraction(3, 20) and half.qupper[0, 0] == Fraction(1, 4)
    assert A.scaled(0).is_certain and A.scaled(0).qlower[0, 0] == Fraction(1, 5)
    from folmi.models import split_box

    lo, hi = split_box(A, 0, 0, 0.2)
    assert lo.qupper[0, 0] == hi.qlower[0, 0] == Fraction(0.2)
    assert lo.qlower[0, 0] == Fraction(1, 10) and hi.qupper[0, 0] == Fraction(3, 10)
    with pytest.raises(ValueError):
        split_box(A, 0, 0, 0.3000001)
    sub = A.sub_box(np.array([[0.1]]), np.array([[0.2]]))
    assert sub.qlower[0, 0] == Fraction(1, 10) and sub.qupper[0, 0] == Fraction(0.2)
    assert A.exact_member(np.array([[0.1]]))[0, 0] == Fraction(1, 10)  # the bound itself
    assert A.contains_exactly([["0.3"]]) and not A.contains_exactly([["0.31"]])
    C = IntervalMatrix.from_exact([["0.3"]], [["0.5"]])
    assert C.contains_exactly([["0.3"]]) and not C.contains_exactly([[0.3]])  # 0.3 < 3/10


def test_exact_box_factors_contain_the_box_as_written():
    """The norm-bound factors A_cl0 + M diag(δ) R, |δ| <= 1: each uncertain entry's s² (the
    column of M times its row of R) reaches the exact bounds from the rounded midpoint, and
    A_cl0 contains the exact closed loop at that midpoint (C and K as written)."""
    from folmi.certificates import exact_box_factors
    from folmi.exact import exact_closed_loop

    A = IntervalMatrix.from_exact([["-1.1", "0.1"], ["0.3", "-2"]],
                                  [["-0.9", "0.1"], ["0.7", "-2"]])
    B = IntervalMatrix.from_exact([["1"], ["0"]], [["1.2"], ["5e-324"]])
    p = IntervalPlant(1.0, A, B, [[0.1, 1.0]], exact_C=[["0.1", "1"]])
    k = Controller(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[-0.7]],
                   exact=[["-0.7"]])
    A0, M, R = exact_box_factors(p, k)
    cols = [("A", i, j) for i, j in A.uncertain_indices] + \
        [("B", i, j) for i, j in B.uncertain_indices]
    assert M.shape[1] == len(cols) == 4
    for c, (which, i, j) in enumerate(cols):
        box = A if which == "A" else B
        mid = _q((box.lower[i, j] + box.upper[i, j]) / 2)
        need = max(box.qupper[i, j] - mid, mid - box.qlower[i, j])
        s = _q(M[i, c])
        assert s * s >= need > 0
    Am = np.where(A.uncertain_mask, (A.lower + A.upper) / 2, 0).astype(object)
    Am = np.where(A.uncertain_mask, np.vectorize(_q)(Am), A.qlower)
    Bm = np.where(B.uncertain_mask, np.vectorize(_q)((B.lower + B.upper) / 2), B.qlower)
    exact = exact_closed_loop(Am, Bm, p.qC, k)
    for i in range(2):
        for j in range(2):
            e = Fraction(int(exact[i, j].p), int(exact[i, j].q))
            assert _inside(e, A0.mid[i, j], A0.rad[i, j]), (i, j)
    assert A0.rad.max() > 0  # C and K as written are not doubles


def _frac_matrix(M: np.ndarray) -> np.ndarray:
    return np.vectorize(_q, otypes=[object])(M)


def _exact_sym_blocks(W: np.ndarray, c: Fraction, s: Fraction) -> np.ndarray:
    """Sym(Θ ⊗ W) = [[s (W + Wᵀ), −c (W − Wᵀ)], [c (W − Wᵀ), s (W + Wᵀ)]] in rationals."""
    Wq = _frac_matrix(W)
    S, D = Wq + Wq.T, Wq - Wq.T
    return np.block([[s * S, -c * D], [c * D, s * S]])


@pytest.mark.parametrize("alpha", [0.6, 1.0, 1.3])
def test_sector_and_q_balls_enclose_the_exact_matrices(alpha):
    """rigorous_sector (eq. 13 / 16) and q_ball against exact arithmetic, with cos θ and
    sin θ taken at the centres of their balls (whose radii are then added by hand)."""
    from folmi.lmi.rigorous import q_ball, rigorous_sector

    W = RNG.normal(size=(3, 3))
    L = rigorous_sector(ball(W[None]), alpha)[0]
    c, s = cos_sin_ball(alpha)
    if alpha >= 1:
        exact = _exact_sym_blocks(W, _q(c.mid), _q(s.mid))
        slack = 2 * np.abs(W).max() * (c.rad + s.rad) * 2
    else:
        Wq = _frac_matrix(W)
        exact, slack = Wq + Wq.T, 0.0
    assert L.mid.shape == exact.shape
    for idx in np.ndindex(exact.shape):
        assert abs(exact[idx] - _q(L.mid[idx])) <= _q(L.rad[idx]) + _q(slack), idx
        assert L.rad[idx] < 1e-12 * max(1.0, abs(L.mid[idx])) + slack  # tight
    X = RNG.normal(size=(3, 3))
    X = X @ X.T + np.eye(3)
    if alpha < 1:
        Y = RNG.normal(size=(3, 3))
        Xc = X + 1j * (Y - Y.T)
        Q = q_ball(Xc, alpha)
        for idx in np.ndindex(X.shape):  # Q = 2 (cos θ X_R − sin θ X_I)
            e = 2 * (_q(c.mid) * _q(Xc.real[idx]) - _q(s.mid) * _q(Xc.imag[idx]))
            tol = 2 * (_q(c.rad) * abs(_q(Xc.real[idx])) + _q(s.rad) * abs(_q(Xc.imag[idx])))
            assert abs(e - _q(Q.mid[idx])) <= _q(Q.rad[idx]) + tol, idx
        assert np.allclose(Q.mid, 2 * (c.mid * Xc.real - s.mid * Xc.imag), rtol=1e-15)
    else:
        Q = q_ball(X, alpha)
        assert np.array_equal(Q.mid, X) and not Q.rad.any()


def test_spd_proof_covers_every_member_of_the_ball():
    """A positive definite centre S (smallest eigenvalue μ) with a radius r on the diagonal:
    the member S − rI is indefinite for r = 1.5 μ, so nothing may be proved, whether the
    centre is given exactly symmetric or with a small antisymmetric part covered by the
    radius; for r = μ / 100 (and a well-conditioned S) the ball is proved."""
    from folmi.lmi.rigorous import spd_proof

    for trial in range(40):
        n = 2 + trial % 4
        Q, _ = np.linalg.qr(RNG.standard_normal((n, n)))
        lam = np.concatenate([[0.05], RNG.uniform(1, 2, n - 1)])
        S = (Q * lam) @ Q.T
        S = (S + S.T) / 2
        mu = float(np.linalg.eigvalsh(S).min())
        K = np.triu(RNG.normal(size=(n, n)) * 1e-9, 1)
        K = K - K.T  # antisymmetric: S + K is not symmetric, S is a member if rad >= |K|
        for mid in (S, S + K):
            big = np.eye(n) * 1.5 * mu + np.abs(K)
            small = np.eye(n) * mu / 100 + np.abs(K)
            assert not spd_proof(Ball(mid, big)).ok[0], trial
            assert spd_proof(Ball(mid, small)).ok[0], trial


def test_spd_proof_decides_each_matrix_of_a_stack_on_its_own():
    """One stack, each matrix with its own fate: proved, a non-positive diagonal, a
    non-finite centre, a non-finite radius, an indefinite matrix; the verdicts (and the
    shifts, in each matrix's own units) are per matrix, not for the stack as a whole."""
    from folmi.lmi.rigorous import spd_proof

    eye = np.eye(3)
    bad_diag = np.diag([1.0, -1.0, 1.0])
    nan_mid = eye.copy()
    nan_mid[0, 1] = nan_mid[1, 0] = np.nan
    indefinite = np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    mids = np.array([eye, bad_diag, nan_mid, eye, indefinite, 4.0 * eye])
    rads = np.zeros_like(mids)
    rads[3, 2, 2] = np.inf
    proof = spd_proof(Ball(mids, rads))
    assert proof.ok.tolist() == [True, False, False, False, False, True]
    assert proof.shift[0] > 0 and np.isfinite(proof.shift[5])
    assert proof.shift[5] > proof.shift[0]  # the shift scales with the matrix (4 I)
    assert proof.shift[5] < 1e-13
    single = spd_proof(Ball(eye, np.zeros((3, 3))))
    assert single.ok.tolist() == [True] and single.shift[0] == proof.shift[0]


def test_value_set_margins_bound_every_member_of_the_balls():
    """valueset._margins: a lower bound of Re(ū p) over every p in the balls (checked at the
    balls' corners in exact arithmetic), and −inf for a direction that is not a unit one."""
    from folmi.valueset import _margins, _unit

    V, G = 5, 7
    Pr = Ball(RNG.normal(size=(V, G)), np.abs(RNG.normal(size=(V, G))) * 1e-3)
    Pi = Ball(RNG.normal(size=(V, G)), np.abs(RNG.normal(size=(V, G))) * 1e-3)
    ur, ui = _unit(RNG.normal(size=G), RNG.normal(size=G))
    assert np.all(ur * ur + ui * ui <= 1)
    m = _margins(Pr, Pi, ur, ui)
    for g in range(G):
        worst = min(
            (_q(Pr.mid[v, g]) + a * _q(Pr.rad[v, g])) * _q(ur[g])
            + (_q(Pi.mid[v, g]) + b * _q(Pi.rad[v, g])) * _q(ui[g])
            for v in range(V) for a in (-1, 1) for b in (-1, 1))
        assert _q(m[g]) <= worst
        assert worst - _q(m[g]) < 1e-12  # and it is the minimum, up to rounding
    too_long = _margins(Pr, Pi, ur * 1.01, ui * 1.01)
    assert np.all(np.isneginf(too_long))
    zr, zi = _unit(np.zeros(2), np.zeros(2))  # no direction: (1, 0)
    assert zr.tolist() == [1.0, 1.0] and zi.tolist() == [0.0, 0.0]


@pytest.mark.parametrize("alpha", [0.5, 1.2])
def test_value_set_basis_encloses_powers_and_angles(alpha):
    """valueset._basis: balls of ω^k cos kφ and ω^k sin kφ (φ = απ/2, for every order within
    ALPHA_REL·α of α) for ω from 1e-200 (underflow of ω^k) to 1e3, against arb at 200 bits."""
    from folmi.valueset import _basis

    omega = np.array([0.0, 1e-200, 1e-3, 0.7, 1.0, 3.3, 1e3])
    N = 6
    B = _basis(omega, alpha * np.pi / 2, N)
    flint.ctx.prec = 200
    try:
        for a in (alpha, alpha * (1 - ALPHA_REL), alpha * (1 + ALPHA_REL)):
            _basis_encloses(B, omega, N, a)
    finally:
        flint.ctx.prec = 53


def _scalar_box(lo: float, hi: float, alpha: float = 1.0) -> IntervalPlant:
    return IntervalPlant(alpha, IntervalMatrix([[lo]], [[hi]]), IntervalMatrix.certain([[1.0]]),
                         [[1.0]])


def test_zero_exclusion_tests_the_decayed_region():
    """a in [-1.2, -0.8]: no eigenvalue on the imaginary axis; with decay σ = 1 the
    eigenvalues of A + σI, in [-0.2, 0.2], cross it at ω = 0."""
    from folmi.valueset import zero_exclusion

    p, k = _scalar_box(-1.2, -0.8), Controller.static([[0.0]])
    assert zero_exclusion(p, k).holds
    assert not zero_exclusion(p, k, decay=1.0).holds
    assert not zero_exclusion(p, k, decay=Exact("1.0")).holds


def test_zero_exclusion_fails_closed_when_the_loop_overflows():
    """Entries of 1e300 (the Python API does not refuse them): the scale overflows, so
    nothing is proved."""
    from folmi.valueset import zero_exclusion

    p = IntervalPlant(1.0, IntervalMatrix([[-1e300, 0.0], [0.0, -1e300]],
                                          [[-0.5e300, 0.0], [0.0, -1e300]]),
                      IntervalMatrix.certain([[1e300], [1e300]]), [[1e300, 1e300]])
    z = zero_exclusion(p, Controller.static([[1e10]]))
    assert not z.holds


def test_value_set_coefficients_do_not_depend_on_the_chunk_size(monkeypatch):
    """The vertex coefficient balls are the same whether the 2^k vertices are formed at
    once or 3 at a time (every vertex in its own row)."""
    import folmi.valueset as vs

    A = IntervalMatrix([[-1.0, 0.5], [-2.0, -3.0]], [[-0.5, 0.7], [-1.0, -3.0]])
    p = IntervalPlant(0.8, A, IntervalMatrix([[0.0], [1.0]], [[0.0], [1.5]]), [[1.0, 0.0]])
    k = Controller.static([[-0.3]])
    whole, K1, r1 = vs._coefficients(p, k, 0.0, 4.0)
    monkeypatch.setattr(vs, "CHUNK", 3)
    parts, K2, r2 = vs._coefficients(p, k, 0.0, 4.0)
    assert np.array_equal(whole.mid, parts.mid) and np.array_equal(whole.rad, parts.rad)
    assert np.array_equal(K1, K2) and r1 == r2 and whole.mid.shape == (16, 3)


def _basis_encloses(B: Ball, omega: np.ndarray, N: int, alpha: float) -> None:
    G = len(omega)
    phi = flint.arb(flint.fmpq(*Fraction(alpha).as_integer_ratio())) * flint.arb.pi() / 2
    for k in range(N + 1):
        for g, w in enumerate(omega):
            wk = flint.arb(flint.fmpq(*Fraction(float(w)).as_integer_ratio())) ** k
            for col, val in ((g, wk * (k * phi).cos()), (G + g, wk * (k * phi).sin())):
                mid = flint.arb(flint.fmpq(*_q(B.mid[k, col]).as_integer_ratio()))
                rad = flint.arb(flint.fmpq(*_q(B.rad[k, col]).as_integer_ratio()))
                assert abs(val - mid) <= rad, (k, w, alpha)
