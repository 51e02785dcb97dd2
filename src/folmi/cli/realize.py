"""``folmi realize PLANT CONTROLLER -o FILE``: an implementable (integer-order or discrete)
realisation of the fractional controller, as JSON and optionally a C header.

The plant gives the order α, the default band and the family on which the realised loop
is checked (Nyquist criterion of the mixed-order loop, continuous realisations).  Nothing
is written when an input is bad (exit 2); both files are written atomically.
"""

from __future__ import annotations

import argparse
import math

from ..defaults import MAX_MEMORY_STEPS
from ..io import InputError, load_controller, load_plant
from .common import (
    Outputs,
    check_outputs,
    frequency_band,
    int_option,
    positive_float,
    show,
    spec_option,
)

# as in folmi.realization (not imported here: python-control loads on first use)
METHODS = ("oustaloup", "oustaloup-refined", "matsuda", "grunwald-letnikov")
DEFAULT_ORDER, DEFAULT_MEMORY_STEPS = 4, 1000


def register(sub) -> None:
    p = sub.add_parser(
        "realize",
        help="integer-order / discrete realisation of a fractional controller (JSON, C)",
        description="Approximate K(s) = C_C (s^alpha I - A_C)^-1 B_C + D_C by an integer-order "
        "state space (Oustaloup, refined Oustaloup, Matsuda) or implement it in discrete time "
        "(short-memory Grunwald-Letnikov); report the error against the exact K(jw).",
    )
    p.add_argument("plant", help="plant file (.toml or .json): gives alpha")
    p.add_argument("controller", help="controller file (.toml or .json)")
    p.add_argument("--method", default="oustaloup", choices=METHODS,
                   help="oustaloup (default), oustaloup-refined, matsuda, grunwald-letnikov")
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help="write the realisation (JSON) to FILE")
    p.add_argument("--header", metavar="FILE", help="also write a C header with the "
                   "coefficients and a step function")
    p.add_argument("--prefix", default="folmi_ctrl",
                   help="C identifier prefix in the header (default folmi_ctrl)")
    p.add_argument("--band", metavar="LO,HI", help="approximation band in rad per time unit "
                   "(default: two decades beyond the closed-loop mode frequencies)")
    p.add_argument("--order", type=int_option(1, 64), default=DEFAULT_ORDER, metavar="N",
                   help=f"2N+1 poles per controller state (default {DEFAULT_ORDER})")
    p.add_argument("--dt", type=positive_float, metavar="DT", help="sampling time: required for "
                   "grunwald-letnikov; for the other methods the header then also gets the "
                   "Tustin discretisation")
    mem = p.add_mutually_exclusive_group()
    mem.add_argument("--memory", type=positive_float, metavar="T",
                     help="grunwald-letnikov memory length in time units")
    mem.add_argument("--memory-steps", type=int_option(1, MAX_MEMORY_STEPS), metavar="L",
                     help=f"grunwald-letnikov memory in samples (default {DEFAULT_MEMORY_STEPS})")
    p.add_argument("--check", default="vertices", metavar="M", type=spec_option,
                   help="members on which the realised loop is checked by the Nyquist "
                        "criterion: vertices (default), samples:N, nominal or none")
    p.set_defaults(func=run)


def _band(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    lo, hi = frequency_band(text, "--band")
    return lo, hi


def _check_options(args) -> None:
    gl = args.method == "grunwald-letnikov"
    if args.order < 0:
        raise InputError("--order", "", f"must be an integer >= 0, got {args.order}")
    if args.dt is not None and (not math.isfinite(args.dt) or args.dt <= 0):
        raise InputError("--dt", "", f"must be a finite number > 0, got {args.dt}")
    if gl and args.dt is None:
        raise InputError("--dt", "", "grunwald-letnikov needs the sampling time --dt")
    if not gl and (args.memory is not None or args.memory_steps is not None):
        raise InputError("--memory" if args.memory is not None else "--memory-steps", "",
                         f"applies to grunwald-letnikov only, not to {args.method}")
    if gl and args.band is not None:
        raise InputError("--band", "", "applies to the continuous methods, not to "
                         "grunwald-letnikov")
    if args.memory is not None and (not math.isfinite(args.memory) or args.dt is not None
                                    and args.memory < args.dt):
        raise InputError("--memory", "", f"must be a time >= --dt, got {args.memory}")
    if args.memory_steps is not None and args.memory_steps < 1:
        raise InputError("--memory-steps", "", f"must be >= 1, got {args.memory_steps}")
    if not args.prefix.isidentifier():
        raise InputError("--prefix", "", f"must be a C identifier, got {args.prefix!r}")
    kind, _, arg = args.check.partition(":")
    ok = (kind in ("vertices", "nominal", "none") and not arg) or (kind == "samples" and
                                                                    arg.isdigit() and int(arg))
    if not ok:
        raise InputError("--check", "", f"expected vertices, samples:N, nominal or none, got "
                         f"{args.check!r}")
    check_outputs([(args.output, "--output"), (args.header, "--header")],
                  inputs=[args.plant, args.controller])


def run(args: argparse.Namespace) -> int:
    from ..frequency import nyquist_count
    from ..realization import c_header, default_band, realize

    _check_options(args)
    band = _band(args.band)
    plant = load_plant(args.plant)
    ctrl = load_controller(args.controller, plant)
    gl = args.method == "grunwald-letnikov"
    if not gl and (band is None or args.check != "none"):  # the loop is used: its size too
        from .. import validate

        validate.loop_magnitude(plant, ctrl, f"{args.plant}, {args.controller}")
    if not gl and band is None:
        band = default_band(plant, ctrl)
    try:
        if gl:
            real = realize(ctrl, args.method, plant.alpha, dt=args.dt, memory=args.memory,
                           memory_steps=args.memory_steps)
        else:
            real = realize(ctrl, args.method, plant.alpha, band, args.order)
        header = c_header(real, args.prefix, None if gl else args.dt) if args.header else None
    except ValueError as exc:
        raise InputError(args.controller, "", str(exc)) from None
    print(f"folmi realize: {show(args.controller)} on {show(args.plant)}")
    print(f"  controller: order {ctrl.order}, alpha = {plant.alpha:g}; method {real.method}")
    checked = None
    if gl:
        print(f"  sampling time dt = {real.dt:g}, memory L = {real.memory_steps} samples "
              f"({real.memory:g} time units); " + (
                  f"{real.states} states as a discrete StateSpace" if real.system is not None
                  else f"n_c L = {real.states} states: coefficients only (no dense "
                  "StateSpace; folmi simulate runs the recursion)"))
    else:
        per = real.states // ctrl.order if ctrl.order else 0
        print(f"  band {real.band[0]:g} to {real.band[1]:g} rad per time unit, N = "
              f"{real.order}: {real.states} states ({per} per controller state)")
    e = real.error
    if e is not None:
        print(f"  error against K(jw) on {e.band[0]:.3g} to {e.band[1]:.3g}: {e.gain_db:.2e} dB, "
              f"{e.phase_deg:.2e} degrees (relative {e.relative:.1e})")
    if real.inner_error is not None:
        ie = real.inner_error
        print(f"  error on {ie.band[0]:.3g} to {ie.band[1]:.3g} (a decade inside): "
              f"{ie.gain_db:.2e} dB, {ie.phase_deg:.2e} degrees")
    if real.operator_error is not None:
        oe = real.operator_error
        print(f"  approximation of s^-alpha itself: {oe.gain_db:.3g} dB, {oe.phase_deg:.3g} "
              "degrees (worst, at the band edges)")
    if not gl and args.check != "none":
        spec = args.check
        if spec == "vertices" and plant.vertex_count > 4096:
            spec = "samples:2000"
        try:
            counts = nyquist_count(plant, real.system, "nominal")
            if spec != "nominal":
                counts += nyquist_count(plant, real.system, spec)
        except ValueError as exc:
            raise InputError(args.plant, "", str(exc)) from None
        bad = [c for c in counts if not c.stable]
        checked = {"members": spec, "checked": len(counts), "unstable": len(bad),
                   "first_unstable": bad[0].member if bad else None}
        what = "nominal member" + ("" if spec == "nominal" else f" and {len(counts) - 1} "
                                   f"members ({spec})")
        if bad:
            print(f"  realised loop (Nyquist, mixed orders): UNSTABLE at {len(bad)} of "
                  f"{len(counts)} members (first: {bad[0].member}, "
                  f"{bad[0].closed_loop_unstable} unstable modes)")
        else:
            print(f"  realised loop (Nyquist, mixed orders): stable at the {what}")
    out = real.to_dict()
    out["plant"] = {"name": plant.name, "alpha": plant.alpha, "n": plant.n, "l": plant.l,
                    "m": plant.m}
    out["nyquist_check"] = checked
    files = Outputs()
    files.add_json(args.output, out, "--output")
    if header is not None:
        files.add(args.header, header, "--header")
    files.commit()
    print(f"  wrote {show(args.output)}" + (f", {show(args.header)}" if args.header else ""))
    return 0
