"""Controller synthesis: one module per method in a registry; every result is verified.

``design(plant, order, method)`` runs the method, then :func:`folmi.verify` on the returned
controller (verification never trusts synthesis: it re-derives everything from the plant
and the controller alone).
"""

from __future__ import annotations

import time

from ..defaults import DESIGN_BRANCH_BUDGET
from ..models import IntervalPlant
from ..stability import verify
from . import auto, iterative, paper, scaled, vertex  # noqa: F401  (they register themselves)
from .common import validate_order
from .options import DesignOptions
from .registry import METHODS, get_method, register
from .result import Attempt, DesignResult

__all__ = ["METHODS", "register", "design", "DesignResult", "DesignOptions", "Attempt"]


def design(plant: IntervalPlant, order: int, method: str = "auto", **options) -> DesignResult:
    """Synthesise a controller of order ``order`` (n_c >= 0) and verify it on the plant.

    ``options`` are the fields of :class:`DesignOptions` (an unknown name is a TypeError,
    whatever the method).  The result carries the LMI facts re-checked with numpy and
    ``result.verification``.
    """
    if not isinstance(plant, IntervalPlant):
        raise TypeError(f"plant must be an IntervalPlant, got {type(plant).__name__} "
                        "(load a file with folmi.load_plant)")
    opts = DesignOptions.from_kwargs(**options)
    order = validate_order(order)
    func = get_method(method)
    t0 = time.perf_counter()
    result = func(plant, order, opts)
    if result.controller is not None and result.verification is None:
        result.verification = verify(plant, result.controller, samples=opts.samples,
                                     seed=opts.seed, vertex_limit=opts.vertex_limit,
                                     solver=opts.solver, budget=DESIGN_BRANCH_BUDGET)
    result.seconds = time.perf_counter() - t0
    return result
