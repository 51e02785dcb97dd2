"""``folmi reproduce``: the paper's numerical section (Section 4) regenerated and checked.

For both examples: the paper's table with folmi's verdict on each published controller,
folmi's own ``paper``-method designs for n_c = 0..3, folmi's best designs (method ``auto``
unless told otherwise), the equivalents of Figures 1-4, and the errata that affected the
computation.  The paper's plants and controllers are read from the example files
(``examples/paper-example-N.toml``, ``examples/paper-table-N-ncK.toml``); everything else
is computed in the run.  Output: ``report.md``, ``report.html`` (self-contained, figures
embedded), ``figures/*.png``, ``json/*.json`` and ``results.json`` (all of it).

Only the public API is used: :func:`folmi.design`, :func:`folmi.verify` and the JSON dicts
of their results, :mod:`folmi.io`, :mod:`folmi.plotting` and :mod:`folmi.defaults`.  The
run is inside :func:`folmi.synthesis.shared_work`: the ``paper`` design of the "paper"
section and the ``paper`` attempt of method ``auto`` (with its verification) are one
computation, not two.
"""

from __future__ import annotations

import base64
import functools
import platform
import re
import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, ClassVar
from urllib.parse import urlsplit

import jinja2
import numpy as np

from .defaults import FIGURE_SAMPLES, SAMPLES, SEED, SOLVER, VERTEX_LIMIT
from .io import InputError, load_controller, load_plant, write_json_atomic, write_text_atomic

if TYPE_CHECKING:
    from .models import Controller, IntervalPlant

__all__ = [
    "PAPER",
    "PaperExample",
    "EXAMPLES",
    "ORDERS",
    "ReproduceResult",
    "default_examples_dir",
    "paper_files",
    "reproduce",
    "render_markdown",
    "render_html",
    "safe_url",
]

PAPER = ("Badri & Sojoodi, \"Robust Stabilization of Fractional-order Interval Systems via "
         "Dynamic Output Feedback: An LMI Approach\"")
ORDERS = (0, 1, 2, 3)


def default_examples_dir() -> Path:
    """The repository's ``examples/`` folder (beside ``src/``, as in the editable install)."""
    import folmi

    return Path(folmi.__file__).resolve().parents[2] / "examples"


@dataclass(frozen=True)
class PaperExample:
    """What the report says about one example of Section 4, besides the matrices (which are
    read from the example files)."""

    number: int
    theorem: int
    equation: int
    printed_D_C: tuple[str, ...]  # D_C of Table N for n_c = 0..3, digits as printed
    eigen_figure: int
    eigen_order: int  # the controller order of the paper's eigenvalue figure
    response_figure: int
    response_orders: tuple[int, ...]
    t_final: float
    errata: tuple[str, ...]
    notes: tuple[str, ...] = ()

    @property
    def table(self) -> int:
        return self.number

    @property
    def plant_file(self) -> str:
        return f"paper-example-{self.number}.toml"

    def controller_file(self, order: int) -> str:
        return f"paper-table-{self.table}-nc{order}.toml"


_COMMON_ERRATA = (
    "(23)/(33): R is printed with R_B D_C C Q_S and R_B C_C Q_C, which contain unknowns "
    "(the inequality would not be an LMI); read R_B T4 and R_B T3.",
    "(23)/(33): the third zero block row of R and third zero block column of M are deleted.",
)
_THEOREM_1_ERRATA = _COMMON_ERRATA + (
    "(26)-(27), (30): P_S, P_C inside the Π blocks read as Q_S = r P_S + r̄ P̄_S and "
    "Q_C = r P_C + r̄ P̄_C, r = e^{iθ}, θ = (1 − α)π/2.",
    "(27) Π_22: A_C P_C + P_C A_Cᵀ read as A_C Q_C + Q_Cᵀ A_Cᵀ.",
    "(28): the scalar γ read as η.",
    "(30): A, B inside Σ̂ read as the midpoints A0, B0.",
    "(36) Δ_12: the minus sign before M_B F_B R_B D_C C P_S read as a plus.",
)
_THEOREM_2_ERRATA = _COMMON_ERRATA + (
    "(33) R: E_B T3 read as R_B T3.",
    "(33) M: D_11 = M_22 read as M_11 = M_22 (then M Mᵀ = I_2 ⊗ (M0 M0ᵀ) whatever θ is).",
    "(36), (39): A, B, Bᵀ inside Σ̂ read as A0, B0, B0ᵀ.",
    "Proof of Theorem 2: 1 < α ≤ 2 read as 1 ≤ α < 2 (the example has α = 1.2).",
)

EXAMPLES: tuple[PaperExample, ...] = (
    PaperExample(
        number=1, theorem=1, equation=41, printed_D_C=("−24.86", "−26.55", "−25.22", "−26.44"),
        eigen_figure=1, eigen_order=2, response_figure=2, response_orders=(0, 1),
        t_final=5.0, errata=_THEOREM_1_ERRATA,
    ),
    PaperExample(
        number=2, theorem=2, equation=42, printed_D_C=("−3.74", "−1.41", "−1.429", "−1.4236"),
        eigen_figure=3, eigen_order=3, response_figure=4, response_orders=(0, 1, 3),
        t_final=10.0, errata=_THEOREM_2_ERRATA,
        notes=("Table 2 prints C_C with a common factor × 10⁻³; the files hold the values "
               "with it.",),
    ),
)

SOURCES = {
    "table": "the paper's table (as printed)",
    "paper": "folmi, method paper",
    "best": "folmi, best found (method {best})",
}


def source_name(source: str, best: str | None = "auto") -> str:
    """Column header / caption name of a controller source."""
    return SOURCES[source].format(best=best)


def _chosen(examples: Sequence[int] | None) -> list[PaperExample]:
    known = [ex.number for ex in EXAMPLES]
    wanted = known if examples is None else sorted(set(examples))
    if not wanted or any(n not in known for n in wanted):
        raise ValueError(f"examples must be among {known}, got {list(examples or [])}")
    return [ex for ex in EXAMPLES if ex.number in wanted]


def paper_files(examples_dir: str | Path, examples: Sequence[int] | None = None
                ) -> list[tuple[Path, str]]:
    """The files a run reads, with what each holds: (path, description)."""
    d = Path(examples_dir)
    out = []
    for ex in _chosen(examples):
        out.append((d / ex.plant_file, f"the plant of Example {ex.number}, eq. ({ex.equation})"))
        out += [(d / ex.controller_file(nc), f"Table {ex.table}, n_c = {nc}") for nc in ORDERS]
    return out


def registered_methods() -> list[str]:
    """The synthesis methods :func:`folmi.design` accepts."""
    from .synthesis import METHODS

    return sorted(METHODS)


# ------------------------------------------------------------------------------ results


def _plant_json(plant: IntervalPlant, file: Path) -> dict:
    return {"name": plant.name, "file": str(file), "alpha": plant.alpha, "n": plant.n,
            "l": plant.l, "m": plant.m, "uncertain_entries": plant.uncertain_entries}


def _envelope(plant: IntervalPlant, file: Path, **parts: Any) -> dict:
    from . import __version__

    out = {"folmi_version": __version__, "plant": _plant_json(plant, file)}
    out.update(parts)
    return out


@dataclass
class Entry:
    """One controller of one example: where it came from, its verification, its JSON file."""

    key: str  # e.g. "ex1/table/nc2"
    source: str  # table | paper | best | open-loop
    order: int
    controller: Controller | None = None  # drawn in the figures
    verification: dict | None = None  # Verification.to_dict()
    design: dict | None = None  # DesignResult.to_dict()["design"]
    file: str = ""
    error: str = ""

    @property
    def verdict(self) -> str:
        if self.error:
            return "error"
        if self.verification is None:
            return "no controller"
        return str(self.verification["verdict"])

    def to_json(self) -> dict:
        return {
            "key": self.key, "order": self.order, "verdict": self.verdict, "file": self.file,
            "design": self.design,
            "controller": self.controller.to_dict() if self.controller is not None else None,
            "verification": self.verification,
            **({"error": self.error} if self.error else {}),
        }


@dataclass
class ReproduceResult:
    """What :func:`reproduce` wrote and found."""

    outdir: Path
    results: dict  # the content of results.json
    files: list[str] = field(default_factory=list)  # relative to outdir
    seconds: float = 0.0

    @property
    def verdicts(self) -> dict[str, str]:
        return self.results["verdicts"]


# ---------------------------------------------------------------------------- formatting


def _num(x: float | None, spec: str = ".4f") -> str:
    return "n/a" if x is None or not np.isfinite(x) else format(x, spec)


def _matrix(M: Any, spec: str = ".4g") -> str:
    """Compact one-line form: ``[a b]; [c d]`` (a 1 × 1 matrix as a bare number)."""
    M = np.atleast_2d(np.asarray(M, dtype=float))
    if M.size == 0:
        return "–"
    if M.shape == (1, 1):
        return format(float(M[0, 0]), spec)
    return "; ".join("[" + " ".join(format(float(x), spec) for x in row) + "]" for row in M)


def _certificate(v: dict | None) -> str:
    if v is None:
        return "–"
    c = v["certificate"]
    if c["kind"] == "none":
        return "none"
    return f"{c['kind']} {'holds' if c['holds'] else 'fails'} (max eig {_num(c['max_eig'], '.2e')})"


def _printed_value(text: str) -> float:
    return float(text.replace("−", "-"))


# -------------------------------------------------------------------------------- blocks
# The report is a list of blocks; the Jinja2 templates render them as Markdown or HTML.
# Text from data is never parsed as markup: markup is a Span kind, chosen here.


@dataclass(frozen=True)
class Span:
    """A run of inline text: kind is text | strong | code | link (url: http(s) or relative)."""

    text: str
    kind: str = "text"
    url: str = ""


def strong(text: Any) -> Span:
    return Span(str(text), "strong")


def code(text: Any) -> Span:
    return Span(str(text), "code")


def link(text: Any, url: str) -> Span:
    return Span(str(text), "link", url)


def spans(*parts: str | Span) -> list[Span]:
    return [p if isinstance(p, Span) else Span(str(p)) for p in parts]


@dataclass
class Heading:
    kind: ClassVar[str] = "heading"
    level: int
    text: str
    id: str = ""


@dataclass
class Para:
    kind: ClassVar[str] = "para"
    spans: list[Span]


@dataclass
class Bullets:
    kind: ClassVar[str] = "bullets"
    items: list[list[Span]]


@dataclass(frozen=True)
class Cell:
    """A table cell: kind text | number | verdict (``key``: whose verdict) | matrices
    (``parts``: (name, one-line matrix) pairs, each kept on one line)."""

    text: str
    kind: str = "text"
    key: str = ""
    parts: tuple[tuple[str, str], ...] = ()


@dataclass
class Table:
    kind: ClassVar[str] = "table"
    header: list[str]
    rows: list[list[Cell]]


@dataclass
class Figure:
    path: str  # relative to the report
    caption: str
    alt: str


@dataclass
class Figures:
    kind: ClassVar[str] = "figures"
    items: list[Figure]


Block = Heading | Para | Bullets | Table | Figures


def P(*parts: str | Span) -> Para:  # noqa: N802  (reads like markup)
    return Para(spans(*parts))


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", str(text).lower()).strip("-") or "section"


def _number_headings(blocks: list[Block]) -> None:
    """Give every heading a unique id (its slug, then slug-2, slug-3, ...)."""
    seen: dict[str, int] = {}
    for b in blocks:
        if isinstance(b, Heading):
            base = _slug(b.text)
            seen[base] = seen.get(base, 0) + 1
            b.id = base if seen[base] == 1 else f"{base}-{seen[base]}"


# ----------------------------------------------------------------------------- rendering


def safe_url(url: Any) -> str:
    """``url`` if it is an http(s) URL or a relative reference, else ''.

    Rejected: any other scheme (javascript:, data:, file: ...), scheme-relative ``//host``,
    backslashes, whitespace and control characters (browsers drop those inside a scheme).
    """
    s = str(url)
    if not s or any(c.isspace() or ord(c) < 0x20 or ord(c) == 0x7F for c in s) or "\\" in s:
        return ""
    try:
        parts = urlsplit(s)
    except ValueError:
        return ""
    if parts.scheme:
        return s if parts.scheme.lower() in ("http", "https") and parts.netloc else ""
    if s.startswith("//") or ":" in re.split(r"[/?#]", s, maxsplit=1)[0]:
        return ""
    return s


class _Md(str):
    """Markdown source that is already escaped (the Markdown template emits it as is)."""


_MD_SPECIAL = re.compile(r"([\\`*\[\]<|~])|(?<![A-Za-z0-9])_|_(?![A-Za-z0-9])|&(?=#?\w+;)")
_MD_LINE_START = re.compile(r"^([#>+=-]|\d+(?=[.)]))")


def _md_escape(value: Any, line_start: bool = False) -> str:
    """Data as literal Markdown text: one line, every character with a markup meaning
    backslash-escaped, so that no link, image, emphasis, HTML tag, entity or table cell can
    be formed (``_`` inside a word has no meaning and stays).  With ``line_start`` (text that
    begins a paragraph or list item) a leading ``#``, ``>``, ``-``, ``+``, ``=`` or ``1.``
    is escaped too, so that it cannot start a block."""
    if isinstance(value, _Md):
        return value
    text = _MD_SPECIAL.sub(lambda m: "\\" + m.group(0), re.sub(r"\s+", " ", str(value)))
    if line_start:
        text = _MD_LINE_START.sub(lambda m: m.group(0) + "\\" if m.group(0)[0].isdigit()
                                  else "\\" + m.group(0), text)
    return text


def _md_code(text: str, table: bool = False) -> _Md:
    text = " ".join(str(text).splitlines())
    if table:
        text = text.replace("|", "\\|")
    runs = re.findall(r"`+", text)
    fence = "`" * (max(map(len, runs), default=0) + 1)
    pad = " " if text.startswith("`") or text.endswith("`") else ""
    return _Md(f"{fence}{pad}{text}{pad}{fence}")


def _md_url(url: str) -> _Md:
    return _Md(safe_url(url).replace("(", "%28").replace(")", "%29"))


def _md_inline(items: Sequence[Span], table: bool = False) -> _Md:
    out = []
    for i, s in enumerate(items):
        if s.kind == "strong":
            out.append(f"**{_md_escape(s.text)}**")
        elif s.kind == "code":
            out.append(_md_code(s.text, table))
        elif s.kind == "link" and safe_url(s.url):
            out.append(f"[{_md_escape(s.text)}]({_md_url(s.url)})")
        else:
            out.append(_md_escape(s.text, line_start=i == 0 and not table))
    return _Md("".join(out))


def _md_cell(c: Cell) -> _Md:
    if c.kind == "matrices":
        return _Md(", ".join(f"{_md_escape(k)} = {_md_code(m, table=True)}" for k, m in c.parts))
    return _Md(_md_escape(c.text))


@functools.cache
def _environment(fmt: str) -> jinja2.Environment:
    loader = jinja2.PackageLoader("folmi", "templates")
    opts: dict[str, Any] = dict(loader=loader, undefined=jinja2.StrictUndefined,
                                trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)
    if fmt == "html":
        env = jinja2.Environment(autoescape=True, **opts)
    else:  # Markdown: every {{ value }} is escaped as Markdown unless it is _Md already
        env = jinja2.Environment(autoescape=False, finalize=_md_escape, **opts)
        env.filters.update(inline=_md_inline, cell=_md_cell, md_url=_md_url,
                           hashes=lambda level: _Md("#" * int(level)))
    env.filters.update(safe_url=safe_url, slug=_slug)
    return env


def render_markdown(blocks: list[Block]) -> str:
    """report.md from the blocks."""
    _number_headings(blocks)
    text = _environment("md").get_template("report.md.j2").render(blocks=blocks)
    return re.sub(r"\n{3,}", "\n\n", text).strip() + "\n"


def _png_size(data: bytes) -> tuple[int, int]:
    if data[:8] != b"\x89PNG\r\n\x1a\n" or data[12:16] != b"IHDR":
        raise ValueError("not a PNG file")
    return struct.unpack(">II", data[16:24])


def render_html(blocks: list[Block], outdir: str | Path, title: str) -> str:
    """report.html from the blocks: CSS inline, the PNG figures (read from ``outdir``)
    embedded as base64, each linked to its file for the full-size view."""
    _number_headings(blocks)
    images = {}
    for b in blocks:
        if isinstance(b, Figures):
            for f in b.items:
                data = (Path(outdir) / f.path).read_bytes()
                w, h = _png_size(data)
                images[f.path] = {"data": base64.b64encode(data).decode("ascii"),
                                  "width": w, "height": h}
    return _environment("html").get_template("report.html.j2").render(
        blocks=blocks, title=title, images=images)


# ------------------------------------------------------------------------------ the run


@dataclass
class _Paper:
    """The data of one example as read from its files."""

    ex: PaperExample
    plant: IntervalPlant
    plant_path: Path
    controllers: dict[int, Controller]
    controller_paths: dict[int, Path]


def _load_paper(examples_dir: Path, chosen: list[PaperExample]) -> list[_Paper]:
    if not examples_dir.is_dir():
        raise InputError(str(examples_dir), "", "examples folder not found")
    out = []
    for ex in chosen:
        pp = examples_dir / ex.plant_file
        plant = load_plant(pp)
        paths = {nc: examples_dir / ex.controller_file(nc) for nc in ORDERS}
        ctrls = {nc: load_controller(p, plant) for nc, p in paths.items()}
        for nc, c in ctrls.items():
            if c.order != nc:
                raise InputError(str(paths[nc]), "order", f"expected {nc}, got {c.order}")
        out.append(_Paper(ex, plant, pp, ctrls, paths))
    return out


def reproduce(
    outdir: str | Path,
    *,
    examples_dir: str | Path | None = None,
    samples: int = SAMPLES,
    seed: int = SEED,
    solver: str = SOLVER,
    vertex_limit: int = VERTEX_LIMIT,
    figure_samples: int = FIGURE_SAMPLES,
    steps: int = 1000,
    dpi: float = 150,
    best: str | None = "auto",
    examples: Sequence[int] | None = None,
    progress: Callable[[str], None] | None = None,
    jobs: int = 1,
) -> ReproduceResult:
    """Regenerate Section 4 of the paper into ``outdir`` (created if missing).

    The paper's data are read from ``examples_dir`` (default :func:`default_examples_dir`);
    a missing or bad file raises :class:`folmi.io.InputError` before anything is written.
    ``samples``/``seed``/``vertex_limit``/``solver`` go to every :func:`folmi.verify` and
    :func:`folmi.design`; ``figure_samples`` random members (besides all vertices) appear in
    the eigenvalue figures; ``steps`` time steps in the responses.  ``best`` is the method
    of the "best found" section (None skips it).  ``examples`` selects examples by number
    (default: both).  ``jobs=2`` draws the figures in a second process (a new Python
    interpreter running :func:`figure_server`) while the next verifications and designs
    run; the files are the same as with ``jobs=1``, where everything runs in this process.
    """
    from . import plotting  # matplotlib: fails early
    from .synthesis import shared_work

    if isinstance(jobs, bool) or jobs not in (1, 2):
        raise ValueError(f"jobs must be 1 or 2, got {jobs!r}")
    worker = _FigureWorker() if jobs == 2 else None
    try:
        with shared_work():
            res = _reproduce(outdir, examples_dir, samples, seed, solver, vertex_limit,
                             figure_samples, steps, dpi, best, examples, progress, plotting,
                             worker)
    except BaseException:
        if worker is not None:
            worker.terminate()
        raise
    if worker is not None:
        worker.close()
    return res


def _figure_job(args: tuple) -> tuple[list[Figure], list[str]]:
    """:func:`_figures` for one controller source, in the figure process: the figures and
    the progress messages it would have printed."""
    from . import plotting

    messages: list[str] = []
    with plotting.detached_figures():
        figures = _figures(plotting, *args, say=messages.append)
    return figures, messages


def figure_server() -> None:
    """The figure process of ``reproduce(jobs=2)``: reads pickled jobs from stdin, answers
    each with a pickled ``(True, result)`` or ``(False, exception)`` on stdout, until EOF.

    Ctrl-C is the parent's to handle (ignored here); SIGTERM raises SystemExit, so a figure
    being written removes its temporary file."""
    import os
    import pickle
    import signal
    import sys

    def stop(signum, frame):
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, stop)
    answers = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed goes to stderr, not into the answers
    sys.stdout = sys.stderr
    jobs = sys.stdin.buffer
    while True:
        try:
            args = pickle.load(jobs)
        except EOFError:
            return
        try:
            answer = (True, _figure_job(args))
        except Exception as exc:  # the parent raises it
            answer = (False, exc)
        pickle.dump(answer, answers)
        answers.flush()


_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


class _FigureWorker:
    """One process that draws figures while the caller goes on (:func:`reproduce`, jobs=2):
    ``python -c "...figure_server()"`` with pickled jobs on its stdin and answers on its
    stdout, read by a thread that completes each job's Future in order.  A new interpreter,
    not multiprocessing: nothing of the caller's ``__main__`` is run again.

    Its BLAS runs on one thread: two processes with a BLAS thread pool each oversubscribe
    two cores (measured: 62 s of CPU instead of 47 s for the whole run)."""

    def __init__(self) -> None:
        import collections
        import os
        import subprocess
        import sys
        import threading

        env = {**os.environ, **dict.fromkeys(_THREAD_VARIABLES, "1"),
               "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}  # this folmi there
        self.proc = subprocess.Popen(
            [sys.executable, "-c", "from folmi.report import figure_server; figure_server()"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        self.queue: collections.deque = collections.deque()  # (Future, done callback)
        self.lock = threading.Lock()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        import pickle

        while True:
            try:
                ok, value = pickle.load(self.proc.stdout)
            except Exception:  # EOF or a broken answer: the process is gone
                break
            with self.lock:
                fut, done = self.queue.popleft()
            if ok:
                try:
                    done(value[1])  # progress lines: never a reason to lose the figures
                except Exception:  # pragma: no cover
                    pass
                fut.set_result(value)
            else:
                fut.set_exception(value)
        with self.lock:
            while self.queue:
                fut, _ = self.queue.popleft()
                fut.set_exception(RuntimeError("the figure process ended unexpectedly "
                                               f"(exit {self.proc.poll()})"))

    def submit(self, args: tuple, done: Callable[[list[str]], None]):
        """A Future of ``(figures, messages)``; ``done(messages)`` runs when it is ready."""
        import pickle
        from concurrent.futures import Future

        fut: Future = Future()
        with self.lock:
            self.queue.append((fut, done))
        try:
            pickle.dump(args, self.proc.stdin)
            self.proc.stdin.flush()
        except OSError as exc:  # the process is gone: the reader fails the Future
            if not fut.done():
                fut.set_exception(RuntimeError(f"the figure process ended unexpectedly ({exc})"))
        return fut

    def close(self) -> None:
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        self.proc.wait()
        self.reader.join()

    def terminate(self) -> None:
        self.proc.terminate()
        self.proc.wait()
        self.reader.join(timeout=5)


def _reproduce(outdir, examples_dir, samples, seed, solver, vertex_limit, figure_samples,
               steps, dpi, best, examples, progress, plotting, worker) -> ReproduceResult:
    import threading

    from . import __version__, design, verify

    t0 = time.perf_counter()
    chosen = _chosen(examples)
    n_runs = 1 + (best is not None)
    # steps: per example the open loop, the table, the designs and (at most) 3 figures per
    # source (eigenvalues, nominal and worst responses)
    total = len(chosen) * (1 + len(ORDERS) + n_runs * len(ORDERS) + 3 * (1 + n_runs))
    done = [0]
    lock = threading.Lock()  # the figure process's messages arrive on another thread

    def say(msg: str) -> None:  # k/N, elapsed and a linear ETA
        if progress is None:
            return
        with lock:
            done[0] += 1
            el = time.perf_counter() - t0
            eta = el / max(done[0] - 1, 1) * max(total - done[0] + 1, 0) if done[0] > 1 \
                else None
            progress(f"[{min(done[0], total)}/{total}, {el:.0f} s"
                     + (f", about {eta:.0f} s left" if eta is not None else "") + f"] {msg}")

    def said(messages: list[str]) -> None:
        for m in messages:
            say(m)

    if best is not None and best not in registered_methods():
        raise ValueError(f"unknown method {best!r}; available: {', '.join(registered_methods())}")
    exdir = Path(default_examples_dir() if examples_dir is None else examples_dir)
    papers = _load_paper(exdir, chosen)
    out = Path(outdir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    (out / "json").mkdir(parents=True, exist_ok=True)
    files: list[str] = []
    opts = dict(samples=samples, seed=seed, vertex_limit=vertex_limit, solver=solver)

    def write_json(name: str, obj: dict) -> str:
        rel = f"json/{name}"
        write_json_atomic(out / rel, obj)
        files.append(rel)
        return rel

    examples_json, all_entries, pending = [], {}, []

    def figures_of(source: str, es: list[Entry]) -> None:  # jobs=2: drawn meanwhile
        if worker is not None:
            parts.append(worker.submit((ex, plant, {source: es}, out, figure_samples, steps,
                                        dpi, samples, seed, vertex_limit, best), said))

    for pd in papers:
        parts: list = []
        ex, plant, n = pd.ex, pd.plant, pd.ex.number
        tag = f"ex{n}"
        say(f"example {n}: open loop")
        v_open = verify(plant, None, **opts).to_dict()
        e_open = Entry(f"{tag}/open-loop", "open-loop", 0, None, v_open)
        e_open.file = write_json(f"example-{n}-open-loop.json",
                                 _envelope(plant, pd.plant_path, verification=v_open))
        entries: dict[str, list[Entry]] = {"table": [], "paper": []}
        for nc in ORDERS:
            say(f"example {n}: table {ex.table}, n_c = {nc}: verify")
            ctrl = pd.controllers[nc]
            v = verify(plant, ctrl, **opts).to_dict()
            e = Entry(f"{tag}/table/nc{nc}", "table", nc, ctrl, v)
            e.file = write_json(f"example-{n}-table-nc{nc}.json",
                                _envelope(plant, pd.plant_path, controller=ctrl.to_dict(),
                                          controller_file=str(pd.controller_paths[nc]),
                                          verification=v))
            entries["table"].append(e)
        figures_of("table", entries["table"])
        runs = [("paper", "paper")] + ([("best", best)] if best is not None else [])
        for source, method in runs:
            entries[source] = []
            for nc in ORDERS:
                say(f"example {n}: design --method {method} --order {nc}")
                e = Entry(f"{tag}/{source}/nc{nc}", source, nc)
                try:
                    r = design(plant, nc, method=method, **opts)
                except Exception as exc:  # a failing method is reported, not fatal to the run
                    e.error = (f"{type(exc).__name__}: {exc}".splitlines() or ["error"])[0]
                    e.design = {"method": method, "order": nc, "status": "error",
                                "error": e.error}
                    e.file = write_json(f"example-{n}-{source}-nc{nc}.json",
                                        _envelope(plant, pd.plant_path, design=e.design))
                else:
                    d = r.to_dict()
                    e.controller, e.design, e.verification = (
                        r.controller, d["design"], d["verification"])
                    e.file = write_json(f"example-{n}-{source}-nc{nc}.json",
                                        _envelope(plant, pd.plant_path, **d))
                entries[source].append(e)
            figures_of(source, entries[source])
        if worker is None:
            with plotting.detached_figures():  # saved, then dropped: pyplot never holds them
                parts = [_figures(plotting, ex, plant, entries, out, figure_samples, steps,
                                  dpi, samples, seed, vertex_limit, best, say)]
        all_entries[e_open.key] = e_open
        for es in entries.values():
            for e in es:
                all_entries[e.key] = e
        pending.append((pd, e_open, entries, parts))
    for pd, e_open, entries, parts in pending:  # the figures, in the order drawn
        figures = [f for part in parts for f in (part if isinstance(part, list)
                                                  else part.result()[0])]
        files += [f.path for f in figures]
        examples_json.append({
            "number": pd.ex.number,
            "theorem": pd.ex.theorem,
            "plant": _plant_json(pd.plant, pd.plant_path),
            "open_loop": {"verification": e_open.verification, "file": e_open.file},
            **{source: [e.to_json() for e in es] for source, es in entries.items()},
            "figures": [{"file": f.path, "caption": f.caption, "alt": f.alt} for f in figures],
            "errata": list(pd.ex.errata),
        })

    seconds_compute = time.perf_counter() - t0
    results = {
        "folmi_version": __version__,
        "paper": PAPER,
        "settings": {"samples": samples, "seed": seed, "solver": solver,
                     "vertex_limit": vertex_limit, "figure_samples": figure_samples,
                     "steps": steps, "dpi": dpi, "best_method": best,
                     "examples": [ex.number for ex in chosen],
                     "examples_dir": str(exdir)},
        "python": platform.python_version(),
        "verdicts": {k: e.verdict for k, e in all_entries.items()},
        "examples": examples_json,
        "seconds": round(seconds_compute, 3),
    }
    title = "Section 4 of the paper, reproduced by folmi"
    write_json_atomic(out / "results.json", results)
    files.append("results.json")
    blocks = _report_blocks(results, papers, all_entries, best)
    write_text_atomic(out / "report.md", render_markdown(blocks))
    files.append("report.md")
    write_text_atomic(out / "report.html", render_html(blocks, out, title))
    files.append("report.html")
    say(f"done in {time.perf_counter() - t0:.1f} s")
    return ReproduceResult(out, results, files, time.perf_counter() - t0)


def _figures(plotting: ModuleType, ex: PaperExample, plant: IntervalPlant,
             entries: dict[str, list[Entry]], out: Path, figure_samples: int, steps: int,
             dpi: float, samples: int, seed: int, vertex_limit: int, best: str | None,
             say: Callable[[str], None]) -> list[Figure]:
    """Figures 1-4 equivalents for each controller source, written to ``out/figures``."""
    made = []
    n = ex.number
    for source, es in entries.items():
        by_order = {e.order: e for e in es if e.controller is not None}
        who = {"table": f"Table {ex.table}'s", "paper": "folmi's paper-method",
               "best": f"folmi's {best}-method"}[source]
        name = source_name(source, best)
        if ex.eigen_order in by_order:
            e = by_order[ex.eigen_order]
            say(f"example {n}: figure {ex.eigen_figure} ({source})")
            rel = f"figures/figure-{ex.eigen_figure}-example-{n}-eigenvalues-{source}.png"
            ax = plotting.new_axes((8.0, 6.4))
            res = plotting.plot_eigenvalues(plant, e.controller, ax=ax, samples=figure_samples,
                                            seed=seed, vertex_limit=vertex_limit,
                                            controller_label=f"{who} $n_c$ = {e.order}")
            ax.set_title(f"Example {n}, α = {plant.alpha:g}: {who} $n_c$ = {e.order} "
                         f"({e.verdict})", fontsize="medium")
            plotting.save_figure(ax.figure, out / rel, dpi=dpi)
            bad = 0 if res.unstable is None else len(res.unstable.get_offsets())
            ringed = f", {bad} closed-loop eigenvalues inside it ringed" if bad else ""
            made.append(Figure(
                rel,
                f"Figure {ex.eigen_figure} equivalent, {name}: eigenvalues of the open-loop "
                f"family (vermillion ×) and of the closed loop with n_c = {e.order} (blue "
                f"dots), {res.members} members (nominal, {res.vertices} vertices, "
                f"{res.samples} random); boundary |arg λ| = απ/2 dashed, unstable sector "
                f"shaded{ringed}. Verdict: {e.verdict}.",
                f"Figure {ex.eigen_figure} equivalent for {plant.name}: eigenvalues, {name}"))
        ctrls = [by_order[k] for k in ex.response_orders if k in by_order]
        if not ctrls:
            continue
        for member in ("nominal", "worst"):
            say(f"example {n}: figure {ex.response_figure} ({source}, {member})")
            rel = (f"figures/figure-{ex.response_figure}-example-{n}-response-{source}"
                   f"-{member}.png")
            res = plotting.plot_response(plant, [e.controller for e in ctrls],  # y and u
                                         member=member, t_final=ex.t_final, steps=steps,
                                         samples=samples, seed=seed)
            where = ("nominal plant (A0, B0)" if member == "nominal"
                     else "worst member found by verification")
            res.ax.figure.suptitle(f"Example {n}: {who} controllers, {where}",
                                   fontsize="medium")
            plotting.save_figure(res.ax.figure, out / rel, dpi=dpi)
            orders = ", ".join(str(e.order) for e in ctrls)
            detail = "; ".join(f"n_c = {e.order}: {m}"
                               for e, m in zip(ctrls, res.members, strict=True))
            made.append(Figure(
                rel,
                f"Figure {ex.response_figure} equivalent, {name}: closed-loop outputs y and "
                f"inputs u from x(0) = (1, …, 1), controller state 0, for n_c = {orders}; "
                f"{detail}. Method: {res.responses[0].method}.",
                f"Figure {ex.response_figure} equivalent for {plant.name}: responses, {name}, "
                f"{member} member"))
    return made


# ------------------------------------------------------------------------------ the text


def _report_blocks(results: dict, papers: list[_Paper], entries: dict[str, Entry],
                   best: str | None) -> list[Block]:
    s = results["settings"]
    b: list[Block] = [
        Heading(1, "Section 4 of the paper, reproduced by folmi"),
        P(f"Paper: {PAPER}. Generated by ", code("folmi reproduce"),
          f" (folmi {results['folmi_version']}, Python {results['python']}) in "
          f"{results['seconds']:.1f} s. Every number below was computed in this run; the only "
          "inputs are the paper's plants and published controllers, read from the example "
          "files in ", code(s["examples_dir"]), "."),
        P("Verification: Matignon margin μ = min |arg λ| − απ/2 (radians, μ > 0 is stable) "
          f"at the nominal member, all vertices of the box (up to {s['vertex_limit']}) and "
          f"{s['samples']} uniform random members (seed {s['seed']}); ", strong("certified"),
          " is a proof re-checked with every rounding error bounded: a common Lyapunov "
          "matrix at every vertex (vertex LMI), the norm-bound LMI when the vertices are too "
          "many, one Lyapunov matrix per sub-box of a partition (partition LMI), or zero "
          "exclusion (value sets: no eigenvalue crosses the stability boundary on any "
          "sub-box, and one member is proved stable exactly); ", strong("violated"),
          " means a member of the box was proved unstable in exact arithmetic (a "
          "counterexample), ", strong("inconclusive"), f" neither. Solver: {s['solver']}."),
        Heading(2, "Summary"),
    ]
    srcs = ["table", "paper"] + (["best"] if best is not None else [])
    header = ["example", "n_c"] + [source_name(x, best) for x in srcs]
    rows = []
    for pd in papers:
        n = pd.ex.number
        for nc in ORDERS:
            row = [Cell(str(n), "number"), Cell(str(nc), "number")]
            for src in srcs:
                key = f"ex{n}/{src}/nc{nc}"
                row.append(Cell(entries[key].verdict, "verdict", key))
            rows.append(row)
    b.append(Table(header, rows))
    opened = []
    for pd in papers:
        v = entries[f"ex{pd.ex.number}/open-loop"].verification
        opened += [f"Example {pd.ex.number}: ", strong(v["verdict"]),
                   f" (worst μ = {_num(v['worst_margin'])} rad); "]
    opened[-1] = opened[-1].rstrip("; ") + "."
    b.append(P("Open loop: ", *opened))
    for pd, ej in zip(papers, results["examples"], strict=True):
        b += _example_blocks(pd, ej, entries, best)
    b.append(Heading(2, "Files"))
    b.append(Bullets([
        spans(link("results.json", "results.json"), ": everything above in one file (settings, "
              "verdicts, designs, verifications, figure list)."),
        spans(link("json/", "json/"), ": ", code("example-E-open-loop.json"), ", ",
              code("example-E-table-ncK.json"), ", ", code("example-E-paper-ncK.json"),
              *([", ", code("example-E-best-ncK.json")] if best is not None else []),
              ": one result per design or verification, in the format of ",
              code("folmi design --json"), " and ", code("folmi verify --json"), "."),
        spans(link("figures/", "figures/"), ": the figures as PNG files, also embedded in ",
              code("report.html"), " (click a figure there for its full-size file)."),
    ]))
    return b


def _method(d: dict) -> str:
    """'' for the paper method, else ' (method)' or ' (method: selected method)'."""
    method, chosen = d.get("method"), d.get("selected_method")
    if method == "paper" and not chosen:
        return ""
    return f" ({method}: {chosen})" if chosen and chosen != method else f" ({method})"


def _attempts(d: dict) -> str:
    return "; ".join(f"{a.get('method')}: {a.get('verdict') or a.get('status')}"
                     for a in d.get("attempts") or [])


def _controller_table(es: list[Entry], printed: Sequence[str] | None = None) -> Table:
    """The controllers, one row per order, each matrix on one line."""
    header = ["n_c", "controller (A_C, B_C, C_C, D_C)"] + (["D_C as printed"] if printed else [])
    rows = []
    for e in es:
        c = e.controller.to_dict() if e.controller is not None else None
        if c is None:
            cell = Cell("–")
        else:
            names = ("A_C", "B_C", "C_C", "D_C") if e.order else ("D_C",)
            parts = tuple((k, _matrix(c[k])) for k in names)
            cell = Cell(", ".join(f"{k} = {m}" for k, m in parts), "matrices", parts=parts)
        row = [Cell(str(e.order), "number"), cell]
        if printed:
            row.append(Cell(printed[e.order], "number"))
        rows.append(row)
    return Table(header, rows)


def _verdict_table(es: list[Entry], design: bool) -> Table:
    """Verdict, margins and certificate per order (and the LMI facts for designs)."""
    with_attempts = design and any((e.design or {}).get("attempts") for e in es)
    header = ["n_c"]
    if design:
        header += ["LMI", "lmi_residual", "recovery_residual"]
    header += ["verdict", "nominal μ", "worst μ", "worst member", "certificate"]
    if with_attempts:
        header.append("attempts")
    if design:
        header.append("seconds")
    rows = []
    for e in es:
        row = [Cell(str(e.order), "number")]
        d = e.design or {}
        if design:
            row += [Cell(str(d.get("status", "–")) + _method(d)),
                    Cell(_num(d.get("lmi_residual"), ".3e"), "number"),
                    Cell(_num(d.get("recovery_residual"), ".3g"), "number")]
        v = e.verification
        row += [Cell(e.verdict, "verdict", e.key),
                Cell(_num(v["nominal_margin"]) if v else "–", "number"),
                Cell(_num(v["worst_margin"]) if v else "–", "number"),
                Cell(v["worst_member"] if v else (e.error or "–")),
                Cell(_certificate(v))]
        if with_attempts:
            row.append(Cell(_attempts(d) or "–"))
        if design:
            row.append(Cell(_num(d.get("seconds"), ".2f"), "number"))
        rows.append(row)
    return Table(header, rows)


def _example_blocks(pd: _Paper, ej: dict, entries: dict[str, Entry], best: str | None
                    ) -> list[Block]:
    ex, n = pd.ex, pd.ex.number
    p = ej["plant"]
    vo = entries[f"ex{n}/open-loop"].verification
    k = p["uncertain_entries"]
    C = np.asarray(pd.plant.C, dtype=float)
    table = [entries[f"ex{n}/table/nc{nc}"] for nc in ORDERS]
    paper = [entries[f"ex{n}/paper/nc{nc}"] for nc in ORDERS]
    b: list[Block] = [
        Heading(2, f"Example {n}: α = {p['alpha']:g} (Theorem {ex.theorem}, eq. {ex.equation})"),
        P("Plant ", code(pd.plant_path.name), f" (“{p['name']}”): n = {p['n']} states, "
          f"l = {p['l']} input(s), m = {p['m']} output(s), C = ", code(_matrix(C, "g")),
          f"; {k} uncertain entries, 2^{k} = {2**k} vertices. Open loop: ",
          strong(vo["verdict"]), f", nominal μ = {_num(vo['nominal_margin'])}, "
          f"worst μ = {_num(vo['worst_margin'])} rad ({vo['worst_member']}); the paper states "
          "that the open loop is unstable: folmi "
          f"{'agrees' if vo['verdict'] == 'violated' else 'does not find an unstable member'}."),
        Heading(3, f"Table {ex.table} as printed, with folmi's verdict"),
    ]
    b += [P(note) for note in ex.notes]
    differ = []
    for e in table:
        D = np.asarray(e.controller.to_dict()["D_C"], dtype=float)
        if D.shape != (1, 1) or float(D[0, 0]) != _printed_value(ex.printed_D_C[e.order]):
            differ.append(e.order)
    b.append(P("Controllers read from ", code(ex.controller_file(0)), " … ",
               code(ex.controller_file(3)), "; the last column is D_C as the paper prints it."
               + ("" if not differ else
                  " The files' D_C differs from the printed value for n_c = "
                  f"{', '.join(map(str, differ))}: the run used the files.")))
    b.append(_controller_table(table, ex.printed_D_C))
    b.append(_verdict_table(table, design=False))
    bad = [e for e in table if e.verdict != "certified"]
    b.append(P(
        f"All {len(table)} published controllers are certified on the whole box."
        if not bad else
        f"Published controllers not certified: n_c = {', '.join(str(e.order) for e in bad)} "
        f"({', '.join(e.verdict for e in bad)})."
        + (" The JSON files hold each counterexample (the member, its eigenvalues and margin)."
           if any(e.verdict == "violated" for e in bad) else "")))
    b.append(Heading(3, f"folmi's paper-method designs (Theorem {ex.theorem}, typos fixed)"))
    b.append(_controller_table(paper))
    b.append(_verdict_table(paper, design=True))
    rec = ", ".join(_num((e.design or {}).get("recovery_residual"), ".3g") for e in paper)
    b.append(P(f"recovery_residual for n_c = 0..3: {rec} (0 would mean the recovered "
               "controller is the one the LMI certified; see the errata below)."))
    b.append(Heading(3, "folmi's best designs" + (f" (method {best})" if best else "")))
    if best is None:
        b.append(P("Skipped in this run (", code("--best-method none"), ")."))
    else:
        bests = [entries[f"ex{n}/best/nc{nc}"] for nc in ORDERS]
        b.append(P("Method ", code(best), ". For ", code("auto"), ", the methods are tried "
                   "from the cheapest to the most expensive and the first certified controller "
                   "is returned; otherwise the best attempt, with its honest verdict. Every "
                   "attempt is listed."))
        b.append(_controller_table(bests))
        b.append(_verdict_table(bests, design=True))
    figs = [Figure(f["file"], f["caption"], f["alt"]) for f in ej["figures"]]
    b.append(Heading(3, f"Figures {ex.eigen_figure} and {ex.response_figure}, equivalents"))
    b.append(P(f"The paper's Figure {ex.eigen_figure} shows the eigenvalues with its "
               f"n_c = {ex.eigen_order} controller; Figure {ex.response_figure} the states with "
               f"n_c = {', '.join(map(str, ex.response_orders))}. Below: the same with the "
               "published controllers, then with folmi's. Click a figure for its full-size "
               "image."))
    b.append(Figures([f for f in figs if f"figure-{ex.eigen_figure}-" in f.path]))
    b.append(Figures([f for f in figs if f"figure-{ex.response_figure}-" in f.path]))
    b.append(Heading(3, "Errata that affected this computation"))
    eq = 24 if ex.theorem == 1 else 34
    flaw = (f"The paper's LMI never contains C, so the recovery (eq. {eq}) with C⁺ is exact "
            f"only when C has full column rank; here C is {p['m']} × {p['n']} of rank "
            f"{np.linalg.matrix_rank(C)}, and the run measured recovery_residual = {rec} for "
            "n_c = 0..3. This is why every controller, the paper's included, is verified on "
            "the interval family.")
    b.append(Bullets([spans(x) for x in ex.errata] + [spans(flaw)]))
    return b
