"""``folmi reproduce``: the paper's data come from the example files, every file is written,
the HTML parses, is self-contained and lays out as specified, the verdicts in report.md and
report.html equal those in the JSON of the same run, and text from the data files can form
no link or markup in either report."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import json  # noqa: E402
import os  # noqa: E402
import re  # noqa: E402
import shutil  # noqa: E402
import struct  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import zlib  # noqa: E402
from html.parser import HTMLParser  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

import folmi  # noqa: E402
import folmi.synthesis  # noqa: E402
from folmi import load_controller, load_plant  # noqa: E402
from folmi.cli import main  # noqa: E402
from folmi.io import to_jsonable  # noqa: E402
from folmi.report import (  # noqa: E402
    EXAMPLES,
    ORDERS,
    Cell,
    Figure,
    Figures,
    Heading,
    Para,
    Table,
    default_examples_dir,
    link,
    render_html,
    render_markdown,
    reproduce,
    safe_url,
    source_name,
    spans,
)

EXAMPLES_DIR = Path(__file__).resolve().parents[1] / "examples"
# reduced settings, the default vertex limit: every vertex of both boxes is checked and the
# vertex certificate (passed to Clarabel directly) is the cheap one; a limit below 2^11
# would send Example 1 to the norm-bound and mu certificates, several times slower
FAST = ["--samples", "100", "--figure-samples", "10", "--steps", "100", "--dpi", "40"]
HOSTILE = 'Evil [x](javascript:alert(1)) "><img src=x onerror=alert(2)> &amp; *me*'
STAND_IN = "stand-in"


class Page(HTMLParser):
    """Collects verdict cells (data-key), images (with the link around each), every link and
    attribute, the text, the table wrappers and the style sheet."""

    def __init__(self):
        super().__init__()
        self.verdicts: dict[str, list[str]] = {}
        self.images: list[tuple[str, str | None, str]] = []  # (src, enclosing href, alt)
        self.hrefs: list[str] = []
        self.attrs: list[tuple[str, str, str | None]] = []
        self.external: list[str] = []
        self.tables = 0
        self.wrapped_tables = 0
        self.text: list[str] = []
        self.style = ""
        self.stack: list[tuple[str, dict]] = []
        self._key = None
        self._cell: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.attrs += [(tag, k, v) for k, v in attrs]
        if tag == "table":
            self.tables += 1
            parent = self.stack[-1] if self.stack else ("", {})
            self.wrapped_tables += parent[0] == "div" and parent[1].get("class") == "table-wrap"
        if tag == "a" and "href" in a:
            self.hrefs.append(a["href"])
        if tag == "td" and "data-key" in a:
            self._key, self._cell = a["data-key"], []
        if tag == "img":
            around = [t for t in self.stack if t[0] == "a"]
            self.images.append((a.get("src", ""), around[-1][1].get("href") if around else None,
                                a.get("alt", "")))
        if tag in ("link", "script", "iframe", "object", "embed") or (
                tag == "img" and not a.get("src", "").startswith("data:image/png;base64,")):
            self.external.append(tag)
        if tag not in ("img", "meta", "br"):
            self.stack.append((tag, a))

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1][0] == tag, f"unbalanced </{tag}>"
        self.stack.pop()
        if tag == "td" and self._key:
            self.verdicts.setdefault(self._key, []).append("".join(self._cell).strip())
            self._key = None

    def handle_data(self, data):
        if self.stack and self.stack[-1][0] == "style":
            self.style += data
            return
        self.text.append(data)
        if self._key:
            self._cell.append(data)


def stand_in(plant, order, opts):
    """A best-found method for the test: the paper LMI for n_c = 0, 1, a crash for n_c = 2,
    the exact recovery (infeasible on Example 2: no controller) for n_c = 3."""
    if order == 2:
        raise RuntimeError("stand-in crash\nsecond line")
    return folmi.design(plant, order, method="exact" if order == 3 else "paper",
                        solver=opts.solver, samples=opts.samples, seed=opts.seed,
                        vertex_limit=opts.vertex_limit)


@pytest.fixture(scope="module")
def run_cli(tmp_path_factory):
    """The CLI run on both examples with the shipped example files, best section skipped."""
    out = tmp_path_factory.mktemp("reproduce") / "out"
    assert main(["reproduce", str(out), "--quiet", "--best-method", "none", *FAST]) == 0
    return out


@pytest.fixture(scope="module")
def hostile_examples(tmp_path_factory):
    """A copy of the example files: Example 2's plant renamed to HOSTILE, and Table 2's
    n_c = 0 gain changed from the printed -3.74 to -3.5."""
    d = tmp_path_factory.mktemp("examples") / "examples"
    shutil.copytree(EXAMPLES_DIR, d)
    plant = d / "paper-example-2.toml"
    text = plant.read_text(encoding="utf-8")
    name = json.dumps(HOSTILE)  # a TOML basic string
    plant.write_text(re.sub(r'^name = .*$', f"name = {name}", text, flags=re.M), "utf-8")
    (d / "paper-table-2-nc0.toml").write_text("order = 0\nD_C = [[-3.5]]\n", "utf-8")
    assert load_plant(plant).name == HOSTILE
    return d


@pytest.fixture(scope="module")
def run_best(tmp_path_factory, hostile_examples):
    """Example 2 only, from the modified files, with the stand-in method as 'best'."""
    out = tmp_path_factory.mktemp("reproduce-best")
    import folmi.plotting

    saved = []  # (file name, y labels of every panel) of each figure written
    save = folmi.plotting.save_figure

    def record(fig, path, dpi=150):
        saved.append((Path(path).name, [ax.get_ylabel() for ax in fig.axes]))
        save(fig, path, dpi=dpi)

    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(folmi.synthesis.METHODS, STAND_IN, stand_in)
        mp.setattr(folmi.plotting, "save_figure", record)
        res = reproduce(out, examples_dir=hostile_examples, samples=50, figure_samples=5,
                        steps=50, dpi=30, examples=[2], best=STAND_IN)
    res.saved_figures = saved
    return out, res


def test_response_figures_show_outputs_and_inputs(run_best):
    """D5: the captions say 'outputs y and inputs u'; the figures once drew y only.  D6:
    the first paragraph names every certificate kind a verdict may rest on."""
    out, res = run_best
    intro = (out / "report.md").read_text(encoding="utf-8").split("## Summary")[0]
    for kind in ("vertex LMI", "norm-bound LMI", "partition LMI", "zero exclusion"):
        assert kind in intro, kind
    responses = [(name, labels) for name, labels in res.saved_figures if "response" in name]
    assert responses
    for name, labels in responses:
        assert any(lab.startswith("output") for lab in labels), (name, labels)
        assert any(lab.startswith("input") for lab in labels), (name, labels)


def load(out: Path) -> dict:
    return json.loads((out / "results.json").read_text())


def parse_html(out: Path) -> Page:
    page = Page()
    page.feed((out / "report.html").read_text(encoding="utf-8"))
    page.close()
    assert page.stack == [], f"unclosed tags {page.stack}"
    return page


def md_summary(out: Path, best: str | None) -> dict[str, str]:
    """Verdicts from the Summary table of report.md: key -> verdict."""
    lines = (out / "report.md").read_text(encoding="utf-8").splitlines()
    start = lines.index("## Summary") + 2
    header = [c.strip() for c in lines[start].strip("|").split("|")]
    sources = {source_name(s, best): s for s in ("table", "paper", "best")}
    assert header[:2] == ["example", "n_c"]
    found = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        for h, c in zip(header[2:], cells[2:], strict=True):
            found[f"ex{cells[0]}/{sources[h]}/nc{cells[1]}"] = c
    return found


def expected_figures(ex: dict) -> set[str]:
    """The figure files an example must have: per source, the eigenvalue figure if it has a
    controller of the paper's figure order, two response figures if it has any of theirs."""
    meta = next(m for m in EXAMPLES if m.number == ex["number"])
    n, files = ex["number"], set()
    for source in ("table", "paper", "best"):
        orders = {e["order"] for e in ex.get(source, []) if e["controller"] is not None}
        if meta.eigen_order in orders:
            files.add(f"figures/figure-{meta.eigen_figure}-example-{n}-eigenvalues-{source}.png")
        if orders & set(meta.response_orders):
            files |= {f"figures/figure-{meta.response_figure}-example-{n}-response-{source}-"
                      f"{member}.png" for member in ("nominal", "worst")}
    return files


def as_json(obj):
    return json.loads(json.dumps(to_jsonable(obj)))


# ---------------------------------------------------------------------------- the runs


def test_data_come_from_the_example_files(run_cli):
    assert default_examples_dir() == EXAMPLES_DIR.resolve()
    res = load(run_cli)
    assert res["settings"]["examples_dir"] == str(EXAMPLES_DIR.resolve())
    assert [ex["number"] for ex in res["examples"]] == [1, 2]
    for ex in res["examples"]:
        n = ex["number"]
        ref = load_plant(EXAMPLES_DIR / f"paper-example-{n}.toml")
        assert ex["plant"]["name"] == ref.name and ex["plant"]["alpha"] == ref.alpha
        assert ex["plant"]["file"] == str(EXAMPLES_DIR.resolve() / f"paper-example-{n}.toml")
        for e in ex["table"]:
            path = EXAMPLES_DIR / f"paper-table-{n}-nc{e['order']}.toml"
            assert e["controller"] == as_json(load_controller(path, ref).to_dict())
            one = json.loads((run_cli / e["file"]).read_text())
            assert one["controller_file"] == str(EXAMPLES_DIR.resolve() / path.name)


def test_all_files_written(run_cli):
    out = run_cli
    res = load(out)
    for name in ("report.md", "report.html", "results.json"):
        assert (out / name).stat().st_size > 0
    listed = [f["file"] for ex in res["examples"] for f in ex["figures"]]
    assert sorted(listed) == sorted(f"figures/{p.name}" for p in (out / "figures").iterdir())
    for ex in res["examples"]:
        assert {f["file"] for f in ex["figures"]} == expected_figures(ex)
        assert "best" not in ex
    for f in listed:
        assert (out / f).read_bytes().startswith(b"\x89PNG")
    for ex in res["examples"]:
        n = ex["number"]
        one = json.loads((out / ex["open_loop"]["file"]).read_text())
        assert one["verification"] == ex["open_loop"]["verification"]
        for source in ("table", "paper"):
            assert [e["order"] for e in ex[source]] == list(ORDERS)
            for e in ex[source]:
                assert e["file"] == f"json/example-{n}-{source}-nc{e['order']}.json"
                assert e["verdict"] == e["verification"]["verdict"]
                one = json.loads((out / e["file"]).read_text())
                assert one["verification"] == e["verification"]
                assert one["controller"] == e["controller"]
                assert one["plant"] == ex["plant"]
                if source == "paper":
                    assert one["design"] == e["design"] and e["design"]["method"] == "paper"
    assert not [p for p in out.rglob(".*")]  # no temporary files left behind


def test_html_parses_is_self_contained_and_laid_out(run_cli):
    page = parse_html(run_cli)
    res = load(run_cli)
    figures = [f["file"] for ex in res["examples"] for f in ex["figures"]]
    assert page.external == []
    assert len(page.images) == len(figures)
    # each embedded figure is a link to its PNG file beside the report
    assert sorted(href for _, href, _ in page.images) == sorted(figures)
    assert all(src.startswith("data:image/png;base64,") for src, _, _ in page.images)
    # summary + per example: controllers and verdicts of the table and of the paper designs
    assert page.tables == 1 + 4 * len(res["examples"])
    assert page.wrapped_tables == page.tables
    style = re.sub(r"\s+", " ", page.style)
    assert re.search(r"\.table-wrap \{[^}]*overflow-x: auto", style)
    assert re.search(r"\.matrix[^{]*\{[^}]*white-space: nowrap", style)
    assert re.search(r"figure img \{[^}]*width: 100%", style)
    for href in page.hrefs:
        assert safe_url(href) == href and (run_cli / href).exists(), href


def test_report_verdicts_equal_json(run_cli):
    out = run_cli
    verdicts = load(out)["verdicts"]
    assert set(verdicts) == {f"ex{n}/open-loop" for n in (1, 2)} | {
        f"ex{n}/{s}/nc{k}" for n in (1, 2) for s in ("table", "paper") for k in ORDERS}
    page = parse_html(out)
    expected = {k: [v, v] for k, v in verdicts.items() if "open-loop" not in k}
    assert page.verdicts == expected  # summary table and the example's table
    md = md_summary(out, None)
    assert md == {k: v for k, v in verdicts.items() if "open-loop" not in k}
    for ex in load(out)["examples"]:
        for source in ("table", "paper"):
            for e in ex[source]:
                assert verdicts[e["key"]] == e["verification"]["verdict"]


def test_the_numbers_of_this_run(run_cli):
    text = (run_cli / "report.md").read_text(encoding="utf-8")
    html = "".join(parse_html(run_cli).text)
    res = load(run_cli)
    assert res["settings"]["samples"] == 100 and res["settings"]["best_method"] is None
    assert text.count("Skipped in this run (`--best-method none`)") == 2
    assert set(res["verdicts"].values()) <= {"certified", "violated", "inconclusive"}
    for ex in res["examples"]:
        v = ex["open_loop"]["verification"]
        line = f"worst μ = {v['worst_margin']:.4f} rad ({v['worst_member']})"
        assert line in text and line in html
        for e in ex["paper"]:
            assert f"{e['design']['lmi_residual']:.3e}" in text
            assert f"{e['design']['lmi_residual']:.3e}" in html
        captions = [f["caption"] for f in ex["figures"]]
        assert len(captions) == len(expected_figures(ex))
        for c in captions:  # in report.md as Markdown text (| escaped), in emphasis
            assert f"*{c}*".replace("|", "\\|") in text and c in html
        meta = next(m for m in EXAMPLES if m.number == ex["number"])
        assert all(f"| {p} |" in text for p in meta.printed_D_C)
    assert "differs from the printed value" not in text
    assert "Errata that affected this computation" in text and "R_B T4" in text


def test_best_section_and_modified_files(run_best):
    out, res = run_best
    r = res.results
    assert [ex["number"] for ex in r["examples"]] == [2]
    assert r["settings"]["best_method"] == STAND_IN
    verdicts = res.verdicts
    assert verdicts["ex2/best/nc2"] == "error"
    assert verdicts["ex2/best/nc3"] == "no controller"  # exact recovery: infeasible here
    assert {verdicts[f"ex2/best/nc{k}"] for k in (0, 1)} <= {"certified", "violated",
                                                             "inconclusive"}
    best = r["examples"][0]["best"]
    assert best[2]["error"] == "RuntimeError: stand-in crash"
    assert json.loads((out / best[2]["file"]).read_text())["design"]["status"] == "error"
    assert best[3]["controller"] is None and best[3]["verification"] is None
    page = parse_html(out)
    assert page.verdicts == {k: [v, v] for k, v in verdicts.items() if "open-loop" not in k}
    assert page.tables == 1 + 6
    md = md_summary(out, STAND_IN)
    assert md == {k: v for k, v in verdicts.items() if "open-loop" not in k}
    ex = r["examples"][0]
    assert {f["file"] for f in ex["figures"]} == expected_figures(ex)
    assert "figures/figure-4-example-2-response-best-worst.png" in {f["file"]
                                                                   for f in ex["figures"]}
    written = {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()}
    assert sorted(res.files) == sorted(written)
    # the modified table file is what the run used, and the report says it differs
    assert ex["table"][0]["controller"]["D_C"] == [[-3.5]]
    text = (out / "report.md").read_text(encoding="utf-8")
    assert "differs from the printed value for n_c = 0: the run used the files" in text
    assert "D_C = `-3.5`" in text


def test_data_text_forms_no_link_or_markup(run_best):
    out, res = run_best
    assert res.results["examples"][0]["plant"]["name"] == HOSTILE
    page = parse_html(out)
    assert HOSTILE in "".join(page.text)  # shown as text ...
    assert len([alt for _, _, alt in page.images if HOSTILE in alt]) == len(page.images) > 0
    assert not [(t, k) for t, k, _ in page.attrs if k.startswith("on")]  # ... no break-out
    assert page.external == []
    assert page.hrefs and all(safe_url(h) == h and not h.startswith("javascript")
                              for h in page.hrefs)
    urls = [v or "" for _, k, v in page.attrs if k in ("href", "src", "action", "formaction")]
    assert len(urls) > len(page.images) and not [u for u in urls if "javascript" in u.lower()]
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "[x](javascript" not in md and "\\[x\\](javascript:alert(1))" in md
    assert md.count("<img") == md.count("\\<img") > 0
    assert "*me*" not in md and "\\*me\\*" in md
    assert "&amp;" not in md.replace("\\&amp;", "")


# ------------------------------------------------------------------------ the rendering


def tiny_png(path: Path) -> None:
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data)))

    ihdr = struct.pack(">IIBBBBB", 3, 2, 8, 2, 0, 0, 0)
    raw = zlib.compress(b"".join(b"\x00" + b"\xff" * 9 for _ in range(2)))
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", raw)
                     + chunk(b"IEND", b""))


@pytest.mark.parametrize("url, ok", [
    ("figures/a.png", True), ("results.json", True), ("json/", True), ("#summary", True),
    ("https://example.org/x?a=1", True), ("HTTP://example.org", True),
    ("javascript:alert(1)", False), ("JavaScript:alert(1)", False),
    (" javascript:alert(1)", False), ("java\tscript:alert(1)", False),
    ("data:text/html,<b>x</b>", False), ("file:///etc/passwd", False),
    ("//evil.example", False), ("\\\\evil.example", False), ("vbscript:x", False),
    ("a:b/c", False), ("http:evil", False), ("", False),
])
def test_safe_url(url, ok):
    assert safe_url(url) == (url if ok else "")


def test_rendering_escapes_data_and_drops_unsafe_links(tmp_path):
    (tmp_path / "figures").mkdir()
    png = "figures/x.png"
    tiny_png(tmp_path / png)
    bad = 'a"b<c>[x](javascript:alert(1))'
    blocks = [
        Heading(2, bad),
        Para(spans("text ", link("evil", "javascript:alert(1)"), " ",
                   link(bad, "data:text/html,x"), " ", link("fine", "figures/x.png"))),
        Table(["h" + bad], [[Cell(bad), Cell(bad, "verdict", bad),
                             Cell("m", "matrices", parts=(("A_C", "[1 2]; [3 4]"),))]]),
        Figures([Figure(png, bad, bad), Figure("javascript:alert(1)", "c", "a")]),
    ]
    (tmp_path / "javascript:alert(1)").write_bytes((tmp_path / png).read_bytes())
    text = render_html(blocks, tmp_path, bad)
    page = Page()
    page.feed(text)
    page.close()
    assert page.stack == []
    assert page.hrefs == ["figures/x.png", "figures/x.png"]  # the link span and the figure
    assert [href for _, href, _ in page.images] == [png, None]
    assert [alt for _, _, alt in page.images] == [bad, "a"]
    assert page.verdicts == {bad: [bad]}
    # title, heading, link text, header, two cells, caption
    assert "".join(page.text).count(bad) == 7
    assert not [k for _, k, _ in page.attrs if k.startswith("on")]
    assert "<title>a&#34;b&lt;c&gt;" in text and '<td class="matrices"><span class="matrix">' \
        in text
    md = render_markdown(blocks)
    assert "](javascript" not in md.replace("\\](javascript", "") and "](data:" not in md
    assert "[fine](figures/x.png)" in md and "[![" in md
    assert "a\"b\\<c>\\[x\\](javascript:alert(1))" in md
    assert "A_C = `[1 2]; [3 4]`" in md


# ---------------------------------------------------------------------------- bad input


def test_reproduce_bad_input(tmp_path, capsys, hostile_examples):
    f = tmp_path / "file"
    f.write_text("x")
    out = tmp_path / "o"
    missing = tmp_path / "examples-missing-one"
    shutil.copytree(hostile_examples, missing)
    (missing / "paper-table-1-nc2.toml").unlink()
    swapped = tmp_path / "examples-swapped"
    shutil.copytree(EXAMPLES_DIR, swapped)
    shutil.copy(swapped / "paper-table-2-nc0.toml", swapped / "paper-table-2-nc1.toml")
    cases = [
        ([str(f)], f"{f}: exists and is not a folder"),
        ([str(tmp_path / "a" / "b")], "parent folder"),
        ([str(out), "--samples", "-1"], "--samples: must be >= 0, got -1"),
        ([str(out), "--solver", "NOPE"], "--solver: 'NOPE' is not installed"),
        ([str(out), "--best-method", "nope"], "--best-method: unknown method 'nope'"),
        ([str(out), "--examples", str(tmp_path / "nowhere")],
         f"{tmp_path / 'nowhere'}: examples folder not found"),
        ([str(out), "--examples", str(missing)],
         f"{missing / 'paper-table-1-nc2.toml'}: file not found (Table 1, n_c = 2)"),
        ([str(out), "--examples", str(swapped)],
         f"{swapped / 'paper-table-2-nc1.toml'}: order: expected 1, got 0"),
    ]
    for argv, message in cases:
        assert main(["reproduce", *argv]) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("folmi reproduce: ") and message in err[0]
    assert not out.exists() and not (tmp_path / "a").exists()
    with pytest.raises(ValueError):
        reproduce(out, examples=[3])
    with pytest.raises(ValueError, match="unknown method"):
        reproduce(out, best="nope")
    with pytest.raises(folmi.InputError, match="paper-table-1-nc2.toml"):
        reproduce(out, examples_dir=missing)
    assert not out.exists()


def test_report_module_imports_no_matplotlib():
    code = ("import sys, folmi.report, folmi.cli.reproduce; "
            "print(sorted(m for m in ('matplotlib', 'cvxpy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_figures_drawn_in_a_second_process_are_the_same(tmp_path):
    """Issue 27: ``reproduce(jobs=2)`` (the command line's default on two cores) draws the
    figures in a second interpreter while it designs.  The files it writes are byte for
    byte those drawn in this process, with the same captions and progress lines; an error
    there is raised here."""
    from folmi.cli.reproduce import default_jobs
    from folmi.report import EXAMPLES, Entry, _figure_job, _FigureWorker

    assert default_jobs() == (2 if len(os.sched_getaffinity(0)) >= 2 else 1)
    ex = EXAMPLES[0]
    plant = load_plant(EXAMPLES_DIR / ex.plant_file)
    nc = ex.eigen_order  # only the eigenvalue figure: no responses, no worst-member search
    entries = [Entry(f"ex1/table/nc{nc}", "table", nc,
                     load_controller(EXAMPLES_DIR / ex.controller_file(nc), plant),
                     {"verdict": "certified"})]
    outs = [tmp_path / "here", tmp_path / "there"]
    for out in outs:
        (out / "figures").mkdir(parents=True)

    def args(out):
        return ex, plant, {"table": entries}, out, 5, 50, 30.0, 50, 0, 2**16, None

    here, said_here = _figure_job(args(outs[0]))
    said: list[str] = []
    worker = _FigureWorker()
    try:
        there, said_there = worker.submit(args(outs[1]), said.extend).result(timeout=300)
        bad = worker.submit((ex, None, {"table": entries}, outs[1], 5, 50, 30.0, 50, 0,
                             2**16, None), said.extend)
        with pytest.raises(AttributeError):
            bad.result(timeout=300)
    finally:
        worker.close()
    assert [f.path for f in here] == [f.path for f in there] and len(here) == 1
    assert [f.caption for f in here] == [f.caption for f in there]
    assert said_here == said_there == said and len(said) == 1
    for f in here:
        assert (outs[0] / f.path).read_bytes() == (outs[1] / f.path).read_bytes()
