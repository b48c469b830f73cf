"""The design file: its schema (:mod:`nrcgen.design.schema`) and reading it
(:func:`load_design`, :func:`parse_design`: one-line errors, bounded work)."""

from __future__ import annotations

from nrcgen.design._loader import load_design, parse_design
from nrcgen.design.schema import Design

__all__ = ["Design", "load_design", "parse_design"]
