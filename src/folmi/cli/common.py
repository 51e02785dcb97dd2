"""Options and printing shared by the subcommands."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..defaults import SAMPLES as DEFAULT_SAMPLES
from ..defaults import SOLVER
from ..defaults import VERTEX_LIMIT as DEFAULT_VERTEX_LIMIT
from ..io import InputError, write_json_atomic
from ..lmi import check_solver
from ..models import IntervalPlant

# exit codes of analyze / verify / design (the library knows nothing of them)
EXIT_CODES = {"certified": 0, "violated": 1, "inconclusive": 3}
EXIT_USAGE, EXIT_NO_CONTROLLER = 2, 4


def verdict_exit_code(verdict) -> int:
    """0 certified, 1 violated, 3 inconclusive."""
    return EXIT_CODES[str(verdict)]


def design_exit_code(result) -> int:
    """:func:`verdict_exit_code` of the verification, or 4 when no controller was produced."""
    if result.controller is None or result.verification is None:
        return EXIT_NO_CONTROLLER
    return verdict_exit_code(result.verification.verdict)


def add_verify_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", metavar="OUT", help="write the machine-readable result to OUT")
    p.add_argument("--seed", type=int, default=0, help="seed of the random members (default 0)")
    p.add_argument("--samples", type=int, default=DEFAULT_SAMPLES,
                   help=f"random interior members checked (default {DEFAULT_SAMPLES})")
    p.add_argument("--vertex-limit", type=int, default=DEFAULT_VERTEX_LIMIT,
                   help=f"enumerate vertices up to this many (default {DEFAULT_VERTEX_LIMIT})")
    p.add_argument("--solver", default=SOLVER, help=f"CVXPY solver (default {SOLVER})")
    p.add_argument("--quiet", action="store_true", help="no progress output on stderr")


def check_verify_options(args: argparse.Namespace) -> None:
    if args.samples < 0:
        raise InputError("--samples", "", f"must be >= 0, got {args.samples}")
    if args.seed < 0:
        raise InputError("--seed", "", f"must be >= 0, got {args.seed}")
    if args.vertex_limit < 1:
        raise InputError("--vertex-limit", "", f"must be >= 1, got {args.vertex_limit}")
    try:
        args.solver = check_solver(args.solver)
    except ValueError as exc:
        raise InputError("--solver", "", str(exc)) from None
    check_output(args.json, "--json")


def check_output(path: str | None, option: str) -> None:
    """Fail early (exit 2, nothing written) if an output file cannot be created."""
    if path is None:
        return
    parent = Path(path).parent
    if not parent.is_dir():
        raise InputError(option, "", f"folder {str(parent)!r} does not exist")
    if Path(path).is_dir():
        raise InputError(option, "", f"{path!r} is a folder")


def plant_json(plant: IntervalPlant) -> dict:
    return plant.summary()


def result_json(plant: IntervalPlant, **parts) -> dict:
    from .. import __version__

    out = {"folmi_version": __version__, "plant": plant_json(plant)}
    out.update({k: v for k, v in parts.items() if v is not None})
    return out


def write_json(path: str | None, obj: dict) -> None:
    if path:
        write_json_atomic(path, obj)


def fmt(x: float | None, spec: str = ".4f") -> str:
    return "n/a" if x is None else format(x, spec)


def format_matrix(M: np.ndarray, spec: str = ".4g") -> str:
    """A matrix in one line per row, e.g. '[-5.55]'; '-' for an empty matrix."""
    M = np.atleast_2d(M)
    if M.size == 0:
        return "-"
    rows = ["[" + "  ".join(format(float(x), spec) for x in row) + "]" for row in M]
    return "; ".join(rows)


def describe_plant(plant: IntervalPlant) -> str:
    k = plant.uncertain_entries
    return (f"plant: {plant.name}: n={plant.n}, l={plant.l}, m={plant.m}, alpha={plant.alpha:g}, "
            f"{k} uncertain entries, 2^{k} = {2**k} vertices")


def print_verification(v) -> None:
    print(f"  {'':<14}{'margin (rad)':>14}{'members':>10}")
    print(f"  {'nominal':<14}{fmt(v.nominal_margin):>14}{1:>10}")
    if v.vertices_checked:
        print(f"  {'worst vertex':<14}{fmt(v.worst_vertex_margin):>14}{v.vertices_checked:>10}")
    else:
        print(f"  {'worst vertex':<14}{'n/a':>14}{0:>10}  (2^k = {v.vertex_count} vertices: "
              "too many to enumerate, see --vertex-limit)")
    if v.samples_checked:
        print(f"  {'worst sample':<14}{fmt(v.worst_sample_margin):>14}{v.samples_checked:>10}"
              f"  (seed {v.seed})")
    c = v.certificate
    if c.kind == "none":
        print(f"  certificate: none ({c.note})")
    else:
        check = (f"rigorous: every rounding error bounded, shift <= {c.bound:.1e}"
                 if c.rigorous else "re-checked with numpy")
        print(f"  certificate: {c.kind}, {'holds' if c.holds else 'does not hold'}: "
              f"max eig {fmt(c.max_eig, '.3e')}, min eig P {fmt(c.min_eig_P, '.3e')} "
              f"({check}; {c.active_vertices} active vertices, {c.iterations} solves, "
              f"solver {c.solver}, {c.seconds:.2f} s)")
        if not c.holds and c.note:
            print(f"    {c.note}")
    if v.counterexample:
        ce = v.counterexample
        eig = ", ".join(f"{re:.4g}{im:+.4g}j" for re, im in ce["eigenvalues"])
        proof = {"unstable": "proved unstable", "boundary": "an eigenvalue exactly on the "
                 "stability boundary"}.get(ce.get("exact"), "")
        print(f"  counterexample ({ce['member']}): margin {ce['margin']:.4f} rad, "
              f"eigenvalues {eig}" + (f" ({proof} in exact arithmetic)" if proof else ""))
        print(f"    A = {format_matrix(np.array(ce['A']))}")
        print(f"    B = {format_matrix(np.array(ce['B']))}")
    if v.marginal and not v.counterexample:
        mm = v.marginal
        print(f"  marginal member ({mm['member']}): an eigenvalue that rigorous enclosures "
              "cannot separate from the stability boundary")
    if v.reason:
        print(f"  reason: {v.reason}")
    print(f"  verdict: {v.verdict.upper()}")
