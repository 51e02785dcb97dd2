"""``folmi reproduce OUTDIR``: regenerate the paper's numerical section (Section 4)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ..defaults import FIGURE_SAMPLES, SAMPLES, SEED, SOLVER, VERTEX_LIMIT
from ..io import InputError

DEFAULT_STEPS = 1000
DEFAULT_DPI = 150.0


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="regenerate the paper's Section 4: report, figures, JSON")
    p.add_argument("outdir", help="output folder (created if missing)")
    p.add_argument("--examples", metavar="DIR", default=None,
                   help="folder with paper-example-{1,2}.toml and paper-table-{1,2}-nc{0..3}.toml "
                        "(default: the examples/ folder of this folmi checkout)")
    p.add_argument("--samples", type=int, default=SAMPLES,
                   help=f"random interior members per verification (default {SAMPLES})")
    p.add_argument("--seed", type=int, default=SEED,
                   help=f"seed of the random members (default {SEED})")
    p.add_argument("--vertex-limit", type=int, default=VERTEX_LIMIT,
                   help=f"enumerate vertices up to this many (default {VERTEX_LIMIT})")
    p.add_argument("--solver", default=SOLVER, help=f"CVXPY solver (default {SOLVER})")
    p.add_argument("--figure-samples", type=int, default=FIGURE_SAMPLES,
                   help="random members in the eigenvalue figures, besides the vertices "
                        f"(default {FIGURE_SAMPLES})")
    p.add_argument("--steps", type=int, default=DEFAULT_STEPS,
                   help=f"time steps of the responses (default {DEFAULT_STEPS})")
    p.add_argument("--dpi", type=float, default=DEFAULT_DPI,
                   help=f"resolution of the PNGs (default {DEFAULT_DPI:g})")
    p.add_argument("--best-method", default="auto",
                   help="method of the 'best found' section (default auto; 'none' skips it)")
    p.add_argument("--example", type=int, action="append", choices=[1, 2],
                   help="only this example (repeatable; default both)")
    p.add_argument("--quiet", action="store_true", help="no progress output on stderr")
    p.set_defaults(func=run)


def _check_solver(solver: str) -> str:
    import cvxpy

    name = solver.upper()
    installed = cvxpy.installed_solvers()
    if name not in installed:
        raise InputError("--solver", "", f"{solver!r} is not installed; installed: "
                         f"{', '.join(installed)}")
    return name


def run(args: argparse.Namespace) -> int:
    from ..report import default_examples_dir, paper_files, registered_methods, reproduce

    for name in ("samples", "figure_samples"):
        if getattr(args, name) < 0:
            raise InputError(f"--{name.replace('_', '-')}", "", f"must be >= 0, got "
                             f"{getattr(args, name)}")
    if args.vertex_limit < 1:
        raise InputError("--vertex-limit", "", f"must be >= 1, got {args.vertex_limit}")
    if args.steps < 1:
        raise InputError("--steps", "", f"must be >= 1, got {args.steps}")
    if not math.isfinite(args.dpi) or args.dpi <= 0:
        raise InputError("--dpi", "", f"must be > 0, got {args.dpi}")
    solver = _check_solver(args.solver)
    best = None if args.best_method.lower() == "none" else args.best_method
    if best is not None and best not in registered_methods():
        raise InputError("--best-method", "", f"unknown method {best!r}; available: "
                         f"{', '.join(registered_methods())}, none")
    examples = Path(args.examples) if args.examples is not None else default_examples_dir()
    if not examples.is_dir():
        raise InputError(str(examples), "", "examples folder not found" + (
            "" if args.examples is not None else " (give one with --examples DIR)"))
    for path, what in paper_files(examples, args.example):
        if not path.is_file():
            raise InputError(str(path), "", f"file not found ({what})")
    out = Path(args.outdir)
    if out.exists() and not out.is_dir():
        raise InputError(args.outdir, "", "exists and is not a folder")
    if not out.exists() and not out.parent.is_dir():
        raise InputError(args.outdir, "", f"parent folder {str(out.parent)!r} does not exist")

    def progress(msg: str) -> None:
        print(f"folmi reproduce: {msg}", file=sys.stderr, flush=True)

    res = reproduce(out, examples_dir=examples, samples=args.samples, seed=args.seed,
                    solver=solver, vertex_limit=args.vertex_limit,
                    figure_samples=args.figure_samples, steps=args.steps, dpi=args.dpi,
                    best=best, examples=args.example, progress=None if args.quiet else progress)
    print(f"folmi reproduce: wrote {len(res.files)} files to {out} in {res.seconds:.1f} s")
    for key, verdict in res.verdicts.items():
        print(f"  {key:<16} {verdict}")
    print(f"  report: {out / 'report.md'} and {out / 'report.html'}")
    return 0
