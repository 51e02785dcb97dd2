"""Controller synthesis: one function per method in a registry; every result is verified.

``design(plant, order, method)`` runs the method, then :func:`folmi.verify` on the returned
controller (verification never trusts synthesis: it re-derives everything from the plant
and the controller alone).
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable

from ..models import IntervalPlant
from ..stability import DEFAULT_SAMPLES, DEFAULT_VERTEX_LIMIT, verify
from .paper import design_paper, validate_order
from .result import DesignResult

__all__ = ["METHODS", "register_method", "design", "DesignResult"]

# name -> function(plant, order, solver=..., **options) -> DesignResult (unverified)
METHODS: dict[str, Callable[..., DesignResult]] = {}


def register_method(name: str, func: Callable[..., DesignResult]) -> None:
    METHODS[name] = func


register_method("paper", design_paper)
register_method("exact", lambda plant, order, **kw: design_paper(plant, order, exact=True, **kw))


def design(
    plant: IntervalPlant,
    order: int,
    method: str = "auto",
    solver: str = "CLARABEL",
    samples: int = DEFAULT_SAMPLES,
    seed: int | None = 0,
    vertex_limit: int = DEFAULT_VERTEX_LIMIT,
    **options,
) -> DesignResult:
    """Synthesise a controller of order ``order`` (n_c >= 0) and verify it on the plant.

    ``options`` go to the method (e.g. ``margin``, ``objective`` for "paper").  The result
    carries the LMI facts re-checked with numpy and ``result.verification``.
    """
    order = validate_order(order)
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; available: {', '.join(METHODS)}")
    t0 = time.perf_counter()
    func = METHODS[method]
    accepted = inspect.signature(func).parameters
    shared = {"samples": samples, "seed": seed, "vertex_limit": vertex_limit}
    for key, value in shared.items():  # methods that verify or enumerate get the same settings
        if key in accepted and key not in options:
            options[key] = value
    result = func(plant, order, solver=solver, **options)
    if result.controller is not None and result.verification is None:
        result.verification = verify(plant, result.controller, samples=samples, seed=seed,
                                     vertex_limit=vertex_limit, solver=solver)
    result.seconds = time.perf_counter() - t0
    return result

# issue 4: certified synthesis beyond the paper (imported last: they use the registry)
from .auto import design_auto  # noqa: E402
from .iterative import design_iterative  # noqa: E402
from .scaled import design_scaled  # noqa: E402
from .vertex import design_vertex  # noqa: E402

register_method("scaled", design_scaled)
register_method("vertex", design_vertex)
register_method("iterative", design_iterative)
register_method("auto", design_auto)
