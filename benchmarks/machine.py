"""What every benchmark results file records: the command, the commit and the machine.

``with results("benchmarks/x-results.md", "benchmarks/x.py"):`` prints a header (the
command, the commit and any uncommitted Python files of ``src/`` or ``benchmarks/``, the
CPU model, the cores this process may use, the load average at the start, Python and the
solver versions), then whatever the block prints, then a footer (the load at the end, the
wall time and the CPU time of the run, its child processes included), on stdout and, with a
file name, into that file too.  The machine is shared: the load says how much other work
ran beside the benchmark, and CPU seconds are less affected by it than wall seconds.
"""

from __future__ import annotations

import os
import platform
import resource
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

__all__ = ["results", "describe", "commit", "cpu_model", "cores", "load"]


def commit() -> str:
    """The short hash of HEAD, and the Python files of src/ and benchmarks/ that differ from
    it (the run used them as they were)."""
    def git(*args: str) -> str:
        try:
            return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                                  timeout=30).stdout.rstrip("\n")
        except (OSError, subprocess.SubprocessError):
            return ""

    head = git("rev-parse", "--short=10", "HEAD").strip() or "unknown"
    dirty = [ln[3:] for ln in git("status", "--porcelain", "--", "src", "benchmarks").splitlines()
             if ln[3:].endswith(".py")]
    if not dirty:
        return head
    shown = ", ".join(dirty[:6]) + (f" and {len(dirty) - 6} more" if len(dirty) > 6 else "")
    return f"{head}, with uncommitted changes to {shown}"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def cores() -> int:
    """Cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
        (os.cpu_count() or 1)


def load() -> str:
    a, b, c = os.getloadavg()
    return f"{a:.1f} / {b:.1f} / {c:.1f}"


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "-"


def describe() -> list[str]:
    """Markdown lines: commit and machine, as the run starts."""
    return [
        f"- Commit: `{commit()}` (folmi {_version('folmi')}); Python "
        f"{platform.python_version()}, numpy {_version('numpy')}, scipy {_version('scipy')}, "
        f"CVXPY {_version('cvxpy')}, Clarabel {_version('clarabel')}.",
        f"- Machine: {cpu_model()}, {cores()} cores ({os.cpu_count()} online), "
        f"{platform.system()} {platform.machine()}; shared with other jobs: load average "
        f"{load()} (1 / 5 / 15 min) at the start.",
    ]


class _Tee:
    def __init__(self, *streams):
        self.streams = streams

    def write(self, s: str) -> int:
        for st in self.streams:
            st.write(s)
        return len(s)

    def flush(self) -> None:
        for st in self.streams:
            st.flush()


def _cpu() -> float:
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


@contextmanager
def results(out: str | os.PathLike | None, script: str, title: str | None = None
            ) -> Iterator[None]:
    """Header, the block's output, footer: on stdout, and into ``out`` if given."""
    fh = open(out, "w", encoding="utf-8") if out else None  # noqa: SIM115
    saved = sys.stdout
    if fh is not None:
        sys.stdout = _Tee(saved, fh)
    t0, c0 = time.perf_counter(), _cpu()
    try:
        print(f"# {title or script + ': results'}\n")
        print(f"- Command: `python {script} {' '.join(sys.argv[1:])}`".rstrip() + "")
        for line in describe():
            print(line)
        print()
        sys.stdout.flush()
        yield
        print()
        print(f"- End: load average {load()} (1 / 5 / 15 min); {time.perf_counter() - t0:.0f} s "
              f"wall, {_cpu() - c0:.0f} s CPU (this process and its children).")
    finally:
        sys.stdout.flush()
        sys.stdout = saved
        if fh is not None:
            fh.close()
