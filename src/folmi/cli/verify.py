"""``folmi verify PLANT CONTROLLER``: robust stability of the interval closed loop."""

from __future__ import annotations

from ..io import load_controller, load_plant
from ..stability import verify
from .common import (
    add_verify_options,
    check_outputs,
    check_verify_budget,
    check_verify_options,
    describe_plant,
    format_matrix,
    print_verification,
    result_json,
    show,
    verdict_exit_code,
    write_json,
)


def register(sub) -> None:
    p = sub.add_parser("verify", help="robust stability verification of the closed loop")
    p.add_argument("plant", help="plant file (.toml or .json)")
    p.add_argument("controller", help="controller file (.toml or .json)")
    add_verify_options(p)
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
    v = verify(plant, ctrl, samples=args.samples, seed=args.seed,
               vertex_limit=args.vertex_limit, solver=args.solver)
    print(f"folmi verify: {show(args.controller)} on {show(args.plant)}")
    print("  " + describe_plant(plant))
    print(f"  controller: order {ctrl.order}, D_C = {format_matrix(ctrl.D_C)}")
    print_verification(v)
    write_json(args.json, result_json(plant, controller=ctrl.to_dict(), verification=v.to_dict()))
    if args.certificate_out:
        if v.certificate.holds:
            from ..certfile import certificate_dict

            write_json(args.certificate_out, certificate_dict(plant, ctrl, v.certificate),
                       "--certificate-out")
            print(f"  wrote {show(args.certificate_out)} (folmi check-certificate re-validates "
                  "it)")
        else:
            print(f"  no certificate to write to {show(args.certificate_out)}")
    return verdict_exit_code(v.verdict)
