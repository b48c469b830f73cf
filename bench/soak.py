"""Soak run (not in CI): random designs verified like tests/test_random_designs.py.

    python bench/soak.py --minutes 10 [--seed N] [--no-vhdl] [--vhdl-mutants N] [--json FILE]

Draws designs from tests/strategies.py (a plain seeded random generator, the same
distribution as the hypothesis strategy) until the time is up; per accepted design: the
model's error bound and node ranges, the C (gcc) on the full stream, the node-per-cycle
VHDL (GHDL) on the cut stream and, with Icarus present, the shared-mac core in VHDL and
Verilog on its cuts, against the bit-true engine. Then the emitted sources are mutated: each
coefficient literal of the C, +1 and -1, and ``--vhdl-mutants`` of the VHDL (drawn; GHDL
is slow), edited in the text (tests/source_mutants.py). Each must fail the regeneration
check (``verify``'s ``sources`` target, naming the file and line), and on the vectors
alone the tools must do what the model says: the C run on the whole stream mismatches at
the model's first differing sample, the VHDL run up to that sample mismatches there; a
mutant the model proves equivalent or the search left alive must pass (it is counted).
Prints designs, samples per target, mismatches (must be 0), refusals, the largest
measured/bound ratios and the mutation counts. Exit code 1 on any mismatch or broken
property.
"""

from __future__ import annotations

import argparse
import json
import random
import shutil
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nrcgen.verify import mutation, vectors  # noqa: E402
from nrcgen.verify.tools import TargetResult, verify_c, verify_sources, verify_vhdl  # noqa: E402
from tests import source_mutants  # noqa: E402
from tests.strategies import random_design  # noqa: E402
from tests.test_random_designs import (  # noqa: E402
    KNOWN_ISSUE,
    HardwareRun,
    ModelRun,
    hardware_data,
    hardware_run,
    model_problems,
    model_run,
    run_target,
    write_sources,
)


def _tool_result(
    run: ModelRun, target: str, path: str, text: str, first: int | None, root: Path
) -> TargetResult:
    """The edited source run with its tool on the design's vectors (C: the whole stream;
    VHDL: up to the model's first differing sample, or the cut stream)."""
    built = vectors.build_stimulus(run.fixed)
    original = mutation.batch([mutation.schedule(run.fixed)])
    command, _ = original.run(built.reference, built.measured)
    expected = [int(v) for v in command[0]]
    if target == "c":
        reference, measured, codes = built.reference, built.measured, expected
    elif first is not None:
        stop = first + 1
        reference, measured, codes = built.reference[:stop], built.measured[:stop], expected[:stop]
    else:
        reference, measured, codes = run.cut
    stimulus, expected_file = write_sources(run, root, reference, measured, codes)
    (root / path).write_text(text)
    name = run.fixed.design.name
    if target == "c":
        return verify_c(root, name, stimulus, codes)
    return verify_vhdl(root, name, stimulus, expected_file, len(codes))


def mutation_checks(run: ModelRun, rng: random.Random, vhdl_mutants: int) -> dict[str, Any]:
    """Each coefficient literal of the C (+1, -1) and ``vhdl_mutants`` of the VHDL, edited:
    caught by the regeneration check, and by the vectors alone where the model says so."""
    coverage = vectors.build_stimulus(run.fixed).mutation
    assert coverage is not None
    equivalent = {name for name, _ in coverage.equivalent}
    found = [m for m in mutation.mutants(run.fixed) if m.kind == "code" and "exact" not in m.what]
    chosen = [("c", m) for m in found]
    chosen += [("vhdl", m) for m in rng.sample(found, min(vhdl_mutants, len(found)))]
    out: dict[str, Any] = {
        "edits": Counter(),
        "by_regeneration": 0,
        "by_vectors": Counter(),
        "alive": 0,
        "failures": [],
    }
    for target, m in chosen:
        path, text, line = source_mutants.edit(run.files, run.fixed, m, target)
        out["edits"][target] += 1
        first = coverage.first.get(m.name)
        with tempfile.TemporaryDirectory(prefix="nrcgen-soak-") as tmp:
            root = Path(tmp)
            write_sources(run, root, [], [], [])
            (root / path).write_text(text)
            sources = verify_sources(root, run.files)
            where = sources.first_mismatch or {}
            if not sources.passed and (where.get("file"), where.get("line")) == (path, line):
                out["by_regeneration"] += 1
            else:
                out["failures"].append(f"{m.name} ({target}): {sources.summary()}")
            result = _tool_result(run, target, path, text, first, root)
        if first is not None:
            if not result.passed and (result.first_mismatch or {}).get("sample") == first:
                out["by_vectors"][target] += 1
            else:
                out["failures"].append(
                    f"{m.name} ({target}): the model differs first at {first}; {result.summary()}"
                )
        else:  # equivalent, or the search left it: the tool must agree (its samples pass)
            out["alive"] += 1
            if not result.passed:
                kind = "equivalent" if m.name in equivalent else "not killed"
                out["failures"].append(f"{m.name} ({target}) is {kind}, but {result.summary()}")
    return out


def soak(minutes: float, seed: int, vhdl: bool, vhdl_mutants: int = 2) -> dict[str, Any]:
    """Verify random designs for ``minutes``; the tallies as a JSON-friendly dict."""
    rng = random.Random(seed)
    deadline = time.monotonic() + 60.0 * minutes
    # the run's own files are node-per-cycle (the VHDL whose literals are edited); the
    # shared-mac is verified in both languages from its own render
    shared = ["vhdl[shared-mac]", "verilog[shared-mac]"] if shutil.which("iverilog") else []
    targets = ["c", "vhdl", *shared] if vhdl else ["c"]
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
        "mutants": {"killed": 0, "total": 0, "equivalent": 0},
        "source_edits": Counter(),
        "caught_by_regeneration": 0,
        "caught_by_vectors": Counter(),
        "passing_as_the_model_says": 0,
        "mutation_failures": [],
    }
    while time.monotonic() < deadline:
        data = hardware_data(random_design(rng), "node-per-cycle")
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
        mac = hardware_run(data, "shared-mac") if shared else None
        for target in targets:
            if "[" in target and not isinstance(mac, HardwareRun):
                stats["refusals"][f"shared-mac: {mac}"] += 1
                continue
            hardware = mac if isinstance(mac, HardwareRun) and "[" in target else None
            result = run_target(run, target, hardware)
            if result.passed:
                stats["samples"][target] += result.samples
            else:
                stats["mismatches"].append({"design": data, "result": result.summary()})
                print(f"MISMATCH {result.summary()} for {json.dumps(data)}", flush=True)
        if run.mutation is not None:
            stats["mutants"]["killed"] += run.mutation.killed
            stats["mutants"]["total"] += run.mutation.total
            stats["mutants"]["equivalent"] += len(run.mutation.equivalent)
            checked = mutation_checks(run, rng, vhdl_mutants if vhdl else 0)
            stats["source_edits"].update(checked["edits"])
            stats["caught_by_regeneration"] += checked["by_regeneration"]
            stats["caught_by_vectors"].update(checked["by_vectors"])
            stats["passing_as_the_model_says"] += checked["alive"]
            for failure in checked["failures"]:
                stats["mutation_failures"].append({"design": data, "failure": failure})
                print(f"MUTANT {failure} for {json.dumps(data)}", flush=True)
        if stats["designs"] % 10 == 0:
            print(f"... {stats['designs']} designs", flush=True)
    stats["refusals"] = dict(stats["refusals"])
    stats["source_edits"] = dict(stats["source_edits"])
    stats["caught_by_vectors"] = dict(stats["caught_by_vectors"])
    return stats


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--seed", type=int, default=None, help="default: from the clock")
    parser.add_argument("--no-vhdl", action="store_true", help="C only (no GHDL)")
    parser.add_argument(
        "--vhdl-mutants", type=int, default=2, help="VHDL coefficient edits per design"
    )
    parser.add_argument("--json", type=Path, default=None, help="write the tallies here")
    args = parser.parse_args(argv)
    if shutil.which("cc") is None or (not args.no_vhdl and shutil.which("ghdl") is None):
        parser.error("needs cc (and ghdl unless --no-vhdl)")
    seed = args.seed if args.seed is not None else int(time.time())
    start = time.monotonic()
    stats = soak(args.minutes, seed, not args.no_vhdl, args.vhdl_mutants)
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
    m = stats["mutants"]
    print(
        f"model mutants killed by the vectors: {m['killed']} of {m['total']} "
        f"({m['equivalent']} more proven equivalent)"
    )
    edits = ", ".join(f"{k} {v}" for k, v in stats["source_edits"].items()) or "none"
    by_vectors = ", ".join(f"{k} {v}" for k, v in stats["caught_by_vectors"].items()) or "none"
    print(
        f"coefficient literals edited: {edits}; caught by regeneration: "
        f"{stats['caught_by_regeneration']}; by the vectors alone: {by_vectors}; passing as "
        f"the model says (equivalent or not killed): {stats['passing_as_the_model_says']}"
    )
    print(f"mutation failures: {len(stats['mutation_failures'])}")
    if args.json:
        args.json.write_text(json.dumps(stats, indent=1, default=str))
    failed = stats["mismatches"] or stats["property_failures"] or stats["mutation_failures"]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
