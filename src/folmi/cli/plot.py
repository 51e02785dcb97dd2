"""``folmi plot eigenvalues|response|bode``: the paper's figures for any plant and controllers,
and Bode plots of the loop with the family envelope and margins."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from ..defaults import FIGURE_FORMATS
from ..defaults import SEARCH_VERTEX_LIMIT as DEFAULT_VERTEX_LIMIT
from ..errors import printable
from ..io import InputError, load_controller, load_plant
from .common import (
    check_outputs,
    dpi_float,
    figure_samples_int,
    frequency_band,
    int_option,
    samples_int,
    seed_int,
    show,
    spec_option,
    steps_int,
    t_final_float,
)
from .simulate import VECTOR_HELP
from .simulate import parse_vector as _parse_vector

search_vertex_int = int_option(1, DEFAULT_VERTEX_LIMIT)
MAX_LABEL = 80  # characters of a legend name
# folmi plot sweep: the map draws one cell per grid point (about 8 ms each, measured on a
# 2-core machine) on a figure that grows with the grid; larger maps are refused up front
MAP_MAX_CELLS = 2_000  # x values × y values × panels
MAP_MAX_VALUES = 100  # values on one axis
MAP_MAX_ROWS = 200_000  # rows of a results file (read at about 20,000 a second)


def _add_output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help="figure file; .png, .svg or .pdf")
    p.add_argument("--title", help="figure title")
    p.add_argument("--dpi", type=dpi_float, default=150,
                   help="resolution of PNG files (default 150)")
    p.add_argument("--seed", type=seed_int, default=0,
                   help="seed of the random members (default 0)")


def _margin_text(m) -> str:
    """Gain and phase margins in words; "no phase crossover" (no gain crossover) where the
    phase never reaches −180° (|L| never crosses 1), instead of inf dB at w = nan."""
    gm = (f"gain margin {m.gain_margin_db:.3f} dB ({m.gain_margin:.4g}x) at "
          f"w = {m.phase_crossover:.4g}" if np.isfinite(m.gain_margin)
          and np.isfinite(m.phase_crossover) else "gain margin: none (no phase crossover)")
    pm = (f"phase margin {m.phase_margin:.2f} deg at w = {m.gain_crossover:.4g}"
          if np.isfinite(m.phase_margin) and np.isfinite(m.gain_crossover)
          else "phase margin: none (no gain crossover)")
    return f"{gm}, {pm}"


def register(sub) -> None:
    p = sub.add_parser("plot", help="figures: eigenvalues of the family, time responses")
    what = p.add_subparsers(dest="figure", required=True, parser_class=type(p))

    e = what.add_parser("eigenvalues", help="eigenvalues of the interval family (Fig. 1, 3)")
    e.add_argument("plant", help="plant file (.toml or .json)")
    e.add_argument("controller", nargs="?", help="controller file (optional: open loop only)")
    _add_output_options(e)
    e.add_argument("--samples", type=figure_samples_int, default=200,
                   help="random interior members besides the vertices (default 200)")
    e.add_argument("--vertex-limit", type=search_vertex_int, default=DEFAULT_VERTEX_LIMIT,
                   help=f"include the vertices up to this many (default {DEFAULT_VERTEX_LIMIT})")
    e.add_argument("--no-open-loop", action="store_true",
                   help="closed-loop eigenvalues only (needs a controller)")
    e.set_defaults(func=detached(run_eigenvalues))

    r = what.add_parser("response", help="closed-loop outputs and inputs (Fig. 2, 4)",
                        description="One panel per output y_i and one for the control inputs "
                        "u, one colour per controller; the legend names each controller's "
                        "plant member.")
    r.add_argument("plant", help="plant file (.toml or .json)")
    r.add_argument("controllers", nargs="+", metavar="CONTROLLER", help="controller files")
    _add_output_options(r)
    r.add_argument("--member", default="nominal", metavar="M", type=spec_option,
                   help="nominal | vertex:I | worst | sample:SEED, as in folmi simulate "
                        "(default nominal); worst is the member with the smallest Matignon "
                        "margin found by verification, per controller")
    r.add_argument("--t-final", type=t_final_float, default=10.0, help="end time (default 10)")
    r.add_argument("--steps", type=steps_int, default=2000, help="time steps (default 2000)")
    r.add_argument("--x0", metavar="V", help="initial plant state (default all ones; "
                   f"controller states start at 0); {VECTOR_HELP}")
    r.add_argument("--dx0", metavar="V", help="initial x'(0) of the plant for 1 < alpha < 2 "
                   "(default 0), same syntax as --x0")
    r.add_argument("--states", choices=["plant", "all"], default=None,
                   help="add a panel of the plant states (plant) or of all states, "
                        "controller states included (all)")
    r.add_argument("--labels", help="legend names of the controllers, comma-separated")
    r.add_argument("--samples", type=samples_int, default=2000,
                   help="random members searched for --member worst (default 2000)")
    r.set_defaults(func=detached(run_response))

    b = what.add_parser("bode", help="Bode plot of the loop: nominal, family envelope, margins")
    b.add_argument("plant", help="plant file (.toml or .json)")
    b.add_argument("controller", nargs="?", help="controller file (optional: the plant only)")
    _add_output_options(b)
    b.add_argument("--members", default="vertices", metavar="M", type=spec_option,
                   help="family of the envelope: vertices (default), samples:N or none")
    b.add_argument("--loop", choices=["open", "closed", "plant", "controller", "sensitivity",
                                      "complementary"],
                   help="open (L = -G K, default with a controller), closed, plant (default "
                        "without), controller, sensitivity, complementary")
    b.add_argument("--omega", metavar="LO,HI",
                   help="frequency range in rad per time unit (default: two decades beyond "
                        "the mode frequencies)")
    b.add_argument("--points", type=int_option(1, 10_000), default=60,
                   help="points per decade (default 60)")
    b.add_argument("--vertex-limit", type=search_vertex_int, default=4096,
                   help="largest number of vertices for --members vertices (default 4096)")
    b.set_defaults(func=detached(run_bode), samples=0)

    from .sweep import register_plot  # folmi plot sweep: the robustness map of folmi sweep
    register_plot(what)
    what.choices["sweep"].set_defaults(func=detached(run_sweep_map))  # bounded, see below


def detached(run):
    """``run`` with :func:`folmi.plotting.detached_figures` (the CLI saves, never shows)."""
    def wrapped(args) -> int:
        from ..plotting import detached_figures

        with detached_figures():
            return run(args)

    wrapped.__name__ = run.__name__
    return wrapped


def _check_common(args) -> None:
    suffix = Path(args.output).suffix.lower()
    if suffix not in FIGURE_FORMATS:
        raise InputError("--output", "", f"unknown figure type {suffix or '(none)'!r} "
                         "(use .png, .svg or .pdf)")
    check_outputs([(args.output, "--output")],  # plot response takes several controllers
                  inputs=[getattr(args, "plant", None), getattr(args, "controller", None),
                          *(getattr(args, "controllers", None) or [])])
    if not math.isfinite(args.dpi) or args.dpi <= 0:
        raise InputError("--dpi", "", f"must be > 0, got {args.dpi}")
    if args.samples < 0:
        raise InputError("--samples", "", f"must be >= 0, got {args.samples}")


def _check_magnitude(plant, ctrls, plant_path: str, paths) -> None:
    """InputError (before computing) if a loop's entries could pass 1e150, where double
    precision overflows (:func:`folmi.validate.loop_magnitude`, as verify checks)."""
    from .. import validate

    for ctrl, path in zip(ctrls, paths, strict=True):
        if ctrl is not None:
            validate.loop_magnitude(plant, ctrl, f"{plant_path}, {path}")


def parse_vector(text: str | None, option: str, n: int) -> np.ndarray | None:
    """n numbers separated by commas or spaces (:func:`folmi.cli.simulate.parse_vector`);
    InputError otherwise."""
    v = _parse_vector(text, option)
    if v is not None and v.size != n:
        raise InputError(option, "", f"expected {n} numbers (one per plant state), got "
                         f"{v.size}")
    return v


def _save(result_ax, args) -> None:
    from ..plotting import save_figure

    fig = result_ax.figure
    if args.title:
        result_ax.set_title(args.title)
    try:
        save_figure(fig, args.output, dpi=args.dpi)
    except ValueError as exc:  # a figure too large for its pixels
        raise InputError("--dpi", "", str(exc)) from None
    print(f"folmi plot {args.figure}: wrote {show(args.output)}")


def run_eigenvalues(args) -> int:
    from ..plotting import plot_eigenvalues

    _check_common(args)
    if args.vertex_limit < 1:
        raise InputError("--vertex-limit", "", f"must be >= 1, got {args.vertex_limit}")
    plant = load_plant(args.plant)
    ctrl = load_controller(args.controller, plant) if args.controller else None
    _check_magnitude(plant, [ctrl], args.plant, [args.controller])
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
    _check_magnitude(plant, ctrls, args.plant, args.controllers)
    x0 = parse_vector(args.x0, "--x0", plant.n)
    dx0 = parse_vector(args.dx0, "--dx0", plant.n)
    if args.member != "worst":  # check the syntax now (worst is searched per controller)
        from ..simulation import resolve_member

        try:
            resolve_member(plant, None, args.member)
        except ValueError as exc:
            raise InputError("--member", "", str(exc)) from None
    if dx0 is not None and plant.alpha <= 1 and np.any(dx0 != 0):
        raise InputError("--dx0", "", f"x'(0) is an initial condition only for 1 < alpha < 2 "
                         f"(alpha = {plant.alpha:g})")
    labels = None  # n_c = k, or the file names when two controllers have the same order
    if len({c.order for c in ctrls}) < len(ctrls):
        labels = [printable(Path(path).stem) for path in args.controllers]
    if args.labels is not None:  # control characters shown escaped, never sent raw
        labels = [printable(s.strip())[:MAX_LABEL] for s in args.labels.split(",")]
        if len(labels) != len(ctrls):
            raise InputError("--labels", "", f"{len(labels)} labels for {len(ctrls)} controllers")
    try:
        res = plot_response(plant, ctrls, member=args.member, labels=labels,
                            t_final=args.t_final, steps=args.steps, x0=x0, dx0=dx0,
                            states=args.states, samples=args.samples, seed=args.seed)
    except ValueError as exc:
        raise InputError(args.plant, "", str(exc)) from None
    for path, member in zip(args.controllers, res.members, strict=True):
        print(f"  {show(path)}: {show(member)}")
    _save(res.axes[0], args)
    return 0


def _omega_range(text: str | None, points: int) -> np.ndarray | None:
    if text is None:
        return None
    lo, hi = frequency_band(text, "--omega")
    decades = math.log10(hi / lo)
    return np.logspace(math.log10(lo), math.log10(hi), max(int(decades * points) + 1, 2))


def run_bode(args) -> int:
    from ..plotting import plot_bode

    _check_common(args)
    if args.points < 2:
        raise InputError("--points", "", f"must be >= 2, got {args.points}")
    if args.vertex_limit < 1:
        raise InputError("--vertex-limit", "", f"must be >= 1, got {args.vertex_limit}")
    omega = _omega_range(args.omega, args.points)
    plant = load_plant(args.plant)
    ctrl = load_controller(args.controller, plant) if args.controller else None
    _check_magnitude(plant, [ctrl], args.plant, [args.controller])
    loop = args.loop or ("open" if ctrl is not None else "plant")
    if loop != "plant" and ctrl is None:
        raise InputError("--loop", "", f"loop {loop!r} needs a controller file")
    spec = None if args.members == "none" else args.members
    if spec is not None:
        kind, _, arg = spec.partition(":")
        if not ((kind == "vertices" and not arg) or (kind == "samples" and arg.isdigit()
                                                      and int(arg) > 0)):
            raise InputError("--members", "", f"expected vertices, samples:N or none, got "
                             f"{spec!r}")
        if kind == "vertices" and plant.vertex_count > args.vertex_limit:
            raise InputError("--members", "", f"the box has {plant.vertex_count} vertices, more "
                             f"than --vertex-limit {args.vertex_limit}; use samples:N")
    if omega is None:
        from ..frequency import default_omega

        omega = default_omega(plant, ctrl, points_per_decade=args.points)
    if args.title is None:
        what = {"open": "open loop L = -G K", "plant": "plant G", "controller": "controller K",
                "closed": "closed loop (I - G K)^-1 G", "sensitivity": "sensitivity",
                "complementary": "complementary sensitivity"}[loop]
        order = f", n_c = {ctrl.order}" if ctrl is not None else ""
        args.title = f"{plant.name}: {what}{order}, alpha = {plant.alpha:g}"
    try:
        res = plot_bode(plant, ctrl, spec, loop=loop, omega=omega, seed=args.seed,
                        vertex_limit=args.vertex_limit)
    except ValueError as exc:
        raise InputError(args.plant, "", str(exc)) from None
    print(f"  {loop} loop at {omega.size} frequencies, {omega[0]:.3g} to {omega[-1]:.3g} rad "
          f"per time unit; nominal" + (f" and {res.members} members ({spec})" if res.members
                                      else ""))
    fm = res.margins
    if fm is not None:
        nom = fm.nominal
        print(f"  nominal: {_margin_text(nom)}, min |1 + L| = {nom.stability_margin:.4g}")
        if len(fm.members) > 1:
            wg, wp, ws = fm.worst_gain_margin, fm.worst_phase_margin, fm.worst_stability_margin
            print(f"  worst over {len(fm.members) - 1} members ({fm.unstable} with an unstable "
                  "closed loop, left out):")
            if wg is not None:
                gm = f"gain margin {wg.gain_margin_db:.3f} dB" if np.isfinite(
                    wg.gain_margin) else "gain margin: none (no phase crossover)"
                pm = f"phase margin {wp.phase_margin:.2f} deg" if np.isfinite(
                    wp.phase_margin) else "phase margin: none (no gain crossover)"
                print(f"    {gm} ({wg.member}), {pm} ({wp.member}), min |1 + L| "
                      f"{ws.stability_margin:.4g} ({ws.member})")
    _save(res.axes[0], args)
    return 0


# --- folmi plot sweep: the robustness map, its cost bounded before drawing -----------------

def _count_rows(path: str) -> None:
    """InputError if the results file has more than MAP_MAX_ROWS rows (a CSV's lines are
    counted before they are parsed; the reader takes regular files of at most 16 MB)."""
    from ..io import read_limited

    if Path(path).suffix.lower() != ".csv" or not Path(path).is_file():
        return  # parquet, or no file: read_results says what is wrong
    rows = read_limited(path).count(b"\n") - 1
    if rows > MAP_MAX_ROWS:
        raise InputError(path, "", f"{rows:,} rows, more than a map reads (at most "
                         f"{MAP_MAX_ROWS:,})")


def map_cells(df, x: str, y: str, facets: list[str]) -> tuple[object, int, int, int]:
    """(the rows drawn, x values, y values, panels) of the map of ``df``: one row per cell,
    the last one of the file where a cell has several (the one drawn on top, as the
    sweep's printed map shows)."""
    col = {"plant": "plant_name"}
    keys = [col.get(a, a) for a in (x, y, *facets)]
    drawn = df.drop_duplicates(subset=keys, keep="last")
    xs, ys = drawn[keys[0]].nunique(dropna=False), drawn[keys[1]].nunique(dropna=False)
    panels = len(drawn.drop_duplicates(subset=keys[2:])) if keys[2:] else 1
    return drawn, xs, ys, panels


def check_map_size(src: str, x: str, y: str, xs: int, ys: int, panels: int) -> None:
    """InputError naming ``src`` if the map would have more than MAP_MAX_VALUES values on an
    axis or more than MAP_MAX_CELLS cells."""
    for axis, count in ((x, xs), (y, ys)):
        if count > MAP_MAX_VALUES:
            raise InputError(src, "", f"{count:,} values of {axis}, more than a map shows "
                             f"(at most {MAP_MAX_VALUES} on an axis): plot a part of the "
                             "results, or choose other axes with --x and --y")
    cells = xs * ys * panels
    if cells > MAP_MAX_CELLS:
        raise InputError(src, "", f"the map would have {cells:,} cells ({xs} {x} × {ys} {y} × "
                         f"{panels} panels), more than it draws (at most {MAP_MAX_CELLS:,}): "
                         "plot a part of the results")


def run_sweep_map(args) -> int:
    """``folmi plot sweep``: :func:`folmi.cli.sweep.run_plot` with its cost bounded (rows,
    cells and values per axis checked before anything is drawn; repeated cells drawn once)."""
    from ..plotting import save_figure
    from ..sweep import check_out, choose_axes, plot_sweep, read_results, require_dask
    from .sweep import FIGURE_TYPES

    path = check_out(args.output, "--output", FIGURE_TYPES)
    check_outputs([(args.output, "--output")], inputs=[args.results])
    if args.x is not None and args.x == args.y:
        raise InputError("--y", "", f"must differ from --x ({args.x})")
    require_dask()
    _count_rows(args.results)
    df = read_results(args.results)
    if len(df) == 0:
        raise InputError(args.results, "", "no rows to plot")
    x, y, facets = choose_axes(df, args.x, args.y)
    drawn, xs, ys, panels = map_cells(df, x, y, facets)
    check_map_size(args.results, x, y, xs, ys, panels)
    try:
        fig = plot_sweep(drawn.reset_index(drop=True), x, y, title=args.title)
    except ValueError as exc:  # no panel at all (order on an axis and nothing else varies)
        if facets or "group keys" not in str(exc):
            raise
        axis = "--x" if x == "order" else "--y"
        raise InputError(axis, "", f"{x if axis == '--x' else y}: the map needs one more "
                         "input that varies besides x and y (its panels); leave out --x "
                         "and --y, or choose other axes") from None
    try:
        save_figure(fig, path, dpi=args.dpi)  # the one atomic writer
    except ValueError as exc:  # a figure too large for its pixels
        raise InputError("--dpi", "", str(exc)) from None
    shown = sum(ax.get_visible() for ax in fig.axes)
    repeated = len(df) - len(drawn)
    note = f" ({repeated:,} repeated cells: the last row of each drawn)" if repeated else ""
    print(f"folmi plot sweep: {len(df)} rows{note}; x {x}, y {y}, {shown} "
          f"panel{'s' * (shown != 1)} ({', '.join(facets)}); wrote {show(args.output)}")
    return 0
