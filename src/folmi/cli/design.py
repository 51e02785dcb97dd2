"""``folmi design PLANT --order N [--method M]``: synthesis, then verification."""

from __future__ import annotations

import math
from pathlib import Path

from ..defaults import MAX_DECAY, MAX_GAIN_BOUND, MAX_LMI_MARGIN
from ..io import InputError, dump_controller_toml, load_plant
from ..synthesis import METHODS, DesignResult, design
from .common import (
    Outputs,
    add_verify_options,
    check_orders,
    check_outputs,
    check_verify_budget,
    check_verify_options,
    describe_plant,
    design_exit_code,
    float_option,
    fmt,
    format_block,
    format_matrix,
    print_verification,
    result_json,
    show,
)

MAX_ORDER = 1000  # orders above this are refused while parsing (before any plant is read)
AUTO_RUNS = 5  # verifications of one "auto" design (one per attempt), for the budget


def register(sub) -> None:
    p = sub.add_parser("design", help="synthesise a controller of a given order, then verify it")
    p.add_argument("plant", help="plant file (.toml or .json)")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--order", type=str, help="controller order n_c >= 0 (at most the plant's n)")
    g.add_argument("--orders", type=str, help="several orders, e.g. 0-3 or 0,2")
    p.add_argument("--allow-high-order", action="store_true",
                   help="allow orders above the plant's n (up to 4 n)")
    p.add_argument("--method", default="auto",
                   help="synthesis method: auto (default: the cheapest certified), paper, exact, "
                        "scaled, vertex, iterative")
    p.add_argument("--margin", type=float_option(0.0, MAX_LMI_MARGIN, low_open=True),
                   default=None,
                   help="LMI margin: the LMI is required to be <= -margin*I (default 1e-3)")
    p.add_argument("--stability-margin", type=float_option(0.0, math.pi, high_open=True),
                   default=None, metavar="DELTA",
                   help="required margin δ (rad): |arg λ| > απ/2 + δ on the whole family; "
                        "δ < (2 - α)π/2")
    p.add_argument("--gain-bound", type=float_option(0.0, MAX_GAIN_BOUND, low_open=True),
                   default=None, metavar="G",
                   help="bound on the controller's gain norm ‖[[D_C, C_C], [B_C, A_C]]‖₂ "
                        f"(at most {MAX_GAIN_BOUND:.0e})")
    p.add_argument("--decay", type=float_option(0.0, MAX_DECAY), default=None, metavar="SIGMA",
                   help="required decay rate σ >= 0: the eigenvalues of A_cl + σI satisfy "
                        "Matignon's condition on the whole family (every method)")
    p.add_argument("--objective", choices=["first", "margin", "decay", "gain"],
                   default="first",
                   help="first (default): the first certified controller, cheapest method "
                        "first; margin: the largest certified box scaling; decay: the "
                        "largest σ; gain: the smallest gain norm")
    p.add_argument("--objective-budget", type=float_option(0.0, 1e6, low_open=True),
                   default=120.0, metavar="SECONDS",
                   help="time for --objective margin|decay|gain (default 120 s)")
    p.add_argument("--controller-out", metavar="FILE",
                   help="write the controller file (with --orders: FILE-ncN.toml per order)")
    add_verify_options(p)
    p.set_defaults(func=run)


def _order(text: str, option: str) -> int:
    text = text.strip()
    if not (text.isascii() and text.isdigit()) or len(text) > 6 or int(text) > MAX_ORDER:
        raise InputError(option, "", f"expected integers 0..{MAX_ORDER} (or a range like 0-3), "
                         f"got {text[:40]!r}")
    return int(text)


def parse_orders(text: str, option: str) -> list[int]:
    """'0-3' -> [0, 1, 2, 3]; '0,2' -> [0, 2]; each order once, in the order given."""
    out: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        if sep and not lo.strip():  # '-1': a negative order
            raise InputError(option, "", f"orders must be integers >= 0, got {text[:40]!r}")
        first = _order(lo, option)
        last = _order(hi, option) if sep else first
        if last < first:
            raise InputError(option, "", f"empty range {part.strip()!r} (write LOW-HIGH)")
        out.extend(o for o in range(first, last + 1) if o not in out)
    return out


def controller_path(base: str, order: int, several: bool) -> str:
    if not several:
        return base
    p = Path(base)
    return str(p.with_name(f"{p.stem}-nc{order}{p.suffix or '.toml'}"))


def print_result(r: DesignResult, shown: set | None = None) -> None:
    print(f"  LMI ({r.method}, n_c = {r.order}): {r.status} by the numpy re-check (solver "
          f"{r.solver} said {r.solver_status!r}); lmi_residual "
          f"{fmt(r.lmi_residual, '.3e')} (numpy, "
          f"margin {r.margin:g}, normalisation {r.normalisation}); min eig P "
          f"{fmt(r.min_eig_P, '.3e')}; recovery_residual {fmt(r.recovery_residual, '.3e')}; "
          f"{r.seconds:.2f} s")
    for w in r.warnings:  # each warning once per run
        if shown is None or w not in shown:
            print(f"  warning: {show(w)}")
            if shown is not None:
                shown.add(w)
    if r.attempts:
        print(f"  {'attempt':<12}{'status':<14}{'verdict':<14}{'margin':>10}{'seconds':>9}")
        for a in r.attempts:
            print(f"  {a.method:<12}{a.status:<14}{a.verdict or '-':<14}{fmt(a.margin):>10}"
                  f"{a.seconds:>9.2f}")
    c = r.controller
    if c is not None:
        print(f"  controller (n_c = {c.order}):")
        names = ("A_C", "B_C", "C_C", "D_C") if c.order else ("D_C",)
        for name in names:
            for line in format_block(name, getattr(c, name)):
                print(line)
    if r.reduced_controller is not None:
        red = r.reduced_controller
        met = r.details.get("reduced_spec_met")
        same = "" if met is None else ("; certified for the same specification" + (
            ": prefer it" if r.details.get("state_pads_decay") else "") if met else
            "; its specification is not certified")
        print(f"  reduced: an equivalent controller of order {red.order}, "
              f"D_C = {format_matrix(red.D_C)}{same}")

    if r.verification is not None:
        print_verification(r.verification)
    else:
        print("  verdict: no controller (exit 4)")
    if r.spec:
        reached = (r.details.get("objective_result") or {}).get("name")
        print(f"  {'specification':<18}{'requested':>11}{'achieved':>11}  certified")
        for name, sp in r.spec.items():
            got = fmt(sp["achieved"], ".4g")
            label = f"{name}*" if name == reached else name
            print(f"  {label:<18}{sp['requested']:>11.4g}{got:>11}  "
                  f"{'yes' if sp['met'] else 'NO (exit 5)'}")
        if reached in r.spec:
            print(f"  * 'requested' is the value the {reached} objective reached and certified; "
                  "'achieved' is sampled on the checked members")
        elif any(n in r.spec for n in ("decay", "stability_margin")):
            print("  'achieved' is sampled on the checked members; 'certified' is the proof")


def print_table(results: list[DesignResult]) -> None:
    """The paper's Table 1 / 2 layout, with the LMI status and the verdict."""
    head = ["n_c", "A_C", "B_C", "C_C", "D_C", "LMI", "verdict", "worst margin", "minimal"]
    rows = []
    for r in results:
        c, v = r.controller, r.verification
        mats = [format_matrix(m, ".3g") for m in (c.A_C, c.B_C, c.C_C, c.D_C)] if c else \
            ["-"] * 4
        red = r.reduced_controller
        minimal = "-" if c is None else (f"order {red.order}" if red is not None else "yes")
        rows.append([str(r.order), *mats, r.status, v.verdict if v else "-",
                     fmt(v.worst_margin) if v else "-", minimal])
    widths = [max(len(x) for x in col) + 2 for col in zip(head, *rows, strict=True)]
    print()
    for row in [head, *rows]:
        print("  " + "".join(x.ljust(w) for x, w in zip(row, widths, strict=True)).rstrip())


_OPTION_OF = (("stability_margin", "--stability-margin"), ("gain_bound", "--gain-bound"),
              ("decay", "--decay"), ("objective", "--objective"),
              ("margin", "--margin"), ("vertex_limit", "--vertex-limit"),
              ("samples", "--samples"), ("seed", "--seed"), ("order", "--order"),
              ("method", "--method"), ("unknown method", "--method"), ("auto:", "--method"))


def _option_error(exc: ValueError, plant: str) -> InputError:
    """A ValueError of design() as an InputError naming the option it is about."""
    text = str(exc)
    for prefix, option in _OPTION_OF:
        if text.startswith(prefix):
            return InputError(option, "", text)
    return InputError(plant, "", text)


def run(args) -> int:
    check_verify_options(args)
    several = args.orders is not None
    option = "--orders" if several else "--order"
    orders = parse_orders(args.orders if several else args.order, option)
    if not several and len(orders) != 1:
        raise InputError("--order", "", "takes one order; use --orders for several")
    if args.method not in METHODS:
        raise InputError("--method", "", f"unknown method {args.method!r}; available: "
                         f"{', '.join(METHODS)}")
    outs = [(args.json, "--json")]
    if args.controller_out is not None:
        outs += [(controller_path(args.controller_out, o, several), "--controller-out")
                 for o in orders]
    check_outputs(outs, inputs=[args.plant])
    plant = load_plant(args.plant)
    check_orders(plant, orders, args.allow_high_order, option)
    options = {k: getattr(args, k) for k in ("margin", "stability_margin", "gain_bound",
                                            "decay")
               if getattr(args, k) is not None}
    options["objective"] = args.objective
    options["objective_budget"] = args.objective_budget
    sm = options.get("stability_margin")
    if sm is not None and not sm < (2 - plant.alpha) * math.pi / 2:
        raise InputError("--stability-margin", "", f"must be < (2 - alpha) pi/2 = "
                         f"{(2 - plant.alpha) * math.pi / 2:.4g} for alpha = {plant.alpha:g}, "
                         f"got {sm:g}")
    check_verify_budget(plant, orders, args.samples, args.vertex_limit,
                        runs=AUTO_RUNS if args.method == "auto" else 1)
    from ..progress import status

    print(f"folmi design: {show(args.plant)}, method {args.method}")
    print("  " + describe_plant(plant))
    results, shown = [], set()
    for order in orders:  # a status bar on a terminal, lines on stderr otherwise
        line = status(f"folmi design, n_c = {order}", not args.quiet, prefix="folmi design: ")
        options["progress"] = None if line is None else (lambda msg, s=line: s(show(msg)))
        try:
            r = design(plant, order, method=args.method, solver=args.solver,
                       samples=args.samples, seed=args.seed, vertex_limit=args.vertex_limit,
                       **options)
        except ValueError as exc:
            raise _option_error(exc, args.plant) from None
        finally:
            if line is not None:
                line.close()
        print_result(r, shown)
        results.append(r)
    out = Outputs()
    if args.controller_out:
        for r in results:
            if r.controller is not None:
                text = dump_controller_toml(r.controller, f"folmi design --method {r.method}, "
                                            f"n_c = {r.order}, verdict {r.verdict or 'none'}")
                out.add(controller_path(args.controller_out, r.order, several), text,
                        "--controller-out")
    if several:
        print_table(results)
        out.add_json(args.json, result_json(plant, designs=[r.to_dict() for r in results]))
        out.commit()
        codes = [design_exit_code(r) for r in results]
        return next((c for c in codes if c != 0), 0)
    out.add_json(args.json, result_json(plant, **results[0].to_dict()))
    out.commit()
    return design_exit_code(results[0])
