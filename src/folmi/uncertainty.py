"""The interval decomposition of the paper, eq. (4)-(12), and its closed-loop forms."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .models import Controller, IntervalMatrix, IntervalPlant, closed_loop

__all__ = ["Factors", "factor", "Decomposition", "decompose", "closed_loop_factors"]


@dataclass(frozen=True)
class Factors:
    """X0 + M diag(δ) R over |δ| <= 1 equals the box (Lemma 1).

    ``M`` is (rows, q), ``R`` is (q, cols); ``indices`` (q, 2) are the uncertain entries.
    """

    X0: np.ndarray
    radius: np.ndarray
    M: np.ndarray
    R: np.ndarray
    indices: np.ndarray

    @property
    def q(self) -> int:
        return self.M.shape[1]

    def member(self, delta) -> np.ndarray:
        """X0 + M diag(δ) R (eq. 12) for δ of length q."""
        return self.X0 + (self.M * np.asarray(delta, dtype=float)) @ self.R


def factor(X: IntervalMatrix) -> Factors:
    """eq. (6)-(9): column (i,j) of M is √γ_ij e_i, row (i,j) of R is √γ_ij e_jᵀ.

    Entries with zero radius are dropped, so q is the number of uncertain entries.
    """
    rows, cols = X.shape
    idx = X.uncertain_indices
    root = np.sqrt(X.radius[idx[:, 0], idx[:, 1]]) if idx.size else np.zeros(0)
    M = np.zeros((rows, len(idx)))
    R = np.zeros((len(idx), cols))
    M[idx[:, 0], np.arange(len(idx))] = root
    R[np.arange(len(idx)), idx[:, 1]] = root
    return Factors(X.midpoint, X.radius, M, R, idx.reshape(-1, 2))


@dataclass(frozen=True)
class Decomposition:
    """A0, ΔA, M_A, R_A, B0, ΔB, M_B, R_B of eq. (4)-(9)."""

    A: Factors
    B: Factors

    A0 = property(lambda self: self.A.X0)
    dA = property(lambda self: self.A.radius)
    M_A = property(lambda self: self.A.M)
    R_A = property(lambda self: self.A.R)
    B0 = property(lambda self: self.B.X0)
    dB = property(lambda self: self.B.radius)
    M_B = property(lambda self: self.B.M)
    R_B = property(lambda self: self.B.R)

    @property
    def q(self) -> int:
        return self.A.q + self.B.q


def decompose(plant: IntervalPlant) -> Decomposition:
    """The paper's decomposition of the plant's interval matrices, eq. (4)-(12)."""
    return Decomposition(factor(plant.A), factor(plant.B))


def closed_loop_factors(
    plant: IntervalPlant, controller: Controller
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A_cl = A_cl0 + M_cl F R_cl, F = diag(δ_A, δ_B), |δ| <= 1 (eq. 25, controller fixed).

    Returns A_cl0 (N, N), M_cl = [[M_A, M_B], [0, 0]] (N, q) and
    R_cl = [[R_A, 0], [R_B D_C C, R_B C_C]] (q, N).
    """
    d = decompose(plant)
    n, nc = plant.n, controller.order
    A_cl0 = closed_loop(d.A0, d.B0, plant.C, controller)
    M = np.zeros((n + nc, d.q))
    M[:n, : d.A.q] = d.M_A
    M[:n, d.A.q :] = d.M_B
    R = np.zeros((d.q, n + nc))
    R[: d.A.q, :n] = d.R_A
    R[d.A.q :, :n] = d.R_B @ controller.D_C @ plant.C
    R[d.A.q :, n:] = d.R_B @ controller.C_C
    return A_cl0, M, R
