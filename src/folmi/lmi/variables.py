"""Lyapunov variables: one CVXPY block and one numpy parametrisation, for either lemma.

For α < 1 the Lyapunov matrix is complex Hermitian X = X_R + i X_I (X_R symmetric, X_I
skew); its positivity is the real LMI [[X_R, −X_I], [X_I, X_R]] ≻ 0 (the "real form").
For α >= 1 it is real symmetric.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .region import q_form, uses_lemma3

__all__ = ["LyapunovBlock", "LyapunovParam", "positivity_matrix", "block_diag_expr"]


def positivity_matrix(X: np.ndarray) -> np.ndarray:
    """Real form [[X_R, −X_I], [X_I, X_R]] of a Hermitian X (≻ 0 iff X ≻ 0); X if real."""
    if not np.iscomplexobj(X):
        return X
    XR, XI = X.real, X.imag
    return np.block([[XR, -XI], [XI, XR]])


class LyapunovBlock:
    """CVXPY variables of one Lyapunov block of size n: X (and X_I for α < 1).

    Attributes: ``XR``, ``XI`` (None for α >= 1), ``Q`` (eq. 26 corrected, an expression),
    ``pos`` (the real form whose positivity is X ≻ 0) and ``constraints`` (skewness of X_I).
    """

    def __init__(self, n: int, alpha: float, name: str = ""):
        import cvxpy as cp

        suffix = f"_{name}" if name else ""
        self.n, self.alpha = n, alpha
        self.XR = cp.Variable((n, n), symmetric=True, name=f"X{suffix}")
        self.constraints: list = []
        if uses_lemma3(alpha):
            self.XI = None
            self.pos = self.XR
        else:
            self.XI = cp.Variable((n, n), name=f"Y{suffix}")
            self.constraints.append(self.XI + self.XI.T == 0)
            self.pos = cp.bmat([[self.XR, -self.XI], [self.XI, self.XR]])
        self.Q = q_form(self.XR, self.XI, alpha)

    @property
    def solved(self) -> bool:
        return self.XR.value is not None

    def value(self) -> np.ndarray:
        """X at the solver's point: real (α >= 1) or complex Hermitian (α < 1)."""
        XR = np.asarray(self.XR.value, dtype=float)
        XR = (XR + XR.T) / 2  # exactly symmetric (a solver's point is only nearly so)
        if self.XI is None:
            return XR
        XI = np.asarray(self.XI.value, dtype=float)
        return XR + 1j * ((XI - XI.T) / 2)  # exactly Hermitian


def block_diag_expr(*blocks):
    """diag(Q_1, Q_2, ...) of CVXPY expressions (square)."""
    import cvxpy as cp

    blocks = [b for b in blocks if b is not None]
    if len(blocks) == 1:
        return blocks[0]
    sizes = [b.shape[0] for b in blocks]
    rows = []
    for i, b in enumerate(blocks):
        rows.append([b if j == i else np.zeros((sizes[i], sizes[j])) for j in range(len(blocks))])
    return cp.bmat(rows)


class LyapunovParam:
    """X as an affine function of a parameter vector z (for solvers called directly).

    z holds the upper triangle of X_R, then (α < 1) the strict upper triangle of X_I.
    """

    def __init__(self, N: int, alpha: float):
        self.N, self.complex = N, not uses_lemma3(alpha)
        self.iu = np.triu_indices(N)
        self.ius = np.triu_indices(N, 1)
        self.p = len(self.iu[0]) + (len(self.ius[0]) if self.complex else 0)

    def X(self, z: np.ndarray) -> np.ndarray:
        N, k = self.N, len(self.iu[0])
        XR = np.zeros((N, N))
        XR[self.iu] = z[:k]
        XR = XR + np.triu(XR, 1).T
        if not self.complex:
            return XR
        XI = np.zeros((N, N))
        XI[self.ius] = z[k:]
        return XR + 1j * (XI - XI.T)

    def z(self, X: np.ndarray) -> np.ndarray:
        out = [np.real(X)[self.iu]]
        if self.complex:
            out.append(np.imag(X)[self.ius])
        return np.concatenate(out)

    def bounds(self, kappa: float) -> list[Callable[[np.ndarray], np.ndarray]]:
        """I ≼ X ≼ κI in real form, as affine maps of z whose values must be ≽ 0."""
        p = self.p

        def pos(z):
            return positivity_matrix(self.X(z[:p]))

        return [lambda z: pos(z) - np.eye(pos(z).shape[0]),
                lambda z: kappa * np.eye(pos(z).shape[0]) - pos(z)]
