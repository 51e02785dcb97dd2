"""``folmi verify PLANT CONTROLLER``: robust stability of the interval closed loop."""

from __future__ import annotations

from ..defaults import BRANCH_BUDGET, MAX_DECAY
from ..io import InputError, load_controller, load_plant
from ..stability import verify
from .common import (
    Outputs,
    add_verify_options,
    check_outputs,
    check_verify_budget,
    check_verify_options,
    describe_plant,
    float_option,
    format_matrix,
    print_verification,
    result_json,
    show,
    verdict_exit_code,
)


def register(sub) -> None:
    p = sub.add_parser("verify", help="robust stability verification of the closed loop")
    p.add_argument("plant", help="plant file (.toml or .json)")
    p.add_argument("controller", help="controller file (.toml or .json)")
    add_verify_options(p)
    p.add_argument("--stability-margin", type=float_option(0.0, 3.2, high_open=True),
                   default=0.0, metavar="DELTA",
                   help="verify |arg λ| > απ/2 + δ (radians) on the whole family")
    p.add_argument("--decay", type=float_option(0.0, MAX_DECAY), default=0.0, metavar="SIGMA",
                   help="verify that the eigenvalues of A_cl + σI satisfy Matignon's condition")
    p.add_argument("--budget", type=float_option(0.0, 1e6), default=BRANCH_BUDGET,
                   metavar="SECONDS", help="branch and bound when one common certificate "
                   f"fails (default {BRANCH_BUDGET:g} s; 0: none); checked between sub-boxes, "
                   "so the test of one sub-box runs to its end")
    p.add_argument("--certificate-out", metavar="FILE",
                   help="write the certificate (JSON) when the verdict is certified; "
                        "folmi check-certificate re-validates it")
    p.set_defaults(func=run)


def run(args) -> int:
    check_verify_options(args)
    check_outputs([(args.json, "--json"), (args.certificate_out, "--certificate-out")],
                  inputs=[args.plant, args.controller])
    plant = load_plant(args.plant)
    ctrl = load_controller(args.controller, plant)
    check_verify_budget(plant, [ctrl.order], args.samples, args.vertex_limit)
    try:
        v = verify(plant, ctrl, samples=args.samples, seed=args.seed,
                   vertex_limit=args.vertex_limit, solver=args.solver,
                   progress=not args.quiet, budget=args.budget,
                   stability_margin=args.stability_margin, decay=args.decay)
    except ValueError as exc:
        if str(exc).startswith("stability_margin"):
            raise InputError("--stability-margin", "", str(exc)) from None
        raise
    print(f"folmi verify: {show(args.controller)} on {show(args.plant)}")
    print("  " + describe_plant(plant))
    print(f"  controller: order {ctrl.order}, D_C = {format_matrix(ctrl.D_C)}")
    print_verification(v)
    out = Outputs()
    out.add_json(args.json, result_json(plant, controller=ctrl.to_dict(),
                                        verification=v.to_dict()))
    if args.certificate_out and v.certificate.holds:
        from ..certfile import certificate_dict

        out.add_json(args.certificate_out,
                     certificate_dict(plant, ctrl, v.certificate, args.stability_margin,
                                      args.decay), "--certificate-out")
    out.commit()
    if args.certificate_out:
        print(f"  wrote {show(args.certificate_out)} (folmi check-certificate re-validates it)"
              if v.certificate.holds else f"  no certificate to write to "
              f"{show(args.certificate_out)}")
    return verdict_exit_code(v.verdict)
