"""``folmi plot eigenvalues|response``: the paper's figures for any plant and controllers."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from ..io import InputError, load_controller, load_plant
from ..plotting import FIGURE_FORMATS
from ..stability import DEFAULT_VERTEX_LIMIT
from .common import check_output


def _add_output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help="figure file; .png, .svg or .pdf")
    p.add_argument("--title", help="figure title")
    p.add_argument("--dpi", type=float, default=150, help="resolution of PNG files (default 150)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random members (default 0)")


def register(sub) -> None:
    p = sub.add_parser("plot", help="figures: eigenvalues of the family, time responses")
    what = p.add_subparsers(dest="figure", required=True, parser_class=type(p))

    e = what.add_parser("eigenvalues", help="eigenvalues of the interval family (Fig. 1, 3)")
    e.add_argument("plant", help="plant file (.toml or .json)")
    e.add_argument("controller", nargs="?", help="controller file (optional: open loop only)")
    _add_output_options(e)
    e.add_argument("--samples", type=int, default=200,
                   help="random interior members besides the vertices (default 200)")
    e.add_argument("--vertex-limit", type=int, default=DEFAULT_VERTEX_LIMIT,
                   help=f"include the vertices up to this many (default {DEFAULT_VERTEX_LIMIT})")
    e.add_argument("--no-open-loop", action="store_true",
                   help="closed-loop eigenvalues only (needs a controller)")
    e.set_defaults(func=run_eigenvalues)

    r = what.add_parser("response", help="closed-loop state trajectories (Fig. 2, 4)")
    r.add_argument("plant", help="plant file (.toml or .json)")
    r.add_argument("controllers", nargs="+", metavar="CONTROLLER", help="controller files")
    _add_output_options(r)
    r.add_argument("--member", choices=["nominal", "worst"], default="nominal",
                   help="nominal plant, or the worst member found by verification per "
                        "controller (default nominal)")
    r.add_argument("--t-final", type=float, default=10.0, help="end time (default 10)")
    r.add_argument("--steps", type=int, default=2000, help="time steps (default 2000)")
    r.add_argument("--x0", help="initial plant state, comma-separated (default all ones; "
                                "write --x0=-1,0,2 if it starts with a minus); controller "
                                "states start at 0")
    r.add_argument("--dx0", help="initial x'(0) of the plant for 1 < alpha < 2 (default 0)")
    r.add_argument("--states", choices=["plant", "all"], default="plant",
                   help="plot the plant states only, or also the controller states")
    r.add_argument("--labels", help="legend names of the controllers, comma-separated")
    r.add_argument("--samples", type=int, default=2000,
                   help="random members searched for --member worst (default 2000)")
    r.set_defaults(func=run_response)


def _check_common(args) -> None:
    suffix = Path(args.output).suffix.lower()
    if suffix not in FIGURE_FORMATS:
        raise InputError("--output", "", f"unknown figure type {suffix or '(none)'!r} "
                         "(use .png, .svg or .pdf)")
    check_output(args.output, "--output")
    if not math.isfinite(args.dpi) or args.dpi <= 0:
        raise InputError("--dpi", "", f"must be > 0, got {args.dpi}")
    if args.samples < 0:
        raise InputError("--samples", "", f"must be >= 0, got {args.samples}")


def parse_vector(text: str | None, option: str, n: int) -> np.ndarray | None:
    """'1,-1,0.5' -> array of n finite numbers; InputError otherwise."""
    if text is None:
        return None
    try:
        vals = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise InputError(option, "", f"expected {n} comma-separated numbers, got {text!r}") \
            from None
    if vals.size != n or not np.all(np.isfinite(vals)):
        raise InputError(option, "", f"expected {n} finite comma-separated numbers (one per "
                         f"plant state), got {text!r}")
    return vals


def _save(result_ax, args) -> None:
    from ..plotting import save_figure

    fig = result_ax.figure
    if args.title:
        result_ax.set_title(args.title)
    save_figure(fig, args.output, dpi=args.dpi)
    print(f"folmi plot {args.figure}: wrote {args.output}")


def run_eigenvalues(args) -> int:
    from ..plotting import plot_eigenvalues

    _check_common(args)
    if args.vertex_limit < 1:
        raise InputError("--vertex-limit", "", f"must be >= 1, got {args.vertex_limit}")
    plant = load_plant(args.plant)
    ctrl = load_controller(args.controller, plant) if args.controller else None
    if ctrl is None and args.no_open_loop:
        raise InputError("--no-open-loop", "", "needs a controller file")
    try:
        res = plot_eigenvalues(plant, ctrl, samples=args.samples, seed=args.seed,
                               vertex_limit=args.vertex_limit, open_loop=not args.no_open_loop)
    except ValueError as exc:
        raise InputError(args.plant, "", str(exc)) from None
    print(f"  {res.members} members (nominal, {res.vertices} vertices, {res.samples} random): "
          f"{res.open_loop_eigenvalues.size} open-loop and {res.closed_loop_eigenvalues.size} "
          "closed-loop eigenvalues")
    _save(res.ax, args)
    return 0


def run_response(args) -> int:
    from ..plotting import plot_response

    _check_common(args)
    if not math.isfinite(args.t_final) or args.t_final <= 0:
        raise InputError("--t-final", "", f"must be a finite number > 0, got {args.t_final}")
    if args.steps < 1:
        raise InputError("--steps", "", f"must be >= 1, got {args.steps}")
    plant = load_plant(args.plant)
    ctrls = [load_controller(path, plant) for path in args.controllers]
    x0 = parse_vector(args.x0, "--x0", plant.n)
    dx0 = parse_vector(args.dx0, "--dx0", plant.n)
    if dx0 is not None and plant.alpha <= 1 and np.any(dx0 != 0):
        raise InputError("--dx0", "", f"x'(0) is an initial condition only for 1 < alpha < 2 "
                         f"(alpha = {plant.alpha:g})")
    labels = None  # n_c = k, or the file names when two controllers have the same order
    if len({c.order for c in ctrls}) < len(ctrls):
        labels = [Path(path).stem for path in args.controllers]
    if args.labels is not None:
        labels = [s.strip() for s in args.labels.split(",")]
        if len(labels) != len(ctrls):
            raise InputError("--labels", "", f"{len(labels)} labels for {len(ctrls)} controllers")
    try:
        res = plot_response(plant, ctrls, member=args.member, labels=labels,
                            t_final=args.t_final, steps=args.steps, x0=x0, dx0=dx0,
                            states=args.states, samples=args.samples, seed=args.seed)
    except ValueError as exc:
        raise InputError(args.plant, "", str(exc)) from None
    for path, member in zip(args.controllers, res.members, strict=True):
        print(f"  {path}: {member}")
    _save(res.ax, args)
    return 0
