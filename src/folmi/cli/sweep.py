"""``folmi sweep PLANT...``: grids of designs or verifications on Dask; ``folmi plot sweep``.

Only argument handling and printing: the grid, the tasks, Dask and the files are in
:mod:`folmi.sweep`.  dask, pandas and matplotlib are imported when a command runs.
"""

from __future__ import annotations

import math
import signal
import threading
from collections import Counter

from ..io import InputError, write_json_atomic
from ..sweep import AXES, ERROR_EXIT, TASKS, check_out, require_dask
from .common import add_member_options, check_outputs, dpi_float, int_option, show

FIGURE_TYPES = (".png", ".svg", ".pdf")
LETTERS = {"certified": "C", "violated": "V", "inconclusive": "I", "none": "-", "error": "E"}


def register(sub) -> None:
    p = sub.add_parser("sweep", help="run a grid of designs or verifications on Dask "
                                     "(plants × orders × uncertainty scalings × α × methods)")
    p.add_argument("plants", nargs="+", metavar="PLANT", help="plant files (.toml or .json)")
    p.add_argument("--orders", help="controller orders, e.g. 0-2 or 0,2 (default 0-1; "
                                    "design only)")
    p.add_argument("--scale", default="0.5,1,1.5",
                   help="uncertainty scalings ρ: the box A0 ± ρΔA, B0 ± ρΔB; START:STOP:COUNT "
                        "gives COUNT evenly spaced values, or a number, or a comma-separated "
                        "list (default 0.5,1,1.5)")
    p.add_argument("--alpha", help="fractional orders α, same syntax (default: each plant's)")
    p.add_argument("--methods", help="synthesis methods, comma-separated (default auto; "
                                     "design only)")
    p.add_argument("--task", choices=TASKS, default="design",
                   help="design (design, then verify; default), verify or margin (these two "
                        "need --controller)")
    p.add_argument("--controller", metavar="FILE", help="controller file (verify, margin)")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="results, .csv or .parquet, written as tasks complete")
    p.add_argument("--resume", action="store_true",
                   help="keep the rows already in --out (same inputs) and run only the others")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler, tcp://HOST:PORT (default: a local cluster)")
    p.add_argument("--workers", type=int_option(1, 1024),
                   help="worker processes of the local cluster (default: one per core)")
    add_member_options(p, "checked per task")
    p.add_argument("--json", metavar="OUT", help="write a summary of the run to OUT (.json)")
    p.add_argument("--quiet", action="store_true", help="no progress output on stderr")
    p.set_defaults(func=run)


def _values(values) -> str:
    return ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in values)


def describe_grid(tasks) -> str:
    """'2 plants × 2 orders × 5 scalings × 1 α × 1 method = 20 tasks'."""
    def count(attr: str) -> int:
        return len({getattr(t, attr) if attr != "plant" else (t.source, t.plant.name)
                    for t in tasks})

    def n(k: int, word: str, plural: str | None = None) -> str:
        return f"{k} {word if k == 1 else (plural or word + 's')}"

    alphas = max(Counter(t.plant.name for t in {(t.source, t.plant.name, t.alpha): t
                                                 for t in tasks}.values()).values())
    parts = [n(count("plant"), "plant"), n(count("order"), "order"),
             n(count("scale"), "scaling"), f"{alphas} α"]
    if tasks[0].task == "design":
        parts.append(n(count("method"), "method"))
    return " × ".join(parts) + f" = {n(len(tasks), 'task')}"


def print_map(df) -> None:
    """Per plant (and α, method): verdict letter and worst margin, orders × scalings."""
    scales = sorted(set(df["scale"]))
    if len(scales) > 12 or df.empty:
        return
    print(f"  {'':<11}" + "".join(f"ρ = {s:<8g}" for s in scales).rstrip())
    for (name, alpha, method), g in df.groupby(["plant_name", "alpha", "method"], sort=False):
        print(f"  {show(name)}, α = {alpha:g}" + (f", method {show(method)}" if method else ""))
        for order, h in g.groupby("order", sort=True):
            cells = []
            for s in scales:
                r = h[h["scale"] == s]
                if r.empty:
                    cells.append("")
                    continue
                r = r.iloc[-1]
                m = r["margin_lower"] if r["task"] == "margin" else r["worst_margin"]
                cell = LETTERS.get(r["verdict"], "?")
                cells.append(cell + ("" if math.isnan(m) else f" {m:+.3f}"))
            print(f"    n_c = {order:<3}" + "".join(f"{c:<12}" for c in cells).rstrip())
    print("  C certified, V violated, I inconclusive, - no controller, E error; "
          "number: worst margin (rad)")


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run(args) -> int:
    from ..sweep import execute, prepare

    require_dask()
    if args.task != "design":
        for opt, value in (("--orders", args.orders), ("--methods", args.methods)):
            if value is not None:
                raise InputError(opt, "", f"does not apply to --task {args.task} (the "
                                 "controller gives the order)")
    if args.scheduler and args.workers is not None:
        raise InputError("--workers", "", "only for the local cluster (the scheduler's "
                         "workers are used with --scheduler)")
    if args.json:
        check_out(args.json, "--json", (".json",))
    check_outputs([(args.out, "--out"), (args.json, "--json")],
                  inputs=[*args.plants, args.controller])
    plan = prepare(args.plants, args.orders or "0-1", args.scale, args.alpha,
                   args.methods or "auto", args.task, args.controller, args.out, args.resume,
                   samples=args.samples, seed=args.seed, vertex_limit=args.vertex_limit,
                   scheduler=args.scheduler, workers=args.workers, progress=not args.quiet)
    tasks = plan.tasks
    alphas = "each plant's own" if args.alpha is None else \
        _values(sorted({t.alpha for t in tasks}))
    last = (f"methods {', '.join(dict.fromkeys(t.method for t in tasks))}"
            if args.task == "design" else f"controller {args.controller}")
    print(f"folmi sweep: task {args.task}, {describe_grid(tasks)}")
    print(f"  orders {_values(sorted({t.order for t in tasks}))}; scalings "
          f"{_values(sorted({t.scale for t in tasks}))}; α {alphas}; {last}")
    if plan.done:
        print(f"  --resume: {len(plan.done)} rows already in {show(args.out)}, "
              f"{len(plan.todo)} to run")
    previous = signal.getsignal(signal.SIGTERM)
    if threading.current_thread() is threading.main_thread():  # e.g. a batch system's stop
        signal.signal(signal.SIGTERM, _interrupt)
    try:
        df = execute(plan)  # an interrupt keeps the finished rows in --out (exit 130)
    finally:
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, previous)
    facts = df.attrs["sweep"]
    if facts["ran"]:
        where = (f"a local cluster of {facts['workers']} worker processes"
                 if facts["cluster"] == "local" else
                 f"scheduler {facts['scheduler']} ({facts['workers']} workers)")
        print(f"  ran {facts['ran']} tasks on {where}")
    print_map(df)
    counts = Counter(df["verdict"])
    print("  verdicts: " + ", ".join(f"{v} {counts[v]}" for v in
                                     sorted(counts, key=lambda v: -counts[v])))
    for _, r in df[df["verdict"] == "error"].head(3).iterrows():
        print(f"  error ({show(r['plant_name'])}, n_c = {r['order']}, ρ = {r['scale']:g}): "
              f"{show(r['error'])}")
    print(f"  wrote {show(args.out)}: {len(df)} rows ({facts['ran']} run, {facts['kept']} kept) in "
          f"{facts['seconds']:.1f} s")
    if args.json:
        from .. import __version__

        write_json_atomic(args.json, {
            "folmi_version": __version__, "task": args.task, "out": args.out,
            "plants": list(dict.fromkeys(t.source for t in tasks)),
            "orders": sorted({t.order for t in tasks}),
            "scale": sorted({t.scale for t in tasks}),
            "alpha": sorted({t.alpha for t in tasks}),
            "methods": [m for m in dict.fromkeys(t.method for t in tasks) if m],
            "samples": args.samples, "seed": args.seed, "vertex_limit": args.vertex_limit,
            "verdicts": dict(counts), **facts,
        })
    return ERROR_EXIT if facts["errors"] else 0


# --- folmi plot sweep -------------------------------------------------------------------------

def register_plot(what) -> None:
    from .plot import detached

    """Add ``folmi plot sweep`` to the subcommands of ``folmi plot``."""
    s = what.add_parser("sweep", help="robustness map of a sweep: verdict and margin over two "
                                      "swept inputs, one panel per order")
    s.add_argument("results", help="results of folmi sweep (.csv or .parquet)")
    s.add_argument("-o", "--output", required=True, metavar="FILE",
                   help="figure file; .png, .svg or .pdf")
    s.add_argument("--x", choices=AXES, help="input on the x axis (default: the first that "
                                             "varies of scale, alpha, plant, method)")
    s.add_argument("--y", choices=AXES, help="input on the y axis (default: the next one)")
    s.add_argument("--title", help="figure title")
    s.add_argument("--dpi", type=dpi_float, default=150,
                   help="resolution of PNG files (default 150)")
    s.set_defaults(func=detached(run_plot))


def run_plot(args) -> int:
    from ..plotting import save_figure
    from ..sweep import choose_axes, plot_sweep, read_results

    path = check_out(args.output, "--output", FIGURE_TYPES)
    check_outputs([(args.output, "--output")], inputs=[args.results])
    if not math.isfinite(args.dpi) or args.dpi <= 0:
        raise InputError("--dpi", "", f"must be > 0, got {args.dpi}")
    if args.x is not None and args.x == args.y:
        raise InputError("--y", "", f"must differ from --x ({args.x})")
    require_dask()
    df = read_results(args.results)
    x, y, facets = choose_axes(df, args.x, args.y)
    fig = plot_sweep(df, x, y, title=args.title)
    save_figure(fig, path, dpi=args.dpi)  # the one atomic writer
    panels = sum(ax.get_visible() for ax in fig.axes)
    print(f"folmi plot sweep: {len(df)} rows; x {x}, y {y}, {panels} "
          f"panel{'s' * (panels != 1)} ({', '.join(facets)}); wrote {show(args.output)}")
    return 0
