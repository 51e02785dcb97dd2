"""Progress bars on stderr (tqdm), only for a terminal and never with ``--quiet``."""

from __future__ import annotations

import sys

__all__ = ["bar", "status"]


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


class _Lines:
    """Messages as lines on stderr (not a terminal: logs stay readable)."""

    def __init__(self, prefix: str):
        self.prefix = prefix

    def __call__(self, message: str) -> None:
        print(f"{self.prefix}{message}", file=sys.stderr, flush=True)

    def close(self) -> None:
        pass


class _StatusBar:
    """One self-updating line on a terminal: step count, elapsed time, latest message."""

    def __init__(self, desc: str):
        from tqdm import tqdm

        self._bar = tqdm(total=None, desc=desc, file=sys.stderr, leave=False, unit="step",
                         dynamic_ncols=True,
                         bar_format="{desc}: {n_fmt} steps, {elapsed}{postfix}")

    def __call__(self, message: str) -> None:
        self._bar.update()
        self._bar.set_postfix_str(message)

    def close(self) -> None:
        self._bar.close()


def status(desc: str, enabled: bool = True, prefix: str = ""):
    """A progress callable: a status bar on a terminal, lines (with ``prefix``) otherwise,
    nothing when disabled.  Call it with each message; ``close()`` it at the end."""
    if not enabled:
        return None
    return _StatusBar(desc) if sys.stderr.isatty() else _Lines(prefix)
