"""Controller synthesis: one module per method in a registry; every result is verified.

``design(plant, order, method)`` runs the method, then :func:`folmi.verify` on the returned
controller (verification never trusts synthesis: it re-derives everything from the plant
and the controller alone).
"""

from __future__ import annotations

import time

import numpy as np

from ..defaults import BRANCH_BUDGET, DESIGN_BRANCH_BUDGET
from ..models import Controller, IntervalMatrix, IntervalPlant
from ..stability import Verdict, verify
from . import auto, iterative, paper, scaled, vertex  # noqa: F401  (they register themselves)
from .common import gain_ok, validate_order
from .options import DesignOptions
from .registry import METHODS, get_method, register
from .result import Attempt, DesignResult
from .shared import design_once, shared_work, verify_once

__all__ = ["METHODS", "register", "design", "DesignResult", "DesignOptions", "Attempt",
           "shared_work"]


def shift_plant(plant: IntervalPlant, decay: float) -> IntervalPlant:
    """The box of A + σI (bounds shifted on the diagonal): designing K' for it and using
    A_C = A_C' − σI puts the eigenvalues of A_cl + σI in the stable region."""
    if not decay:
        return plant
    I = decay * np.eye(plant.n)
    return IntervalPlant(plant.alpha, IntervalMatrix(plant.A.lower + I, plant.A.upper + I),
                         plant.B, plant.C, plant.name)


def _unshift(c: Controller | None, decay: float) -> Controller | None:
    if c is None or not decay or not c.order:
        return c
    return Controller(c.A_C - decay * np.eye(c.order), c.B_C, c.C_C, c.D_C)


def _run(plant: IntervalPlant, order: int, func, opts: DesignOptions,
         name: str = "") -> DesignResult:
    """One design with every specification: δ by the method, σ by the shifted plant."""
    sub = opts.with_(decay=0.0, objective="first")
    if opts.decay and opts.initial is not None:
        from .iterative.driver import _as_list

        sub = sub.with_(initial=[Controller(c.A_C + opts.decay * np.eye(c.order), c.B_C,
                                            c.C_C, c.D_C) if c.order else c
                                 for c in _as_list(opts.initial)])
    result = design_once(name or getattr(func, "__name__", ""), func,
                         shift_plant(plant, opts.decay), order, sub)
    if opts.decay:
        result.controller = _unshift(result.controller, opts.decay)
        result.verification = None  # it was on the shifted plant: verify the real one
        for a in result.attempts:
            a.note = (a.note + "; " if a.note else "") + f"verified with decay {opts.decay:g}"
    return result


def _verify_kw(opts: DesignOptions) -> dict:
    return {"samples": opts.samples, "seed": opts.seed, "vertex_limit": opts.vertex_limit,
            "solver": opts.solver, "budget": DESIGN_BRANCH_BUDGET}


def evaluate_spec(plant: IntervalPlant, result: DesignResult, opts: DesignOptions) -> dict:
    """requested / achieved / met for each requested specification, checked independently
    of the method: the region (δ, σ) by a rigorous verification, the gain by its norm."""
    spec: dict = {}
    c = result.controller
    if c is None:
        return spec
    met = None
    if opts.stability_margin or opts.decay:
        if result.margin_verdict != Verdict.CERTIFIED:  # "auto" may have proved it already
            result.margin_verdict = verify(  # the full branch-and-bound budget: a proof
                plant, c, stability_margin=opts.stability_margin, decay=opts.decay,
                **{**_verify_kw(opts), "budget": BRANCH_BUDGET}).verdict
        met = result.margin_verdict == Verdict.CERTIFIED
    v = result.verification
    if opts.stability_margin:
        spec["stability_margin"] = {"requested": opts.stability_margin,
                                    "achieved": v.worst_margin if v else None, "met": met}
    if opts.decay:
        spec["decay"] = {"requested": opts.decay, "achieved": v.decay_rate if v else None,
                         "met": met}
    if opts.gain_bound is not None:
        spec["gain_bound"] = {"requested": opts.gain_bound, "achieved": c.gain_norm(),
                              "met": gain_ok(c.gain_norm(), opts.gain_bound)}
    return spec


def _finish(plant, result: DesignResult, opts: DesignOptions) -> DesignResult:
    if result.controller is not None and result.verification is None:
        result.verification = verify_once(plant, result.controller, **_verify_kw(opts))
    result.spec = evaluate_spec(plant, result, opts)
    for name, sp in result.spec.items():
        if not sp["met"]:
            got = "n/a" if sp["achieved"] is None else format(sp["achieved"], ".4g")
            result.warn(f"specification {name} = {sp['requested']:g} is not certified "
                        f"(achieved {got})")
    c = result.controller
    if c is not None and c.order:
        red = c.minimal()
        if red.order < c.order:
            v = verify_once(plant, red, **_verify_kw(opts))
            if v.verdict == result.verdict:
                result.reduced_controller = red
                result.warn(f"the controller of order {c.order} is not minimal: an "
                            f"equivalent controller of order {red.order} has the same verdict "
                            f"({v.verdict}); see reduced_controller")
                _reduced_spec(plant, result, red, opts)
    return result


def _reduced_spec(plant: IntervalPlant, result: DesignResult, red: Controller,
                  opts: DesignOptions) -> None:
    """D22: is the lower-order equivalent certified for the same specifications
    (``details["reduced_spec_met"]``)?  And when a decay rate σ was asked for and the
    controller's only dynamics are decoupled poles (it reduces to a static gain), say that
    the state only pads the decay: the design for A + σI puts a decoupled mode near −σ,
    which adds an eigenvalue at least σ to the left and nothing else
    (``details["decoupled_poles"]``, ``details["state_pads_decay"]``)."""
    c = result.controller
    met = None
    if opts.stability_margin or opts.decay or opts.gain_bound is not None:
        met = True
        if opts.stability_margin or opts.decay:
            met = verify_once(plant, red, stability_margin=opts.stability_margin,
                              decay=opts.decay, **{**_verify_kw(opts), "budget": BRANCH_BUDGET}
                              ).verdict == Verdict.CERTIFIED
        met = met and gain_ok(red.gain_norm(), opts.gain_bound)
        result.details["reduced_spec_met"] = bool(met)
    if not (opts.decay and red.order == 0):
        return
    poles = np.sort_complex(np.linalg.eigvals(c.A_C))
    result.details["decoupled_poles"] = [[float(z.real), float(z.imag)] for z in poles]
    result.details["state_pads_decay"] = True
    where = ", ".join(format(float(z.real), ".4g") if abs(z.imag) <= 1e-12 * abs(z)
                      else f"{z.real:.4g}{z.imag:+.4g}j" for z in poles)
    what = "is a decoupled pole" if len(poles) == 1 else "are decoupled poles"
    gain = "[" + "  ".join(format(float(x), ".4g") for x in np.ravel(red.D_C)) + "]"
    text = (f"the controller's only dynamics {what} at {where} (decay sigma = {opts.decay:g} "
            "asked for): the state only pads the decay rate, it adds that eigenvalue to the "
            f"loop and nothing else; the static controller D_C = {gain} (reduced_controller) ")
    result.warn(text + ("is certified for the same specification: prefer it" if met else
                        "has the same verdict but its specification is not certified"))


def design(plant: IntervalPlant, order: int, method: str = "auto", **options) -> DesignResult:
    """Synthesise a controller of order ``order`` (n_c >= 0) and verify it on the plant.

    ``options`` are the fields of :class:`DesignOptions` (an unknown name is a TypeError,
    whatever the method).  Every method honours ``stability_margin`` δ, ``decay`` σ and
    ``gain_bound``; ``result.spec`` says, per specification, what was requested, what was
    achieved and whether it is certified (checked independently of the method).

    ``objective``: "first" (default) returns the first certified controller; "decay"
    maximises σ, "margin" maximises the box scaling ρ the controller is certified for (a
    certified lower bound of its robust margin, ``result.details["certified_scale"]``),
    "gain" minimises ‖[[D_C, C_C], [B_C, A_C]]‖₂ among certified controllers, each by
    bisection over repeated designs within ``objective_budget`` seconds.
    """
    if not isinstance(plant, IntervalPlant):
        raise TypeError(f"plant must be an IntervalPlant, got {type(plant).__name__} "
                        "(load a file with folmi.load_plant)")
    opts = DesignOptions.from_kwargs(**options)
    order = validate_order(order)
    func = get_method(method)
    t0 = time.perf_counter()
    if opts.objective == "first":
        result = _finish(plant, _run(plant, order, func, opts, method), opts)
    else:
        from .objectives import optimise

        result = optimise(plant, order, func, opts,
                          lambda p, o: _finish(p, _run(p, order, func, o, method), o))
    result.seconds = time.perf_counter() - t0
    return result
