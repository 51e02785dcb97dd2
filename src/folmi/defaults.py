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
VERTEX_LIMIT = 2**20  # verify: vertices enumerated (streamed in chunks) up to 1,048,576
SEARCH_VERTEX_LIMIT = 2**16  # design, margin, figures: vertices held in memory, at most
ZERO_EXCLUSION_VERTEX_LIMIT = 2**20  # vertices of one zero-exclusion (value-set) box, at most
CERT_TOL = 1e-9  # relative: max eig < −CERT_TOL·scale, min eig X > CERT_TOL·‖X‖
CHUNK = 16_384  # members per chunk in batched eigenvalue / closed-loop computations
EIG_CHUNK = 8_192  # matrices per chunk in batched eigvalsh
BRANCH_BUDGET = 20.0  # seconds of branch and bound in verify when one certificate fails
DESIGN_BRANCH_BUDGET = 2.0  # the same, for the verifications of design attempts
MARGIN_BUDGET = 60.0  # seconds for folmi margin
MARGIN_TOLERANCE = 0.01  # folmi margin stops at upper / lower - 1 < tolerance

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
FIGURE_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}  # figure file types

# limits: inputs and resources the command line refuses (exit 2) before computing
MAX_FILE_BYTES = 16 * 2**20  # plant, controller and certificate files: at most 16 MiB
MAX_NESTING = 256  # tables/arrays nested deeper than this in an input file are refused
MAX_ENTRY = 1e150  # |entry| of a matrix in an input file (products would overflow)
MAX_SAMPLES = 10**7  # --samples
MAX_VERTEX_LIMIT = 2**24  # --vertex-limit: vertex enumeration beyond 2^24 is refused
MAX_SEED = 2**63 - 1  # --seed
MAX_GAIN_BOUND = 1e12  # --gain-bound (Clarabel panics on the LMI of a bound near 1e20)
MAX_LMI_MARGIN = 1e12  # --margin
MAX_STEPS = 10**6  # time steps of a response
MAX_MEMORY_STEPS = 10**5  # Grünwald-Letnikov memory L (n_c L states)
BAND_MIN, BAND_MAX = 1e-12, 1e12  # --omega, --band (rad per time unit)
LARGE_GAIN, LARGE_GAIN_FACTOR = 100.0, 10.0  # objectives: warn above both (x first's)
MAX_SWEEP_TASKS = 100_000  # grid points of one sweep
MAX_T_FINAL = 1e12  # --t-final (time units)
MAX_DECAY = 1e12  # --decay sigma, per time unit (the region shifted left by sigma)
MIN_DPI = 10.0  # resolution of PNG figures: a 6.4-inch figure has at least 64 pixels
MAX_DPI = 1200.0
MAX_FIGURE_SAMPLES = 10**5  # random members drawn in a figure
HIGH_ORDER_FACTOR = 4  # --allow-high-order: n_c <= 4 n (n_c <= n without it)
MEMORY_BUDGET = 4 * 2**30  # estimated bytes of a run, at most (and half the physical memory)
TIME_BUDGET = 600.0  # estimated seconds of a verification's member checks, at most
