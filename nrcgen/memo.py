"""Results remembered per design object, for as long as that object lives.

A build asks the same questions of one :class:`~nrcgen.quantize.FixedDesign` many times
(whether the fast kernels apply, the analytic T_yr, the test stream); the objects are
frozen, so an answer computed once stays true. Keys are the object's identity plus the
extra arguments; a weak reference drops the entry when the object goes away (an id can be
reused after that, never before).
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

T = TypeVar("T")

_entries: dict[tuple[int, str, Hashable], tuple[weakref.ref[Any], Any]] = {}


def per_object(kind: str, owner: Any, extra: Hashable, compute: Callable[[], T]) -> T:
    """``compute()`` once per (``owner`` object, ``kind``, ``extra``)."""
    key = (id(owner), kind, extra)
    entry = _entries.get(key)
    if entry is not None and entry[0]() is owner:
        return entry[1]
    value = compute()
    if not any(k[0] == id(owner) for k in _entries):
        weakref.finalize(owner, _forget, id(owner))
    _entries[key] = (weakref.ref(owner), value)
    return value


def _forget(object_id: int) -> None:
    for key in [k for k in _entries if k[0] == object_id]:
        del _entries[key]
