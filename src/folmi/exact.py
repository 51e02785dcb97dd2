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

from .models import Controller, augmented

__all__ = ["MemberStability", "classify_member", "classify_matrix", "exact_closed_loop"]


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


def _q(x: float):
    import flint

    f = Fraction(float(x))
    return flint.fmpq(f.numerator, f.denominator)


def _qmat(M: np.ndarray):
    import flint

    M = np.asarray(M, dtype=float)
    r, c = M.shape
    return flint.fmpq_mat(r, c, [_q(x) for x in M.ravel()])


def exact_closed_loop(A, B, C, controller: Controller):
    """A_cl = Â + B̂ K Ĉ (eq. 20) in exact rational arithmetic (a flint ``fmpq_mat``)."""
    nc = controller.order
    Ah, Bh, Ch = augmented(np.asarray(A)[None], np.asarray(B)[None], C, nc)
    return _qmat(Ah[0]) + _qmat(Bh[0]) * _qmat(controller.matrix()) * _qmat(Ch)


def _on_boundary_exactly(p, alpha: float) -> bool:
    """True if p has a root t·d, t >= 0, on the boundary ray of direction d (rational d)."""
    import flint

    a = Fraction(float(alpha))
    dirs = {Fraction(1, 2): (1, 1), Fraction(1): (0, 1), Fraction(3, 2): (-1, 1)}
    coeffs = [Fraction(int(c.p), int(c.q)) for c in p.coeffs()]  # p(λ) = Σ c_k λ^k
    if coeffs and coeffs[0] == 0:
        return True  # λ = 0
    if a not in dirs:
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


def _classify_root(z, alpha_q, acb_pi) -> str:
    """stable / unstable / undecided for one root ball z (acb), exact α."""
    import flint

    x, y = z.real, abs(z.imag)
    phi = flint.arb(alpha_q) * acb_pi / 2
    if alpha_q < 1:  # unstable sector: x >= 0 and y <= tan(φ) x
        t = phi.tan()
        if x < 0 or y > t * x:
            return "stable"
        if x >= 0 and y <= t * x:
            return "unstable"
        return "undecided"
    if alpha_q == 1:
        return "stable" if x < 0 else ("unstable" if x >= 0 else "undecided")
    psi = acb_pi - phi  # stable cone about the negative real axis: |arg(−λ)| < ψ, ψ < π/2
    t = psi.tan()
    w = -x
    if w > 0 and y < t * w:
        return "stable"
    if w <= 0 or y >= t * w:
        return "unstable"
    return "undecided"


def classify_matrix(Acl, alpha: float, precisions: tuple[int, ...] = (64, 256, 1024)) -> \
        MemberStability:
    """Classify an exact ``fmpq_mat`` (or a float matrix, taken as exact)."""
    import flint

    if isinstance(Acl, np.ndarray):
        Acl = _qmat(Acl)
    if Acl.nrows() == 0:
        return MemberStability("stable", None, 0, 0)
    p = Acl.charpoly()
    alpha_q = flint.fmpq(Fraction(float(alpha)).numerator, Fraction(float(alpha)).denominator)
    if _on_boundary_exactly(p, alpha):
        return MemberStability("boundary", _boundary_root(p), p.degree(), 0)
    old = flint.ctx.prec
    try:
        undecided = None
        for prec in precisions:
            flint.ctx.prec = prec
            pi = flint.arb.pi()
            roots = p.complex_roots()
            undecided = None
            for z, _mult in roots:
                cls = _classify_root(z, alpha_q, pi)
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


def classify_member(A, B, C, controller: Controller, alpha: float,
                    decay: float = 0.0) -> MemberStability:
    """Exact stability of the member (A, B) in closed loop with the controller (of
    A_cl + σI for a decay rate σ: the region shifted left by σ)."""
    import flint

    M = exact_closed_loop(A, B, C, controller)
    if decay:
        N = M.nrows()
        M = M + _q(decay) * flint.fmpq_mat(N, N, [1 if i == j else 0 for i in range(N)
                                                 for j in range(N)])
    return classify_matrix(M, alpha)
