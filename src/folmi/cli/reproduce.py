"""``folmi reproduce OUTDIR``: regenerate the paper's numerical section (Section 4)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

from ..io import InputError
from ..stability import DEFAULT_SAMPLES, DEFAULT_VERTEX_LIMIT, check_solver


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="regenerate the paper's Section 4: report, figures, JSON")
    p.add_argument("outdir", help="output folder (created if missing)")
    p.add_argument("--samples", type=int, default=DEFAULT_SAMPLES,
                   help=f"random interior members per verification (default {DEFAULT_SAMPLES})")
    p.add_argument("--seed", type=int, default=0, help="seed of the random members (default 0)")
    p.add_argument("--vertex-limit", type=int, default=DEFAULT_VERTEX_LIMIT,
                   help=f"enumerate vertices up to this many (default {DEFAULT_VERTEX_LIMIT})")
    p.add_argument("--solver", default="CLARABEL", help="CVXPY solver (default CLARABEL)")
    p.add_argument("--figure-samples", type=int, default=200,
                   help="random members in the eigenvalue figures, besides the vertices "
                        "(default 200)")
    p.add_argument("--steps", type=int, default=1000, help="time steps of the responses "
                                                           "(default 1000)")
    p.add_argument("--dpi", type=float, default=110, help="resolution of the PNGs (default 110)")
    p.add_argument("--best-method", default="auto",
                   help="method of the 'best certified' section (default auto; 'none' skips)")
    p.add_argument("--example", type=int, action="append", choices=[1, 2],
                   help="only this example (repeatable; default both)")
    p.add_argument("--quiet", action="store_true", help="no progress output on stderr")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..report import reproduce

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
    try:
        solver = check_solver(args.solver)
    except ValueError as exc:
        raise InputError("--solver", "", str(exc)) from None
    out = Path(args.outdir)
    if out.exists() and not out.is_dir():
        raise InputError(args.outdir, "", "exists and is not a folder")
    if not out.exists() and not out.parent.is_dir():
        raise InputError(args.outdir, "", f"parent folder {str(out.parent)!r} does not exist")
    best = None if args.best_method.lower() == "none" else args.best_method

    def progress(msg: str) -> None:
        print(f"folmi reproduce: {msg}", file=sys.stderr, flush=True)

    res = reproduce(out, samples=args.samples, seed=args.seed, solver=solver,
                    vertex_limit=args.vertex_limit, figure_samples=args.figure_samples,
                    steps=args.steps, dpi=args.dpi, best=best, examples=args.example,
                    progress=None if args.quiet else progress)
    print(f"folmi reproduce: wrote {len(res.files)} files to {out} in {res.seconds:.1f} s")
    for key, verdict in res.verdicts.items():
        print(f"  {key:<16} {verdict}")
    print(f"  report: {out / 'report.md'} and {out / 'report.html'}")
    return 0
