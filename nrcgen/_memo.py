"""Results remembered per design object, for as long as that object lives.

Left for :mod:`nrcgen.sim.native` alone (its kernel sources and whether a design fits the
generated C), until the limit checks are split from the context building (issue 14):
every other stage computes its result once where the work starts and passes it on. The
objects are frozen, so an answer computed once stays true. Keys are the object's identity
plus the extra arguments; a weak reference drops the entry when the object goes away (an
id can be reused after that, never before).
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

T = TypeVar("T")

#: per owner id: a weak reference to the owner and its answers by (kind, extra)
_entries: dict[int, tuple[weakref.ref[Any], dict[tuple[str, Hashable], Any]]] = {}


def per_object(kind: str, owner: Any, extra: Hashable, compute: Callable[[], T]) -> T:
    """``compute()`` once per (``owner`` object, ``kind``, ``extra``)."""
    entry = _entries.get(id(owner))
    if entry is None or entry[0]() is not owner:
        entry = (weakref.ref(owner), {})
        _entries[id(owner)] = entry
        weakref.finalize(owner, _entries.pop, id(owner), None)
    answers = entry[1]
    key = (kind, extra)
    if key not in answers:
        answers[key] = compute()
    return answers[key]
