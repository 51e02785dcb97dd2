"""folmi's exceptions.  The library raises them; only the CLI maps them to exit codes."""

from __future__ import annotations

import unicodedata

__all__ = ["InputError", "SolverFailure", "printable"]

_ESCAPES = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}
_UNSAFE = {"Cc", "Cf", "Cs", "Zl", "Zp"}  # controls, format (bidi, zero-width), surrogates


def printable(text: object) -> str:
    """``text`` as one line that a terminal shows literally: every control, format
    (bidirectional, zero-width), surrogate and line-separator character is escaped
    (``\\n``, ``\\x1b``, ``\\u202e`` ...), so that file-provided text cannot move the
    cursor, change colours or fake a line of output."""
    s = str(text)
    if s.isprintable():  # the common case, and fast ("isprintable" excludes all of _UNSAFE)
        return s
    out = []
    for ch in s:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif unicodedata.category(ch) in _UNSAFE:
            code = ord(ch)
            out.append(f"\\x{code:02x}" if code < 0x100 else
                       f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}")
        else:
            out.append(ch)
    return "".join(out)


class InputError(ValueError):
    """Bad input data or option; str() is one line naming the source, the key and the problem
    (control characters in any of them are escaped, see :func:`printable`)."""

    def __init__(self, source: str, key: str, problem: str):
        self.source, self.key, self.problem = str(source), key, problem
        where = f"{printable(self.source)}: {printable(key)}" if key else printable(self.source)
        super().__init__(f"{where}: {printable(problem)}")


class SolverFailure(RuntimeError):
    """No installed solver returned a usable point (after the fallbacks)."""
