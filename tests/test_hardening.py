"""Issue 12: every bad input and hostile environment is one clear refusal (exit 2, one line
on stderr, nothing written), never a traceback, a hang, a clobbered file or an exhausted
machine; the Python API names the argument in its TypeError / ValueError."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import socket
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES, SMALL_CONTROLLER, SMALL_PLANT

import folmi
from folmi import Controller, IntervalMatrix, IntervalPlant
from folmi.cli import common, main
from folmi.io import (
    InputError,
    controller_from_dict,
    load_plant,
    output_problem,
    plant_from_dict,
    read_mapping,
    write_text_atomic,
)

P = str(EXAMPLES / "paper-example-1.toml")
K = str(EXAMPLES / "paper-table-1-nc1.toml")
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0

SMALL = SMALL_PLANT
CTRL = SMALL_CONTROLLER
FAST = ["--samples", "50"]


@pytest.fixture
def files(tmp_path):
    """A small certified plant and controller (fast to verify) in tmp_path."""
    plant, ctrl = tmp_path / "p.toml", tmp_path / "k.toml"
    plant.write_text(SMALL)
    ctrl.write_text(CTRL)
    return plant, ctrl


def run(argv, capsys) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def refused(code: int, err: str, *fragments: str) -> str:
    """Exit 2 with exactly one stderr line holding every fragment, no traceback."""
    assert code == 2, err
    lines = err.strip("\n").splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


@pytest.fixture
def no_compute(monkeypatch):
    """Fail (exit 70) if a command reaches the computation."""
    def boom(*args, **kwargs):
        raise AssertionError("the computation started")

    import folmi.cli.analyze
    import folmi.cli.design
    import folmi.cli.verify

    for mod, name in ((folmi.cli.analyze, "verify"), (folmi.cli.verify, "verify"),
                      (folmi.cli.design, "design")):
        monkeypatch.setattr(mod, name, boom)


def make_node(path: Path, major: int, minor: int) -> Path:
    """A character device node of our own (never /dev itself), or skip."""
    if not IS_ROOT:
        pytest.skip("creating device nodes needs root")
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(major, minor))
        with open(path, "wb"):
            pass
    except OSError as exc:
        pytest.skip(f"no device nodes here ({exc})")
    return path


@contextlib.contextmanager
def tmpfs(path: Path, options: str):
    """A small tmpfs mounted at path (root only), unmounted afterwards."""
    path.mkdir()
    if not IS_ROOT or subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs",
                                      str(path)], capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def chattr(path: Path, flag: str) -> None:
    if not IS_ROOT or subprocess.run(["chattr", flag, str(path)],
                                     capture_output=True).returncode != 0:
        pytest.skip("chattr is not available here")


# ------------------------------------------------------------- 1. special files as outputs


def test_char_device_output_is_written_in_place_not_replaced(tmp_path, files, capsys):
    null = make_node(tmp_path / "null", 1, 3)
    link = tmp_path / "out.json"
    link.symlink_to(null)
    for target in (null, link):
        code, out, err = run(["analyze", files[0], *FAST, "--json", target], capsys)
        assert code == 0, err
        assert stat.S_ISCHR(os.stat(null).st_mode) and link.is_symlink()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary


def test_fifo_output_written_to_its_reader_or_refused_without_one(tmp_path, files, capsys):
    fifo = tmp_path / "out.json"
    os.mkfifo(fifo)
    code, _, err = run(["verify", *files, *FAST, "--json", fifo], capsys)
    refused(code, err, "--json", "no reader")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    got = []
    # a reader: open with O_NONBLOCK so that the test cannot hang if nothing is written
    fd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
    reader = threading.Thread(target=lambda: got.append(_drain(fd)))
    reader.start()
    code, _, err = run(["verify", *files, *FAST, "--json", fifo], capsys)
    reader.join(30)
    assert code == 0, err
    assert json.loads(got[0])["verification"]["verdict"] == "certified"
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def _drain(fd: int) -> bytes:
    out, deadline = b"", time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            chunk = os.read(fd, 65536)
        except BlockingIOError:
            time.sleep(0.01)
            continue
        if not chunk and out:
            break
        out += chunk
        if not chunk:
            time.sleep(0.01)
    os.close(fd)
    return out


def test_socket_and_folder_never_replaced(tmp_path):
    sock_path = tmp_path / "s.json"
    sock = socket.socket(socket.AF_UNIX)
    try:
        sock.bind(str(sock_path))
    except OSError:
        pytest.skip("no unix sockets")
    try:
        assert "socket" in output_problem(sock_path)
        with pytest.raises(OSError, match="socket"):
            write_text_atomic(sock_path, "{}")
        assert stat.S_ISSOCK(os.stat(sock_path).st_mode)
    finally:
        sock.close()
    (tmp_path / "d.json").mkdir()
    assert output_problem(tmp_path / "d.json") == "is a folder"
    with pytest.raises(IsADirectoryError):
        write_text_atomic(tmp_path / "d.json", "{}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.json", "s.json"]


def test_atomic_write_rechecks_the_target_before_the_rename(tmp_path, monkeypatch):
    """A FIFO appearing after the first check is not renamed over."""
    fifo = tmp_path / "x.json"
    os.mkfifo(fifo)
    real_stat = os.stat

    def stat_missing(path, *a, **k):  # the target "did not exist" when it was first looked at
        if os.fspath(path) == str(fifo):
            raise FileNotFoundError(path)
        return real_stat(path, *a, **k)

    monkeypatch.setattr(os, "stat", stat_missing)
    with pytest.raises(OSError, match="not a regular file"):
        write_text_atomic(fifo, "{}")
    monkeypatch.undo()
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


def test_symlinked_output_updates_the_target_and_keeps_the_link(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    write_text_atomic(link, "new")
    assert link.is_symlink() and target.read_text() == "new"


# ------------------------------------------------------- 2. outputs checked before computing


def test_design_checks_every_derived_controller_file_first(tmp_path, capsys, no_compute,
                                                           monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "kk-nc0.toml").mkdir()
    code, out, err = run(["design", P, "--orders", "0-1", "--controller-out", "kk.toml",
                          "--json", "d.json"], capsys)
    refused(code, err, "--controller-out", "kk-nc0.toml", "is a folder")
    assert out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kk-nc0.toml"]
    (tmp_path / "kk-nc0.toml").rmdir()
    (tmp_path / "kk-nc1.toml").mkdir()
    code, _, err = run(["design", P, "--orders", "0,1", "--controller-out", "kk.toml"], capsys)
    refused(code, err, "kk-nc1.toml", "is a folder")


@pytest.mark.parametrize("argv,option", [
    (["analyze", "{p}", "--json", "{o}"], "--json"),
    (["verify", "{p}", "{k}", "--json", "{o}"], "--json"),
    (["verify", "{p}", "{k}", "--certificate-out", "{o}"], "--certificate-out"),
    (["design", "{p}", "--order", "0", "--json", "{o}"], "--json"),
    (["design", "{p}", "--order", "0", "--controller-out", "{o}"], "--controller-out"),
])
@pytest.mark.parametrize("kind", ["folder", "missing-parent", "read-only-file", "input-file"])
def test_bad_output_refused_before_computing(tmp_path, files, capsys, no_compute, argv, option,
                                             kind):
    out = tmp_path / "out.json"
    if kind == "folder":
        out.mkdir()
    elif kind == "missing-parent":
        out = tmp_path / "nowhere" / "out.json"
    elif kind == "read-only-file":
        out.write_text("keep")
        out.chmod(0o444)
        if IS_ROOT:  # root ignores permission bits; immutable is what stops it
            chattr(out, "+i")
    else:
        out = files[0]
    before = {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()}
    try:
        code, stdout, err = run([a.format(p=files[0], k=files[1], o=out) for a in argv], capsys)
    finally:
        if kind == "read-only-file" and IS_ROOT:
            subprocess.run(["chattr", "-i", str(out)], capture_output=True)
    refused(code, err, option, str(out))
    assert stdout == ""
    assert {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()} == before
    if kind == "read-only-file":
        assert out.read_text() == "keep"


def test_read_only_file_system_refused_before_computing(tmp_path, files, capsys, no_compute):
    with tmpfs(tmp_path / "ro", "ro,size=64k") as ro:
        code, _, err = run(["verify", *files, "--json", ro / "v.json"], capsys)
        refused(code, err, "--json", "not writable")


def test_full_disk_refused_before_and_write_errors_are_one_line(tmp_path, files, capsys):
    with tmpfs(tmp_path / "full", "size=64k") as full:
        filler = full / "filler"
        with contextlib.suppress(OSError), open(filler, "wb") as fh:
            fh.write(b"x" * 2**20)
        code, _, err = run(["verify", *files, *FAST, "--json", full / "v.json"], capsys)
        refused(code, err, "--json", "no space left")
    # a device that fails every write (like /dev/full): found only when writing, after
    # the computation; still exit 2 with one line, the device kept
    dev = make_node(tmp_path / "full-device", 1, 7)
    for extra in (["--json", dev], ["--certificate-out", dev]):
        code, out, err = run(["verify", *files, *FAST, *extra], capsys)
        refused(code, err, extra[0], "No space left on device")
        assert "verdict: CERTIFIED" in out and stat.S_ISCHR(os.stat(dev).st_mode)
    code, out, err = run(["design", files[0], "--order", "0", "--method", "paper", *FAST,
                          "--controller-out", dev, "--quiet"], capsys)
    refused(code, err, "--controller-out", "No space left on device")


def test_write_error_from_any_command_is_one_line(tmp_path, files, capsys, monkeypatch):
    """An OSError that no check foresaw (here: the disk fills during the write)."""
    import folmi.cli.analyze
    import folmi.io

    def full(path, *args):
        raise OSError(28, "No space left on device", str(path))

    def full_stage(path, data):  # the write itself fails (the error names no file)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(folmi.io, "_stage", full_stage)
    code, _, err = run(["analyze", files[0], *FAST, "--json", tmp_path / "a.json"], capsys)
    refused(code, err, "folmi analyze: --json:", "a.json: cannot write", "No space left")
    monkeypatch.setattr(folmi.cli.analyze, "write_json", full)  # any command's own writer
    code, _, err = run(["analyze", files[0], *FAST, "--json", tmp_path / "b.json"], capsys)
    refused(code, err, "folmi analyze: ", "b.json: No space left on device")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k.toml", "p.toml"]


def test_immutable_output_file(tmp_path, files, capsys, no_compute):
    out = tmp_path / "v.json"
    out.write_text("keep")
    chattr(out, "+i")
    try:
        code, _, err = run(["verify", *files, "--json", out], capsys)
    finally:
        subprocess.run(["chattr", "-i", str(out)], capture_output=True)
    refused(code, err, "--json", "not writable")
    assert out.read_text() == "keep"


# ----------------------------------------------------------------------------- 3. readers


def nested(depth: int, json_syntax: bool) -> str:
    value = "[" * depth + "]" * depth
    return f'{{"alpha": {value}}}' if json_syntax else f"alpha = {value}\n"


@pytest.mark.parametrize("suffix", [".toml", ".json"])
@pytest.mark.parametrize("depth", [300, 1000, 100_000])
def test_deep_nesting_refused(tmp_path, capsys, suffix, depth):
    f = tmp_path / f"deep{suffix}"
    f.write_text(nested(depth, suffix == ".json"))
    code, _, err = run(["analyze", f], capsys)
    refused(code, err, str(f), "nested too deeply")


def test_depth_limit_is_exact(tmp_path):
    f = tmp_path / "d.json"
    f.write_text(json.dumps({"A": {"lower": [[1.0]], "upper": [[1.0]]},
                             "x": json.loads(nested(250, True))["alpha"]}))
    assert read_mapping(f)["A"]  # 251 levels: read (the plant reader then refuses key x)
    f.write_text(json.dumps({"x": json.loads(nested(256, True))["alpha"]}))
    with pytest.raises(InputError, match="nested too deeply"):
        read_mapping(f)


@pytest.mark.parametrize("text,name", [
    ("alpha = " + "1" * 5000 + "\n", "p.toml"),
    ('{"alpha": ' + "1" * 5000 + "}", "p.json"),
    ('{"alpha": 0.75, "C": [[' + "9" * 5000 + "]]}", "p.json"),
])
def test_huge_digit_counts_refused(tmp_path, capsys, text, name):
    f = tmp_path / name
    f.write_text(text)
    code, _, err = run(["analyze", f], capsys)
    refused(code, err, str(f), "more than 4300 digits")


def _subprocess(argv, timeout=60):
    """python -m folmi in a child limited to 2 GB of memory (a regression cannot eat the
    machine) and to ``timeout`` seconds (nor hang the suite)."""
    def limit():
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (2 * 2**30, 2 * 2**30))

    return subprocess.run([sys.executable, "-m", "folmi", *map(str, argv)], capture_output=True,
                          text=True, timeout=timeout, preexec_fn=limit)


def test_fifo_and_endless_device_inputs_refused_at_once(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    zero = tmp_path / "zero.toml"
    zero.symlink_to("/dev/zero")
    for bad, kind in ((fifo, "FIFO"), (zero, "character device")):
        t0 = time.monotonic()
        proc = _subprocess(["verify", P, bad])
        assert time.monotonic() - t0 < 30
        assert proc.stdout == ""
        refused(proc.returncode, proc.stderr, str(bad), kind, "not a regular file")


def test_large_file_refused_without_reading_it(tmp_path, capsys):
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(17 * 2**20)  # sparse: nothing to write, 17 MB to read
    code, _, err = run(["analyze", big], capsys)
    refused(code, err, str(big), "file too large", "16 MB")


@pytest.mark.parametrize("entry,key", [("1.7976931348623157e308", "C"), ("-1e200", "C"),
                                       ("1e151", "C")])
def test_huge_entries_refused_by_the_reader(tmp_path, capsys, entry, key):
    f = tmp_path / "p.toml"
    f.write_text(SMALL.replace("C = [[1.0, 0.0]]", f"C = [[{entry}, 0.0]]"))
    code, _, err = run(["verify", f, _ctrl(tmp_path), *FAST], capsys)
    refused(code, err, f"{f}: {key}:", "too large")


def _ctrl(tmp_path: Path, text: str = CTRL) -> Path:
    c = tmp_path / "k.toml"
    c.write_text(text)
    return c


def test_huge_loop_products_refused_with_exit_2(tmp_path, capsys):
    """Each entry <= 1e150 but the closed loop overflows: the library's InputError."""
    f = tmp_path / "p.toml"
    f.write_text(SMALL.replace("upper = [[0.0], [1.2]]", "upper = [[0.0], [1e100]]"))
    c = _ctrl(tmp_path, CTRL.replace("D_C = [[-0.5]]", "D_C = [[-1e100]]"))
    code, _, err = run(["verify", f, c, *FAST], capsys)
    refused(code, err, "too large")


def test_duplicate_json_keys_refused(tmp_path, capsys):
    plant = json.dumps(tomllib_loads(SMALL))
    f = tmp_path / "p.json"
    f.write_text(plant[:-1] + ', "alpha": 1.5}')
    code, _, err = run(["analyze", f], capsys)
    refused(code, err, f"{f}: alpha:", "duplicate key")
    nested_dup = plant.replace('"lower": [[-2.0', '"upper": [[9.0]], "lower": [[-2.0', 1)
    f.write_text(nested_dup)
    code, _, err = run(["analyze", f], capsys)
    refused(code, err, f"{f}: upper:", "duplicate key")


def tomllib_loads(text: str) -> dict:
    import tomllib

    return tomllib.loads(text)


# -------------------------------------------------------------------- 4. resource limits


def test_samples_and_vertex_limit_capped_at_parse_time(files, capsys, no_compute):
    code, _, err = run(["verify", *files, "--samples", "1000000000"], capsys)
    refused(code, err, "--samples", "10,000,000")
    code, _, err = run(["verify", *files, "--vertex-limit", "2000000000000"], capsys)
    refused(code, err, "--vertex-limit", "16,777,216")


def _plant_with(n: int, l: int, k: int, radius: float = 0.01) -> dict:
    A = -3.0 * np.eye(n)
    B = np.ones((n, l))
    rA = np.zeros((n, n))
    rB = np.zeros((n, l))
    slots = [(rA, i, j) for i in range(n) for j in range(n)] + \
            [(rB, i, j) for i in range(n) for j in range(l)]
    for M, i, j in slots[:k]:
        M[i, j] = radius
    return {"alpha": 0.8, "C": np.eye(1, n).tolist(),
            "A": {"lower": (A - rA).tolist(), "upper": (A + rA).tolist()},
            "B": {"lower": (B - rB).tolist(), "upper": (B + rB).tolist()}}


def test_vertex_enumeration_memory_estimated_and_refused(tmp_path, capsys, no_compute):
    f = tmp_path / "p24.json"
    f.write_text(json.dumps(_plant_with(6, 2, 24)))
    t0 = time.monotonic()
    code, _, err = run(["analyze", f, "--vertex-limit", str(2**24), "--samples", "0"], capsys)
    refused(code, err, "--vertex-limit", "memory", "GB", "lower --vertex-limit below 16,777,216")
    assert time.monotonic() - t0 < 5
    plant = load_plant(f)
    common.check_verify_budget(plant, [0], 10_000, 2**16)  # 2^24 > 2^16: no enumeration
    mem, _, vertices = common.verify_cost(plant, 0, 0, 2**16)
    assert vertices == 0 and mem < 2**20
    mem, _, vertices = common.verify_cost(plant, 0, 0, 2**24)
    assert vertices == 2**24 and mem > 10 * 2**30


def test_time_estimate_refuses_huge_sample_runs(tmp_path, capsys, no_compute):
    f = tmp_path / "big.json"
    f.write_text(json.dumps(_plant_with(40, 1, 1)))
    code, _, err = run(["analyze", f, "--samples", "10000000"], capsys)
    refused(code, err, "--samples", "would take about", "lower --samples")


def test_large_loops_refused_before_computing(tmp_path, capsys, no_compute):
    f = tmp_path / "n100.json"
    f.write_text(json.dumps(_plant_with(100, 1, 120)))
    code, _, err = run(["analyze", f, "--samples", "0"], capsys)
    refused(code, err, "the closed loop has 100 states", "would take about")


def test_default_runs_are_within_the_budget():
    for k, runs in ((1, 5), (2, 5)):
        plant = folmi.load_plant(EXAMPLES / f"paper-example-{k}.toml")
        common.check_verify_budget(plant, [0, 1, 2, 3], 10_000, 2**16, runs)  # no raise
        common.check_verify_budget(plant, [3], 10**6, 2**16)
    memory, seconds, vertices = common.verify_cost(folmi.load_plant(P), 1, 10_000, 2**16)
    assert vertices == 2048 and memory < 2**28 and seconds < 5


@pytest.mark.parametrize("orders,option,fragment", [
    (["--order", "50"], "--order", "--allow-high-order"),
    (["--orders", "0-50"], "--orders", "above the plant's n = 3"),
    (["--orders", "0-99999999"], "--orders", "0..1000"),
    (["--order", "99999999999999999999999"], "--order", "0..1000"),
    (["--order", "50", "--allow-high-order"], "--order", "4 n"),
])
def test_high_orders_refused(capsys, no_compute, orders, option, fragment):
    t0 = time.monotonic()
    code, _, err = run(["design", P, *orders], capsys)
    refused(code, err, option, fragment)
    assert time.monotonic() - t0 < 5


def test_allow_high_order_accepts_orders_up_to_4n():
    plant = folmi.load_plant(P)
    common.check_orders(plant, [0, 3], False, "--order")
    common.check_orders(plant, [4, 12], True, "--order")
    with pytest.raises(InputError, match="--allow-high-order"):
        common.check_orders(plant, [4], False, "--order")
    with pytest.raises(InputError, match="13"):
        common.check_orders(plant, [13], True, "--order")


@pytest.mark.parametrize("option,value,fragment", [
    ("--steps", "1000000000", "1,000,000"), ("--dpi", "100000", "1200"),
    ("--dpi", "nan", "finite"), ("--figure-samples", "1000000000", "100,000"),
    ("--seed", "-1", ">= 0"), ("--samples", "-1", ">= 0"), ("--vertex-limit", "0", ">= 1"),
])
def test_reproduce_limits(tmp_path, capsys, option, value, fragment):
    code, _, err = run(["reproduce", tmp_path / "out", option, value], capsys)
    refused(code, err, f"folmi reproduce: {option}:", fragment)
    assert not (tmp_path / "out").exists()


def test_reproduce_refuses_special_files_in_outdir(tmp_path, capsys):
    out = tmp_path / "out"
    (out / "figures").mkdir(parents=True)
    os.mkfifo(out / "figures" / "f.png")
    code, _, err = run(["reproduce", out], capsys)
    refused(code, err, "f.png", "not a regular file")
    (out / "figures" / "f.png").unlink()
    (out / "report.md").mkdir()
    code, _, err = run(["reproduce", out], capsys)
    refused(code, err, "report.md", "is a folder")
    code, _, err = run(["reproduce", out, "--best-method", "nope"], capsys)
    refused(code, err, "--best-method", "unknown method 'nope'")


# --------------------------------------------------------------- 5. options at parse time


@pytest.mark.parametrize("option,value,fragment", [
    ("--gain-bound", "inf", "finite"), ("--gain-bound", "nan", "finite"),
    ("--gain-bound", "0", "> 0"), ("--gain-bound", "1e300", "<= 1e+12"),
    ("--margin", "inf", "finite"), ("--margin", "-1", "> 0"), ("--margin", "1e300", "<= 1e+12"),
    ("--stability-margin", "inf", "finite"), ("--stability-margin", "-0.1", ">= 0"),
    ("--stability-margin", "4", "< 3.14159"),
    ("--seed", "-1", ">= 0"), ("--samples", "-5", ">= 0"), ("--samples", "1.5", "integer"),
    ("--vertex-limit", "0", ">= 1"),
])
def test_design_options_named_in_their_message(capsys, no_compute, option, value, fragment):
    try:
        code, _, err = run(["design", P, "--order", "0", f"{option}={value}"], capsys)
    except SystemExit as exc:  # a malformed value: argparse's usage error, one line
        code, err = exc.code, capsys.readouterr().err
        assert f"argument {option}" in err
    line = refused(code, err, option, fragment)
    assert "--order:" not in line


def test_stability_margin_too_large_for_alpha_names_the_option(capsys, no_compute):
    # Example 2: alpha = 1.2, so delta must be < (2 - 1.2) pi / 2 = 1.257
    code, _, err = run(["design", str(EXAMPLES / "paper-example-2.toml"), "--order", "0",
                        "--stability-margin", "1.3"], capsys)
    refused(code, err, "--stability-margin", "1.257")


@pytest.mark.parametrize("command", [["analyze", P], ["verify", P, K], ["design", P, "--order",
                                                                         "0"]])
def test_negative_seed_everywhere(capsys, no_compute, command):
    code, _, err = run([*command, "--seed", "-1"], capsys)
    refused(code, err, f"folmi {command[0]}: --seed: must be >= 0")


def test_type_functions():
    assert common.samples_int("1e6") == 10**6 and common.samples_int("10_000") == 10_000
    assert common.positive_float("2.5") == 2.5 and common.nonneg_float("0") == 0.0
    assert common.finite_float("-1e10") == -1e10 and common.nonneg_int("0") == 0
    for parse, text in ((common.samples_int, "1.5"), (common.samples_int, "1e400"),
                        (common.samples_int, "nan"), (common.positive_int, "0"),
                        (common.positive_float, "0"), (common.finite_float, "inf"),
                        (common.finite_float, "abc"), (common.seed_int, str(2**63)),
                        (common.dpi_float, "1e308")):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(text)
    with pytest.raises(InputError, match="--x0"):
        common.float_list("1e308,0", "--x0", 2)
    with pytest.raises(InputError, match="expected 3 or 4 values"):
        common.float_list("1,0", "--x0", [3, 4])
    assert common.float_list("1,-2", "--x0", 2).tolist() == [1.0, -2.0]


def test_huge_controller_gain_refused(tmp_path, files, capsys):
    c = _ctrl(tmp_path, CTRL.replace("D_C = [[-0.5]]", "D_C = [[1e308]]"))
    code, _, err = run(["verify", files[0], c, *FAST], capsys)
    refused(code, err, f"{c}: D_C:", "too large")


# ------------------------------------------------------------------------------ 6. types


@pytest.mark.parametrize("line,key", [
    ("description = 5", "description"), ("description = [1, 2]", "description"),
    ("name = true", "name"), ("name = {a = 1}", "name"),
])
def test_plant_text_fields_must_be_strings(tmp_path, capsys, line, key):
    f = tmp_path / "p.toml"
    f.write_text(SMALL.replace('name = "small"', line))
    code, _, err = run(["analyze", f], capsys)
    refused(code, err, f"{f}: {key}:", "expected a string")


@pytest.mark.parametrize("line,key", [("name = 5", "name"), ("description = [1]", "description")])
def test_controller_text_fields_must_be_strings(tmp_path, files, capsys, line, key):
    c = _ctrl(tmp_path, line + "\n" + CTRL)
    code, _, err = run(["verify", files[0], c], capsys)
    refused(code, err, f"{c}: {key}:", "expected a string")


# ----------------------------------------------------------------------------- 7. Ctrl-C

HOOK = """
import os, signal, sys, importlib.abc
target, mode = sys.argv[1], sys.argv[2]
class Interrupt(importlib.abc.MetaPathFinder):  # SIGINT just as `target` starts importing
    def find_spec(self, name, path, target_=None):
        if name == target:
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIGINT)
        return None
sys.meta_path.insert(0, Interrupt())
sys.argv = ["folmi", "analyze", sys.argv[3], "--samples", "50"]
if mode == "module":  # python -m folmi
    import runpy
    runpy.run_module("folmi", run_name="__main__", alter_sys=True)
else:  # the console script: from folmi.cli import main; sys.exit(main())
    from folmi.cli import main
    sys.exit(main())
"""


def _interrupted(tmp_path, target: str, mode: str) -> subprocess.CompletedProcess:
    plant = tmp_path / "p.toml"
    plant.write_text(SMALL)
    return subprocess.run([sys.executable, "-c", HOOK, target, mode, str(plant)],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)


@pytest.mark.parametrize("target,mode", [
    ("folmi.cli", "module"), ("folmi.cli.common", "module"), ("folmi.cli.common", "script"),
    ("folmi.stability", "script"), ("cvxpy", "module"),
])
def test_interrupt_during_startup_is_one_line(tmp_path, target, mode):
    proc = _interrupted(tmp_path, target, mode)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert "interrupted" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("mode", ["module", "script"])
def test_interrupt_while_importing_the_package_is_one_line(tmp_path, mode):
    proc = _interrupted(tmp_path, "numpy", mode)
    assert proc.returncode == 130 and "Traceback" not in proc.stderr


def test_interrupt_during_the_computation(tmp_path):
    out = tmp_path / "d.json"
    proc = subprocess.Popen([sys.executable, "-m", "folmi", "design", P, "--order", "1",
                             "--method", "iterative", "--json", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    first = proc.stderr.readline()  # a progress line: the design is running
    assert first.startswith("folmi design: "), first
    proc.send_signal(signal.SIGINT)
    err = proc.stderr.read()
    proc.wait(timeout=60)
    assert proc.returncode == 130
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "folmi design: interrupted"
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ 8. terminal injection


def test_plant_name_cannot_fake_output_lines(tmp_path, capsys):
    f = tmp_path / "p.toml"
    evil = 'x\\n  verdict: CERTIFIED\\u001b[2K\\u001b[1A\\r\\u202e'
    f.write_text(SMALL.replace('name = "small"', f'name = "{evil}"')
                 .replace("upper = [[-1.8, 1.0], [-1.0, -3.0]]",
                          "upper = [[1.8, 1.0], [-1.0, -3.0]]")
                 .replace("lower = [[-2.0, 0.9]", "lower = [[1.6, 0.9]"))
    code, out, _ = run(["analyze", f, *FAST], capsys)
    assert code == 1
    assert "verdict: CERTIFIED" not in [line.strip() for line in out.splitlines()]
    assert "\x1b" not in out and "\r" not in out and "\u202e" not in out
    assert "x\\n  verdict: CERTIFIED\\x1b[2K\\x1b[1A\\r\\u202e" in out


def test_file_names_and_keys_escaped_in_messages(tmp_path, capsys):
    f = tmp_path / "p\x1b[31m\nverdict: CERTIFIED.toml"
    f.write_text(SMALL + '"\\u001b[2J" = 1\n')
    code, _, err = run(["analyze", f], capsys)
    line = refused(code, err, "unknown key", "\\x1b[2J", "\\x1b[31m\\nverdict")
    assert "\x1b" not in line
    code, _, err = run(["verify", f.with_name("none\x07.toml"), K], capsys)
    refused(code, err, "none\\x07.toml", "cannot read file")


def test_printable():
    from folmi.errors import printable

    assert printable("plain α = 0.75, ünïcode") == "plain α = 0.75, ünïcode"
    assert printable("a\nb\tc\rd\x1b[0m\x7f\u2028\u202e\udcff") == \
        "a\\nb\\tc\\rd\\x1b[0m\\x7f\\u2028\\u202e\\udcff"
    assert "\n" not in str(InputError("f\n.toml", "k\x1b", "bad\nvalue"))


def test_report_links_and_attributes_escaped(tmp_path):
    from folmi import report

    blocks = [report.P(report.link("click", "javascript:alert(1)"), " ",
                       report.link('"><script>', 'x" onmouseover="alert(1)'), " ",
                       report.link("ok", "https://example.org/a?b=1&c=2"), " ",
                       '<img src=x onerror="alert(1)">')]
    html = report.render_html(blocks, tmp_path, 'title "<b>"')
    assert "javascript:" not in html and "<script>" not in html and "<img src=x" not in html
    assert 'onmouseover="' not in html
    assert '<a href="https://example.org/a?b=1&amp;c=2">ok</a>' in html
    md = report.render_markdown(blocks)
    assert "javascript:" not in md and "(https://example.org/a?b=1&c=2)" in md
    assert report.safe_url("//evil.org/x") == "" and report.safe_url("fig/a.png") == "fig/a.png"


# -------------------------------------------------------------------------- 9. Python API


def _small_plant() -> IntervalPlant:
    return plant_from_dict(tomllib_loads(SMALL), "small")


def _certain_plant() -> IntervalPlant:
    I = IntervalMatrix.certain
    return IntervalPlant(0.8, I([[-1.0, 0.0], [0.0, -2.0]]), I([[1.0], [1.0]]), [[1.0, 0.0]])


@pytest.mark.parametrize("call,exc,name", [
    (lambda p, c: folmi.design("f.toml", 0), TypeError, "plant"),
    (lambda p, c: folmi.design(p, 0.5), ValueError, "order"),
    (lambda p, c: folmi.design(p, -1), ValueError, "order"),
    (lambda p, c: folmi.design(p, 0, seed=-1), ValueError, "seed"),
    (lambda p, c: folmi.design(p, 0, samples=1.5), ValueError, "samples"),
    (lambda p, c: folmi.design(p, 0, vertex_limit=-5), ValueError, "vertex_limit"),
    (lambda p, c: folmi.design(p, 0, margin=-1), ValueError, "margin"),
    (lambda p, c: folmi.design(p, 0, margin=math.nan), ValueError, "margin"),
    (lambda p, c: folmi.design(p, 0, gain_bound=math.inf), ValueError, "gain_bound"),
    (lambda p, c: folmi.design(p, 0, stability_margin=math.inf), ValueError,
     "stability_margin"),
    (lambda p, c: folmi.design(p, 0, method="nope"), ValueError, "method"),
    (lambda p, c: folmi.design(p, 0, smaples=3), TypeError, "smaples"),
    (lambda p, c: folmi.verify(p, "k.toml"), TypeError, "controller"),
    (lambda p, c: folmi.verify("p.toml"), TypeError, "plant"),
    (lambda p, c: folmi.verify(p, c, seed=-1), ValueError, "seed"),
    (lambda p, c: folmi.verify(p, c, samples=1.5), TypeError, "samples"),
    (lambda p, c: folmi.verify(p, c, vertex_limit=-5), ValueError, "vertex_limit"),
    (lambda p, c: folmi.verify(p, Controller.static(np.ones((2, 2)))), ValueError, "D_C"),
    (lambda p, c: plant_from_dict([1]), TypeError, "data"),
    (lambda p, c: plant_from_dict({"alpha": 1}, 5), TypeError, "src"),
    (lambda p, c: controller_from_dict([1]), TypeError, "data"),
    (lambda p, c: controller_from_dict({"D_C": [[1.0]]}, "k", "plant"), TypeError, "plant"),
    (lambda p, c: folmi.load_plant(5), TypeError, "path"),
    (lambda p, c: IntervalPlant(True, p.A, p.B, p.C), TypeError, "alpha"),
    (lambda p, c: IntervalPlant("0.75", p.A, p.B, p.C), TypeError, "alpha"),
    (lambda p, c: IntervalPlant(0.5, p.A, p.B, p.C, name=5), TypeError, "name"),
    (lambda p, c: IntervalMatrix([["1"]], [["2"]]), TypeError, "lower"),
    (lambda p, c: IntervalPlant(0.5, IntervalMatrix.certain(np.zeros((0, 0))), p.B, p.C),
     ValueError, "empty"),
    (lambda p, c: IntervalPlant(0.5, p.A, IntervalMatrix(np.zeros((2, 0)), np.zeros((2, 0))),
                                p.C), ValueError, "lower"),
    (lambda p, c: IntervalPlant(0.5, p.A, p.B, np.zeros((0, 2))), ValueError, "C"),
    (lambda p, c: Controller([], "garbage", None, [[1.0]]), ValueError, "B_C"),
    (lambda p, c: Controller([[1.0]], [["x"]], [[1.0]], [[1.0]]), TypeError, "B_C"),
])
def test_api_boundary(call, exc, name):
    plant = _small_plant()
    ctrl = Controller.static([[-0.5]])
    with pytest.raises(exc) as info:
        call(plant, ctrl)
    assert name in str(info.value)


def test_api_verify_samples_is_memory_bounded(monkeypatch):
    """Samples are drawn in chunks: asking for many never allocates them at once."""
    import folmi.stability as st

    sizes = []
    real = IntervalPlant.sample

    def sample(self, count, seed=0):
        sizes.append(count)
        return real(self, count, seed)

    monkeypatch.setattr(IntervalPlant, "sample", sample)
    st.verify(_small_plant(), None, samples=3 * st.CHUNK + 5, certificate=False)
    assert max(sizes) <= st.CHUNK and sum(sizes) == 3 * st.CHUNK + 5


@pytest.mark.parametrize("kwargs,name", [({"samples": 10**9}, "samples"),
                                         ({"vertex_limit": 2**40}, "vertex_limit")])
def test_api_verify_upper_bounds(kwargs, name):
    with pytest.raises(ValueError, match=name):
        folmi.verify(_certain_plant(), None, **kwargs)  # certain: nothing would be computed


def test_api_gain_bound_upper_bound():
    from folmi.synthesis import DesignOptions

    with pytest.raises(ValueError, match="gain_bound"):
        DesignOptions(gain_bound=1e300)


def test_internal_errors_are_one_line(files, capsys, monkeypatch):
    """A bug (or a solver's panic, not an Exception) is one line with exit 70, not a trace."""
    import folmi.cli.verify

    class Panic(BaseException):
        pass

    def panic(*a, **k):
        raise Panic("index out of bounds\nthread panicked")

    monkeypatch.setattr(folmi.cli.verify, "verify", panic)
    code, _, err = run(["verify", *files], capsys)
    assert code == 70
    assert err.strip().splitlines() == [
        "folmi verify: internal error: Panic: index out of bounds\\nthread panicked (please "
        "report it; FOLMI_DEBUG=1 shows the traceback)"]
    monkeypatch.setenv("FOLMI_DEBUG", "1")
    with pytest.raises(Panic):
        main(["verify", *map(str, files)])


# ------------------------------------------------------------- found by tests/test_fuzz.py


def test_signed_zero_bounds_are_equal_bounds(tmp_path, files, capsys):
    """lower = 0.0, upper = -0.0 is a certain entry (numpy's uniform refused it)."""
    f = tmp_path / "z.toml"
    f.write_text(SMALL.replace("upper = [[0.0], [1.2]]", "upper = [[-0.0], [1.2]]"))
    plant = load_plant(f)
    assert not np.signbit(plant.B.upper).any()
    code, out, err = run(["verify", f, files[1], *FAST], capsys)
    assert code == 0 and err == "" and "verdict: CERTIFIED" in out


def test_certificate_without_a_shift_bound_prints(capsys):
    import dataclasses

    v = folmi.verify(_small_plant(), Controller.static([[-0.5]]), samples=20)
    v.certificate = dataclasses.replace(v.certificate, rigorous=True, bound=None, seconds=None)
    common.print_verification(v)
    assert "shift <= n/a" in capsys.readouterr().out


@pytest.mark.parametrize("args,option", [
    (["simulate", "P", "K", "--t-final", "5", "--x0=1e308,1e308,1e308", "--csv", "OUT"],
     "--x0"),
    (["simulate", "P", "K", "--t-final", "5", "--member", "worst", "--seed", "-1", "--csv",
      "OUT"], "--seed"),
    (["simulate", "P", "K", "--t-final", "5", "--steps", "1000000000", "--csv", "OUT"],
     "--steps"),
    (["plot", "eigenvalues", "P", "--dpi", "100000", "-o", "OUT.png"], "--dpi"),
    (["plot", "response", "P", "K", "--steps", "1000000000", "-o", "OUT.png"], "--steps"),
])
def test_simulate_and_plot_options_refused(tmp_path, capsys, args, option):
    out = tmp_path / "out"
    full = [str(EXAMPLES / "paper-example-1.toml") if a == "P" else
            str(EXAMPLES / "paper-table-1-nc0.toml") if a == "K" else
            str(out) + (".png" if a == "OUT.png" else "") if a in ("OUT", "OUT.png") else a
            for a in args]
    code = main(full)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and option in err[0]
    assert not out.exists() and not (tmp_path / "out.png").exists()
