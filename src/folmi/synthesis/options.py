"""Design options, validated once: one typed object for every method.

An unknown or misspelled option is a TypeError naming it (with the closest valid name),
whatever the method; a bad value is a ValueError naming the option.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields, replace

from .. import defaults

__all__ = ["DesignOptions", "Progress", "ITERATIVE_STEPS", "AUTO_STEPS"]

# LMI steps (P-, K- and joint steps) of method "iterative" on its own and inside "auto".
# Budgets in steps, not seconds: a design's result then depends on its inputs alone, not on
# the machine's load (the former time limits, 60 s and 30 s, gave different controllers on a
# loaded machine).  A direct search takes at most about 190 steps (max_iter 60, three steps
# an iteration, the screening P-steps); a level of the radius continuation at most 46.
ITERATIVE_STEPS = 300
AUTO_STEPS = 120

Progress = Callable[[str], None] | None


@dataclass(frozen=True)
class DesignOptions:
    """Every option of :func:`folmi.design`; each method reads the ones it uses.

    Goals (every method): ``stability_margin`` δ (radians, the sector of α + 2δ/π),
    ``decay`` σ (eigenvalues of A_cl + σI in the stable region), ``gain_bound`` on
    ‖[[D_C, C_C], [B_C, A_C]]‖₂; ``objective`` "first" (the first certified controller,
    cheapest method first), "margin", "decay" or "gain" (see :func:`folmi.design`).
    Verification: ``samples``, ``seed``, ``vertex_limit``, ``solver``.
    One-shot LMIs ("paper", "exact", "scaled", "vertex"):
    ``margin`` (LMI ≼ −margin·I with P ≽ I), ``exact`` (exact recovery constraints),
    ``lmi_objective``, ``compressed`` ("paper"), ``multiplier`` ("scaled"),
    ``cut_initial`` / ``cut_add`` / ``max_rounds`` / ``direct`` ("vertex"; ``direct=False``
    compiles each round with CVXPY even for Clarabel).  "iterative": ``initial``,
    ``search``, ``one_shot``, ``restarts``, ``max_iter``, ``stall``, ``max_steps`` (LMI
    steps; None: :data:`ITERATIVE_STEPS`, :data:`AUTO_STEPS` inside "auto"),
    ``time_limit`` (seconds; None: no time limit, so that results do not depend on the
    machine's speed), ``reg``, ``step``, ``screen``, ``homotopy``.  "auto": ``methods``,
    ``max_steps``, ``time_limit`` (for its iterative attempt).
    """

    solver: str = defaults.SOLVER
    samples: int = defaults.SAMPLES
    seed: int | None = defaults.SEED
    vertex_limit: int = defaults.VERTEX_LIMIT
    stability_margin: float = 0.0
    decay: float = 0.0  # σ: eigenvalues of A_cl + σI satisfy Matignon's condition
    gain_bound: float | None = None
    objective: str = "first"  # first | margin | decay | gain (see folmi.design)
    objective_budget: float = 120.0  # seconds for an objective's search
    margin: float | None = None  # None: LMI_MARGIN for the one-shot LMIs
    progress: Progress = field(default=None, compare=False)
    exact: bool = False
    lmi_objective: str | None = None  # None: the method's own default
    compressed: bool = True
    multiplier: str = "block"
    direct: bool | None = None  # "vertex": None/True pass Clarabel's SDP directly, False CVXPY
    cut_initial: int = 16
    cut_add: int = 16
    max_rounds: int = 40
    initial: object = None  # Controller or a sequence of them
    search: bool = True
    one_shot: Sequence[str] = ("paper", "scaled")
    restarts: int = 4
    max_iter: int = 60
    stall: int = 3
    max_steps: int | None = None  # None: the method's own default (ITERATIVE/AUTO_STEPS)
    time_limit: float | None = None  # None: no time limit (results independent of timing)
    reg: float = 1e-3
    step: str = "auto"
    screen: int = 3
    homotopy: bool = True
    methods: Sequence[str] | None = None  # "auto": None is its default sequence

    def __post_init__(self) -> None:
        sm = self.stability_margin
        if isinstance(sm, bool) or not isinstance(sm, int | float) or not math.isfinite(sm) \
                or sm < 0:
            raise ValueError(f"stability_margin must be a finite number >= 0 (radians), "
                             f"got {sm!r}")
        dc = self.decay
        if isinstance(dc, bool) or not isinstance(dc, int | float) or not math.isfinite(dc) \
                or not 0 <= dc <= defaults.MAX_DECAY:
            raise ValueError(f"decay must be a finite number in [0, {defaults.MAX_DECAY:g}], "
                             f"got {dc!r}")
        if self.objective not in ("first", "margin", "decay", "gain"):
            raise ValueError("objective must be 'first', 'margin', 'decay' or 'gain', got "
                             f"{self.objective!r}")
        g = self.gain_bound
        if g is not None and (isinstance(g, bool) or not isinstance(g, int | float)
                              or not math.isfinite(g) or not 0 < g <= defaults.MAX_GAIN_BOUND):
            raise ValueError(f"gain_bound must be a finite number in (0, "
                             f"{defaults.MAX_GAIN_BOUND:g}], got {g!r}")
        m = self.margin
        if m is not None and (isinstance(m, bool) or not isinstance(m, int | float)
                              or not math.isfinite(m) or not 0 < m <= defaults.MAX_LMI_MARGIN):
            raise ValueError(f"margin must be a finite number in (0, "
                             f"{defaults.MAX_LMI_MARGIN:g}], got {m!r}")
        if self.max_steps is not None and (isinstance(self.max_steps, bool) or not isinstance(
                self.max_steps, int) or self.max_steps < 1):
            raise ValueError(f"max_steps must be an integer >= 1 or None, got {self.max_steps!r}")
        for name in ("samples", "vertex_limit", "cut_initial", "cut_add", "max_rounds",
                     "restarts", "max_iter", "stall", "screen"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if name == "vertex_limit"
                                                                       else 0):
                raise ValueError(f"{name} must be an integer >= "
                                 f"{1 if name == 'vertex_limit' else 0}, got {v!r}")
        if self.seed is not None and (isinstance(self.seed, bool)
                                      or not isinstance(self.seed, int) or self.seed < 0):
            raise ValueError(f"seed must be an integer >= 0 or None, got {self.seed!r}")
        if self.time_limit is not None and not (isinstance(self.time_limit, int | float)
                                                and self.time_limit > 0):
            raise ValueError(f"time_limit must be > 0 seconds, got {self.time_limit!r}")
        if self.direct is not None and not isinstance(self.direct, bool):
            raise ValueError(f"direct must be True, False or None, got {self.direct!r}")
        if self.multiplier not in ("block", "diagonal"):
            raise ValueError(f"multiplier must be 'block' or 'diagonal', got {self.multiplier!r}")
        if self.step not in ("auto", "joint", "alternate"):
            raise ValueError(f"step must be 'auto', 'joint' or 'alternate', got {self.step!r}")
        if self.lmi_objective not in (None, "feasibility", "trace", "trace+gain"):
            raise ValueError("lmi_objective must be 'feasibility', 'trace' or 'trace+gain', "
                             f"got {self.lmi_objective!r}")

    @classmethod
    def from_kwargs(cls, **kwargs) -> DesignOptions:
        """Options from keyword arguments; TypeError naming an unknown one."""
        names = {f.name for f in fields(cls)}
        for key in kwargs:
            if key not in names:
                close = difflib.get_close_matches(key, sorted(names), n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise TypeError(f"design() got an unknown option {key!r}{hint}")
        return cls(**kwargs)

    def with_(self, **changes) -> DesignOptions:
        """A copy with some options changed (validated again)."""
        return replace(self, **changes)

    @property
    def method_vertex_limit(self) -> int:
        """Vertices a method holds in memory at most (larger boxes: norm-bound modes)."""
        return min(self.vertex_limit, defaults.SEARCH_VERTEX_LIMIT)

    @property
    def lmi_margin(self) -> float:
        return defaults.LMI_MARGIN if self.margin is None else float(self.margin)

    def say(self, message: str) -> None:
        if self.progress is not None:
            self.progress(message)
