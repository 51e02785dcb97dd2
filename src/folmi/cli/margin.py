"""``folmi margin PLANT CONTROLLER``: how much uncertainty the loop tolerates."""

from __future__ import annotations

import numpy as np

from ..defaults import MARGIN_BUDGET, MARGIN_TOLERANCE, MAX_DECAY, SEARCH_VERTEX_LIMIT
from ..io import InputError, load_controller, load_plant
from .common import (
    add_verify_options,
    check_outputs,
    check_verify_budget,
    check_verify_options,
    describe_plant,
    float_option,
    format_matrix,
    result_json,
    show,
    verdict_exit_code,
    write_json,
)


def register(sub) -> None:
    p = sub.add_parser("margin", help="robust stability margin: the box scaling the loop "
                                      "tolerates, with certified lower and upper bounds")
    p.add_argument("plant", help="plant file (.toml or .json)")
    p.add_argument("controller", help="controller file (.toml or .json)")
    p.add_argument("--tolerance", type=float, default=MARGIN_TOLERANCE,
                   help=f"stop when upper/lower - 1 < TOL (default {MARGIN_TOLERANCE:g})")
    p.add_argument("--budget", type=float, default=MARGIN_BUDGET, metavar="SECONDS",
                   help=f"time for the search (default {MARGIN_BUDGET:g} s)")
    p.add_argument("--stability-margin", type=float_option(), default=0.0, metavar="DELTA",
                   help="measure the margin of the region |arg λ| > απ/2 + δ")
    p.add_argument("--decay", type=float_option(0.0, MAX_DECAY), default=0.0, metavar="SIGMA",
                   help="measure the margin of the region shifted left by σ")
    p.add_argument("--method", choices=("zero-exclusion", "vertex-lmi", "mu"),
                   default="zero-exclusion",
                   help="what proves the lower bound: zero exclusion on sub-boxes (default), "
                        "one Lyapunov matrix per sub-box, or mu: D-G scalings of the "
                        "structured singular value on frequency intervals (no vertex "
                        "enumerated; for many uncertain entries)")
    add_verify_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..margin import robust_margin
    from ..stability import verify

    check_verify_options(args)
    check_outputs([(args.json, "--json")], inputs=[args.plant, args.controller])
    if not (np.isfinite(args.tolerance) and 0 < args.tolerance < 1):
        raise InputError("--tolerance", "", f"must be in (0, 1), got {args.tolerance}")
    if not (np.isfinite(args.budget) and args.budget > 0):
        raise InputError("--budget", "", f"must be > 0 seconds, got {args.budget}")
    for opt, val in (("--stability-margin", args.stability_margin), ("--decay", args.decay)):
        if not (np.isfinite(val) and val >= 0):
            raise InputError(opt, "", f"must be a finite number >= 0, got {val}")
    plant = load_plant(args.plant)
    ctrl = load_controller(args.controller, plant)
    check_verify_budget(plant, [ctrl.order], args.samples,  # the search and the verification
                        min(args.vertex_limit, SEARCH_VERTEX_LIMIT), runs=2)
    from ..progress import status

    say = status("folmi margin", not args.quiet, prefix="folmi ")
    try:
        m = robust_margin(plant, ctrl, tolerance=args.tolerance, budget=args.budget,
                          seed=args.seed, solver=args.solver,
                          vertex_limit=min(args.vertex_limit, SEARCH_VERTEX_LIMIT),
                          progress=say, stability_margin=args.stability_margin,
                          decay=args.decay, method=args.method)
    except ValueError as exc:
        text = str(exc)
        option = "--stability-margin" if text.startswith("stability_margin") else \
            "--decay" if text.startswith("decay") else "--vertex-limit"
        raise InputError(option, "", text) from None
    finally:
        if say is not None:
            say.close()
    v = verify(plant, ctrl, samples=args.samples, seed=args.seed,
               vertex_limit=args.vertex_limit, solver=args.solver, budget=0,
               stability_margin=args.stability_margin, decay=args.decay)
    print(f"folmi margin: {show(args.controller)} on {show(args.plant)}")
    print("  " + describe_plant(plant))
    print(f"  controller: order {ctrl.order}, D_C = {format_matrix(ctrl.D_C)}")
    print("  scale rho of the box about its midpoint (rho = 1 is the given box)")
    how = "one common Lyapunov matrix"
    if m.mu is not None:
        how = (f"D-G scalings of mu on {len(m.mu.intervals)} frequency intervals of the "
               "stability boundary")
    elif m.partition is not None:
        what = ("zero exclusion (value sets)" if m.partition.method == "zero-exclusion"
                else "one Lyapunov matrix each")
        leaves = m.partition.leaves
        how = (f"{what} on {'the whole box' if leaves == 1 else f'{leaves} sub-boxes'}; "
               f"one common Lyapunov matrix up to {m.common_p:.6g}")
    print(f"  lower  {m.lower:.6g}   certified ({how})")
    if np.isfinite(m.upper):
        print(f"  upper  {m.upper:.6g}   a member proved unstable in exact arithmetic")
    else:
        print("  upper  none found up to rho = 1000")
    gap = "n/a" if not np.isfinite(m.gap) else f"{100 * m.gap:.2f} %"
    print(f"  gap    {gap} (tolerance {100 * m.tolerance:g} %), {m.nodes} boxes examined, "
          f"{m.seconds:.1f} s")
    cm = m.critical_member
    if cm is not None:
        re, im = cm.eigenvalue
        print(f"  critical member at rho = {cm.scale:.6g}: eigenvalue {re:.4g}{im:+.4g}j "
              f"({cm.exact})")
        print(f"    A = {format_matrix(cm.A)}")
        print(f"    B = {format_matrix(cm.B)}")
        print(f"    delta = [{'  '.join(f'{d:.3g}' for d in cm.delta)}]")
    print(f"  verdict (given box): {str(m.verdict).upper()}")
    vd = v.to_dict()
    vd["verdict"] = str(m.verdict)  # the margin's verdict decides; verify supplies margins
    write_json(args.json, result_json(plant, controller=ctrl.to_dict(), margin=m.to_dict(),
                                      verification=vd))
    return verdict_exit_code(m.verdict)
