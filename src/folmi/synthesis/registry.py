"""The registry of synthesis methods: name -> function(plant, order, opts) -> DesignResult.

Methods register themselves with ``@register("name")``; the registry imports no method,
so methods may look each other up by name at call time without import cycles.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["METHODS", "register", "get_method"]

METHODS: dict[str, Callable] = {}


def register(name: str) -> Callable[[Callable], Callable]:
    """Decorator: add a method under ``name``."""

    def deco(func: Callable) -> Callable:
        METHODS[name] = func
        return func

    return deco


def get_method(name: str) -> Callable:
    """The method called ``name``; ValueError naming the available ones."""
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}; available: {', '.join(METHODS)}")
    return METHODS[name]
