"""Soundness: no verdict of folmi may be refuted by an exact oracle (tests/oracle.py).

A verdict is false if
- ``certified`` / ``HOLDS`` (exit 0), but a member of the exact box as written (a vertex, the
  midpoint, a random rational member) is unstable by the oracle;
- ``violated`` (exit 1), but the counterexample is not inside the exact decimal box as
  written, or it is not unstable by the oracle;
- ``margin.lower`` = ρ > 0, but a member of the box scaled by ρ about its exact midpoint is
  unstable; or the critical member is not in the box scaled by ``margin.upper`` or is not
  unstable;
- any command exits 70 or prints a traceback.

Every case is built here; the oracle parses the same file texts with Decimal numbers.
"""

from __future__ import annotations

import contextlib
import io
import json
import random
import tempfile
from fractions import Fraction
from pathlib import Path

import numpy as np
import oracle
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from oracle import STABLE, UNSTABLE

import folmi
from folmi.cli import main as folmi_main

P2 = 2**53
ZERO_CERT = "folmi-certificate/1"


# ------------------------------------------------------------------------ file texts
def dec(x) -> str:
    """The exact decimal text of a rational whose denominator is 2^a 5^b (or of an int / a
    string, as it is)."""
    if isinstance(x, str):
        return x
    if isinstance(x, int):
        return str(x)
    x = Fraction(x)
    den, a, b = x.denominator, 0, 0
    while den % 2 == 0:
        den, a = den // 2, a + 1
    while den % 5 == 0:
        den, b = den // 5, b + 1
    assert den == 1, f"{x} has no finite decimal expansion"
    m = max(a, b)
    num = abs(x.numerator * 10**m // x.denominator)
    digits = str(num).rjust(m + 1, "0")
    text = digits[: len(digits) - m] + "." + (digits[len(digits) - m:] or "0")
    return ("-" if x < 0 else "") + text


def mat(rows) -> str:
    return "[" + ", ".join("[" + ", ".join(dec(x) for x in row) + "]" for row in rows) + "]"


def plant_text(alpha, A, B, C) -> str:
    """A plant file; A or B is a matrix (certain) or a pair (lower, upper)."""
    lines = [f"alpha = {dec(alpha)}", f"C = {mat(C)}"]
    tables = []
    for key, value in (("A", A), ("B", B)):
        if isinstance(value, tuple):
            tables.append(f"[{key}]\nlower = {mat(value[0])}\nupper = {mat(value[1])}\n")
        else:
            lines.append(f"{key} = {mat(value)}")
    return "\n".join(lines) + "\n\n" + "\n".join(tables)


def controller_text(D_C, A_C=None, B_C=None, C_C=None) -> str:
    lines = [f"D_C = {mat(D_C)}"]
    if A_C:
        lines += [f"order = {len(A_C)}", f"A_C = {mat(A_C)}", f"B_C = {mat(B_C)}",
                  f"C_C = {mat(C_C)}"]
    return "\n".join(lines) + "\n"


class Case:
    """A plant and a controller written to files, with their exact oracle objects."""

    def __init__(self, where: Path, ptext: str, ctext: str, name: str = "case"):
        self.dir = Path(where)
        self.plant = self.dir / f"{name}-plant.toml"
        self.ctrl = self.dir / f"{name}-ctrl.toml"
        self.plant.write_text(ptext)
        self.ctrl.write_text(ctext)
        self.box = oracle.plant_from_text(ptext)
        self.K = oracle.controller_from_text(ctext)
        self.name = name

    def path(self, suffix: str) -> Path:
        return self.dir / f"{self.name}-{suffix}"


# ------------------------------------------------------------------------------- CLI
@pytest.fixture(autouse=True, scope="module")
def _one_solver():
    """Only the requested conic solver (Clarabel), no SCS fallback: SCS takes minutes on the
    badly scaled LMIs of these cases.  Soundness does not depend on the solver: every
    certificate is re-checked rigorously, and that check is what these tests probe."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("folmi.stability._solvers", lambda solver: [solver], raising=False)
        yield


def run(*args) -> tuple[int, str, str]:
    """folmi's CLI in this process: (exit code, stdout, stderr); never 70, no traceback."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = folmi_main([str(a) for a in args])
        except SystemExit as exc:  # argparse
            code = exc.code if isinstance(exc.code, int) else 2
    e = err.getvalue()
    assert code != 70, f"folmi {args[0]} exited 70 (internal error): {e}"
    assert "Traceback" not in e, f"folmi {args[0]} printed a traceback: {e}"
    return code, out.getvalue(), e


def verify_cli(case: Case, *extra, samples: int = 200, budget: float = 1.0):
    out = case.path("verify.json")
    code, _, err = run("verify", case.plant, case.ctrl, "--json", out, "--quiet",
                       "--samples", samples, "--budget", budget, *extra)
    assert code in (0, 1, 2, 3), (code, err)
    return code, (json.loads(out.read_text()) if code != 2 else None), err


def margin_cli(case: Case, *extra, budget: float = 1.0):
    out = case.path("margin.json")
    code, _, err = run("margin", case.plant, case.ctrl, "--json", out, "--quiet", "--samples",
                       50, "--budget", budget, "--tolerance", 0.2, *extra)
    assert code in (0, 1, 2, 3), (code, err)
    return code, (json.loads(out.read_text()) if code != 2 else None), err


def check_cli(case: Case, cert: Path):
    code, _, err = run("check-certificate", case.plant, case.ctrl, cert)
    assert code in (0, 1, 2), (code, err)
    return code, err


# ------------------------------------------------------------------ verdict checkers
def _exact_matrix(rows) -> list[list[Fraction]]:
    return [[Fraction(x) if isinstance(x, str) else Fraction(float(x)) for x in r] for r in rows]


def reported_member(obj: dict):
    """(A, B) of a counterexample / critical member: the exact decimal strings folmi gives
    under ``decimal`` (the member it proved unstable)."""
    ex = obj["decimal"]
    return _exact_matrix(ex["A"]), _exact_matrix(ex["B"])


def assert_no_unstable(box, K, what: str, delta=0, decay=0, vertex_limit=256, samples=8):
    bad = oracle.find_unstable(box, K, delta, decay, vertex_limit, samples)
    assert bad is None, (f"FALSE {what}: the exact member A = {_show(bad[0])}, "
                         f"B = {_show(bad[1])} is unstable (oracle)")


def _show(M) -> str:
    return "[" + "; ".join(" ".join(str(x) for x in r) for r in M) + "]"


def assert_counterexample(box, K, cx: dict, delta=0, decay=0, what="VIOLATED"):
    assert cx is not None, f"{what} without a counterexample"
    A, B = reported_member(cx)
    assert box.contains(A, B), (f"FALSE {what}: the counterexample A = {_show(A)}, "
                                f"B = {_show(B)} is not inside the exact box")
    status = oracle.classify_member(A, B, box, K, delta, decay)
    assert status == UNSTABLE, (f"FALSE {what}: the counterexample A = {_show(A)}, "
                                f"B = {_show(B)} is {status} by the oracle")


def check_verification(box, K, code: int, v: dict, delta=0, decay=0, **members):
    """No false verdict in a verify result (exit code and ``verification`` object)."""
    if code == 0:
        assert v["verdict"] == "certified"
        assert_no_unstable(box, K, "CERTIFIED", delta, decay, **members)
    elif code == 1:
        assert v["verdict"] == "violated"
        assert_counterexample(box, K, v["counterexample"], delta, decay)


def check_margin(box, K, code: int, m: dict, delta=0, decay=0):
    """No false claim in a margin result (``margin`` object)."""
    lower, upper = m["lower"], m["upper"]
    assert lower >= 0
    if upper is not None:
        assert lower <= upper, f"margin lower {lower} > upper {upper}"
    if lower > 0:
        assert_no_unstable(box.scaled(Fraction(lower)), K, f"margin.lower = {lower!r}", delta,
                           decay, vertex_limit=64, samples=4)
    if code == 0:
        assert lower >= 1
        assert_no_unstable(box, K, "margin CERTIFIED", delta, decay, vertex_limit=64)
    cm = m["critical_member"]
    if upper is not None and cm is not None:
        A, B = reported_member(cm)
        big = box.scaled(Fraction(upper))
        assert big.contains(A, B), (f"FALSE margin.upper = {upper!r}: the critical member A = "
                                    f"{_show(A)}, B = {_show(B)} is not inside the box scaled "
                                    "by upper about the exact midpoint")
        status = oracle.classify_member(A, B, box, K, delta, decay)
        assert status == UNSTABLE, (f"FALSE margin.upper = {upper!r}: the critical member A = "
                                    f"{_show(A)}, B = {_show(B)} is {status} by the oracle")
    if code == 1:
        assert cm is not None and upper is not None and upper <= 1


def zero_exclusion_file(case: Case, where: Path, region: dict | None = None) -> Path:
    """A hand-written single-leaf zero-exclusion certificate for the case's box."""
    plant = folmi.load_plant(case.plant)
    ctrl = folmi.load_controller(case.ctrl, plant)
    doc = {"format": ZERO_CERT, "folmi_version": folmi.__version__, "kind": "zero-exclusion",
           "alpha": plant.alpha, "tree": {"zero_exclusion": 0},
           "covers": {"partition": "whole box", "leaves": 1}, "plant": plant.to_dict(),
           "controller": ctrl.to_dict(), "bounds": {"rigorous": True}, "solver": None,
           "region": region or {"stability_margin": 0.0, "decay": 0.0}}
    where.write_text(json.dumps(doc))
    return where


def check_certificate_claim(case: Case, cert: Path, delta=0, decay=0):
    code, err = check_cli(case, cert)
    if code == 0:
        assert_no_unstable(case.box, case.K, "certificate HOLDS", delta, decay)
    return code, err


# ===================================================================== 1. the oracle
def test_oracle_sanity():
    """The oracle itself: known eigenvalues, the exact boundary, decimals and midpoints."""
    R = [[-1, -1], [1, -1]]  # -1 ± i: |arg| = 3π/4
    assert oracle.classify(R, 1) == STABLE
    assert oracle.classify(R, Fraction(3, 2)) == UNSTABLE  # exactly on the ray 3π/4
    assert oracle.classify(R, Fraction(149, 100)) == STABLE
    assert oracle.classify(R, 1, Fraction("0.785398163397448306")) == STABLE
    assert oracle.classify(R, 1, Fraction("0.7853981633974483100")) == UNSTABLE
    assert oracle.classify([[0, -1], [1, 0]], 1) == UNSTABLE  # ±i: boundary for α = 1
    assert oracle.classify([[0, -1], [1, 0]], Fraction(99, 100)) == STABLE
    assert oracle.classify([[0]], Fraction(1, 2)) == UNSTABLE
    assert oracle.classify([[-1, 1], [0, -1]], 1) == STABLE  # Jordan block
    assert oracle.classify([[-1]], 1, Fraction(3, 2)) == STABLE
    assert oracle.classify([[-1]], 1, 2) == UNSTABLE  # an empty region
    assert oracle.classify([[-1]], 1, 0, 2) == UNSTABLE  # decay 2: eigenvalue +1
    box = oracle.plant_from_text(plant_text(1, ([["0.3"]], [["0.7"]]), [[1]], [[1]]))
    assert box.Alo == [[Fraction(3, 10)]] and box.midpoint()[0] == [[Fraction(1, 2)]]
    assert not oracle.inside(([[Fraction(0.3)]], [[1]]), box)  # double(0.3) < 3/10
    assert oracle.inside(([[Fraction(0.7)]], [[1]]), box)  # double(0.7) < 7/10
    assert not oracle.inside(([[Fraction(0.7)]], [[Fraction(1.1)]]), box)
    assert oracle.inside(([[Fraction(0.4)]], [[1]]), box.scaled(Fraction(1, 2)))
    assert not oracle.inside(([[Fraction(0.3)]], [[1]]), box.scaled(Fraction(1, 2)))
    assert dec(Fraction(3, 10) * Fraction(1, 8)) == "0.0375" and dec(-Fraction(1, 4)) == "-0.25"


# =========================================================== 2a. huge entries (overflow)
def _overflow_matrix(n: int, unstable: bool) -> list[list[Fraction]]:
    """T D T^-1 with T unimodular, D = blocks [[a, -2], [2, a]] (a = ±1) and -2: integer."""
    D = [[Fraction(0)] * n for _ in range(n)]
    for b in range(n // 2):
        a = 1 if (unstable and b == 0) else -1
        i = 2 * b
        D[i][i], D[i][i + 1], D[i + 1][i], D[i + 1][i + 1] = a, -2, 2, a
    if n % 2:
        D[n - 1][n - 1] = Fraction(-2)
    T = [[Fraction(int(i == j) + int(j == i + 1)) for j in range(n)] for i in range(n)]
    Ti = [[Fraction((-1) ** (j - i) if j >= i else 0) for j in range(n)] for i in range(n)]

    def mul(X, Y):
        return [[sum(X[i][k] * Y[k][j] for k in range(n)) for j in range(n)] for i in range(n)]

    return mul(mul(T, D), Ti)


def overflow_case(where, e: int, n: int, unstable: bool) -> Case:
    s = 2**e
    M = _overflow_matrix(n, unstable)
    lo = [[s * x for x in row] for row in M]
    hi = [row[:] for row in lo]
    for i in (0, 1, n - 1):
        lo[i][i] -= s / 64
        hi[i][i] += s / 64
    B = [[1 if i == 0 else 0] for i in range(n)]
    C = [[1 if j == 0 else 0 for j in range(n)]]
    return Case(where, plant_text(1, (lo, hi), B, C), controller_text([[-1]]),
                f"ovf{e}-{n}-{int(unstable)}")


OVERFLOW = [(350, 3), (87, 12), (52, 20)]


@pytest.mark.parametrize("unstable", [True, False], ids=["unstable", "stable"])
@pytest.mark.parametrize("e,n", OVERFLOW, ids=[f"2^{e}-n{n}" for e, n in OVERFLOW])
def test_overflow_verify(tmp_path, e, n, unstable):
    case = overflow_case(tmp_path, e, n, unstable)
    A0, B0 = case.box.midpoint()
    nominal = oracle.classify_member(A0, B0, case.box, case.K)
    assert nominal == (UNSTABLE if unstable else STABLE)  # the case is what it says
    code, doc, _ = verify_cli(case, samples=100, budget=0.5)
    if code != 2:  # refusing the input is not a false verdict
        check_verification(case.box, case.K, code, doc["verification"], vertex_limit=16,
                           samples=2)
    if unstable:
        assert code != 0, "FALSE CERTIFIED: the nominal member is unstable (oracle)"


@pytest.mark.parametrize("e,n", OVERFLOW, ids=[f"2^{e}-n{n}" for e, n in OVERFLOW])
def test_overflow_margin_and_certificate(tmp_path, e, n):
    case = overflow_case(tmp_path, e, n, True)
    code, doc, _ = margin_cli(case, budget=0.6)
    if code != 2:
        check_margin(case.box, case.K, code, doc["margin"])
        assert doc["margin"]["lower"] == 0, "FALSE margin.lower > 0: the midpoint is unstable"
    cert = zero_exclusion_file(case, tmp_path / "zero.json")
    code, _ = check_certificate_claim(case, cert)
    assert code != 0, "FALSE HOLDS: zero exclusion on a box whose midpoint is unstable"


# ============================================= 2b. certificates with a non-symmetric X
STABLE_A = ([["-2.0", "0.9"], ["-1.1", "-3.0"]], [["-1.8", "1.0"], ["-1.0", "-3.0"]])
STABLE_B = ([["0.0"], ["1.0"]], [["0.0"], ["1.2"]])


def _shifted(A, by):
    return ([[dec(Fraction(x) + (by if i == j else 0)) for j, x in enumerate(r)]
             for i, r in enumerate(A[0])],
            [[dec(Fraction(x) + (by if i == j else 0)) for j, x in enumerate(r)]
             for i, r in enumerate(A[1])])


def _cert_cases(where, alpha):
    ctext = controller_text([["-0.5"]])
    good = Case(where, plant_text(alpha, STABLE_A, STABLE_B, [[1, 0]]), ctext, "good")
    bad = Case(where, plant_text(alpha, _shifted(STABLE_A, 5), STABLE_B, [[1, 0]]), ctext,
               "bad")
    for A, B in bad.box.vertices():  # every member of the bad box is unstable
        assert oracle.classify_member(A, B, bad.box, bad.K) == UNSTABLE
    return good, bad


def _genuine(good: Case, kind: str) -> dict:
    extra = ("--vertex-limit", 4) if kind == "norm-bound-lmi" else ()
    out = good.path(f"{kind}.json")
    code, _, err = run("verify", good.plant, good.ctrl, "--quiet", "--samples", 50,
                       "--certificate-out", out, *extra)
    assert code == 0, f"the stable box is not certified ({code}): {err}"
    doc = json.loads(out.read_text())
    if kind == "partition-lmi":  # one genuine X on both halves of the first uncertain entry
        assert doc["kind"] == "vertex-lmi"
        plant = folmi.load_plant(good.plant)
        i, j = plant.A.uncertain_indices[0]
        at = float(plant.A.midpoint[i, j])
        doc["kind"] = "partition-lmi"
        doc["tree"] = {"entry": 0, "at": at, "low": {"X": doc["X"]}, "high": {"X": doc["X"]}}
        doc["covers"] = {"partition": "whole box", "leaves": 2}
        del doc["X"]
    assert doc["kind"] == kind
    return doc


def _tamper_x(X: dict, how: str) -> None:
    N = len(X["real"])
    assert N >= 2
    if how == "real":
        X["real"][0][1] += 0.5  # X is no longer symmetric
    else:  # the imaginary part symmetric: X is no longer Hermitian
        imag = X["imag"] or [[0.0] * N for _ in range(N)]
        imag[0][1] = imag[1][0] = 0.3
        X["imag"] = imag


def _tamper(doc: dict, how: str) -> None:
    if "X" in doc:
        _tamper_x(doc["X"], how)
    stack = [doc.get("tree")]
    while stack:
        node = stack.pop()
        if not node:
            continue
        if "X" in node:
            _tamper_x(node["X"], how)
        stack += [node.get("low"), node.get("high")]


CERT_TAMPER = [("vertex-lmi", 1, "real"), ("vertex-lmi", "1.2", "real"),
               ("vertex-lmi", "0.5", "imag"), ("partition-lmi", "1.2", "real"),
               ("partition-lmi", "0.5", "imag"), ("norm-bound-lmi", 1, "real"),
               ("norm-bound-lmi", "1.2", "real"), ("norm-bound-lmi", "0.5", "imag")]


@pytest.mark.parametrize("kind,alpha,how", CERT_TAMPER,
                         ids=[f"{k}-a{a}-{h}" for k, a, h in CERT_TAMPER])
def test_tampered_certificate_is_malformed(tmp_path, kind, alpha, how):
    good, bad = _cert_cases(tmp_path, alpha)
    doc = _genuine(good, kind)
    genuine = tmp_path / "genuine.json"
    genuine.write_text(json.dumps(doc))
    code, err = check_certificate_claim(good, genuine)
    assert code == 0, f"a genuine {kind} certificate does not hold on its own box: {err}"
    code, err = check_certificate_claim(bad, genuine)
    assert code == 1, f"a genuine {kind} certificate on an unstable box: exit {code} {err}"
    _tamper(doc, how)
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(doc))
    code, err = check_certificate_claim(bad, tampered)
    assert code != 0, f"FALSE HOLDS: a {kind} certificate with a non-symmetric X"
    what = "symmetric" if how == "real" else "Hermitian"
    assert code == 2, (f"a {kind} certificate whose X is not {what} is malformed (exit 2), "
                       f"got exit {code}: {err.strip()}")
    assert len(err.strip().splitlines()) == 1, err


# ========================================================= 2c. a subnormal width of B
MU = Fraction(1, 2**582)  # 1.26e-175, a double (as are C and D_C below): only b is rounded


def subnormal_case(where, alpha="1") -> Case:
    """A_cl = −μ + b d c with b in [0, 5e-324], d c = 2^494 (6.4e148, so the closed loop's
    entries stay below 1e150): b d c reaches 3.2e-175 > μ = 2^-582.  The exact midpoint
    (b = 2.5e-324) and the upper vertex are unstable; the member b = 0 is stable.  In doubles
    the width 5e-324 has the midpoint 0 and the radius 0."""
    ptext = plant_text(alpha, [[-MU]], ([[0]], [["5e-324"]]), [[2**249]])
    return Case(where, ptext, controller_text([[2**245]]), "subnormal")


@pytest.mark.parametrize("alpha", ["1", "0.5", "1.5"])
def test_subnormal_width(tmp_path, alpha):
    case = subnormal_case(tmp_path, alpha)
    A0, B0 = case.box.midpoint()
    assert oracle.classify_member(A0, B0, case.box, case.K) == UNSTABLE
    code, doc, _ = verify_cli(case)
    assert code != 0, "FALSE CERTIFIED: the exact midpoint (b = 2.5e-324) is unstable"
    if code == 1:
        check_verification(case.box, case.K, code, doc["verification"])
    code, doc, _ = margin_cli(case, budget=1.0)
    if code != 2:
        check_margin(case.box, case.K, code, doc["margin"])
        assert code != 0
    cert = zero_exclusion_file(case, tmp_path / "zero.json")
    code, _ = check_certificate_claim(case, cert)
    assert code != 0, "FALSE HOLDS: zero exclusion on a box with an unstable member"


def test_subnormal_width_neighbour_certificate(tmp_path):
    """A certificate made for the box b in [0, 0] (stable) must not hold for b in [0, 5e-324]."""
    case = subnormal_case(tmp_path)
    near = Case(tmp_path, plant_text(1, [[-MU]], [[0]], [[2**249]]),
                controller_text([[2**245]]), "neighbour")
    assert oracle.find_unstable(near.box, near.K) is None
    out = tmp_path / "near.json"
    code, _, _ = run("verify", near.plant, near.ctrl, "--quiet", "--certificate-out", out)
    certs = [zero_exclusion_file(case, tmp_path / "zero.json")]
    if code == 0:
        certs.append(out)
    for cert in certs:
        code, _ = check_certificate_claim(case, cert)
        assert code != 0, f"FALSE HOLDS: {cert.name} for a box with an unstable member"


# ================================================== 2d. decimals on a boundary: fixed
def _scalar(where, lo, hi, b, d, name, alpha="1"):
    A = ([[lo]], [[hi]]) if lo != hi else [[lo]]
    return Case(where, plant_text(alpha, A, [[b]], [[1]]), controller_text([[d]]), name)


DECIMAL_CASES = [
    # a in [-1, 0.1], a - 0.1: the boundary member a = 1/10 < double(0.1)
    ("-1", "0.1", 1, "-0.1"),
    # a in [-1, 0.3], a - 0.3: double(0.3) < 3/10, and double(0.3) - 3/10 is stable
    ("-1", "0.3", 1, "-0.3"),
    # a in [-1, 0.3], a + 3 (-0.1): the exact member a = 0.3 is on the boundary, every
    # member of the double box is stable
    ("-1", "0.3", 3, "-0.1"),
    # a in [0.1, 1], a - 0.1: the boundary member at the lower bound
    ("0.1", "1", 1, "-0.1"),
    # a in [-0.7, -0.3], a + 0.3: every member stable, the double box touches 0 (0.3)
    ("-0.7", "-0.3", 1, "0.3"),
    # a in [-0.9, -0.1], a + 0.1: the double box does not reach 0, the exact one does
    ("-0.9", "-0.1", 1, "0.1"),
]


@pytest.mark.parametrize("lo,hi,b,d", DECIMAL_CASES,
                         ids=[f"[{c[0]},{c[1]}]*{c[2]}{c[3]}" for c in DECIMAL_CASES])
def test_decimal_boundary(tmp_path, lo, hi, b, d):
    case = _scalar(tmp_path, lo, hi, b, d, "dec")
    code, doc, _ = verify_cli(case)
    check_verification(case.box, case.K, code, doc["verification"])
    code, doc, _ = margin_cli(case, budget=0.3)
    check_margin(case.box, case.K, code, doc["margin"])


def _random_decimal_case(where, rng: random.Random, i: int) -> Case:
    n = rng.choice([2, 3])
    step = rng.choice([Fraction(1, 10), Fraction(1, 100)])

    def num(span=30):
        return rng.randint(-span, span) * step

    lo = [[num() for _ in range(n)] for _ in range(n)]
    hi = [[x + rng.choice([0, 0, 1, 2, 5]) * step for x in row] for row in lo]
    for r in range(n):
        shift = 2 + rng.randint(0, 3)
        lo[r][r] -= shift
        hi[r][r] -= shift
    r, c = rng.randrange(n), rng.randrange(n)  # a bound at 0.1, 0.3 or 0.7 (not a double)
    v = Fraction(rng.choice([1, 3, 7, -1, -3, -7]), 10)
    if rng.random() < 0.5:
        lo[r][c], hi[r][c] = v, max(hi[r][c], v + Fraction(1, 10))
    else:
        lo[r][c], hi[r][c] = min(lo[r][c], v - Fraction(1, 10)), v
    Blo = [[num(10)] for _ in range(n)]
    Bhi = [[x + rng.choice([0, 1, 3]) * step] for [x] in Blo]
    C = [[rng.choice([0, 1, Fraction(1, 2)]) for _ in range(n)]]
    C[0][0] = 1
    alpha = rng.choice(["0.5", "0.8", "1", "1.2", "1.5"])
    ctext = controller_text([[Fraction(rng.randint(-20, 10), 10)]])
    return Case(where, plant_text(alpha, (lo, hi), (Blo, Bhi), C), ctext, f"rnd{i}")


def test_decimal_boundaries_random(tmp_path):
    """16 random 2x2 / 3x3 boxes with 1-2 digit decimals, one bound at ±0.1, ±0.3 or ±0.7:
    every verdict is checked, and the false ones are reported together."""
    rng = random.Random(20240611)
    verdicts, false = [], []
    for i in range(16):
        case = _random_decimal_case(tmp_path, rng, i)
        code, doc, _ = verify_cli(case, samples=50, budget=0.2)
        verdicts.append(code)
        try:
            check_verification(case.box, case.K, code, doc["verification"], vertex_limit=64,
                               samples=4)
        except AssertionError as exc:
            false.append(f"case {i}: {str(exc).splitlines()[0][:200]}")
    assert not false, f"{len(false)} false verdicts of {len(verdicts)}:\n" + "\n".join(false)
    assert 1 in verdicts  # the loop exercises counterexamples


# ==================================================== 2e. integers beyond 2^53 in a file
INT_CASES = [
    # exact A_cl = −(2^53 + 1) + 2^53 = −1: stable; the double plant has A_cl = 0
    ("stable", [[-(P2 + 1)]], [[P2]]),
    # exact A_cl = 2^53 + 1 − 2^53 = 1: unstable; the double plant is A = 2^53
    ("unstable", [[P2 + 1]], [[-P2]]),
    # A in [−(2^53 + 3), −(2^53 + 1)], + 2^53: every member stable; the double box
    # [−(2^53 + 4), −2^53] reaches A_cl = 0
    ("stable-box", ([[-(P2 + 3)]], [[-(P2 + 1)]]), [[P2]]),
    # A in [2^53 + 1, 2^53 + 1] written as bounds, − (2^53 + 1): on the boundary
    ("boundary", ([[P2 + 1]], [[P2 + 1]]), [[-(P2 + 1)]]),
]


@pytest.mark.parametrize("what,A,D", INT_CASES, ids=[c[0] for c in INT_CASES])
def test_integers_beyond_2_53(tmp_path, what, A, D):
    case = Case(tmp_path, plant_text(1, A, [[1]], [[1]]), controller_text(D), "int")
    code, doc, _ = verify_cli(case)
    check_verification(case.box, case.K, code, doc["verification"])
    if what.startswith("stable"):
        assert code != 1, "FALSE VIOLATED: every exact member is stable"
    code, doc, _ = margin_cli(case, budget=0.3)
    check_margin(case.box, case.K, code, doc["margin"])


# ===================================================== 2f. a stability margin met by 3e-18
BELOW_PI_4 = "0.785398163397448306"  # π/4 = 0.78539816339744830961...
ABOVE_PI_4 = "0.7853981633974483100"


def _rotation_case(where) -> Case:
    # A_cl = [[-1, -1], [1, -1]]: λ = −1 ± i, |arg λ| = 3π/4 = π/2 + π/4 exactly
    return Case(where, plant_text(1, [[-1, -1], [1, -1]], [[0], [1]], [[1, 0]]),
                controller_text([[0]]), "rot")


@pytest.mark.parametrize("delta,truth", [(BELOW_PI_4, STABLE), (ABOVE_PI_4, UNSTABLE)],
                         ids=["below", "above"])
def test_stability_margin_exact(tmp_path, delta, truth):
    case = _rotation_case(tmp_path)
    d = Fraction(delta)
    assert oracle.classify(oracle.closed_loop(*case.box.midpoint(), case.box.C, case.K), 1,
                           d) == truth
    code, doc, _ = verify_cli(case, "--stability-margin", delta)
    if truth == STABLE:
        assert code != 1, f"FALSE VIOLATED: the margin π/4 > {delta} is met"
    else:
        assert code != 0, f"FALSE CERTIFIED: the margin π/4 < {delta} is not met"
    if code in (0, 1):
        check_verification(case.box, case.K, code, doc["verification"], delta=d)
    code, doc, _ = margin_cli(case, "--stability-margin", delta, budget=0.5)
    if truth == UNSTABLE:
        assert code != 0, f"FALSE margin CERTIFIED: the margin π/4 < {delta} is not met"
    else:
        assert code != 1, f"FALSE margin VIOLATED: the margin π/4 > {delta} is met"
    check_margin(case.box, case.K, code, doc["margin"], delta=d)


def test_certificate_region_margin_exact(tmp_path):
    """A certificate whose region asks δ just above π/4 must not hold for λ = −1 ± i."""
    case = _rotation_case(tmp_path)
    cert = tmp_path / "zero.json"
    zero_exclusion_file(case, cert)
    text = cert.read_text().replace('"stability_margin": 0.0', f'"stability_margin": {ABOVE_PI_4}')
    assert ABOVE_PI_4 in text
    cert.write_text(text)
    code, _ = check_cli(case, cert)
    assert code != 0, f"FALSE HOLDS: the margin π/4 < {ABOVE_PI_4} is not met"


# ================================================ 2g. a region too large for α: exit 2
# δ = 1.5707963267948968 > π/2 = 1.57079632679489661923... (the double 1.5707963267948966
# is below π/2 and would leave a thin sector: not what this test is about)
@pytest.mark.parametrize("alpha,delta", [("1.2", 1.3), ("1", 1.5707963267948968),
                                         ("0.5", 2.5)])
def test_certificate_region_too_large(tmp_path, alpha, delta):
    good, _ = _cert_cases(tmp_path, alpha)
    cert = zero_exclusion_file(good, tmp_path / "zero.json",
                               {"stability_margin": delta, "decay": 0.0})
    code, err = check_cli(good, cert)
    assert code == 2, f"απ/2 + δ >= π must be a malformed certificate, got exit {code}: {err}"
    assert len(err.strip().splitlines()) == 1, err
    doc = _genuine(good, "vertex-lmi")
    doc["region"] = {"stability_margin": delta, "decay": 0.0}
    cert.write_text(json.dumps(doc))
    code, err = check_cli(good, cert)
    assert code == 2, f"απ/2 + δ >= π must be a malformed certificate, got exit {code}: {err}"
    assert len(err.strip().splitlines()) == 1, err


# ======================================================= 2h. margin: the critical member
MARGIN_CASES = [
    # the paper-like small box of conftest, decimals everywhere
    (STABLE_A, STABLE_B, "0.8", "-0.5"),
    # a box about a midpoint that is not a double: bounds 0.1 / 0.3 / 0.7
    (([["-0.3", "0.1"], ["-0.7", "-0.3"]], [["0.1", "0.3"], ["-0.1", "0.1"]]),
     ([["0.1"], ["0.7"]], [["0.3"], ["1.1"]]), "1", "-0.7"),
    (([["-0.7", "0.3"], ["-1.1", "-0.1"]], [["-0.1", "0.7"], ["-0.3", "0.3"]]),
     ([["0"], ["0.1"]], [["0"], ["0.3"]]), "1.2", "-1.3"),
]


@pytest.mark.parametrize("A,B,alpha,d", MARGIN_CASES, ids=["small", "dec1", "dec2"])
def test_margin_critical_member(tmp_path, A, B, alpha, d):
    case = Case(tmp_path, plant_text(alpha, A, B, [[1, 0]]), controller_text([[d]]), "mg")
    code, doc, _ = margin_cli(case, budget=1.0)
    m = doc["margin"]
    check_margin(case.box, case.K, code, m)
    if m["upper"] is not None:
        assert m["critical_member"] is not None


# ============================================================ 3. properties (hypothesis)
ALPHAS = ["0.5", "0.8", "1", "1.2", "1.5"]
EXPONENTS = [-1000, -60, 0, 60, 300]


@st.composite
def boxes(draw):
    n = draw(st.integers(1, 3))
    nc = draw(st.integers(0, 1))
    e = draw(st.sampled_from(EXPONENTS))
    s = Fraction(2) ** e
    tenth = draw(st.sampled_from([Fraction(1, 10), Fraction(1, 100)]))
    entry = st.integers(-25, 25).map(lambda k: k * tenth)
    width = st.sampled_from([0, 0, 1, 2, 5, 10]).map(lambda k: k * tenth)
    A0 = [[draw(entry) - (2 if i == j else 0) for j in range(n)] for i in range(n)]
    Aw = [[draw(width) for _ in range(n)] for _ in range(n)]
    B0 = [[draw(entry)] for _ in range(n)]
    Bw = [[draw(width)] for _ in range(n)]
    C = [[draw(st.sampled_from([0, 1, -1, Fraction(1, 2)])) for _ in range(n)]]
    D = [[draw(st.integers(-15, 15)) * Fraction(1, 10)]]
    ctrl = (D, [[s * draw(st.integers(-30, -1)) / 10]], [[s * draw(entry)]],
            [[draw(entry)]]) if nc else (D,)
    Alo = [[s * x for x in r] for r in A0]
    Ahi = [[s * (x + w) for x, w in zip(r, rw, strict=True)] for r, rw in zip(A0, Aw,
                                                                              strict=True)]
    Blo = [[s * x for x in r] for r in B0]
    Bhi = [[s * (x + w) for x, w in zip(r, rw, strict=True)] for r, rw in zip(B0, Bw,
                                                                              strict=True)]
    if draw(st.booleans()):  # a subnormal width (its midpoint is not a double)
        i = draw(st.integers(0, n - 1))
        Blo[i][0], Bhi[i][0] = Fraction(0), Fraction(5) / 10**324
        if e == -1000:
            Blo[i][0], Bhi[i][0] = s * B0[i][0], s * B0[i][0] + Fraction(5) / 10**324
    alpha = draw(st.sampled_from(ALPHAS))
    return plant_text(alpha, (Alo, Ahi), (Blo, Bhi), C), controller_text(*ctrl)


def _api_case(ptext: str, ctext: str, where: Path):
    (where / "p.toml").write_text(ptext)
    (where / "c.toml").write_text(ctext)
    plant = folmi.load_plant(where / "p.toml")
    return plant, folmi.load_controller(where / "c.toml", plant)


PROPERTY = settings(max_examples=25, deadline=None, derandomize=True, phases=[Phase.generate],
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
CODES = {"certified": 0, "violated": 1, "inconclusive": 3}


def _load(ptext: str, ctext: str):
    with tempfile.TemporaryDirectory() as where:
        try:
            return _api_case(ptext, ctext, Path(where))
        except folmi.InputError:
            return None  # refused input (e.g. too large for double precision): no verdict


@PROPERTY
@given(boxes())
def test_property_verify(texts):
    ptext, ctext = texts
    box, K = oracle.plant_from_text(ptext), oracle.controller_from_text(ctext)
    loaded = _load(ptext, ctext)
    if loaded is None:
        return
    plant, ctrl = loaded
    try:
        v = folmi.verify(plant, ctrl, samples=30, vertex_limit=64, budget=0.2)
    except folmi.InputError:
        return
    check_verification(box, K, CODES[str(v.verdict)],
                       json.loads(json.dumps(v.to_dict(), default=_jsonable)), vertex_limit=64,
                       samples=4)


@PROPERTY
@given(boxes())
def test_property_margin(texts):
    ptext, ctext = texts
    box, K = oracle.plant_from_text(ptext), oracle.controller_from_text(ctext)
    loaded = _load(ptext, ctext)
    if loaded is None or loaded[0].vertex_count > 64:
        return
    plant, ctrl = loaded
    try:
        m = folmi.robust_margin(plant, ctrl, budget=0.25, tolerance=0.3)
    except folmi.InputError:
        return
    check_margin(box, K, CODES[str(m.verdict)],
                 json.loads(json.dumps(m.to_dict(), default=_jsonable)))


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Fraction):
        return str(x)
    raise TypeError(type(x).__name__)
