"""Zero exclusion (value sets of the characteristic polynomial on the region's boundary)."""

from __future__ import annotations

import flint
import numpy as np
import pytest
from conftest import paper_controller, paper_plant

from folmi import Controller, IntervalMatrix, IntervalPlant
from folmi.exact import classify_member
from folmi.lmi.rigorous import ball
from folmi.uncertainty import scale_box
from folmi.valueset import charpoly_ball, zero_exclusion


def _exact_charpoly(A: np.ndarray) -> list:
    n = A.shape[0]
    M = flint.fmpq_mat(n, n, [flint.fmpq(*float(x).as_integer_ratio()) for x in A.ravel()])
    return M.charpoly().coeffs()  # c_0 .. c_n


def test_charpoly_balls_enclose_the_exact_coefficients():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(20, 5, 5)) * rng.uniform(0.1, 10, size=(20, 1, 1))
    c = charpoly_ball(ball(A))
    for v in range(len(A)):
        exact = _exact_charpoly(A[v])
        for k, e in enumerate(exact):
            err = abs(flint.fmpq(*float(c.mid[v, k]).as_integer_ratio()) - e)
            assert err <= flint.fmpq(*float(c.rad[v, k]).as_integer_ratio())
    assert np.all(c.rad[:, :-1] < 1e-9 * (1 + np.abs(c.mid[:, :-1])))  # tight, too


def _light(a_lo: float, a_hi: float) -> tuple[IntervalPlant, Controller]:
    """[[a, 10], [-10, 0]]: eigenvalues cross the imaginary axis at ω = 10 exactly when
    a = 0, so for a in [-0.1, 0.1] the value set touches 0 at one frequency only."""
    A = IntervalMatrix([[a_lo, 10.0], [-10.0, 0.0]], [[a_hi, 10.0], [-10.0, 0.0]])
    return (IntervalPlant(1.0, A, IntervalMatrix.certain([[0.0], [0.0]]), [[1.0, 0.0]]),
            Controller.static([[0.0]]))


def test_a_crossing_between_frequency_samples_is_not_missed():
    """The derivative bound, not the sampling, covers the frequencies between samples."""
    assert not zero_exclusion(*_light(-0.1, 0.1)).holds
    assert not zero_exclusion(*_light(0.0, 0.0)).holds  # on the boundary
    assert zero_exclusion(*_light(-0.3, -0.1)).holds


@pytest.mark.parametrize("alpha", [0.5, 1.0, 1.5])
def test_holds_only_where_sampled_members_are_stable(alpha):
    """Random boxes around a stable matrix, scaled past their margin: a box that holds
    (with its member at the lower bounds stable) has no unstable sampled member, and a box
    with a member proved unstable never holds."""
    rng = np.random.default_rng(int(alpha * 10))
    held = failed = 0
    for trial in range(12):
        n = int(rng.integers(2, 4))
        A0 = rng.normal(size=(n, n))
        ev = np.linalg.eigvals(A0)
        shift = np.max(ev.real + np.abs(ev.imag) / np.tan(alpha * np.pi / 2)) + 0.5 \
            if alpha != 1 else np.max(ev.real) + 0.5
        A0 = A0 - shift * np.eye(n)
        r = np.abs(rng.normal(size=(n, n))) * (rng.random((n, n)) < 0.6)
        B0 = rng.normal(size=(n, 1))
        rb = np.abs(rng.normal(size=(n, 1))) * (rng.random((n, 1)) < 0.5)
        k = Controller.static([[float(rng.normal()) * 0.2]])
        for rho in (0.2, 0.6, 1.2, 2.4):
            p = IntervalPlant(alpha, IntervalMatrix(A0 - rho * r, A0 + rho * r),
                              IntervalMatrix(B0 - rho * rb, B0 + rho * rb), np.ones((1, n)))
            z = zero_exclusion(p, k)
            delta = rng.uniform(-1, 1, size=(400, n, n))
            dB = rng.uniform(-1, 1, size=(400, n, 1))
            As = A0 + rho * r * delta
            Bs = B0 + rho * rb * dB
            Acl = As + Bs @ k.D_C @ np.ones((1, n))
            ev = np.linalg.eigvals(Acl)
            marg = np.min(np.abs(np.angle(ev)) - alpha * np.pi / 2, axis=1)
            worst = int(np.argmin(marg))
            proved_unstable = marg[worst] < 0 and classify_member(
                As[worst], Bs[worst], np.ones((1, n)), k, alpha).unstable
            base_stable = classify_member(p.A.lower, p.B.lower, p.C, k, alpha).status == "stable"
            if z.holds and base_stable:
                held += 1
                assert not proved_unstable, (trial, rho)
            if proved_unstable:
                failed += 1
                assert not (z.holds and base_stable)
    assert held >= 5 and failed >= 3  # both sides were exercised


def test_example_1_table_1_box_just_below_the_margin():
    """One box, no branching: the value-set test proves ρ = 1.28 (the common Lyapunov matrix
    stops near 1.0); at the scale of a member proved unstable it must fail."""
    p, k = paper_plant(1), paper_controller(1, 1)
    assert zero_exclusion(scale_box(p, 1.28), k).holds
    assert not zero_exclusion(scale_box(p, 1.29), k).holds


def test_chunked_evaluation_gives_the_same_proof(monkeypatch):
    """Vertices streamed in chunks (as for 2^20 vertices): the same verdict and leaves."""
    import folmi
    import folmi.stability as stability
    import folmi.valueset as valueset

    p, k = paper_plant(1), paper_controller(1, 1)
    box = scale_box(p, 1.25)  # one common Lyapunov matrix fails here
    whole = zero_exclusion(box, k)
    monkeypatch.setattr(valueset, "CHUNK", 2**7)
    monkeypatch.setattr(valueset, "BLOCK", 2**9)
    monkeypatch.setattr(stability, "STREAM", 2**8)
    parts = zero_exclusion(box, k)
    assert whole.holds and parts.holds and parts.intervals == whole.intervals
    v = folmi.verify(box, k, samples=100, budget=20)
    assert v.verdict == "certified" and v.certificate.kind == "zero-exclusion"
    assert not zero_exclusion(scale_box(p, 1.29), k).holds


def test_octagon_filter_keeps_the_convex_hull():
    """Akl-Toussaint pre-filtering (for large vertex sets) does not change the hull."""
    from scipy.spatial import ConvexHull

    from folmi.valueset import _outside_octagon

    rng = np.random.default_rng(0)
    reduced = 0
    for t in range(40):
        pts = rng.normal(size=(5000, 2)) @ rng.normal(size=(2, 2)) + rng.normal(size=2)
        if t % 3 == 0:
            pts = np.round(pts, 1)  # duplicates and collinear points
        kept = _outside_octagon(pts)
        reduced += len(kept) < len(pts) / 4
        hull = {tuple(p) for p in pts[ConvexHull(pts).vertices]}
        assert hull == {tuple(p) for p in kept[ConvexHull(kept).vertices]}
    assert reduced >= 30


def _scaled_plant(p: IntervalPlant, e: int) -> IntervalPlant:
    """The box times 2^e (exact): the eigenvalues scale, the sectors do not."""
    s = 2.0**e
    return IntervalPlant(p.alpha, IntervalMatrix(p.A.lower * s, p.A.upper * s),
                         IntervalMatrix(p.B.lower * s, p.B.upper * s), p.C, p.name)


@pytest.mark.parametrize("e", [-1000, -60, 60, 350])
def test_zero_exclusion_is_invariant_under_powers_of_two(e):
    """Scaling the whole loop by 2^e changes no verdict: the stable box holds and the
    unstable one fails at every scale (the closed loops are divided by a power of two before
    the characteristic polynomial is formed, so 2^350 with n = 3 cannot overflow)."""
    p, k = _light(-0.3, -0.1)  # every member stable
    assert zero_exclusion(_scaled_plant(p, e), k).holds
    q, _ = _light(-0.1, 0.1)  # a = 0 crosses the boundary
    assert not zero_exclusion(_scaled_plant(q, e), k).holds


@pytest.mark.parametrize("n, e", [(3, 350), (12, 87), (20, 52)])
def test_overflow_proves_nothing(monkeypatch, n, e):
    """Without the scaling, the coefficients of a loop with entries 2^e overflow to inf /
    NaN; the test must then fail closed (the audit's cases: every interval counted as
    proved and R = max(1, NaN) = 1 made such boxes CERTIFIED with Re λ = +5e92)."""
    import folmi.valueset as vs

    monkeypatch.setattr(vs, "loop_scale", lambda *a, **kw: 1.0)
    rng = np.random.default_rng(n)
    A0 = rng.normal(size=(n, n)) * 2.0**e
    A0[0, 0] = abs(A0).sum() * 2  # a large positive eigenvalue: every member unstable
    hi = A0.copy()
    hi[0, 0] += 2.0 ** (e - 20)  # one uncertain entry: two vertices
    A = IntervalMatrix(A0, hi)
    p = IntervalPlant(0.8, A, IntervalMatrix.certain(np.ones((n, 1))), np.ones((1, n)))
    k = Controller.static([[0.0]])
    with np.errstate(all="ignore"):
        z = zero_exclusion(p, k)
    assert not z.holds
