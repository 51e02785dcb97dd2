"""``folmi simulate PLANT CONTROLLER``: closed-loop time response written as CSV (and JSON).

CSV columns (with ``--csv``): t, the plant states x1..xn, the controller states xc1..xc_nc,
the outputs y1..ym, the control inputs u1..ul; one header row.  Without ``--csv`` only the
summary is printed.  Nothing is written when an input is bad (exit 2).
"""

from __future__ import annotations

import argparse
import io as _io
import math
import re

import numpy as np

from .. import defaults
from ..io import InputError, load_controller, load_plant
from .common import (
    Outputs,
    check_outputs,
    commit_after_stdout,
    float_list,
    samples_int,
    seed_int,
    show,
    spec_option,
    steps_int,
    t_final_float,
)

METHODS = ("auto", "exact", "trapezoid", "trapezoid-direct")  # folmi.simulation.METHODS
DEFAULT_STEPS = 1000
DEFAULT_SAMPLES = defaults.SAMPLES  # random members searched by --member worst (as verify)
VECTOR_HELP = ("numbers separated by commas or spaces: write --x0=-1,0,2 or --x0 \"-1 0 2\" "
               "when the first is negative")


def register(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="closed-loop time response (CSV)",
        description="Time response of the closed loop of one plant member with the controller "
        "(D^alpha x = A_cl x, Caputo).  Prints a summary; --csv writes t, the states (plant, "
        "then controller), the outputs y and the control inputs u.",
    )
    p.add_argument("plant", help="plant file (.toml or .json)")
    p.add_argument("controller", help="controller file (.toml or .json)")
    p.add_argument("--t-final", type=t_final_float, required=True, metavar="T",
                   help="final time > 0")
    p.add_argument(
        "--steps",
        type=steps_int,
        default=None,
        metavar="N",
        help=f"time steps on [0, T], N+1 points (default {DEFAULT_STEPS}; T/dt for a "
        "grunwald-letnikov --controller-realization)",
    )
    p.add_argument(
        "--x0",
        metavar="V",
        help="initial state: n plant values (controller states 0) or n + n_c values "
        f"(default: plant states 1, controller states 0); {VECTOR_HELP}",
    )
    p.add_argument(
        "--dx0",
        metavar="V",
        help="initial derivative x'(0) for 1 < alpha < 2, same sizes and syntax as --x0 "
        "(default 0)",
    )
    p.add_argument(
        "--member",
        default="nominal",
        type=spec_option,
        metavar="M",
        help="nominal | vertex:I | worst | sample:SEED (default nominal); worst is "
        "the member with the smallest Matignon margin found by verification",
    )
    p.add_argument(
        "--method",
        default="auto",
        choices=METHODS,
        help="auto (default), exact (Mittag-Leffler), trapezoid (FFT product "
        "integration), trapezoid-direct (O(N^2), for checking)",
    )
    p.add_argument("--csv", metavar="OUT", help="write the trajectory to OUT (columns t, "
                   "x1..xn, xc1.., y1..ym, u1..ul); without it only the summary is printed")
    p.add_argument("--json", metavar="OUT", help="write a machine-readable summary to OUT")
    p.add_argument(
        "--samples",
        type=samples_int,
        default=DEFAULT_SAMPLES,
        help=f"random members searched by --member worst (default {DEFAULT_SAMPLES})",
    )
    p.add_argument("--seed", type=seed_int, default=0, help="seed for --member worst (default 0)")
    p.add_argument(
        "--controller-realization",
        metavar="FILE",
        help="simulate the loop with this realisation of CONTROLLER (JSON of folmi realize: "
        "integer-order, mixed-order loop; or grunwald-letnikov, sampled-data loop) and print "
        "its deviation from the ideal fractional loop",
    )
    p.set_defaults(func=run)


def parse_vector(text: str | None, option: str) -> np.ndarray | None:
    """'1,-1,0.5' or '1 -1 0.5' -> array([1., -1., 0.5]) (:func:`common.float_list`: finite,
    bounded); None stays None; InputError when malformed."""
    if text is None:
        return None
    parts = re.split(r"\s*,\s*|\s+", text.strip())
    try:
        [float(v) for v in parts]
    except ValueError:
        raise InputError(option, "", f"expected numbers separated by commas or spaces, got "
                         f"{text!r}") from None
    return float_list(",".join(parts), option)


def resolve_member(plant, controller, spec: str, samples: int, seed: int
                   ) -> tuple[np.ndarray, np.ndarray, str]:
    """(A, B, label) of ``--member``: :func:`folmi.simulation.resolve_member` (the one
    parser, shared with Python), its ValueError as an InputError naming --member."""
    from ..simulation import resolve_member as resolve

    try:
        return resolve(plant, controller, spec, samples, seed)
    except ValueError as exc:
        raise InputError("--member", "", str(exc)) from None


def _check_finite(res) -> None:
    """Refuse (exit 2, nothing written) a trajectory that overflowed double precision."""
    for name, arr in (("states", res.states), ("outputs", res.outputs)):
        if not np.all(np.isfinite(np.asarray(arr, dtype=float))):
            raise InputError("--x0/--dx0/controller", "", f"the trajectory's {name} overflow "
                             "double precision (inf or NaN); rescale the initial state or "
                             "the model")


def columns(res) -> list[str]:
    return ["t", *res.state_labels, *res.output_labels, *res.input_labels]


def csv_text(res) -> str:
    """Header row t, state, output and input labels; one row per time point (%.17g)."""
    x = np.asarray(res.states).reshape(res.nstates, -1)
    y = np.asarray(res.outputs).reshape(res.noutputs, -1)
    u = np.asarray(res.inputs).reshape(res.ninputs, -1)
    data = np.column_stack([res.time, x.T, y.T, u.T])
    header = ",".join(columns(res))
    buf = _io.StringIO()
    np.savetxt(buf, data, delimiter=",", fmt="%.17g", header=header, comments="")
    return buf.getvalue()


def run(args: argparse.Namespace) -> int:
    # numpy's RuntimeWarnings are silenced by folmi.cli.main: overflow is checked and
    # reported once
    if not math.isfinite(args.t_final) or args.t_final <= 0:
        raise InputError("--t-final", "", f"must be a finite number > 0, got {args.t_final}")
    if args.steps is not None and args.steps < 1:
        raise InputError("--steps", "", f"must be an integer >= 1, got {args.steps}")
    if args.controller_realization is not None:
        return run_realized(args)
    args.steps = DEFAULT_STEPS if args.steps is None else args.steps
    if args.samples < 0:
        raise InputError("--samples", "", f"must be >= 0, got {args.samples}")
    x0 = parse_vector(args.x0, "--x0")
    dx0 = parse_vector(args.dx0, "--dx0")
    check_outputs([(args.csv, "--csv"), (args.json, "--json")], [args.plant, args.controller])
    plant = load_plant(args.plant)
    ctrl = load_controller(args.controller, plant)
    n, nc = plant.n, ctrl.order
    for name, v in (("--x0", x0), ("--dx0", dx0)):
        if v is not None and v.size not in (n, n + nc):
            raise InputError(
                name, "", f"needs {n} (plant) or {n + nc} (plant + controller) values, got {v.size}"
            )
    if dx0 is not None and plant.alpha <= 1 and np.any(dx0 != 0):
        raise InputError(
            "--dx0",
            "",
            f"x'(0) is only an initial condition for 1 < alpha < 2 (alpha = {plant.alpha:g})",
        )
    A, B, member = resolve_member(plant, ctrl, args.member, args.samples, args.seed)
    from ..simulation import simulate_closed_loop  # python-control loads on first use

    try:
        res = simulate_closed_loop(
            plant,
            ctrl,
            (A, B),
            t_final=args.t_final,
            steps=args.steps,
            x0=x0,
            dx0=dx0,
            method=args.method,
        )
    except ValueError as exc:
        raise InputError("simulate", "", str(exc)) from None
    _check_finite(res)
    summary = _summary(plant, ctrl, res, member, A, B, args, dx0)
    out = Outputs()  # written after the summary is printed: a failing stdout leaves no file
    out.add(args.csv, csv_text(res), "--csv")
    out.add_json(args.json, summary)
    print(f"folmi simulate: {show(args.controller)} on {show(args.plant)} ({member})")
    print(
        f"  alpha={plant.alpha:g}, t in [0, {args.t_final:g}], {args.steps} steps, "
        f"method {res.method}" + (f" (Mittag-Leffler route {res.ml_route})" if res.ml_route else "")
    )
    print("  " + norm_line(res, n))
    commit_after_stdout(out)
    if args.csv:
        print(f"  wrote {show(args.csv)} ({len(res.time)} rows: {', '.join(columns(res))})")
    return 0


def plant_state_norms(res, n: int) -> tuple[float, float]:
    """(max over t of ||x_p(t)||_2, ||x_p(T)||_2): Euclidean norms of the plant state."""
    xp = np.asarray(res.states).reshape(res.nstates, -1)[:n]
    norms = np.linalg.norm(xp, axis=0)
    return float(norms.max()), float(norms[-1])


def norm_line(res, n: int) -> str:
    peak, final = plant_state_norms(res, n)
    return (f"plant state, Euclidean norm: max_t |x(t)| = {peak:.4g}, |x(T)| = {final:.4g}")


def _summary(plant, ctrl, res, member, A, B, args, dx0) -> dict:
    from .. import __version__
    from ..models import closed_loop
    from ..stability import matignon_margin

    Acl = closed_loop(A, B, plant.C, ctrl)
    x = np.asarray(res.states).reshape(res.nstates, -1)
    return {
        "folmi_version": __version__,
        "plant": {
            "name": plant.name,
            "alpha": plant.alpha,
            "n": plant.n,
            "l": plant.l,
            "m": plant.m,
            "uncertain_entries": plant.uncertain_entries,
        },
        "controller": ctrl.to_dict(),
        "simulation": {
            "member": member,
            "A": A,
            "B": B,
            "closed_loop_eigenvalues": np.linalg.eigvals(Acl),
            "margin": matignon_margin(Acl, plant.alpha),
            "method": res.method,
            "ml_route": res.ml_route,
            "t_final": args.t_final,
            "steps": args.steps,
            "x0": x[:, 0],
            "dx0": None if dx0 is None else np.pad(dx0, (0, x.shape[0] - dx0.size)),
            "columns": columns(res),
            "csv": args.csv,
            "final_state": x[:, -1],
            "max_abs_state": np.max(np.abs(x), axis=1),
            "max_plant_state_norm": plant_state_norms(res, plant.n)[0],
            "final_plant_state_norm": plant_state_norms(res, plant.n)[1],
        },
    }


# the mixed-order loop of a continuous realisation (folmi.simulation, matrix Toeplitz
# systems of the N = n + realisation states): about MIXED_SECONDS n^3 seconds and
# MIXED_BYTES n^2 bytes per step (FFT Newton inverse; measured on a 2-core machine),
# MIXED_SECONDS n^2 steps per step for trapezoid-direct
MIXED_SECONDS, MIXED_BYTES = 1.2e-8, 100.0


def check_mixed_cost(states: int, steps: int, method: str, src: str) -> None:
    """InputError (before simulating) if the realised loop's simulation needs more memory
    or time than folmi.defaults allows."""
    from .common import _duration, _memory_budget, _size

    if method == "trapezoid-direct":
        memory, seconds = 8.0 * states * steps * 4, MIXED_SECONDS * states**2 * steps**2
    else:
        memory, seconds = MIXED_BYTES * states**2 * steps, MIXED_SECONDS * states**3 * steps
    budget = _memory_budget()
    if memory > budget or seconds > defaults.TIME_BUDGET:
        need = (f"about {_size(memory)} of memory (limit {_size(budget)})" if memory > budget
                else f"about {_duration(seconds)} (limit {_duration(defaults.TIME_BUDGET)})")
        raise InputError(src, "", f"the realised loop has {states} states: simulating "
                         f"{steps:,} steps needs {need} (estimate): fewer --steps, or a "
                         "realisation with fewer states (lower realize --order)")


def run_realized(args: argparse.Namespace) -> int:
    """The loop with an integer-order or discrete realisation, against the ideal loop."""
    from ..realization import load_realization
    from ..simulation import simulate_closed_loop

    if args.samples < 0:
        raise InputError("--samples", "", f"must be >= 0, got {args.samples}")
    if args.method == "exact":
        raise InputError("--method", "", "a realised loop has no closed form; use auto, "
                         "trapezoid or trapezoid-direct")
    if args.dx0 is not None:
        raise InputError("--dx0", "", "not supported with --controller-realization")
    x0 = parse_vector(args.x0, "--x0")
    check_outputs([(args.csv, "--csv"), (args.json, "--json")],
                  [args.plant, args.controller, args.controller_realization])
    plant = load_plant(args.plant)
    ctrl = load_controller(args.controller, plant)
    real = load_realization(args.controller_realization)
    src = args.controller_realization
    same = all(np.array_equal(getattr(real.controller, k), getattr(ctrl, k))
               for k in ("A_C", "B_C", "C_C", "D_C"))
    if not same:
        raise InputError(src, "controller", f"is not the controller of {args.controller}")
    if real.alpha != plant.alpha:
        raise InputError(src, "alpha", f"is {real.alpha:g} but the plant has alpha = "
                         f"{plant.alpha:g}")
    n = plant.n
    if x0 is None:
        x0 = np.ones(n)
    if x0.size != n:
        raise InputError("--x0", "", f"needs {n} plant values with --controller-realization "
                         f"(the realisation starts at rest), got {x0.size}")
    steps = args.steps
    if real.discrete:
        k = args.t_final / real.dt
        if abs(k - round(k)) > 1e-9 * k:
            raise InputError("--t-final", "", f"must be a multiple of the realisation's dt = "
                             f"{real.dt:g}")
        if steps is not None and steps != round(k):
            raise InputError("--steps", "", f"must be T/dt = {round(k)} for the sampled-data "
                             f"loop (dt = {real.dt:g}), got {steps}")
        steps = int(round(k))
        if steps > defaults.MAX_STEPS:
            raise InputError("--t-final", "", f"T/dt = {steps:,} samples of the sampled-data "
                             f"loop is above the limit of {defaults.MAX_STEPS:,} steps")
    steps = DEFAULT_STEPS if steps is None else steps
    method = "trapezoid" if args.method == "auto" else args.method
    if not real.discrete:
        check_mixed_cost(n + real.states, steps, method, src)
    A, B, member = resolve_member(plant, ctrl, args.member, args.samples, args.seed)
    try:
        grid = dict(t_final=args.t_final, steps=steps, x0=x0)
        res = simulate_closed_loop(plant, real, (A, B), method=method, **grid)
        ideal = simulate_closed_loop(plant, ctrl, (A, B), method="auto", **grid)
        scheme = simulate_closed_loop(plant, ctrl, (A, B), method=method, **grid)
    except ValueError as exc:
        raise InputError("simulate", "", str(exc)) from None
    xr = np.asarray(res.states).reshape(res.nstates, -1)
    xi = np.asarray(ideal.states).reshape(ideal.nstates, -1)
    xs = np.asarray(scheme.states).reshape(scheme.nstates, -1)
    ur = np.asarray(res.inputs).reshape(plant.l, -1)
    ui = np.asarray(ideal.inputs).reshape(plant.l, -1)
    dev_x = float(np.max(np.abs(xr[:n] - xi[:n])))
    dev_u = float(np.max(np.abs(ur - ui)))
    dev_scheme = float(np.max(np.abs(xs[:n] - xi[:n])))
    dev_same = float(np.max(np.abs(xr[:n] - xs[:n])))
    _check_finite(res)
    summary = _summary(plant, ctrl, res, member, A, B, args, None)
    summary["simulation"]["steps"] = steps
    summary["realization"] = {
        "file": src, "method": real.method, "states": real.states, "dt": real.dt,
        "memory_steps": real.memory_steps, "band": real.band, "order": real.order,
        "ideal_method": ideal.method,
        "max_abs_plant_state_deviation": dev_x, "max_abs_control_deviation": dev_u,
        "max_abs_plant_state_deviation_same_scheme": dev_same,
        "scheme_error_on_ideal_loop": dev_scheme,
    }
    out = Outputs()  # written after the summary is printed: a failing stdout leaves no file
    out.add(args.csv, csv_text(res), "--csv")
    out.add_json(args.json, summary)
    kind = ("sampled-data loop, zero-order hold" if real.discrete else
            "mixed-order loop: plant alpha = " f"{plant.alpha:g}, controller order 1")
    print(f"folmi simulate: {show(src)} ({real.method}, {real.states} states) for "
          f"{show(args.controller)} on {show(args.plant)} ({member})")
    print(f"  {kind}; t in [0, {args.t_final:g}], {steps} steps, method {res.method}")
    print(f"  realised loop against the ideal fractional loop ({ideal.method}): "
          f"max |x - x_ideal| = {dev_x:.3g} (plant states), max |u - u_ideal| = {dev_u:.3g}")
    print(f"  with the same scheme on both loops: max |x - x_ideal| = {dev_same:.3g}; the "
          f"scheme's own error on the ideal loop: {dev_scheme:.3g}")
    print("  " + norm_line(res, n))
    nk = res.nstates - n
    commit_after_stdout(out)
    if args.csv:
        print(f"  wrote {show(args.csv)} ({len(res.time)} rows: t, {n} plant states, {nk} "
              f"controller state{'' if nk == 1 else 's'}, {', '.join(res.output_labels)}, "
              f"{', '.join(res.input_labels)})")
    return 0
