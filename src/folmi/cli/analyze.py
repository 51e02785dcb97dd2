"""``folmi analyze PLANT``: open-loop robust stability of the interval plant."""

from __future__ import annotations

from ..io import load_plant
from ..stability import verify
from .common import (
    add_verify_options,
    check_verify_options,
    describe_plant,
    print_verification,
    result_json,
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
    plant = load_plant(args.plant)
    v = verify(plant, None, samples=args.samples, seed=args.seed,
               vertex_limit=args.vertex_limit, solver=args.solver)
    print(f"folmi analyze: {args.plant} (open loop)")
    print("  " + describe_plant(plant))
    print_verification(v)
    write_json(args.json, result_json(plant, verification=v.to_dict()))
    return verdict_exit_code(v.verdict)
