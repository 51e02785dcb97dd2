"""Exact stability of one member: rational closed loop, exact characteristic polynomial and
rigorous root enclosures (python-flint's arb balls), compared with Matignon's sector.

Every float is a rational number, so the closed loop A_cl (eq. 20) of a member and its
characteristic polynomial are computed exactly.  Its roots are isolated in certified
complex balls (repeated roots are found exactly, so Jordan blocks are no obstacle), and
each ball is compared with the unstable closed sector |arg λ| <= απ/2 in interval
arithmetic.  A root exactly on the boundary ray is detected exactly where the ray has a
rational direction (α = 1/2, 1, 3/2, and λ = 0 for every α).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .models import Controller

__all__ = ["MemberStability", "classify_member", "classify_plant_member", "classify_matrix",
           "exact_closed_loop"]


@dataclass(frozen=True)
class MemberStability:
    """``status``: "stable" (every root certainly in |arg λ| > απ/2), "unstable" (a root
    certainly in |arg λ| < απ/2), "boundary" (a root exactly on |arg λ| = απ/2 or λ = 0:
    not asymptotically stable) or "marginal" (a root that the enclosures cannot separate
    from the boundary).  ``eigenvalue`` is the midpoint of the deciding root [re, im]."""

    status: str
    eigenvalue: tuple[float, float] | None
    roots: int
    precision: int

    @property
    def unstable(self) -> bool:
        return self.status in ("unstable", "boundary")


def _q(x):
    """An exact flint rational of x (a Fraction, an :class:`folmi.exactnum.Exact`, an int,
    or a double as it is)."""
    import flint

    from .exactnum import fraction

    f = fraction(x)
    return flint.fmpq(f.numerator, f.denominator)


def _qmat(M):
    import flint

    M = np.asarray(M, dtype=object) if np.asarray(M).dtype == object else \
        np.asarray(M, dtype=float)
    if M.ndim != 2:
        M = M.reshape(M.shape[0] if M.ndim else 1, -1)
    r, c = M.shape
    return flint.fmpq_mat(r, c, [_q(x) for x in M.ravel()])


def exact_closed_loop(A, B, C, controller: Controller):
    """A_cl = Â + B̂ K Ĉ (eq. 20) in exact rational arithmetic (a flint ``fmpq_mat``).

    A, B, C: doubles (exact as they are) or object arrays of Fractions; the controller's
    matrix as written (:meth:`Controller.exact_matrix`)."""
    import flint

    A, B, C = (np.asarray(X, dtype=object) for X in (A, B, C))
    nc = controller.order
    n, l, m = A.shape[0], B.shape[1], C.shape[0]
    N = n + nc

    def block(rows: int, cols: int, parts) -> flint.fmpq_mat:
        M = flint.fmpq_mat(rows, cols)
        for (r0, c0), X in parts:
            for (i, j), x in np.ndenumerate(X):
                M[r0 + i, c0 + j] = _q(x)
        return M

    eye = np.eye(nc, dtype=int).astype(object)
    Ah = block(N, N, [((0, 0), A)])
    Bh = block(N, l + nc, [((0, 0), B), ((n, l), eye)])
    Ch = block(m + nc, N, [((0, 0), C), ((m, n), eye)])
    return Ah + Bh * _qmat(controller.exact_matrix()) * Ch


def _on_boundary_exactly(p, alpha) -> bool:
    """True if p has a root t·d, t >= 0, on the boundary ray of direction d (rational d),
    or the root 0.  ``alpha``: the exact α, or None when the ray is απ/2 + δ with a rational
    δ > 0 (then no algebraic root but 0 lies on it: e^{iδ} is transcendental)."""
    import flint

    a = alpha  # the exact α (a Fraction), or None: the ray's direction is irrational
    dirs = {Fraction(1, 2): (1, 1), Fraction(1): (0, 1), Fraction(3, 2): (-1, 1)}
    coeffs = [Fraction(int(c.p), int(c.q)) for c in p.coeffs()]  # p(λ) = Σ c_k λ^k
    if coeffs and coeffs[0] == 0:
        return True  # λ = 0
    if a is None or a not in dirs:
        return False
    c, s = dirs[a]
    re, im, dk = [], [], complex(1, 0)
    for ck in coeffs:  # p(t d) = Σ c_k d^k t^k, d = c + i s (Gaussian integer powers)
        re.append(ck * int(round(dk.real)))
        im.append(ck * int(round(dk.imag)))
        dk = dk * complex(c, s)
    pr = flint.fmpq_poly([flint.fmpq(x.numerator, x.denominator) for x in re])
    pi = flint.fmpq_poly([flint.fmpq(x.numerator, x.denominator) for x in im])
    g = pr.gcd(pi) if pi != 0 else pr
    if g.degree() < 1:
        return False
    num = g.numer()  # integer polynomial with the same roots
    for root, _ in num.complex_roots():
        if root.imag == 0 and root.real >= 0:  # real roots come with exactly zero imag part
            return True
    return False


def _classify_root(z, phi, half_pi) -> str:
    """stable / unstable / undecided for one root ball z (acb) and the unstable sector
    |arg λ| <= φ (an arb; ``half_pi``: whether φ = π/2 exactly)."""
    import flint

    x, y = z.real, abs(z.imag)
    if half_pi:
        return "stable" if x < 0 else ("unstable" if x >= 0 else "undecided")
    pi = flint.arb.pi()
    if phi < pi / 2:  # unstable sector: x >= 0 and y <= tan(φ) x
        t = phi.tan()
        if x < 0 or y > t * x:
            return "stable"
        if x >= 0 and y <= t * x:
            return "unstable"
        return "undecided"
    if not phi > pi / 2:
        return "undecided"
    t = (pi - phi).tan()  # stable cone about the negative real axis: |arg(−λ)| < π − φ
    w = -x
    if w > 0 and y < t * w:
        return "stable"
    if w <= 0 or y >= t * w:
        return "unstable"
    return "undecided"


def classify_matrix(Acl, alpha, precisions: tuple[int, ...] = (64, 256, 1024),
                    delta=0) -> MemberStability:
    """Classify an exact ``fmpq_mat`` (or a float matrix, taken as exact) against the
    sector |arg λ| > απ/2 + δ, with α and δ exact (Fractions, :class:`folmi.exactnum.Exact`
    or doubles as they are)."""
    import flint

    from .exactnum import fraction

    if isinstance(Acl, np.ndarray):
        Acl = _qmat(Acl)
    if Acl.nrows() == 0:
        return MemberStability("stable", None, 0, 0)
    p = Acl.charpoly()
    a, d = fraction(alpha), fraction(delta)
    if d < 0:
        raise ValueError("the stability margin must be >= 0")  # pragma: no mutate
    if _on_boundary_exactly(p, a if not d else None):
        return MemberStability("boundary", _boundary_root(p), p.degree(), 0)
    old = flint.ctx.prec
    try:
        undecided = None
        for prec in precisions:
            flint.ctx.prec = prec
            phi = flint.arb(_q(a)) * flint.arb.pi() / 2 + flint.arb(_q(d))
            half_pi = d == 0 and a == 1
            roots = p.complex_roots()
            undecided = None
            for z, _mult in roots:
                cls = _classify_root(z, phi, half_pi)
                if cls == "unstable":
                    return MemberStability("unstable", _mid(z), p.degree(), prec)
                if cls == "undecided" and undecided is None:
                    undecided = z
            if undecided is None:
                return MemberStability("stable", None, p.degree(), prec)
        return MemberStability("marginal", _mid(undecided), p.degree(), precisions[-1])
    finally:
        flint.ctx.prec = old


def _mid(z) -> tuple[float, float]:
    return float(z.real.mid()), float(z.imag.mid())


def _boundary_root(p) -> tuple[float, float] | None:
    roots = p.complex_roots()
    if not roots:
        return None
    z = min((r for r, _ in roots), key=lambda r: float(r.real.mid()) * -1)  # rightmost
    return _mid(z)


def classify_member(A, B, C, controller: Controller, alpha, decay=0, delta=0) -> \
        MemberStability:
    """Exact stability of the member (A, B) in closed loop with the controller (of
    A_cl + σI for a decay rate σ: the region shifted left by σ), against the sector
    |arg λ| > απ/2 + δ.  Every argument is exact: doubles as they are, Fractions,
    :class:`folmi.exactnum.Exact`, and the controller as written."""
    import flint

    M = exact_closed_loop(A, B, C, controller)
    if decay:
        N = M.nrows()
        M = M + _q(decay) * flint.fmpq_mat(N, N, [1 if i == j else 0 for i in range(N)
                                                 for j in range(N)])
    return classify_matrix(M, alpha, delta=delta)


def classify_plant_member(plant, A, B, controller: Controller, decay=0) -> \
        tuple[MemberStability, np.ndarray, np.ndarray]:
    """Exact stability of a member of the box as written: the doubles (A, B) are taken to
    the rational member inside the exact box (:meth:`IntervalPlant.exact_member`), with C
    and the region (α, δ) as written.  Returns (stability, exact A, exact B)."""
    Aq, Bq = plant.exact_member(A, B)
    alpha, delta = plant.exact_sector()
    return classify_member(Aq, Bq, plant.qC, controller, alpha, decay, delta), Aq, Bq
