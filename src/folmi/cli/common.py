"""Options, checks and printing shared by the subcommands.

Every numeric option is parsed by one of the ``type=`` functions here (argparse names the
option in its one-line error); every output path is checked before computing
(:func:`check_outputs`); every text that comes from a file or the command line is printed
through :func:`show`; resource use is estimated up front (:func:`check_verify_budget`).
"""

from __future__ import annotations

import argparse
import math
import os
import stat
import sys
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from .. import defaults, validate
from ..defaults import SAMPLES as DEFAULT_SAMPLES
from ..defaults import SOLVER
from ..defaults import VERTEX_LIMIT as DEFAULT_VERTEX_LIMIT
from ..errors import printable
from ..io import InputError, json_text, output_problem, write_files_atomic
from ..lmi import check_solver
from ..models import IntervalPlant
from . import OptionValueError

# exit codes of analyze / verify / design (the library knows nothing of them)
EXIT_CODES = {"certified": 0, "violated": 1, "inconclusive": 3}
EXIT_USAGE, EXIT_NO_CONTROLLER, EXIT_SPEC_MISSED = 2, 4, 5


def show(text: object) -> str:
    """Text from a file or the command line (plant names, paths) made safe to print:
    control characters escaped, so that it cannot fake a line or move the cursor."""
    return printable(text)


def verdict_exit_code(verdict) -> int:
    """0 certified, 1 violated, 3 inconclusive."""
    return EXIT_CODES[str(verdict)]


def design_exit_code(result) -> int:
    """:func:`verdict_exit_code` of the verification, 4 when no controller was produced, 5
    when the controller is certified but a requested specification is not."""
    if result.controller is None or result.verification is None:
        return EXIT_NO_CONTROLLER
    code = verdict_exit_code(result.verification.verdict)
    if code == 0 and not result.spec_met:
        return EXIT_SPEC_MISSED
    return code


# ------------------------------------------------------------------ argparse type functions

_NAME = "value"  # the validators name the argument; argparse prefixes the option itself


def _type_error(exc: Exception) -> argparse.ArgumentTypeError:
    return OptionValueError(str(exc).removeprefix(_NAME + " "))


def _ascii(text: str) -> None:
    """Numbers are written in ASCII digits (int() and Decimal() also take '٣')."""
    if not text.isascii():
        raise argparse.ArgumentTypeError(f"expected a number in ASCII digits, got "
                                         f"{printable(text[:40])!r}")


def int_option(low: int | None = 0, high: int | None = None) -> Callable[[str], int]:
    """An argparse ``type=``: an integer in [low, high] (``1e6`` and ``10_000`` accepted)."""

    def parse(text: str) -> int:
        _ascii(text)
        try:
            value = int(text)
        except ValueError:
            try:
                x = float(text)
            except ValueError:
                x = math.nan
            if not (math.isfinite(x) and x.is_integer()):
                raise argparse.ArgumentTypeError(
                    f"expected an integer, got {printable(text[:40])!r}") from None
            value = int(x)
        try:
            return validate.integer(value, _NAME, low, high)
        except (TypeError, ValueError) as exc:
            raise _type_error(exc) from None

    parse.__name__ = "integer"
    return parse


def float_option(low: float | None = None, high: float | None = None, low_open: bool = False,
                 high_open: bool = False) -> Callable[[str], float]:
    """An argparse ``type=``: a finite real number in [low, high] (open ends on request)."""

    def parse(text: str) -> float:
        from ..exactnum import Exact, NotFinite

        _ascii(text)
        try:
            x = Exact(text)  # the decimal as written, exactly
        except NotFinite:
            raise _type_error(ValueError(f"must be finite, got {printable(text[:40])}")) \
                from None
        except (ValueError, ArithmeticError):
            raise argparse.ArgumentTypeError(
                f"expected a number, got {printable(text[:40])!r}") from None
        try:
            return validate.real(x, _NAME, low, high, low_open, high_open)
        except (TypeError, ValueError) as exc:
            raise _type_error(exc) from None

    parse.__name__ = "number"
    return parse


def spec_option(text: str) -> str:
    """An argparse ``type=`` for a member or family name (nominal, vertex:I, samples:N ...):
    ASCII only, so that a count or index is in ASCII digits (int() also takes '٣')."""
    if not text.isascii() or not text.isprintable():
        raise argparse.ArgumentTypeError(f"expected ASCII letters and digits, got "
                                         f"{printable(text[:40])!r}")
    return text


nonneg_int = int_option(0)
positive_int = int_option(1)
finite_float = float_option()
positive_float = float_option(0.0, low_open=True)
t_final_float = float_option(0.0, defaults.MAX_T_FINAL, low_open=True)
nonneg_float = float_option(0.0)
samples_int = int_option(0, defaults.MAX_SAMPLES)
seed_int = int_option(0, defaults.MAX_SEED)
vertex_limit_int = int_option(1, defaults.MAX_VERTEX_LIMIT)
steps_int = int_option(1, defaults.MAX_STEPS)
dpi_float = float_option(defaults.MIN_DPI, defaults.MAX_DPI)
figure_samples_int = int_option(0, defaults.MAX_FIGURE_SAMPLES)


def float_list(text: str, option: str, n: int | Sequence[int] | None = None,
               bound: float = defaults.MAX_ENTRY) -> np.ndarray:
    """'1,-1,0.5' -> array([1., -1., 0.5]): finite numbers with |x| <= bound, and n of them
    (or one of the counts n) when given; InputError naming ``option`` otherwise."""
    try:
        _ascii(text)
        values = np.array([float(v) for v in text.split(",")])
    except (ValueError, argparse.ArgumentTypeError):
        raise InputError(option, "", f"expected comma-separated numbers, got {text!r}") from None
    if not np.all(np.isfinite(values)) or np.any(np.abs(values) > bound):
        raise InputError(option, "", f"values must be finite with |x| <= {bound:.0e}, got "
                         f"{text!r}")
    counts = [n] if isinstance(n, int) else list(n or [])
    if counts and values.size not in counts:
        want = " or ".join(str(c) for c in counts)
        raise InputError(option, "", f"expected {want} values, got {values.size}")
    return values


def frequency_band(text: str, option: str) -> tuple[float, float]:
    """'LO,HI' -> (lo, hi): frequencies in rad per time unit with BAND_MIN <= lo < hi <=
    BAND_MAX (folmi.defaults); InputError naming ``option`` otherwise."""
    values = float_list(text, option, 2)
    lo, hi = float(values[0]), float(values[1])
    if not lo < hi:
        raise InputError(option, "", f"needs LO < HI, got {text!r}")
    if not (defaults.BAND_MIN <= lo and hi <= defaults.BAND_MAX):
        raise InputError(option, "", f"frequencies must lie in [{defaults.BAND_MIN:g}, "
                         f"{defaults.BAND_MAX:g}] rad per time unit, got {text!r}")
    return lo, hi


def add_member_options(p: argparse.ArgumentParser, per: str = "checked") -> None:
    """--samples, --seed, --vertex-limit: the members every verification examines."""
    p.add_argument("--seed", type=seed_int, default=defaults.SEED,
                   help=f"seed of the random members (default {defaults.SEED})")
    p.add_argument("--samples", type=samples_int, default=DEFAULT_SAMPLES,
                   help=f"random interior members {per} (default {DEFAULT_SAMPLES}, at most "
                        f"{defaults.MAX_SAMPLES:,})")
    p.add_argument("--vertex-limit", type=vertex_limit_int, default=DEFAULT_VERTEX_LIMIT,
                   help=f"enumerate vertices up to this many (default {DEFAULT_VERTEX_LIMIT}, "
                        "at most 2^24)")


def add_verify_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", metavar="OUT", help="write the machine-readable result to OUT")
    add_member_options(p)
    p.add_argument("--solver", default=SOLVER, help=f"CVXPY solver (default {SOLVER})")
    p.add_argument("--quiet", action="store_true", help="no progress output on stderr")


def check_verify_options(args: argparse.Namespace) -> None:
    """The options of :func:`add_verify_options` that argparse cannot check, and --json."""
    for name, low in (("samples", 0), ("seed", 0), ("vertex_limit", 1)):  # set in code
        value = getattr(args, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise InputError(f"--{name.replace('_', '-')}", "", f"must be an integer >= {low}, "
                             f"got {value!r}")
    try:
        args.solver = check_solver(args.solver)
    except ValueError as exc:
        raise InputError("--solver", "", str(exc)) from None
    check_output(args.json, "--json")


# ---------------------------------------------------------------------------- output files


def check_output(path: str | None, option: str) -> None:
    """Fail early (exit 2, nothing written) if ``path`` cannot be written (see
    :func:`folmi.io.output_problem`: a folder, a missing or read-only folder, an immutable
    file, a block device, a full disk ...)."""
    if path is None:
        return
    problem = output_problem(path)
    if problem is not None:
        raise InputError(option, "", f"{path}: {problem}")


def _same(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def check_outputs(outputs: Iterable[tuple[str | None, str]], inputs: Iterable[str] = ()) -> None:
    """:func:`check_output` on each (path, option), and no output twice or over an input."""
    outputs = [(p, o) for p, o in outputs if p is not None]
    inputs = [p for p in inputs if p is not None]
    for i, (path, option) in enumerate(outputs):
        check_output(path, option)
        for other, other_option in outputs[:i]:
            if _same(path, other) and not _is_device(path):
                raise InputError(option, "", f"{path}: is also the file of {other_option}")
        for src in inputs:
            if _same(path, src):
                raise InputError(option, "", f"{path}: is an input file; it would be "
                                 "overwritten")


def _is_device(path: str) -> bool:
    """A character device or FIFO (written in place: /dev/null, /dev/stdout, a pipe)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)


class Outputs:
    """The files one command writes, committed together at its end (all or none).

    Paths are checked when the command starts (:func:`check_outputs`); the command then
    computes, :meth:`add`s each output and :meth:`commit`s them in one
    :func:`folmi.io.write_files_atomic`, so a failing write (exit 2) leaves no output.
    """

    def __init__(self) -> None:
        self.items: list[tuple[str, bytes, str]] = []

    def add(self, path: str | None, content: str | bytes, option: str) -> None:
        if path is not None:
            data = content.encode("utf-8", "surrogateescape") if isinstance(content, str) \
                else content
            self.items.append((path, data, option))

    def add_json(self, path: str | None, obj: dict, option: str = "--json") -> None:
        if path is not None:
            self.add(path, json_text(obj), option)

    def commit(self) -> None:
        """Write every output; OSError becomes an InputError naming the failing option."""
        try:
            write_files_atomic([(path, data) for path, data, _ in self.items])
        except OSError as exc:
            failed = exc.filename
            path, option = next(((p, o) for p, _, o in self.items
                                 if os.fsdecode(os.fspath(p)) == failed),
                                (self.items[0][0], self.items[0][2]))
            raise InputError(option, "", f"{path}: cannot write ({exc.strerror or exc})"
                             ) from None
        finally:
            self.items = []


def commit_after_stdout(out: Outputs) -> None:
    """Flush what the command printed, then :meth:`Outputs.commit`: a standard output that
    fails (a full disk, a closed pipe) stops the command before any file is written."""
    sys.stdout.flush()
    out.commit()


# ------------------------------------------------------------------------ resource limits


def _memory_budget() -> float:
    try:
        physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        physical = math.inf
    return min(defaults.MEMORY_BUDGET, physical / 2)


def verify_cost(plant: IntervalPlant, order: int, samples: int, vertex_limit: int
                ) -> tuple[float, float, int]:
    """(bytes, seconds, vertices): a rough upper estimate of :func:`folmi.verify` on the
    loop of ``plant`` with a controller of order ``order`` (measured on a 2-core machine)."""
    n, l, k = plant.n, plant.l, plant.uncertain_entries
    N = n + order
    vertices = 2**k if k < 63 and 2**k <= vertex_limit else 0
    member = 8.0 * (n * n + n * l + 6 * N * N)  # A, B, the closed loop, eigenvalues, LMIs
    memory = vertices * (16.0 * k + member) + min(samples, defaults.CHUNK) * member
    memory += 32.0 * N**4  # the certificate's semidefinite program (~N^2 variables)
    eig = 3e-6 + 1.5e-8 * N**3  # seconds per member: batched eigvals and bookkeeping
    seconds = (vertices + samples) * eig + vertices * (2e-5 + 1e-7 * N**3)  # + re-checks
    seconds += _lmi_seconds(N, vertices)
    return memory, seconds, vertices


def _lmi_seconds(N: int, vertices: int) -> float:
    """The certificate's solves: cutting planes on (about 32 active) vertices, or one
    norm-bound LMI when the vertices are not enumerated."""
    return 3.5e-4 * N**4 * min(vertices, 32) / 32 if vertices else 3.5e-7 * N**5


def _size(x: float) -> str:
    return f"{x / 2**30:.1f} GB" if x >= 2**30 else f"{x / 2**20:.0f} MB"


def _duration(s: float) -> str:
    return f"{s / 3600:.1f} h" if s >= 3600 else f"{s / 60:.0f} min" if s >= 60 else f"{s:.0f} s"


def check_verify_budget(plant: IntervalPlant, orders: Sequence[int], samples: int,
                        vertex_limit: int, runs: int = 1) -> None:
    """InputError (before computing) if verifying the loops of the given controller orders,
    ``runs`` times each, needs more memory or time than the limits of folmi.defaults."""
    memory, seconds, vertices = 0.0, 0.0, 0
    for order in orders:
        m, s, v = verify_cost(plant, order, samples, vertex_limit)
        memory, seconds, vertices = max(memory, m), seconds + runs * s, max(vertices, v)
    budget = _memory_budget()
    if memory > budget:
        option = "--vertex-limit" if vertices else "--samples"
        fix = (f"lower --vertex-limit below {vertices:,} (2^{plant.uncertain_entries} "
               "vertices) to skip the enumeration" if vertices else "lower --samples")
        raise InputError(option, "", f"the verification needs about {_size(memory)} of memory "
                         f"(estimate; limit {_size(budget)}): {fix}")
    if seconds > defaults.TIME_BUDGET:
        N = plant.n + max(orders)
        if _lmi_seconds(N, vertices) * runs > defaults.TIME_BUDGET / 2:  # the loop is large
            raise InputError("plant", "", f"the closed loop has {N} states: its certificate "
                             f"would take about {_duration(seconds)} (estimate; limit "
                             f"{_duration(defaults.TIME_BUDGET)})")
        option = "--vertex-limit" if vertices * 10 > samples else "--samples"
        fix = (f"lower --vertex-limit below {vertices:,}" if option == "--vertex-limit"
               else f"lower --samples (now {samples:,})")
        raise InputError(option, "", f"the verification would take about {_duration(seconds)} "
                         f"(estimate; limit {_duration(defaults.TIME_BUDGET)}): {fix}")


def check_orders(plant: IntervalPlant, orders: Sequence[int], allow_high: bool,
                 option: str) -> None:
    """Controller orders n_c <= n, or <= HIGH_ORDER_FACTOR n with ``allow_high``."""
    n = plant.n
    cap = defaults.HIGH_ORDER_FACTOR * n if allow_high else n
    high = [o for o in orders if o > cap]
    if high:
        if allow_high:
            raise InputError(option, "", f"order {high[0]} is above {cap} = "
                             f"{defaults.HIGH_ORDER_FACTOR} n (n = {n}): the LMIs would be "
                             "too large to solve")
        raise InputError(option, "", f"order {high[0]} is above the plant's n = {n} (a "
                         "full-order controller); pass --allow-high-order to try it")


def plant_json(plant: IntervalPlant) -> dict:
    return plant.summary()


def result_json(plant: IntervalPlant, **parts) -> dict:
    from .. import __version__

    out = {"folmi_version": __version__, "plant": plant_json(plant)}
    out.update(parts)  # a part given as None is written as null: the same keys every time
    return out


def write_json(path: str | None, obj: dict, option: str = "--json") -> None:
    """One JSON output (``obj`` indented), through :class:`Outputs`."""
    out = Outputs()
    out.add_json(path, obj, option)
    out.commit()


def fmt(x: float | None, spec: str = ".4f") -> str:
    return "n/a" if x is None else format(x, spec)


def format_matrix(M: np.ndarray, spec: str = ".4g") -> str:
    """A matrix in one line per row, e.g. '[-5.55]'; '-' for an empty matrix."""
    M = np.atleast_2d(M)
    if M.size == 0:
        return "-"
    rows = ["[" + "  ".join(format(float(x), spec) for x in row) + "]" for row in M]
    return "; ".join(rows)


def format_block(name: str, M: np.ndarray, indent: str = "    ", spec: str = ".4g") -> list[str]:
    """A matrix as aligned rows: 'name = [ a  b ]' then '       [ c  d ]'; any size."""
    M = np.atleast_2d(M)
    if M.size == 0:
        return [f"{indent}{name} = -"]
    cells = [[format(float(x), spec) for x in row] for row in M]
    width = max(len(c) for row in cells for c in row)
    lead = f"{indent}{name} = "
    out = []
    for i, row in enumerate(cells):
        body = "  ".join(c.rjust(width) for c in row)
        out.append((lead if i == 0 else " " * len(lead)) + f"[ {body} ]")
    return out


def describe_plant(plant: IntervalPlant) -> str:
    k = plant.uncertain_entries
    count = f"2^{k} = {2**k}" if k <= 64 else f"2^{k}"
    return (f"plant: {show(plant.name)}: n={plant.n}, l={plant.l}, m={plant.m}, "
            f"alpha={plant.alpha:g}, {k} uncertain entries, {count} vertices")


def print_verification(v) -> None:
    if v.decay or v.stability_margin:  # D8: say which region the margins measure
        shifted = f"A_cl + {v.decay:g} I" if v.decay else "A_cl"
        sector = f"απ/2 + {v.stability_margin:g}" if v.stability_margin else "απ/2"
        print(f"  region verified: eigenvalues of {shifted} with |arg λ| > {sector}; the "
              "margins below are distances to that region (rad)")
    print(f"  {'':<14}{'margin (rad)':>14}{'members':>10}")
    print(f"  {'nominal':<14}{fmt(v.nominal_margin):>14}{1:>10}")
    if v.vertices_checked:
        print(f"  {'worst vertex':<14}{fmt(v.worst_vertex_margin):>14}{v.vertices_checked:>10}")
    else:
        count = v.vertex_count
        count = f"2^{count.bit_length() - 1}" if count.bit_length() > 64 else f"{count}"
        print(f"  {'worst vertex':<14}{'n/a':>14}{0:>10}  (2^k = {count} vertices: "
              "too many to enumerate, see --vertex-limit)")
    if v.samples_checked:
        print(f"  {'worst sample':<14}{fmt(v.worst_sample_margin):>14}{v.samples_checked:>10}"
              f"  (seed {v.seed})")
    c = v.certificate
    if c.kind == "none":
        print(f"  certificate: none ({show(c.note)})")
    elif c.kind == "mu-scaling":
        print(f"  certificate: mu-scaling, holds: {show(c.note)} (rigorous resolvent "
              f"enclosures and Rump's test; {c.iterations} scaling problems solved, "
              f"{fmt(c.seconds, '.2f')} s; the vertices were not enumerated)")
    elif c.kind in ("partition-lmi", "zero-exclusion"):
        each = ("one rigorous vertex certificate each" if c.kind == "partition-lmi" else
                "each with no eigenvalue on the stability boundary (value sets, rigorous), "
                "one member proved stable exactly")
        where = "the whole box" if c.active_vertices == 1 else f"{c.active_vertices} sub-boxes"
        print(f"  certificate: {c.kind}, holds: {where}, {each} "
              f"(branch and bound, {c.iterations} sub-boxes examined, "
              f"{fmt(c.seconds, '.2f')} s; one common matrix failed: max eig "
              f"{fmt(c.max_eig, '.3e')})")
    else:
        check = (f"rigorous: every rounding error bounded, shift <= {fmt(c.bound, '.1e')}"
                 if c.rigorous else "re-checked with numpy")
        print(f"  certificate: {c.kind}, {'holds' if c.holds else 'does not hold'}: "
              f"max eig {fmt(c.max_eig, '.3e')}, min eig P {fmt(c.min_eig_P, '.3e')} "
              f"({check}; {c.active_vertices} active vertices, {c.iterations} solves, "
              f"solver {c.solver}, {fmt(c.seconds, '.2f')} s)")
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
    if v.slowest_mode is not None:
        print(f"  slowest mode |lambda| = {v.slowest_mode:.4g}; decay rate {v.decay_rate:.4g} "
              "(of A_cl, sampled: the largest sigma every checked member allows)")
    if v.reason:
        print(f"  reason: {v.reason}")
    print(f"  verdict: {v.verdict.upper()}")
