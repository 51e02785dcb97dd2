"""folmi.mu: D–G scalings of the structured singular value proved on frequency intervals.

Facts checked: the enclosure of M(λ) contains M at sampled points of the interval; the
proof of H ≻ 0 refuses exactly when a perturbation inside the enclosure makes H singular
(scalar cases with known answers); Bauer–Fike proves only stable matrices; a box with a
member proved unstable is never certified; a scalar loop's margin −a0/r is bracketed; a
certificate file is re-proved, and rejected when tampered with, for a larger box or with a
gap in its frequencies.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import SMALL_CONTROLLER, SMALL_PLANT

import folmi
from folmi import certfile, mu
from folmi.certificates import Certificate
from folmi.io import plant_from_dict
from folmi.lmi.rigorous import Ball
from folmi.stability import open_loop
from folmi.uncertainty import scale_box


def scalar_plant(alpha: float, a0: float = -1.0, r: float = 0.5):
    """D^α x = a x, a in [a0 − r, a0 + r]: stable iff every a < 0; margin ρ* = −a0 / r."""
    return plant_from_dict({"alpha": alpha, "C": [[1.0]], "B": [[0.0]],
                            "A": {"lower": [[a0 - r]], "upper": [[a0 + r]]}}, "scalar")


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    d = tmp_path_factory.mktemp("mu")
    (d / "p.toml").write_text(SMALL_PLANT)
    (d / "k.toml").write_text(SMALL_CONTROLLER)
    plant = folmi.load_plant(d / "p.toml")
    return plant, folmi.load_controller(d / "k.toml", plant)


@pytest.fixture(scope="module")
def small_cert(small):
    plant, ctrl = small
    cert = mu.mu_certificate(plant, ctrl)
    assert cert.holds, cert.note
    return cert


# ---------------------------------------------------------------- the proof steps
def enclosure(mc, eps, m1=None, r=0.0):
    mc = np.atleast_2d(np.asarray(mc, dtype=complex))
    m1 = None if m1 is None else np.atleast_2d(np.asarray(m1, dtype=complex))
    return mu._Enclosure(mc, eps, float(np.linalg.norm(mc, 2)) * (1 + 1e-12), m1, r,
                         0.0 if m1 is None else float(np.linalg.norm(m1, 2)) * (1 + 1e-12))


@pytest.mark.parametrize("eps, holds", [(0.2, False), (0.12, False), (0.05, True)])
def test_scalar_h_proof_refuses_when_a_member_of_the_ball_reaches_mu_one(eps, holds):
    # k = 1, M = 0.9 + Δ, |Δ| <= ε: 1 − |M|² > 0 for all Δ iff 0.9 + ε < 1
    d, g = np.ones(1), np.zeros(1)
    assert mu._prove_h(enclosure(0.9, eps), d, g) is holds


@pytest.mark.parametrize("r, holds", [(0.15, False), (0.11, False), (0.05, True)])
def test_first_order_term_is_bounded_over_the_whole_disc(r, holds):
    # M = 0.9 − z, |z| <= r: z = −r gives |M| = 0.9 + r
    assert mu._prove_h(enclosure(0.9, 0.0, 1.0, r), np.ones(1), np.zeros(1)) is holds


def test_g_scaling_proves_a_complex_scalar_that_d_alone_cannot():
    # real δ with 1 − δ m = 0 needs m real: for m = 2j no real δ exists, and
    # H = d(1 − |m|²) − j g (m − m̄) = d(1 − 4) + 4g > 0 for g > 3d/4
    enc = enclosure(2j, 1e-3)
    assert not mu._prove_h(enc, np.ones(1), np.zeros(1))
    assert mu._prove_h(enc, np.ones(1), np.ones(1))
    assert not mu._prove_h(enc, np.ones(1), -np.ones(1))  # the sign of G matters
    assert not mu._prove_h(enc, -np.ones(1), np.ones(1))  # d < 0 proves nothing
    assert not mu._prove_h(enc, np.ones(1), np.array([np.nan]))


def test_enclosure_contains_m_on_the_interval(small):
    plant, ctrl = small
    data = mu._data(plant, ctrl)
    A0, Uf, Vf = data.A0.mid, data.Uc.re.mid, data.Vt.re.mid  # A_cl = A0 + Uf diag(δ) Vf
    k = Uf.shape[1]
    rng = np.random.default_rng(4)
    phi = plant.alpha * np.pi / 2
    checked = 0
    for lo, width in [(0.0, 0.5), (0.7, 0.4), (2.0, 1.5), (5.0, 0.2), (20.0, 10.0)]:
        p = mu._enclose(data, lo, lo + width)
        if p is None:
            continue
        s = 2.0 ** rng.integers(-3, 4, size=k).astype(float)  # exact diagonal scaling
        enc = mu._scaled(p, s)
        c = (2 * lo + width) / 2
        lam_c = c * np.exp(1j * phi)
        for w in np.concatenate([[lo, lo + width], rng.uniform(lo, lo + width, 8)]):
            lam = w * np.exp(1j * phi)
            M = Vf @ np.linalg.solve(lam * np.eye(len(A0)) - A0, Uf)
            M = (M * s[:, None]) / s[None, :]
            z = lam - lam_c
            assert np.linalg.norm(M - enc.Mc + z * enc.M1, 2) <= enc.eps
            checked += 1
    assert checked >= 30


def test_norm_bound_is_an_upper_bound():
    rng = np.random.default_rng(5)
    for shape in [(3, 3), (2, 5), (6, 2)]:
        X = rng.normal(size=shape) + 1j * rng.normal(size=shape)
        R = np.abs(rng.normal(size=shape)) * 1e-3
        b = mu._CB(Ball(X.real, R), Ball(X.imag, R))
        bound = mu._norm2(b)
        for _ in range(20):
            member = X + rng.uniform(-1, 1, shape) * R + 1j * rng.uniform(-1, 1, shape) * R
            assert np.linalg.norm(member, 2) <= bound
        assert bound <= np.linalg.norm(np.abs(X) + 2 * R, "fro")


@pytest.mark.parametrize("alpha, angle, stable", [
    (1.0, 100, True), (1.2, 100, False), (1.2, 115, True), (0.5, 50, True), (0.5, 40, False),
    (0.5, 0, False), (1.5, 180, True)])
def test_nominal_stability_of_a_rotation(alpha, angle, stable):
    # eigenvalues 2 e^{±i angle}: stable iff angle > απ/2
    t = np.radians(angle)
    A = 2 * np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    why = mu.nominal_stable(Ball(A, np.zeros((2, 2))), alpha)
    assert (why == "") is stable


def test_nominal_stability_fails_closed_on_a_defective_matrix():
    J = np.array([[-1.0, 1.0], [0.0, -1.0]])  # a Jordan block: no eigenvector basis
    assert mu.nominal_stable(Ball(J, np.zeros((2, 2))), 1.0) != ""
    assert mu.nominal_stable(Ball(np.array([[np.nan]]), np.zeros((1, 1))), 1.0) != ""


def test_nominal_stability_includes_the_ball_radius():
    A = np.diag([-1.0, -2.0])
    assert mu.nominal_stable(Ball(A, np.full((2, 2), 0.1)), 1.0) == ""
    assert mu.nominal_stable(Ball(A, np.full((2, 2), 1.5)), 1.0) != ""


# ---------------------------------------------------------------- verdicts
@pytest.mark.parametrize("alpha", [0.5, 1.0, 1.5])
def test_scalar_loop_is_certified_below_its_margin_and_never_above(alpha):
    p = scalar_plant(alpha)  # ρ* = 2: the member a = −1 + 0.5ρ reaches 0 at ρ = 2
    assert mu.mu_certificate(scale_box(p, 1.9), open_loop(p)).holds
    for rho in (2.0, 2.1, 3.0):
        assert not mu.mu_certificate(scale_box(p, rho), open_loop(p)).holds


def test_margin_brackets_the_scalar_margin():
    p = scalar_plant(0.8)
    m = folmi.robust_margin(p, None, method="mu", tolerance=0.02, budget=20)
    assert m.lower <= 2.0 <= m.upper
    assert m.lower > 1.9 and m.lower_certificate == "mu-scaling"
    assert m.critical_member is not None and m.critical_member.exact == "unstable"


def test_a_box_with_a_member_proved_unstable_is_not_certified(small):
    plant, ctrl = small
    z = folmi.robust_margin(plant, ctrl, tolerance=0.05, budget=20)
    assert np.isfinite(z.upper)  # a member proved unstable at scale z.upper
    assert not mu.mu_certificate(scale_box(plant, z.upper * 1.001), ctrl).holds
    lo = mu.mu_margin(plant, ctrl, tolerance=0.05, budget=20)
    assert lo.lower <= z.upper and lo.upper >= z.lower


# ---------------------------------------------------------------- certificate files
def test_certificate_file_is_reproved_and_bound_to_its_loop(small, small_cert, tmp_path):
    plant, ctrl = small
    cert = Certificate("mu-scaling", True, rigorous=True, mu=small_cert)
    data = certfile.certificate_dict(plant, ctrl, cert)
    folmi.json_schema("certificate")  # the schema names the kind
    import jsonschema

    jsonschema.validate(data, folmi.json_schema("certificate"))
    path = tmp_path / "c.json"
    path.write_text(json.dumps(data))
    parsed = certfile.parse(json.loads(path.read_text()))
    assert certfile.check(plant, ctrl, parsed).holds
    bigger = scale_box(plant, 1.05 * 3)
    assert not certfile.check(bigger, ctrl, parsed).holds  # another box (bound to its loop)


def test_certificate_proof_data_fails_for_another_box_gaps_and_tampering(small, small_cert):
    plant, ctrl = small
    ivs = small_cert.intervals
    assert mu.check_scalings(plant, ctrl, ivs)[0]
    z = folmi.robust_margin(plant, ctrl, tolerance=0.05, budget=20)
    assert not mu.check_scalings(scale_box(plant, z.upper * 1.05), ctrl, ivs)[0]
    assert not mu.check_scalings(plant, ctrl, ivs[:1] + ivs[2:])[0]  # a gap
    assert not mu.check_scalings(plant, ctrl, ivs[:-1])[0]  # stops short of R
    # the intervals' own scalings matter: swap them for D = I, G = 0 where G is needed,
    # or scale G up by 100
    k = len(ivs[0].d)
    bad = [mu.Scaling(s.lo, s.hi, s.d, 100 * s.g + 10 * np.ones(k), s.lam) for s in ivs]
    assert not mu.check_scalings(plant, ctrl, bad)[0]


def test_certificate_file_rejects_malformed_intervals(small, small_cert):
    plant, ctrl = small
    data = certfile.certificate_dict(plant, ctrl, Certificate("mu-scaling", True, mu=small_cert))
    for bad in ([], [{"omega": [1.0, 0.5], "d": [1.0], "g": [0.0]}],
                [{"omega": [0.0, 1.0], "d": [-1.0], "g": [0.0]}],
                [{"omega": [0.0, 1.0], "d": [1.0], "g": [0.0], "extra": 1}],
                [{"omega": [0.0, 1.0], "d": [1.0, 2.0], "g": [0.0]}]):
        with pytest.raises(folmi.InputError):
            certfile.parse({**data, "intervals": bad})


# ---------------------------------------------------------------- commands
def test_verify_falls_back_to_mu_when_the_vertices_are_not_enumerated(small, monkeypatch,
                                                                       tmp_path):
    from folmi import stability
    from folmi.cli import main

    plant, ctrl = small
    failed = Certificate("norm-bound-lmi", False, note="forced to fail")
    monkeypatch.setattr(stability, "_certify_common", lambda *a, **k: failed)
    v = folmi.verify(plant, ctrl, vertex_limit=2, samples=200, budget=30)
    assert v.certificate.kind == "mu-scaling" and v.certificate.holds
    assert str(v.verdict) == "certified"
    data = certfile.certificate_dict(plant, ctrl, v.certificate)
    (tmp_path / "p.toml").write_text(SMALL_PLANT)
    (tmp_path / "k.toml").write_text(SMALL_CONTROLLER)
    (tmp_path / "c.json").write_text(json.dumps(data))
    assert main(["check-certificate", str(tmp_path / "p.toml"), str(tmp_path / "k.toml"),
                 str(tmp_path / "c.json")]) == 0


def test_margin_command_with_method_mu_writes_valid_json(tmp_path, capsys):
    import jsonschema

    from folmi.cli import main

    (tmp_path / "p.toml").write_text('alpha = 0.8\nC = [[1.0]]\nB = [[0.0]]\n'
                                     '[A]\nlower = [[-1.5]]\nupper = [[-0.5]]\n')
    (tmp_path / "k.toml").write_text("order = 0\nD_C = [[0.0]]\n")
    out = tmp_path / "m.json"
    code = main(["margin", str(tmp_path / "p.toml"), str(tmp_path / "k.toml"), "--method",
                 "mu", "--budget", "20", "--tolerance", "0.05", "--samples", "100",
                 "--json", str(out)])
    assert code == 0  # ρ* = 2 > 1: certified
    data = json.loads(out.read_text())
    jsonschema.validate(data, folmi.json_schema("margin"))
    m = data["margin"]
    assert m["lower_certificate"] == "mu-scaling" and 1.9 < m["lower"] <= 2.0 <= m["upper"]
    assert "D-G scalings of mu" in capsys.readouterr().out
