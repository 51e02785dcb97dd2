"""``folmi reproduce OUTDIR``: regenerate the paper's numerical section (Section 4)."""

from __future__ import annotations

import argparse
import os
import stat
import sys
from pathlib import Path

from ..defaults import FIGURE_SAMPLES, MAX_DPI, MAX_STEPS, SOLVER
from ..io import InputError, load_plant
from .common import (
    add_member_options,
    check_output,
    check_verify_budget,
    dpi_float,
    figure_samples_int,
    show,
    steps_int,
)
from .design import AUTO_RUNS

DEFAULT_STEPS = 1000
DEFAULT_DPI = 150.0
ORDERS = (0, 1, 2, 3)  # the paper's controller orders
OUTPUTS = ("report.md", "report.html", "results.json")  # besides figures/ and json/


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="regenerate the paper's Section 4: report, figures, JSON")
    p.add_argument("outdir", help="output folder (created if missing)")
    p.add_argument("--examples", metavar="DIR", default=None,
                   help="folder with paper-example-{1,2}.toml and paper-table-{1,2}-nc{0..3}.toml "
                        "(default: the examples/ folder of this folmi checkout)")
    add_member_options(p, "per verification")
    p.add_argument("--solver", default=SOLVER, help=f"CVXPY solver (default {SOLVER})")
    p.add_argument("--figure-samples", type=figure_samples_int, default=FIGURE_SAMPLES,
                   help="random members in the eigenvalue figures, besides the vertices "
                        f"(default {FIGURE_SAMPLES})")
    p.add_argument("--steps", type=steps_int, default=DEFAULT_STEPS,
                   help=f"time steps of the responses (default {DEFAULT_STEPS}, at most "
                        f"{MAX_STEPS:,})")
    p.add_argument("--dpi", type=dpi_float, default=DEFAULT_DPI,
                   help=f"resolution of the PNGs (default {DEFAULT_DPI:g}, at most {MAX_DPI:g})")
    p.add_argument("--best-method", default="auto",
                   help="method of the 'best found' section (default auto; 'none' skips it)")
    p.add_argument("--example", type=int, action="append", choices=[1, 2],
                   help="only this example (repeatable; default both)")
    p.add_argument("--jobs", type=int, choices=[1, 2], default=None,
                   help="2: draw the figures in a second process while the designs run; 1: "
                        "one process (default 2 on a machine with 2 or more cores)")
    p.add_argument("--quiet", action="store_true", help="no progress output on stderr")
    p.set_defaults(func=run)


def default_jobs() -> int:
    """2 when this process may use two or more cores, else 1."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
        (os.cpu_count() or 1)
    return 2 if cores >= 2 else 1


def _check_solver(solver: str) -> str:
    import cvxpy

    name = solver.upper()
    installed = cvxpy.installed_solvers()
    if name not in installed:
        raise InputError("--solver", "", f"{solver!r} is not installed; installed: "
                         f"{', '.join(installed)}")
    return name


def check_outdir(outdir: str) -> None:
    """OUTDIR is a folder, or can be made; what the run replaces in it is a regular file."""
    out = Path(outdir)
    if not outdir:
        raise InputError("outdir", "", "empty folder name")
    if not out.exists():
        if not out.parent.is_dir():
            raise InputError(outdir, "", f"parent folder {str(out.parent)!r} does not exist")
        check_output(outdir, "outdir")  # the parent takes a new entry
        return
    if not out.is_dir():
        raise InputError(outdir, "", "exists and is not a folder")
    if not os.access(out, os.W_OK | os.X_OK):
        raise InputError(outdir, "", "folder is not writable")
    for name in OUTPUTS:
        check_output(str(out / name), "outdir")
    for sub in ("figures", "json"):
        d = out / sub
        if os.path.lexists(d) and (d.is_symlink() or not d.is_dir()):
            raise InputError(str(d), "", "exists and is not a folder")
        if d.is_dir():
            check_output(str(d / "x.json"), "outdir")  # the folder takes new files
            for entry in os.scandir(d):
                mode = entry.stat(follow_symlinks=False).st_mode
                if not stat.S_ISREG(mode):
                    raise InputError(entry.path, "", "is not a regular file; the run would "
                                     "replace it (remove it first)")


def run(args: argparse.Namespace) -> int:
    from ..report import default_examples_dir, paper_files, registered_methods, reproduce

    solver = _check_solver(args.solver)
    best = None if args.best_method.lower() == "none" else args.best_method
    if best is not None and best not in registered_methods():
        raise InputError("--best-method", "", f"unknown method {best!r}; available: "
                         f"{', '.join(registered_methods())}, none")
    examples = Path(args.examples) if args.examples is not None else default_examples_dir()
    if not examples.is_dir():
        raise InputError(str(examples), "", "examples folder not found" + (
            "" if args.examples is not None else " (give one with --examples DIR)"))
    files = paper_files(examples, args.example)
    for path, what in files:
        if not path.is_file():
            raise InputError(str(path), "", f"file not found ({what})")
    check_outdir(args.outdir)
    out = Path(args.outdir)
    runs = 2 + (AUTO_RUNS if best == "auto" else 1 if best else 0)  # table, paper, best
    for path, what in files:
        if what.startswith("the plant"):
            check_verify_budget(load_plant(path), ORDERS, args.samples, args.vertex_limit, runs)

    def progress(msg: str) -> None:
        print(f"folmi reproduce: {show(msg)}", file=sys.stderr, flush=True)

    res = reproduce(out, examples_dir=examples, samples=args.samples, seed=args.seed,
                    solver=solver, vertex_limit=args.vertex_limit,
                    figure_samples=args.figure_samples, steps=args.steps, dpi=args.dpi,
                    best=best, examples=args.example, progress=None if args.quiet else progress,
                    jobs=args.jobs or default_jobs())
    print(f"folmi reproduce: wrote {len(res.files)} files to {show(out)} in {res.seconds:.1f} s")
    for key, verdict in res.verdicts.items():
        print(f"  {key:<16} {verdict}")
    print(f"  report: {show(out / 'report.md')} and {show(out / 'report.html')}")
    return 0
