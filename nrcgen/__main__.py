"""``python -m nrcgen`` and the ``nrcgen`` command (:func:`entry`)."""

from __future__ import annotations

import sys


def entry() -> int:
    """:func:`nrcgen.cli.main`; Ctrl-C while it loads (numpy, scipy: about a second) is the
    same one line and exit code as later (``cli.EXIT_INTERRUPTED``)."""
    try:
        from nrcgen.cli import main
    except KeyboardInterrupt:
        sys.stderr.write("nrcgen: interrupted\n")
        return 130
    return main()


if __name__ == "__main__":
    raise SystemExit(entry())
