"""Re-checking an LMI at a returned point with numpy: never trust a solver's status."""

from __future__ import annotations

import numpy as np

from ..defaults import CERT_TOL, EIG_CHUNK
from .region import q_matrix, sector, shifted_product, sym
from .variables import positivity_matrix

__all__ = ["max_eigs", "max_eig", "min_eig", "lmi_matrices", "tolerances", "recheck",
           "Recheck"]


def max_eigs(Ls: np.ndarray, chunk: int = EIG_CHUNK) -> np.ndarray:
    """Largest eigenvalue of the symmetric part of each matrix of a stack (K,), in chunks."""
    out = np.empty(Ls.shape[0])
    for start in range(0, Ls.shape[0], chunk):
        sl = slice(start, start + chunk)
        out[sl] = np.linalg.eigvalsh(sym(Ls[sl]))[:, -1]
    return out


def max_eig(L: np.ndarray) -> float:
    """Largest eigenvalue of the symmetric part of one matrix."""
    return float(np.linalg.eigvalsh(sym(np.asarray(L, dtype=float)))[-1])


def min_eig(P: np.ndarray) -> float:
    """Smallest eigenvalue of the symmetric part of one matrix (e.g. a real form of X)."""
    return float(np.linalg.eigvalsh(sym(np.asarray(P, dtype=float)))[0])


def lmi_matrices(As: np.ndarray, X: np.ndarray, alpha: float, decay: float = 0.0) -> np.ndarray:
    """The Lemma 2 (N x N) or Lemma 3 (2N x 2N) matrix for each A of a stack (K, N, N)."""
    Q = q_matrix(X, alpha)
    return sector(shifted_product(np.asarray(As, dtype=float) @ Q, Q, decay), alpha)


def tolerances(As: np.ndarray, X: np.ndarray, alpha: float) -> tuple[float, float]:
    """Scale-aware thresholds (for the inequality, for X ≻ 0), far above rounding error."""
    scale_L = float(np.abs(As).sum(axis=(-2, -1)).max()) * float(np.abs(q_matrix(X, alpha)).sum())
    scale_P = float(np.abs(X).sum())
    return CERT_TOL * max(scale_L, 1e-300), CERT_TOL * max(scale_P, 1e-300)


class Recheck:
    """The numpy re-check of a common X on a stack of matrices."""

    def __init__(self, max_eig: float, min_eig_P: float, per: np.ndarray,
                 tol: tuple[float, float]):
        self.max_eig, self.min_eig_P, self.per, self.tol = max_eig, min_eig_P, per, tol

    @property
    def holds(self) -> bool:
        return bool(self.max_eig < -self.tol[0] and self.min_eig_P > self.tol[1])


def recheck(As: np.ndarray, X: np.ndarray | None, alpha: float, decay: float = 0.0) -> Recheck:
    """Max eig of the LMI over all A of the stack, min eig of X, per-matrix max eigs, tols."""
    if X is None or not np.all(np.isfinite(X)):
        return Recheck(np.inf, -np.inf, np.full(As.shape[0], np.inf), (0.0, 0.0))
    per = max_eigs(lmi_matrices(As, X, alpha, decay))
    mp = min_eig(positivity_matrix(X))
    return Recheck(float(per.max()), mp, per, tolerances(As, X, alpha))
