"""Soak run (not in CI): random designs verified like tests/test_random_designs.py.

    python bench/soak.py --minutes 10 [--seed N] [--no-vhdl] [--json FILE]

Draws designs from tests/strategies.py (a plain seeded random generator, the same
distribution as the hypothesis strategy) until the time is up; per accepted design: the
model's error bound and node ranges, the C (gcc) on the full stream and the VHDL (GHDL) on
the cut stream, against the bit-true engine. Prints designs, samples per target,
mismatches (must be 0), refusals and the largest measured/bound ratios. Exit code 1 on
any mismatch or broken property.
"""

from __future__ import annotations

import argparse
import json
import random
import shutil
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.strategies import random_design  # noqa: E402
from tests.test_random_designs import (  # noqa: E402
    KNOWN_ISSUE,
    ModelRun,
    model_problems,
    model_run,
    run_target,
)


def soak(minutes: float, seed: int, vhdl: bool) -> dict[str, Any]:
    """Verify random designs for ``minutes``; the tallies as a JSON-friendly dict."""
    rng = random.Random(seed)
    deadline = time.monotonic() + 60.0 * minutes
    targets = ["c", "vhdl"] if vhdl else ["c"]
    stats: dict[str, Any] = {
        "seed": seed,
        "drawn": 0,
        "designs": 0,
        "samples": {"model": 0, **dict.fromkeys(targets, 0)},
        "mismatches": [],
        "property_failures": [],
        "refusals": Counter(),
        "known_issue_skips": 0,
        "max_error_ratio": 0.0,
        "max_range_ratio": 0.0,
        "max_range_node": "",
    }
    while time.monotonic() < deadline:
        data = random_design(rng)
        stats["drawn"] += 1
        run = model_run(data)
        if not isinstance(run, ModelRun):
            stats["refusals"][run] += 1
            continue
        stats["designs"] += 1
        stats["samples"]["model"] += len(run.expected)
        problems = model_problems(run)
        if problems:
            stats["property_failures"].append({"design": data, "problems": problems})
        stats["max_error_ratio"] = max(stats["max_error_ratio"], run.error_ratio)
        free = {k: v for k, v in run.range_ratios.items() if k not in run.clamped}
        node, ratio = max(free.items(), key=lambda kv: kv[1])
        if ratio > stats["max_range_ratio"]:
            stats["max_range_ratio"], stats["max_range_node"] = ratio, node
        if run.finer_nodes:  # the case of the fixed shift bug: counted, and verified
            stats["known_issue_skips"] += 1
        for target in targets:
            result = run_target(run, target)
            if result.passed:
                stats["samples"][target] += result.samples
            else:
                stats["mismatches"].append({"design": data, "result": result.summary()})
                print(f"MISMATCH {result.summary()} for {json.dumps(data)}", flush=True)
        if stats["designs"] % 10 == 0:
            print(f"... {stats['designs']} designs", flush=True)
    stats["refusals"] = dict(stats["refusals"])
    return stats


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--seed", type=int, default=None, help="default: from the clock")
    parser.add_argument("--no-vhdl", action="store_true", help="C only (no GHDL)")
    parser.add_argument("--json", type=Path, default=None, help="write the tallies here")
    args = parser.parse_args(argv)
    if shutil.which("cc") is None or (not args.no_vhdl and shutil.which("ghdl") is None):
        parser.error("needs cc (and ghdl unless --no-vhdl)")
    seed = args.seed if args.seed is not None else int(time.time())
    start = time.monotonic()
    stats = soak(args.minutes, seed, not args.no_vhdl)
    elapsed = time.monotonic() - start
    refused = sum(stats["refusals"].values())
    print(f"seed {seed}, {elapsed:.0f} s")
    print(f"designs: {stats['designs']} verified of {stats['drawn']} drawn; {refused} refused")
    for reason, count in sorted(stats["refusals"].items()):
        print(f"  refused: {reason}: {count}")
    if stats["known_issue_skips"]:
        print(f"  with a {KNOWN_ISSUE}: {stats['known_issue_skips']} (verified like the rest)")
    print("samples: " + ", ".join(f"{k} {v}" for k, v in stats["samples"].items()))
    print(f"mismatches: {len(stats['mismatches'])}")
    print(f"property failures: {len(stats['property_failures'])}")
    print(f"max |u_fixed - u_float| / bound: {stats['max_error_ratio']:.6f}")
    print(
        f"max node peak / proven range (clamped integrators excluded): "
        f"{stats['max_range_ratio']:.9f} ({stats['max_range_node']})"
    )
    if args.json:
        args.json.write_text(json.dumps(stats, indent=1, default=str))
    return 1 if stats["mismatches"] or stats["property_failures"] else 0


if __name__ == "__main__":
    sys.exit(main())
