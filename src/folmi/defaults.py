"""Every default and tolerance of folmi, in one place.

Numbers here are settings, not results: change one and every module that uses it follows.
"""

from __future__ import annotations

# solvers
SOLVER = "CLARABEL"  # default conic solver (CVXPY name)
FALLBACK_SOLVERS = ("CLARABEL", "SCS")  # tried in this order when a solve fails

# verification
SAMPLES = 10_000  # random interior members checked by verify
SEED = 0  # seed of the random members
VERTEX_LIMIT = 2**16  # vertices enumerated (eigenvalues and vertex-LMI) up to 65,536
CERT_TOL = 1e-9  # relative: max eig < −CERT_TOL·scale, min eig X > CERT_TOL·‖X‖
CHUNK = 16_384  # members per chunk in batched eigenvalue / closed-loop computations
EIG_CHUNK = 8_192  # matrices per chunk in batched eigvalsh

# cutting planes (certificates and vertex synthesis)
CUT_INITIAL = 8  # vertices in the first active set (certificates)
CUT_ADD = 8  # vertices added per round (certificates)
CUT_MAX_ITER = 60  # rounds (certificates)

# synthesis
LMI_MARGIN = 1e-3  # strictness: LMI ≼ −margin·I, with the normalisation P ≽ I
GAIN_RTOL = 1e-6  # a gain norm g meets gain_bound G if g <= G (1 + GAIN_RTOL)
CERTIFY_T = 1e-4  # iterative: stop as certified at t >= CERTIFY_T (X ≽ I)
KAPPA = 1e4  # iterative: condition bound of the normalisation I ≼ X ≼ κI
SEARCH_BOUND = 1e4  # iterative: ‖K‖₂ bound when no gain_bound is given
AUTO_TIME_LIMIT = 30.0  # seconds for the iterative attempt of "auto"
ITERATIVE_TIME_LIMIT = 60.0  # seconds for method "iterative" on its own

# simulation and figures
FIGURE_SAMPLES = 200  # random members drawn in eigenvalue figures
