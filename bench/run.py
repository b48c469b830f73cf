"""nrcgen benchmark (issue 7): throughput ratios, build/verify/closed-loop cost, scaling.

Run from anywhere: ``python bench/run.py`` (``--quick`` for a shorter run, ``--profile`` to
print a cProfile of the reference engine). Not part of the test suite. See bench/README.md.
"""

from __future__ import annotations

import argparse
import copy
import cProfile
import io
import os
import pstats
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nrcgen.build import build_files  # noqa: E402
from nrcgen.codegen import arithmetic, render  # noqa: E402
from nrcgen.controller.sections import discretize  # noqa: E402
from nrcgen.design import load_design, parse_design  # noqa: E402
from nrcgen.fixed.design_analysis import analyze_design  # noqa: E402
from nrcgen.fixed.quantize import FixedDesign, quantize  # noqa: E402
from nrcgen.sim import native  # noqa: E402
from nrcgen.sim.closedloop import default_amplitude, simulate_closed_loop  # noqa: E402
from nrcgen.sim.engine import BitTrueStepper, simulate_bittrue  # noqa: E402
from nrcgen.verify import vectors  # noqa: E402

EXAMPLE = ROOT / "examples" / "p621_nrc.yaml"
SHARED_PEER = Path(__file__).resolve().parents[2] / "shared" / "bench" / "fxpmath_peer.py"
C_SAMPLES = 2_000_000
CLOSED_LOOP_SAMPLES = 33_333

TIMING_HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "{name}.h"

/* argv[1]: int32 pairs (reference, measured); argv[2]: repeats. Prints checksum, seconds. */
int main(int argc, char **argv)
{{
    FILE *f = fopen(argv[1], "rb");
    long n, i, k, repeats = argc > 2 ? atol(argv[2]) : 1;
    int32_t *v;
    int64_t sum = 0;
    struct timespec t0, t1;
    {name}_state_t s;
    fseek(f, 0, SEEK_END);
    n = ftell(f) / 8;
    rewind(f);
    v = malloc((size_t)n * 8);
    if (fread(v, 8, (size_t)n, f) != (size_t)n) return 2;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (k = 0; k < repeats; k++) {{
        {name}_init(&s);
        for (i = 0; i < n; i++) sum += {name}_step(&s, v[2 * i], v[2 * i + 1]);
    }}
    clock_gettime(CLOCK_MONOTONIC, &t1);
    printf("%lld %ld %.9f\n", (long long)sum, n * repeats,
           (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec));
    return 0;
}}
"""

PEER = r"""
import sys, time
import numpy as np
from fxpmath import Fxp

N = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
cfg = dict(signed=True, n_word=32, n_frac=24, rounding='around', overflow='saturate')
sections = [([0.28, -1.0], [1.0, -0.28]), ([1.0, -0.99], [1.0, -1.0]),
            ([0.95, -1.8, 0.95], [1.0, -1.8, 0.9]), ([0.97, -1.5, 0.97], [1.0, -1.5, 0.95]),
            ([0.3, 0.3], [1.0, -0.4])]
secs = []
for b, a in sections:
    secs.append(([Fxp(v, **cfg) for v in b], [Fxp(v, **cfg) for v in a[1:]],
                 [Fxp(0, **cfg) for _ in b[1:]], [Fxp(0, **cfg) for _ in a[1:]]))
x = np.sin(2 * np.pi * 100 * np.arange(N) * 30e-6) * 0.5
t0 = time.perf_counter()
out = []
for n in range(N):
    v = Fxp(x[n], **cfg)
    for b, a, xs, ys in secs:
        acc = b[0] * v
        for bi, xi in zip(b[1:], xs):
            acc = acc + bi * xi
        for ai, yi in zip(a, ys):
            acc = acc - ai * yi
        y = Fxp(acc, **cfg)
        xs.insert(0, v); xs.pop(); ys.insert(0, y); ys.pop()
        v = y
    out.append(float(v))
dt = time.perf_counter() - t0
print(f"fxpmath peer: {N} samples in {dt:.3f} s = {N/dt:.0f} samples/s")
"""


# ---------------------------------------------------------------------------------------
# helpers


def best_of(fn: Callable[[], object], repeats: int) -> float:
    """The fastest of ``repeats`` wall times of ``fn()`` (s)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


_RUSAGE_WRAPPER = (
    "import resource, subprocess, sys, time\n"
    "cmd, io = sys.argv[1:], {}\n"
    "if cmd[0] == '--io':\n"
    "    io = {'stdin': open(cmd[1], 'rb'), 'stdout': open(cmd[2], 'wb')}\n"
    "    cmd = cmd[3:]\n"
    "t0 = time.perf_counter()\n"
    "code = subprocess.run(cmd, **io).returncode\n"
    "wall = time.perf_counter() - t0\n"
    "peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss\n"
    "print(f'@@rusage {wall:.6f} {peak} {code}')\n"
)


def run_child(
    cmd: list[str], cwd: Path, stdin: Path | None = None, stdout: Path | None = None
) -> tuple[float, float, int, str]:
    """(wall s, peak RSS MiB, exit code, output) of one child process.

    The child is started by a small wrapper process that reports getrusage(RUSAGE_CHILDREN):
    on Linux ru_maxrss survives exec, so a child forked straight from this (large) process
    would report at least this process's RSS. ``stdin``/``stdout``: files the child reads
    and writes instead of the pipe (both or neither).
    """
    io = ["--io", str(stdin), str(stdout)] if stdin is not None and stdout is not None else []
    done = subprocess.run(
        [sys.executable, "-c", _RUSAGE_WRAPPER, *io, *cmd],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        check=False,
    )
    text = done.stdout.decode("utf-8", "replace")
    match = re.search(r"@@rusage ([\d.]+) (\d+) (-?\d+)", text)
    if match is None:
        return float("nan"), float("nan"), done.returncode, text
    wall, peak, code = float(match.group(1)), int(match.group(2)), int(match.group(3))
    return wall, peak / 1024.0, code, text[: match.start()]  # ru_maxrss: KiB (Linux)


def tiled(fixed: FixedDesign, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The build vectors repeated to ``n`` samples (int32 arrays)."""
    reference, measured = vectors.stimulus(fixed)
    reps = -(-n // len(reference))
    ref = np.tile(np.asarray(reference, dtype=np.int32), reps)[:n]
    meas = np.tile(np.asarray(measured, dtype=np.int32), reps)[:n]
    return ref, meas


def rate(samples: int, seconds: float) -> float:
    return samples / seconds if seconds > 0 else float("inf")


def fmt_rate(value: float) -> str:
    return f"{value:,.0f}"


def fmt_ratio(value: float) -> str:
    if value >= 100:
        return f"{value:,.0f}x"
    if value >= 0.01:
        return f"{value:.3g}x"
    return f"1/{1 / value:,.0f}"


# ---------------------------------------------------------------------------------------
# measurements


def compiled_c(fixed: FixedDesign, work: Path) -> dict[str, float]:
    """Samples/s of the emitted C at -O2: in-process timing harness, and its own harness."""
    cc = native.compiler()
    name = fixed.design.name
    for rel, text in render(fixed).items():
        if rel.startswith("c/"):
            (work / Path(rel).name).write_text(text, encoding="utf-8")
    (work / "timing.c").write_text(TIMING_HARNESS.format(name=name), encoding="utf-8")
    flags = ["-std=c99", "-O2"]
    subprocess.run([cc, *flags, "-o", "timing", "timing.c", f"{name}.c"], cwd=work, check=True)
    subprocess.run(
        [cc, *flags, "-o", "harness", f"{name}_main.c", f"{name}.c"], cwd=work, check=True
    )
    ref, meas = tiled(fixed, C_SAMPLES)
    np.column_stack([ref, meas]).astype("<i4").tofile(work / "vectors.bin")
    best = float("inf")
    for _ in range(3):
        line = subprocess.run(
            ["./timing", "vectors.bin", "3"], cwd=work, capture_output=True, check=True, text=True
        ).stdout.split()
        best = min(best, float(line[2]) / int(line[1]))
    text_file = work / "vectors.txt"
    text_file.write_text(vectors.format_vectors(ref.tolist(), meas.tolist()), encoding="utf-8")
    one = work / "one.txt"
    one.write_text("0 0\n", encoding="utf-8")

    def harness(path: Path) -> float:
        with path.open("rb") as stdin:
            t0 = time.perf_counter()
            subprocess.run(
                ["./harness"], cwd=work, stdin=stdin, stdout=subprocess.DEVNULL, check=True
            )
            return time.perf_counter() - t0

    startup = min(harness(one) for _ in range(3))
    full = min(harness(text_file) for _ in range(2))
    return {
        "timing": 1.0 / best,
        "harness": rate(C_SAMPLES, max(full - startup, 1e-9)),
        "harness_startup_s": startup,
    }


def peer_rate(samples: int) -> tuple[float, str]:
    """fxpmath peer samples/s (the shared script, or the same peer inline)."""
    if SHARED_PEER.is_file():
        cmd, source = [sys.executable, str(SHARED_PEER), str(samples)], str(SHARED_PEER)
    else:
        cmd, source = [sys.executable, "-c", PEER, str(samples)], "inline copy"
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    match = re.search(r"= (\d+) samples/s", out)
    if match is None:
        raise RuntimeError(f"fxpmath peer printed {out!r}")
    return float(match.group(1)), source


def throughput(fixed: FixedDesign, peer_samples: int, work: Path) -> list[tuple[str, float, str]]:
    """Rows (engine, samples/s, note) for the example."""
    c = compiled_c(fixed, work)
    n_ref = 30_000
    ref, meas = tiled(fixed, n_ref)
    ref_list, meas_list = ref.tolist(), meas.tolist()
    t_ref = best_of(lambda: simulate_bittrue(fixed, ref_list, meas_list), 2)
    native.simulate_fast(fixed, ref[:10], meas[:10])  # compile / load once
    big_ref, big_meas = tiled(fixed, C_SAMPLES)
    t_fast = best_of(lambda: native.simulate_fast(fixed, big_ref, big_meas), 3)
    peer, source = peer_rate(peer_samples)
    return [
        ("compiled C -O2 (timing harness)", c["timing"], "in-process loop, 3x2e6 samples"),
        (
            "compiled C -O2 (its own harness)",
            c["harness"],
            f"text stdin/stdout, 2e6 samples, minus {c['harness_startup_s'] * 1e3:.1f} ms startup",
        ),
        ("fast engine (ctypes)", rate(C_SAMPLES, t_fast), "2e6 samples, incl. input checks"),
        ("reference engine (Python ints)", rate(n_ref, t_ref), f"{n_ref} samples"),
        ("fxpmath peer (5 sections)", peer, f"{peer_samples} samples, {source}"),
    ]


def build_verify_closed_loop(work: Path) -> list[tuple[str, float, float, str]]:
    """Rows (what, wall s, peak RSS MiB, note) of the build, the verify, the closed loop."""
    out_dir = work / "build"
    rows = []
    wall, rss, code, text = run_child(
        [sys.executable, "-m", "nrcgen", "build", str(EXAMPLE), "-o", str(out_dir)], ROOT
    )
    rows.append(("nrcgen build", wall, rss, f"exit {code} (child process)"))
    if code != 0:
        print(text)
    wall, rss, code, text = run_child(
        [sys.executable, "-m", "nrcgen", "verify", str(out_dir / "p621_nrc")], ROOT
    )
    summary = "; ".join(line for line in text.splitlines() if "samples" in line)
    rows.append(("nrcgen verify", wall, rss, f"exit {code}: {summary}"))
    script = (
        "import time, numpy as np\n"
        "from nrcgen.design.schema import load_design\n"
        "from nrcgen.fixed.quantize import quantize\n"
        "from nrcgen.sim.closedloop import default_amplitude, simulate_closed_loop\n"
        f"f = quantize(discretize(load_design({str(EXAMPLE)!r})))\n"
        f"n = {CLOSED_LOOP_SAMPLES}\n"
        "r = default_amplitude(f) * np.sin(2 * np.pi * 100 * np.arange(n) * "
        "f.design.sample_time_s)\n"
        "t0 = time.perf_counter(); simulate_closed_loop(f, r, 'bittrue')\n"
        "print(f'loop {time.perf_counter() - t0:.6f}')\n"
        "t0 = time.perf_counter()\n"
        "simulate_closed_loop(f, r, 'bittrue', implementation='reference')\n"
        "print(f'reference {time.perf_counter() - t0:.6f}')\n"
    )
    wall, rss, code, text = run_child([sys.executable, "-c", script], ROOT)
    found = {key: re.search(rf"{key} ([\d.]+)", text) for key in ("loop", "reference")}
    seconds = {key: float(m.group(1)) if m else float("nan") for key, m in found.items()}
    rows.append(
        (
            "closed loop 1 s, bit-true (default)",
            seconds["loop"],
            rss,
            f"{CLOSED_LOOP_SAMPLES} samples, C loop kernel (incl. loading it); "
            f"child wall {wall:.2f} s incl. imports and the next row",
        )
    )
    rows.append(
        (
            "closed loop 1 s, bit-true (reference)",
            seconds["reference"],
            rss,
            "the same loop in Python (BitTrueStepper + ZohPlant), identical results",
        )
    )
    return rows


SIMULATE_SAMPLES = (300_000, 3_000_000)


def simulate_cost(fixed: FixedDesign, work: Path) -> list[tuple[int, float, float, float, float]]:
    """Per record length of :data:`SIMULATE_SAMPLES`: (samples, ``nrcgen simulate`` wall s
    and peak RSS MiB, the emitted C harness's wall s and peak RSS MiB) on one text file
    (the build vectors tiled), each a child process; their outputs must be identical."""
    cc = native.compiler()
    name = fixed.design.name
    c_dir = work / "simulate-c"
    c_dir.mkdir()
    for rel, text in render(fixed).items():
        if rel.startswith("c/"):
            (c_dir / Path(rel).name).write_text(text, encoding="utf-8")
    harness = c_dir / "harness"
    subprocess.run(
        [cc, "-std=c99", "-O2", "-o", str(harness), f"{name}_main.c", f"{name}.c"],
        cwd=c_dir,
        check=True,
    )
    rows = []
    for n in SIMULATE_SAMPLES:
        ref, meas = tiled(fixed, n)
        stimulus = work / f"simulate-{n}.txt"
        stimulus.write_text(vectors.format_vectors(ref.tolist(), meas.tolist()), encoding="utf-8")
        del ref, meas
        ours, theirs = work / f"simulate-{n}.out", work / f"harness-{n}.out"
        cmd = [sys.executable, "-m", "nrcgen", "simulate", str(EXAMPLE)]
        wall, rss, code, text = run_child(
            [*cmd, "--stimulus", str(stimulus), "--output", str(ours)], ROOT
        )
        if code != 0:
            raise RuntimeError(f"nrcgen simulate failed: {text}")
        c_wall, c_rss, code, text = run_child([str(harness)], c_dir, stimulus, theirs)
        if code != 0:
            raise RuntimeError(f"the C harness failed: {text}")
        if ours.read_bytes() != theirs.read_bytes():
            raise RuntimeError(f"nrcgen simulate and the C harness differ on {n} samples")
        rows.append((n, wall, rss, c_wall, c_rss))
        for path in (stimulus, ours, theirs):
            path.unlink()
    return rows


def sample_scaling(fixed: FixedDesign, quick: bool) -> list[tuple[int, float | None, float]]:
    """(samples, reference samples/s or None, fast samples/s) for 10^3..10^6."""
    rows = []
    top = 5 if quick else 6
    for exponent in range(3, top + 1):
        n = 10**exponent
        ref, meas = tiled(fixed, n)
        fast = rate(n, best_of(lambda r=ref, m=meas: native.simulate_fast(fixed, r, m), 3))
        slow = None
        if exponent <= (4 if quick else 5):
            rl, ml = ref.tolist(), meas.tolist()
            slow = rate(n, best_of(lambda r=rl, m=ml: simulate_bittrue(fixed, r, m), 1))
        rows.append((n, slow, fast))
    return rows


def peak_bytes(fn: Callable[[], object]) -> int:
    """Peak of the memory ``fn`` allocates (tracemalloc: Python objects and numpy arrays)."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _streamed(fixed: FixedDesign, reference: list[int], measured: list[int]) -> None:
    """The reference engine one sample at a time, keeping nothing (a streaming user)."""
    stepper = BitTrueStepper(fixed)
    for r_code, y_code in zip(reference, measured, strict=True):
        stepper.step(r_code, y_code, False)


def memory_scaling(fixed: FixedDesign, quick: bool) -> list[tuple[int, dict[str, int | None]]]:
    """Per record length, the peak bytes of: the fast engine (the command codes kept), the
    closed-loop kernel keeping its outputs and the last 1,000 node traces, the same with
    every node trace, and the reference stepper streaming (nothing kept)."""
    rows = []
    top = 5 if quick else 6
    warm_ref, warm_meas = tiled(fixed, 100)  # load the kernels before measuring
    native.simulate_fast(fixed, warm_ref, warm_meas)
    native.kernel_bittrue_loop(fixed, np.zeros(100, dtype=np.int32), trace=True)
    for exponent in range(4, top + 1):
        n = 10**exponent
        ref, meas = tiled(fixed, n)
        zeros = np.zeros(n, dtype=np.int32)
        row: dict[str, int | None] = {
            "fast engine": peak_bytes(lambda r=ref, m=meas: native.simulate_fast(fixed, r, m)),
            "loop, last 1000 traces": peak_bytes(
                lambda z=zeros: native.kernel_bittrue_loop(fixed, z, trace=True, trace_last=1000)
            ),
            "loop, every trace": peak_bytes(
                lambda z=zeros: native.kernel_bittrue_loop(fixed, z, trace=True)
            ),
            "streaming stepper": None,
        }
        if exponent <= 5:
            rl, ml = ref.tolist(), meas.tolist()
            row["streaming stepper"] = peak_bytes(lambda r=rl, m=ml: _streamed(fixed, r, m))
        rows.append((n, row))
    return rows


def notch_design(count: int) -> dict[str, Any]:
    data = yaml.safe_load(EXAMPLE.read_text(encoding="utf-8"))
    data = copy.deepcopy(data)
    freqs = np.linspace(1000.0, 8000.0, count) if count > 1 else [1000.0]
    data["tracking"]["notches"] = [{"freq_hz": float(f), "q_num": 1.1, "q_den": 1.0} for f in freqs]
    data["accept"] = {"unstable_inner_loop": True}
    return data


def section_scaling(counts: list[int]) -> list[tuple[int, int, float, float, float, str]]:
    """(notches, nodes, analyze s, render s, build s, note) for designs with ``count``
    notches; build s is ``build.build_files`` in this process (everything but imports and
    the write: vectors, closed loop, limit cycles, plots, reports)."""
    rows = []
    for count in counts:
        data = notch_design(count)
        note = ""
        try:
            design = parse_design(yaml.safe_dump(data, sort_keys=False), f"notches{count}.yaml")
            t0 = time.perf_counter()
            analysis = analyze_design(design)
            t1 = time.perf_counter()
            render(analysis.fixed)
            t2 = time.perf_counter()
            nodes = len(arithmetic(analysis.fixed).nodes)
            t3 = time.perf_counter()
            build_files(design)
            t4 = time.perf_counter()
            rows.append((count, nodes, t1 - t0, t2 - t1, t4 - t3, note))
        except Exception as exc:  # a refused design is a measurement too
            nan = float("nan")
            rows.append((count, 0, nan, nan, nan, f"refused: {exc}"[:70]))
    return rows


def profile_reference(fixed: FixedDesign, n: int = 20_000, top: int = 12) -> str:
    ref, meas = tiled(fixed, n)
    rl, ml = ref.tolist(), meas.tolist()
    prof = cProfile.Profile()
    prof.enable()
    simulate_bittrue(fixed, rl, ml)
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(top)
    return buf.getvalue()


# ---------------------------------------------------------------------------------------
# report


def hardware_rows() -> None:
    """Section 4: per example and architecture the synthesized counts, Fmax and the time
    synthesis takes (bench/hardware.py), and the issue-15 goals as ratios of this run."""
    sys.path.insert(0, str(ROOT / "bench"))
    from hardware import measure_examples, print_rows, ratios

    print(
        "\n4. Hardware (yosys synth_xilinx -family xc7; nextpnr-ecp5 --85k at the design's clock)"
    )
    rows = measure_examples()
    print_rows(rows, indent="   ")
    r = ratios(rows).get("p621_nrc")
    if r is not None:
        print("   goals (p621_nrc, shared-mac):")
        print(f"     DSP48E1 {r['dsp']} <= 4: {goal(r['dsp'] <= 4)}")
        lut, fmax, share = r["lut_ratio"], r["fmax_over_clock"], r["latency_share"]
        print(f"     LUT ratio to node-per-cycle {lut:.3f} <= 0.20: {goal(lut <= 0.20)}")
        print(f"     Fmax / clock {fmax:.2f} >= 1.5: {goal(fmax >= 1.5)}")
        print(f"     latency / sample period {share:.4f} <= 0.05: {goal(share <= 0.05)}")


def goal(ok: bool) -> str:
    return "MET" if ok else "NOT MET"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples and sections")
    parser.add_argument("--profile", action="store_true", help="cProfile the reference engine")
    parser.add_argument("--peer-samples", type=int, default=500)
    parser.add_argument(
        "--hardware",
        action="store_true",
        help="also section 4: synthesis of both architectures (bench/hardware.py; minutes)",
    )
    args = parser.parse_args(argv)
    if not native.available():
        print(f"bench: no C compiler ({native.compiler()}); the fast engine and C need one")
        return 2
    fixed = quantize(discretize(load_design(EXAMPLE)))
    cc = shutil.which(native.compiler())
    print(
        f"nrcgen bench: {EXAMPLE.name}, {len(fixed.program.nodes)} nodes, cc = {cc}, "
        f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs"
    )
    with tempfile.TemporaryDirectory(prefix="nrcgen-bench-") as tmp:
        work = Path(tmp)
        rows = throughput(fixed, args.peer_samples, work)
        c_rate = rows[0][1]
        rates = {r[0]: r[1] for r in rows}
        fast = rates["fast engine (ctypes)"]
        reference = rates["reference engine (Python ints)"]
        peer = rates["fxpmath peer (5 sections)"]
        print("\n1. Bit-true throughput, p621_nrc (ratio to compiled C = timing harness)")
        print(f"   {'engine':34} {'samples/s':>14} {'vs C':>10}  note")
        for label, value, note in rows:
            print(f"   {label:34} {fmt_rate(value):>14} {fmt_ratio(value / c_rate):>10}  {note}")
        print(
            f"   fast / fxpmath peer = {fast / peer:,.0f}x; reference / peer = "
            f"{reference / peer:,.0f}x; fast / reference = {fast / reference:,.0f}x"
        )
        print("   goals:")
        print(
            f"     fast >= 1/10 of compiled C       : {fmt_ratio(fast / c_rate):>10}  "
            f"{goal(fast >= c_rate / 10)}"
        )
        print(
            f"     fast >= 10,000x fxpmath peer     : {fast / peer:>9,.0f}x  "
            f"{goal(fast >= 10_000 * peer)}"
        )
        print(
            f"     reference >= 50,000 samples/s    : {fmt_rate(reference):>10}  "
            f"{goal(reference >= 50_000)}"
        )

        cost = build_verify_closed_loop(work)
        print("\n2. Cost of the commands (wall time, peak RSS of the child process)")
        print(f"   {'what':36} {'wall s':>8} {'peak MiB':>9}  note")
        for label, wall, rss, note in cost:
            print(f"   {label:36} {wall:8.2f} {rss:9.0f}  {note}")
        print("   goals:")
        print(
            f"     build <= 3 s                     : {cost[0][1]:8.2f} s  {goal(cost[0][1] <= 3)}"
        )
        print(
            f"     1 s closed loop <= 1 s           : {cost[2][1]:8.2f} s  {goal(cost[2][1] <= 1)}"
        )
        amplitude = default_amplitude(fixed)
        ref_values = amplitude * np.sin(
            2 * np.pi * 100 * np.arange(CLOSED_LOOP_SAMPLES) * fixed.design.sample_time_s
        )
        t_loop = best_of(lambda: simulate_closed_loop(fixed, ref_values, "bittrue"), 1)
        print(f"     (in this process: closed loop {t_loop:.2f} s)")

        print("\n2b. nrcgen simulate on a text stimulus file (child processes, same file)")
        print(
            f"   {'samples':>10} {'simulate s':>10} {'MiB':>6} {'C harness s':>11} {'MiB':>6}"
            f" {'C / simulate':>12}"
        )
        streamed = simulate_cost(fixed, work)
        for n, wall, rss, c_wall, c_rss in streamed:
            print(
                f"   {n:>10,} {wall:>10.2f} {rss:>6.0f} {c_wall:>11.2f} {c_rss:>6.1f}"
                f" {c_wall / wall:>12.3f}"
            )
        small, big = streamed[0], streamed[-1]
        print("   (the C harness: c/NAME.c + c/NAME_main.c, cc -std=c99 -O2; outputs identical)")
        print("   goals:")
        print(
            f"     speed >= 0.2 of the C harness    : {big[3] / big[1]:8.3f}      "
            f"{goal(big[3] / big[1] >= 0.2)}"
        )
        print(f"     peak RSS <= 150 MiB ({big[0]:,})  : {big[2]:8.0f} MiB  {goal(big[2] <= 150)}")
        print(
            f"     peak RSS constant in the length  : {small[2]:.0f} -> {big[2]:.0f} MiB  "
            f"{goal(big[2] <= 1.1 * small[2] + 5)}"
        )

    print("\n3a. Samples/s versus record length (build vectors tiled)")
    print(f"   {'samples':>10} {'reference':>12} {'fast':>14} {'fast/ref':>9}")
    for n, slow, fast_n in sample_scaling(fixed, args.quick):
        slow_text = fmt_rate(slow) if slow else "-"
        ratio = f"{fast_n / slow:,.0f}x" if slow else "-"
        print(f"   {n:>10,} {slow_text:>12} {fmt_rate(fast_n):>14} {ratio:>9}")

    print("\n3c. Memory versus record length (tracemalloc peak of the call; inputs excluded)")
    memory = memory_scaling(fixed, args.quick)
    kinds = list(memory[0][1])
    print(f"   {'samples':>10} " + " ".join(f"{kind:>24}" for kind in kinds))
    for n, row in memory:
        cells = []
        for kind in kinds:
            peak = row[kind]
            cells.append("-" if peak is None else f"{peak / 2**20:9.2f} MiB {peak / n:7.1f} B/s")
        print(f"   {n:>10,} " + " ".join(f"{cell:>24}" for cell in cells))
    first, last = memory[0], memory[-1]
    growth = {kind: (last[1][kind] or 0) / max(first[1][kind] or 1, 1) for kind in kinds}
    streamed = [row["streaming stepper"] for _, row in memory if row["streaming stepper"]]
    print("   (B/s: bytes per sample. Kept per sample: command int32 + ADC code int32 +")
    print(f"    position float64 = 16 B; a node trace row {8 * (len(fixed.nodes) + 2)} B)")
    print("   goal: memory linear in the samples only where outputs are kept:")
    print(
        f"     outputs kept (fast engine) grow {growth['fast engine']:,.0f}x over "
        f"{last[0] // first[0]:,}x the samples; streaming grows "
        f"{streamed[-1] / streamed[0]:.2f}x  "
        f"{goal(streamed[-1] <= 2 * streamed[0] and growth['fast engine'] > 10)}"
    )

    counts = [1, 2, 4, 8] if args.quick else [1, 2, 4, 6, 8, 12, 16]
    print("\n3b. Analysis, code generation and build time versus notches in the tracking section")
    print("    (in process: pipeline.analyze_design, codegen.render, and build.build_files:")
    print("    the whole build but imports and the write; one Bode plot more per notch)")
    print(f"   {'notches':>8} {'nodes':>6} {'analyze s':>10} {'render s':>9} {'build s':>8}  note")
    for count, nodes, t_an, t_render, t_build, note in section_scaling(counts):
        print(f"   {count:>8} {nodes:>6} {t_an:>10.2f} {t_render:>9.3f} {t_build:>8.2f}  {note}")

    if args.hardware:
        hardware_rows()
    if args.profile:
        print("\n4. cProfile of the reference engine (20,000 samples)")
        print(profile_reference(fixed))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
