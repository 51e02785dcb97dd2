"""The closed loop of an interval plant as a linear fractional transformation.

For a fixed controller every uncertain entry of A, or of B, enters the closed-loop matrix
(eq. 20) as one rank-one term, so

    A_cl(δ) = A_0 + U diag(δ) Vᵀ,   δ ∈ [−1, 1]^k   (ρ δ for the box scaled by ρ),

with A_0 the loop of the midpoint plant (eq. 4-5) and the half-widths folded into U:

- entry (i, j) of A, half-width r: U column r [e_i; 0], V column [e_j; 0];
- entry (i, j) of B, half-width s: U column s [e_i; 0], V column [(D_C C)ᵀ e_j; C_Cᵀ e_j]
  (row j of [D_C C, C_C]: the control u_j that the entry multiplies).

With λ standing for s^α, det(λI − A_cl(δ)) = det(λI − A_0) · det(I − diag(δ) M(λ)) where
M(λ) = Vᵀ (λI − A_0)⁻¹ U (k × k) (Sylvester's determinant identity), so a box scaled by ρ
is robustly stable iff A_0 is stable and ρ μ(M(λ)) < 1 on the boundary rays
λ = ω e^{±iαπ/2}, ω >= 0, where μ is the structured singular value for real diagonal
perturbations.  This module builds the data; it proves nothing by itself (doubles).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from . import _CallableModule
from .models import Controller, IntervalPlant, closed_loop

__all__ = ["LFT", "lft"]


@dataclass(frozen=True)
class LFT:
    """A_cl(δ) = A0 + U diag(δ) Vᵀ for δ in [−1, 1]^k (see the module docstring).

    ``A0`` (N, N), ``U`` and ``V`` (N, k), ``entries``: for each column, ``("A", i, j)``
    or ``("B", i, j)``, the plant entry it perturbs (the order of
    :meth:`folmi.models.IntervalPlant.members_from_signs`: A's uncertain entries row-major,
    then B's), ``alpha`` the fractional order.
    """

    A0: np.ndarray
    U: np.ndarray
    V: np.ndarray
    entries: tuple[tuple[str, int, int], ...]
    alpha: float

    @property
    def k(self) -> int:
        """The number of uncertain entries (columns of U and V)."""
        return self.U.shape[1]

    def closed_loop(self, delta) -> np.ndarray:
        """A0 + U diag(δ) Vᵀ for δ of shape (k,), or a stack (K, k) -> (K, N, N)."""
        d = np.asarray(delta, dtype=float)
        if d.shape[-1:] != (self.k,):
            raise ValueError(f"delta must have {self.k} entries per member, got shape {d.shape}")
        return self.A0 + np.einsum("ik,...k,jk->...ij", self.U, d, self.V)

    def M(self, lam) -> np.ndarray:
        """M(λ) = Vᵀ (λI − A0)⁻¹ U, shape (k, k), or (..., k, k) for an array of λ."""
        lam = np.asarray(lam, dtype=complex)
        N = self.A0.shape[0]
        R = lam[..., None, None] * np.eye(N) - self.A0
        return self.V.T @ np.linalg.solve(R, np.broadcast_to(self.U, R.shape[:-1] + (self.k,)))

    def boundary(self, omega, sign: int = 1) -> np.ndarray:
        """The stability boundary λ = ω e^{±iαπ/2} (ω >= 0; ``sign`` +1 or −1)."""
        return np.asarray(omega, dtype=float) * np.exp(1j * sign * self.alpha * np.pi / 2)


def lft(plant: IntervalPlant, controller: Controller) -> LFT:
    """The closed loop of ``plant`` with ``controller`` as A0 + U diag(δ) Vᵀ (eq. 20)."""
    if not isinstance(plant, IntervalPlant):
        raise TypeError(f"plant must be an IntervalPlant, got {type(plant).__name__}")
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a Controller, got {type(controller).__name__}")
    controller.check_fits(plant)
    n, nc = plant.n, controller.order
    A0m, B0m = plant.nominal()
    A0 = closed_loop(A0m, B0m, plant.C, controller)
    gain = np.hstack([controller.D_C @ plant.C, controller.C_C])  # u = gain [x; x_c]
    cols_u, cols_v, entries = [], [], []
    for which, box in (("A", plant.A), ("B", plant.B)):
        for i, j in box.uncertain_indices:
            u = np.zeros(n + nc)
            u[i] = box.radius[i, j]
            v = np.zeros(n + nc)
            if which == "A":
                v[j] = 1.0
            else:
                v[:] = gain[j]
            cols_u.append(u)
            cols_v.append(v)
            entries.append((which, int(i), int(j)))
    shape = (n + nc, len(entries))
    U = np.array(cols_u).T if entries else np.zeros(shape)
    V = np.array(cols_v).T if entries else np.zeros(shape)
    return LFT(A0, U, V, tuple(entries), float(plant.alpha))


sys.modules[__name__].__class__ = _CallableModule  # folmi.lft(...) runs lft()
