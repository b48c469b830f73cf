"""The one exception hierarchy of nrcgen; the CLI catches NrcgenError only."""

from __future__ import annotations


class NrcgenError(Exception):
    """Base of every error nrcgen reports to a user as one line (exit code 2)."""


class DesignError(NrcgenError, ValueError):
    """The design file is unreadable, malformed or describes a design nrcgen refuses."""


class QuantizationError(NrcgenError):
    """A fixed-point format cannot represent the design (range, budget, word limits)."""


class VerificationError(NrcgenError):
    """Generated code disagrees with the bit-true model, or a tool needed to check it failed."""


class CacheError(NrcgenError, OSError):
    """No cache directory can be used or made (an OSError too: a cache that callers can do
    without, as the compiled templates, is passed over as before)."""
