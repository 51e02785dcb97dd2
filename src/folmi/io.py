"""Plant and controller files (TOML or JSON), JSON results, atomic writes.

Every problem with an input file raises :class:`InputError`, whose message is one line:
``FILE: KEY: problem``.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from . import validate
from .errors import InputError
from .models import Controller, IntervalMatrix, IntervalPlant

__all__ = [
    "InputError",
    "load_plant",
    "read_mapping",
    "load_controller",
    "plant_from_dict",
    "controller_from_dict",
    "write_text_atomic",
    "write_json_atomic",
    "to_jsonable",
    "dump_controller_toml",
    "dump_plant_toml",
]

PLANT_KEYS = {"name", "alpha", "A", "B", "C", "description"}
INTERVAL_KEYS = {"lower", "upper"}
CONTROLLER_KEYS = {"order", "A_C", "B_C", "C_C", "D_C", "name", "description"}


def read_mapping(path: str | os.PathLike) -> dict:
    """The top-level table of a .toml or .json file, or InputError (one line)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise InputError(str(path), "", f"cannot read file ({exc.strerror or exc})") from None
    suffix = p.suffix.lower()
    try:
        if suffix == ".json":
            data = json.loads(raw.decode("utf-8"))
        elif suffix == ".toml":
            data = tomllib.loads(raw.decode("utf-8"))
        else:
            raise InputError(str(path), "", "unknown file type (use .toml or .json)")
    except UnicodeDecodeError:
        raise InputError(str(path), "", "file is not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise InputError(str(path), "", f"malformed JSON: {exc.msg} at line {exc.lineno}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(str(path), "", f"malformed TOML: {exc}") from None
    if not isinstance(data, dict):
        raise InputError(str(path), "", "expected a table/object at the top level")
    return data


def _finite(x: int | float) -> bool:
    """math.isfinite, but False (not OverflowError) for a JSON integer beyond float range."""
    try:
        return math.isfinite(x)
    except OverflowError:
        return False


def _short(x: Any) -> str:
    text = repr(x)
    return text if len(text) <= 24 else text[:20] + "..."


def _matrix(value: Any, src: str, key: str, allow_empty: bool = False) -> np.ndarray:
    """A finite real 2-D matrix given as a list of rows."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [[value]]
    if not isinstance(value, list) or not all(isinstance(r, list) for r in value):
        raise InputError(src, key, "expected a matrix as a list of rows, e.g. [[1.0, 2.0]]")
    if not value:
        if allow_empty:
            return np.zeros((0, 0))
        raise InputError(src, key, "matrix is empty")
    widths = {len(r) for r in value}
    if len(widths) != 1:
        raise InputError(src, key, f"rows have different lengths {sorted(widths)}")
    if widths == {0} and not allow_empty:
        raise InputError(src, key, "matrix has no columns")
    for r in value:
        for x in r:
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise InputError(src, key, f"non-numeric entry {x!r}")
            if not _finite(x):
                raise InputError(src, key, f"non-finite entry {_short(x)} (NaN, Inf or too large)")
    return np.array(value, dtype=float).reshape(len(value), widths.pop())


def _unknown(data: dict, allowed: set, src: str, prefix: str = "") -> None:
    extra = sorted(set(data) - allowed)
    if extra:
        allowed_list = ", ".join(sorted(allowed))
        raise InputError(src, prefix + extra[0], f"unknown key (allowed: {allowed_list})")


def _interval(value: Any, src: str, key: str) -> IntervalMatrix:
    if isinstance(value, dict):
        _unknown(value, INTERVAL_KEYS, src, key + ".")
        for sub in ("lower", "upper"):
            if sub not in value:
                raise InputError(src, f"{key}.{sub}", "missing key")
        lo = _matrix(value["lower"], src, f"{key}.lower")
        hi = _matrix(value["upper"], src, f"{key}.upper")
        if lo.shape != hi.shape:
            raise InputError(src, key, f"lower is {lo.shape[0]}x{lo.shape[1]} but upper is "
                             f"{hi.shape[0]}x{hi.shape[1]}")
        bad = np.argwhere(lo > hi)
        if bad.size:
            i, j = bad[0]
            raise InputError(src, key, f"lower > upper at entry ({i + 1}, {j + 1}): "
                             f"{lo[i, j]} > {hi[i, j]}")
        return IntervalMatrix(lo, hi)
    return IntervalMatrix.certain(_matrix(value, src, key))


def plant_from_dict(data: dict, src: str = "<plant>") -> IntervalPlant:
    """Build and validate an IntervalPlant from the plant-file structure (interface.md)."""
    _unknown(data, PLANT_KEYS, src)
    for key in ("alpha", "A", "B", "C"):
        if key not in data:
            raise InputError(src, key, "missing key")
    try:
        alpha = validate.alpha(data["alpha"])
    except (TypeError, ValueError) as exc:
        raise InputError(src, "alpha", str(exc).removeprefix("alpha ")) from None
    name = data.get("name", "")
    if not isinstance(name, str):
        raise InputError(src, "name", "expected a string")
    A = _interval(data["A"], src, "A")
    B = _interval(data["B"], src, "B")
    C = _matrix(data["C"], src, "C")
    try:
        return IntervalPlant(alpha, A, B, C, name or Path(src).stem)
    except (TypeError, ValueError) as exc:  # sizes: the model's own checks
        key = str(exc).split(" ", 1)[0]
        key = key if key in PLANT_KEYS else ""
        raise InputError(src, key, str(exc).removeprefix(key).strip()) from None


def load_plant(path: str | os.PathLike) -> IntervalPlant:
    """Read a plant file (.toml or .json)."""
    return plant_from_dict(read_mapping(path), str(path))


def controller_from_dict(
    data: dict, src: str = "<controller>", plant: IntervalPlant | None = None
) -> Controller:
    """Build and validate a Controller; if ``plant`` is given, check that its sizes fit."""
    if "controller" in data and isinstance(data["controller"], dict):  # a design JSON result
        data = data["controller"]
    _unknown(data, CONTROLLER_KEYS, src)
    if "D_C" not in data:
        raise InputError(src, "D_C", "missing key")
    D = _matrix(data["D_C"], src, "D_C")
    order = data.get("order")
    if order is None:
        order = len(_matrix(data["A_C"], src, "A_C", allow_empty=True)) if "A_C" in data else 0
    if isinstance(order, bool) or not isinstance(order, int) or order < 0:
        raise InputError(src, "order", f"must be an integer >= 0, got {order!r}")
    l, m = D.shape
    if order == 0:
        for key in ("A_C", "B_C", "C_C"):
            if key in data and np.size(_matrix(data[key], src, key, allow_empty=True)) and \
                    np.any(_matrix(data[key], src, key, allow_empty=True)):
                raise InputError(src, key, "must be empty or zero for order = 0")
        ctrl = Controller.static(D)
    else:
        mats = {}
        for key in ("A_C", "B_C", "C_C"):
            if key not in data:
                raise InputError(src, key, f"missing key (required for order = {order})")
            mats[key] = _matrix(data[key], src, key)
        want = {"A_C": (order, order), "B_C": (order, m), "C_C": (l, order)}
        for key, shape in want.items():
            if mats[key].shape != shape:
                got = mats[key].shape
                raise InputError(src, key, f"must be {shape[0]}x{shape[1]} for order {order} with "
                                 f"D_C {l}x{m}, got {got[0]}x{got[1]}")
        ctrl = Controller(mats["A_C"], mats["B_C"], mats["C_C"], D)
    if plant is not None:
        try:
            ctrl.check_fits(plant)
        except ValueError as exc:
            raise InputError(src, "D_C", str(exc)) from None
    return ctrl


def load_controller(path: str | os.PathLike, plant: IntervalPlant | None = None) -> Controller:
    """Read a controller file (.toml or .json, or the JSON written by ``folmi design``)."""
    return controller_from_dict(read_mapping(path), str(path), plant)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write text to path atomically (temporary file in the same folder, then rename)."""
    p = Path(path)
    directory = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=directory)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a plain open() would honour the umask
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays, complex numbers ([re, im]) and non-finite floats."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (complex, np.complexfloating)):
        return [to_jsonable(float(obj.real)), to_jsonable(float(obj.imag))]
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    return obj


def write_json_atomic(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented JSON, atomically."""
    write_text_atomic(path, json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n")


def _toml_string(text: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters escaped."""
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or 0x7F <= ord(ch) < 0xA0:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_matrix(M: np.ndarray) -> str:
    return "[" + ", ".join("[" + ", ".join(repr(float(x)) for x in row) + "]" for row in M) + "]"


def dump_plant_toml(plant: IntervalPlant, comment: str = "") -> str:
    """A plant file (TOML) that :func:`load_plant` reads back exactly."""
    lines = [f"# {c}" for c in comment.splitlines()] if comment else []
    lines += [f"name = {_toml_string(plant.name)}", f"alpha = {plant.alpha!r}",
              f"C = {_toml_matrix(plant.C)}"]
    for key in ("A", "B"):
        M = getattr(plant, key)
        lines += ["", f"[{key}]", f"lower = {_toml_matrix(M.lower)}",
                  f"upper = {_toml_matrix(M.upper)}"]
    return "\n".join(lines) + "\n"


def dump_controller_toml(ctrl: Controller, comment: str = "") -> str:
    """A controller file (TOML) that :func:`load_controller` reads back exactly."""
    lines = [f"# {c}" for c in comment.splitlines()] if comment else []
    lines.append(f"order = {ctrl.order}")
    if ctrl.order:
        for key in ("A_C", "B_C", "C_C"):
            lines.append(f"{key} = {_toml_matrix(getattr(ctrl, key))}")
    lines.append(f"D_C = {_toml_matrix(ctrl.D_C)}")
    return "\n".join(lines) + "\n"
