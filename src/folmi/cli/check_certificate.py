"""``folmi check-certificate PLANT CONTROLLER CERT``: re-prove a certificate, no solver."""

from __future__ import annotations

from ..io import load_controller, load_plant, read_mapping
from .common import describe_plant, fmt


def register(sub) -> None:
    p = sub.add_parser("check-certificate",
                       help="re-validate a certificate file without the solver "
                            "(exit 0 holds, 1 does not hold, 2 malformed)")
    p.add_argument("plant", help="plant file (.toml or .json)")
    p.add_argument("controller", help="controller file (.toml or .json)")
    p.add_argument("certificate", help="certificate file written by verify --certificate-out")
    p.set_defaults(func=run)


def run(args) -> int:
    from .. import certfile

    plant = load_plant(args.plant)
    ctrl = load_controller(args.controller, plant)
    cert = certfile.parse(read_mapping(args.certificate), args.certificate)
    r = certfile.check(plant, ctrl, cert)
    print(f"folmi check-certificate: {args.certificate} for {args.controller} on {args.plant}")
    print("  " + describe_plant(plant))
    if cert["alpha"] is not None and cert["alpha"] != plant.alpha:
        print(f"  note: the file was made for alpha = {cert['alpha']}, checked at "
              f"alpha = {plant.alpha:g}")
    what = f"{r.checked} vertices" if cert["kind"] == "vertex-lmi" else "the whole box"
    if r.checked:
        print(f"  {cert['kind']} on {what}: rigorous check (ball arithmetic, Rump's Cholesky "
              f"test), largest shift {fmt(r.bound, '.3e')}")
    if r.holds:
        print("  certificate: HOLDS")
        return 0
    print(f"  certificate: DOES NOT HOLD ({r.note})")
    return 1
