"""``folmi design PLANT --order N [--method M]``: synthesis, then verification."""

from __future__ import annotations

import sys
from pathlib import Path

from ..io import InputError, dump_controller_toml, load_plant, write_text_atomic
from ..synthesis import METHODS, DesignResult, design
from .common import (
    add_verify_options,
    check_output,
    check_verify_options,
    describe_plant,
    design_exit_code,
    fmt,
    format_matrix,
    print_verification,
    result_json,
    write_json,
)


def register(sub) -> None:
    p = sub.add_parser("design", help="synthesise a controller of a given order, then verify it")
    p.add_argument("plant", help="plant file (.toml or .json)")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--order", type=str, help="controller order n_c >= 0")
    g.add_argument("--orders", type=str, help="several orders, e.g. 0-3 or 0,2")
    p.add_argument("--method", default="auto",
                   help="synthesis method: auto (default: the cheapest certified), paper, exact, "
                        "scaled, vertex, iterative")
    p.add_argument("--margin", type=float, default=None,
                   help="LMI margin: the LMI is required to be <= -margin*I (default 1e-3)")
    p.add_argument("--stability-margin", type=float, default=None, metavar="DELTA",
                   help="required margin δ (rad): |arg λ| > απ/2 + δ on the whole family")
    p.add_argument("--gain-bound", type=float, default=None, metavar="G",
                   help="bound on the controller's gain norm ‖[[D_C, C_C], [B_C, A_C]]‖₂")
    p.add_argument("--controller-out", metavar="FILE",
                   help="write the controller file (with --orders: FILE-ncN.toml per order)")
    add_verify_options(p)
    p.set_defaults(func=run)


def parse_orders(text: str, option: str) -> list[int]:
    out: list[int] = []
    try:
        for part in text.split(","):
            if "-" in part.strip()[1:]:
                lo, hi = part.split("-", 1)
                out.extend(range(int(lo), int(hi) + 1))
            else:
                out.append(int(part))
    except ValueError:
        raise InputError(option, "", f"expected an integer >= 0 (or a range like 0-3), "
                         f"got {text!r}") from None
    if not out or any(o < 0 for o in out):
        raise InputError(option, "", f"orders must be integers >= 0, got {text!r}")
    return out


def controller_path(base: str, order: int, several: bool) -> str:
    if not several:
        return base
    p = Path(base)
    return str(p.with_name(f"{p.stem}-nc{order}{p.suffix or '.toml'}"))


def print_result(r: DesignResult) -> None:
    print(f"  LMI ({r.method}, n_c = {r.order}): {r.status}; solver {r.solver} said "
          f"{r.solver_status!r}; lmi_residual {fmt(r.lmi_residual, '.3e')} (numpy, "
          f"margin {r.margin:g}, normalisation {r.normalisation}); min eig P "
          f"{fmt(r.min_eig_P, '.3e')}; recovery_residual {fmt(r.recovery_residual, '.3e')}; "
          f"{r.seconds:.2f} s")
    for w in r.warnings:
        print(f"  warning: {w}")
    if r.attempts:
        print(f"  {'attempt':<12}{'status':<14}{'verdict':<14}{'margin':>10}{'seconds':>9}")
        for a in r.attempts:
            print(f"  {a.method:<12}{a.status:<14}{a.verdict or '-':<14}{fmt(a.margin):>10}"
                  f"{a.seconds:>9.2f}")
    c = r.controller
    if c is not None:
        print(f"  {'n_c':<5}{'A_C':<28}{'B_C':<20}{'C_C':<22}D_C")
        print(f"  {c.order:<5}{format_matrix(c.A_C):<28}{format_matrix(c.B_C):<20}"
              f"{format_matrix(c.C_C):<22}{format_matrix(c.D_C)}")
    if r.verification is not None:
        print_verification(r.verification)
    else:
        print("  verdict: no controller (exit 4)")


def print_table(results: list[DesignResult]) -> None:
    """The paper's Table 1 / 2 layout, with the LMI status and the verdict."""
    head = ["n_c", "A_C", "B_C", "C_C", "D_C", "LMI", "verdict", "worst margin"]
    rows = []
    for r in results:
        c, v = r.controller, r.verification
        mats = [format_matrix(m, ".3g") for m in (c.A_C, c.B_C, c.C_C, c.D_C)] if c else \
            ["-"] * 4
        rows.append([str(r.order), *mats, r.status, v.verdict if v else "-",
                     fmt(v.worst_margin) if v else "-"])
    widths = [max(len(x) for x in col) + 2 for col in zip(head, *rows, strict=True)]
    print()
    for row in [head, *rows]:
        print("  " + "".join(x.ljust(w) for x, w in zip(row, widths, strict=True)).rstrip())


def run(args) -> int:
    check_verify_options(args)
    several = args.orders is not None
    orders = parse_orders(args.orders, "--orders") if several else parse_orders(args.order,
                                                                                 "--order")
    if not several and len(orders) != 1:
        raise InputError("--order", "", "takes one order; use --orders for several")
    if args.method not in METHODS:
        raise InputError("--method", "", f"unknown method {args.method!r}; available: "
                         f"{', '.join(METHODS)}")
    check_output(args.controller_out, "--controller-out")
    plant = load_plant(args.plant)
    options = {}
    if args.margin is not None:
        if not args.margin > 0:
            raise InputError("--margin", "", f"must be > 0, got {args.margin}")
        options["margin"] = args.margin
    for opt, key in (("--stability-margin", "stability_margin"), ("--gain-bound", "gain_bound")):
        value = getattr(args, key)
        if value is None:
            continue
        if not (value > 0 if key == "gain_bound" else value >= 0) or value != value:
            raise InputError(opt, "", f"must be {'> 0' if key == 'gain_bound' else '>= 0'}, "
                             f"got {value}")
        options[key] = value
    options["progress"] = None if args.quiet else (
        lambda msg: print(f"folmi design: {msg}", file=sys.stderr, flush=True))
    print(f"folmi design: {args.plant}, method {args.method}")
    print("  " + describe_plant(plant))
    results = []
    for order in orders:
        try:
            r = design(plant, order, method=args.method, solver=args.solver,
                       samples=args.samples, seed=args.seed, vertex_limit=args.vertex_limit,
                       **options)
        except ValueError as exc:
            raise InputError("--order", "", str(exc)) from None
        print_result(r)
        results.append(r)
    if args.controller_out:
        for r in results:
            if r.controller is not None:
                write_text_atomic(controller_path(args.controller_out, r.order, several),
                                  dump_controller_toml(r.controller, f"folmi design "
                                                       f"--method {r.method}, n_c = {r.order}, "
                                                       f"verdict {r.verdict}"))
    if several:
        print_table(results)
        write_json(args.json, result_json(plant, designs=[r.to_dict() for r in results]))
        codes = [design_exit_code(r) for r in results]
        return next((c for c in codes if c != 0), 0)
    write_json(args.json, result_json(plant, **results[0].to_dict()))
    return design_exit_code(results[0])
