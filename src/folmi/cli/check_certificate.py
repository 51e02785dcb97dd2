"""``folmi check-certificate PLANT CONTROLLER CERT``: re-prove a certificate, no solver."""

from __future__ import annotations

from ..io import load_controller, load_plant, read_mapping
from .common import check_verify_budget, describe_plant, fmt, show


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
    if cert["kind"] == "vertex-lmi":  # the rigorous check enumerates every vertex
        check_verify_budget(plant, [ctrl.order], 0, certfile.CHECK_VERTEX_LIMIT)
    r = certfile.check(plant, ctrl, cert)
    print(f"folmi check-certificate: {show(args.certificate)} for {show(args.controller)} on "
          f"{show(args.plant)}")
    print("  " + describe_plant(plant))
    a = cert["alpha"]
    if a is not None and a != plant.alpha:
        made = f"{a:g}" if isinstance(a, float) else show(repr(a)[:40])
        print(f"  note: the file was made for alpha = {made}, checked at alpha = "
              f"{plant.alpha:g}")
    what = {"vertex-lmi": f"{r.checked} vertices"}.get(
        cert["kind"], "the whole box" if r.checked <= 1 else f"{r.checked} sub-boxes")
    if r.checked and cert["kind"] == "mu-scaling":
        print(f"  mu-scaling on {r.checked} frequency intervals of the stability boundary: "
              "rigorous resolvent enclosures and Rump's Cholesky test on each, nominal loop "
              "proved stable (Bauer-Fike)")
    elif r.checked and cert["kind"] == "zero-exclusion":
        print(f"  zero-exclusion on {what}: rigorous value-set test (ball arithmetic) on each, "
              "and one member proved stable in exact arithmetic")
    elif r.checked:
        print(f"  {cert['kind']} on {what}: rigorous check (ball arithmetic, Rump's Cholesky "
              f"test), largest shift {fmt(r.bound, '.3e')}")
    if r.holds:
        print("  certificate: HOLDS")
        return 0
    print(f"  certificate: DOES NOT HOLD ({show(r.note)})")
    return 1
