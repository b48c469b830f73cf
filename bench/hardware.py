"""Synthesized resource and timing figures of both architectures for the shipped examples.

``python bench/hardware.py [--target-mhz 60] [--json out.json]``: renders each example's
Verilog per architecture, runs yosys ``synth_xilinx -family xc7`` (cell counts) and
``synth_ecp5`` + ``nextpnr-ecp5`` (Fmax after routing), and prints one row per design and
architecture with the latency. Needs yosys and nextpnr-ecp5 (or their yowasp- packages).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nrcgen.config import parse_design  # noqa: E402
from nrcgen.hardware.context import ARCHITECTURES, hardware_context, render_hardware  # noqa: E402
from nrcgen.hardware.synth import place_and_route_ecp5, synth_xilinx  # noqa: E402
from nrcgen.quantize import quantize  # noqa: E402


def measure(example: Path, architecture: str, target_mhz: float) -> dict[str, object]:
    design = parse_design(example.read_text(encoding="utf-8"), str(example))
    fixed = quantize(design)
    clock = design.vhdl.clock_hz
    context = hardware_context(fixed, architecture, clock)
    files = render_hardware(fixed, architecture, clock)
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / f"{design.name}.v"
        source.write_text(files[f"verilog/{design.name}.v"], encoding="utf-8")
        counts = synth_xilinx([source], design.name)
        timing = place_and_route_ecp5([source], design.name, target_mhz)
    return {
        "design": design.name,
        "architecture": architecture,
        "latency_cycles": context["latency_cycles"],
        "latency_us": float(context["latency_us"]),
        "share_percent": float(context["latency_share"]),
        "xc7": counts.to_dict(),
        "ecp5": timing.to_dict(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target-mhz", type=float, default=60.0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    rows = []
    print(
        "design        architecture    DSP  LUT  FF  CARRY4 BRAM LUTRAM  Fmax MHz  "
        "cycles  us     share %  synth s  pnr s"
    )
    for example in sorted((ROOT / "examples").glob("*.yaml")):
        for architecture in ARCHITECTURES:
            row = measure(example, architecture, args.target_mhz)
            rows.append(row)
            x, t = row["xc7"], row["ecp5"]
            print(
                f"{row['design']:13} {architecture:15} {x['dsp48e1']:4} {x['lut']:4} {x['ff']:4} "
                f"{x['carry4']:6} {x['bram']:4} {x['lutram']:6} {t['fmax_mhz']:9.2f} "
                f"{row['latency_cycles']:7} {row['latency_us']:6.3f} {row['share_percent']:8.2f} "
                f"{x['seconds']:8.1f} {t['seconds']:6.1f}",
                flush=True,
            )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2), encoding="utf-8")


if __name__ == "__main__":
    main()
