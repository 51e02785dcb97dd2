"""folmi's exceptions.  The library raises them; only the CLI maps them to exit codes."""

from __future__ import annotations

__all__ = ["InputError", "SolverFailure"]


class InputError(ValueError):
    """Bad input data or option; str() is one line naming the source, the key and the problem."""

    def __init__(self, source: str, key: str, problem: str):
        self.source, self.key, self.problem = str(source), key, problem
        where = f"{self.source}: {key}" if key else self.source
        super().__init__(f"{where}: {problem}")


class SolverFailure(RuntimeError):
    """No installed solver returned a usable point (after the fallbacks)."""
