"""The LMI kernel: the only place that knows the stability regions and their LMIs.

- :mod:`.region`: θ(α), Θ, Q = rX + r̄X̄, the Lemma 2 / Lemma 3 matrix (numpy and CVXPY),
  the decay-shifted region, the norm-bound (Lemma 4) matrix with a multiplier.
- :mod:`.variables`: one CVXPY Lyapunov block, one numpy parametrisation, the real form.
- :mod:`.check`: the numpy re-check of a point, with its tolerances.
- :mod:`.solve`: solver calls (installed solvers, status classes, timings).
- :mod:`.affine`: a cutting-plane engine for affine matrix maps (used by "iterative").

CVXPY is imported only inside functions that build CVXPY objects.
"""

from .check import Recheck, lmi_matrices, max_eig, max_eigs, min_eig, recheck, tolerances
from .region import (
    decay_rates,
    eye_kron,
    kron2,
    norm_bound_lmi,
    q_floor,
    q_form,
    q_matrix,
    region_size,
    sector,
    sector_alpha,
    sector_angle,
    shifted_product,
    sym,
    theta_kron,
    theta_matrix,
    uncertainty_blocks,
    uses_lemma3,
)
from .solve import Solve, check_solver, installed_solvers, is_infeasible_status, solve_problem
from .variables import LyapunovBlock, LyapunovParam, block_diag_expr, positivity_matrix

__all__ = [
    "LyapunovBlock", "LyapunovParam", "Recheck", "Solve", "block_diag_expr", "check_solver",
    "eye_kron", "installed_solvers", "is_infeasible_status", "kron2", "lmi_matrices",
    "max_eig", "max_eigs", "min_eig", "norm_bound_lmi", "positivity_matrix", "q_form",
    "q_floor", "q_matrix", "recheck", "region_size", "sector", "sector_angle", "shifted_product",
    "solve_problem", "sym", "theta_kron", "theta_matrix", "tolerances", "uncertainty_blocks",
    "uses_lemma3", "decay_rates", "sector_alpha",
]
