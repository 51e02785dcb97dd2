"""Sphinx configuration of folmi's API reference (built from the docstrings).

Build with ``bash docs/build.sh`` (warnings are errors), or
``sphinx-build -W --keep-going -b html docs/api OUT``.  Needs ``pip install -e '.[docs]'``.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "src"))  # the checkout's folmi, installed or not

import folmi  # noqa: E402

project = "folmi"
author = "the folmi developers"
copyright = "the folmi developers (MIT licence)"  # the name Sphinx reads
version = release = folmi.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
]

# numpydoc: Parameters / Returns / Raises / Examples sections; no autosummary stubs of
# class members (autodoc documents them), no cross-reference guessing of type names
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
numpydoc_class_members_toctree = False

autodoc_default_options = {"members": True, "show-inheritance": False,
                           "member-order": "bysource"}
autodoc_typehints = "none"  # the numpydoc sections give the types; signatures stay short
autodoc_preserve_defaults = True
autoclass_content = "class"

nitpicky = False
# the top-level names of folmi are re-exports: they are documented once, in their module
suppress_warnings = ["autodoc.duplicate_object", "duplicate_object"]

exclude_patterns = ["_build"]
html_theme = "alabaster"
html_title = f"folmi {release} API"
templates_path: list[str] = []


# ---------------------------------------------------------------- plain-text |x| in docstrings
# folmi's docstrings write absolute values and norms as plain text (|arg λ|, |δ| <= 1), which
# reStructuredText would read as substitution references (an error each).  Outside inline
# literals, roles, literal blocks, doctests and tables, a bar is escaped so that it renders
# as written.
_INLINE = re.compile(r"(``.+?``|:[\w:.-]+:`[^`]*`|`[^`]+`_?)")


def _escape_bars(app, what, name, obj, options, lines: list[str]) -> None:
    block = None  # indentation of the paragraph that opened a literal block (``::``)
    for i, line in enumerate(lines):
        text = line.strip()
        indent = len(line) - len(line.lstrip())
        if block is not None:
            if not text or indent > block:
                continue
            block = None
        if text.startswith((">>>", "... ", "| ", "+-", "+=")) or "|" not in line:
            if text.endswith("::"):
                block = indent
            continue
        parts = _INLINE.split(line)
        lines[i] = "".join(p if k % 2 else re.sub(r"(?<!\\)\|", r"\\|", p)
                           for k, p in enumerate(parts))
        if text.endswith("::"):
            block = indent


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _escape_bars, priority=600)  # after numpydoc
