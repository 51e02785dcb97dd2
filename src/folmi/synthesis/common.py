"""Pieces every synthesis method uses: options, goals, recovery bookkeeping."""

from __future__ import annotations

import numpy as np

from ..defaults import GAIN_RTOL
from ..lmi import q_floor, sector_alpha
from ..models import IntervalPlant
from .options import DesignOptions
from .result import DesignResult

__all__ = ["resolve", "validate_order", "design_alpha", "shifted_plant", "output_matrix_warnings",
           "check_vertex_count", "gain_ok", "finish_controller"]


def resolve(opts: DesignOptions | None, kwargs: dict) -> DesignOptions:
    """The options of a direct method call: ``opts``, updated by keyword arguments."""
    if opts is None:
        return DesignOptions.from_kwargs(**kwargs)
    if kwargs:
        DesignOptions.from_kwargs(**kwargs)  # names checked
        return opts.with_(**kwargs)
    return opts


def validate_order(order) -> int:
    if isinstance(order, bool) or not isinstance(order, int | np.integer):
        raise ValueError(f"order must be an integer >= 0, got {order!r}")
    if order < 0:
        raise ValueError(f"order must be >= 0, got {order}")
    return int(order)


def design_alpha(alpha: float, stability_margin: float = 0.0) -> float:
    """α' = α + 2δ/π (see :func:`folmi.lmi.sector_alpha`)."""
    return sector_alpha(alpha, stability_margin)


def shifted_plant(plant: IntervalPlant, stability_margin: float = 0.0) -> IntervalPlant:
    """The same box with α' = α + 2δ/π: robust stability of it is the margin-δ goal."""
    return plant.with_stability_margin(stability_margin)  # the exact (α, δ) kept


def output_matrix_warnings(C: np.ndarray, exact: bool) -> list[str]:
    """What the shape and rank of C mean for the recovery step (the paper's LMI lacks C)."""
    m, n = C.shape
    rank = np.linalg.matrix_rank(C)
    out = []
    if m > n:
        out.append(f"C has more rows than columns ({m} x {n}): outputs are redundant")
    if rank < m:
        out.append(f"C is rank-deficient (rank {rank} < m = {m}): C+ is not a right inverse")
    if rank < n and not exact:
        out.append(
            f"C ({m} x {n}, rank {rank}) lacks full column rank: the paper's LMI does not "
            "contain C, so the recovered controller (with C+) is not the one the LMI "
            "certified; see recovery_residual and the verification"
        )
    return out


def check_vertex_count(plant: IntervalPlant, vertex_limit: int, method: str) -> None:
    """ValueError if the box has more than ``vertex_limit`` vertices (usage error)."""
    if plant.vertex_count > vertex_limit:
        raise ValueError(
            f"method {method!r}: the box has 2^{plant.uncertain_entries} vertices, more than "
            f"vertex_limit = {vertex_limit}; use method 'scaled' or 'iterative' instead")


def gain_ok(gain_norm: float | None, gain_bound: float | None) -> bool:
    """True if no bound is asked for, or the gain norm meets it (relative tolerance)."""
    if gain_bound is None:
        return True
    return gain_norm is not None and gain_norm <= gain_bound * (1 + GAIN_RTOL)


def gain_scale(plant: IntervalPlant, order: int) -> float:
    """ρ / max(‖C⁺‖, 1): ‖T‖₂ <= g·scale implies ‖K‖₂ <= g for the recovered controller.

    K = T diag(Q_S⁻¹ C⁺, Q_C⁻¹) and, with the normalisation P ≽ I, σ_min(Q) >= ρ with
    ρ = 1 (α >= 1, Q = P) or ρ = 2 cos θ (α < 1, uᵀQu = 2 cos θ uᵀXu).
    """
    rho = q_floor(plant.alpha)
    cplus = float(np.linalg.norm(np.linalg.pinv(plant.C), 2))
    scale = max(cplus, 1.0) if order else cplus
    return rho / max(scale, 1e-300)


def finish_controller(result: DesignResult, opts: DesignOptions) -> None:
    """Record the goals and the controller's gain norm; warn if it exceeds the bound."""
    result.stability_margin = float(opts.stability_margin)
    result.gain_bound = opts.gain_bound
    if result.controller is None:
        return
    result.gain_norm = result.controller.gain_norm()
    if not gain_ok(result.gain_norm, opts.gain_bound):
        result.warn(f"gain norm {result.gain_norm:.4g} exceeds gain_bound {opts.gain_bound:g}")
