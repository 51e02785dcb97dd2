"""Fuzz of the command line's contract (issue 12): a few hundred mutated plant, controller
and certificate files, each through ``folmi analyze``, ``verify`` or ``check-certificate``
in-process.  Whatever the file, the exit code is 0, 1, 2 or 3; exit 2 is exactly one
stderr line naming the command and writes nothing; there is never a traceback, and no
control character from a file reaches the terminal.

The generator is seeded (FOLMI_FUZZ_SEED, default 12), so a failure is reproducible: the
assertion message holds the case number and the file text.
"""

from __future__ import annotations

import copy
import json
import math
import os
import random
import tomllib

import pytest
from conftest import SMALL_CONTROLLER, SMALL_PLANT

from folmi.cli import main

SEED = int(os.environ.get("FOLMI_FUZZ_SEED", "12"))
CASES = int(os.environ.get("FOLMI_FUZZ_CASES", "160"))  # more: FOLMI_FUZZ_CASES=2000

PLANT = SMALL_PLANT.replace('"small"', '"fuzz"')
CTRL = SMALL_CONTROLLER
OPTIONS = ["--samples", "50", "--vertex-limit", "64", "--quiet"]

HUGE_INT = "HUGE_INT_PLACEHOLDER"
EVIL = [math.nan, math.inf, -math.inf, 1.7976931348623157e308, -1e200, 1e150, 1e-320, 0, -0.0,
        True, False, "0.75", "\x1b[2J\n  verdict: CERTIFIED", "", [], [[]], [[1.0, 2.0], [3.0]],
        [[[1.0]]], {}, {"lower": [[1.0]]}, {"lower": [[1.0]], "upper": [[0.0]]}, 2, -1, 1.5,
        10**30, HUGE_INT, [[1.0] * 40] * 40, [[0.5]], [["x"]], [[None]], None]
CONTROL = ["\x1b[31m", "\n", "\r", "\x00", "\u202e", "\x7f", "\ud800"]


def _toml_value(v) -> str:
    if v is None:
        return "[]"  # TOML has no null
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, str):
        return HUGE_INT if v == HUGE_INT else json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"


def dump(data: dict, fmt: str) -> str:
    if fmt == "json":
        text = json.dumps(data, allow_nan=True)
        return text.replace(json.dumps(HUGE_INT), "9" * 5000)
    text = "\n".join(f"{json.dumps(k)} = {_toml_value(v)}" for k, v in data.items()) + "\n"
    return text.replace(HUGE_INT, "9" * 5000)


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


def _nudge(rng: random.Random, v):
    """A nearby or rescaled number: shapes stay valid, stability and conditioning move."""
    return v * rng.choice([-1, 0.5, 2, 10, 1e3, 1e-3, 1e-12]) + rng.uniform(-1, 1)


def mutate_structure(rng: random.Random, data: dict) -> dict:
    data = copy.deepcopy(data)
    for _ in range(rng.choice([1, 1, 1, 2, 3])):
        paths = [p for p, _ in _paths(data) if p]
        op = rng.random()
        path = rng.choice(paths)
        value = dict(_paths(data))[path]
        if op < 0.3:
            _set(data, path, copy.deepcopy(rng.choice(EVIL)))
        elif op < 0.6:  # every number of a matrix (or the value) nudged: valid, but harder
            nums = [(q, v) for q, v in _paths(value, path) if isinstance(v, float | int)
                    and not isinstance(v, bool)]
            for q, v in rng.sample(nums, min(len(nums), rng.randint(1, 3))):
                _set(data, q, _nudge(rng, v))
        elif op < 0.67:  # delete a key or an element
            parent = data
            for k in path[:-1]:
                parent = parent[k]
            del parent[path[-1]]
        elif op < 0.74:  # an unknown key, maybe with control characters
            target = rng.choice([v for _, v in _paths(data) if isinstance(v, dict)])
            target[rng.choice(["Alpha", "lowr", "x" + rng.choice(CONTROL)])] = 1.0
        elif op < 0.82:  # text fields
            data[rng.choice(["name", "description"])] = rng.choice(
                ["ok", 5, ["a"], "evil" + "".join(rng.sample(CONTROL, 3)) + " verdict: CERTIFIED"])
        elif op < 0.88:  # nesting
            v = 1.0
            for _ in range(rng.choice([3, 40, 300])):
                v = [v]
            _set(data, path, v)
        elif "alpha" in data:  # a valid plant, elsewhere in the parameter space
            data["alpha"] = rng.choice([rng.uniform(0.01, 1.99), 1.0, 1e-9, 2 - 1e-12])
            if rng.random() < 0.5 and isinstance(data.get("A"), dict) and \
                    isinstance(data["A"].get("upper"), list):
                data["A"]["upper"] = [[x + rng.choice([0, 0, 0.5, 10, 1e6])
                                       if isinstance(x, float) else x for x in row]
                                      if isinstance(row, list) else row
                                      for row in data["A"]["upper"]]
    return data


def mutate_text(rng: random.Random, text: str) -> str:
    ops = rng.choice([1, 1, 2, 4])
    for _ in range(ops):
        op = rng.random()
        i = rng.randrange(len(text) + 1)
        if op < 0.3:
            text = text[:i] + text[i + rng.randint(1, 5):]
        elif op < 0.55:
            text = text[:i] + rng.choice(["[", "]", "{", "}", ",", '"', "=", "\n", "e309", "nan",
                                          "\\", "#", "-", "0x", "\ufeff", *CONTROL]) + text[i:]
        elif op < 0.7 and text:  # a repeated line: a duplicate key in TOML or JSON
            lines = text.splitlines(keepends=True)
            j = rng.randrange(len(lines))
            lines.insert(j, lines[j] if not lines[j].rstrip().endswith("}")
                         else lines[j].rstrip().rstrip("}") + ', "alpha": 1.0}')
            text = "".join(lines)
        elif op < 0.85:
            text = text[:i]
        else:
            text = text.replace("1.0", rng.choice(["1.0e400", "1" * 4400, "1" * 5000, "-0",
                                                   "1_0", "0.0000001", "+inf"]), 1)
    return text


def case(rng: random.Random, tmp, n: int, cert: str):
    """(argv, files written) for case n."""
    plant, ctrl = tomllib.loads(PLANT), tomllib.loads(CTRL)
    kind = rng.choice(["plant", "plant", "controller", "controller", "certificate"])
    fmt = rng.choice(["toml", "json"])
    if kind == "certificate":
        fmt = "json"
        data = json.loads(cert)
        text = dump(mutate_structure(rng, data), "json") if rng.random() < 0.6 else \
            mutate_text(rng, cert)
    else:
        data = plant if kind == "plant" else ctrl
        text = dump(mutate_structure(rng, data), fmt) if rng.random() < 0.6 else \
            mutate_text(rng, dump(data, fmt))
    bad = tmp / f"case{n}-{kind}.{fmt}"
    bad.write_bytes(text.encode("utf-8", "surrogatepass"))
    good_plant, good_ctrl = tmp / "plant.toml", tmp / "ctrl.toml"
    if kind == "plant":
        argv = rng.choice([["analyze", bad], ["verify", bad, good_ctrl]])
    elif kind == "controller":
        argv = ["verify", good_plant, bad]
    else:
        return ["check-certificate", good_plant, good_ctrl, bad], bad, text
    return [*argv, *OPTIONS, "--json", tmp / "out.json"], bad, text


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    (d / "plant.toml").write_text(PLANT)
    (d / "ctrl.toml").write_text(CTRL)
    assert main(["verify", str(d / "plant.toml"), str(d / "ctrl.toml"), *OPTIONS,
                 "--certificate-out", str(d / "cert.json")]) == 0
    return d


@pytest.fixture
def short_branch_budget(monkeypatch):
    """Branch and bound (of inconclusive boxes) for 0.5 s instead of 20 s: same contract."""
    import functools

    import folmi.cli.analyze
    import folmi.cli.verify
    from folmi.stability import verify

    for mod in (folmi.cli.analyze, folmi.cli.verify):
        monkeypatch.setattr(mod, "verify", functools.partial(verify, budget=0.5))


def test_fuzz_contract(workdir, capsys, short_branch_budget):
    rng = random.Random(SEED)
    cert = (workdir / "cert.json").read_text()
    capsys.readouterr()
    codes: dict[int, int] = {}
    for n in range(CASES):
        argv, bad, text = case(rng, workdir, n, cert)
        out_json = workdir / "out.json"
        out_json.unlink(missing_ok=True)
        code = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        where = f"case {n}: folmi {' '.join(map(str, argv[:4]))}\n--- file:\n{text[:600]!r}\n" \
                f"--- stderr:\n{err[-2000:]}"
        codes[code] = codes.get(code, 0) + 1
        assert code in (0, 1, 2, 3), where
        assert "Traceback" not in err, where
        assert "\x1b" not in out + err and "\r" not in out + err, where
        if code == 2:
            lines = err.strip("\n").splitlines()
            assert len(lines) == 1 and lines[0].startswith(f"folmi {argv[0]}: "), where
            assert not out_json.exists(), where
        elif argv[0] != "check-certificate":
            assert json.loads(out_json.read_text())["verification"]["verdict"] in (
                "certified", "violated", "inconclusive"), where
        bad.unlink()
    # the mutations reach both sides of the contract: refusals and real verdicts
    assert codes.get(2, 0) > CASES / 4 and codes.get(0, 0) + codes.get(1, 0) > CASES / 10, codes
