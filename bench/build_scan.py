"""Build scan (not in CI): random designs through every stage of ``nrcgen build``.

    python bench/build_scan.py [--designs 300] [--seed 21] [--json FILE]

Draws designs from tests/strategies.py (the soak's seeded generator) and runs
``build.build_files`` on each (analysis, code, vectors, closed loop, limit cycles, every
figure, the reports) with warnings as errors. A design is built, refused (DesignError or
QuantizationError: the one-line reason a user gets, grouped by its field) or crashed (any
other exception, grouped by type and the line it came from). Exit code 1 on any crash;
``--json`` writes the first design of each crash group, for a regression test.
"""

from __future__ import annotations

import argparse
import json
import random
import re
import sys
import time
import traceback
import warnings
from collections import Counter
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nrcgen.build import build_files  # noqa: E402
from nrcgen.errors import DesignError, QuantizationError  # noqa: E402
from tests.conftest import design_from  # noqa: E402
from tests.strategies import random_design  # noqa: E402


def refusal_group(message: str) -> str:
    """A refusal's field and the start of its reason, numbers left out (one group per
    kind of refusal, not per design)."""
    return re.sub(r"[-+]?\d[\d.e+-]*", "N", message)[:70]


def scan(designs: int, seed: int) -> dict[str, Any]:
    """Build ``designs`` random designs; tallies of built, refused and crashed."""
    rng = random.Random(seed)
    built = 0
    refused: Counter[str] = Counter()
    crashed: Counter[str] = Counter()
    examples: dict[str, dict[str, Any]] = {}
    for index in range(designs):
        data = random_design(rng, f"scan{index}")
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                build_files(design_from(data))
                built += 1
            except (DesignError, QuantizationError) as exc:
                refused[refusal_group(str(exc))] += 1
            except Exception as exc:  # noqa: BLE001 - a crash is what this looks for
                where = traceback.extract_tb(exc.__traceback__)[-1]
                place = f"{Path(where.filename).name}:{where.lineno}"
                key = f"{type(exc).__name__}: {str(exc)[:60]} ({place})"
                crashed[key] += 1
                examples.setdefault(key, data)
                print(f"CRASH {key} for {json.dumps(data)}", flush=True)
    return {
        "seed": seed,
        "designs": designs,
        "built": built,
        "refused": dict(refused),
        "crashed": dict(crashed),
        "examples": examples,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--designs", type=int, default=300)
    parser.add_argument("--seed", type=int, default=None, help="default: from the clock")
    parser.add_argument("--json", type=Path, default=None, help="the crashing designs")
    args = parser.parse_args(argv)
    seed = args.seed if args.seed is not None else int(time.time())
    start = time.monotonic()
    result = scan(args.designs, seed)
    print(f"seed {seed}, {time.monotonic() - start:.0f} s, {result['designs']} designs")
    print(f"built: {result['built']}")
    print(f"refused: {sum(result['refused'].values())}")
    for reason, count in sorted(result["refused"].items(), key=lambda kv: -kv[1]):
        print(f"  {count:4d}  {reason}")
    print(f"crashed: {sum(result['crashed'].values())}")
    for reason, count in sorted(result["crashed"].items()):
        print(f"  {count:4d}  {reason}")
    if args.json:
        args.json.write_text(json.dumps(result["examples"], indent=1))
    return 1 if result["crashed"] else 0


if __name__ == "__main__":
    sys.exit(main())
