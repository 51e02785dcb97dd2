"""``folmi analyze PLANT``: open-loop robust stability of the interval plant."""

from __future__ import annotations

from ..io import load_plant
from ..stability import verify
from .common import (
    add_verify_options,
    check_outputs,
    check_verify_budget,
    check_verify_options,
    describe_plant,
    print_verification,
    result_json,
    show,
    verdict_exit_code,
    write_json,
)


def register(sub) -> None:
    p = sub.add_parser("analyze", help="open-loop stability of the interval plant")
    p.add_argument("plant", help="plant file (.toml or .json)")
    add_verify_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    check_verify_options(args)
    check_outputs([(args.json, "--json")], inputs=[args.plant])
    plant = load_plant(args.plant)
    check_verify_budget(plant, [0], args.samples, args.vertex_limit)
    v = verify(plant, None, samples=args.samples, seed=args.seed,
               vertex_limit=args.vertex_limit, solver=args.solver,
               progress=not args.quiet)
    print(f"folmi analyze: {show(args.plant)} (open loop)")
    print("  " + describe_plant(plant))
    print_verification(v)
    write_json(args.json, result_json(plant, verification=v.to_dict()))
    return verdict_exit_code(v.verdict)
