"""The steps of the iterative method: P-step, K-step and joint step, on vertices or by the
norm bound, each a max-t problem of the cutting-plane engine :mod:`folmi.lmi.affine`."""

from __future__ import annotations

import time

import numpy as np

from ...certificates import norm_bound_matrix
from ...defaults import KAPPA
from ...lmi import (
    LyapunovParam,
    eye_kron,
    lmi_matrices,
    max_eigs,
    q_matrix,
    region_size,
    sector,
    theta_kron,
    uses_lemma3,
)
from ...lmi.affine import Extras, max_t
from ...models import IntervalPlant
from ...stability import matignon_margins
from ...uncertainty import loop_uncertainty
from .seeds import Members

__all__ = ["Problem", "Budget", "gain_lmi"]


class Budget:
    """The work an iterative design may do: ``steps`` LMI steps (P-, K- and joint steps,
    each one cutting-plane solve), and optionally a wall-clock ``deadline``.

    A step budget makes the result a function of the inputs alone: the same design on a
    loaded machine takes longer but returns the same controller.  A deadline (only when
    ``time_limit`` is given) does not.
    """

    def __init__(self, steps: int, deadline: float = float("inf")):
        self.steps, self.deadline, self.used = int(steps), float(deadline), 0

    def spend(self) -> None:
        self.used += 1

    @property
    def out_of_steps(self) -> bool:
        return self.used >= self.steps

    @property
    def exhausted(self) -> bool:
        return self.out_of_steps or time.perf_counter() > self.deadline

    def reason(self) -> str:
        return (f"step budget reached (max_steps = {self.steps})" if self.out_of_steps
                else "time_limit reached")


def gain_lmi(K: np.ndarray, bound: float) -> np.ndarray:
    """[[gI, K], [Kᵀ, gI]] ≽ 0 ⟺ ‖K‖₂ <= g."""
    a, b = K.shape
    return np.block([[bound * np.eye(a), K], [K.T, bound * np.eye(b)]])



class Problem:
    """Data of the alternation for one plant (α' already applied) and order."""

    def __init__(self, plant: IntervalPlant, order: int, vertex_limit: int, solver: str,
                 budget: Budget | None = None):
        self.plant, self.order, self.alpha, self.solver = plant, order, plant.alpha, solver
        self.budget = budget if budget is not None else Budget(10**9)
        self.l, self.m, self.N = plant.l, plant.m, plant.n + order
        self.shape = (self.l + order, self.m + order)
        self.pK = self.shape[0] * self.shape[1]
        self.lyap = LyapunovParam(self.N, self.alpha)
        self.mode = "vertex" if plant.vertex_count <= vertex_limit else "norm-bound"
        if self.mode == "vertex":
            As, Bs = plant.vertices()
            self.mem = Members(As, Bs, plant.C, order)
        else:
            A0, B0 = plant.nominal()
            self.mem = Members(A0[None], B0[None], plant.C, order)
            self.unc = loop_uncertainty(plant, order)
            self.M, self.q = self.unc.M, self.unc.q
            self.nlam = 2 * self.q if uses_lemma3(self.alpha) else self.q
        self.active_P: list[int] = []
        self.active_K: list[int] = []

    def K(self, z: np.ndarray) -> np.ndarray:
        return z[: self.pK].reshape(self.shape)

    def lmi(self, K: np.ndarray, X: np.ndarray, lam: np.ndarray | None, idx) -> np.ndarray:
        """The certificate matrices at (K, X[, Λ]) for the members idx (None: all)."""
        if self.mode == "vertex":
            return lmi_matrices(self.mem.closed_loop(K, idx), X, self.alpha)
        A0 = self.mem.closed_loop(K)[0]
        return norm_bound_matrix(A0, self.M, self.unc.R(K), X, lam, self.alpha)[None]

    def p_step(self, K: np.ndarray):
        """max t over X (and Λ) with K fixed; (X, Λ, t)."""
        self.budget.spend()
        pX = self.lyap.p
        nl = 0 if self.mode == "vertex" else self.nlam

        def f(z, idx):
            lam = z[pX:] if nl else None
            return self.lmi(K, self.lyap.X(z[:pX]), lam, idx)

        if not self.active_P:
            self.active_P = self._worst(K, 8)
        ex = Extras(psd=self.lyap.bounds(KAPPA),
                     nonneg=np.arange(pX, pX + nl) if nl else None)
        zv, t, status, self.active_P = max_t(f, pX + nl, ex, self.solver, self.active_P)
        if zv is None:
            return None, None, -np.inf, status
        return self.lyap.X(zv[:pX]), (zv[pX:] if nl else None), t, status

    def k_step(self, X: np.ndarray, K0: np.ndarray, bound: float, reg: float):
        """max t − reg‖K − K0‖_F over K (and Λ) with X fixed; (K, t)."""
        self.budget.spend()
        pK = self.pK
        nl = 0 if self.mode == "vertex" else self.nlam

        def f(z, idx):
            return self.lmi(self.K(z), X, z[pK:] if nl else None, idx)

        ex = Extras(psd=[lambda z: gain_lmi(self.K(z), bound)], t_cap=1.0,
                     nonneg=np.arange(pK, pK + nl) if nl else None,
                     reg=reg, reg_index=np.arange(pK), reg_center=K0.ravel())
        if not self.active_K:
            self.active_K = list(self.active_P) or self._worst(K0, 8)
        zv, t, status, self.active_K = max_t(f, pK + nl, ex, self.solver, self.active_K)
        if zv is None:
            return None, -np.inf, status
        return self.K(zv), t, status

    def true_t(self, K: np.ndarray, X: np.ndarray) -> float:
        """−max over all vertices of λ_max L(A_cl,v(K), X), numpy (vertex mode)."""
        return -float(max_eigs(self.lmi(K, X, None, None)).max())

    def joint_step(self, K0: np.ndarray, X0: np.ndarray, bound: float):
        """One convex inner approximation step in (K, X) jointly (vertex mode).

        W = ÂQ + B̂K₀ĈQ + B̂ΔKĈQ₀ + B̂ΔKĈΔQ with Q = Q₀ + ΔQ; the bilinear term obeys
        Sym(Θ⊗(UV)) ≼ ε⁻¹ (Θ⊗U)(Θ⊗U)ᵀ + ε (I⊗V)ᵀ(I⊗V), U = B̂ΔK, V = ĈΔQ (Young), so
        [[L_lin + tI, Θ⊗U, I⊗Vᵀ], [·, −εI, 0], [·, 0, −ε⁻¹I]] ≼ 0 implies L(K, X) ≼ −tI.
        ΔK = 0 with the P-step's X is feasible: t never decreases.  Returns (K, X, t).
        """
        self.budget.spend()
        alpha, lyap, mem = self.alpha, self.lyap, self.mem
        pX, pK, shape = lyap.p, self.pK, self.shape
        Q0 = q_matrix(X0, alpha)
        CQ0 = mem.Ch @ Q0
        r = mem.Ch.shape[0]
        Bn = max(float(np.abs(mem.Bh).max()), 1e-12)
        eps = Bn * max(1.0, float(np.linalg.norm(K0, 2))) / max(
            float(np.linalg.norm(mem.Ch, 2)) * float(np.linalg.norm(Q0, 2)), 1e-12)
        s = region_size(self.N, alpha)
        w = region_size(r, alpha)
        tmask = np.concatenate([np.ones(s), np.zeros(2 * w)])

        def f(z, idx):
            X = lyap.X(z[:pX])
            dK = z[pX:].reshape(shape)
            Q = q_matrix(X, alpha)
            sel = slice(None) if idx is None else idx
            Ah, Bh = mem.Ah[sel], mem.Bh[sel]
            W = Ah @ Q + Bh @ (K0 @ mem.Ch @ Q) + Bh @ (dK @ CQ0)
            L = sector(W, alpha)
            U = theta_kron(Bh @ dK, alpha)  # Θ ⊗ (B̂ ΔK), (V, s, w)
            Vt = eye_kron((mem.Ch @ (Q - Q0)).T, alpha)  # I₂ ⊗ (Ĉ ΔQ)ᵀ, (s, w)
            n_v = L.shape[0]
            out = np.zeros((n_v, s + 2 * w, s + 2 * w))
            out[:, :s, :s] = L
            out[:, :s, s:s + w] = U
            out[:, s:s + w, :s] = np.swapaxes(U, -1, -2)
            out[:, :s, s + w:] = Vt
            out[:, s + w:, :s] = Vt.T
            out[:, s:s + w, s:s + w] = -eps * np.eye(w)
            out[:, s + w:, s + w:] = -np.eye(w) / eps
            return out

        ex = Extras(psd=[*lyap.bounds(KAPPA),
                          lambda z: gain_lmi(K0 + z[pX:].reshape(shape), bound)])

        def score(z):
            return self.true_t(K0 + z[pX:].reshape(shape), lyap.X(z[:pX]))

        if not self.active_K:
            self.active_K = list(self.active_P) or self._worst(K0, 8)
        zv, t, status, self.active_K = max_t(f, pX + pK, ex, self.solver, self.active_K,
                                              score=score, tmask=tmask)
        if zv is None:
            return None, None, -np.inf, status
        return K0 + zv[pX:].reshape(shape), lyap.X(zv[:pX]), t, status

    def _worst(self, K: np.ndarray, k: int) -> list[int]:
        if self.mode != "vertex":
            return [0]
        mu = matignon_margins(self.mem.closed_loop(K), self.alpha)
        return [int(i) for i in np.argsort(mu)[:k]]
