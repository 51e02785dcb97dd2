"""Plant and controller files (TOML or JSON), JSON results, atomic writes.

Every problem with an input file raises :class:`InputError`, whose message is one line:
``FILE: KEY: problem``.  Readers take regular files only, of at most 16 MB, and refuse
nesting beyond 256 levels, integers beyond 4300 digits, entries beyond 1e150 and repeated
JSON keys (folmi.defaults).  Writers replace regular files atomically and write character
devices and FIFOs in place; :func:`output_problem` says, before anything is computed,
why a path could not be written.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import stat
import sys
import tempfile
import tomllib
from decimal import Decimal
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from . import validate
from .defaults import MAX_ENTRY, MAX_FILE_BYTES, MAX_NESTING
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
    "write_bytes_atomic",
    "write_json_atomic",
    "write_files_atomic",
    "output_problem",
    "read_limited",
    "to_jsonable",
    "dump_controller_toml",
    "dump_plant_toml",
]

PLANT_KEYS = {"name", "alpha", "A", "B", "C", "description"}
INTERVAL_KEYS = {"lower", "upper", "nominal", "relative", "radius"}
CONTROLLER_KEYS = {"order", "A_C", "B_C", "C_C", "D_C", "name", "description"}


_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def read_limited(path: str | os.PathLike, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes, or InputError (one line).

    FIFOs, devices (also behind a symlink, e.g. to /dev/zero), sockets and folders are
    refused before they are opened, so reading never blocks or runs without end.
    """
    src = str(path)
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(src, "", f"is {_kind(st.st_mode)}, not a regular file")
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
        try:
            st = os.fstat(fd)  # the file opened, not the one stat-ed before (a swap in between)
            if not stat.S_ISREG(st.st_mode):
                raise InputError(src, "", f"is {_kind(st.st_mode)}, not a regular file")
            if st.st_size > limit:
                raise InputError(src, "", f"file too large ({st.st_size:,} bytes; at most "
                                 f"{limit // 2**20} MB)")
            chunks, size = [], 0
            while size <= limit:  # st_size may lie (a growing file): read at most limit + 1
                chunk = os.read(fd, min(1 << 20, limit + 1 - size))
                if not chunk:
                    break
                chunks.append(chunk)
                size += len(chunk)
        finally:
            os.close(fd)
    except OSError as exc:
        raise InputError(src, "", f"cannot read file ({exc.strerror or exc})") from None
    except (TypeError, ValueError) as exc:  # a path with a NUL byte, or not a path at all
        if isinstance(exc, InputError):
            raise
        raise InputError(src, "", f"not a usable file name ({exc})") from None
    if size > limit:
        raise InputError(src, "", f"file too large (more than {limit // 2**20} MB)")
    return b"".join(chunks)


class _DuplicateKey(ValueError):
    def __init__(self, key: str):
        super().__init__(key)
        self.key = key


def _json_object(pairs: list[tuple[str, Any]]) -> dict:
    """object_pairs_hook: a JSON object, refusing a repeated key (TOML refuses them too)."""
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


def _depth_problem(data: Any, limit: int = MAX_NESTING) -> str | None:
    """The key path of the first value nested deeper than ``limit``, or None (iterative)."""
    stack = [(data, 1, "")]
    while stack:
        value, depth, where = stack.pop()
        if not isinstance(value, dict | list):
            continue
        if depth > limit:
            return (where if len(where) <= 60 else where[:56] + "...") or "(top level)"
        items = value.items() if isinstance(value, dict) else enumerate(value)
        for k, v in items:
            if isinstance(v, dict | list):
                stack.append((v, depth + 1, f"{where}.{k}" if isinstance(k, str) and where
                              else f"{where}[{k}]" if not isinstance(k, str) else str(k)))
    return None


def read_mapping(path: str | os.PathLike, exact: bool = False) -> dict:
    """The top-level table of a .toml or .json file, or InputError (one line).

    Only regular files of at most 16 MB are read (:func:`read_limited`); nesting deeper
    than 256 levels, integers with more than 4300 digits and (JSON) repeated keys are
    refused.  With ``exact``, numbers with a fraction or exponent are read as
    :class:`decimal.Decimal` (exactly as written) instead of float.
    """
    if not isinstance(path, str | os.PathLike):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    src = str(path)
    suffix = Path(path).suffix.lower()
    if suffix not in (".json", ".toml"):
        raise InputError(src, "", "unknown file type (use .toml or .json)")
    raw = read_limited(path)
    try:
        text = raw.decode("utf-8")
        if text.startswith("\ufeff"):
            raise InputError(src, "", "the file starts with a byte-order mark (BOM): save it "
                             "as UTF-8 without BOM")
        pf = Decimal if exact else float
        if suffix == ".json":
            data = json.loads(text, object_pairs_hook=_json_object, parse_float=pf,
                              parse_constant=_json_constant)
        else:
            data = tomllib.loads(text, parse_float=pf)
    except UnicodeDecodeError:
        raise InputError(src, "", "file is not UTF-8 text") from None
    except _DuplicateKey as exc:
        raise InputError(src, exc.key, "duplicate key (each key may appear once)") from None
    except json.JSONDecodeError as exc:
        raise InputError(src, "", f"malformed JSON: {exc.msg} at line {exc.lineno}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(src, "", f"malformed TOML: {exc}") from None
    except RecursionError:
        raise InputError(src, "", f"nested too deeply (at most {MAX_NESTING} levels of "
                         "tables and arrays)") from None
    except ValueError as exc:  # the parsers' int(): more than sys.get_int_max_str_digits()
        if "digits" not in str(exc):
            raise InputError(src, "", f"malformed file: {exc}") from None
        raise InputError(src, "", f"a number with more than {sys.get_int_max_str_digits()} "
                         "digits") from None
    if not isinstance(data, dict):
        raise InputError(src, "", "expected a table/object at the top level")
    where = _depth_problem(data)
    if where is not None:
        raise InputError(src, where, f"nested too deeply (at most {MAX_NESTING} levels of "
                         "tables and arrays)")
    return data


def _json_constant(name: str) -> float:
    """NaN, Infinity and -Infinity in JSON (not JSON, but Python writes them): as floats, so
    the readers refuse them with a clear message."""
    return float(name)


def _finite(x: int | float | Decimal) -> bool:
    """math.isfinite, but False (not OverflowError) for a number beyond the float range."""
    try:
        if isinstance(x, Decimal):
            return x.is_finite() and math.isfinite(float(x))
        return math.isfinite(x)
    except OverflowError:
        return False


def _is_number(x: Any) -> bool:
    return not isinstance(x, bool) and isinstance(x, int | float | Decimal)


def _short(x: Any) -> str:
    if isinstance(x, int) and not isinstance(x, bool) and x.bit_length() > 64:
        return f"(an integer of about {int(x.bit_length() * 0.30103)} digits)"
    text = repr(x)
    return text if len(text) <= 24 else text[:20] + "..."


def _matrix(value: Any, src: str, key: str, allow_empty: bool = False) -> np.ndarray:
    """A finite real 2-D matrix given as a list of rows (the nearest doubles)."""
    return _qmatrix(value, src, key, allow_empty)[0]


def _qmatrix(value: Any, src: str, key: str,
             allow_empty: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_matrix` and the same matrix exactly as written (object array of Fraction)."""
    if _is_number(value):
        value = [[value]]
    if not isinstance(value, list) or not all(isinstance(r, list) for r in value):
        raise InputError(src, key, "expected a matrix as a list of rows, e.g. [[1.0, 2.0]]")
    if not value:
        if allow_empty:
            return np.zeros((0, 0)), np.zeros((0, 0), dtype=object)
        raise InputError(src, key, "matrix is empty")
    widths = {len(r) for r in value}
    if len(widths) != 1:
        raise InputError(src, key, f"rows have different lengths {sorted(widths)}")
    if widths == {0} and not allow_empty:
        raise InputError(src, key, "matrix has no columns")
    for r in value:
        for x in r:
            if not _is_number(x):
                raise InputError(src, key, f"non-numeric entry {_short(x)}")
            if not _finite(x):
                raise InputError(src, key, f"non-finite entry {_short(x)} (NaN, Inf or too large)")
            if abs(float(x)) > MAX_ENTRY:  # 1e150 as written is the double 1e150
                raise InputError(src, key, f"entry {float(x):.3g} too large (|entry| <= "
                                 f"{MAX_ENTRY:.0e}: larger values overflow double precision)")
    shape = (len(value), widths.pop())
    q = np.empty(shape, dtype=object)
    for i, r in enumerate(value):
        for j, x in enumerate(r):
            q[i, j] = Fraction(x)  # exact for int, Decimal and float
    return np.array([[float(x) for x in r] for r in value], dtype=float).reshape(shape), q


def _unknown(data: dict, allowed: set, src: str, prefix: str = "") -> None:
    extra = sorted(str(k) for k in set(data) - allowed)
    if extra:
        allowed_list = ", ".join(sorted(allowed))
        raise InputError(src, prefix + extra[0], f"unknown key (allowed: {allowed_list})")


def _interval(value: Any, src: str, key: str) -> IntervalMatrix:
    if isinstance(value, dict):
        _unknown(value, INTERVAL_KEYS, src, key + ".")
        if "nominal" in value:
            return _nominal_interval(value, src, key)
        for sub in ("lower", "upper"):
            if sub not in value:
                raise InputError(src, f"{key}.{sub}", "missing key")
        lo, qlo = _qmatrix(value["lower"], src, f"{key}.lower")
        hi, qhi = _qmatrix(value["upper"], src, f"{key}.upper")
        if lo.shape != hi.shape:
            raise InputError(src, key, f"lower is {lo.shape[0]}x{lo.shape[1]} but upper is "
                             f"{hi.shape[0]}x{hi.shape[1]}")
        bad = np.argwhere(qlo > qhi)  # exactly as written
        if bad.size:
            i, j = bad[0]
            raise InputError(src, key, f"lower > upper at entry ({i + 1}, {j + 1}): "
                             f"{_exact_text(qlo[i, j])} > {_exact_text(qhi[i, j])}")
        return IntervalMatrix.from_exact(qlo, qhi)
    _, q = _qmatrix(value, src, key)
    return IntervalMatrix.from_exact(q, q)


def _exact_text(q: Fraction) -> str:
    from .exactnum import decimal_string

    text = decimal_string(q)
    return text if len(text) <= 24 else f"{float(q):.17g}"


def _nominal_interval(value: dict, src: str, key: str) -> IntervalMatrix:
    """``nominal`` with ``relative`` (a number or a matrix: radius = relative·|nominal|) or
    ``radius`` (absolute); the bounds exactly, in rationals from the decimals as written."""
    from .interop import _box

    extra = sorted({"lower", "upper"} & set(value))
    if extra:
        raise InputError(src, f"{key}.{extra[0]}", "give either lower/upper or nominal with "
                         "relative or radius, not both")
    kinds = [k for k in ("relative", "radius") if k in value]
    if len(kinds) != 1:
        raise InputError(src, key, "nominal needs exactly one of relative or radius")
    _, nom = _qmatrix(value["nominal"], src, f"{key}.nominal")
    raw = value[kinds[0]]
    if _is_number(raw):
        if not _finite(raw):
            raise InputError(src, f"{key}.{kinds[0]}", f"non-finite value {_short(raw)}")
        fac = np.full(nom.shape, Fraction(raw), dtype=object)
    else:
        _, fac = _qmatrix(raw, src, f"{key}.{kinds[0]}")
        if fac.shape != nom.shape:
            raise InputError(src, f"{key}.{kinds[0]}", f"must be {nom.shape[0]}x{nom.shape[1]} "
                             f"like nominal, got {fac.shape[0]}x{fac.shape[1]}")
    if np.any(fac < 0):
        raise InputError(src, f"{key}.{kinds[0]}", "must be >= 0")
    try:
        return _box(nom, fac, relative=kinds[0] == "relative")
    except (ValueError, OverflowError) as exc:
        raise InputError(src, f"{key}.{kinds[0]}", str(exc)) from None


def _mapping(data: Any, src: Any, what: str) -> str:
    """TypeError unless ``data`` is a dict (a file's table) and ``src`` a string."""
    if not isinstance(data, dict):
        raise TypeError(f"data must be a dict (the {what} file's table), got "
                        f"{type(data).__name__}")
    if not isinstance(src, str):
        raise TypeError(f"src must be a string (the file name), got {type(src).__name__}")
    return src


def _string(data: dict, key: str, src: str) -> str:
    value = data.get(key, "")
    if not isinstance(value, str):
        raise InputError(src, key, f"expected a string, got {_type_name(value)}")
    return value


def _type_name(value: Any) -> str:
    return {dict: "a table", list: "an array", bool: "a boolean", int: "an integer",
            float: "a number"}.get(type(value), type(value).__name__)


def plant_from_dict(data: dict, src: str = "<plant>") -> IntervalPlant:
    """Build and validate an IntervalPlant from the plant-file structure."""
    src = _mapping(data, src, "plant")
    _unknown(data, PLANT_KEYS, src)
    for key in ("alpha", "A", "B", "C"):
        if key not in data:
            _misplaced(data, key, src)
            raise InputError(src, key, "missing key")
    raw_alpha = data["alpha"]
    try:
        if not _is_number(raw_alpha) or not _finite(raw_alpha):
            raise ValueError(f"must be a finite real number, got {_short(raw_alpha)}")
        alpha = validate.alpha(float(raw_alpha))
    except (TypeError, ValueError) as exc:
        raise InputError(src, "alpha", str(exc).removeprefix("alpha ")) from None
    name = _string(data, "name", src)
    _string(data, "description", src)
    A = _interval(data["A"], src, "A")
    B = _interval(data["B"], src, "B")
    C, qC = _qmatrix(data["C"], src, "C")
    try:
        return IntervalPlant(alpha, A, B, C, name or Path(src).stem, qC, Fraction(raw_alpha))
    except (TypeError, ValueError) as exc:  # sizes: the model's own checks
        key = str(exc).split(" ", 1)[0]
        key = key if key in PLANT_KEYS else ""
        raise InputError(src, key, str(exc).removeprefix(key).strip()) from None


def _misplaced(data: dict, key: str, src: str) -> None:
    """InputError if the missing top-level ``key`` sits inside a table: in TOML every key
    after a ``[A]`` header belongs to that table, a common slip when C or B follows it."""
    for table, value in data.items():
        if isinstance(value, dict) and key in value:
            raise InputError(src, f"{table}.{key}", f"unknown key (in TOML, keys after the "
                             f"[{table}] header belong to that table: write {key} = ... "
                             "before the first [table], or as its own [" + key + "] table)")


def load_plant(path: str | os.PathLike) -> IntervalPlant:
    """Read a plant file (.toml or .json); its numbers are the decimals as written."""
    return plant_from_dict(read_mapping(path, exact=True), str(path))


def controller_from_dict(
    data: dict, src: str = "<controller>", plant: IntervalPlant | None = None
) -> Controller:
    """Build and validate a Controller; if ``plant`` is given, check that its sizes fit."""
    src = _mapping(data, src, "controller")
    if plant is not None and not isinstance(plant, IntervalPlant):
        raise TypeError(f"plant must be an IntervalPlant or None, got {type(plant).__name__}")
    if "controller" in data and isinstance(data["controller"], dict):  # a design JSON result
        data = data["controller"]
    _unknown(data, CONTROLLER_KEYS, src)
    for key in ("name", "description"):
        _string(data, key, src)
    if "D_C" not in data:
        raise InputError(src, "D_C", "missing key")
    D, qD = _qmatrix(data["D_C"], src, "D_C")
    order = data.get("order")
    if order is None:
        order = len(_matrix(data["A_C"], src, "A_C", allow_empty=True)) if "A_C" in data else 0
    if isinstance(order, bool) or not isinstance(order, int) or order < 0:
        raise InputError(src, "order", f"must be an integer >= 0, got {_short(order)}")
    l, m = D.shape
    if order == 0:
        for key in ("A_C", "B_C", "C_C"):
            if key in data and np.size(_matrix(data[key], src, key, allow_empty=True)) and \
                    np.any(_matrix(data[key], src, key, allow_empty=True)):
                raise InputError(src, key, "must be empty or zero for order = 0")
        ctrl = Controller(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((l, 0)), D, qD)
    else:
        mats, qs = {}, {}
        for key in ("A_C", "B_C", "C_C"):
            if key not in data:
                raise InputError(src, key, f"missing key (required for order = {order})")
            mats[key], qs[key] = _qmatrix(data[key], src, key)
        want = {"A_C": (order, order), "B_C": (order, m), "C_C": (l, order)}
        for key, shape in want.items():
            if mats[key].shape != shape:
                got = mats[key].shape
                raise InputError(src, key, f"must be {shape[0]}x{shape[1]} for order {order} with "
                                 f"D_C {l}x{m}, got {got[0]}x{got[1]}")
        ctrl = Controller(mats["A_C"], mats["B_C"], mats["C_C"], D,
                          np.block([[qD, qs["C_C"]], [qs["B_C"], qs["A_C"]]]))
    if plant is not None:
        try:
            ctrl.check_fits(plant)
        except ValueError as exc:
            raise InputError(src, "D_C", str(exc)) from None
    return ctrl


def load_controller(path: str | os.PathLike, plant: IntervalPlant | None = None) -> Controller:
    """Read a controller file (.toml or .json, or the JSON written by ``folmi design``)."""
    return controller_from_dict(read_mapping(path, exact=True), str(path), plant)


_FS_IOC_GETFLAGS = 0x80086601  # Linux: the inode flags of chattr / lsattr
_FS_IMMUTABLE_FL, _FS_APPEND_FL = 0x10, 0x20


def _inode_flags(path: str | os.PathLike) -> int:
    """chattr flags of a regular file (0 where unknown: not Linux, no support)."""
    try:
        import fcntl

        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        try:
            buf = fcntl.ioctl(fd, _FS_IOC_GETFLAGS, b"\0" * 8)
        finally:
            os.close(fd)
        return int.from_bytes(buf[:4], sys.byteorder)  # the kernel reads and writes an int
    except (ImportError, OSError):
        return 0


def output_problem(path: str | os.PathLike) -> str | None:
    """Why ``path`` cannot be written by :func:`write_text_atomic`, or None if it can.

    Checked without writing anything: the target is not a folder, a block device or a
    socket; a FIFO or character device (written in place) is writable; a regular file (or
    the new file) lives in an existing folder that can take a new file (writable, not on a
    read-only file system, some space free) and is itself neither read-only nor immutable
    nor append-only (replacing it would fail).  Symbolic links are followed.
    """
    text = os.fspath(path)
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if not text:
        return "empty file name"
    if "\0" in text:
        return "file name contains a NUL character"
    try:
        st = os.stat(text)
    except FileNotFoundError:
        st = None
    except OSError as exc:  # ELOOP, ENOTDIR, ENAMETOOLONG, EACCES ...
        return exc.strerror or str(exc)
    if st is not None:
        mode = st.st_mode
        if stat.S_ISDIR(mode):
            return "is a folder"
        if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
            return None if os.access(text, os.W_OK) else f"{_kind(mode)} that is not writable"
        if not stat.S_ISREG(mode):
            return f"is {_kind(mode)}: only regular files, FIFOs and character devices are " \
                   "written"
        if not os.access(text, os.W_OK):
            return "file is not writable (read-only permissions, file system or immutable)"
        flags = _inode_flags(text)
        if flags & (_FS_IMMUTABLE_FL | _FS_APPEND_FL):
            return f"file is {'immutable' if flags & _FS_IMMUTABLE_FL else 'append-only'} " \
                   "(chattr): it cannot be replaced"
    target = Path(os.path.realpath(text))
    parent = target.parent
    if not parent.is_dir():
        return f"folder {str(Path(text).parent)!r} does not exist"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"folder {str(parent)!r} is not writable (permissions or read-only file system)"
    try:
        vfs = os.statvfs(parent)
        if vfs.f_bavail * vfs.f_frsize < 64 * 1024 and (os.geteuid() != 0
                                                        or vfs.f_bfree * vfs.f_frsize < 64 * 1024):
            return f"no space left on the device of {str(parent)!r}"
    except (AttributeError, OSError):
        pass
    return None


def _write_in_place(path: str, data: bytes, mode: int) -> None:
    """Write to a character device or FIFO without replacing it; a FIFO needs a reader.
    A reader that closes early is an OSError (EPIPE) naming ``path``."""
    flags = os.O_WRONLY | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        if exc.errno == errno.ENXIO and stat.S_ISFIFO(mode):
            raise OSError(errno.ENXIO, "FIFO (named pipe) has no reader", path) from None
        raise
    try:
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)  # writes may wait for the reader, the open did not
        view = memoryview(data)
        try:
            while view:
                view = view[os.write(fd, view):]
        except BrokenPipeError:  # the reader went away: name the file, not standard output
            raise OSError(errno.EPIPE, f"the FIFO's reader closed it after "
                          f"{len(data) - len(view):,} of {len(data):,} bytes: the output is "
                          "incomplete", path) from None
    finally:
        os.close(fd)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write text (UTF-8) to ``path`` with :func:`write_bytes_atomic`."""
    write_bytes_atomic(path, text.encode("utf-8", "surrogateescape"))


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path``: a regular file atomically (a temporary file in the same
    folder, then rename), through a symbolic link to its target; a character device
    (``/dev/null``, a terminal) or FIFO in place, never replaced.  Anything else (a
    folder, a block device, a socket) is refused with OSError, and so is every write
    error, with nothing left behind."""
    write_files_atomic([(path, data)])


def _stage(name: str, data: bytes) -> tuple[str, Path] | None:
    """Write ``data`` to a temporary file beside the regular file ``name`` (None: ``name``
    is a character device or FIFO, written in place later)."""
    try:
        st = os.stat(name)
    except FileNotFoundError:
        st = None
    if st is not None and (stat.S_ISCHR(st.st_mode) or stat.S_ISFIFO(st.st_mode)):
        return None
    if st is not None and not stat.S_ISREG(st.st_mode):
        code = errno.EISDIR if stat.S_ISDIR(st.st_mode) else errno.EINVAL
        raise OSError(code, f"is {_kind(st.st_mode)}, not a regular file", name)
    p = Path(os.path.realpath(name))  # a symbolic link: replace its target, keep the link
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    umask = os.umask(0)
    os.umask(umask)
    try:
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), 0o666 & ~umask)  # mkstemp makes 0600; open() honours umask
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return tmp, p


@contextlib.contextmanager
def _naming(name: str):
    """Re-raise an OSError with ``name`` (the target, not a temporary file) as its file."""
    try:
        yield
    except OSError as exc:
        if exc.filename == name:
            raise
        raise OSError(exc.errno, exc.strerror or str(exc), name) from None


def write_files_atomic(files: list[tuple[str | os.PathLike, bytes]]) -> None:
    """Write several files all together or not at all (as far as the system allows).

    Every regular file is first written to a temporary file beside it; then the character
    devices and FIFOs are written in place; then the temporary files are renamed over
    their targets.  An error before the renames (a full disk, a FIFO without a reader)
    leaves every target as it was and no temporary file behind; OSError names the file.
    """
    staged: list[tuple[str, Path]] = []
    try:
        in_place = []
        for path, data in files:
            name = os.fsdecode(os.fspath(path))
            with _naming(name):
                tmp = _stage(name, data)
            if tmp is None:
                in_place.append((name, data))
            else:
                staged.append(tmp)
        for name, data in in_place:
            with _naming(name):
                _write_in_place(name, data, os.stat(name).st_mode)
        while staged:
            tmp, p = staged[0]
            try:  # the target may have changed since the check: never rename over a non-file
                now = os.lstat(p)
            except FileNotFoundError:
                now = None
            if now is not None and not stat.S_ISREG(now.st_mode):
                raise OSError(errno.EEXIST, f"is {_kind(now.st_mode)}, not a regular file",
                              str(p))
            os.replace(tmp, p)
            staged.pop(0)
    except BaseException:
        for tmp, _ in staged:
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


def json_text(obj: Any) -> str:
    """``obj`` as indented JSON (numpy values converted, non-finite floats as null)."""
    return json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n"


def write_json_atomic(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented JSON, atomically."""
    write_text_atomic(path, json_text(obj))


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


def _toml_number(x) -> str:
    """A TOML number that reads back exactly: a double's shortest repr, or a Fraction's
    finite decimal expansion (a p/q that has none is written as its nearest double)."""
    if isinstance(x, Fraction) and Fraction(float(x)) != x:
        from .exactnum import decimal_string

        text = decimal_string(x)
        if "/" not in text:
            return text if "." in text else text + ".0"
        x = float(x)
    return repr(float(x))


def _toml_matrix(M: np.ndarray) -> str:
    return "[" + ", ".join("[" + ", ".join(_toml_number(x) for x in row) + "]" for row in M) + "]"


def dump_plant_toml(plant: IntervalPlant, comment: str = "") -> str:
    """A plant file (TOML) that :func:`load_plant` reads back to the same box: exact bounds
    as their exact decimals, doubles as their shortest decimal (which the file then means,
    within half an ulp of the double)."""
    lines = [f"# {c}" for c in comment.splitlines()] if comment else []
    C = plant.exact_C if plant.exact_C is not None else plant.C
    lines += [f"name = {_toml_string(plant.name)}",
              f"alpha = {_toml_number(plant.exact_alpha or plant.alpha)}", f"C = {_toml_matrix(C)}"]
    for key in ("A", "B"):
        M = getattr(plant, key)
        lo, hi = M.exact if M.exact is not None else (M.lower, M.upper)
        lines += ["", f"[{key}]", f"lower = {_toml_matrix(lo)}", f"upper = {_toml_matrix(hi)}"]
    return "\n".join(lines) + "\n"


def dump_controller_toml(ctrl: Controller, comment: str = "") -> str:
    """A controller file (TOML) that :func:`load_controller` reads back to the same doubles
    (exact entries as their exact decimals, doubles as their shortest decimal)."""
    lines = [f"# {c}" for c in comment.splitlines()] if comment else []
    lines.append(f"order = {ctrl.order}")
    K, l, m = ctrl.exact if ctrl.exact is not None else ctrl.matrix(), ctrl.outputs, ctrl.inputs
    if ctrl.order:
        for key, M in (("A_C", K[l:, m:]), ("B_C", K[l:, :m]), ("C_C", K[:l, m:])):
            lines.append(f"{key} = {_toml_matrix(M)}")
    lines.append(f"D_C = {_toml_matrix(K[:l, :m])}")
    return "\n".join(lines) + "\n"
