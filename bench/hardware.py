"""Synthesized resource and timing figures of both architectures for the shipped examples.

``python bench/hardware.py [--target-mhz 60] [--json out.json]``: for each example and
architecture, the Verilog nrcgen emits, through :func:`nrcgen.verify.synth.synthesize`
(yosys ``synth_xilinx -family xc7``: cell counts; ``synth_ecp5`` + ``nextpnr-ecp5``: Fmax
after routing, at ``--target-mhz`` instead of the design's clock when given), one row per
design and architecture with the latency, and the ratios the issue's goals name
(shared-mac / node-per-cycle LUTs, Fmax / clock, latency / sample period), measured in
this one run. An example with coefficient banks gets a second row per architecture, its
datapath with bank 0 alone, and the ratios of the banks' core to it. Needs yosys and
nextpnr-ecp5 (or their yowasp- packages).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nrcgen.codegen import ARCHITECTURES, timing  # noqa: E402
from nrcgen.design import load_design  # noqa: E402
from nrcgen.fixed.banks import fixed_design  # noqa: E402
from nrcgen.verify.synth import synthesize  # noqa: E402


def measure(example: Path, target_mhz: float | None) -> list[dict[str, Any]]:
    design = load_design(example)
    if target_mhz is not None:  # place and route at another clock (the latency: the design's)
        hardware = design.hardware.model_copy(update={"clock_hz": target_mhz * 1e6})
        design = design.model_copy(update={"hardware": hardware})
    fixed = fixed_design(design)
    synthesis = synthesize(fixed)
    rows = []
    for architecture, figures in synthesis["architectures"].items():
        clocked = timing(fixed, architecture)
        row = {
            "design": design.name,
            "architecture": architecture,
            "banks": fixed.bank_count,
            "latency_cycles": clocked.latency_cycles,
            "latency_us": clocked.latency_s * 1e6,
            "share_percent": 100.0 * clocked.latency_cycles / clocked.cycles_per_sample,
            "clock_mhz": design.clock_hz / 1e6,
            "xc7": figures["xilinx"],
            "ecp5": figures["ecp5"],
        }
        rows.append(row)
        if "one_bank" in figures:  # coefficient banks: the same datapath with bank 0 alone
            alone = figures["one_bank"]
            rows.append(row | {"banks": 1, "xc7": alone["xilinx"], "ecp5": alone["ecp5"]})
    return rows


def print_rows(rows: list[dict[str, Any]], indent: str = "") -> None:
    """The table: one row per design and architecture (printed as each is measured)."""
    print(
        f"{indent}design        architecture    banks DSP  LUT    FF CARRY4 BRAM LUTRAM  Fmax MHz  "
        "cycles  us     share %  synth s  pnr s"
    )
    for row in rows:
        x, t = row["xc7"], row["ecp5"]
        print(
            f"{indent}{row['design']:13} {row['architecture']:15} {row['banks']:5} "
            f"{x['dsp48e1']:4} {x['lut']:4} "
            f"{x['ff']:5} {x['carry4']:6} {x['bram']:4} {x['lutram']:6} "
            f"{t['fmax_mhz']:9.2f} {row['latency_cycles']:7} {row['latency_us']:6.3f} "
            f"{row['share_percent']:8.2f} {x['seconds']:8.1f} {t['seconds']:6.1f}",
            flush=True,
        )


def ratios(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per design with both architectures: the issue's goal figures of this run (LUTs and
    DSPs of the shared-mac, its Fmax / clock and latency / period, node-per-cycle's Fmax /
    clock)."""
    by = {(r["design"], r["architecture"]): r for r in rows if r["banks"] == _banks(rows, r)}
    out = {}
    for design in sorted({r["design"] for r in rows}):
        shared, npc = by.get((design, "shared-mac")), by.get((design, "node-per-cycle"))
        if shared is None or npc is None:
            continue
        out[design] = {
            "lut_ratio": shared["xc7"]["lut"] / npc["xc7"]["lut"],
            "dsp": shared["xc7"]["dsp48e1"],
            "npc_dsp": npc["xc7"]["dsp48e1"],
            "fmax_over_clock": shared["ecp5"]["fmax_mhz"] / shared["clock_mhz"],
            "npc_fmax_over_clock": npc["ecp5"]["fmax_mhz"] / npc["clock_mhz"],
            "latency_share": shared["share_percent"] / 100,
        }
    return out


def _banks(rows: list[dict[str, Any]], row: dict[str, Any]) -> int:
    """The most banks of the row's design (its built core, not its bank-0-alone row)."""
    return max(r["banks"] for r in rows if r["design"] == row["design"])


def bank_costs(rows: list[dict[str, Any]]) -> dict[tuple[str, str], dict[str, float]]:
    """Per banked design and architecture: its N-bank core over bank 0 alone (LUT, FF,
    DSP, BRAM ratios; a count of 0 in both gives 1), measured in this run."""
    out = {}
    for row in rows:
        if row["banks"] == 1:
            continue
        alone = next(
            r
            for r in rows
            if (r["design"], r["architecture"], r["banks"])
            == (row["design"], row["architecture"], 1)
        )
        out[(row["design"], row["architecture"])] = {
            "banks": row["banks"],
            **{
                key: (row["xc7"][key] / alone["xc7"][key]) if alone["xc7"][key] else 1.0
                for key in ("lut", "ff", "dsp48e1", "bram")
                if row["xc7"][key] or not alone["xc7"][key]
            },
        }
    return out


def measure_examples(target_mhz: float | None = None) -> list[dict[str, Any]]:
    """Every shipped example in every architecture that computes it."""
    rows = []
    for example in sorted((ROOT / "examples").glob("*.yaml")):
        rows += measure(example, target_mhz)
    assert set(ARCHITECTURES) >= {r["architecture"] for r in rows}
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument(
        "--target-mhz", type=float, help="place-and-route clock (default: the design's)"
    )
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    rows = measure_examples(args.target_mhz)
    print_rows(rows)
    for design, r in ratios(rows).items():
        print(
            f"{design}: shared-mac / node-per-cycle LUTs {r['lut_ratio']:.3f}, "
            f"DSP {r['dsp']} vs {r['npc_dsp']}; shared-mac Fmax / clock "
            f"{r['fmax_over_clock']:.2f}, node-per-cycle {r['npc_fmax_over_clock']:.2f}; "
            f"latency / period {r['latency_share']:.4f}"
        )
    for (design, architecture), r in bank_costs(rows).items():
        print(
            f"{design} {architecture}: {r['banks']} banks / bank 0 alone: "
            + ", ".join(f"{key} {value:.3f}" for key, value in r.items() if key != "banks")
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2), encoding="utf-8")


if __name__ == "__main__":
    main()
