"""``folmi simulate PLANT CONTROLLER``: closed-loop time response written as CSV (and JSON).

CSV columns: t, the plant states x1..xn, the controller states xc1..xc_nc, the outputs
y1..ym; one header row.  Nothing is written when an input is bad (exit 2).
"""

from __future__ import annotations

import argparse
import io as _io
import math

import numpy as np

from ..io import InputError, load_controller, load_plant, write_json_atomic, write_text_atomic
from ..models import Controller, IntervalPlant
from .common import check_output, positive_float, samples_int, seed_int, steps_int

METHODS = ("auto", "exact", "trapezoid", "trapezoid-direct")  # folmi.simulation.METHODS
DEFAULT_STEPS = 1000
DEFAULT_SAMPLES = 10_000  # random members searched by --member worst


def register(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="closed-loop time response (CSV)",
        description="Time response of the closed loop of one plant member with the controller "
        "(D^alpha x = A_cl x, Caputo).  Writes t, states (plant, then controller), outputs.",
    )
    p.add_argument("plant", help="plant file (.toml or .json)")
    p.add_argument("controller", help="controller file (.toml or .json)")
    p.add_argument("--t-final", type=positive_float, required=True, metavar="T",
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
        help="initial state, comma-separated: n plant values (controller state 0) "
        "or n + n_c values (default: plant states 1, controller states 0)",
    )
    p.add_argument(
        "--dx0",
        metavar="V",
        help="initial derivative x'(0) for 1 < alpha < 2, same sizes (default 0)",
    )
    p.add_argument(
        "--member",
        default="nominal",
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
    p.add_argument("--csv", required=True, metavar="OUT", help="write the trajectory to OUT")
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
    """'1,-1,0.5' -> array([1., -1., 0.5]); None stays None; InputError when malformed."""
    if text is None:
        return None
    parts = [s.strip() for s in text.split(",")]
    try:
        values = [float(s) for s in parts]
    except ValueError:
        raise InputError(option, "", f"expected comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise InputError(option, "", f"non-finite value (NaN or Inf) in {text!r}")
    return np.array(values)


def resolve_member(
    plant: IntervalPlant, controller: Controller, spec: str, samples: int, seed: int
) -> tuple[np.ndarray, np.ndarray, str]:
    """(A, B, description) of the plant member named by ``--member``."""
    kind, _, arg = spec.partition(":")
    if kind == "nominal" and not arg:
        A, B = plant.nominal()
        return A, B, "nominal"
    if kind == "vertex" and arg:
        try:
            index = int(arg)
        except ValueError:
            raise InputError("--member", "", f"vertex index must be an integer: {spec!r}") from None
        try:
            A, B = plant.vertex(index)
        except IndexError as exc:
            raise InputError("--member", "", str(exc)) from None
        return A, B, f"vertex {index}"
    if kind == "sample" and arg:
        try:
            s = int(arg)
        except ValueError:
            raise InputError("--member", "", f"sample seed must be an integer: {spec!r}") from None
        if s < 0:
            raise InputError("--member", "", f"sample seed must be >= 0, got {s}")
        As, Bs = plant.sample(1, seed=s)
        return As[0], Bs[0], f"sample (seed {s})"
    if kind == "worst" and not arg:
        from ..stability import verify

        v = verify(plant, controller, samples=samples, seed=seed, certificate=False)
        if v.worst_member is None:
            A, B = plant.nominal()
            return A, B, "nominal (verification found no worse member)"
        A, B = v.worst_member
        return np.asarray(A), np.asarray(B), f"worst: {v.worst_kind} (margin {v.worst_margin:.4g})"
    raise InputError(
        "--member", "", f"expected nominal, vertex:I, worst or sample:SEED, got {spec!r}"
    )


def _check_finite(res) -> None:
    """Refuse (exit 2, nothing written) a trajectory that overflowed double precision."""
    for name, arr in (("states", res.states), ("outputs", res.outputs)):
        if not np.all(np.isfinite(np.asarray(arr, dtype=float))):
            raise InputError("--x0/--dx0/controller", "", f"the trajectory's {name} overflow "
                             "double precision (inf or NaN); rescale the initial state or "
                             "the model")


def csv_text(res) -> str:
    """Header row t, state labels, output labels; then one row per time point (%.17g)."""
    x = np.asarray(res.states).reshape(res.nstates, -1)
    y = np.asarray(res.outputs).reshape(res.noutputs, -1)
    data = np.column_stack([res.time, x.T, y.T])
    header = ",".join(["t", *res.state_labels, *res.output_labels])
    buf = _io.StringIO()
    np.savetxt(buf, data, delimiter=",", fmt="%.17g", header=header, comments="")
    return buf.getvalue()


def run(args: argparse.Namespace) -> int:
    import warnings

    warnings.simplefilter("ignore", RuntimeWarning)  # overflow is checked and reported once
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
    check_output(args.csv, "--csv")
    check_output(args.json, "--json")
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
    if x0 is None:
        x0 = np.ones(n)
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
    x = np.asarray(res.states).reshape(res.nstates, -1)
    _check_finite(res)
    text = csv_text(res)
    summary = _summary(plant, ctrl, res, member, A, B, args, dx0)
    write_text_atomic(args.csv, text)
    if args.json:
        write_json_atomic(args.json, summary)
    print(f"folmi simulate: {args.controller} on {args.plant} ({member})")
    print(
        f"  alpha={plant.alpha:g}, t in [0, {args.t_final:g}], {args.steps} steps, "
        f"method {res.method}" + (f" (Mittag-Leffler route {res.ml_route})" if res.ml_route else "")
    )
    print(f"  max |x| = {np.max(np.abs(x)):.4g}, |x(T)| = {np.linalg.norm(x[:, -1]):.4g}")
    print(
        f"  wrote {args.csv} ({len(res.time)} rows: t, {', '.join(res.state_labels)}, "
        f"{', '.join(res.output_labels)})"
    )
    return 0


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
            "columns": ["t", *res.state_labels, *res.output_labels],
            "csv": args.csv,
            "final_state": x[:, -1],
            "max_abs_state": np.max(np.abs(x), axis=1),
        },
    }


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
    check_output(args.csv, "--csv")
    check_output(args.json, "--json")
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
    steps = DEFAULT_STEPS if steps is None else steps
    A, B, member = resolve_member(plant, ctrl, args.member, args.samples, args.seed)
    method = "trapezoid" if args.method == "auto" else args.method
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
    text = csv_text(res)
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
    write_text_atomic(args.csv, text)
    if args.json:
        write_json_atomic(args.json, summary)
    kind = ("sampled-data loop, zero-order hold" if real.discrete else
            "mixed-order loop: plant alpha = " f"{plant.alpha:g}, controller order 1")
    print(f"folmi simulate: {src} ({real.method}, {real.states} states) for "
          f"{args.controller} on {args.plant} ({member})")
    print(f"  {kind}; t in [0, {args.t_final:g}], {steps} steps, method {res.method}")
    print(f"  realised loop against the ideal fractional loop ({ideal.method}): "
          f"max |x - x_ideal| = {dev_x:.3g} (plant states), max |u - u_ideal| = {dev_u:.3g}")
    print(f"  with the same scheme on both loops: max |x - x_ideal| = {dev_same:.3g}; the "
          f"scheme's own error on the ideal loop: {dev_scheme:.3g}")
    print(f"  max |x| = {np.max(np.abs(xr[:n])):.4g}, |x(T)| = {np.linalg.norm(xr[:n, -1]):.4g}")
    nk = res.nstates - n
    print(f"  wrote {args.csv} ({len(res.time)} rows: t, {n} plant states, {nk} controller "
          f"state{'' if nk == 1 else 's'}, {', '.join(res.output_labels)})")
    return 0
