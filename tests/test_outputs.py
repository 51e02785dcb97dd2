"""No input overwritten, nothing half-written: every command's outputs are checked first
and committed together (issue: hardening of the newer commands)."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest
from conftest import SMALL_CONTROLLER, SMALL_PLANT

from folmi.cli import main
from folmi.io import write_files_atomic

FAST = ["--samples", "20"]


@pytest.fixture
def files(tmp_path):
    """A small plant and controller as TOML, and the plant again as JSON."""
    import folmi

    plant, ctrl = tmp_path / "p.toml", tmp_path / "k.toml"
    plant.write_text(SMALL_PLANT)
    ctrl.write_text(SMALL_CONTROLLER)
    pj = tmp_path / "p.json"
    folmi.load_plant(plant)  # parses
    pj.write_text(_plant_json(folmi.load_plant(plant)))
    return plant, ctrl, pj


def _plant_json(plant) -> str:
    import json

    return json.dumps({"alpha": plant.alpha, "C": plant.C.tolist(),
                       "A": {"lower": plant.A.lower.tolist(), "upper": plant.A.upper.tolist()},
                       "B": {"lower": plant.B.lower.tolist(), "upper": plant.B.upper.tolist()}})


def refused(argv, capsys, *fragments) -> str:
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse's own one-line usage error
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


def snapshot(folder) -> dict:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


@pytest.mark.parametrize("argv, option", [
    (["margin", "{pj}", "{k}", "--json", "{pj}"], "--json"),
    (["margin", "{p}", "{k}", "--json", "{k}"], "--json"),
    (["realize", "{p}", "{k}", "-o", "{k}"], "--output"),
    (["realize", "{p}", "{k}", "-o", "{d}/r.json", "--header", "{p}"], "--header"),
    (["sweep", "{pj}", "--out", "{d}/s.csv", "--json", "{pj}"], "--json"),
    (["sweep", "{p}", "--out", "{p}"], "--out"),
    (["sweep", "{p}", "--task", "verify", "--controller", "{k}", "--out", "{k}"], "--out"),
    (["plot", "eigenvalues", "{p}", "{k}", "-o", "{d}/x.png", "--samples", "0"], None),
])
def test_no_command_overwrites_its_inputs(tmp_path, files, capsys, argv, option):
    p, k, pj = files
    before = snapshot(tmp_path)
    argv = [a.format(p=p, k=k, pj=pj, d=tmp_path) for a in argv]
    if option is None:  # plot: the figure path is the plant (the png suffix is checked first)
        png = tmp_path / "plant.png"
        png.write_bytes(p.read_bytes())
        argv = ["plot", "eigenvalues", str(png), str(k), "-o", str(png), "--samples", "0"]
        before = snapshot(tmp_path)
        option = "--output"
    refused(argv, capsys, option, "input file")
    assert snapshot(tmp_path) == before


def test_realize_refuses_one_file_for_two_outputs(tmp_path, files, capsys):
    p, k, _ = files
    before = snapshot(tmp_path)
    refused(["realize", p, k, "-o", tmp_path / "r.json", "--header", tmp_path / "r.json"],
            capsys, "--header", "also the file of --output")
    assert snapshot(tmp_path) == before


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
@pytest.mark.parametrize("argv", [
    ["simulate", "{p}", "{k}", "--t-final", "1", "--steps", "20", "--csv", "{d}/ok.csv",
     "--json", "{fifo}"],
    ["verify", "{p}", "{k}", *FAST, "--json", "{d}/ok.json", "--certificate-out", "{fifo}"],
    ["realize", "{p}", "{k}", "-o", "{d}/ok.json", "--header", "{fifo}", "--check", "none"],
])
def test_a_failing_output_leaves_no_other_output(tmp_path, files, capsys, argv):
    """The last output is a FIFO with no reader: the write fails (exit 2) and the outputs
    before it, computed and ready, are not written either."""
    p, k, _ = files
    fifo = tmp_path / "nobody.fifo"
    os.mkfifo(fifo)
    argv = [a.format(p=p, k=k, d=tmp_path, fifo=fifo) for a in argv]
    refused(argv, capsys, "nobody.fifo", "no reader")
    assert sorted(x.name for x in tmp_path.iterdir()) == sorted(
        ["p.toml", "k.toml", "p.json", "nobody.fifo"])


def test_design_writes_controller_and_json_together(tmp_path, files, capsys):
    p, _, _ = files
    fifo = tmp_path / "nobody.fifo"
    os.mkfifo(fifo)
    refused(["design", p, "--order", "0", "--method", "paper", *FAST,
             "--quiet", "--controller-out", tmp_path / "c.toml", "--json", fifo], capsys, "--json")
    assert not (tmp_path / "c.toml").exists()


def test_a_failing_standard_output_leaves_no_file(tmp_path, files, capsys, monkeypatch):
    """simulate prints its summary before it writes: stdout on a full disk, no CSV."""
    p, k, _ = files

    def full():
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(sys.stdout, "flush", full)
    try:
        code = main(["simulate", str(p), str(k), "--t-final", "1", "--steps", "20",
                     "--csv", str(tmp_path / "s.csv")])
    finally:
        monkeypatch.undo()
    assert code == 2
    assert not (tmp_path / "s.csv").exists()


def test_write_files_atomic_is_all_or_nothing(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    with pytest.raises(OSError) as info:
        write_files_atomic([(a, b"new a"), (b, b"new b"), (fifo, b"x")])
    assert info.value.filename == str(fifo)
    assert a.read_text() == "old a" and not b.exists()
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.txt", "f"]  # no temporary file
    write_files_atomic([(a, b"new a"), (b, b"new b")])
    assert a.read_text() == "new a" and b.read_text() == "new b"


@pytest.mark.parametrize("argv, option", [
    (["plot", "eigenvalues", "{p}", "{k}", "-o", "{d}/e.png", "--dpi", "1e-300"], "--dpi"),
    (["plot", "eigenvalues", "{p}", "{k}", "-o", "{d}/e.png", "--dpi", "\u0663"], "--dpi"),
    (["verify", "{p}", "{k}", "--samples", "\u0663"], "--samples"),
    (["simulate", "{p}", "{k}", "--t-final", "1", "--x0", "\u0661,0"], "--x0"),
    (["plot", "bode", "{p}", "{k}", "-o", "{d}/b.png", "--omega", "1e-300,1e300"], "--omega"),
    (["realize", "{p}", "{k}", "-o", "{d}/r.json", "--band", "1e-300,1e300"], "--band"),
    (["realize", "{p}", "{k}", "-o", "{d}/r.json", "--band", "\u0661,2"], "--band"),
    (["reproduce", "{d}/rep", "--dpi", "3"], "--dpi"),
])
def test_option_ranges_are_checked_when_parsed(tmp_path, files, capsys, argv, option):
    """Options that once ended in an internal error (exit 70) or a half-written folder."""
    p, k, _ = files
    before = snapshot(tmp_path)
    refused([a.format(p=p, k=k, d=tmp_path) for a in argv], capsys, option)
    assert snapshot(tmp_path) == before and not (tmp_path / "rep").exists()


# --- readers: one reader with the size, type and depth limits for every file -----------

def _realization(tmp_path, files, capsys) -> dict:
    import json

    p, k, _ = files
    out = tmp_path / "r.json"
    assert main(["realize", str(p), str(k), "-o", str(out), "--check", "none"]) == 0
    capsys.readouterr()
    return json.loads(out.read_text())


def _simulate_realized(p, k, r):
    return ["simulate", p, k, "--t-final", "1", "--steps", "20", "--controller-realization", r]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_realization_reader_refuses_a_fifo(tmp_path, files, capsys):
    p, k, _ = files
    fifo = tmp_path / "r.json"
    os.mkfifo(fifo)  # no writer: reading it would block forever
    refused(_simulate_realized(p, k, fifo), capsys, "r.json", "FIFO")


@pytest.mark.parametrize("change, key", [
    (lambda d: d.update(state_map=[1, 2]), "state_map"),
    (lambda d: d["system"].update(A=[["1"]]), "system.A"),
    (None, "nested too deeply"),
])
def test_realization_reader_refuses_malformed_content(tmp_path, files, capsys, change, key):
    import json

    p, k, _ = files
    data = _realization(tmp_path, files, capsys)
    bad = tmp_path / "bad.json"
    if change is None:  # 1,000 levels: json.dumps itself cannot write it
        text = json.dumps(data)
        bad.write_text(text[:-1] + ', "deep": ' + "[" * 1000 + "]" * 1000 + "}")
    else:
        change(data)
        bad.write_text(json.dumps(data))
    refused(_simulate_realized(p, k, bad), capsys, "bad.json", key)


def test_a_byte_order_mark_is_named(tmp_path, files, capsys):
    p, k, _ = files
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    refused(["verify", bom, k, *FAST], capsys, "bom.toml", "byte-order mark")


@pytest.mark.parametrize("cell, problem", [
    ("abc", "column order"), ("nan", "column order"), ("1e999", "column order"),
    ("header", "header repeated"),
])
def test_sweep_results_with_bad_input_cells_are_refused(tmp_path, files, capsys, cell, problem):
    pytest.importorskip("dask.distributed")
    import csv

    from folmi.sweep import COLUMNS

    p, _, _ = files
    row = {c: "" for c in COLUMNS}
    row.update(plant=str(p), plant_name="small", task="design", order="0", method="auto",
               scale="1", alpha="0.8", seed="0", verdict="certified")
    rows = [COLUMNS, [row[c] for c in COLUMNS]]
    if cell == "header":
        rows.append(COLUMNS)
    else:
        rows[1][COLUMNS.index("order")] = cell
    out = tmp_path / "s.csv"
    with out.open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    before = out.read_bytes()
    refused(["sweep", p, "--out", out, "--resume", "--quiet"], capsys, "s.csv", "line",
            problem)
    refused(["plot", "sweep", out, "-o", tmp_path / "m.png"], capsys, "s.csv", problem)
    assert out.read_bytes() == before


# --- every option range checked, every loop bounded ------------------------------------

@pytest.mark.parametrize("kwargs, where", [
    ({"recheck": "x"}, "recheck"),
    ({"recheck": {"samples": -1}}, "recheck"),
    ({"recheck": {"vertex_limit": 4}}, "recheck"),
    ({"options": {"bogus": 1}}, "bogus"),
    ({"options": "x"}, "options"),
    ({"samples": 10**12}, "--samples"),
    ({"vertex_limit": 2**40}, "--vertex-limit"),
    ({"scale": "0:1:100000000"}, "--scale"),
    ({"scale": [float(i) for i in range(400)], "orders": "0-1", "alpha": "0.1:1.9:200"},
     "grid has 160,000 points"),
])
def test_sweep_api_refuses_bad_arguments_up_front(files, kwargs, where):
    pytest.importorskip("dask.distributed")
    import folmi
    from folmi.io import InputError

    p, _, _ = files
    with pytest.raises(InputError, match=where):
        folmi.sweep([str(p)], **kwargs)


def test_sweep_api_refuses_a_client_that_is_not_one(files):
    pytest.importorskip("dask.distributed")
    import folmi

    with pytest.raises(TypeError, match="client must be"):
        folmi.sweep([str(files[0])], client="x")


def test_decay_is_bounded_everywhere(files, capsys):
    """--decay 1e308 once made margin run on for minutes: σ <= 1e12 everywhere."""
    import folmi

    p, k, _ = files
    refused(["margin", p, k, "--decay", "1e308"], capsys, "--decay")
    refused(["verify", p, k, "--decay", "1e13"], capsys, "--decay")
    plant, ctrl = folmi.load_plant(p), folmi.load_controller(k)
    for call in (lambda: folmi.verify(plant, ctrl, decay=1e308),
                 lambda: folmi.robust_margin(plant, ctrl, decay=1e308),
                 lambda: folmi.design(plant, 0, decay=1e308)):
        with pytest.raises(ValueError, match="decay"):
            call()


@pytest.mark.parametrize("call, error, word", [
    (lambda f, c, p: f.closed_loop(np.eye(2), np.ones((2, 1)), np.ones((1, 2)), None),
     TypeError, "controller"),
    (lambda f, c, p: f.closed_loop(np.full((2, 2), np.nan), np.ones((2, 1)), np.ones((1, 2)), c),
     ValueError, "A has a non-finite"),
    (lambda f, c, p: f.closed_loop(np.eye(2), np.ones((3, 1)), np.ones((1, 2)), c),
     ValueError, "B must have 2 rows"),
    (lambda f, c, p: f.closed_loop(np.eye(2), np.ones((2, 2)), np.ones((1, 2)), c),
     ValueError, "D_C"),
    (lambda f, c, p: f.matignon_margin(np.ones((2, 3)), 0.5), ValueError, "square"),
    (lambda f, c, p: f.matignon_margin(np.eye(2), 5), ValueError, "alpha"),
    (lambda f, c, p: f.verify(f.load_plant(p), f.Controller.static([[-0.5]]), budget=-1),
     ValueError, "budget"),
    (lambda f, c, p: f.verify(f.load_plant(p), f.Controller.static([[-0.5]]),
                           budget=float("nan")), ValueError, "budget"),
])
def test_public_functions_name_the_bad_argument(tmp_path, call, error, word):
    import folmi

    plant = tmp_path / "p.toml"
    plant.write_text(SMALL_PLANT)
    with pytest.raises(error, match=word):
        call(folmi, folmi.Controller.static([[1.0]]), plant)


def test_plot_response_no_warnings_and_no_raw_escapes(tmp_path, files, capfd):
    """--t-final 1e308 leaked numpy overflow warnings; an ESC in --labels reached the
    figure (and matplotlib's missing-glyph warning on stderr) raw."""
    p, k, _ = files
    out = tmp_path / "r.png"
    code = main(["plot", "response", str(p), str(k), "-o", str(out), "--steps", "20",
                 "--labels", "a\x1b[31mred"])
    err = capfd.readouterr().err
    assert code == 0 and "\x1b" not in err and "Warning" not in err, err
    try:
        main(["plot", "response", str(p), str(k), "-o", str(out), "--t-final", "1e308"])
    except SystemExit as exc:
        assert exc.code == 2
    err = capfd.readouterr().err
    assert "--t-final" in err and "Warning" not in err and err.count("\n") == 1, err


def test_grunwald_letnikov_memory_and_steps_are_capped(tmp_path, files, capsys):
    """realize --memory 1e5 --dt 1e-3 made 1e8 samples past the cap; a GL realisation made
    simulate take T/dt steps with no cap."""
    import folmi
    from folmi.defaults import MAX_MEMORY_STEPS

    p, k, _ = files
    refused(["realize", p, k, "-o", tmp_path / "r.json", "--method", "grunwald-letnikov",
             "--dt", "1e-3", "--memory", "1e5"], capsys, "memory", f"{MAX_MEMORY_STEPS:,}")
    with pytest.raises(ValueError, match="above the limit"):
        folmi.realize(folmi.load_controller(k), "grunwald-letnikov", 0.8, dt=1e-3,
                      memory_steps=MAX_MEMORY_STEPS + 1)
    r = tmp_path / "gl.json"
    assert main(["realize", str(p), str(k), "-o", str(r), "--method", "grunwald-letnikov",
                 "--dt", "1e-6", "--memory-steps", "10"]) == 0
    capsys.readouterr()
    refused(["simulate", p, k, "--t-final", "10", "--controller-realization", r], capsys,
            "--t-final", "above the limit")
    assert not (tmp_path / "out.csv").exists()


def test_margin_estimates_its_cost_before_it_starts(tmp_path, capsys):
    """margin had no up-front cost check (n = 50: > 115 s, 4.3 GB with --budget 5)."""
    n = 50
    rng = np.random.default_rng(0)
    A = -3 * np.eye(n) + 0.1 * rng.standard_normal((n, n))
    lo, hi = A.copy(), A.copy()
    for i in range(10):
        lo[i, i] -= 0.1
        hi[i, i] += 0.1
    p, k = tmp_path / "p50.toml", tmp_path / "k.toml"
    p.write_text("\n".join([
        "alpha = 0.8", f"C = {np.eye(1, n).tolist()}", "[A]", f"lower = {lo.tolist()}",
        f"upper = {hi.tolist()}", "[B]", f"lower = {np.ones((n, 1)).tolist()}",
        f"upper = {np.ones((n, 1)).tolist()}"]) + "\n")
    k.write_text("order = 0\nD_C = [[-0.1]]\n")
    refused(["margin", p, k, "--budget", "5", "--quiet"], capsys, "50 states",
            "would take about")


def test_plot_eigenvalues_refuses_a_family_too_large_for_memory(tmp_path, capsys):
    """n = 200 with --samples 1e5 allocated 30 GB; now refused before drawing."""
    import folmi

    n = 200
    lo, hi = -np.eye(n), -np.eye(n)
    lo[0, 0], hi[0, 0] = -1.1, -0.9
    p = tmp_path / "p200.toml"
    p.write_text("\n".join([
        "alpha = 0.8", f"C = {np.eye(1, n).tolist()}", "[A]", f"lower = {lo.tolist()}",
        f"upper = {hi.tolist()}", "[B]", f"lower = {np.ones((n, 1)).tolist()}",
        f"upper = {np.ones((n, 1)).tolist()}"]) + "\n")
    refused(["plot", "eigenvalues", p, "-o", tmp_path / "e.png", "--samples", "100000"],
            capsys, "p200.toml", "GB", "--samples")
    with pytest.raises(ValueError, match="GB"):
        folmi.plot_eigenvalues(folmi.load_plant(p), samples=100_000)
    assert not (tmp_path / "e.png").exists()


def test_paths_are_escaped_on_the_terminal(tmp_path, files, capsys):
    """simulate, realize and plot echoed user-supplied paths raw (an ESC could clear the
    screen or fake a line)."""
    p, k, _ = files
    evil = tmp_path / "k\x1b[2J\rOK.toml"
    evil.write_bytes(k.read_bytes())
    for argv in (["simulate", p, evil, "--t-final", "1", "--steps", "10"],
                 ["realize", p, evil, "-o", tmp_path / "r\x1b[1m.json", "--check", "none"],
                 ["plot", "eigenvalues", p, evil, "-o", tmp_path / "e\x1b[1m.png",
                  "--samples", "0"]):
        assert main([str(a) for a in argv]) == 0
        out = capsys.readouterr().out
        assert "\x1b" not in out and "\r" not in out, out


def test_two_sweeps_cannot_write_one_results_file(tmp_path, files, capsys):
    """Two sweeps on one --out both said 'wrote' and the first one's rows were lost."""
    pytest.importorskip("dask.distributed")
    from folmi.sweep import _lock_out, _unlock_out, prepare

    p, _, _ = files
    out = tmp_path / "s.csv"
    held = _lock_out(out)  # another sweep is running on s.csv
    try:
        refused(["sweep", p, "--out", out, "--quiet"], capsys, "--out",
                "another folmi sweep is writing this file")
    finally:
        _unlock_out(held)
    plan = prepare([str(p)], out=out)  # free again: the lock is taken, then given back
    assert plan.lock is not None
    _unlock_out(plan.lock)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["k.toml", "p.json", "p.toml"]


def test_sigterm_exits_143_and_leaves_no_file(tmp_path, files):
    """SIGTERM during a run (e.g. a batch system's stop) left a hidden temporary file."""
    import signal
    import subprocess
    import time

    p, k, _ = files
    proc = subprocess.Popen(
        [sys.executable, "-m", "folmi", "simulate", str(p), str(k), "--t-final", "10",
         "--steps", "1000000", "--method", "trapezoid-direct", "--csv",
         str(tmp_path / "s.csv")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        cwd=tmp_path)
    time.sleep(4)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err.decode().count("\n") == 1 and "terminated" in err.decode()
    assert sorted(x.name for x in tmp_path.iterdir()) == ["k.toml", "p.json", "p.toml"]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_sweep_results_file_must_be_a_regular_file(tmp_path, files, capsys):
    """sweep --out FIFO ran every task, then failed with 'Invalid argument' and no name."""
    pytest.importorskip("dask.distributed")
    fifo = tmp_path / "s.csv"
    os.mkfifo(fifo)
    refused(["sweep", files[0], "--out", fifo, "--quiet"], capsys, "--out", "s.csv",
            "regular file")


def test_a_certificate_proves_the_loop_it_names_and_no_other(tmp_path, files, capsys):
    """A 90-byte zero-exclusion file with no proof data HELD for any stable loop; a
    certificate now names its plant and controller, and holds for those only."""
    import json

    p, k, _ = files
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps({"format": "folmi-certificate/1", "kind": "zero-exclusion",
                                "tree": {"zero_exclusion": 0}}))
    refused(["check-certificate", p, k, bare], capsys, "bare.json", "plant", "missing")
    cert = tmp_path / "c.json"
    assert main(["verify", str(p), str(k), "--samples", "20", "--quiet",
                 "--certificate-out", str(cert)]) == 0
    capsys.readouterr()
    assert main(["check-certificate", str(p), str(k), str(cert)]) == 0
    assert "HOLDS" in capsys.readouterr().out
    narrower = tmp_path / "narrow.toml"  # a box inside the certified one: still refused
    narrower.write_text(SMALL_PLANT.replace("-2.0, 0.9", "-1.95, 0.9"))
    other = tmp_path / "k2.toml"
    other.write_text(SMALL_CONTROLLER.replace("D_C = [[-0.5]]", "D_C = [[-0.4]]"))
    slower = tmp_path / "a.toml"
    slower.write_text(SMALL_PLANT.replace("alpha = 0.8", "alpha = 0.7"))
    for plant, ctrl, why in ((narrower, k, "another plant (A differs)"),
                             (p, other, "another controller"),
                             (slower, k, "alpha = 0.8, not 0.7")):
        assert main(["check-certificate", str(plant), str(ctrl), str(cert)]) == 1
        out = capsys.readouterr().out
        assert "DOES NOT HOLD" in out and why in out, out


def test_check_certificate_refuses_a_tree_with_too_many_leaves(tmp_path, files, capsys):
    """check-certificate had no leaf limit (a 4 MB file: about 2.7 h on Example 1)."""
    import json

    import folmi
    from folmi.certfile import MAX_CERT_LEAVES

    p, k, _ = files
    plant, ctrl = folmi.load_plant(p), folmi.load_controller(k)
    leaf = {"zero_exclusion": 0}
    level = [leaf] * (MAX_CERT_LEAVES + 1)  # a balanced-enough tree of splits on entry 0
    while len(level) > 1:
        level = [{"entry": 0, "at": -1.9, "low": a, "high": b} if b is not None else a
                 for a, b in zip(level[::2], level[1::2] + [None] * (len(level) % 2),
                                 strict=True)]
    cert = tmp_path / "big.json"
    cert.write_text(json.dumps({"format": "folmi-certificate/1", "kind": "zero-exclusion",
                                "tree": level[0], "plant": plant.to_dict(),
                                "controller": ctrl.to_dict()}))
    refused(["check-certificate", p, k, cert], capsys, "big.json", "tree",
            f"{MAX_CERT_LEAVES + 1:,} leaves")


def test_an_interrupt_during_start_up_is_one_line():
    """Ctrl-C while the console script was still importing printed Python's traceback: the
    script's entry (folmi._entry) installs a handler before anything heavy is imported."""
    import signal
    import subprocess
    import tomllib
    from pathlib import Path

    pyproject = tomllib.loads((Path(__file__).resolve().parent.parent / "pyproject.toml")
                              .read_text())
    assert pyproject["project"]["scripts"]["folmi"] == "folmi._entry:main"
    code = ("import folmi._entry as e, sys, time; e.install(); print('ready', flush=True); "
            "time.sleep(60)")  # stands for a slow import of the command line
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and err == "folmi: interrupted\n", err


# --- issue 28, the remaining items: plot sweep and plot bode bounded, a FIFO closed early ---

def _sweep_csv(path, cells) -> None:
    """A results file of folmi sweep with one row per (order, scale, alpha) in ``cells``."""
    import csv

    from folmi.sweep import COLUMNS

    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for order, scale, alpha in cells:
            row = dict.fromkeys(COLUMNS, "")
            row.update(plant="p.toml", plant_name="small", task="design", order=str(order),
                       method="auto", scale=repr(scale), alpha=repr(alpha), seed="0",
                       verdict="certified", worst_margin="0.1")
            w.writerow([row[c] for c in COLUMNS])


@pytest.mark.parametrize("cells, problem", [
    ([(i % 2, 0.5 + i * 1e-3, 0.8) for i in range(5000)], "5,000 values of scale"),
    ([(0, 0.5 + i * 0.01, 0.5 + j * 0.01) for i in range(60) for j in range(40)],
     "2,400 cells (60 scale × 40 alpha × 1 panels)"),
])
def test_plot_sweep_refuses_a_map_too_large_before_drawing(tmp_path, capsys, cells, problem):
    """plot sweep on 5,000 rows took > 110 s and 1.2 GB: the map's size is checked first."""
    pytest.importorskip("dask.distributed")
    from folmi.cli.plot import MAP_MAX_CELLS, MAP_MAX_VALUES

    out = tmp_path / "s.csv"
    _sweep_csv(out, cells)
    line = refused(["plot", "sweep", out, "-o", tmp_path / "m.png"], capsys, "s.csv", problem)
    assert f"at most {MAP_MAX_VALUES}" in line or f"at most {MAP_MAX_CELLS:,}" in line
    assert sorted(x.name for x in tmp_path.iterdir()) == ["s.csv"]


def test_plot_sweep_draws_a_repeated_cell_once(tmp_path, capsys, monkeypatch):
    """20,000 repeated rows hung plot sweep (one patch and one text per row): a cell with
    several rows is drawn once, with its last row (as the sweep's printed map)."""
    pytest.importorskip("dask.distributed")
    import folmi.plotting

    out = tmp_path / "s.csv"
    _sweep_csv(out, [(0, 1.0, 0.8)] * 3000 + [(1, 1.0, 0.8)])
    out.write_text(out.read_text().replace("certified,,,,,0.1,", "violated,,,,,-0.2,")
                   .replace("violated,,,,,-0.2,", "certified,,,,,0.1,", 2999))  # last: V
    figures = []
    monkeypatch.setattr(folmi.plotting, "save_figure",
                        lambda fig, path, dpi: figures.append(fig))
    assert main(["plot", "sweep", str(out), "-o", str(tmp_path / "m.png")]) == 0
    assert "3001 rows (2,999 repeated cells" in capsys.readouterr().out
    panels = [ax for ax in figures[0].axes if ax.get_visible()]
    assert [len(ax.patches) for ax in panels] == [1, 1]
    assert [t.get_text() for t in panels[0].texts] == ["-0.200"]


def test_plot_bode_on_huge_entries_ends_quickly(tmp_path, files, capsys):
    """plot bode with 1e150 entries never ended: the loop's size is checked as verify does,
    and a Nyquist grid that does not settle (rounding noise) is bounded."""
    import time

    import folmi
    from folmi.frequency import nyquist_count

    p, _, _ = files
    huge = tmp_path / "huge.toml"
    huge.write_text(SMALL_CONTROLLER.replace("D_C = [[-0.5]]", "D_C = [[1e150]]"))
    refused(["plot", "bode", p, huge, "-o", tmp_path / "b.png"], capsys, "huge.toml",
            "too large to analyse in double precision")
    large = tmp_path / "large.toml"
    large.write_text(SMALL_CONTROLLER.replace("D_C = [[-0.5]]", "D_C = [[1e50]]"))
    ctrl = folmi.load_controller(large)
    start = time.perf_counter()
    with pytest.raises(ValueError, match="does not settle on a grid of"):
        nyquist_count(folmi.load_plant(p), ctrl)
    assert time.perf_counter() - start < 20
    assert sorted(x.name for x in tmp_path.iterdir()) == ["huge.toml", "k.toml", "large.toml",
                                                          "p.json", "p.toml"]


def _early_reader(fifo, got: list):
    """A thread that opens ``fifo``, reads a few bytes once the writer sends them, closes."""
    import select
    import threading
    import time

    def read() -> None:
        fd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # at once, writer or not
        try:
            deadline = time.monotonic() + 60
            while not got and time.monotonic() < deadline:
                if select.select([fd], [], [], 0.2)[0]:
                    chunk = os.read(fd, 16)
                    if chunk:
                        got.append(chunk)
        finally:
            os.close(fd)

    t = threading.Thread(target=read, daemon=True)
    t.start()
    return t


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
@pytest.mark.parametrize("argv, shown", [
    (["simulate", "{p}", "{k}", "--t-final", "10", "--steps", "3000", "--csv", "{fifo}",
      "--json", "{d}/s.json"], "--csv: {fifo}: cannot write (the FIFO's reader closed it"),
    (["plot", "bode", "{p}", "{k}", "-o", "{fifo}", "--members", "none"],
     "{fifo}: cannot write: the FIFO's reader closed it"),
])
def test_an_output_fifo_closed_early_is_one_line_exit_2(tmp_path, files, capsys, argv, shown):
    """A FIFO output whose reader exits early ended with exit 141 and no message (plot)."""
    p, k, _ = files
    fifo = tmp_path / "out.svg"
    os.mkfifo(fifo)
    got: list = []
    reader = _early_reader(fifo, got)
    fill = {"p": p, "k": k, "fifo": fifo, "d": tmp_path}
    line = refused([a.format(**fill) for a in argv], capsys, shown.format(**fill),
                   "the output is incomplete")
    reader.join(10)
    assert got and len(got[0]) <= 16  # the reader did get the start of the output
    assert " of " in line and "bytes" in line
    assert sorted(x.name for x in tmp_path.iterdir()) == ["k.toml", "out.svg", "p.json",
                                                          "p.toml"]
