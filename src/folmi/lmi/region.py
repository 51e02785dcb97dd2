"""Stability regions of D^α x = A x as LMIs: θ(α), Θ, Q = rX + r̄X̄, the Lemma 2 / 3 matrix.

For 0 < α < 1 (Lemma 2, eq. 13) the Lyapunov matrix is complex Hermitian X = X_R + i X_I ≻ 0
and the inequality is Sym(A Q) ≺ 0 with Q = rX + r̄X̄ = 2(cos θ X_R − sin θ X_I),
r = e^{iθ}, θ = (1 − α)π/2.  For 1 <= α < 2 (Lemma 3, eq. 16) X is real symmetric ≻ 0,
Q = X and the inequality is Sym(Θ ⊗ (A X)) ≺ 0, Θ = [[sin θ, −cos θ], [cos θ, sin θ]],
θ = π − απ/2.  Both are affine in W = A Q, so every function here takes W.

The shifted region of a decay rate σ >= 0 (eigenvalues of A + σI satisfy Matignon's
condition) is the same LMI with W = (A + σI) Q = A Q + σ Q: see :func:`shifted_product`.
These functions accept numpy arrays (stacks (..., N, N) too) and CVXPY expressions; this
module is the only place that knows θ, Θ and the sector layout.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "sector_angle",
    "uses_lemma3",
    "theta_matrix",
    "q_form",
    "q_matrix",
    "sector",
    "shifted_product",
    "uncertainty_blocks",
    "kron2",
    "theta_kron",
    "eye_kron",
    "norm_bound_lmi",
    "region_size",
    "sector_alpha",
    "decay_rates",
    "q_floor",
    "sym",
]


def uses_lemma3(alpha: float) -> bool:
    """True for 1 <= α < 2 (Lemma 3, real X, 2N x 2N matrix), False for Lemma 2."""
    return alpha >= 1


def sector_angle(alpha: float) -> float:
    """θ of Lemma 2 ((1 − α)π/2, α < 1) or Lemma 3 (π − απ/2, α >= 1), radians."""
    return (1 - alpha) * np.pi / 2 if alpha < 1 else np.pi - alpha * np.pi / 2


def theta_matrix(alpha: float, published: bool = False) -> np.ndarray:
    """Θ = [[sin θ, −cos θ], [cos θ, sin θ]] (eq. 16); Θᵀ, the paper's layout, if published."""
    theta = sector_angle(alpha)
    s, c = np.sin(theta), np.cos(theta)
    T = np.array([[s, -c], [c, s]])
    return T.T if published else T


def q_floor(alpha: float) -> float:
    """ρ with σ_min(Q) >= ρ λ_min(X): 1 for Q = X (α >= 1), 2 cos θ for Q = rX + r̄X̄."""
    return 1.0 if uses_lemma3(alpha) else 2 * float(np.cos(sector_angle(alpha)))


def sector_alpha(alpha: float, stability_margin: float = 0.0) -> float:
    """α' = α + 2δ/π: |arg λ| > α'π/2 is |arg λ| > απ/2 + δ (δ in radians, α' < 2)."""
    delta = float(stability_margin)
    if not np.isfinite(delta) or delta < 0:
        raise ValueError(f"stability_margin must be >= 0 (radians), got {stability_margin}")
    a = alpha + 2 * delta / np.pi
    if not a < 2:
        raise ValueError(f"stability_margin {delta:g} rad is too large for alpha = {alpha:g}: "
                         f"it must be < (2 - alpha) pi/2 = {(2 - alpha) * np.pi / 2:.4g}")
    return float(a)


def decay_rates(eigenvalues: np.ndarray, alpha: float) -> np.ndarray:
    """The largest σ with λ + σ in the stable region |arg z| > απ/2, per eigenvalue.

    For λ = x + iy: σ_max = |y| cot(απ/2) − x (both lemmas; −x at α = 1).  The decay rate of a
    matrix is the minimum over its eigenvalues; a stable matrix has a positive one.
    """
    lam = np.asarray(eigenvalues)
    phi = alpha * np.pi / 2
    cot = 0.0 if alpha == 1 else np.cos(phi) / np.sin(phi)
    return np.abs(lam.imag) * cot - lam.real


def region_size(N: int, alpha: float) -> int:
    """Size of the Lemma 2 (N) or Lemma 3 (2N) matrix."""
    return 2 * N if uses_lemma3(alpha) else N


def _is_numpy(E) -> bool:
    return isinstance(E, np.ndarray | float | int)


def _T(E):
    return np.swapaxes(E, -1, -2) if _is_numpy(E) else E.T


def sym(E):
    """(E + Eᵀ) / 2 over the last two axes, for numpy arrays (stacks too) and CVXPY."""
    return (E + _T(E)) / 2


def q_form(XR, XI, alpha: float):
    """Q = rX + r̄X̄ = 2(cos θ X_R − sin θ X_I) (eq. 26-27 corrected); Q = X_R for α >= 1."""
    if uses_lemma3(alpha) or XI is None:
        return XR
    theta = sector_angle(alpha)
    return 2 * (np.cos(theta) * XR - np.sin(theta) * XI)


def q_matrix(X: np.ndarray, alpha: float) -> np.ndarray:
    """:func:`q_form` for a numpy X (complex Hermitian for α < 1, real for α >= 1)."""
    X = np.asarray(X)
    if uses_lemma3(alpha):
        return np.real(X)
    return q_form(np.real(X), np.imag(X), alpha)


def _blocks(rows, numpy: bool):
    if numpy:
        return np.concatenate([np.concatenate(r, axis=-1) for r in rows], axis=-2)
    import cvxpy as cp

    return cp.bmat(rows)


def sector(W, alpha: float, published: bool = False):
    """Sym(W) (Lemma 2, eq. 13) or Sym(Θ ⊗ W) (Lemma 3, eq. 16) for W = A Q.

    ``published=True`` uses Θᵀ, the layout of the paper's eq. (32); the two are congruent.
    """
    S = W + _T(W)
    if not uses_lemma3(alpha):
        return S
    (s, mc), (c, _) = theta_matrix(alpha, published)
    D = W - _T(W)
    return _blocks([[s * S, mc * D], [c * D, s * S]], _is_numpy(W))


def shifted_product(W, Q, decay: float = 0.0):
    """(A + σI) Q = W + σ Q for W = A Q: the region shifted left by the decay rate σ."""
    return W + decay * Q if decay else W


def kron2(T: np.ndarray, U: np.ndarray) -> np.ndarray:
    """T ⊗ U for a 2 x 2 T and a numpy U or stack U (..., a, b): (..., 2a, 2b)."""
    return _blocks([[T[0, 0] * U, T[0, 1] * U], [T[1, 0] * U, T[1, 1] * U]], True)


def theta_kron(U: np.ndarray, alpha: float, published: bool = False) -> np.ndarray:
    """Θ ⊗ U (Lemma 3) or U (Lemma 2), numpy, stacks too."""
    return kron2(theta_matrix(alpha, published), U) if uses_lemma3(alpha) else U


def eye_kron(U: np.ndarray, alpha: float) -> np.ndarray:
    """I₂ ⊗ U (Lemma 3) or U (Lemma 2), numpy, stacks too."""
    return kron2(np.eye(2), U) if uses_lemma3(alpha) else U


def uncertainty_blocks(M: np.ndarray, Y, alpha: float, published: bool = False):
    """(M̂, Ŷ) with Sym(M̂ F̂ Ŷ) the uncertain part of the sector matrix of W0 + M F Y.

    Lemma 2: (M, Y).  Lemma 3: (Θ ⊗ M, I₂ ⊗ Y), F̂ = I₂ ⊗ F.  M is numpy (N x q); Y (q x N)
    may be a CVXPY expression.
    """
    if not uses_lemma3(alpha):
        return M, Y
    Mx = theta_kron(np.asarray(M, dtype=float), alpha, published)
    if _is_numpy(Y):
        return Mx, eye_kron(Y, alpha)
    import cvxpy as cp

    Z = np.zeros(Y.shape)
    return Mx, cp.bmat([[Y, Z], [Z, Y]])


def norm_bound_lmi(L0, Mx: np.ndarray, Y, Lam, gram: np.ndarray | None = None):
    """[[L0 + M̂ Λ M̂ᵀ, Ŷᵀ], [Ŷ, −Λ]] (Lemma 4 with a multiplier Λ ≻ 0 commuting with F̂).

    Sym(M̂ F̂ Ŷ) ≼ M̂ Λ M̂ᵀ + Ŷᵀ Λ⁻¹ Ŷ, so ≺ 0 implies the sector LMI for every |δ| <= 1
    (eq. 22 / 32 with Λ = ηI).  ``Lam``: a scalar η (Λ = ηI, the paper's; then Ŷ may be
    any factor with the same ŶᵀŶ, e.g. the compressed R̃), a vector (diagonal Λ) or a
    matrix; numpy or CVXPY.  ``gram``: M̂ M̂ᵀ when known in closed form (I₂ ⊗ M Mᵀ for a
    rotation Θ), used with a scalar η.
    """
    numpy = _is_numpy(L0) and _is_numpy(Y) and _is_numpy(Lam)
    if getattr(Lam, "ndim", np.ndim(Lam)) == 0:  # Λ = ηI; ``gram`` = M̂ M̂ᵀ if known exactly
        G = Mx @ Mx.T if gram is None else gram
        top, bottom = L0 + Lam * G, -Lam * np.eye(Y.shape[0])
    else:
        if numpy:
            Lam = np.diag(Lam) if np.ndim(Lam) == 1 else np.asarray(Lam)
        elif getattr(Lam, "ndim", 2) == 1:
            import cvxpy as cp

            Lam = cp.diag(Lam)
        top, bottom = L0 + Mx @ Lam @ Mx.T, -Lam
    return _blocks([[top, _T(Y)], [Y, bottom]], numpy)
