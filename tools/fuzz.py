#!/usr/bin/env python
"""Fuzz of folmi's command line: every command on mutated inputs, options and outputs.

The mutation classes are those of the campaign of issue 28: plant, controller,
certificate, realisation and sweep-results files with wrong types, NaN / inf / 1e999,
huge and subnormal numbers, deep nesting, duplicate keys, byte-order marks, wrong shapes,
unicode digits, damaged text and control characters; inputs that are FIFOs, folders,
/dev/zero, empty, missing or too large; options out of range; outputs equal to an input
(also through another spelling or a symbolic link), equal to each other, a folder, a FIFO
with no reader or with a reader that closes early, /dev/full, a missing folder.

Each run gets a folder of its own (the valid base files, one of them mutated) and runs as
a process of its own with a time limit (default 60 s) and an address-space limit.  Its
outcome is classified:

- ``ok``: exit 0 / 1 / 3 / 4 / 5, one the command documents (docs/exit-codes.md);
- ``refused``: exit 2 with exactly one line on stderr;
- failures: ``hang`` (the time limit), ``internal-error`` (exit 70), ``overwritten-input``
  (an input file changed or vanished), ``output-left`` (a file or folder left behind by a
  run that exited with another code than 0/1/3/4/5), ``temp-left`` (a hidden temporary
  file after a successful run), ``bad-refusal`` (exit 2 without exactly one stderr line),
  ``traceback``, ``raw-control`` (an ESC or CR from a file reached the terminal),
  ``unexpected-exit`` (any other exit code, or one the command does not document),
  ``unicode-accepted`` (an option value with non-ASCII digits taken as a number).

Usage, from the repository root with the venv active::

    python tools/fuzz.py --runs 300                 # a few minutes on 2 cores
    python tools/fuzz.py --runs 1500 --report tools/fuzz-results.md
    python tools/fuzz.py --case 17 --keep   # case 17 of the same seed again, its folder kept

The cases follow from ``--seed`` (default 28) and their number alone, so ``--case N``
rebuilds case N of a larger run exactly.  By default each run is a fork of this process
(folmi already imported: fast); ``--exec`` runs ``python -m folmi`` instead (the
console script's start-up included, about 1.5 s more per run).  This is a tool, not a
test: pytest does not collect it.
"""

from __future__ import annotations

import argparse
import copy
import datetime
import hashlib
import json
import math
import os
import random
import resource
import select
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: forks stay simple
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parent.parent
FAILURES = ("hang", "internal-error", "overwritten-input", "output-left", "temp-left",
            "bad-refusal", "traceback", "raw-control", "unexpected-exit", "unicode-accepted")
SENSIBLE = ("ok", "refused")

PLANT = """\
name = "fuzz"
alpha = 0.8
C = [[1.0, 0.0]]

[A]
lower = [[-2.0, 0.9], [-1.1, -3.0]]
upper = [[-1.8, 1.0], [-1.0, -3.0]]

[B]
lower = [[0.0], [1.0]]
upper = [[0.0], [1.2]]
"""
CONTROLLER = "order = 1\nA_C = [[-2.0]]\nB_C = [[0.5]]\nC_C = [[0.3]]\nD_C = [[-0.5]]\n"
FAST = ["--samples", "50", "--vertex-limit", "64", "--quiet"]

# --- the commands: argv with @role for an input file, outputs named by their option -------

@dataclass(frozen=True)
class Template:
    argv: tuple[str, ...]
    exits: frozenset[int]  # the codes besides 2 the command documents
    outputs: tuple[str, ...] = ()  # options (or "@outdir") whose value is an output path
    options: tuple[tuple[str, str], ...] = ()  # (option, kind) to put out of range
    weight: float = 1.0
    in_out: str | None = None  # a role that is also an output (sweep --resume --out)


V013 = frozenset({0, 1, 3})
T = {
    "analyze": Template(("analyze", "@plant", "--json", "out.json", *FAST), V013, ("--json",),
                        (("--samples", "int"), ("--seed", "int"), ("--vertex-limit", "int"),
                         ("--solver", "solver"))),
    "verify": Template(("verify", "@plant", "@ctrl", "--json", "out.json", "--certificate-out",
                        "cert-out.json", "--budget", "1", *FAST), V013,
                       ("--json", "--certificate-out"),
                       (("--samples", "int"), ("--vertex-limit", "int"), ("--budget", "float"),
                        ("--stability-margin", "float"), ("--decay", "float"),
                        ("--seed", "int"))),
    "design": Template(("design", "@plant", "--order", "1", "--json", "out.json",
                        "--controller-out", "k-out.toml", "--objective-budget", "2", *FAST),
                       frozenset({0, 1, 3, 4, 5}), ("--json", "--controller-out"),
                       (("--order", "int"), ("--orders", "orders"), ("--margin", "float"),
                        ("--stability-margin", "float"), ("--gain-bound", "float"),
                        ("--decay", "float"), ("--objective-budget", "float"),
                        ("--method", "word"))),
    "margin": Template(("margin", "@plant", "@ctrl", "--budget", "2", "--json", "out.json",
                        *FAST), V013, ("--json",),
                       (("--tolerance", "float"), ("--budget", "float"), ("--decay", "float"),
                        ("--stability-margin", "float"), ("--samples", "int"))),
    "check-certificate": Template(("check-certificate", "@plant", "@ctrl", "@cert"),
                                  frozenset({0, 1}), weight=1.5),
    "realize": Template(("realize", "@plant", "@ctrl", "-o", "r-out.json", "--header",
                         "r-out.h", "--check", "nominal"), frozenset({0}), ("-o", "--header"),
                        (("--band", "band"), ("--order", "int"), ("--prefix", "prefix"),
                         ("--check", "check"), ("--method", "word"))),
    "realize-gl": Template(("realize", "@plant", "@ctrl", "--method", "grunwald-letnikov",
                            "--dt", "0.01", "-o", "r-out.json", "--check", "none"),
                           frozenset({0}), ("-o",),
                           (("--dt", "float"), ("--memory", "float"),
                            ("--memory-steps", "int")), weight=0.6),
    "simulate": Template(("simulate", "@plant", "@ctrl", "--t-final", "5", "--steps", "200",
                          "--csv", "s-out.csv", "--json", "out.json"), frozenset({0}),
                         ("--csv", "--json"),
                         (("--t-final", "float"), ("--steps", "int"), ("--x0", "vector"),
                          ("--dx0", "vector"), ("--member", "member"), ("--samples", "int"))),
    "simulate-real": Template(("simulate", "@plant", "@ctrl", "--t-final", "2",
                               "--controller-realization", "@real", "--csv", "s-out.csv",
                               "--json", "out.json"), frozenset({0}), ("--csv", "--json"),
                              (("--t-final", "float"), ("--steps", "int"))),
    "simulate-gl": Template(("simulate", "@plant", "@ctrl", "--t-final", "2",
                             "--controller-realization", "@realgl", "--csv", "s-out.csv"),
                            frozenset({0}), ("--csv",), (("--t-final", "float"),),
                            weight=0.6),
    "plot-eigenvalues": Template(("plot", "eigenvalues", "@plant", "@ctrl", "-o", "fig.png",
                                  "--samples", "20"), frozenset({0}), ("-o",),
                                 (("--samples", "int"), ("--vertex-limit", "int"),
                                  ("--dpi", "float"), ("--seed", "int"))),
    "plot-response": Template(("plot", "response", "@plant", "@ctrl", "-o", "fig.png",
                               "--steps", "200", "--t-final", "5"), frozenset({0}), ("-o",),
                              (("--t-final", "float"), ("--steps", "int"),
                               ("--member", "member"), ("--labels", "labels"),
                               ("--x0", "vector"), ("--dpi", "float"))),
    "plot-bode": Template(("plot", "bode", "@plant", "@ctrl", "-o", "fig.png"), frozenset({0}),
                          ("-o",), (("--omega", "band"), ("--points", "int"),
                                    ("--members", "members"), ("--vertex-limit", "int"),
                                    ("--loop", "word"), ("--dpi", "float"))),
    "plot-sweep": Template(("plot", "sweep", "@results", "-o", "fig.png"), frozenset({0}),
                           ("-o",), (("--x", "word"), ("--y", "word"), ("--dpi", "float"),
                                     ("--title", "prefix"))),
    "sweep": Template(("sweep", "@plant", "--task", "verify", "--controller", "@ctrl",
                       "--scale", "0.5,1", "--workers", "1", "--out", "sw-out.csv", "--json",
                       "out.json", "--samples", "50", "--quiet"), frozenset({0, 5}),
                      ("--out", "--json"),
                      (("--scale", "grid"), ("--alpha", "grid"), ("--workers", "int"),
                       ("--samples", "int")), weight=0.15),
    "sweep-resume": Template(("sweep", "plant.toml", "--task", "verify", "--controller",
                              "ctrl.toml", "--scale", "0.5,1", "--workers", "1", "--out",
                              "@results", "--resume", "--samples", "50", "--quiet"),
                             frozenset({0, 5}), (), weight=0.15, in_out="results"),
    "reproduce": Template(("reproduce", "@outdir", "--examples", "@examples", "--example",
                           "1", "--samples", "50", "--figure-samples", "20", "--steps", "100",
                           "--best-method", "none", "--quiet"), frozenset({0}), ("@outdir",),
                          (("--dpi", "float"), ("--steps", "int"),
                           ("--figure-samples", "int"), ("--seed", "int")), weight=0.08),
}

# role -> base file name (the valid version of every input)
ROLE_FILES = {"plant": "plant.toml", "ctrl": "ctrl.toml", "cert": "cert.json",
              "real": "real.json", "realgl": "real-gl.json", "results": "results.csv",
              "examples": "examples"}

# --- values -------------------------------------------------------------------------------

INT_BAD = ["-1", "0", "1e999", "nan", "inf", "٣", "１２", "1.5", "", "abc", "9" * 400, "1e30",
           "0x10", "-0", "2^31", "1e7.5", "10000000000000000000000"]
FLOAT_BAD = ["-1", "0", "nan", "inf", "-inf", "1e999", "1e308", "-1e-400", "5e-324", "٣",
             "1e400", "abc", "", "1,5", "0x1p3", "1e-320", "1e13"]
TEXT_BAD = {
    "orders": ["0-1000000", "3-1", "0,,1", "٣", "-1", "0-", "1e9", "0-3,99"],
    "band": ["1,0", "0,1e300", "nan,1", "1e-20,1", "١,٢", "1", "1,2,3", "0,0", "-1,1",
             "1e-13,1e13", "inf,1"],
    "prefix": ["1abc", "a-b", "a\x1bb", "", "x" * 5000, "int", "a b", "é"],
    "check": ["samples:1e9", "vertex:99", "x", "samples:0", "samples:-1", "vertices",
              "samples:99999999999"],
    "member": ["vertex:99999", "sample:-1", "worst", "sample:1e999", "x", "vertex:-1",
               "vertex:٣", "samples:3", "sample:99999999999999999999999"],
    "members": ["samples:0", "samples:999999999", "vertices", "x", "samples:", "samples:٣",
                "none", "samples:-1"],
    "vector": ["1", "1,2,3,4,5", "nan,1", "1e999,0", "٣,1", "", ",", "1e200,1e200"],
    "labels": ["a,b", "", "\x1b[2J", "x" * 500],
    "grid": ["0:1:100000000", "nan", "-1", "0:1:0", "1e999", "0.5:1.5:1e6", "0", "2",
             "1:0:3", "٣", "0.5,0.5"],
    "word": ["x", "", "\x1b[31m", "auto,iterative", "paper", "scale", "order", "closed"],
    "solver": ["NOPE", "", "SCS", "\x1b"],
}


def option_value(rng: random.Random, kind: str) -> str:
    if kind == "int":
        return rng.choice(INT_BAD)
    if kind == "float":
        return rng.choice(FLOAT_BAD)
    return rng.choice(TEXT_BAD[kind])


# --- file mutations -----------------------------------------------------------------------

HUGE = ["1e150", "-1e150", "1.5e150", "1e200", "1.7976931348623157e308", "1e30", "5e-324",
        "1e-320", "1e-310", "-0.0", "1e-300", "9" * 30, "9" * 400]
NONFINITE_JSON = ["NaN", "Infinity", "-Infinity", "1e999", "-1e999"]
NONFINITE_TOML = ["nan", "inf", "-inf", "1e999", "+nan"]
WRONG_TYPES = ["x", True, None, {}, [], "1.0", [["a"]], [[True]], {"lower": 1}, [[None]],
               [[[1.0]]], [[{}]]]
UNICODE_NUMBERS = ["١.٠", "１.０", "٣", "𝟏.0", "1.٠", "١e2"]
CONTROL = ["\x1b[2J", "\r", "\x00", "\u202e", "\x7f", "\x1b]0;title\x07", "\n"]


def _paths(data, prefix=()):
    """Every (path, value) in a nested structure, containers included."""
    yield prefix, data
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _paths(v, (*prefix, i))


def _set(data, path, value):
    for k in path[:-1]:
        data = data[k]
    data[path[-1]] = value


def _numbers(data) -> list[tuple]:
    return [p for p, v in _paths(data) if p and isinstance(v, int | float)
            and not isinstance(v, bool)]


def _matrices(data) -> list[tuple]:
    return [p for p, v in _paths(data) if p and isinstance(v, list) and v
            and all(isinstance(r, list) for r in v)]


MARK = "@@RAW{}@@"  # a placeholder dumped as a quoted string, replaced by raw text after


def dump(data, fmt: str, raw: dict[str, str]) -> str:
    """``data`` as JSON or TOML (inline tables; no null in TOML: an empty array); the
    placeholders of ``raw`` become the raw texts (numbers no parser would write)."""
    if fmt == "json":
        text = json.dumps(data, allow_nan=True, indent=1)
    else:
        text = "\n".join(f"{json.dumps(str(k))} = {_toml(v)}" for k, v in data.items()) + "\n"
    for mark, value in raw.items():
        text = text.replace(json.dumps(mark), value)
    return text


def _toml(v) -> str:
    if v is None:
        return "[]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(str(k))} = {_toml(x)}" for k, x in v.items()) + "}"


def mutate_data(rng: random.Random, data: dict, klass: str, fmt: str) -> tuple[str, str]:
    """(text, detail): ``data`` mutated by ``klass`` and dumped as ``fmt``."""
    data = copy.deepcopy(data)
    raw: dict[str, str] = {}

    def raw_value(text: str) -> str:
        mark = MARK.format(len(raw))
        raw[mark] = text
        return mark

    nums, mats = _numbers(data), _matrices(data)
    paths = [p for p, _ in _paths(data) if p]
    detail = klass
    if klass == "type" and paths:
        p = rng.choice(paths)
        v = copy.deepcopy(rng.choice(WRONG_TYPES))
        _set(data, p, v)
        detail = f"{_where(p)} = {v!r}"
    elif klass == "nonfinite" and nums:
        p = rng.choice(nums)
        v = rng.choice(NONFINITE_JSON if fmt == "json" else NONFINITE_TOML)
        _set(data, p, raw_value(v))
        detail = f"{_where(p)} = {v}"
    elif klass == "magnitude" and nums:
        if mats and rng.random() < 0.3:  # a whole matrix scaled
            p = rng.choice(mats)
            f = rng.choice([1e100, 1e150, 1e-300, 1e200])
            for q in _numbers(dict(_paths(data))[p]):
                q2 = (*p, *q)
                _set(data, q2, dict(_paths(data))[q2] * f)
            detail = f"{_where(p)} scaled by {f:g}"
        else:
            p = rng.choice(nums)
            v = rng.choice(HUGE)
            _set(data, p, raw_value(v))
            detail = f"{_where(p)} = {v[:20]}{'...' if len(v) > 20 else ''}"
    elif klass == "nesting" and paths:
        p = rng.choice(paths)
        depth = rng.choice([40, 300, 1000, 100_000])
        _set(data, p, raw_value("[" * depth + "1.0" + "]" * depth))
        detail = f"{_where(p)} nested {depth} deep"
    elif klass == "shape" and mats:
        p = rng.choice(mats)
        m = copy.deepcopy(dict(_paths(data))[p])
        op = rng.choice(["drop-row", "ragged", "add-row", "transpose", "3d", "empty",
                         "empty-row", "scalar", "vector", "big"])
        if op == "drop-row" and len(m) > 1:
            m = m[:-1]
        elif op == "ragged":
            m[0] = m[0] + [0.0]
        elif op == "add-row":
            m = m + [m[-1]]
        elif op == "transpose":
            m = [list(r) for r in zip(*m, strict=False)]
        elif op == "3d":
            m = [m]
        elif op == "empty":
            m = []
        elif op == "empty-row":
            m = [[]]
        elif op == "scalar":
            m = 1.0
        elif op == "vector":
            m = m[0]
        else:
            m = [[0.5] * 60 for _ in range(60)]
        _set(data, p, m)
        detail = f"{_where(p)}: {op}"
    elif klass == "unicode" and nums:
        p = rng.choice(nums)
        v = rng.choice(UNICODE_NUMBERS)
        if rng.random() < 0.5:
            _set(data, p, raw_value(v))  # as a number: no parser takes it
        else:
            _set(data, p, v)  # as a string
        detail = f"{_where(p)} = {v}"
    elif klass == "control":
        key = rng.choice(["name", "description", "x" + rng.choice(CONTROL)])
        data[key] = "evil" + "".join(rng.sample(CONTROL, 3)) + " verdict: CERTIFIED"
        detail = f"{key!r} with control characters"
    elif klass == "missing" and paths:
        p = rng.choice(paths)
        parent = data
        for k in p[:-1]:
            parent = parent[k]
        del parent[p[-1]]
        detail = f"{_where(p)} deleted"
    elif klass == "unknown":
        target = rng.choice([v for _, v in _paths(data) if isinstance(v, dict)])
        target[rng.choice(["Alpha", "lowr", "X", "kind2"])] = 1.0
        detail = "unknown key"
    elif klass == "nudge" and nums:  # still valid: stability and conditioning move
        picked = rng.sample(nums, min(len(nums), rng.randint(1, 3)))
        for p in picked:
            v = dict(_paths(data))[p]
            f = rng.choice([-1, 0.5, 2, 10, 1e3, 1e-3, 1e-12, 1e6, 0])
            _set(data, p, v * f + rng.choice([0, 0, rng.uniform(-1, 1)]))
        if "alpha" in data and rng.random() < 0.4:
            data["alpha"] = rng.choice([rng.uniform(0.01, 1.99), 1.0, 1e-9, 2 - 1e-12, 1.5])
        detail = "nudged " + ", ".join(_where(p) for p in picked)
    elif klass == "swap":  # a value of another key in its place
        if len(paths) > 1:
            a, b = rng.sample(paths, 2)
            try:
                va, vb = copy.deepcopy(dict(_paths(data))[a]), copy.deepcopy(dict(_paths(data))[b])
                _set(data, a, vb)
                _set(data, b, va)
            except (KeyError, IndexError, TypeError):
                pass
            detail = f"{_where(a)} <-> {_where(b)}"
    text = dump(data, fmt, raw)
    return text, detail


def _where(p: tuple) -> str:
    return ".".join(str(k) for k in p)[:60]


def mutate_text(rng: random.Random, text: str, klass: str) -> tuple[bytes, str]:
    """A file mutated as text: BOMs, duplicate keys, damage, encodings."""
    if klass == "bom":
        kind = rng.choice(["utf-8", "utf-16", "utf-8-twice"])
        if kind == "utf-16":
            return text.encode("utf-16"), "UTF-16 with BOM"
        bom = "\ufeff" * (2 if kind == "utf-8-twice" else 1)
        return (bom + text).encode("utf-8"), f"BOM ({kind})"
    if klass == "duplicate":
        lines = text.splitlines(keepends=True)
        candidates = [i for i, line in enumerate(lines) if "=" in line or '":' in line]
        if candidates:
            j = rng.choice(candidates)
            line = lines[j]
            if line.rstrip().endswith(("{", "[")):  # JSON: a key that opens a block
                key = line.split(":")[0]
                lines.insert(j, f"{key}: 1.0,\n")
            else:
                lines.insert(j, line if line.rstrip().endswith(",") or "=" in line
                             else line.rstrip("\n") + ",\n")
            return "".join(lines).encode(), f"line {j + 1} repeated"
        return (text + text).encode(), "text repeated"
    # damage: cut, delete, insert, invalid UTF-8, NUL
    data = text
    ops = []
    for _ in range(rng.choice([1, 1, 2, 3])):
        i = rng.randrange(len(data) + 1)
        op = rng.choice(["cut", "delete", "insert", "truncate-1", "replace-number"])
        ops.append(op)
        if op == "cut":
            data = data[:i]
        elif op == "delete":
            data = data[:i] + data[i + rng.randint(1, 8):]
        elif op == "insert":
            data = data[:i] + rng.choice(["[", "]", "{", "}", ",", '"', "=", "\n", "e309",
                                          "nan", "\\", "#", "-", "0x", "\x00", "'''",
                                          '"""', "[[", "]]", *CONTROL]) + data[i:]
        elif op == "truncate-1":
            data = data[:-1]
        else:
            data = data.replace("1.0", rng.choice(["1.0e400", "1" * 4400, "1_0", "+inf",
                                                   "1__0", "0b1", "1e", "1.e5", "٣"]), 1)
    raw = data.encode("utf-8", "surrogatepass")
    if rng.random() < 0.1:
        i = rng.randrange(len(raw) + 1)
        raw = raw[:i] + b"\xff\xfe\xc3" + raw[i:]
        ops.append("invalid-utf8")
    return raw, "text: " + ",".join(ops)


def mutate_results(rng: random.Random, text: str) -> tuple[bytes, str]:
    """A sweep results CSV: cells, rows, headers, sizes."""
    import csv
    import io

    rows = list(csv.reader(io.StringIO(text)))
    header, body = rows[0], rows[1:]
    op = rng.choice(["cell", "cell", "cell", "header-repeated", "ragged", "bom", "many-rows",
                     "duplicate-rows", "text", "empty", "header-only", "wide-axis", "nul"])
    detail = op
    if op == "cell" and body:
        r = rng.randrange(len(body))
        c = rng.randrange(len(header))
        v = rng.choice(["abc", "nan", "inf", "-inf", "1e999", "٣", "9" * 400, "", "-1",
                        "1e308", "5e-324", "\x1b[2J", "x" * 10000, "1.5", "True"])
        body[r][c] = v
        detail = f"row {r + 1}, {header[c]} = {v[:20]!r}"
    elif op == "header-repeated":
        body.insert(rng.randrange(len(body) + 1), list(header))
    elif op == "ragged" and body:
        body[rng.randrange(len(body))].append("extra")
    elif op == "many-rows" and body:
        n = rng.choice([5000, 20000])
        template = body[0]
        i_scale = header.index("scale")
        body = []
        for k in range(n):
            row = list(template)
            row[i_scale] = repr(0.5 + k * 1e-4)
            body.append(row)
        detail = f"{n} distinct rows"
    elif op == "duplicate-rows" and body:
        n = rng.choice([5000, 20000])
        body = [list(body[0]) for _ in range(n)]
        detail = f"{n} repeated rows"
    elif op == "wide-axis" and body:
        template = body[0]
        i_name = header.index("plant_name")
        body = []
        for k in range(300):
            row = list(template)
            row[i_name] = f"plant{k}"
            body.append(row)
        detail = "300 plant names"
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if op != "empty":
        w.writerow(header)
    if op not in ("empty", "header-only"):
        w.writerows(body)
    out = buf.getvalue()
    if op == "bom":
        return ("\ufeff" + out).encode(), detail
    if op == "text":
        return mutate_text(rng, out, "text")
    if op == "nul":
        i = rng.randrange(len(out))
        return (out[:i] + "\x00" + out[i:]).encode(), detail
    return out.encode("utf-8", "surrogatepass"), detail


# --- cases --------------------------------------------------------------------------------

FILE_CLASSES = ["type", "nonfinite", "magnitude", "nesting", "shape", "unicode", "control",
                "missing", "unknown", "swap", "bom", "duplicate", "text", "nudge", "nudge",
                "nudge", "magnitude"]
INPUT_CLASSES = ["in-fifo", "in-folder", "in-devzero", "in-empty", "in-missing", "in-large",
                 "in-suffix"]
OUTPUT_CLASSES = ["out=input", "out=input-alias", "out=symlink-to-input", "out=out",
                  "out-folder", "out-fifo-no-reader", "out-fifo-early-reader", "out-devfull",
                  "out-devnull", "out-missing-folder", "out-long-name", "out-in-a-file",
                  "out-dangling-symlink"]
GROUPS = {"file": 0.55, "input": 0.12, "option": 0.18, "output": 0.15}


@dataclass
class Case:
    n: int
    command: str
    group: str
    klass: str
    detail: str
    argv: list[str]
    folder: Path
    reader: Path | None = None  # a FIFO that gets a reader closing it after a few bytes
    in_out: str | None = None
    # filled in by the run
    code: int | None = None
    seconds: float = 0.0
    rss_mb: float = 0.0
    stdout: str = ""
    stderr: str = ""
    outcome: str = ""
    flags: list[str] = field(default_factory=list)


SYSTEMATIC = 100_000  # case numbers from here: every output against every input


def _roles(t: Template) -> list[str]:
    roles = [a[1:] for a in t.argv if a.startswith("@") and a[1:] in ROLE_FILES]
    return roles + [t.in_out] if t.in_out else roles


def systematic_specs() -> list[tuple[str, str, str, str]]:
    """(command, output option, class, input file): each output of each command set to
    each of its input files, as it is and through a symbolic link (nothing left to luck)."""
    out = []
    for command, t in T.items():
        for option in t.outputs:
            for role in _roles(t):
                if role != "examples":
                    for klass in ("out=input", "out=symlink-to-input"):
                        out.append((command, option, klass, ROLE_FILES[role]))
    return out


def build_case(n: int, seed: int, base: Path, work: Path) -> Case:
    """Case ``n`` of the run with ``seed``: a folder of its own under ``work``."""
    rng = random.Random(f"{seed}:{n}")
    names = list(T)
    forced = systematic_specs()[n - SYSTEMATIC] if n >= SYSTEMATIC else None
    command = forced[0] if forced else rng.choices(names, [T[c].weight for c in names])[0]
    t = T[command]
    roles = _roles(t)
    group = "output" if forced else rng.choices(list(GROUPS), list(GROUPS.values()))[0]
    if group == "output" and not t.outputs:
        group = "option" if t.options else "file"
    if group == "option" and not t.options:
        group = "file"
    folder = work / f"case{n:05d}"
    folder.mkdir(parents=True)
    for role in set(roles) | {"plant", "ctrl"}:
        src = base / ROLE_FILES[role]
        if src.is_dir():
            shutil.copytree(src, folder / src.name)
        else:
            shutil.copy2(src, folder / src.name)
    argv = [ROLE_FILES[a[1:]] if a[1:] in ROLE_FILES else "rep-out" if a == "@outdir" else a
            for a in t.argv]
    case = Case(n, command, group, "", "", argv, folder, in_out=(
        ROLE_FILES[t.in_out] if t.in_out else None))
    if group == "file":
        _file_case(rng, case, roles, base)
    elif group == "input":
        _input_case(rng, case, roles)
    elif group == "option":
        option, kind = rng.choice(t.options)
        value = option_value(rng, kind)
        _set_option(case.argv, option, value)
        case.klass, case.detail = f"option-{kind}", f"{option} {value[:30]!r}"
    else:
        _output_case(rng, case, t, roles, forced[1:] if forced else None)
    return case


def _set_option(argv: list[str], option: str, value: str) -> None:
    if option in argv:
        argv[argv.index(option) + 1] = value
    else:
        argv += [f"{option}={value}"] if value.startswith("-") else [option, value]
    if option == "--orders" and "--order" in argv:  # mutually exclusive with --order
        i = argv.index("--order")
        del argv[i:i + 2]


def _file_case(rng: random.Random, case: Case, roles: list[str], base: Path) -> None:
    role = rng.choice(roles)
    if role == "examples":  # a file that --example 1 reads
        target = case.folder / "examples" / rng.choice(
            ["paper-example-1.toml", *(f"paper-table-1-nc{k}.toml" for k in range(4))])
    else:
        target = case.folder / ROLE_FILES[role]
    if role in ("plant", "ctrl") and rng.random() < 0.4:  # the JSON spelling of the file
        data = _load(target)
        new = target.with_suffix(".json")
        new.write_text(json.dumps(data, indent=1))
        case.argv = [new.name if a == target.name else a for a in case.argv]
        target.unlink()
        target = new
    text = target.read_text()
    if role == "results":
        raw, detail = mutate_results(rng, text)
        klass = "results"
    else:
        klass = rng.choice(FILE_CLASSES)
        fmt = "json" if target.suffix == ".json" else "toml"
        if klass in ("bom", "duplicate", "text"):
            raw, detail = mutate_text(rng, text, klass)
        else:
            data = _load(target)
            text2, detail = mutate_data(rng, data, klass, fmt)
            raw = text2.encode("utf-8", "surrogatepass")
    target.write_bytes(raw)
    case.klass, case.detail = f"{role}:{klass}", f"{target.name}: {detail}"


def _load(path: Path) -> dict:
    import tomllib

    return json.loads(path.read_text()) if path.suffix == ".json" else \
        tomllib.loads(path.read_text())


def _input_case(rng: random.Random, case: Case, roles: list[str]) -> None:
    role = rng.choice(roles)
    name = ROLE_FILES[role]
    target = case.folder / name
    klass = rng.choice(INPUT_CLASSES)
    if role == "examples" and klass in ("in-large", "in-suffix", "in-empty"):
        klass = "in-missing"
    if klass == "in-suffix":  # the right content under a name folmi does not read
        new = target.with_suffix(".txt")
        target.rename(new)
        case.argv = [new.name if a == name else a for a in case.argv]
        case.klass, case.detail = f"{role}:{klass}", f"{name} as {new.name}"
        return
    if target.is_dir():
        shutil.rmtree(target)
    else:
        target.unlink()
    if klass == "in-fifo":
        os.mkfifo(target)
    elif klass == "in-folder":
        target.mkdir()
    elif klass == "in-devzero":
        target.symlink_to("/dev/zero")
    elif klass == "in-empty":
        target.write_bytes(b"")
    elif klass == "in-large":
        with target.open("wb") as fh:  # sparse: 17 MB of zero bytes on no disk space
            fh.truncate(17 * 2**20)
    case.klass, case.detail = f"{role}:{klass}", f"{name}: {klass}"


def _output_case(rng: random.Random, case: Case, t: Template, roles: list[str],
                 forced: tuple[str, str, str] | None = None) -> None:
    """An output option set to a hard target; ``forced`` = (option, class, input file)
    for the systematic cases, random otherwise."""
    option = forced[0] if forced else rng.choice(t.outputs)
    klass = forced[1] if forced else rng.choice(OUTPUT_CLASSES)
    outputs = [o for o in t.outputs]
    if klass == "out=out" and len(outputs) < 2:
        klass = "out=input"
    if klass == "out-devfull" and not os.access("/dev/full", os.W_OK):
        klass = "out-devnull"
    i = case.argv.index("rep-out") if option == "@outdir" else case.argv.index(option) + 1
    old = case.argv[i]
    suffix = Path(old).suffix
    inputs = [ROLE_FILES[r] for r in roles if r != "examples"]
    f = case.folder
    if klass == "out=input":
        value = forced[2] if forced else rng.choice(inputs)
    elif klass == "out=input-alias":
        (f / "sub").mkdir(exist_ok=True)
        value = rng.choice([f"./{rng.choice(inputs)}", f"sub/../{rng.choice(inputs)}",
                            str((f / rng.choice(inputs)).resolve())])
    elif klass == "out=symlink-to-input":
        src = forced[2] if forced else rng.choice(inputs)
        value = f"link{suffix or Path(src).suffix}"
        (f / value).symlink_to(src)
    elif klass == "out=out":
        other = [o for o in outputs if o != option][0]
        j = case.argv.index("rep-out") if other == "@outdir" else case.argv.index(other) + 1
        value = case.argv[j]
    elif klass == "out-folder":
        value = f"folder{suffix}"
        (f / value).mkdir()
    elif klass in ("out-fifo-no-reader", "out-fifo-early-reader"):
        value = f"pipe{suffix}"
        os.mkfifo(f / value)
        if klass == "out-fifo-early-reader":
            case.reader = f / value
    elif klass == "out-devfull":
        value = "/dev/full"
    elif klass == "out-devnull":
        value = "/dev/null"
    elif klass == "out-missing-folder":
        value = f"missing/x{suffix}"
    elif klass == "out-long-name":
        value = "x" * 300 + suffix
    elif klass == "out-in-a-file":
        value = f"{rng.choice(inputs)}/x{suffix}"
    else:
        value = f"dangling{suffix}"
        (f / value).symlink_to("missing/target" + suffix)
    case.argv[i] = value
    case.klass, case.detail = klass, f"{option} {value[:60]}"


# --- running ------------------------------------------------------------------------------

def _snapshot(folder: Path) -> dict[str, tuple]:
    """relative path -> (kind, digest) of everything under ``folder`` (links not followed)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = str(p.relative_to(folder))
            st = os.lstat(p)
            if stat.S_ISREG(st.st_mode):
                h = hashlib.sha256()
                with p.open("rb") as fh:
                    for chunk in iter(lambda: fh.read(1 << 20), b""):
                        h.update(chunk)
                out[rel] = ("file", h.hexdigest())
            elif stat.S_ISLNK(st.st_mode):
                out[rel] = ("link", os.readlink(p))
            elif stat.S_ISDIR(st.st_mode):
                out[rel] = ("dir", "")
            else:
                out[rel] = ("other", stat.S_IFMT(st.st_mode))
    return out


def _start_reader(fifo: Path, timeout: float) -> int:
    """A process that opens ``fifo`` for reading, reads up to 16 bytes once a writer has
    sent some, and closes it (the reader that exits early)."""
    pid = os.fork()
    if pid:
        return pid
    try:
        fd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if select.select([fd], [], [], 0.2)[0] and os.read(fd, 16):
                break
        os.close(fd)
    finally:
        os._exit(0)


def _start(case: Case, mode: str, logs: Path, memory: int, timeout: float):
    """Start the run of ``case``: (pid, reader pid or None)."""
    reader = _start_reader(case.reader, timeout) if case.reader else None
    out = open(logs / f"case{case.n:05d}.out", "wb")
    err = open(logs / f"case{case.n:05d}.err", "wb")

    def limits() -> None:
        os.setpgid(0, 0)
        os.nice(5)
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

    if mode == "exec":
        proc = subprocess.Popen([sys.executable, "-m", "folmi", *case.argv], cwd=case.folder,
                                stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                                preexec_fn=limits)
        out.close()
        err.close()
        return proc.pid, reader
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid:
        out.close()
        err.close()
        return pid, reader
    code = 99
    try:
        limits()
        os.chdir(case.folder)
        os.dup2(os.open(os.devnull, os.O_RDONLY), 0)
        os.dup2(out.fileno(), 1)
        os.dup2(err.fileno(), 2)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        from folmi.cli import main

        try:
            code = main(list(case.argv))
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:
        import traceback

        traceback.print_exc()
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except BaseException:
            pass
        os._exit(code if isinstance(code, int) and 0 <= code < 256 else 99)


def _kill_group(pid: int) -> None:
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def run_cases(cases: list[Case], mode: str, jobs: int, timeout: float, memory: int,
              logs: Path, progress: bool) -> None:
    pending = list(cases)
    running: dict[int, tuple[Case, float, int | None, dict]] = {}
    done = 0
    while pending or running:
        while pending and len(running) < jobs:
            case = pending.pop(0)
            before = _snapshot(case.folder)
            pid, reader = _start(case, mode, logs, memory, timeout)
            running[pid] = (case, time.monotonic(), reader, before)
        time.sleep(0.02)
        for pid in list(running):
            case, start, reader, before = running[pid]
            got, status, usage = os.wait4(pid, os.WNOHANG)
            elapsed = time.monotonic() - start
            if got == 0 and elapsed < timeout:
                continue
            if got == 0:  # the time limit: kill the run and whatever it started
                _kill_group(pid)
                _, status, usage = os.wait4(pid, 0)
                case.code = None
            else:
                case.code = os.waitstatus_to_exitcode(status)
            _kill_group(pid)  # leftovers (Dask workers), then the reader
            if reader is not None:
                try:
                    os.kill(reader, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                os.waitpid(reader, 0)
            case.seconds = elapsed
            case.rss_mb = usage.ru_maxrss / 1024
            case.stdout = (logs / f"case{case.n:05d}.out").read_text(errors="replace")
            case.stderr = (logs / f"case{case.n:05d}.err").read_text(errors="replace")
            classify(case, before, _snapshot(case.folder))
            del running[pid]
            done += 1
            if progress:
                mark = case.outcome if case.outcome not in SENSIBLE else "."
                print(f"[{done}/{len(cases)}] case {case.n} {case.command} {case.klass}: "
                      f"{case.code} {mark} ({case.seconds:.1f} s)", file=sys.stderr,
                      flush=True)


def classify(case: Case, before: dict, after: dict) -> None:
    t = T[case.command]
    code, err = case.code, case.stderr
    allowed = t.exits
    flags = []
    if code is None:
        flags.append("hang")
    elif code == 70:
        flags.append("internal-error")
    wrote = code in allowed
    for rel, (kind, digest) in before.items():
        if kind != "file":
            continue
        now = after.get(rel)
        if now != (kind, digest) and not (rel == case.in_out and wrote):
            flags.append("overwritten-input")
            break
    new = sorted(set(after) - set(before))
    if new and not wrote and code is not None:
        flags.append("output-left")
    if wrote and any(Path(r).name.startswith(".") and r.endswith(".tmp") for r in new):
        flags.append("temp-left")
    lines = err.strip("\n").splitlines()
    if code == 2 and len(lines) != 1:
        flags.append("bad-refusal")
    if "Traceback (most recent call last)" in err:
        flags.append("traceback")
    if "\x1b" in case.stdout + err or "\r" in case.stdout + err:
        flags.append("raw-control")
    if code is not None and code not in allowed and code not in (2, 70):
        flags.append("unexpected-exit")
    if case.group == "option" and code in allowed and any(
            ch.isdigit() and not ch.isascii() for ch in case.detail):
        flags.append("unicode-accepted")
    case.flags = flags
    case.outcome = flags[0] if flags else ("refused" if code == 2 else "ok")


# --- set-up -------------------------------------------------------------------------------

def make_base(base: Path) -> None:
    """The valid input files every case starts from (made by folmi itself)."""
    import tomllib

    from folmi.cli import main
    from folmi.sweep import COLUMNS

    base.mkdir(parents=True)
    (base / "plant.toml").write_text(PLANT)
    (base / "ctrl.toml").write_text(CONTROLLER)
    (base / "plant.json").write_text(json.dumps(tomllib.loads(PLANT), indent=1))
    (base / "ctrl.json").write_text(json.dumps(tomllib.loads(CONTROLLER), indent=1))
    cwd = os.getcwd()
    os.chdir(base)
    try:
        for argv in (["verify", "plant.toml", "ctrl.toml", *FAST, "--certificate-out",
                      "cert.json"],
                     ["realize", "plant.toml", "ctrl.toml", "-o", "real.json", "--check",
                      "none"],
                     ["realize", "plant.toml", "ctrl.toml", "--method", "grunwald-letnikov",
                      "--dt", "0.01", "-o", "real-gl.json", "--check", "none"]):
            with open(os.devnull, "w") as null:
                saved = sys.stdout
                sys.stdout = null
                try:
                    code = main(argv)
                finally:
                    sys.stdout = saved
            if code != 0:
                raise SystemExit(f"set-up failed: folmi {' '.join(argv)} exited {code}")
    finally:
        os.chdir(cwd)
    import csv

    with (base / "results.csv").open("w", newline="") as fh:  # as folmi sweep writes it
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(COLUMNS)
        for order in (0, 1):
            for scale in (0.5, 1.0):
                row = dict.fromkeys(COLUMNS, "")
                row.update(plant="plant.toml", plant_name="fuzz", task="verify", order=order,
                           method="", scale=repr(scale), alpha="0.8", seed="0", samples="50",
                           vertex_limit="1048576", controller_file="ctrl.toml",
                           verdict="certified", exit_code="0", worst_margin="0.5",
                           nominal_margin="0.6", seconds="0.1")
                w.writerow([row[c] for c in COLUMNS])
    shutil.copytree(ROOT / "examples", base / "examples")


def _warm_up() -> None:
    """Import what the commands import, once, before the forks."""
    import matplotlib

    matplotlib.use("Agg")
    import cvxpy  # noqa: F401
    import matplotlib.pyplot  # noqa: F401
    import pandas  # noqa: F401

    import folmi.cli
    import folmi.plotting  # noqa: F401

    folmi.cli.build_parser()


# --- report -------------------------------------------------------------------------------

def _commit() -> str:
    try:
        text = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--",
                                "src"], capture_output=True, text=True, timeout=10).stdout
        return text + (" (with uncommitted changes in src/)" if dirty.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _shell(argv: list[str]) -> str:
    import shlex

    return "folmi " + " ".join(shlex.quote(a) if a.isprintable() else repr(a) for a in argv)


def _source() -> str:
    """Which folmi ran: this checkout (its commit), or another tree (PYTHONPATH)."""
    import folmi

    where = Path(folmi.__file__).resolve().parent
    if where.is_relative_to(ROOT):
        return f"commit {_commit()}"
    return f"folmi from {where} (not this checkout)"


def report(cases: list[Case], args, seconds: float) -> str:
    outcomes = Counter(c.outcome for c in cases)
    flags = (" --exec" if args.exec else "") + ("" if args.systematic else " --no-systematic")
    systematic = sum(c.n >= SYSTEMATIC for c in cases)
    lines = [f"- {_source()}, {datetime.date.today().isoformat()}; `python tools/fuzz.py "
             f"--runs {args.runs} --seed {args.seed} --timeout {args.timeout:g}{flags}` "
             f"({args.jobs} at a time): {len(cases)} runs ({systematic} of them systematic) "
             f"in {seconds / 60:.1f} min",
             "", "| outcome | runs |", "|---|---|"]
    for name in (*SENSIBLE, *FAILURES):
        lines.append(f"| {name} | {outcomes.get(name, 0)} |")
    lines += ["", "Per command (ok / refused / failures):", "", "| command | ok | refused | "
              "failures |", "|---|---|---|---|"]
    for cmd in T:
        cs = [c for c in cases if c.command == cmd]
        if cs:
            o = Counter(c.outcome for c in cs)
            lines.append(f"| {cmd} | {o['ok']} | {o['refused']} | "
                         f"{len(cs) - o['ok'] - o['refused']} |")
    groups = Counter(c.group for c in cases)
    classes = Counter(c.klass.split(":")[-1] for c in cases)
    lines += ["", "Mutation groups: " + ", ".join(f"{g} {k}" for g, k in groups.most_common()),
              "", "Mutation classes: " + ", ".join(f"{g} {k}" for g, k in
                                                   sorted(classes.items()))]
    heavy = sorted((c for c in cases if c.rss_mb > 1024), key=lambda c: -c.rss_mb)
    slow = sorted((c for c in cases if c.code is not None and c.seconds > 30),
                  key=lambda c: -c.seconds)
    bad = [c for c in cases if c.outcome not in SENSIBLE]
    lines += ["", f"Non-sensible runs: {len(bad)}", ""]
    for c in bad:
        last = c.stderr.strip().splitlines()[-1] if c.stderr.strip() else "(no stderr)"
        lines.append(f"- case {c.n} `{c.outcome}` ({', '.join(c.flags)}), exit {c.code}, "
                     f"{c.seconds:.1f} s: {c.klass} ({c.detail!r}): `{_shell(c.argv)}`; "
                     f"stderr: `{last[:240]}`")
    if slow or heavy:
        lines += ["", "Slow (> 30 s) or heavy (> 1 GB) runs that ended:", ""]
        for c in {id(c): c for c in slow + heavy}.values():
            lines.append(f"- case {c.n}: {c.seconds:.0f} s, {c.rss_mb:.0f} MB, exit {c.code}: "
                         f"{c.klass} ({c.detail!r})")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=300, help="cases 0..N-1 (default 300)")
    ap.add_argument("--case", type=int, nargs="+", help="only these case numbers")
    ap.add_argument("--seed", type=int, default=28, help="seed of the cases (default 28)")
    ap.add_argument("--timeout", type=float, default=60.0,
                    help="seconds per run before it counts as a hang (default 60)")
    ap.add_argument("--jobs", type=int, default=2, help="runs at a time (default 2)")
    ap.add_argument("--memory", type=float, default=6.0,
                    help="address-space limit per run in GB (default 6)")
    ap.add_argument("--exec", action="store_true",
                    help="run `python -m folmi` per case instead of a fork of this process")
    ap.add_argument("--command", action="append", choices=list(T),
                    help="only cases of this command (repeatable)")
    ap.add_argument("--report", type=Path, help="write the summary (Markdown) to this file")
    ap.add_argument("--json", type=Path, help="write every case (argv, outcome) as JSON")
    ap.add_argument("--no-systematic", dest="systematic", action="store_false",
                    help="leave out the systematic cases (numbered from 100000: every "
                         "output of every command set to each of its inputs, also through "
                         "a symbolic link)")
    ap.add_argument("--keep", action="store_true", help="keep the work folder")
    ap.add_argument("--quiet", action="store_true", help="no line per run")
    args = ap.parse_args(argv)

    work = Path(tempfile.mkdtemp(prefix="folmi-fuzz-"))
    start = time.monotonic()
    try:
        _warm_up()
        make_base(work / "base")
        numbers = args.case if args.case else [
            *range(args.runs),
            *(range(SYSTEMATIC, SYSTEMATIC + len(systematic_specs())) if args.systematic
              else ())]
        cases = [build_case(n, args.seed, work / "base", work / "cases") for n in numbers]
        if args.command:
            cases = [c for c in cases if c.command in args.command]
        logs = work / "logs"
        logs.mkdir()
        run_cases(cases, "exec" if args.exec else "fork", args.jobs, args.timeout,
                  int(args.memory * 2**30), logs, not args.quiet)
        seconds = time.monotonic() - start
        text = report(cases, args, seconds)
        print(text)
        if args.report:
            args.report.write_text(text)
        if args.json:
            args.json.write_text(json.dumps([{
                "case": c.n, "command": c.command, "class": c.klass, "detail": c.detail,
                "argv": c.argv, "exit": c.code, "outcome": c.outcome, "flags": c.flags,
                "seconds": round(c.seconds, 2), "rss_mb": round(c.rss_mb),
                "stderr": c.stderr[-2000:]} for c in cases], indent=1))
        if args.keep:
            print(f"work folder: {work}", file=sys.stderr)
        return 1 if any(c.outcome not in SENSIBLE for c in cases) else 0
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
