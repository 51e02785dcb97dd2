"""Sweeps: grids of designs or verifications run as independent tasks on Dask.

The grid is plants × orders × uncertainty scalings × α values × methods.  Each grid point is
one task (:func:`run_task`) that returns one row: its inputs, the verdict, the margins, the
timings, the exit code and the controller as JSON.  A task that raises gives a row with
``verdict = "error"`` and the error, never a crashed sweep.  Rows are written to the output
file as tasks complete, so an interrupted sweep keeps its finished rows and ``resume=True``
runs only the missing ones.

dask, distributed and pandas are imported inside the functions that need them: ``import
folmi`` does not import them.  The module itself is callable, so ``folmi.sweep(...)`` and
``folmi.sweep.sweep(...)`` are the same function.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import os
import socket
import sys
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from . import _CallableModule
from .defaults import MAX_SAMPLES, MAX_SWEEP_TASKS, MAX_VERTEX_LIMIT, SAMPLES, SEED, VERTEX_LIMIT
from .io import InputError, load_controller, load_plant, to_jsonable, write_text_atomic
from .models import Controller, IntervalPlant

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

__all__ = [
    "TASKS",
    "INPUT_COLUMNS",
    "RESULT_COLUMNS",
    "COLUMNS",
    "ERROR_EXIT",
    "EXIT_CODES",
    "NO_CONTROLLER_EXIT",
    "Task",
    "Plan",
    "sweep",
    "prepare",
    "execute",
    "build_grid",
    "run_task",
    "scaled_plant",
    "parse_orders",
    "parse_values",
    "read_results",
    "row_key",
    "choose_axes",
    "plot_sweep",
]

TASKS = ("design", "verify", "margin")
# a row's identity: --resume skips the grid points whose input columns are already in the file
INPUT_COLUMNS = ("plant", "plant_name", "task", "order", "method", "scale", "alpha", "seed",
                 "samples", "vertex_limit", "controller_file")
RESULT_COLUMNS = ("verdict", "exit_code", "lmi_status", "selected_method", "nominal_margin",
                  "worst_margin", "worst_vertex_margin", "worst_sample_margin", "certificate",
                  "margin_lower", "margin_upper", "recheck_verdict", "design_seconds",
                  "verify_seconds", "seconds", "worker", "error", "controller")
COLUMNS = INPUT_COLUMNS + RESULT_COLUMNS
INT_COLUMNS = ("order", "seed", "samples", "vertex_limit", "exit_code")
FLOAT_COLUMNS = ("scale", "alpha", "nominal_margin", "worst_margin", "worst_vertex_margin",
                 "worst_sample_margin", "margin_lower", "margin_upper", "design_seconds",
                 "verify_seconds", "seconds")
EXIT_CODES = {"certified": 0, "violated": 1, "inconclusive": 3}  # as folmi verify / design
NO_CONTROLLER_EXIT = 4  # design: no controller (LMI infeasible or solver failure)
ERROR_EXIT = 5  # exit code of a row whose task raised (and of a sweep with such rows)
OUT_FORMATS = (".csv", ".parquet")


# --- options --------------------------------------------------------------------------------

def parse_orders(text: str, option: str = "--orders") -> list[int]:
    """'0-2' -> [0, 1, 2]; '0,2' -> [0, 2]; '1' -> [1]."""
    out: list[int] = []
    try:
        for part in str(text).split(","):
            part = part.strip()
            if "-" in part[1:]:
                lo, hi = part.split("-", 1)
                if int(hi) < int(lo):
                    raise ValueError
                out.extend(range(int(lo), int(hi) + 1))
            else:
                out.append(int(part))
    except ValueError:
        raise InputError(option, "", f"expected integers >= 0 or a range like 0-2, got "
                         f"{text!r}") from None
    if not out or any(o < 0 for o in out):
        raise InputError(option, "", f"orders must be integers >= 0, got {text!r}")
    return _unique(out)


def _check_options(task: str, options: Any, recheck: Any) -> None:
    """``options`` are keyword arguments of the task's function; ``recheck`` a table of
    ``samples`` and ``seed`` (InputError naming the argument otherwise)."""
    import inspect

    if options is not None:
        if not isinstance(options, dict) or not all(isinstance(k, str) for k in options):
            raise InputError("options", "", f"must be a dict of keyword arguments, got "
                             f"{type(options).__name__}")
        if task == "design":
            from .synthesis import DesignOptions

            allowed = set(DesignOptions.__dataclass_fields__)
        else:
            from .margin import robust_margin
            from .stability import verify

            fn = robust_margin if task == "margin" else verify
            allowed = set(inspect.signature(fn).parameters) - {"plant", "controller"}
        allowed -= {"seed", "vertex_limit", "progress"} | (  # the sweep's own
            set() if task == "margin" else {"samples"})
        bad = sorted(set(options) - allowed)
        if bad:
            raise InputError("options", bad[0], f"not an option of the {task} task (allowed: "
                             f"{', '.join(sorted(allowed))})")
    if recheck is not None:
        if not isinstance(recheck, dict):
            raise InputError("recheck", "", f"must be a dict such as {{'samples': 20000, "
                             f"'seed': 1}}, got {type(recheck).__name__}")
        for k, v in recheck.items():
            high = {"samples": MAX_SAMPLES, "seed": 2**63 - 1}.get(k)
            if high is None:
                raise InputError("recheck", str(k), "unknown key (samples, seed)")
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or \
                    not 0 <= v <= high:
                raise InputError("recheck", k, f"must be an integer in [0, {high:,}], got "
                                 f"{v!r}")


def parse_values(text: str, option: str) -> list[float]:
    """'0.5:2:7' -> 7 evenly spaced values from 0.5 to 2; '1.2' -> [1.2]; 'a,b,...' -> each.

    Items of a comma-separated list may be numbers or START:STOP:COUNT ranges.
    """
    values: list[float] = []
    for part in str(text).split(","):
        part = part.strip()
        try:
            if ":" in part:
                bits = part.split(":")
                if len(bits) != 3:
                    raise ValueError
                start, stop, count = float(bits[0]), float(bits[1]), int(bits[2])
                if count < 1:
                    raise ValueError
                if count > MAX_SWEEP_TASKS:
                    raise InputError(option, "", f"COUNT {count:,} is above the largest "
                                     f"sweep ({MAX_SWEEP_TASKS:,} grid points)")
                values.extend(np.linspace(start, stop, count).tolist())
            else:
                values.append(float(part))
        except ValueError:
            raise InputError(option, "", "expected START:STOP:COUNT (COUNT >= 1), a number, or "
                             f"a comma-separated list of them, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise InputError(option, "", f"values must be finite, got {text!r}")
    return _unique(_tidy(v) for v in values)


def _tidy(x: float) -> float:
    """12 significant digits: 0.1 + 0.2 is written 0.3 (and keys compare equal)."""
    return float(f"{float(x):.12g}")


def _unique(items: Iterable) -> list:
    return list(dict.fromkeys(items))


def _as_list(value: Any, parse: Callable[[str], list], integer: bool, option: str) -> list:
    """A CLI string, one number or a sequence of numbers (and/or strings) -> list."""
    if value is None:
        return []
    items = [value] if isinstance(value, (str, int, float, np.number)) else value
    out: list = []
    try:
        for v in items:
            if isinstance(v, str):
                out.extend(parse(v))
            elif isinstance(v, bool) or not isinstance(v, (int, float, np.number)):
                raise TypeError
            elif integer:
                if v != int(v):
                    raise TypeError
                out.extend(parse(str(int(v))))
            else:
                out.extend(parse(repr(float(v))))
    except TypeError:
        kind = "integers" if integer else "numbers"
        raise InputError(option, "", f"expected {kind} or a string like the CLI's, got "
                         f"{value!r}") from None
    return _unique(out)


def check_out(path: str | os.PathLike, option: str = "--out",
              formats: Sequence[str] = OUT_FORMATS) -> Path:
    """Fail early (nothing written) if ``path`` cannot be written: folder, type, permission."""
    p = Path(path)
    if p.suffix.lower() not in formats:
        raise InputError(option, "", f"unknown file type {p.suffix or '(none)'!r} (use "
                         f"{' or '.join(formats)})")
    from .io import output_problem

    problem = output_problem(p)  # the one check of output targets
    if problem:
        raise InputError(option, "", problem)
    if option == "--out" and (p.is_fifo() or p.is_char_device()):
        raise InputError(option, "", f"{p}: is a FIFO or device; the results file is "
                         "appended to and rewritten as tasks complete: give a regular file")
    if p.suffix.lower() == ".parquet":
        import importlib.util

        if not any(importlib.util.find_spec(m) for m in ("pyarrow", "fastparquet")):
            raise InputError(option, "", ".parquet needs pyarrow (pip install pyarrow); or "
                             "write .csv")
    return p


def require_dask() -> None:
    """InputError (exit 2) if dask.distributed or pandas is missing."""
    import importlib.util

    for mod in ("distributed", "pandas"):
        if importlib.util.find_spec(mod) is None:
            raise InputError(mod, "", "not installed; pip install 'folmi[sweep]'")


# --- the grid -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Task:
    """One grid point: the plant as given, the scaling and α to apply, what to run."""

    index: int
    plant: IntervalPlant
    source: str  # the plant file as given, "" for a plant object
    task: str
    order: int
    method: str  # "" for verify and margin
    scale: float
    alpha: float
    seed: int
    samples: int
    vertex_limit: int
    controller: Controller | None = None
    controller_file: str = ""
    options: dict = field(default_factory=dict)
    recheck: dict | None = None

    def inputs(self) -> dict:
        return {"plant": self.source, "plant_name": self.plant.name, "task": self.task,
                "order": self.order, "method": self.method, "scale": self.scale,
                "alpha": self.alpha, "seed": self.seed, "samples": self.samples,
                "vertex_limit": self.vertex_limit, "controller_file": self.controller_file}


def scaled_plant(plant: IntervalPlant, scale: float, alpha: float | None = None) -> IntervalPlant:
    """The box A0 ± scale·ΔA, B0 ± scale·ΔB about its midpoint, of order ``alpha`` if given.

    ``scale = 0`` is the nominal plant, ``scale = 1`` the plant itself (unchanged).
    """
    if not (math.isfinite(scale) and scale >= 0):
        raise ValueError(f"scale must be a finite number >= 0, got {scale}")
    box = plant.scaled(scale)  # exact, about the exact midpoint
    if alpha is None or float(alpha) == plant.alpha:
        return box
    return IntervalPlant(float(alpha), box.A, box.B, box.C, box.name, box.exact_C)


def _load_plants(plants: Any) -> list[tuple[IntervalPlant, str]]:
    if isinstance(plants, (str, os.PathLike, IntervalPlant)):
        plants = [plants]
    out = []
    for p in plants:
        if isinstance(p, IntervalPlant):
            out.append((p, ""))
        elif isinstance(p, (str, os.PathLike)):
            out.append((load_plant(p), str(p)))
        else:
            raise InputError("plants", "", f"expected plant files or IntervalPlant objects, "
                             f"got {type(p).__name__}")
    if not out:
        raise InputError("plants", "", "no plant given")
    return out


def build_grid(
    plants: Any,
    orders: Sequence[int] | str = (0, 1),
    scale: Sequence[float] | str | float = (0.5, 1.0, 1.5),
    alpha: Sequence[float] | str | float | None = None,
    methods: Sequence[str] | str = ("auto",),
    task: str = "design",
    controller: Controller | str | os.PathLike | None = None,
    samples: int = SAMPLES,
    seed: int = SEED,
    vertex_limit: int = VERTEX_LIMIT,
    options: dict | None = None,
    recheck: dict | None = None,
) -> list[Task]:
    """The validated grid (plants × orders × scalings × α × methods), in row order.

    Every problem raises :class:`folmi.io.InputError` (named after the CLI option), before
    any work starts.  For ``task`` verify and margin, ``orders`` and ``methods`` do not apply
    (the order is the controller's).  ``alpha=None`` keeps each plant's own α.
    """
    from .synthesis import METHODS

    if task not in TASKS:
        raise InputError("--task", "", f"unknown task {task!r}; available: {', '.join(TASKS)}")
    for name, value, low, high in (("--samples", samples, 0, MAX_SAMPLES),
                                   ("--seed", seed, 0, 2**63 - 1),
                                   ("--vertex-limit", vertex_limit, 1, MAX_VERTEX_LIMIT)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                or not low <= value <= high:
            raise InputError(name, "", f"must be an integer in [{low}, {high:,}], got "
                             f"{value!r}")
    _check_options(task, options, recheck)
    scales = _as_list(scale, lambda s: parse_values(s, "--scale"), False, "--scale")
    if not scales:
        raise InputError("--scale", "", "no value given")
    if any(s < 0 for s in scales):
        raise InputError("--scale", "", f"scalings must be >= 0 (0: the nominal plant), got "
                         f"{min(scales):g}")
    alphas = _as_list(alpha, lambda s: parse_values(s, "--alpha"), False, "--alpha")
    if any(not 0 < a < 2 for a in alphas):
        bad = next(a for a in alphas if not 0 < a < 2)
        raise InputError("--alpha", "", f"must satisfy 0 < alpha < 2, got {bad:g}")
    ctrl, ctrl_file = None, ""
    if task == "design":
        if controller is not None:
            raise InputError("--controller", "", "only for --task verify or margin (design "
                             "synthesises the controller)")
        order_list = _as_list(orders, lambda s: parse_orders(s, "--orders"), True,
                              "--orders")
        if isinstance(methods, str):
            methods = [m.strip() for m in methods.split(",") if m.strip()]
        method_list = _unique(methods)
        if not order_list:
            raise InputError("--orders", "", "no order given")
        if not method_list:
            raise InputError("--methods", "", "no method given")
        for m in method_list:
            if m not in METHODS:
                raise InputError("--methods", "", f"unknown method {m!r}; available: "
                                 f"{', '.join(METHODS)}")
    else:
        if controller is None:
            raise InputError("--controller", "", f"required for --task {task}")
        if isinstance(controller, Controller):
            ctrl = controller
        else:
            ctrl_file = str(controller)
            ctrl = load_controller(controller)
        order_list, method_list = [ctrl.order], [""]
    loaded = _load_plants(plants)
    if ctrl is not None:
        for p, src in loaded:
            try:
                ctrl.check_fits(p)
            except ValueError as exc:
                raise InputError(ctrl_file or "--controller", "", f"does not fit plant "
                                 f"{src or p.name!r}: {exc}") from None
    size = len(loaded) * len(order_list) * len(scales) * max(len(alphas), 1) * len(method_list)
    if size > MAX_SWEEP_TASKS:
        raise InputError("plants", "", f"the grid has {size:,} points (at most "
                         f"{MAX_SWEEP_TASKS:,}): sweep fewer plants, orders, scalings or α")
    tasks: list[Task] = []
    seen: dict[tuple, str] = {}
    for p, src in loaded:
        label = src or p.name
        if (src, p.name) in seen:
            raise InputError("plants", "", f"plant {label!r} given twice (plant objects need "
                             "distinct names)")
        seen[(src, p.name)] = label
        for order in order_list:
            for s in scales:
                for a in alphas or [p.alpha]:
                    for m in method_list:
                        tasks.append(Task(len(tasks), p, src, task, int(order), m, s, _tidy(a),
                                          int(seed), int(samples), int(vertex_limit), ctrl,
                                          ctrl_file, dict(options or {}), recheck))
    return tasks


# --- one task -------------------------------------------------------------------------------

def _empty_results() -> dict:
    return dict.fromkeys(RESULT_COLUMNS)


def _one_line(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}"
    return " ".join(text.split())


def _verification_fields(row: dict, v: Any) -> None:
    d = v.to_dict()
    verdict = str(d["verdict"])
    row.update(verdict=verdict, exit_code=EXIT_CODES.get(verdict, ERROR_EXIT),
               nominal_margin=d.get("nominal_margin"), worst_margin=d.get("worst_margin"),
               worst_vertex_margin=d.get("worst_vertex_margin"),
               worst_sample_margin=d.get("worst_sample_margin"),
               certificate=(d.get("certificate") or {}).get("kind", ""),
               verify_seconds=getattr(v, "seconds", None))


def _controller_json(ctrl: Controller) -> str:
    return json.dumps(to_jsonable(ctrl.to_dict()), separators=(",", ":"))


def _run(t: Task, row: dict) -> None:
    import folmi

    plant = scaled_plant(t.plant, t.scale, t.alpha)
    if t.task == "design":
        r = folmi.design(plant, t.order, method=t.method, samples=t.samples, seed=t.seed,
                         vertex_limit=t.vertex_limit, **t.options)
        selected = getattr(r, "selected_method", None) or \
            getattr(r, "extra", {}).get("selected_method")
        row.update(lmi_status=r.status, selected_method=selected or "",
                   design_seconds=r.seconds, exit_code=NO_CONTROLLER_EXIT, verdict="none")
        if r.controller is not None:
            row["controller"] = _controller_json(r.controller)
        if r.verification is not None:
            _verification_fields(row, r.verification)
        if t.recheck and row["verdict"] == "certified":  # independent re-check, fresh samples
            again = folmi.verify(plant, r.controller, vertex_limit=t.vertex_limit,
                                 **t.recheck)
            row["recheck_verdict"] = str(again.verdict)
    elif t.task == "verify":
        v = folmi.verify(plant, t.controller, samples=t.samples, seed=t.seed,
                         vertex_limit=t.vertex_limit, **t.options)
        _verification_fields(row, v)
        row["controller"] = _controller_json(t.controller)
    else:  # margin
        robust_margin = getattr(folmi, "robust_margin", None)
        if robust_margin is None:
            raise NotImplementedError("robust_margin is not available in this version of "
                                      f"folmi ({folmi.__version__})")
        import inspect

        accepted = inspect.signature(robust_margin).parameters
        settings = {k: v for k, v in (("seed", t.seed), ("vertex_limit", t.vertex_limit))
                    if k in accepted}
        m = robust_margin(plant, t.controller, **settings, **t.options)
        verdict = str(getattr(m, "verdict", "") or "")
        row.update(margin_lower=float(m.lower), margin_upper=float(m.upper), verdict=verdict,
                   exit_code=EXIT_CODES.get(verdict, 0))
        row["controller"] = _controller_json(t.controller)


def run_task(t: Task) -> dict:
    """Run one grid point; always returns a row (``verdict = "error"`` if it raised)."""
    t0 = time.perf_counter()
    row = t.inputs()
    row.update(_empty_results())
    try:
        _run(t, row)
    except Exception as exc:  # a failed task is a row, not a failed sweep
        row.update(_empty_results())
        row.update(verdict="error", exit_code=ERROR_EXIT, error=_one_line(exc))
        if t.controller is not None:
            row["controller"] = _controller_json(t.controller)
    row["seconds"] = time.perf_counter() - t0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def _error_row(t: Task, exc: BaseException) -> dict:
    """The row of a task whose future failed (e.g. its worker died)."""
    row = t.inputs()
    row.update(_empty_results())
    row.update(verdict="error", exit_code=ERROR_EXIT, error=_one_line(exc))
    return row


# --- rows, keys and files -------------------------------------------------------------------

def _is_missing(x: Any) -> bool:
    return x is None or x == "" or (isinstance(x, float) and math.isnan(x))


def row_key(row: Any) -> tuple:
    """The input columns of a row, normalised (CSV strings and typed values compare equal)."""
    key = []
    for c in INPUT_COLUMNS:
        x = row[c]
        if c in INT_COLUMNS:
            key.append(None if _is_missing(x) else int(float(x)))
        elif c in FLOAT_COLUMNS:
            key.append(None if _is_missing(x) else _tidy(float(x)))
        else:
            key.append("" if _is_missing(x) else str(x))
    return tuple(key)


def _cell(x: Any) -> str:
    if _is_missing(x):
        return ""
    if isinstance(x, (float, np.floating)):
        return repr(float(x)) if not math.isnan(x) else ""  # inf is written "inf"
    return str(x)


def _csv_text(rows: Iterable[dict], header: bool = True) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if header:
        w.writerow(COLUMNS)
    for row in rows:
        w.writerow([_cell(row.get(c)) for c in COLUMNS])
    return buf.getvalue()


def _read_csv_rows(path: Path) -> list[dict]:
    from .io import read_limited

    text = read_limited(path).decode("utf-8")
    if text and not text.endswith("\n"):  # the last record was cut by an interruption
        text = text[: text.rfind("\n") + 1]
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if header is None:
        return []
    if tuple(header) != COLUMNS:
        raise InputError(str(path), "", "not a folmi sweep result (its columns differ); "
                         "remove it or choose another --out")
    rows = [dict(zip(COLUMNS, rec, strict=True)) for rec in reader if len(rec) == len(COLUMNS)]
    return _checked_rows(rows, str(path), first_line=2)


def _checked_rows(rows: list[dict], src: str, first_line: int = 1) -> list[dict]:
    """``rows`` if every numeric cell is a number (input columns finite), else InputError
    naming the line and column (a repeated header, 'abc', 'nan' or '1e999' as an order)."""
    for i, row in enumerate(rows):
        for c in (*INT_COLUMNS, *FLOAT_COLUMNS):
            x = row.get(c)
            if _is_missing(x) or isinstance(x, (int, float)) and not isinstance(x, bool) \
                    and (c not in INPUT_COLUMNS or math.isfinite(x)):
                continue
            try:
                v = float(x) if isinstance(x, str) and x.strip().isascii() else math.nan
            except ValueError:
                v = math.nan
            ok = math.isfinite(v) and (c not in INT_COLUMNS or v.is_integer()) or (
                c not in INPUT_COLUMNS and c in FLOAT_COLUMNS and isinstance(x, str)
                and x.strip().lower() in ("inf", "-inf", "nan"))
            if not ok:
                what = "the header repeated" if row.get("plant") == "plant" else \
                    f"column {c}: not a{' finite' if c in INPUT_COLUMNS else ''} " \
                    f"{'integer' if c in INT_COLUMNS else 'number'}: {str(x)[:40]!r}"
                raise InputError(src, f"line {first_line + i}" if first_line > 1 else
                                 f"row {i + 1}", f"{what}; not a valid folmi sweep result")
    return rows


def _frame(rows: list[dict]) -> pd.DataFrame:
    import pandas as pd

    df = pd.DataFrame([{c: r.get(c) for c in COLUMNS} for r in rows], columns=list(COLUMNS))
    for c in FLOAT_COLUMNS:
        df[c] = pd.to_numeric(df[c].map(lambda x: None if _is_missing(x) else x),
                              errors="coerce").astype(float)
    for c in INT_COLUMNS:
        df[c] = pd.to_numeric(df[c].map(lambda x: None if _is_missing(x) else x),
                              errors="coerce").astype("Int64")
    for c in COLUMNS:
        if c not in FLOAT_COLUMNS and c not in INT_COLUMNS:
            df[c] = df[c].map(lambda x: "" if _is_missing(x) else str(x)).astype(object)
    return df


def read_results(path: str | os.PathLike) -> pd.DataFrame:
    """A sweep result file (.csv or .parquet) as a DataFrame with the sweep's dtypes."""
    p = Path(path)
    if not p.is_file():
        raise InputError(str(p), "", "no such file")
    return _frame(_read_rows(p))


def _read_rows(p: Path) -> list[dict]:
    if p.suffix.lower() == ".parquet":
        import pandas as pd

        try:
            df = pd.read_parquet(p)
        except Exception as exc:
            raise InputError(str(p), "", f"cannot read parquet ({_one_line(exc)})") from None
        if tuple(df.columns) != COLUMNS:
            raise InputError(str(p), "", "not a folmi sweep result (its columns differ)")
        return _checked_rows(df.astype(object).where(df.notna(), None).to_dict("records"),
                             str(p))
    try:
        return _read_csv_rows(p)
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(str(p), "", f"cannot read ({_one_line(exc)})") from None


class _Writer:
    """Incremental output: CSV rows are appended (one write + fsync each); a parquet file is
    rewritten atomically (at most once a second, and at the end)."""

    def __init__(self, path: Path | None, kept: list[dict]):
        self.path, self.rows = path, list(kept)
        self.fh: IO[str] | None = None
        self.last = 0.0
        self.parquet = path is not None and path.suffix.lower() == ".parquet"

    def start(self) -> None:
        if self.path is None:
            return
        self._rewrite(self.rows)
        if not self.parquet:
            self.fh = open(self.path, "a", encoding="utf-8", newline="")

    def add(self, row: dict) -> None:
        self.rows.append(row)
        if self.path is None:
            return
        if self.fh is not None:
            self.fh.write(_csv_text([row], header=False))
            self.fh.flush()
            os.fsync(self.fh.fileno())
        elif time.monotonic() - self.last > 1.0:
            self._rewrite(self.rows)

    def finish(self, rows: list[dict]) -> None:
        """Close, and rewrite the file atomically with ``rows`` (in grid order)."""
        if self.fh is not None:
            self.fh.close()
            self.fh = None
        if self.path is not None:
            self._rewrite(rows)

    def _rewrite(self, rows: list[dict]) -> None:
        assert self.path is not None
        self.last = time.monotonic()
        if not self.parquet:
            write_text_atomic(self.path, _csv_text(rows))
            return
        import io as _io

        from .io import write_bytes_atomic

        buf = _io.BytesIO()
        _frame(rows).to_parquet(buf, index=False)
        write_bytes_atomic(self.path, buf.getvalue())


class _Progress:
    """'folmi sweep: 12/40 done (1 error), 0:31 elapsed, ETA 1:12' on stderr."""

    def __init__(self, total: int, skipped: int, enabled: bool, stream: IO[str] | None = None):
        self.total, self.skipped, self.enabled = total, skipped, enabled
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.monotonic()
        self.last = -math.inf

    @staticmethod
    def _clock(s: float) -> str:
        s = int(round(s))
        return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}" if s >= 3600 else \
            f"{s // 60}:{s % 60:02d}"

    def update(self, done: int, errors: int, final: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not final and now - self.last < (0.2 if self.tty else 5.0):
            return
        self.last = now
        elapsed = now - self.t0
        line = f"folmi sweep: {done}/{self.total} tasks done"
        if errors:
            line += f" ({errors} error{'s' * (errors != 1)})"
        line += f", {self._clock(elapsed)} elapsed"
        if 0 < done < self.total:
            line += f", ETA {self._clock(elapsed / done * (self.total - done))}"
        if self.skipped:
            line += f"; {self.skipped} rows kept from the results file"
        if self.tty:
            self.stream.write("\r\x1b[K" + line + ("\n" if final else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


# --- the sweep ------------------------------------------------------------------------------

def _connect(client: Any, scheduler: str | None, workers: int | None, timeout: float):
    """(client, cluster, owned): the user's client, one to ``scheduler``, or a LocalCluster."""
    from dask.distributed import Client, LocalCluster

    if client is not None:
        return client, None, False
    if scheduler:
        try:
            c = Client(scheduler, timeout=timeout)
        except (OSError, TimeoutError) as exc:
            raise InputError("--scheduler", "", f"cannot connect to {scheduler} "
                             f"({_one_line(exc)})") from None
        try:
            c.wait_for_workers(1, timeout=timeout)
        except (OSError, TimeoutError):
            c.close()
            raise InputError("--scheduler", "", f"no worker joined {scheduler} within "
                             f"{timeout:g} s") from None
        return c, None, True
    # loopback only; no dashboard, and the scheduler's HTTP routes on a free port
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
        (os.cpu_count() or 1)
    cluster = LocalCluster(n_workers=workers or cores, threads_per_worker=1,
                           processes=True, host="127.0.0.1", dashboard_address=None,
                           scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                           silence_logs=QUIET_LEVEL)
    return Client(cluster), cluster, True


QUIET_LEVEL = logging.ERROR  # distributed's messages shown while a sweep runs its own cluster


@contextmanager
def _quiet_distributed() -> Iterator[None]:
    """Only errors from distributed's loggers reach stderr: the ``distributed`` logger (whose
    children, ``distributed.nanny`` and ``distributed.worker`` among them, inherit its
    level) and its StreamHandlers are set to ERROR, as ``LocalCluster(silence_logs=ERROR)``
    does in the worker processes.  A local cluster's routine warnings ("Worker process
    still alive after 4.0 seconds, killing" when a busy worker is stopped at the end) are
    not the sweep's output."""
    log = logging.getLogger("distributed")
    handlers = [h for h in log.handlers if isinstance(h, logging.StreamHandler)]
    saved = log.level, [h.level for h in handlers]
    log.setLevel(max(log.getEffectiveLevel(), QUIET_LEVEL))
    for h in handlers:
        h.setLevel(max(h.level, QUIET_LEVEL))
    try:
        yield
    finally:
        log.setLevel(saved[0])
        for h, level in zip(handlers, saved[1], strict=True):
            h.setLevel(level)


def check_scheduler(address: str | None) -> None:
    """'tcp://HOST:PORT' (or another Dask protocol, or HOST:PORT); InputError otherwise."""
    if address is None:
        return
    rest = address.split("://", 1)[1] if "://" in address else address
    host, _, port = rest.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError("--scheduler", "", f"expected tcp://HOST:PORT, got {address!r}")


@dataclass
class Plan:
    """A validated sweep, ready to run: the grid, the rows kept from ``out``, the tasks to run."""

    tasks: list[Task]
    keys: dict[tuple, Task]
    done: dict[tuple, dict]  # rows of ``out`` for grid points: not run again
    extra: dict[tuple, dict]  # rows of ``out`` outside the grid: kept in the file as they are
    todo: list[Task]
    out: Path | None
    scheduler: str | None = None
    workers: int | None = None
    progress: bool = False
    connect_timeout: float = 30.0
    lock: Any = None  # the open lock of ``out`` (:func:`_lock_out`), released by execute


def _lock_out(path: Path) -> Any:
    """An exclusive lock on ``.NAME.lock`` beside ``path`` (InputError if another sweep
    holds it): two sweeps on one --out would lose each other's rows."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        return None
    lock_path = path.parent / f".{path.name}.lock"
    for _ in range(3):
        fh = open(lock_path, "a+b")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            raise InputError("--out", "", f"{path}: another folmi sweep is writing this file "
                             f"(lock {lock_path.name}); wait for it or choose another --out"
                             ) from None
        try:  # the holder may have removed the lock file meanwhile: lock the current one
            if os.stat(lock_path).st_ino == os.fstat(fh.fileno()).st_ino:
                return fh, lock_path
        except FileNotFoundError:
            pass
        fh.close()
    raise InputError("--out", "", f"{path}: could not lock {lock_path.name}")


def _unlock_out(lock: Any) -> None:
    if lock is not None:
        fh, lock_path = lock
        Path(lock_path).unlink(missing_ok=True)  # while holding it
        fh.close()


def prepare(
    plants: Any,
    orders: Sequence[int] | str = (0, 1),
    scale: Sequence[float] | str | float = (0.5, 1.0, 1.5),
    alpha: Sequence[float] | str | float | None = None,
    methods: Sequence[str] | str = ("auto",),
    task: str = "design",
    controller: Controller | str | os.PathLike | None = None,
    out: str | os.PathLike | None = None,
    resume: bool = False,
    *,
    samples: int = SAMPLES,
    seed: int = SEED,
    vertex_limit: int = VERTEX_LIMIT,
    scheduler: str | None = None,
    workers: int | None = None,
    options: dict | None = None,
    recheck: dict | None = None,
    progress: bool = False,
    connect_timeout: float = 30.0,
) -> Plan:
    """Validate everything :func:`sweep` takes (InputError) and read ``out`` for ``resume``.

    Nothing is started or written.
    """
    require_dask()
    tasks = build_grid(plants, orders, scale, alpha, methods, task, controller, samples, seed,
                       vertex_limit, options, recheck)
    check_scheduler(scheduler)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise InputError("--workers", "", f"must be an integer >= 1, got {workers!r}")
    if not connect_timeout > 0:
        raise InputError("connect_timeout", "", f"must be > 0, got {connect_timeout!r}")
    out_path = check_out(out) if out is not None else None
    keys = {row_key(t.inputs()): t for t in tasks}
    if len(keys) != len(tasks):
        raise InputError("plants", "", "two grid points have the same inputs")
    done: dict[tuple, dict] = {}
    extra: dict[tuple, dict] = {}
    lock = _lock_out(Path(os.path.realpath(out_path))) if out_path is not None else None
    try:
        if resume and out_path is not None and out_path.exists():
            for row in _read_rows(out_path):
                if row.get("verdict") == "error":  # errors are run again
                    continue
                k = row_key(row)
                (done if k in keys else extra)[k] = row
    except BaseException:
        _unlock_out(lock)
        raise
    todo = [t for k, t in keys.items() if k not in done]
    return Plan(tasks, keys, done, extra, todo, out_path, scheduler, workers, progress,
                connect_timeout, lock)


def execute(plan: Plan, client: Any = None) -> pd.DataFrame:
    """Run the tasks of ``plan`` on Dask; returns the grid's rows (see :func:`sweep`)."""
    t_start = time.perf_counter()
    done, extra, todo, keys = plan.done, plan.extra, plan.todo, plan.keys
    writer = _Writer(plan.out, [*extra.values(), *done.values()])
    new: dict[tuple, dict] = {}
    facts = {"tasks": len(plan.tasks), "ran": 0, "kept": len(done), "errors": 0, "workers": 0,
             "scheduler": "", "cluster": "", "seconds": 0.0}

    def ordered() -> list[dict]:
        rows = {**done, **new}
        return [rows[k] for k in keys if k in rows]

    c = cluster = None
    owned = started = False
    futures: list = []
    quiet = ExitStack()
    try:
        if todo:
            if client is None and not plan.scheduler:  # our own LocalCluster
                quiet.enter_context(_quiet_distributed())
            c, cluster, owned = _connect(client, plan.scheduler, plan.workers,
                                         plan.connect_timeout)
            info = c.scheduler_info()
            facts["workers"] = len(info.get("workers", {}))
            facts["scheduler"] = str(info.get("address", ""))
            facts["cluster"] = "local" if cluster is not None else \
                ("scheduler" if owned else "client")
        writer.start()
        started = True
        bar = _Progress(len(plan.tasks), len(done), plan.progress)
        if todo:
            from dask.distributed import as_completed

            bar.update(len(done), 0)
            token = uuid.uuid4().hex[:8]
            futures = [c.submit(run_task, t, key=f"folmi-sweep-{token}-{t.index}", pure=False)
                       for t in todo]
            by_key = {f.key: t for f, t in zip(futures, todo, strict=True)}
            for fut in as_completed(futures):
                t = by_key[fut.key]
                try:
                    row = fut.result()
                except Exception as exc:  # the worker died, or the task could not run
                    row = _error_row(t, exc)
                fut.release()
                new[row_key(t.inputs())] = row
                facts["ran"] += 1
                facts["errors"] += row["verdict"] == "error"
                writer.add(row)
                bar.update(len(done) + len(new), facts["errors"], final=len(new) == len(todo))
        else:
            bar.update(len(done), 0, final=True)
    finally:
        if c is not None and futures:
            try:
                c.cancel([f for f in futures if not f.done()])
            except Exception:  # the client may already be closing (interrupt)
                pass
        if started:  # nothing is written if the cluster could not be reached
            writer.finish([*extra.values(), *ordered()])
        if owned and c is not None:
            c.close()
        if cluster is not None:
            cluster.close()
        quiet.close()
        _unlock_out(plan.lock)
        plan.lock = None
    df = _frame(ordered())
    facts["errors"] = int((df["verdict"] == "error").sum()) if len(df) else 0
    facts["seconds"] = time.perf_counter() - t_start
    df.attrs["sweep"] = facts
    return df


def sweep(
    plants: Any,
    orders: Sequence[int] | str = (0, 1),
    scale: Sequence[float] | str | float = (0.5, 1.0, 1.5),
    alpha: Sequence[float] | str | float | None = None,
    methods: Sequence[str] | str = ("auto",),
    task: str = "design",
    controller: Controller | str | os.PathLike | None = None,
    client: Any = None,
    out: str | os.PathLike | None = None,
    resume: bool = False,
    *,
    samples: int = SAMPLES,
    seed: int = SEED,
    vertex_limit: int = VERTEX_LIMIT,
    scheduler: str | None = None,
    workers: int | None = None,
    options: dict | None = None,
    recheck: dict | None = None,
    progress: bool = False,
    connect_timeout: float = 30.0,
) -> pd.DataFrame:
    """Run the grid plants × orders × scalings × α × methods as independent Dask tasks.

    Parameters
    ----------
    plants : plant files and/or :class:`~folmi.IntervalPlant` objects (distinct names).
    orders, scale, alpha, methods : lists, or the CLI's strings ("0-2"; "0.5:2:7" = 7 evenly
        spaced values; "0.5,1"). ``scale`` ρ gives the box A0 ± ρΔA, B0 ± ρΔB (0: nominal,
        1: the plant); ``alpha=None`` keeps each plant's α.
    task : "design" (design, then verify), "verify" or "margin" (both need ``controller``,
        whose order is the row's; ``orders`` and ``methods`` are then ignored).
    controller : a :class:`~folmi.Controller` or a controller file.
    client : a ``dask.distributed.Client`` to use (left open). Otherwise ``scheduler``
        (an address such as ``tcp://HOST:PORT``) or a new ``LocalCluster`` of ``workers``
        processes (default: one per core), closed at the end.
    out : .csv or .parquet file written as tasks complete; with ``resume`` the grid points
        already in it (same input columns, not errors) are kept and not run again.
    samples, seed, vertex_limit : verification settings of every task.
    options : more keyword arguments of :func:`folmi.design` (of ``robust_margin`` for the
        margin task).
    recheck : e.g. ``{"samples": 20000, "seed": 987654}``: re-verify every certified design
        with these settings (column ``recheck_verdict``).
    progress : print progress (tasks done / total, ETA) on stderr.
    connect_timeout : seconds to reach ``scheduler`` and for its first worker.

    Returns
    -------
    pandas.DataFrame
        One row per grid point in grid order, columns :data:`COLUMNS`; ``df.attrs["sweep"]``
        holds the run's facts (tasks, ran, kept, errors, workers, seconds).

    Raises
    ------
    folmi.io.InputError
        Bad options, files or output path, before any cluster is started or file written.
    """
    if client is not None and not all(callable(getattr(client, a, None))
                                      for a in ("submit", "cancel")):
        raise TypeError(f"client must be a dask.distributed.Client, got "
                        f"{type(client).__name__}")
    plan = prepare(plants, orders, scale, alpha, methods, task, controller, out, resume,
                   samples=samples, seed=seed, vertex_limit=vertex_limit, scheduler=scheduler,
                   workers=workers, options=options, recheck=recheck, progress=progress,
                   connect_timeout=connect_timeout)
    return execute(plan, client)


# --- the robustness map ---------------------------------------------------------------------

AXES = ("scale", "alpha", "plant", "method", "order")
AXIS_LABELS = {"scale": "uncertainty scaling ρ (A0 ± ρΔA, B0 ± ρΔB)", "alpha": "α",
               "plant": "plant", "method": "method", "order": "controller order n_c"}
VERDICT_COLORS = {"certified": "#2e8b57", "violated": "#c8414b", "inconclusive": "#e8a33d",
                  "none": "#a0a0a0", "error": "#3b3b3b", "": "#d8d8d8"}


def _axis_values(df: pd.DataFrame, axis: str) -> list:
    col = "plant_name" if axis == "plant" else axis
    vals = _unique(df[col].tolist())
    return sorted(vals) if axis in ("scale", "alpha", "order") else vals


def choose_axes(df: pd.DataFrame, x: str | None = None,
                y: str | None = None) -> tuple[str, str, list[str]]:
    """(x, y, facets): the two swept inputs to draw, and the other varying inputs that give
    one panel each (always the order).  Defaults: x the first varying of scale, alpha, plant,
    method; y the next one (plant if nothing else varies)."""
    for name, axis in (("--x", x), ("--y", y)):
        if axis is not None and axis not in AXES:
            raise InputError(name, "", f"unknown axis {axis!r}; available: {', '.join(AXES)}")
    varying = [a for a in AXES if len(_axis_values(df, a)) > 1]
    if "alpha" in varying and "plant" in varying and \
            df.groupby("plant_name")["alpha"].nunique().max() == 1:
        varying.remove("alpha")  # each plant's own α: not a swept input
    if x is None:
        x = next((a for a in varying if a not in ("order", y)), "scale")
    if y is None:
        y = next((a for a in varying if a not in ("order", x)), "plant" if x != "plant"
                 else "scale")
    if x == y:
        raise InputError("--y", "", f"must differ from --x ({x})")
    facets = [a for a in AXES if a not in (x, y) and (a == "order" or a in varying)]
    return x, y, facets


def plot_sweep(
    results: pd.DataFrame | str | os.PathLike,
    x: str | None = None,
    y: str | None = None,
    title: str | None = None,
) -> Figure:
    """The robustness map: verdict (colour) and margin (number, rad) of each grid point over
    two swept inputs, one panel per order (and per other varying input).

    The margin shown is the worst margin (design, verify) or ``lower–upper`` (margin).
    Returns a matplotlib Figure (:func:`folmi.plotting.new_figure`: a pyplot figure, or a
    detached one inside :func:`folmi.plotting.detached_figures`).
    """
    from matplotlib.patches import Patch, Rectangle

    from .plotting import new_figure

    df = read_results(results) if isinstance(results, (str, os.PathLike)) else results
    if len(df) == 0:
        raise InputError(str(results) if not hasattr(results, "columns") else "results", "",
                         "no rows to plot")
    x, y, facets = choose_axes(df, x, y)
    col = {a: ("plant_name" if a == "plant" else a) for a in AXES}
    xs, ys = _axis_values(df, x), _axis_values(df, y)
    names = {v: _label(v) for v in xs + ys}
    if "alpha" not in (x, y, *facets):  # each plant's own α: say it in the plant's label
        own = df.groupby("plant_name")["alpha"].first()
        for v in set(xs + ys) & set(own.index):
            names[v] = f"{_label(v)}\nα = {own[v]:g}"
    groups = list(df.groupby([col[f] for f in facets], sort=True, dropna=False))
    ncols = min(len(groups), max(1, len(_axis_values(df, "order"))), 4)
    nrows = math.ceil(len(groups) / ncols)
    cw, ch = max(3.6, 0.62 * len(xs) + 1.2), max(2.2, 0.5 * len(ys) + 1.2)
    label_w = 0.07 * max(len(t) for n in ys for t in names[n].split("\n")) + 0.8
    fig = new_figure((cw * ncols + label_w, ch * nrows + 1.0))
    axes = fig.subplots(nrows, ncols, sharey=True, squeeze=False)
    annotate = len(xs) * len(ys) <= 160
    fontsize = 8 if len(xs) <= 8 else 6.5
    seen: set[str] = set()
    for i, ax in enumerate(axes.flat):
        if i >= len(groups):
            ax.set_visible(False)
            continue
        values, g = groups[i]
        values = values if isinstance(values, tuple) else (values,)
        for _, r in g.iterrows():
            xi, yi = xs.index(r[col[x]]), ys.index(r[col[y]])
            verdict = str(r["verdict"])
            seen.add(verdict if verdict in VERDICT_COLORS else "")
            color = VERDICT_COLORS.get(verdict, VERDICT_COLORS[""])
            ax.add_patch(Rectangle((xi - 0.5, yi - 0.5), 1, 1, facecolor=color,
                                   edgecolor="white", linewidth=1.5))
            if not annotate:
                continue
            if r["task"] == "margin" and not _is_missing(r["margin_lower"]):
                text = f"{r['margin_lower']:.2g}–{r['margin_upper']:.2g}"
            elif not _is_missing(r["worst_margin"]):
                text = f"{r['worst_margin']:+.3f}"
            else:
                text = {"none": "no K", "error": "error"}.get(verdict, "")
            dark = verdict in ("certified", "violated", "error")
            ax.text(xi, yi, text, ha="center", va="center", fontsize=fontsize,
                    color="white" if dark else "black")
        ax.set_xlim(-0.5, len(xs) - 0.5)
        top_down = y in ("plant", "method")  # the first plant on top
        ax.set_ylim((len(ys) - 0.5, -0.5) if top_down else (-0.5, len(ys) - 0.5))
        numeric = x in ("scale", "alpha", "order")
        ax.set_xticks(range(len(xs)), [names[v] for v in xs], rotation=0 if numeric else 30,
                      ha="center" if numeric else "right")
        ax.set_yticks(range(len(ys)), [names[v] for v in ys])
        ax.tick_params(length=0)
        ax.set_xlabel(AXIS_LABELS[x])
        if i % ncols == 0:
            ax.set_ylabel(AXIS_LABELS[y])
        ax.set_title(", ".join(_facet_label(f, v) for f, v in zip(facets, values, strict=True)),
                     fontsize=10)
        for side in ax.spines.values():
            side.set_visible(False)
    what = "margin lower–upper" if set(df["task"]) == {"margin"} else \
        "worst margin min|arg λ| − απ/2 (rad)"
    fixed = []  # the inputs that are the same in every cell
    shown = (x, y, *facets)
    for axis in ("plant", "alpha", "scale", "method"):
        vals = _axis_values(df, axis)
        if axis not in shown and len(vals) == 1 and vals[0] != "" and \
                not (axis == "alpha" and "plant" in shown):
            fixed.append(_facet_label(axis, vals[0]) if axis != "alpha" else
                         f"α = {vals[0]:g}")
    head = f"folmi sweep ({', '.join(_unique(df['task']))})" + \
        (f": {', '.join(fixed)}" if fixed else "")
    fig.suptitle(title or f"{head}\nverdict (colour) and {what}", fontsize=10.5)
    handles = [Patch(facecolor=VERDICT_COLORS[v], label=v if v != "none" else
                     "no controller") for v in VERDICT_COLORS if v in seen and v]
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=len(handles),
                   frameon=False, fontsize=9)
    return fig


def _label(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.4g}"
    text = str(v)
    return text if len(text) <= 32 else text[:30] + "…"


def _facet_label(axis: str, v: Any) -> str:
    if axis == "order":
        return f"n_c = {v}"
    if axis == "plant":
        return _label(v)
    if axis == "scale":
        return f"ρ = {_label(v)}"
    return f"{axis} {_label(v)}" if v != "" else f"{axis} -"


sys.modules[__name__].__class__ = _CallableModule  # folmi.sweep(...) runs sweep()
