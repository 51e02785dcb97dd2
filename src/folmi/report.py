"""``folmi reproduce``: the paper's numerical section (Section 4) regenerated and checked.

For both examples: the paper's table with folmi's verdict on each published controller,
folmi's own ``paper``-method designs for n_c = 0..3, folmi's best certified designs (method
``auto``, when the certified-synthesis methods are registered), the equivalents of Figures
1-4, and the errata that affected the computation.  Everything is computed in the run;
nothing is read from an earlier one.  Output: ``report.md``, ``report.html`` (self-contained,
figures embedded), ``figures/*.png``, ``json/*.json`` and ``results.json`` (all of it).
"""

from __future__ import annotations

import base64
import html
import platform
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .io import controller_from_dict, plant_from_dict, write_json_atomic, write_text_atomic
from .models import Controller, IntervalPlant
from .stability import DEFAULT_SAMPLES, DEFAULT_VERTEX_LIMIT, Verification, verify

__all__ = ["PAPER", "PaperExample", "EXAMPLES", "ReproduceResult", "reproduce", "best_method"]

PAPER = ("Badri & Sojoodi, \"Robust Stabilization of Fractional-order Interval Systems via "
         "Dynamic Output Feedback: An LMI Approach\"")


@dataclass(frozen=True)
class PaperExample:
    """One example of the paper's Section 4: the plant and the table, as printed."""

    number: int
    theorem: int
    equation: int
    plant: dict  # plant-file structure (interface.md)
    published: dict[int, dict]  # n_c -> controller-file structure, values as printed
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

    def load_plant(self) -> IntervalPlant:
        return plant_from_dict(self.plant, f"paper example {self.number}")

    def published_controller(self, order: int, plant: IntervalPlant) -> Controller:
        return controller_from_dict(self.published[order], f"paper table {self.table}", plant)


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
        number=1, theorem=1, equation=41,
        plant={
            "name": "Example 1 of the paper (eq. 41)", "alpha": 0.75, "C": [[1.0, 0.0, 1.0]],
            "A": {"lower": [[2.0, -8.0, 1.0], [9.0, 6.0, 1.0], [1.0, 2.0, -1.0]],
                  "upper": [[2.5, -7.0, 1.5], [9.5, 6.5, 1.5], [1.5, 2.5, -0.5]]},
            "B": {"lower": [[1.0], [-1.0], [0.0]], "upper": [[1.5], [-0.6], [0.0]]},
        },
        published={
            0: {"order": 0, "D_C": [[-24.86]]},
            1: {"order": 1, "A_C": [[-5.55]], "B_C": [[-0.43]], "C_C": [[-1.25]],
                "D_C": [[-26.55]]},
            2: {"order": 2, "A_C": [[-3.80, -0.00], [-0.35, -3.73]], "B_C": [[0.32], [0.31]],
                "C_C": [[-1.05, -1.08]], "D_C": [[-25.22]]},
            3: {"order": 3,
                "A_C": [[-3.46, 0.00, 0.00], [-0.45, -3.50, 0.00], [-0.38, -0.45, -3.48]],
                "B_C": [[0.17], [0.25], [0.24]], "C_C": [[-1.13, -1.30, -1.23]],
                "D_C": [[-26.44]]},
        },
        eigen_figure=1, eigen_order=2, response_figure=2, response_orders=(0, 1),
        t_final=5.0, errata=_THEOREM_1_ERRATA,
    ),
    PaperExample(
        number=2, theorem=2, equation=42,
        plant={
            "name": "Example 2 of the paper (eq. 42)", "alpha": 1.2, "C": [[1.0, 0.0, -1.0]],
            "A": {"lower": [[-1.1, -1.5, 3.0], [0.8, -2.6, 0.7], [-1.4, -4.0, -1.2]],
                  "upper": [[-0.9, -1.0, 4.0], [1.2, -2.0, 1.3], [-1.0, -3.0, -0.8]]},
            "B": {"lower": [[1.0], [1.9], [0.9]], "upper": [[1.1], [2.0], [1.0]]},
        },
        published={
            0: {"order": 0, "D_C": [[-3.74]]},
            1: {"order": 1, "A_C": [[-0.1453]], "B_C": [[-0.0016]], "C_C": [[-0.1198e-3]],
                "D_C": [[-1.41]]},
            2: {"order": 2, "A_C": [[-0.1389, -0.0005], [-0.0005, -0.1389]],
                "B_C": [[0.0032], [0.0042]], "C_C": [[-0.23e-3, -0.24e-3]], "D_C": [[-1.429]]},
            3: {"order": 3,
                "A_C": [[-0.1334, -0.0004, -0.0006], [-0.0006, -0.1332, -0.0006],
                        [-0.0005, -0.0003, -0.1333]],
                "B_C": [[0.0060], [0.0038], [0.0060]],
                "C_C": [[-0.4079e-3, -0.2881e-3, -0.3544e-3]], "D_C": [[-1.4236]]},
        },
        eigen_figure=3, eigen_order=3, response_figure=4, response_orders=(0, 1, 3),
        t_final=10.0, errata=_THEOREM_2_ERRATA,
        notes=("Table 2 prints C_C with a common factor × 10⁻³; the values are read with it.",),
    ),
)

ORDERS = (0, 1, 2, 3)
SOURCES = {
    "table": "the paper's table (as printed)",
    "paper": "folmi, method paper",
    "best": "folmi, best found (method {best})",
}


def source_name(source: str, best: str | None = "auto") -> str:
    """Column header / caption name of a controller source."""
    return SOURCES[source].format(best=best)


def best_method() -> str | None:
    """'auto' if the certified-synthesis methods are registered in folmi.synthesis, else None."""
    from .synthesis import METHODS

    return "auto" if "auto" in METHODS else None


# ------------------------------------------------------------------------------ results


def _plant_json(plant: IntervalPlant) -> dict:
    return {"name": plant.name, "alpha": plant.alpha, "n": plant.n, "l": plant.l,
            "m": plant.m, "uncertain_entries": plant.uncertain_entries}


def _envelope(plant: IntervalPlant, **parts) -> dict:
    from . import __version__

    out = {"folmi_version": __version__, "plant": _plant_json(plant)}
    out.update(parts)
    return out


@dataclass
class Entry:
    """One controller of one example: where it came from, its verification, its JSON file."""

    key: str  # e.g. "ex1/table/nc2"
    source: str  # table | paper | best
    order: int
    controller: Controller | None
    verification: Verification | None
    design: dict | None = None  # the "design" object of a DesignResult
    file: str = ""
    error: str = ""

    @property
    def verdict(self) -> str:
        if self.error:
            return "error"
        if self.verification is None:
            return "no controller"
        return self.verification.verdict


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


def _matrix(M: np.ndarray, spec: str = ".4g") -> str:
    M = np.atleast_2d(np.asarray(M, dtype=float))
    if M.size == 0:
        return "–"
    if M.shape == (1, 1):
        return format(float(M[0, 0]), spec)
    return "[" + "; ".join(" ".join(format(float(x), spec) for x in row) for row in M) + "]"


def _printed(value) -> str:
    """A matrix from the paper's table in its printed digits (via the shortest repr)."""
    if value is None:
        return "–"
    M = np.atleast_2d(np.asarray(value, dtype=float))
    return _matrix(M, ".6g")


def _certificate(v: Verification | None) -> str:
    if v is None:
        return "–"
    c = v.certificate
    if c.kind == "none":
        return "none"
    state = "holds" if c.holds else "fails"
    return f"{c.kind} {state} (max eig {_num(c.max_eig, '.2e')})"


def _member(v: Verification | None) -> str:
    if v is None:
        return "–"
    return f"{_num(v.worst_margin)} ({v.worst_kind})"


# -------------------------------------------------------------------------------- blocks


@dataclass
class Heading:
    level: int
    text: str


@dataclass
class Para:
    text: str


@dataclass
class Bullets:
    items: list[str]


@dataclass
class Table:
    header: list[str]
    rows: list[list[str]]
    keys: list[list[str | None]] | None = None  # per cell: the key of a verdict cell, or None


@dataclass
class Figures:
    items: list[tuple[str, str]]  # (path relative to outdir, caption)


Block = Heading | Para | Bullets | Table | Figures


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def render_markdown(blocks: list[Block]) -> str:
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out += ["#" * b.level + " " + b.text, ""]
        elif isinstance(b, Para):
            out += [b.text, ""]
        elif isinstance(b, Bullets):
            out += [f"- {item}" for item in b.items] + [""]
        elif isinstance(b, Table):
            def row(cells):
                return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"
            out.append(row(b.header))
            out.append("|" + "|".join("---" for _ in b.header) + "|")
            out += [row(r) for r in b.rows] + [""]
        elif isinstance(b, Figures):
            for path, caption in b.items:
                out += [f"![{Path(path).stem}]({path})", "", f"*{caption}*", ""]
    return "\n".join(out).rstrip() + "\n"


def _inline_html(text: str) -> str:
    s = html.escape(text, quote=False)
    s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
    s = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", s)
    s = re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", r'<a href="\2">\1</a>', s)
    return s


_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; max-width: 1200px;
       margin: 2em auto; padding: 0 1em; line-height: 1.45; color: #222; }
h1, h2, h3 { line-height: 1.2; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; }
table { border-collapse: collapse; margin: 1em 0; font-size: .9em; }
th, td { border: 1px solid #ccc; padding: .3em .55em; text-align: left; vertical-align: top; }
th { background: #f3f3f3; } code { font-size: .95em; }
td.verdict-certified { background: #dff3e4; } td.verdict-violated { background: #f9dcdc; }
td.verdict-inconclusive { background: #fbf0d0; }
.figures { display: flex; flex-wrap: wrap; gap: 1em; }
figure { margin: 0; flex: 1 1 360px; max-width: 560px; }
figure img { width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: .85em; color: #444; }
"""


def render_html(blocks: list[Block], outdir: Path, title: str) -> str:
    """A self-contained HTML page: CSS inline, PNG figures embedded as base64."""
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           f"<title>{html.escape(title)}</title>", f"<style>{_CSS}</style>", "</head>", "<body>"]
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f'<h{b.level} id="{_slug(b.text)}">{_inline_html(b.text)}</h{b.level}>')
        elif isinstance(b, Para):
            out.append(f"<p>{_inline_html(b.text)}</p>")
        elif isinstance(b, Bullets):
            out.append("<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, Table):
            out.append("<table>")
            out.append("<thead><tr>" + "".join(f"<th>{_inline_html(h)}</th>" for h in b.header)
                       + "</tr></thead><tbody>")
            for i, r in enumerate(b.rows):
                cells = []
                for j, c in enumerate(r):
                    key = b.keys[i][j] if b.keys else None
                    if key:
                        cells.append(f'<td class="verdict verdict-{_slug(c)}" '
                                     f'data-key="{html.escape(key)}">{_inline_html(c)}</td>')
                    else:
                        cells.append(f"<td>{_inline_html(c)}</td>")
                out.append("<tr>" + "".join(cells) + "</tr>")
            out.append("</tbody></table>")
        elif isinstance(b, Figures):
            out.append('<div class="figures">')
            for path, caption in b.items:
                data = base64.b64encode((outdir / path).read_bytes()).decode("ascii")
                out.append(f'<figure><img alt="{html.escape(caption)}" '
                           f'src="data:image/png;base64,{data}">'
                           f"<figcaption>{_inline_html(caption)}</figcaption></figure>")
            out.append("</div>")
    out += ["</body>", "</html>"]
    return "\n".join(out) + "\n"


# ------------------------------------------------------------------------------ the run


def reproduce(
    outdir: str | Path,
    *,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    solver: str = "CLARABEL",
    vertex_limit: int = DEFAULT_VERTEX_LIMIT,
    figure_samples: int = 200,
    steps: int = 1000,
    dpi: float = 110,
    best: str | None = "auto",
    examples: Sequence[int] | None = None,
    progress: Callable[[str], None] | None = None,
) -> ReproduceResult:
    """Regenerate Section 4 of the paper into ``outdir`` (created if missing).

    ``samples``/``seed``/``vertex_limit``/``solver`` go to every :func:`folmi.verify` and
    :func:`folmi.design`; ``figure_samples`` random members (besides all vertices) appear in
    the eigenvalue figures; ``steps`` time steps in the responses.  ``best`` is the method
    of the "best certified" section ("auto"; None skips it); if it is not registered in
    ``folmi.synthesis.METHODS`` the section says it is pending.  ``examples`` selects
    examples by number (default: both).
    """
    from matplotlib.figure import Figure  # noqa: F401  (fail early if matplotlib is missing)

    from . import __version__
    from .synthesis import METHODS, design

    t0 = time.perf_counter()
    say = progress or (lambda msg: None)
    known = [ex.number for ex in EXAMPLES]
    wanted = known if examples is None else sorted(set(examples))
    if not wanted or any(n not in known for n in wanted):
        raise ValueError(f"examples must be among {known}, got {list(examples or [])}")
    chosen = [ex for ex in EXAMPLES if ex.number in wanted]
    out = Path(outdir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    (out / "json").mkdir(parents=True, exist_ok=True)
    files: list[str] = []
    best_available = best is not None and best in METHODS
    opts = dict(samples=samples, seed=seed, vertex_limit=vertex_limit, solver=solver)

    def write_json(name: str, obj: dict) -> str:
        rel = f"json/{name}"
        write_json_atomic(out / rel, obj)
        files.append(rel)
        return rel

    examples_json, all_entries = [], {}
    for ex in chosen:
        plant = ex.load_plant()
        tag = f"ex{ex.number}"
        say(f"example {ex.number}: open loop")
        v_open = verify(plant, None, **opts)
        open_file = write_json(f"example-{ex.number}-open-loop.json",
                               _envelope(plant, verification=v_open.to_dict()))
        entries: dict[str, list[Entry]] = {"table": [], "paper": [], "best": []}
        for nc in ORDERS:
            say(f"example {ex.number}: table {ex.table}, n_c = {nc}: verify")
            ctrl = ex.published_controller(nc, plant)
            v = verify(plant, ctrl, **opts)
            e = Entry(f"{tag}/table/nc{nc}", "table", nc, ctrl, v)
            e.file = write_json(f"example-{ex.number}-table-nc{nc}.json",
                                _envelope(plant, controller=ctrl.to_dict(),
                                          verification=v.to_dict()))
            entries["table"].append(e)
        runs = [("paper", "paper")] + ([("best", best)] if best_available else [])
        for source, method in runs:
            for nc in ORDERS:
                say(f"example {ex.number}: design --method {method} --order {nc}")
                e = Entry(f"{tag}/{source}/nc{nc}", source, nc, None, None)
                try:
                    r = design(plant, nc, method=method, **opts)
                except Exception as exc:  # reported in the report, not hidden
                    e.error = f"{type(exc).__name__}: {exc}".splitlines()[0]
                    e.design = {"method": method, "order": nc, "status": "error",
                                "error": e.error}
                    e.file = write_json(f"example-{ex.number}-{source}-nc{nc}.json",
                                        _envelope(plant, design=e.design))
                else:
                    e.controller, e.verification = r.controller, r.verification
                    e.design = r.design_dict()
                    e.file = write_json(f"example-{ex.number}-{source}-nc{nc}.json",
                                        _envelope(plant, **r.to_dict()))
                entries[source].append(e)
        figures = _figures(ex, plant, entries, out, figure_samples, steps, dpi, samples, seed,
                           vertex_limit, best, say)
        files += [f for f, _ in figures]
        for es in entries.values():
            for e in es:
                all_entries[e.key] = e
        examples_json.append({
            "number": ex.number,
            "theorem": ex.theorem,
            "plant": _plant_json(plant),
            "open_loop": {"verification": v_open.to_dict(), "file": open_file},
            **{source: [_entry_json(e) for e in es] for source, es in entries.items()},
            "figures": [{"file": f, "caption": c} for f, c in figures],
            "errata": list(ex.errata),
        })
        all_entries[f"{tag}/open-loop"] = Entry(f"{tag}/open-loop", "open-loop", 0, None, v_open)

    seconds_compute = time.perf_counter() - t0
    results = {
        "folmi_version": __version__,
        "paper": PAPER,
        "settings": {"samples": samples, "seed": seed, "solver": solver,
                     "vertex_limit": vertex_limit, "figure_samples": figure_samples,
                     "steps": steps, "best_method": best, "examples": wanted,
                     "best_available": best_available,
                     "methods_registered": sorted(METHODS)},
        "python": platform.python_version(),
        "verdicts": {k: e.verdict for k, e in all_entries.items()},
        "examples": examples_json,
        "seconds": round(seconds_compute, 3),
    }
    blocks = _report_blocks(results, chosen, all_entries, best, best_available,
                            sorted(METHODS))
    write_json_atomic(out / "results.json", results)
    files.append("results.json")
    write_text_atomic(out / "report.md", render_markdown(blocks))
    files.append("report.md")
    write_text_atomic(out / "report.html", render_html(blocks, out, "folmi: " + PAPER))
    files.append("report.html")
    say(f"done in {time.perf_counter() - t0:.1f} s")
    return ReproduceResult(out, results, files, time.perf_counter() - t0)


def _entry_json(e: Entry) -> dict:
    return {
        "key": e.key, "order": e.order, "verdict": e.verdict, "file": e.file,
        "design": e.design,
        "controller": e.controller.to_dict() if e.controller else None,
        "verification": e.verification.to_dict() if e.verification else None,
        **({"error": e.error} if e.error else {}),
    }


def _figures(ex, plant, entries, out, figure_samples, steps, dpi, samples, seed, vertex_limit,
             best, say):
    """Figures 1-4 equivalents for each controller source: (relative path, caption) list."""
    from .plotting import new_axes, plot_eigenvalues, plot_response, save_figure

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
            res = plot_eigenvalues(plant, e.controller, samples=figure_samples, seed=seed,
                                   vertex_limit=vertex_limit,
                                   controller_label=f"{who} $n_c$ = {e.order}")
            res.ax.set_title(f"Example {n}, α = {plant.alpha:g}: {who} $n_c$ = {e.order} "
                             f"({e.verdict})", fontsize="medium")
            save_figure(res.ax.figure, out / rel, dpi=dpi)
            bad = 0 if res.unstable is None else len(res.unstable.get_offsets())
            ringed = f", {bad} closed-loop eigenvalues inside it ringed" if bad else ""
            made.append((rel, f"Figure {ex.eigen_figure} equivalent, {name}: "
                              f"eigenvalues of the open-loop family (vermillion ×) and of the "
                              f"closed loop with n_c = {e.order} (blue dots), "
                              f"{res.members} members (nominal, {res.vertices} vertices, "
                              f"{res.samples} random); boundary |arg λ| = απ/2 dashed, unstable "
                              f"sector shaded{ringed}. Verdict: {e.verdict}."))
        ctrls = [by_order[k] for k in ex.response_orders if k in by_order]
        if not ctrls:
            continue
        for member in ("nominal", "worst"):
            say(f"example {n}: figure {ex.response_figure} ({source}, {member})")
            rel = (f"figures/figure-{ex.response_figure}-example-{n}-response-{source}"
                   f"-{member}.png")
            ax = new_axes((7.0, 5.0))
            res = plot_response(plant, [e.controller for e in ctrls], ax=ax, member=member,
                                t_final=ex.t_final, steps=steps, samples=samples, seed=seed)
            where = "nominal plant (A0, B0)" if member == "nominal" else \
                "worst member found by verification"
            ax.set_title(f"Example {n}: {who} controllers, {where}", fontsize="medium")
            save_figure(ax.figure, out / rel, dpi=dpi)
            orders = ", ".join(str(e.order) for e in ctrls)
            detail = "; ".join(f"n_c = {e.order}: {m}" for e, m in zip(ctrls, res.members,
                                                                          strict=True))
            made.append((rel, f"Figure {ex.response_figure} equivalent, {name}: "
                              f"closed-loop states x1..x{plant.n} from x(0) = (1, …, 1), "
                              f"controller state 0, for n_c = {orders}; {detail}. Method: "
                              f"{res.responses[0].method}."))
    return made


# ------------------------------------------------------------------------------ the text


def _report_blocks(results, chosen, entries, best, best_available, methods) -> list[Block]:
    s = results["settings"]
    b: list[Block] = [
        Heading(1, "Section 4 of the paper, reproduced by folmi"),
        Para(f"Paper: {PAPER}. Generated by `folmi reproduce` (folmi "
             f"{results['folmi_version']}, Python {results['python']}) in "
             f"{results['seconds']:.1f} s. Every number below was computed in this run; the "
             "only inputs are the paper's plant data and its tables, typed in as printed."),
        Para(f"Verification: Matignon margin μ = min |arg λ| − απ/2 (radians, μ > 0 is stable) "
             f"at the nominal member, all vertices of the box (up to {s['vertex_limit']}) and "
             f"{s['samples']} uniform random members (seed {s['seed']}); **certified** needs a "
             "common Lyapunov matrix at every vertex (vertex LMI, re-checked with numpy), "
             "**violated** means an unstable member was found (a counterexample), "
             f"**inconclusive** neither. Solver: {s['solver']}."),
        Heading(2, "Summary"),
    ]
    srcs = ["table", "paper"] + (["best"] if best is not None else [])
    header = ["example", "n_c"] + [source_name(x, best) for x in srcs]
    rows, keys = [], []
    for ex in results["examples"]:
        for nc in ORDERS:
            row, rkeys = [str(ex["number"]), str(nc)], [None, None]
            for src in srcs:
                key = f"ex{ex['number']}/{src}/nc{nc}"
                row.append(entries[key].verdict if key in entries else "pending")
                rkeys.append(key if key in entries else None)
            rows.append(row)
            keys.append(rkeys)
    b.append(Table(header, rows, keys))
    opened = []
    for ex in results["examples"]:
        e = entries["ex{}/open-loop".format(ex["number"])]
        opened.append(f"Example {ex['number']}: {e.verdict} "
                      f"(worst μ = {_num(e.verification.worst_margin)} rad)")
    b.append(Para("Open loop: " + "; ".join(opened) + "."))
    for ex_json, ex in zip(results["examples"], chosen, strict=True):
        b += _example_blocks(ex, ex_json, entries, best, best_available, methods)
    b.append(Heading(2, "Files"))
    b.append(Bullets([
        "`results.json`: everything above in one file (settings, verdicts, designs, "
        "verifications, figure list).",
        "`json/example-E-open-loop.json`, `json/example-E-table-ncK.json`, "
        "`json/example-E-paper-ncK.json`"
        + (", `json/example-E-best-ncK.json`" if best_available else "")
        + ": one result per design or verification, in the format of `folmi design --json` "
        "and `folmi verify --json`.",
        "`figures/*.png`: the figures, also embedded in `report.html`.",
    ]))
    return b


def _method(d: dict) -> str:
    """'' for the paper method, else ' (method)' or ' (auto: selected method)'."""
    method, chosen = d.get("method"), d.get("selected_method")
    if method in (None, "paper") and not chosen:
        return ""
    return f" ({method}: {chosen})" if chosen and chosen != method else f" ({method})"


def _attempts(d: dict) -> str:
    rows = d.get("attempts") or []
    return "; ".join(f"{a.get('method')}: {a.get('verdict') or a.get('status')}" for a in rows)


def _verdict_table(es: list[Entry], design: bool) -> Table:
    with_attempts = design and any((e.design or {}).get("attempts") for e in es)
    header = ["n_c"]
    if design:
        header += ["LMI", "lmi_residual", "recovery_residual"]
    header += ["A_C", "B_C", "C_C", "D_C", "verdict", "nominal μ", "worst μ (member)",
               "certificate"]
    if with_attempts:
        header.append("attempts")
    if design:
        header.append("seconds")
    rows, keys = [], []
    fmt = _matrix if design else _printed
    for e in es:
        row = [str(e.order)]
        d = e.design or {}
        if design:
            row += [str(d.get("status", "–")) + _method(d), _num(d.get("lmi_residual"), ".3e"),
                    _num(d.get("recovery_residual"), ".3g")]
        c = e.controller
        if c is None:
            row += ["–"] * 4
        else:
            row += [fmt(c.A_C), fmt(c.B_C), fmt(c.C_C), fmt(c.D_C)]
        v = e.verification
        row += [e.verdict, _num(v.nominal_margin) if v else "–", _member(v), _certificate(v)]
        if with_attempts:
            row.append(_attempts(d) or "–")
        if design:
            row.append(_num(d.get("seconds"), ".2f"))
        rows.append(row)
        keys.append([e.key if h == "verdict" else None for h in header])
    return Table(header, rows, keys)


def _example_blocks(ex: PaperExample, ej: dict, entries, best, best_available, methods):
    n = ex.number
    p = ej["plant"]
    vo = entries[f"ex{n}/open-loop"].verification
    k = p["uncertain_entries"]
    table = [entries[f"ex{n}/table/nc{nc}"] for nc in ORDERS]
    paper = [entries[f"ex{n}/paper/nc{nc}"] for nc in ORDERS]
    b: list[Block] = [
        Heading(2, f"Example {n}: α = {p['alpha']:g} (Theorem {ex.theorem}, eq. {ex.equation})"),
        Para(f"Plant: n = {p['n']} states, l = {p['l']} input, m = {p['m']} output, C = "
             f"{_matrix(np.array(ex.plant['C']), 'g')}; {k} uncertain entries, 2^{k} = {2**k} "
             f"vertices. Open loop: **{vo.verdict}**, nominal μ = {_num(vo.nominal_margin)}, "
             f"worst μ = {_num(vo.worst_margin)} rad ({vo.worst_kind}); the paper states that "
             f"the open loop is unstable: folmi "
             f"{'agrees' if vo.verdict == 'violated' else 'does not find an unstable member'}."),
        Heading(3, f"Table {ex.table} as printed, with folmi's verdict"),
    ]
    b += [Para(note) for note in ex.notes]
    b.append(_verdict_table(table, design=False))
    bad = [e.order for e in table if e.verdict != "certified"]
    b.append(Para(
        f"All {len(table)} published controllers are certified on the whole box."
        if not bad else
        f"Published controllers not certified: n_c = {', '.join(map(str, bad))} "
        f"({', '.join(entries[f'ex{n}/table/nc{o}'].verdict for o in bad)}). The JSON files "
        "hold each counterexample (the member, its eigenvalues and margin)."))
    b.append(Heading(3, f"folmi's paper-method designs (Theorem {ex.theorem}, typos fixed)"))
    b.append(_verdict_table(paper, design=True))
    rec = ", ".join(_num((e.design or {}).get("recovery_residual"), ".3g") for e in paper)
    b.append(Para(f"recovery_residual for n_c = 0..3: {rec} (0 would mean the recovered "
                  "controller is the one the LMI certified; see the errata below)."))
    b.append(Heading(3, "folmi's best certified designs" + (f" (method {best})" if best else "")))
    if best is None:
        b.append(Para("Skipped in this run (`--best-method none`)."))
    elif not best_available:
        b.append(Para(f"Pending: method `{best}` (certified synthesis, issue 4) is not "
                      f"registered in this build of folmi (registered: "
                      f"{', '.join(methods)}). The same command fills this section in once "
                      "it is."))
    else:
        b.append(Para(f"Method `{best}`: for each order, the methods are tried from the "
                      "cheapest to the most expensive and the first certified controller is "
                      "returned; otherwise the best attempt, with its honest verdict. Every "
                      "attempt is listed."))
        b.append(_verdict_table([entries[f"ex{n}/best/nc{nc}"] for nc in ORDERS], design=True))
    figs = [(f["file"], f["caption"]) for f in ej["figures"]]
    b.append(Heading(3, f"Figures {ex.eigen_figure} and {ex.response_figure}, equivalents"))
    b.append(Para(f"The paper's Figure {ex.eigen_figure} shows the eigenvalues with its "
                  f"n_c = {ex.eigen_order} controller; Figure {ex.response_figure} the states "
                  f"with n_c = {', '.join(map(str, ex.response_orders))}. Below: the same "
                  "with the published controllers, then with folmi's."))
    b.append(Figures([f for f in figs if f"figure-{ex.eigen_figure}-" in f[0]]))
    b.append(Figures([f for f in figs if f"figure-{ex.response_figure}-" in f[0]]))
    b.append(Heading(3, "Errata that affected this computation"))
    eq = 24 if ex.theorem == 1 else 34
    flaw = (f"The paper's LMI never contains C, so the recovery (eq. {eq}) with C⁺ is exact "
            "only when C has full column rank; here C is "
            f"{p['m']} × {p['n']} of rank {np.linalg.matrix_rank(np.array(ex.plant['C']))}, "
            f"and the run measured recovery_residual = {rec} for n_c = 0..3. This is why every "
            "controller, the paper's included, is verified on the interval family.")
    b.append(Bullets(list(ex.errata) + [flaw]))
    return b
