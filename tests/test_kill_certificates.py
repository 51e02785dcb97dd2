"""folmi.certificates: the rigorous re-checks (vertex LMI, norm bound), the balls of the
closed loops and the exact box factors, and the solver-side certificates they re-check.

Enclosures are checked against exact rational arithmetic (fractions.Fraction); verdicts
against analytic facts (scalar loops a − b, a normal 2 x 2 loop with eigenvalues −1 ± i·w,
an upper-triangular loop whose A + Aᵀ ≺ 0 iff |a| < 2) or, for the norm bound, against the
floating-point matrix of Lemma 4 built independently in the test, with a stated slack.
"""

from __future__ import annotations

from fractions import Fraction
from types import SimpleNamespace

import cvxpy  # noqa: F401  (imported once here, not in every mutant's run of the solver tests)
import numpy as np
import pytest

from folmi import Controller, IntervalMatrix, IntervalPlant
from folmi.certificates import (
    Certificate,
    VertexSource,
    _ArraySource,
    _recheck_source,
    ball_closed_loops,
    direct_vertex_certificate,
    exact_box_factors,
    lyapunov_test,
    norm_bound_certificate,
    norm_bound_matrix,
    plant_vertex_balls,
    rigorous_norm_bound_check,
    rigorous_source_check,
    rigorous_vertex_check,
    vertex_certificate,
)
from folmi.lmi import recheck
from folmi.lmi.check import lmi_matrices
from folmi.models import closed_loop_batch

K0 = Controller.static([[-1.0]])
KZ = Controller.static([[0.0]])


def scalar(alpha: float = 0.5, a=(-2.0, -1.0), b=(0.5, 1.0)) -> IntervalPlant:
    """a ∈ [a], b ∈ [b], C = 1: with u = −y the closed loop is a − b."""
    return IntervalPlant(alpha, IntervalMatrix([[a[0]]], [[a[1]]]),
                         IntervalMatrix([[b[0]]], [[b[1]]]), [[1.0]])


def rotation(w: float, alpha: float = 0.5) -> IntervalPlant:
    """A certain loop with eigenvalues −1 ± i·w (|arg λ| = π − atan w), B = 0."""
    A = IntervalMatrix.certain([[-1.0, w], [-w, -1.0]])
    return IntervalPlant(alpha, A, IntervalMatrix.certain([[0.0], [0.0]]), [[1.0, 0.0]])


def triangular(lo: float, hi: float, alpha: float = 1.0) -> IntervalPlant:
    A = IntervalMatrix([[-1.0, lo], [0.0, -1.0]], [[-1.0, hi], [0.0, -1.0]])
    return IntervalPlant(alpha, A, IntervalMatrix.certain([[0.0], [0.0]]), [[1.0, 0.0]])


def q(x) -> Fraction:
    return Fraction(x)


def inside(e: Fraction, mid: float, rad: float) -> bool:
    return abs(e - Fraction(float(mid))) <= Fraction(float(rad))


def exact_cl(A, B, C, K, nc: int) -> np.ndarray:
    """Â + B̂ K Ĉ (eq. 20) in Fractions; A (n, n), B (n, l), C (m, n), K (l + nc, m + nc)."""
    A, B, C, K = (np.asarray(X, dtype=object) for X in (A, B, C, K))
    n, l, m = A.shape[0], B.shape[1], C.shape[0]
    N = n + nc
    Ah = np.full((N, N), Fraction(0), dtype=object)
    Ah[:n, :n] = A
    Bh = np.full((N, l + nc), Fraction(0), dtype=object)
    Bh[:n, :l] = B
    Ch = np.full((m + nc, N), Fraction(0), dtype=object)
    Ch[:m, :n] = C
    for i in range(nc):
        Bh[n + i, l + i] = Fraction(1)
        Ch[m + i, n + i] = Fraction(1)
    return Ah + Bh.dot(K).dot(Ch)


def exact_vertex(box: IntervalMatrix, signs) -> np.ndarray:
    out = box.qlower.copy()
    for (i, j), s in zip(box.uncertain_indices, signs, strict=True):
        out[i, j] = box.qupper[i, j] if s > 0 else box.qlower[i, j]
    return out


def decimal_case(seed: int, nc: int):
    """A plant and a controller of order nc whose numbers are decimals (not doubles)."""
    rng = np.random.default_rng(seed)
    n, l, m = 2, 1, 1

    def dec(shape):
        v = np.empty(shape, dtype=object)
        for idx in np.ndindex(*shape):
            v[idx] = Fraction(int(rng.integers(-30, 30)), 10)
        return v

    Alo = dec((n, n))
    Ahi = Alo + np.where(rng.random((n, n)) < 0.6, Fraction(3, 10), Fraction(0))
    Blo = dec((n, l))
    Bhi = Blo + np.where(rng.random((n, l)) < 0.7, Fraction(1, 10), Fraction(0))
    C = dec((m, n))
    K = dec((l + nc, m + nc))
    A = IntervalMatrix.from_exact(Alo, Ahi)
    B = IntervalMatrix.from_exact(Blo, Bhi)
    Cf = np.vectorize(float)(C).astype(float)
    p = IntervalPlant(0.7, A, B, Cf, exact_C=C)
    Kf = np.vectorize(float)(K).astype(float)
    if nc:
        k = Controller(Kf[l:, m:], Kf[l:, :m], Kf[:l, m:], Kf[:l, :m], exact=K)
    else:
        k = Controller.static(Kf)
        k = Controller(k.A_C, k.B_C, k.C_C, k.D_C, exact=K)
    return p, k


# ---------------------------------------------------------------- balls of closed loops
@pytest.mark.parametrize("seed,nc,decay", [(0, 0, 0.0), (1, 1, 0.0), (2, 2, 0.3), (3, 1, 0.1),
                                           (4, 0, 0.2)])
def test_ball_closed_loops_contain_the_exact_vertex_loops(seed, nc, decay):
    p, k = decimal_case(seed, nc)
    Av, Bv, C = plant_vertex_balls(p)
    Acl = ball_closed_loops(Av, Bv, C, k, decay)
    kA = len(p.A.uncertain_indices)
    signs = 2.0 * ((np.arange(p.vertex_count)[:, None] >> np.arange(p.uncertain_entries)) & 1) - 1
    N = p.n + nc
    assert Acl.mid.shape == (p.vertex_count, N, N)
    for v, s in enumerate(signs):
        Aq, Bq = exact_vertex(p.A, s[:kA]), exact_vertex(p.B, s[kA:])
        E = exact_cl(Aq, Bq, p.qC, k.exact_matrix(), nc)
        E = E + np.diag([Fraction(decay)] * N)
        for i in range(N):
            for j in range(N):
                assert inside(E[i, j], Acl.mid[v, i, j], Acl.rad[v, i, j]), (v, i, j)
    # the same vertices numbered one by one
    for v in (0, p.vertex_count - 1):
        Av1, Bv1, C1 = plant_vertex_balls(p, np.array([v]))
        one = ball_closed_loops(Av1, Bv1, C1, k, decay)
        assert np.array_equal(one.mid[0], Acl.mid[v]) and np.array_equal(one.rad[0], Acl.rad[v])


def test_closed_loop_balls_of_doubles_are_tight():
    """Doubles are exact and the identity blocks of B̂ and Ĉ are exact: the radii are only the
    rounding of the products (a few u times the entries), whatever the controller's order."""
    A = IntervalMatrix([[-1.0, 0.5], [0.25, -2.0]], [[-0.5, 0.5], [0.25, -1.0]])
    B = IntervalMatrix([[1.0], [0.0]], [[2.0], [0.5]])
    p = IntervalPlant(0.9, A, B, [[1.0, 3.0]])
    k = Controller([[-3.0, 1.0], [0.5, -2.0]], [[1.0], [2.0]], [[1.5, -0.5]], [[-0.25]])
    Av, Bv, C = plant_vertex_balls(p)
    assert np.all(Av.rad == 0) and np.all(Bv.rad == 0) and np.all(C.rad == 0)
    Acl = ball_closed_loops(Av, Bv, C, k)
    Av_, Bv_ = p.vertices()
    assert np.allclose(Acl.mid, closed_loop_batch(Av_, Bv_, p.C, k), rtol=0, atol=1e-14)
    assert np.all(Acl.rad <= 1e-14 * (1 + np.abs(Acl.mid)))
    D = ball_closed_loops(Av, Bv, C, k, decay=0.75)
    assert np.allclose(D.mid - Acl.mid, 0.75 * np.eye(4), rtol=0, atol=1e-14)
    assert np.all(D.rad <= 1e-14 * (1 + np.abs(D.mid)))


def test_vertex_balls_follow_the_vertex_numbering():
    p, _ = decimal_case(5, 0)
    Av, Bv, C = plant_vertex_balls(p)
    assert len(Av.mid) == p.vertex_count
    for v in range(p.vertex_count):
        A, B = p.vertex(v)
        assert np.array_equal(Av.mid[v], A[0] if A.ndim == 3 else A)
        assert np.array_equal(Bv.mid[v], B[0] if B.ndim == 3 else B)
    idx = np.array([3, 1])
    Ai, Bi, Ci = plant_vertex_balls(p, idx)
    assert np.array_equal(Ai.mid, Av.mid[idx]) and np.array_equal(Bi.rad, Bv.rad[idx])
    assert np.array_equal(Ci.mid, p.C) and np.array_equal(Ci.rad, p.C_radius)
    assert np.all(Ci.rad > 0) or np.all(p.C_radius == 0)


def test_vertex_source_produces_every_vertex_loop_in_chunks():
    A = IntervalMatrix([[-1.0, 0.5], [0.25, -2.0]], [[-0.5, 0.5], [0.25, -1.0]])
    B = IntervalMatrix([[1.0], [0.0]], [[2.0], [0.5]])
    p = IntervalPlant(0.9, A, B, [[1.0, 3.0]])
    k = Controller([[-3.0]], [[1.0]], [[1.5]], [[-0.25]])
    Av, Bv = p.vertices()
    full = closed_loop_batch(Av, Bv, p.C, k)
    src = VertexSource(p, k, chunk=3)
    assert src.count == 16 and src.k == 4
    chunks = list(src.chunks())
    assert [len(c) for c in chunks] == [3, 3, 3, 3, 3, 1]
    assert np.array_equal(np.concatenate(chunks), np.arange(16))
    assert np.array_equal(src.get(np.arange(16)), full)
    Am, Bm = src.members(np.array([5]))
    assert np.array_equal(Am[0], Av[5]) and np.array_equal(Bm[0], Bv[5])
    dec = VertexSource(p, k, decay=0.5)
    assert np.array_equal(dec.get(np.arange(16)), full + 0.5 * np.eye(3))
    assert [len(c) for c in dec.chunks()] == [16]
    arr = _ArraySource(full)
    assert arr.count == 16 and np.array_equal(arr.get([2, 7]), full[[2, 7]])
    assert np.array_equal(np.concatenate(list(arr.chunks())), np.arange(16))


def test_sources_are_split_in_chunks_of_2_to_14():
    As = np.full((2**14 + 3, 1, 1), -1.0)
    As[-1] = 1.0  # one unstable matrix, in the last chunk
    arr = _ArraySource(As)
    assert [len(c) for c in arr.chunks()] == [2**14, 3]
    r = _recheck_source(arr, np.eye(1, dtype=complex), 0.5)
    ref = recheck(As, np.eye(1, dtype=complex), 0.5)
    assert not r.holds and r.max_eig == ref.max_eig and np.array_equal(r.per, ref.per)
    A = IntervalMatrix([[-1.0]], [[-0.5]])
    p = IntervalPlant(0.5, A, IntervalMatrix([[0.0] * 15], [[1e-3] * 15]), [[1.0]])
    src = VertexSource(p, Controller.static(np.zeros((15, 1))))
    assert src.count == 2**16 and [len(c) for c in src.chunks()] == [2**14] * 4


# ---------------------------------------------------------------- numpy re-check of sources
def test_recheck_source_matches_recheck_and_its_tolerances():
    rng = np.random.default_rng(3)
    As = rng.normal(size=(7, 2, 2)) - 2 * np.eye(2)
    for alpha, X in ((0.6, np.array([[2.0, 0.3 + 0.1j], [0.3 - 0.1j, 1.0]])),
                     (1.4, np.array([[2.0, 0.3], [0.3, 1.0]]))):
        r, ref = _recheck_source(_ArraySource(As), X, alpha), recheck(As, X, alpha)
        assert r.max_eig == ref.max_eig and r.min_eig_P == ref.min_eig_P
        assert np.array_equal(r.per, ref.per)
        assert r.tol == pytest.approx(ref.tol, rel=1e-12) and r.holds == ref.holds
    for bad in (None, np.array([[np.nan]])):
        r = _recheck_source(_ArraySource(As[:, :1, :1]), bad, 0.5)
        assert not r.holds and r.max_eig == np.inf and r.min_eig_P == -np.inf
        assert np.all(r.per == np.inf) and len(r.per) == 7 and r.tol == (0.0, 0.0)


def test_recheck_source_tolerance_is_relative():
    """max eig must be below −1e-9·scale: L = 2a·q with a ∈ {−1e-12·s, …} fails, a = −1 holds."""
    X = np.eye(1)
    for s in (1e-3, 1.0, 1e3):
        ok = _recheck_source(_ArraySource(np.array([[[-s]], [[-2 * s]]])), s * X, 1.5)
        assert ok.holds
        tiny = _recheck_source(_ArraySource(np.array([[[-1e-12 * s]], [[-2 * s]]])), s * X, 1.5)
        assert not tiny.holds
        tl, tp = tiny.tol
        assert tl == pytest.approx(1e-9 * 2 * s * s, rel=1e-12, abs=0)
        assert tp == pytest.approx(1e-9 * s, rel=1e-12, abs=0)
    z = _recheck_source(_ArraySource(np.zeros((1, 1, 1))), np.eye(1), 1.5)
    assert z.tol[0] > 0 and not z.holds
    tiny_x = _recheck_source(_ArraySource(np.array([[[-1.0]]])), np.zeros((1, 1)), 1.5)
    assert not tiny_x.holds and tiny_x.tol[1] > 0


# ---------------------------------------------------------------- the rigorous vertex check
def test_rigorous_vertex_check_counts_the_unproved_vertices():
    """a − b at the vertices (bit 0: a, bit 1: b): −2.5, 1, −3, 0.5; two are unstable."""
    p = scalar(a=(-2.0, 1.5))
    X = np.eye(1, dtype=complex)
    for chunk in (1, 3, 4096):
        r = rigorous_vertex_check(p, K0, X, chunk=chunk)
        assert (r.holds, r.failed, r.checked) == (False, 2, 4)
        assert r.note == "2 vertices not proved"
    r = rigorous_vertex_check(p, K0, X, indices=np.array([0, 2]))
    assert r.holds and (r.failed, r.checked) == (0, 2) and r.note == ""
    r = rigorous_vertex_check(p, K0, X, indices=np.array([3]))
    assert not r.holds and (r.failed, r.checked) == (1, 1)
    r = rigorous_vertex_check(scalar(), K0, X, chunk=1)
    assert r.holds and 0 < r.bound < 1e-10 and r.checked == 4


def test_rigorous_vertex_check_is_exact_at_the_boundary():
    """a − b = 0 exactly at a vertex (on the boundary): never proved, for either lemma."""
    for alpha in (0.5, 1.5):
        X = np.eye(1, dtype=complex) if alpha < 1 else np.eye(1)
        p = scalar(alpha, a=(-2.0, 0.5), b=(0.5, 0.5))
        r = rigorous_vertex_check(p, K0, X)
        assert not r.holds and r.failed == 1 and r.checked == 2


def test_rigorous_vertex_check_uses_the_given_order():
    """−1 ± i: |arg λ| = 3π/4 > απ/2 iff α < 1.5."""
    p, X = rotation(1.0, alpha=1.6), np.eye(2)
    assert not rigorous_vertex_check(p, KZ, X).holds
    assert rigorous_vertex_check(p, KZ, X, alpha=1.4).holds
    assert not rigorous_vertex_check(rotation(1.0, alpha=1.4), KZ, X, alpha=1.6).holds
    assert rigorous_vertex_check(rotation(1.0, alpha=1.4), KZ, X).holds
    Xc = np.eye(2, dtype=complex)
    assert rigorous_vertex_check(rotation(1.0, 0.9), KZ, Xc).holds
    assert rigorous_vertex_check(rotation(1.0, 0.5), KZ, Xc, alpha=0.9).holds


def test_rigorous_vertex_check_decay():
    """σ shifts a − b ∈ [−3, −1.5]: stable iff σ < 1.5; and the rotation −1 ± i + σ."""
    p = scalar()
    for alpha, X in ((0.5, np.eye(1, dtype=complex)), (1.5, np.eye(1))):
        p = scalar(alpha)
        assert rigorous_vertex_check(p, K0, X, decay=1.25).holds
        assert not rigorous_vertex_check(p, K0, X, decay=1.75).holds
        r = rigorous_vertex_check(p, K0, X, decay=1.75)
        assert r.failed == 1  # a − b + σ = −0.75, 0.25, −1.25, −0.25 at the vertices
    # −1 ± 2i + σ, α = 1: stable iff σ < 1
    rot = rotation(2.0, alpha=1.0)
    assert rigorous_vertex_check(rot, KZ, np.eye(2), decay=0.9).holds
    assert not rigorous_vertex_check(rot, KZ, np.eye(2), decay=1.1).holds


def test_rigorous_vertex_check_refuses_bad_x():
    p = scalar()
    for X, word in ((np.array([[1.0, 0.0]]), "square"), (np.array([[np.inf]]), "finite"),
                    (np.array([[1.0, 1j], [1j, 1.0]]), "Hermitian")):
        r = rigorous_vertex_check(p, K0, X)
        assert r.holds is False and r.note.startswith("X") and word in r.note
        assert (r.failed, r.checked, r.bound) == (4, 4, np.inf)
    r = rigorous_vertex_check(p, K0, np.array([[-1.0 + 0j]]))
    assert r.holds is False and r.note == "X is not proved positive definite"
    assert (r.failed, r.checked) == (4, 4) and r.bound >= 0
    q2 = scalar(1.5)
    r = rigorous_vertex_check(q2, K0, np.array([[1.0 + 1j]]))
    assert not r.holds and "complex" in r.note


def test_rigorous_vertex_check_partition_facts():
    """X = I proves a ∈ [0, 1.5] (A + Aᵀ ≺ 0 iff |a| < 2), not [1.5, 3]; diag(3, 1) both."""
    X, D = np.eye(2), np.diag([3.0, 1.0])
    for alpha in (1.0, 1.3, 0.7):
        cx = (lambda M: M.astype(complex)) if alpha < 1 else (lambda M: M)
        assert rigorous_vertex_check(triangular(0, 1.5, alpha), KZ, cx(X)).holds
        r = rigorous_vertex_check(triangular(1.5, 3.0, alpha), KZ, cx(X))
        assert not r.holds and r.failed == 1  # only a = 3 is out
        assert rigorous_vertex_check(triangular(0, 3.0, alpha), KZ, cx(D)).holds


def test_rigorous_vertex_check_bound_is_the_largest_shift():
    p = scalar()
    small = rigorous_vertex_check(p, K0, np.eye(1, dtype=complex))
    big = rigorous_vertex_check(p, K0, 1e8 * np.eye(1, dtype=complex))
    assert small.holds and big.holds and big.bound > 1e6 * small.bound > 0


def test_rigorous_source_check_chunks_and_stops_on_x():
    p = scalar(a=(-2.0, 1.5))
    src = VertexSource(p, K0, chunk=1)
    r = rigorous_source_check(src, np.eye(1, dtype=complex), 0.5)
    assert (r.holds, r.failed, r.checked) == (False, 2, 4)
    assert r.note == "2 vertices not proved"
    ok = rigorous_source_check(VertexSource(scalar(), K0, chunk=3), np.eye(1, dtype=complex),
                               0.5)
    assert ok.holds and ok.checked == 4 and ok.note == "" and 0 < ok.bound < 1e-10
    ref = rigorous_vertex_check(scalar(), K0, np.eye(1, dtype=complex))
    assert ok.bound == ref.bound
    bad = rigorous_source_check(src, np.array([[np.nan]]), 0.5)
    assert not bad.holds and bad.note.startswith("X") and bad.checked == 1
    rot = VertexSource(rotation(1.0, alpha=1.6), KZ)  # −1 ± i: stable iff α < 1.5
    assert rigorous_source_check(rot, np.eye(2), 1.4).holds
    assert not rigorous_source_check(rot, np.eye(2), 1.6).holds
    dec = rigorous_source_check(VertexSource(scalar(), K0, decay=1.75, chunk=2),
                                np.eye(1, dtype=complex), 0.5)
    assert not dec.holds and dec.failed == 1


# ---------------------------------------------------------------- exact box factors
@pytest.mark.parametrize("seed,nc", [(0, 0), (1, 1), (6, 2), (7, 0)])
def test_exact_box_factors_enclose_every_member(seed, nc):
    """A_cl(A, B) = A_cl(A0, B0) + Σ_c δ_c M[:, c] R[c, :] with |δ_c| <= 1 at every exact vertex
    (so for the whole box), R as the exact R(K) inside its ball, A_cl0 inside its ball."""
    p, k = decimal_case(seed, nc)
    A0b, M, R = exact_box_factors(p, k)
    N = p.n + nc
    Kq = k.exact_matrix()
    cols = [("A", i, j) for i, j in p.A.uncertain_indices] + \
        [("B", i, j) for i, j in p.B.uncertain_indices]
    assert M.shape == (N, len(cols)) and R.mid.shape == (len(cols), N)
    A0 = np.where(p.A.uncertain_mask, np.vectorize(q)((p.A.lower + p.A.upper) / 2), p.A.qlower)
    B0 = np.where(p.B.uncertain_mask, np.vectorize(q)((p.B.lower + p.B.upper) / 2), p.B.qlower)
    E0 = exact_cl(A0, B0, p.qC, Kq, nc)
    for i in range(N):
        for j in range(N):
            assert inside(E0[i, j], A0b.mid[i, j], A0b.rad[i, j]), (i, j)
    # R(K) exactly: row c is s·e_j (A entry) or s·(K Ĉ)[j, :] (B entry)
    Chat = np.full((p.m + nc, N), Fraction(0), dtype=object)
    Chat[:p.m, :p.n] = p.qC
    for t in range(nc):
        Chat[p.m + t, p.n + t] = Fraction(1)
    KC = Kq.dot(Chat)
    for c, (which, i, j) in enumerate(cols):
        s = q(M[i, c])
        assert np.count_nonzero(M[:, c]) == 1 and s > 0
        exact_row = [s if (which == "A" and t == j) else Fraction(0) for t in range(N)]
        if which == "B":
            exact_row = [s * KC[j, t] for t in range(N)]
        for t in range(N):
            assert inside(exact_row[t], R.mid[c, t], R.rad[c, t]), (c, t)
    # every exact vertex: δ within [−1, 1] and the identity exact
    kA = len(p.A.uncertain_indices)
    for v in range(p.vertex_count):
        signs = 2 * ((v >> np.arange(p.uncertain_entries)) & 1) - 1
        Aq, Bq = exact_vertex(p.A, signs[:kA]), exact_vertex(p.B, signs[kA:])
        deltas = []
        for c, (which, i, j) in enumerate(cols):
            s = q(M[i, c])
            d = (Aq[i, j] - A0[i, j]) if which == "A" else (Bq[i, j] - B0[i, j])
            deltas.append(d / (s * s))
            assert abs(deltas[-1]) <= 1, (v, c)
        E = exact_cl(Aq, Bq, p.qC, Kq, nc)
        for i in range(N):
            for j in range(N):
                acc = E0[i, j]
                for c, (which, r, col) in enumerate(cols):
                    s = q(M[r, c])
                    row = (s if (which == "A" and col == j) else Fraction(0)) if which == "A" \
                        else s * KC[col, j]
                    acc += deltas[c] * (s if r == i else 0) * row
                assert acc == E[i, j], (v, i, j)


def test_exact_box_factors_of_a_subnormal_width():
    """A width of one subnormal is uncertain; its s² still reaches both bounds."""
    A = IntervalMatrix([[-1.0]], [[-1.0 + 2**-52]])
    B = IntervalMatrix([[0.0]], [[5e-324]])
    p = IntervalPlant(0.5, A, B, [[1.0]])
    _, M, R = exact_box_factors(p, K0)
    assert M.shape == (1, 2)
    for c, (lo, hi) in enumerate(((-1.0, -1.0 + 2**-52), (0.0, 5e-324))):
        mid = q((lo + hi) / 2)
        need = max(q(hi) - mid, mid - q(lo))
        assert q(M[0, c]) ** 2 >= need > 0


def test_exact_box_factors_of_narrow_entries_far_from_zero():
    """Decimal bounds far from 0 with a narrow width: the bounds' own rounding radii (not
    covered by the 8u slack on the half-width) must enter s² at both ends."""
    lo = [["100.1", "-1000.3"], ["1000.1", "100.01"]]
    hi = [["100.3", "-1000.1"], ["1000.2", "100.02"]]
    A = IntervalMatrix.from_exact(lo, hi)
    B = IntervalMatrix.from_exact([["-1000.3"], ["1234.5670001"]], [["-1000.1"], ["1234.5670002"]])
    p = IntervalPlant(0.5, A, B, [[1.0, 0.0]])
    _, M, _ = exact_box_factors(p, K0)
    cols = [(A, i, j) for i, j in A.uncertain_indices] + [(B, i, j) for i, j in B.uncertain_indices]
    assert M.shape == (2, 6)
    for c, (box, i, j) in enumerate(cols):
        mid = q((box.lower[i, j] + box.upper[i, j]) / 2)
        need = max(box.qupper[i, j] - mid, mid - box.qlower[i, j])
        assert q(M[i, c]) ** 2 >= need > 0, c


def test_exact_box_factors_of_a_certain_plant():
    p = rotation(1.0, alpha=1.2)
    A0, M, R = exact_box_factors(p, KZ)
    assert M.shape == (2, 0) and R.mid.shape == (0, 2)
    assert np.array_equal(A0.mid, [[-1.0, 1.0], [-1.0, -1.0]])
    assert np.all(A0.rad <= 1e-15)


# ---------------------------------------------------------------- the rigorous norm bound
def float_norm_bound(p: IntervalPlant, k: Controller, X, lam, alpha, decay=0.0) -> np.ndarray:
    """The Lemma 4 matrix in floating point, with M and R built here from the box (s = √r)."""
    n, nc = p.n, k.order
    N = n + nc
    A0, B0 = p.A.midpoint, p.B.midpoint
    A0cl = closed_loop_batch(A0[None], B0[None], p.C, k)[0] + decay * np.eye(N)
    Chat = np.zeros((p.m + nc, N))
    Chat[:p.m, :n] = p.C
    Chat[p.m:, n:] = np.eye(nc)
    KC = k.matrix() @ Chat
    Ms, Rs = [], []
    for which, box in (("A", p.A), ("B", p.B)):
        for i, j in box.uncertain_indices:
            s = np.sqrt(box.radius[i, j])
            m = np.zeros(N)
            m[i] = s
            Ms.append(m)
            Rs.append(np.eye(N)[j] * s if which == "A" else s * KC[j])
    M = np.array(Ms).T.reshape(N, -1)
    R = np.array(Rs).reshape(-1, N)
    return norm_bound_matrix(A0cl, M, R, X, lam, alpha)


def nb_cases():
    rng = np.random.default_rng(11)
    for t in range(60):
        alpha = [0.4, 0.8, 1.0, 1.3, 1.7][t % 5]
        n = 1 + (t % 2)
        A0 = rng.normal(size=(n, n)) - 1.5 * np.eye(n)
        rA = np.where(rng.random((n, n)) < 0.6, rng.uniform(0.05, 0.8, (n, n)), 0.0)
        B0 = rng.normal(size=(n, 1))
        rB = np.where(rng.random((n, 1)) < 0.6, rng.uniform(0.05, 0.5, (n, 1)), 0.0)
        A = IntervalMatrix(A0 - rA, A0 + rA)
        B = IntervalMatrix(B0 - rB, B0 + rB)
        p = IntervalPlant(alpha, A, B, rng.normal(size=(1, n)))
        if t % 3 == 0:
            k = Controller([[-2.0]], [[rng.normal()]], [[rng.normal()]], [[rng.normal() * 0.3]])
        else:
            k = Controller.static([[rng.normal() * 0.3]])
        N = n + k.order
        G = rng.normal(size=(N, N)) * 0.3
        XR = np.eye(N) + G @ G.T
        if alpha < 1:
            H = rng.normal(size=(N, N)) * 0.1
            X = XR + 1j * (H - H.T)
        else:
            X = XR
        if p.uncertain_entries == 0:
            continue
        q_ = p.uncertain_entries * (2 if alpha >= 1 else 1)
        lam = np.exp(rng.uniform(-2, 2, q_))
        decay = [0.0, 0.2][t % 2]
        yield p, k, X, lam, alpha, decay


def test_rigorous_norm_bound_agrees_with_the_float_matrix():
    """Sound and not much weaker: a float margin of 1e-6 (relative) decides the rigorous check."""
    decided, held = 0, 0
    for p, k, X, lam, alpha, decay in nb_cases():
        F = float_norm_bound(p, k, X, lam, alpha, decay)
        mx = float(np.linalg.eigvalsh((F + F.T) / 2)[-1])
        scale = float(np.abs(F).max())
        r = rigorous_norm_bound_check(p, k, X, lam, alpha, decay)
        if mx < -1e-6 * scale:
            assert r.holds and r.failed == 0 and r.checked == 1, (alpha, mx)
            decided += 1
            held += 1
        elif mx > 1e-6 * scale:
            assert not r.holds and r.failed == 1, (alpha, mx)
            decided += 1
    assert decided >= 40 and 10 <= held <= decided - 10


def test_rigorous_norm_bound_implies_the_vertex_inequality():
    """Lemma 4: the norm bound covers every member, the vertices in particular."""
    count = 0
    for p, k, X, lam, alpha, decay in nb_cases():
        if rigorous_norm_bound_check(p, k, X, lam, alpha, decay).holds:
            count += 1
            Av, Bv = p.vertices()
            As = closed_loop_batch(Av, Bv, p.C, k) + decay * np.eye(p.n + k.order)
            L = lmi_matrices(As, X, alpha)
            assert np.linalg.eigvalsh((L + np.swapaxes(L, -1, -2)) / 2)[:, -1].max() < 0
    assert count >= 10


def test_rigorous_norm_bound_refusals():
    p = scalar(1.5)
    X, lam = np.eye(1), np.ones(4)
    ok = rigorous_norm_bound_check(p, K0, X, lam, 1.5)
    assert ok.holds and ok.note == "" and 0 < ok.bound < 1e-10
    r = rigorous_norm_bound_check(p, K0, np.array([[1.0, 2.0]]), lam, 1.5)
    assert r.holds is False and r.note.startswith("X") and (r.bound, r.failed, r.checked) == (
        np.inf, 1, 1)
    for bad in (np.ones((2, 2)), np.array([1.0, np.nan, 1.0, 1.0]), np.array([np.inf] * 4)):
        r = rigorous_norm_bound_check(p, K0, X, bad, 1.5)
        assert r.holds is False and r.note == "multiplier is not a finite vector"
        assert (r.bound, r.failed, r.checked) == (np.inf, 1, 1)
    r = rigorous_norm_bound_check(p, K0, -X, lam, 1.5)
    assert r.holds is False and r.note == "X is not proved positive definite"
    assert (r.failed, r.checked) == (1, 1) and r.bound >= 0
    for n_lam in (2, 3, 5):
        r = rigorous_norm_bound_check(p, K0, X, np.ones(n_lam), 1.5)
        assert r.holds is False and r.note == "multiplier has the wrong size"
        assert (r.bound, r.failed, r.checked) == (np.inf, 1, 1)
    r = rigorous_norm_bound_check(scalar(0.5), K0, X.astype(complex), np.ones(2), 0.5)
    assert r.holds
    r = rigorous_norm_bound_check(scalar(0.5), K0, X.astype(complex), np.ones(4), 0.5)
    assert not r.holds and r.note == "multiplier has the wrong size"
    bad = rigorous_norm_bound_check(p, Controller.static([[4.0]]), X, lam, 1.5)
    assert not bad.holds and bad.note == "norm-bound matrix not proved negative definite"
    assert bad.failed == 1 and bad.checked == 1


def test_rigorous_norm_bound_decay_and_bound():
    """a − b ∈ [−3, −1.5] at α = 1.5 with σ: the norm bound is no better than the box."""
    p, X = scalar(1.5), np.eye(1)
    lam = np.ones(4)
    near = scalar(1.5, a=(0.0, 0.25), b=(0.75, 1.0))  # a − b ∈ [−1, −0.5]: no decay by default
    assert rigorous_norm_bound_check(near, K0, X, lam, 1.5).holds
    assert not rigorous_norm_bound_check(near, K0, X, lam, 1.5, 1.0).holds
    assert rigorous_norm_bound_check(p, K0, X, lam, 1.5, decay=0.5).holds
    assert not rigorous_norm_bound_check(p, K0, X, lam, 1.5, decay=1.6).holds
    big = rigorous_norm_bound_check(p, K0, 1e8 * X, 1e8 * lam, 1.5)
    small = rigorous_norm_bound_check(p, K0, X, lam, 1.5)
    assert big.holds and big.bound > 1e6 * small.bound


# ---------------------------------------------------------------- solver-side certificates
def test_certificate_to_dict():
    c = Certificate("vertex-lmi", True, max_eig=-1.0, min_eig_P=0.5, solver="S", status="ok",
                    iterations=3, active_vertices=4, seconds=1.234567, note="n",
                    rigorous=True, bound=1e-14, solvers_tried=["A", "S"])
    d = c.to_dict()
    assert d == {"kind": "vertex-lmi", "holds": True, "max_eig": -1.0, "rigorous": True,
                 "bound": 1e-14, "min_eig_P": 0.5, "solver": "S", "status": "ok",
                 "iterations": 3, "active_vertices": 4, "seconds": 1.2346, "note": "n",
                 "solvers_tried": ["A", "S"]}
    c.partition = SimpleNamespace(leaves=5, covered=0.75)
    d = c.to_dict()
    assert d["leaves"] == 5 and d["covered"] == 0.75
    assert d["solvers_tried"] is not c.solvers_tried


def test_lyapunov_test_of_one_matrix():
    """−1 ± i: |arg λ| = 3π/4 > απ/2 iff α < 1.5."""
    for alpha, A, holds in ((0.5, [[-1.0]], True), (0.5, [[1.0]], False),
                            (1.4, [[-1.0, 1.0], [-1.0, -1.0]], True),
                            (1.6, [[-1.0, 1.0], [-1.0, -1.0]], False)):
        c = lyapunov_test(A, alpha)
        assert c.kind == "lyapunov-lmi" and c.holds is holds
        assert c.iterations == 1 and c.active_vertices == 1 and c.seconds > 0
        if holds:
            assert c.max_eig < 0 and c.min_eig_P > 0
            X = c.P
            assert recheck(np.asarray(A, float)[None], X, alpha).holds


def test_vertex_certificate_cutting_planes():
    """One common X for scalars −1 … −8 (α = 0.5); starting from one vertex, cuts are added."""
    As = -np.arange(1.0, 9.0)[:, None, None]
    c = vertex_certificate(As, 0.5, initial=1, add=1, order=np.arange(8))
    assert c.holds and c.kind == "vertex-lmi" and c.note == ""
    assert recheck(As, c.P, 0.5).holds and c.max_eig < 0
    assert 1 <= c.active_vertices <= 8
    # a stack with an unstable matrix: no X, whatever the cuts
    Bs = np.concatenate([As, [[[0.5]]]])
    c = vertex_certificate(Bs, 0.5, initial=2, add=2)
    assert not c.holds and c.note == "no common Lyapunov matrix found on the vertices"
    # two matrices with no common X: the triangular pair a = ±3 at α = 1 with … and the cuts
    T = np.array([[[-1.0, 6.0], [0.0, -1.0]], [[-1.0, 0.0], [6.0, -1.0]]])
    c = vertex_certificate(T, 1.0, initial=1, add=1, order=np.array([0, 1]))
    assert not c.holds and c.iterations == 2 and c.active_vertices == 2
    # from a vertex source
    c = vertex_certificate(VertexSource(scalar(), K0), 0.5)
    assert c.holds and c.max_eig < 0


def test_vertex_certificate_needs_the_cut():
    """X fitted to a = 3 alone (A = [[−1, 3], [0, −1]]) need not fit a = −3; a common X exists
    (diag(1, 1/9)·… the pair is simultaneously stable: |a| < 2√x1/x2), so the cuts must add it."""
    T = np.array([[[-1.0, 3.0], [0.0, -1.0]], [[-1.0, -3.0], [0.0, -1.0]],
                  [[-1.0, 0.0], [0.0, -1.0]]])
    c = vertex_certificate(T, 1.0, initial=1, add=1, order=np.array([2, 0, 1]))
    assert c.holds and recheck(T, c.P, 1.0).holds and c.iterations >= 2


def test_direct_vertex_certificate():
    As = -np.arange(1.0, 5.0)[:, None, None]
    X, t = direct_vertex_certificate(As, 0.5)
    assert t > 0 and X is not None and recheck(As, X, 0.5).holds
    X, t = direct_vertex_certificate(np.concatenate([As, [[[1.0]]]]), 0.5)
    assert not t > 0
    T = np.array([[[-1.0, 3.0], [0.0, -1.0]], [[-1.0, -3.0], [0.0, -1.0]]])
    X, t = direct_vertex_certificate(T, 1.0, active=[0])
    assert t > 0 and recheck(T, X, 1.0).holds
    ev = np.linalg.eigvalsh(np.real(X))
    assert ev.min() >= 1 - 1e-6 and ev.max() <= 1e4 * (1 + 1e-6)


def test_norm_bound_certificate():
    c = norm_bound_certificate([[-2.0]], [[1.0]], [[1.0]], 1.5)  # a ∈ [−3, −1]
    assert c.holds and c.kind == "norm-bound-lmi" and c.note == ""
    assert c.multiplier.shape == (2,) and np.all(c.multiplier > 0)
    M = norm_bound_matrix(np.array([[-2.0]]), np.array([[1.0]]), np.array([[1.0]]), c.P,
                          c.multiplier, 1.5)
    assert np.linalg.eigvalsh(M)[-1] < 0 and c.max_eig < 0 and c.min_eig_P > 0
    c = norm_bound_certificate([[-2.0]], [[1.0]], [[1.0]], 0.5)
    assert c.holds and c.multiplier.shape == (1,)
    bad = norm_bound_certificate([[-0.5]], [[1.0]], [[1.0]], 1.5)  # a ∈ [−1.5, 0.5]
    assert not bad.holds and bad.note == "norm-bound LMI has no strictly feasible point"



def test_solver_certificates_record_what_was_run(monkeypatch):
    """The fields of a Certificate say what was solved: solver, status, rounds, vertices."""
    c = lyapunov_test([[-1.0]], 0.5, "CLARABEL")
    assert c.solver == "CLARABEL" and c.status == "optimal" and 0 < c.seconds < 60
    As = -np.arange(1.0, 5.0)[:, None, None]
    c = vertex_certificate(As, 0.5, "CLARABEL", initial=1, add=1, order=np.arange(4))
    assert c.solver == "CLARABEL" and c.status == "optimal" and 0 < c.seconds < 60
    assert c.min_eig_P > 0 and c.iterations >= 1
    T = np.array([[[-1.0, 3.0], [0.0, -1.0]], [[-1.0, -3.0], [0.0, -1.0]],
                  [[-1.0, 0.0], [0.0, -1.0]]])
    c = vertex_certificate(T, 1.0, initial=1, add=1, order=np.array([2, 0, 1]), max_iter=1)
    assert c.iterations == 1 and c.active_vertices == 2 and not c.holds  # one cut added
    c = norm_bound_certificate([[-2.0]], [[1.0]], [[1.0]], 1.5, "CLARABEL")
    assert c.solver == "CLARABEL" and c.status == "optimal" and 0 < c.seconds < 60
    assert (c.iterations, c.active_vertices) == (1, 0)


def test_norm_bound_certificate_never_trusts_a_failed_solve(monkeypatch):
    """A solver that returns no point: nothing holds, no X, no multiplier."""
    import folmi.certificates as certs

    def failed(prob, solver):
        return SimpleNamespace(status="solver_error")

    monkeypatch.setattr(certs, "solve_problem", failed)
    c = norm_bound_certificate([[-2.0]], [[1.0]], [[1.0]], 1.5)
    assert c.holds is False and c.P is None and c.multiplier is None
    assert c.max_eig == np.inf and c.min_eig_P == -np.inf and c.status == "solver_error"
    assert c.note == "norm-bound LMI has no strictly feasible point"
    c = vertex_certificate(-np.arange(1.0, 3.0)[:, None, None], 0.5, "SCS")  # through CVXPY
    assert c.holds is False and c.P is None and c.status == "solver_error"
    c = lyapunov_test([[-1.0]], 0.5, "SCS")
    assert c.holds is False and c.P is None
