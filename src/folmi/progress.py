"""Progress bars on stderr (tqdm), only for a terminal and never with ``--quiet``."""

from __future__ import annotations

import sys

__all__ = ["bar"]


class _Silent:
    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, text: str) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass


def bar(total: int | None, desc: str, enabled: bool = True):
    """A tqdm bar to stderr, or a silent stand-in when disabled or stderr is not a TTY."""
    if not enabled or not sys.stderr.isatty():
        return _Silent()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, leave=False, unit="step",
                dynamic_ncols=True)
