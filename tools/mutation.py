#!/usr/bin/env python3
"""Mutation testing of folmi's soundness-critical modules with mutmut 3.

Usage (from the repository root, with the venv active and ``mutmut>=3.2`` installed)::

    nice -n 10 python tools/mutation.py                      # all five modules
    nice -n 10 python tools/mutation.py --module rigorous    # one module
    python tools/mutation.py --help

The working tree is never touched: the repository (its current files, uncommitted ones
included; without .git, .venv, mutants, build, caches) is copied to a temporary folder,
mutmut is configured and run there, and only the markdown report (``--out``) is written
back.  A hand-written ``## Explanations`` section in an existing report is carried over.

How mutmut 3 (checked against the source of 3.10) is set up here, and why:

* Configuration is read from ``[tool.mutmut]`` in the *current directory's* pyproject.toml
  (falling back to setup.cfg ``[mutmut]``), so the script appends such a table to the
  copy's pyproject.toml.  Keys used: ``source_paths`` (``paths_to_mutate`` is deprecated),
  ``only_mutate`` (fnmatch globs on paths like ``src/folmi/valueset.py``; every other file
  under ``source_paths`` is copied unmutated), ``also_copy``, ``pytest_add_cli_args`` (every
  pytest run) and ``pytest_add_cli_args_test_selection`` (the tests of the stats, clean and
  forced-fail runs; ``tests_dir`` is deprecated).  Per mutant, mutmut runs only the tests
  that the stats run saw calling the mutated function, with ``-x``.
* src layout: mutmut copies ``source_paths`` to ``mutants/src`` and, in its own process,
  puts ``mutants/src`` first on sys.path and removes ``./src``.  The venv's editable
  install (a .pth line with the *original* ``src``) stays on sys.path behind it, so tests
  importing ``folmi`` in-process do get the mutated copy; subprocesses that a test starts
  would not, so ``PYTHONPATH`` is set to ``mutants/src`` as well.  Pitfall (seen): that
  folder must exist *before* mutmut starts, else Python caches "no finder" for the entry,
  folmi silently comes from the editable install (the original tree), and mutmut stops
  with "could not find any test case for any mutant"; the script creates it first.
  Mutant names drop the ``src.`` prefix (``folmi.lmi.rigorous.x_gamma__mutmut_1``).
* ``mutants/`` gets only ``source_paths``, ``tests/``, pyproject.toml/setup.cfg and locks
  by default; the tests read ``examples/`` (conftest), so every other top-level entry of
  the repository is listed in ``also_copy``.
* mutmut mutates the bodies of functions and methods only, through trampolines.
  Module-level code (``U``, ``ETA``, ``INFL`` in rigorous.py), class bodies and functions
  with decorators other than ``@staticmethod``/``@classmethod`` (so every ``@property``,
  e.g. ``Ball.T`` and ``Ball.upper_abs``) are never mutated and do not appear in the counts.
* Before mutating, mutmut runs the selection once with every trampoline raising ("forced
  fail") and stops if no test fails: that is the check that the tests exercise the mutated
  copy.  It also stops if the stats run records no hit for any mutated function, or hits
  under a module name that no mutant has.  The script adds its own check that at least
  one mutant was killed.
* mutmut refuses to start when the clean run fails, so the script first runs the
  selection on the unmutated copy, and deselects (``--deselect``) the tests that fail
  there, listing them in the report (``--strict`` aborts instead).
* ``process_isolation = "forkserver"``: with mutmut's default ``fork`` (each mutant forked
  from mutmut's main process, which runs a timeout thread), some children deadlocked
  (one thread, blocked on a futex, no CPU) in the stability tests, until the wall-clock
  timeout ((tests' time + 1 s) × 15, about 6 minutes each) marked them "timeout"; run
  without fork, or under the fork server, the same mutants finish (and survive) in
  seconds.  The fork server imports pytest and collects the tests once, then forks a
  worker per mutant.
* Hypothesis tests get ``--hypothesis-seed=0`` so every mutant sees the same examples.
* Results: ``mutmut results --all true`` prints ``<mutant>: <status>``; ``mutmut show
  <mutant>`` prints the diff.  Status names are mutmut's (killed, survived, timeout, no
  tests, skipped, suspicious, segfault, not checked, caught by type check).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

MODULES = [
    "src/folmi/lmi/rigorous.py",
    "src/folmi/valueset.py",
    "src/folmi/exact.py",
    "src/folmi/certificates.py",
    "src/folmi/certfile.py",
]
DEFAULT_TESTS = [  # fast: a survivor reruns every selected test that calls its function
    "tests/test_proof_units.py",
    "tests/test_rigorous.py",
    "tests/test_valueset.py",
    "tests/test_kill_rigorous.py",  # tests written to kill survivors, one file per module
    "tests/test_kill_valueset.py",
    "tests/test_kill_exact.py",
    "tests/test_kill_certificates.py",
    "tests/test_kill_certfile.py",
]
IGNORE = shutil.ignore_patterns(
    ".git", ".venv", "venv", "mutants", "build", "dist", "__pycache__", "*.egg-info",
    ".pytest_cache", ".ruff_cache", ".hypothesis", ".mypy_cache", "out",
)
# top-level entries mutmut copies to mutants/ by itself (or that must not be copied)
NOT_ALSO_COPY = {"src", "tests", "pyproject.toml", "setup.cfg", "mutants", "tools"}
STATUS_COLUMNS = ["killed", "survived", "timeout", "no tests", "not checked"]
EXPLANATIONS = "## Explanations"
SINGLE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

BASELINE_PLUGIN = '''\
import json, os
_failed = set()
def pytest_runtest_logreport(report):
    if report.failed:
        _failed.add(report.nodeid)
def pytest_collectreport(report):
    if report.failed:
        _failed.add("COLLECTION:" + report.nodeid)
def pytest_sessionfinish(session, exitstatus):
    with open(os.environ["FOLMI_MUTATION_FAILED"], "w") as f:
        json.dump(sorted(_failed), f)
'''


def resolve_modules(names: list[str] | None) -> list[str]:
    """Module paths from names such as ``rigorous``, ``lmi/rigorous`` or a full path."""
    if not names:
        return list(MODULES)
    out = []
    for name in names:
        key = name.removesuffix(".py").replace(".", "/")
        hits = [m for m in MODULES if m.removesuffix(".py").endswith(key)]
        if len(hits) != 1:
            raise SystemExit(f"--module {name!r}: expected one of {', '.join(MODULES)}")
        out.append(hits[0])
    return out


def module_name(path: str) -> str:
    """``src/folmi/lmi/rigorous.py`` -> ``folmi.lmi.rigorous`` (mutmut drops ``src.``)."""
    return path.removeprefix("src/").removesuffix(".py").replace("/", ".")


def module_of_mutant(key: str) -> str:
    """The module part of ``folmi.lmi.rigorous.xǁBallǁscale__mutmut_3`` (or ``x_gamma...``)."""
    parts = key.split(".")
    for i in range(len(parts) - 1, -1, -1):
        if parts[i].startswith(("x_", "xǁ")):
            return ".".join(parts[:i])
    return key.rsplit(".", 1)[0]


def git_state(repo: Path) -> str:
    """``<HEAD>`` plus `` + uncommitted changes`` when the tree is dirty (read-only git)."""
    def git(*args: str) -> str | None:
        r = subprocess.run(["git", "--no-optional-locks", "-C", str(repo), *args],
                           capture_output=True, text=True)
        return r.stdout.strip() if r.returncode == 0 else None

    head = git("rev-parse", "HEAD")
    if head is None:
        return "(not a git repository)"
    dirty = git("status", "--porcelain")
    return head + (" + uncommitted changes" if dirty else "")


def toml_list(items: list[str]) -> str:
    return json.dumps(items, ensure_ascii=False)  # a JSON array of strings is a TOML array


def run_baseline(work: Path, tests: list[str], env: dict[str, str], log) -> tuple[list, float]:
    """Run the selection on the unmutated copy; the failing node ids and the wall time."""
    plugin_dir = work.parent / "plugin"
    plugin_dir.mkdir(exist_ok=True)
    (plugin_dir / "folmi_mutation_baseline.py").write_text(BASELINE_PLUGIN)
    failed_file = work.parent / "baseline-failed.json"
    benv = dict(env, FOLMI_MUTATION_FAILED=str(failed_file),
                PYTHONPATH=os.pathsep.join([str(work / "src"), str(plugin_dir)]))
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
           "-p", "folmi_mutation_baseline", "--hypothesis-seed=0", *tests]
    t0 = time.monotonic()
    r = subprocess.run(cmd, cwd=work, env=benv, stdout=log, stderr=subprocess.STDOUT)
    took = time.monotonic() - t0
    if not failed_file.exists():
        raise SystemExit(f"baseline pytest run did not finish (exit {r.returncode}); see log")
    failed = json.loads(failed_file.read_text())
    if r.returncode not in (0, 1):
        raise SystemExit(f"baseline pytest run failed with exit code {r.returncode}; see log")
    return failed, took


def write_config(work: Path, modules: list[str], selection: list[str],
                 timeout_multiplier: float) -> None:
    pyproject = work / "pyproject.toml"
    text = pyproject.read_text(encoding="utf-8")
    if "mutmut" in tomllib.loads(text).get("tool", {}):
        raise SystemExit("pyproject.toml already has [tool.mutmut]; remove it or adapt the script")
    also_copy = sorted(p.name for p in work.iterdir()
                       if p.name not in NOT_ALSO_COPY and not p.name.startswith("."))
    text += f"""
# written by tools/mutation.py (only in the temporary copy)
[tool.mutmut]
source_paths = ["src"]
only_mutate = {toml_list(modules)}
also_copy = {toml_list(also_copy)}
pytest_add_cli_args = ["-p", "no:cacheprovider", "--hypothesis-seed=0"]
pytest_add_cli_args_test_selection = {toml_list(selection)}
use_git_change_detection = false
process_isolation = "forkserver"
timeout_multiplier = {timeout_multiplier}
"""
    pyproject.write_text(text, encoding="utf-8")


def meta_progress(work: Path, modules: list[str]) -> tuple[int, int]:
    """(checked, total) mutants from mutmut's ``mutants/<path>.meta`` files (best effort)."""
    done = total = 0
    for m in modules:
        try:
            codes = json.loads((work / "mutants" / (m + ".meta")).read_text())["exit_code_by_key"]
        except (OSError, ValueError, KeyError):
            continue
        total += len(codes)
        done += sum(v is not None for v in codes.values())
    return done, total


def mutmut(work: Path, env: dict[str, str], *args: str, **kw) -> subprocess.CompletedProcess:
    exe = shutil.which("mutmut", path=str(Path(sys.executable).parent)) or "mutmut"
    return subprocess.run([exe, *args], cwd=work, env=env, **kw)


def parse_results(text: str) -> dict[str, str]:
    out = {}
    for line in text.splitlines():
        m = re.match(r"^\s+(\S+__mutmut_\w+): (.+?)\s*$", line)
        if m:
            out[m.group(1)] = m.group(2)
    return out


def old_explanations(path: Path) -> str | None:
    """The ``## Explanations`` section of an existing report (up to the next ``## ``)."""
    if not path.exists():
        return None
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    for i, line in enumerate(lines):
        if line.rstrip() == EXPLANATIONS:
            j = i + 1
            while j < len(lines) and not lines[j].startswith("## "):
                j += 1
            return "".join(lines[i:j]).rstrip("\n") + "\n"
    return None


def fence(text: str) -> str:
    ticks = "```"
    while ticks in text:
        ticks += "`"
    return f"{ticks}diff\n{text.rstrip()}\n{ticks}"


def report(args, modules, tests, missing, deselected, statuses, diffs, timings, source) -> str:
    version = mutmut_version()
    cmd = "python tools/mutation.py " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    lines = [
        "# Mutation testing results",
        "",
        "Generated by `tools/mutation.py` (see tools/README.md). Everything except the "
        f"`{EXPLANATIONS}` section is overwritten on the next run.",
        "",
        f"- Source: `{source}`",
        f"- Date: {dt.datetime.now(dt.UTC).strftime('%Y-%m-%d %H:%M UTC')}",
        f"- mutmut {version}, `--max-children {args.max_children}`, command: `{cmd.strip()}`",
        "- Tests: " + ", ".join(f"`{t}`" for t in tests),
    ]
    if missing:
        lines.append("- Not found, so not used: " + ", ".join(f"`{t}`" for t in missing))
    if args.deselect:
        lines.append("- Deselected by `--deselect`: " + ", ".join(f"`{t}`" for t in args.deselect))
    if deselected:
        lines.append("- Deselected, because they fail on the unmutated tree: "
                     + ", ".join(f"`{t}`" for t in deselected))
    lines.append("- Wall time: " + ", ".join(f"{k} {v:.0f} s" for k, v in timings.items())
                 + (" (this resumed part only)" if args.resume else ""))
    lines += [
        "",
        "Kill rate = killed / (mutants − skipped). A timeout (the tests ran far longer than on "
        "the original) is counted apart; it usually means the mutant was noticed (an endless "
        "loop), but it is not in the kill rate. *No tests*: no selected test calls the "
        "function. *Not checked*: the run was stopped before mutmut got to it. *Other*: "
        "suspicious, segfault, caught by type check.",
        "",
        "## Summary",
        "",
        "| module | mutants | killed | survived | timeout | no tests | not checked | skipped "
        "| other | kill rate |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    by_module: dict[str, dict[str, str]] = {m: {} for m in modules}
    for key, status in statuses.items():
        for m in modules:
            if module_of_mutant(key) == module_name(m):
                by_module[m][key] = status
    totals: Counter = Counter()
    for m in modules + ["total"]:
        if m == "total":
            c, n = totals, sum(totals.values())
        else:
            c = Counter(by_module[m].values())
            n = len(by_module[m])
            totals.update(c)
        other = n - sum(c[s] for s in STATUS_COLUMNS) - c["skipped"]
        denom = n - c["skipped"]
        rate = f"{100 * c['killed'] / denom:.1f} %" if denom else "–"
        name = f"`{m}`" if m != "total" else "**total**"
        lines.append(f"| {name} | {n} | " + " | ".join(str(c[s]) for s in STATUS_COLUMNS)
                     + f" | {c['skipped']} | {other} | {rate} |")
    lines += ["", "## By function", "",
              "| function | mutants | killed | survived | no tests | kill rate |",
              "| --- | ---: | ---: | ---: | ---: | ---: |"]
    per_fn: dict[str, Counter] = {}
    for key, status in statuses.items():
        per_fn.setdefault(function_of_mutant(key), Counter())[status] += 1
    for fn in sorted(per_fn, key=natural_key):
        c = per_fn[fn]
        n = sum(c.values()) - c["skipped"]
        rate = f"{100 * c['killed'] / n:.0f} %" if n else "–"
        lines.append(f"| `{fn}` | {n} | {c['killed']} | {c['survived']} | {c['no tests']} "
                     f"| {rate} |")
    lines += ["", "## Undetected mutants", "",
              "Each survivor (and each mutant that no selected test reaches) with its diff; "
              "explain it below or add a test that kills it.", ""]
    for m in modules:
        undetected = [k for k, s in by_module[m].items() if s in ("survived", "no tests")]
        lines += [f"### `{m}` ({len(undetected)})", ""]
        if not undetected:
            lines += ["None.", ""]
        for key in sorted(undetected, key=natural_key):
            lines += [f"#### `{key}` ({by_module[m][key]})", "", fence(diffs.get(key, "")), ""]
    return "\n".join(lines) + "\n"


def function_of_mutant(key: str) -> str:
    """``folmi.valueset.x__fail__mutmut_3`` -> ``folmi.valueset._fail``; methods as
    ``Class.method`` (mutmut writes ``xǁClassǁmethod``)."""
    head = re.sub(r"__mutmut_\d+$", "", key)
    mod, _, fn = head.rpartition(".")
    fn = fn.removeprefix("x_") if fn.startswith("x_") else fn.removeprefix("x")
    return f"{mod}.{fn.replace('ǁ', '.').strip('.')}"


def natural_key(key: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", key)]


def mutmut_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mutmut")
    except PackageNotFoundError:
        return "(not installed)"


RESULTS = REPO / "tools" / "mutation-results"


def write_summary(folder: Path) -> Path:
    """tools/mutation-results/README.md: the summary row of each report in ``folder``."""
    rows = []
    for rep in sorted(folder.glob("*.md")):
        if rep.name == "README.md":
            continue
        text = rep.read_text(encoding="utf-8")
        source = re.search(r"^- Source: `([^`]*)`", text, re.M)
        date = re.search(r"^- Date: (.*)$", text, re.M)
        tests = re.search(r"^- Tests: (.*)$", text, re.M)
        for m in re.finditer(r"^\| `(src/[^`]+)` \|(.*)\|$", text, re.M):
            cells = [c.strip() for c in m.group(2).split("|")]
            rows.append((m.group(1), cells[0], cells[1], cells[2], cells[-1], rep.name,
                         source.group(1) if source else "?", date.group(1) if date else "?",
                         tests.group(1) if tests else "?"))
    lines = ["# Mutation testing: summary", "",
             "Written by `python tools/mutation.py --summary` from the reports in this folder "
             "(one per module, each with its survivors and the `## Explanations` of the "
             "ones left). Kill rate = killed / (mutants − skipped).", "",
             "| module | mutants | killed | survived | kill rate | report | source | date | "
             "tests |", "| --- | ---: | ---: | ---: | ---: | --- | --- | --- | --- |"]
    lines += [f"| `{r[0]}` | {r[1]} | {r[2]} | {r[3]} | {r[4]} | [{r[5]}]({r[5]}) | `{r[6]}` "
              f"| {r[7]} | {r[8]} |" for r in rows]
    out = folder / "README.md"
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--source", type=Path, default=REPO,
                    help="repository to test (default: the one this script is in)")
    ap.add_argument("--module", nargs="+", metavar="NAME",
                    help="subset of the modules, e.g. rigorous valueset (default: all five)")
    ap.add_argument("--tests", nargs="+", default=DEFAULT_TESTS, metavar="PATH",
                    help="test files or node ids; missing files are dropped "
                         "(default: %(default)s)")
    ap.add_argument("--deselect", nargs="+", default=[], metavar="NODEID",
                    help="node ids (or prefixes) to leave out, e.g. a test too slow to repeat")
    ap.add_argument("--mutants", nargs="+", default=[], metavar="GLOB",
                    help="only these mutants (mutmut names, fnmatch globs, e.g. "
                         "'folmi.valueset.x__unit__mutmut_*'); the others count as not checked")
    ap.add_argument("--max-children", type=int, default=1,
                    help="parallel mutant workers (default 1: the machine is shared)")
    ap.add_argument("--timeout-multiplier", type=float, default=15.0,
                    help="mutmut's: a mutant times out after (tests' time + 1 s) × this, "
                         "wall clock (default %(default)s, mutmut's own)")
    ap.add_argument("--out", type=Path, default=None,
                    help="markdown report to write (default: tools/mutation-results/MODULE.md "
                         "for one module, tools/mutation-results/all.md for several)")
    ap.add_argument("--summary", action="store_true",
                    help="only rewrite tools/mutation-results/README.md: one table of every "
                         "report in that folder (module, kill rate, commit, tests)")
    ap.add_argument("--strict", action="store_true",
                    help="abort if a selected test fails on the unmutated tree "
                         "(default: deselect it and say so in the report)")
    ap.add_argument("--keep", action="store_true",
                    help="keep the temporary copy (then `cd` there and `mutmut browse`)")
    ap.add_argument("--resume", type=Path, metavar="DIR",
                    help="go on with a run kept by --keep (DIR as printed): skips the copy, "
                         "the baseline and the configuration; mutmut keeps its results")
    ap.add_argument("--report-only", action="store_true",
                    help="with --resume: do not run mutmut, only write the report from what "
                         "the kept run has (unchecked mutants count as 'not checked')")
    args = ap.parse_args(argv)
    if args.summary:
        out = write_summary(RESULTS)
        print(f"wrote {out}")
        return 0
    if args.out is None:
        names = resolve_modules(args.module)
        stem = Path(names[0]).stem if len(names) == 1 else "all"
        args.out = RESULTS / f"{stem}.md"
    if args.report_only and not args.resume:
        raise SystemExit("--report-only needs --resume DIR")
    if mutmut_version() == "(not installed)":
        raise SystemExit("mutmut is not installed: pip install 'mutmut>=3.2'")

    source = args.source.resolve()
    modules = resolve_modules(args.module)
    tests = [t for t in args.tests if (source / t.split("::")[0]).exists()]
    missing = [t for t in args.tests if t not in tests]
    if not tests:
        raise SystemExit("none of the selected tests exist")
    src_state = git_state(source)

    tmp = args.resume.resolve() if args.resume else Path(tempfile.mkdtemp(prefix="folmi-mutation-"))
    work = tmp / "repo"
    if args.resume and not (work / "mutants").is_dir():
        raise SystemExit(f"--resume {tmp}: no kept run there")
    keep = args.keep or bool(args.resume)
    log_path = tmp / "mutmut.log"
    timings: dict[str, float] = {}
    t_start = time.monotonic()
    try:
        env = dict(os.environ, **SINGLE_THREAD)
        env.pop("PYTHONPATH", None)
        with open(log_path, "a") as log:
            if args.resume:  # modules and tests as configured by the kept run
                failed = json.loads((tmp / "baseline-failed.json").read_text())
                cfg = tomllib.loads((work / "pyproject.toml").read_text())["tool"]["mutmut"]
                modules = cfg["only_mutate"]
                sel = cfg["pytest_add_cli_args_test_selection"]
                tests = [a for i, a in enumerate(sel)
                         if a != "--deselect" and (i == 0 or sel[i - 1] != "--deselect")]
                args.deselect = [a for i, a in enumerate(sel) if i and sel[i - 1] == "--deselect"
                                 and a not in failed]
                missing = []
                print(f"resuming in {work}; log: {log_path}", flush=True)
            else:
                shutil.copytree(source, work, ignore=IGNORE, symlinks=True)
                print(f"copy in {work}; log: {log_path}", flush=True)
                print("baseline run of the selected tests on the unmutated copy ...", flush=True)
                chosen = tests + [a for d in args.deselect for a in ("--deselect", d)]
                failed, timings["baseline tests"] = run_baseline(work, chosen, env, log)
                if any(f.startswith("COLLECTION:") for f in failed):
                    raise SystemExit(f"a test file does not collect: {failed}; see {log_path}")
                if failed and args.strict:
                    raise SystemExit(f"failing on the unmutated tree: {failed}")
                for f in failed:
                    print(f"  deselected (fails on the unmutated tree): {f}", flush=True)
                selection = chosen + [a for f in failed for a in ("--deselect", f)]
                write_config(work, modules, selection, args.timeout_multiplier)
                # Create mutants/src before mutmut starts: Python caches "no finder" in
                # sys.path_importer_cache for a PYTHONPATH entry that does not exist yet,
                # and the tests would then import folmi from the venv's editable install.
                (work / "mutants" / "src").mkdir(parents=True)
            menv = dict(env, PYTHONPATH=str(work / "mutants" / "src"))
            exe = shutil.which("mutmut", path=str(Path(sys.executable).parent)) or "mutmut"
        if not args.report_only:
            print(f"mutmut run --max-children {args.max_children} ...", flush=True)
            t0 = time.monotonic()
            with open(log_path, "a") as log:
                proc = subprocess.Popen([exe, "run", "--max-children", str(args.max_children),
                                         *args.mutants],
                                        cwd=work, env=menv, stdout=log, stderr=subprocess.STDOUT)
                while True:
                    try:
                        proc.wait(timeout=60)
                        break
                    except subprocess.TimeoutExpired:
                        done, total = meta_progress(work, modules)
                        print(f"  {time.monotonic() - t0:6.0f} s: {done}/{total} mutants "
                              "checked", flush=True)
            timings["mutmut run"] = time.monotonic() - t0
            if proc.returncode != 0:
                tail = log_path.read_text(errors="replace")[-3000:]
                raise SystemExit(f"mutmut run failed (exit {proc.returncode}); end of log:\n{tail}")

        res = mutmut(work, menv, "results", "--all", "true", capture_output=True, text=True)
        if res.returncode != 0:
            raise SystemExit(f"mutmut results failed:\n{res.stdout}\n{res.stderr}")
        statuses = parse_results(res.stdout)
        if not statuses:
            raise SystemExit(f"no mutants in `mutmut results`:\n{res.stdout}")
        if not any(s == "killed" for s in statuses.values()):
            raise SystemExit("no mutant was killed: the tests do not exercise the mutated copy")
        diffs = {}
        for key, status in statuses.items():
            if status in ("survived", "no tests"):
                r = mutmut(work, menv, "show", key, capture_output=True, text=True)
                body = r.stdout.split("\n", 1)[1] if r.stdout.startswith("# ") else r.stdout
                diffs[key] = body if r.returncode == 0 else f"(mutmut show failed)\n{r.stderr}"
        timings["total"] = time.monotonic() - t_start

        out = args.out if args.out.is_absolute() else Path.cwd() / args.out
        kept = old_explanations(out)
        text = report(args, modules, tests, missing, failed, statuses, diffs, timings, src_state)
        text += "\n" + (kept or (
            f"{EXPLANATIONS}\n\n_Hand-written: why a survivor above cannot change a verdict, "
            "or which test will kill it. This section is kept when the report is "
            "regenerated._\n"))
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
        counts = Counter(statuses.values())
        print(f"{len(statuses)} mutants: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
        print(f"wrote {out} in {timings['total']:.0f} s")
        return 0
    finally:
        if keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
