"""``folmi reproduce``: every file is written, the HTML parses and is self-contained, and the
verdicts in report.md and report.html equal those in the JSON written by the same run."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import json  # noqa: E402
from html.parser import HTMLParser  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import folmi.synthesis  # noqa: E402
from folmi import load_controller, load_plant  # noqa: E402
from folmi.cli import main  # noqa: E402
from folmi.report import EXAMPLES, ORDERS, reproduce  # noqa: E402
from folmi.synthesis.paper import design_paper  # noqa: E402

EXAMPLES_DIR = Path(__file__).resolve().parents[1] / "examples"
# reduced settings; the vertex limit below 2^11 switches to the norm-bound certificate (one
# LMI instead of the vertex cutting planes), which keeps the run at a few seconds
FAST = ["--samples", "100", "--figure-samples", "10", "--steps", "100", "--dpi", "40",
        "--vertex-limit", "1000"]


class Page(HTMLParser):
    """Collects verdict cells (data-key), images, links, headings and table count."""

    def __init__(self):
        super().__init__()
        self.verdicts: dict[str, list[str]] = {}
        self.images: list[str] = []
        self.external: list[str] = []
        self.tables = 0
        self._key = None
        self._text: list[str] = []
        self.stack: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag not in ("img", "meta", "br"):
            self.stack.append(tag)
        if tag == "table":
            self.tables += 1
        if tag == "td" and "data-key" in a:
            self._key, self._text = a["data-key"], []
        if tag == "img":
            self.images.append(a.get("src", ""))
        if tag in ("link", "script") or (tag == "img" and not a["src"].startswith("data:")):
            self.external.append(tag)

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, f"unbalanced </{tag}>"
        self.stack.pop()
        if tag == "td" and self._key:
            self.verdicts.setdefault(self._key, []).append("".join(self._text).strip())
            self._key = None

    def handle_data(self, data):
        if self._key:
            self._text.append(data)


@pytest.fixture(scope="module")
def run_pending(tmp_path_factory):
    """The CLI run with the certified-synthesis method absent (section 'pending')."""
    out = tmp_path_factory.mktemp("reproduce") / "out"
    with pytest.MonkeyPatch.context() as mp:
        mp.delitem(folmi.synthesis.METHODS, "auto", raising=False)
        assert main(["reproduce", str(out), "--quiet", *FAST]) == 0
    return out


@pytest.fixture(scope="module")
def run_best(tmp_path_factory):
    """Example 2 only, with a stand-in 'auto' method registered (paper LMI; exact for n_c=3,
    which is infeasible here, so the 'no controller' path is exercised too)."""

    def stand_in(plant, order, **kw):
        return design_paper(plant, order, exact=order == 3, **kw)

    out = tmp_path_factory.mktemp("reproduce-best")
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(folmi.synthesis.METHODS, "auto", stand_in)
        res = reproduce(out, samples=50, figure_samples=5, steps=50, dpi=30, examples=[2])
    return out, res


def load(out: Path) -> dict:
    return json.loads((out / "results.json").read_text())


def parse_html(out: Path) -> Page:
    page = Page()
    page.feed((out / "report.html").read_text(encoding="utf-8"))
    page.close()
    assert page.stack == [], f"unclosed tags {page.stack}"
    return page


def md_summary(out: Path) -> dict[str, str]:
    """Verdicts from the Summary table of report.md: key -> verdict."""
    lines = (out / "report.md").read_text(encoding="utf-8").splitlines()
    start = lines.index("## Summary") + 2
    header = [c.strip() for c in lines[start].strip("|").split("|")]
    sources = {"the paper's table (as printed)": "table", "folmi, method paper": "paper",
               "folmi, best found (method auto)": "best"}
    found = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        for h, c in zip(header[2:], cells[2:], strict=True):
            found[f"ex{cells[0]}/{sources[h]}/nc{cells[1]}"] = c
    return found


def test_all_files_written(run_pending):
    out = run_pending
    res = load(out)
    for name in ("report.md", "report.html", "results.json"):
        assert (out / name).stat().st_size > 0
    listed = [f["file"] for ex in res["examples"] for f in ex["figures"]]
    assert sorted(listed) == sorted(f"figures/{p.name}" for p in (out / "figures").iterdir())
    for fig in (1, 2, 3, 4):  # the equivalents of the paper's figures, for both sources
        for source in ("table", "paper"):
            assert any(f.startswith(f"figures/figure-{fig}-") and source in f for f in listed)
    for f in listed:
        assert (out / f).read_bytes().startswith(b"\x89PNG")
    for ex in res["examples"]:
        n = ex["number"]
        assert (out / ex["open_loop"]["file"]).is_file()
        for source in ("table", "paper"):
            assert [e["order"] for e in ex[source]] == list(ORDERS)
            for e in ex[source]:
                assert e["file"] == f"json/example-{n}-{source}-nc{e['order']}.json"
                one = json.loads((out / e["file"]).read_text())
                assert one["verification"]["verdict"] == e["verdict"]
                assert one["plant"]["alpha"] == ex["plant"]["alpha"]
                if source == "paper":
                    assert one["design"]["method"] == "paper"
                    assert one["design"]["status"] in ("feasible", "infeasible", "solver_error")
    assert not [p for p in out.rglob(".*")]  # no temporary files left behind


def test_html_parses_and_is_self_contained(run_pending):
    page = parse_html(run_pending)
    res = load(run_pending)
    n_figures = sum(len(ex["figures"]) for ex in res["examples"])
    assert len(page.images) == n_figures
    assert all(src.startswith("data:image/png;base64,") for src in page.images)
    assert page.external == []
    assert page.tables == 1 + 2 * len(res["examples"])  # summary + two tables per example


def test_report_verdicts_equal_json(run_pending):
    out = run_pending
    verdicts = load(out)["verdicts"]
    page = parse_html(out)
    assert page.verdicts, "no verdict cells found"
    for key, cells in page.verdicts.items():
        assert cells == [verdicts[key]] * len(cells), key
    for key in verdicts:
        if "open-loop" not in key:
            assert len(page.verdicts[key]) == 2, key  # summary table and the example's table
    md = md_summary(out)
    for key, verdict in md.items():
        if "/best/" in key:
            assert verdict == "pending"
        else:
            assert verdict == verdicts[key], key
    assert len(md) == 2 * len(ORDERS) * 3
    # each verdict is the verification's, as stored in the per-design JSON file
    for ex in load(out)["examples"]:
        for source in ("table", "paper"):
            for e in ex[source]:
                assert verdicts[e["key"]] == e["verification"]["verdict"]


def test_pending_section_and_the_numbers_of_this_run(run_pending):
    text = (run_pending / "report.md").read_text(encoding="utf-8")
    assert text.count("Pending: method `auto`") == 2
    res = load(run_pending)
    assert res["settings"]["samples"] == 100 and not res["settings"]["best_available"]
    assert set(res["verdicts"].values()) <= {"certified", "violated", "inconclusive"}
    for ex in res["examples"]:
        v = ex["open_loop"]["verification"]
        assert f"worst μ = {v['worst_margin']:.4f} rad ({v['worst_member']})" in text
        for e in ex["paper"]:
            assert f"{e['design']['lmi_residual']:.3e}" in text
        assert f"{len(ex['figures'])}" and all(f["caption"] in text for f in ex["figures"])
    assert "Errata that affected this computation" in text and "R_B T4" in text


def test_best_section_with_a_registered_method(run_best):
    out, res = run_best
    assert [ex["number"] for ex in res.results["examples"]] == [2]
    assert res.results["settings"]["best_available"]
    verdicts = res.verdicts
    assert verdicts["ex2/best/nc3"] == "no controller"  # exact recovery: infeasible here
    assert {verdicts[f"ex2/best/nc{k}"] for k in (0, 1, 2)} <= {"certified", "violated",
                                                                 "inconclusive"}
    page = parse_html(out)
    for key, cells in page.verdicts.items():
        assert cells == [verdicts[key]] * len(cells), key
    md = md_summary(out)
    assert {k: v for k, v in md.items()} == {k: verdicts[k] for k in md}
    files = [f["file"] for f in res.results["examples"][0]["figures"]]
    assert "figures/figure-3-example-2-eigenvalues-best.png" not in files  # n_c = 3: none
    assert "figures/figure-4-example-2-response-best-worst.png" in files
    assert "Pending" not in (out / "report.md").read_text(encoding="utf-8")


def test_embedded_paper_data_equals_the_example_files():
    for ex in EXAMPLES:
        plant = ex.load_plant()
        ref = load_plant(EXAMPLES_DIR / f"paper-example-{ex.number}.toml")
        assert plant.alpha == ref.alpha
        for a, b in ((plant.A, ref.A), (plant.B, ref.B)):
            assert np.array_equal(a.lower, b.lower) and np.array_equal(a.upper, b.upper)
        assert np.array_equal(plant.C, ref.C)
        for nc in ORDERS:
            c = ex.published_controller(nc, plant)
            r = load_controller(EXAMPLES_DIR / f"paper-table-{ex.number}-nc{nc}.toml", ref)
            for name in ("A_C", "B_C", "C_C", "D_C"):
                assert np.array_equal(getattr(c, name), getattr(r, name)), (ex.number, nc)


def test_reproduce_bad_input(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["reproduce", str(f)]) == 2
    assert main(["reproduce", str(tmp_path / "a" / "b")]) == 2
    assert main(["reproduce", str(tmp_path / "o"), "--samples", "-1"]) == 2
    assert main(["reproduce", str(tmp_path / "o"), "--solver", "NOPE"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and all(line.startswith("folmi reproduce: ") for line in err)
    assert not (tmp_path / "o").exists() and not (tmp_path / "a").exists()
    with pytest.raises(ValueError):
        reproduce(tmp_path / "o", examples=[3])
