"""A full-page screenshot of ``report.html`` at a given width, in headless Chromium.

Either takes an existing ``folmi reproduce`` output folder (``--outdir DIR`` holding
report.html) or first runs ``folmi reproduce`` on one example with small settings.  The page
is measured first (a temporary copy with a script appended, read back with ``--dump-dom``):
its height, and for every table wrapper whether its table is wider than the page (then it
scrolls horizontally and a screenshot shows it cut).  Then Chromium takes the screenshot
with the window exactly that tall.

Needs a Chromium binary (Debian: ``apt-get install -y chromium``); no Python dependency
beyond folmi's.

Run:  python benchmarks/report_screenshot.py [--outdir DIR | --example 2 --best-method auto]
          [--width 1200] [--png FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

MEASURE = """
<script>
(function () {
  var wraps = Array.prototype.slice.call(document.querySelectorAll(".table-wrap"));
  var figs = Array.prototype.slice.call(document.querySelectorAll("figure img"));
  var info = {
    height: Math.ceil(document.documentElement.scrollHeight),
    width: document.documentElement.clientWidth,
    tables: wraps.map(function (w) {
      return {scroll: w.scrollWidth, client: w.clientWidth,
              heading: (function (e) { while (e && !/^H[1-6]$/.test(e.tagName)) {
                  e = e.previousElementSibling; } return e ? e.textContent : ""; })(w)};
    }),
    figures: figs.map(function (i) { return {shown: i.clientWidth, natural: i.naturalWidth}; })
  };
  var pre = document.createElement("pre");
  pre.id = "folmi-measure";
  pre.textContent = JSON.stringify(info);
  document.body.appendChild(pre);
})();
</script>
"""


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def chromium_cmd(binary: str, width: int, height: int) -> list[str]:
    return [binary, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
            "--force-device-scale-factor=1", f"--window-size={width},{height}"]


def measure(binary: str, report: Path, width: int) -> dict:
    """Layout facts of the page at ``width`` px: height, tables that overflow, figures."""
    html = report.read_text(encoding="utf-8")
    html = html.replace("</body>", MEASURE + "</body>") if "</body>" in html else html + MEASURE
    fd, tmp = tempfile.mkstemp(prefix=".measure-", suffix=".html", dir=report.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(html)
        dom = subprocess.run([*chromium_cmd(binary, width, 900), "--dump-dom",
                              Path(tmp).resolve().as_uri()], capture_output=True, text=True,
                             timeout=120, check=True).stdout
    finally:
        Path(tmp).unlink(missing_ok=True)
    m = re.search(r'<pre id="folmi-measure">(.*?)</pre>', dom, re.S)
    if not m:
        raise RuntimeError("the measuring script did not run")
    text = m.group(1).replace("&quot;", '"').replace("&lt;", "<").replace("&gt;", ">")
    return json.loads(text.replace("&amp;", "&"))


def screenshot(binary: str, report: Path, png: Path, width: int, height: int) -> None:
    subprocess.run([*chromium_cmd(binary, width, height), f"--screenshot={png.resolve()}",
                    report.resolve().as_uri()], capture_output=True, text=True, timeout=180,
                   check=True)


def run_reproduce(outdir: Path, example: int, best: str) -> None:
    cmd = [sys.executable, "-m", "folmi", "reproduce", str(outdir), "--example", str(example),
           "--samples", "200", "--figure-samples", "50", "--steps", "300",
           "--vertex-limit", "1000", "--best-method", best, "--quiet"]
    print("running:", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--outdir", type=Path, help="existing folmi reproduce output (else: run one)")
    ap.add_argument("--example", type=int, default=2, choices=[1, 2],
                    help="example to reproduce when no --outdir is given (default 2)")
    ap.add_argument("--best-method", default="auto",
                    help="--best-method of that run (default auto)")
    ap.add_argument("--width", type=int, default=1200, help="window width in px (default 1200)")
    ap.add_argument("--max-height", type=int, default=16384,
                    help="cap of the window height in px (default 16384)")
    ap.add_argument("--png", type=Path, help="screenshot file (default OUTDIR/report-WIDTH.png)")
    args = ap.parse_args(argv)
    binary = find_chromium()
    if binary is None:
        print("report_screenshot: no chromium binary (apt-get install -y chromium)",
              file=sys.stderr)
        return 2
    outdir = args.outdir
    if outdir is None:
        outdir = Path(tempfile.mkdtemp(prefix="folmi-report-"))
        run_reproduce(outdir, args.example, args.best_method)
    report = outdir / "report.html"
    if not report.is_file():
        print(f"report_screenshot: {report}: not found", file=sys.stderr)
        return 2
    info = measure(binary, report, args.width)
    height = min(info["height"], args.max_height)
    png = args.png or outdir / f"report-{args.width}.png"
    screenshot(binary, report, png, args.width, height)
    print(f"page: {args.width} x {info['height']} px (layout width {info['width']} px)"
          + ("" if height == info["height"] else f", screenshot cut at {height} px"))
    wide = [t for t in info["tables"] if t["scroll"] > t["client"]]
    print(f"tables: {len(info['tables'])}, wider than the page (scroll horizontally): "
          f"{len(wide)}")
    for t in wide:
        print(f"  under '{t['heading']}': {t['scroll']} px in {t['client']} px")
    shown = sorted({f["shown"] for f in info["figures"]})
    print(f"figures: {len(info['figures'])}, shown {shown} px wide, natural widths "
          f"{sorted({f['natural'] for f in info['figures']})} px")
    print(f"screenshot: {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
