"""Write examples/p621_frf.csv: the plant of examples/p621_nrc.yaml "measured" with noise.

No measured response of the paper's stage can be shipped, so this stands in for one
(issue 16, item 7): the modal model G(j 2 pi f) of p621_nrc.yaml's plant (modes, actuator,
delay: :func:`nrcgen.lti.plant.plant_response`) on 2000 log-spaced frequencies from 1 Hz to
20 kHz (beyond the 16.67 kHz Nyquist frequency of its 30 us sample time), times the
measurement noise (1 + 0.005 n_1) exp(j 0.3 deg n_2), n_1, n_2 independent standard normal
(numpy's PCG64, seed 621): 0.5 % rms in magnitude, 0.3 deg rms in phase. Columns
freq_hz, magnitude_db, phase_deg (unwrapped), fixed decimals: the output is the same
bytes at every run (the tests regenerate it and compare).

    PYTHONPATH=. python examples/p621_frf_generate.py [OUTPUT]   # default: beside this file
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from nrcgen.design import load_design
from nrcgen.lti.plant import plant_response

HERE = Path(__file__).resolve().parent
SEED, POINTS, F_LOW_HZ, F_HIGH_HZ = 621, 2000, 1.0, 20000.0
MAGNITUDE_NOISE, PHASE_NOISE_DEG = 0.005, 0.3


def frf_text() -> str:
    """The CSV file's text."""
    plant = load_design(HERE / "p621_nrc.yaml").plant
    freq_hz = np.geomspace(F_LOW_HZ, F_HIGH_HZ, POINTS)
    response = plant_response(plant, 2.0 * np.pi * freq_hz)
    rng = np.random.default_rng(SEED)
    magnitude = np.abs(response) * (1.0 + MAGNITUDE_NOISE * rng.standard_normal(POINTS))
    phase = np.unwrap(np.angle(response)) + np.radians(PHASE_NOISE_DEG) * rng.standard_normal(
        POINTS
    )
    header = [
        "# p621_frf.csv: the plant of examples/p621_nrc.yaml (gain 0.5236, modes 739, 983,",
        "# 2050, 2600 Hz, actuator 1155 Hz, delay 142 us) 'measured' on a log grid of "
        f"{POINTS} points,",
        f"# {F_LOW_HZ:g} Hz to {F_HIGH_HZ:g} Hz, with noise (1 + {MAGNITUDE_NOISE:g} n1) "
        f"exp(j {PHASE_NOISE_DEG:g} deg n2),",
        f"# n1, n2 standard normal (numpy PCG64, seed {SEED}). Made by "
        "examples/p621_frf_generate.py;",
        "# a stand-in for a measured response (no measured file of the stage can be shipped).",
        "freq_hz,magnitude_db,phase_deg",
    ]
    rows = [
        f"{f:.6f},{20.0 * np.log10(m):.6f},{np.degrees(p):.6f}"
        for f, m, p in zip(freq_hz, magnitude, phase, strict=True)
    ]
    return "\n".join(header + rows) + "\n"


def main(argv: list[str]) -> int:
    output = Path(argv[1]) if len(argv) > 1 else HERE / "p621_frf.csv"
    output.write_text(frf_text(), encoding="ascii")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
