"""Work shared between designs: inside :func:`shared_work`, a one-shot design or a
verification asked again with the same inputs is computed once.

``folmi reproduce`` designs each example with method ``paper`` and then with ``auto``,
whose first attempt is the same ``paper`` design, verified the same way: with
``shared_work()`` the second run reuses the first one's LMI solution and verification.
Both are functions of their inputs (the plant object, the order and every option; the
controller's matrices and the verification settings), so the results are those of
computing them again.  Outside the context nothing is remembered.
"""

from __future__ import annotations

import contextvars
import copy
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import fields
from typing import Any

import numpy as np

from ..models import Controller, IntervalPlant

__all__ = ["shared_work", "design_once", "verify_once"]

# the store of the innermost open shared_work() block of this thread (or task), if any
_STORE: contextvars.ContextVar[dict | None] = contextvars.ContextVar("folmi_shared_work",
                                                                     default=None)


@contextmanager
def shared_work() -> Iterator[None]:
    """Within the block (in this thread), :func:`design_once` and :func:`verify_once`
    compute each distinct request once.  Plants are told apart by identity (the store
    keeps them alive while the block lasts)."""
    token = _STORE.set({"designs": {}, "verifications": {}, "plants": []})
    try:
        yield
    finally:
        _STORE.reset(token)


def _controller_key(c: Controller) -> tuple:
    return (c.order, *(np.ascontiguousarray(M, dtype=float).tobytes()
                       for M in (c.A_C, c.B_C, c.C_C, c.D_C)), repr(getattr(c, "exact", None)))


def _value_key(v: Any) -> Any:
    if isinstance(v, Controller):
        return _controller_key(v)
    if isinstance(v, list | tuple):
        return tuple(_value_key(x) for x in v)
    return repr(v)


def _options_key(opts) -> tuple:
    return tuple((f.name, _value_key(getattr(opts, f.name))) for f in fields(opts)
                 if f.name != "progress")


def _copy(result):
    """A copy whose containers can be changed without changing the stored result."""
    out = copy.copy(result)
    for name in ("warnings", "attempts", "details", "spec", "values"):
        setattr(out, name, copy.copy(getattr(result, name)))
    out.attempts = [copy.copy(a) for a in out.attempts]
    return out


def design_once(name: str, func: Callable, plant: IntervalPlant, order: int, opts):
    """``func(plant, order, opts)`` for method ``name``, once per distinct request inside
    :func:`shared_work` (a copy each time); simply the call outside it."""
    store = _STORE.get()
    if store is None:
        return func(plant, order, opts)
    key = (name, id(plant), int(order), _options_key(opts))
    if key not in store["designs"]:
        store["plants"].append(plant)
        store["designs"][key] = func(plant, order, opts)
    return _copy(store["designs"][key])


def verify_once(plant: IntervalPlant, controller: Controller, **kwargs):
    """:func:`folmi.verify` once per (plant, controller matrices, settings) inside
    :func:`shared_work`; the :class:`~folmi.stability.Verification` is shared (read it,
    do not change it)."""
    from ..stability import verify

    store = _STORE.get()
    if store is None:
        return verify(plant, controller, **kwargs)
    key = (id(plant), _controller_key(controller), tuple(sorted((k, repr(v))
                                                                for k, v in kwargs.items())))
    if key not in store["verifications"]:
        store["plants"].append(plant)
        store["verifications"][key] = verify(plant, controller, **kwargs)
    return store["verifications"][key]
