"""The design file's ``noise:`` as per-sample arrays for the closed loop (issue 16, item 6).

White Gaussian noise, one value per sample instant t_k = k T, drawn before the loop runs,
so the C loop kernels of :mod:`nrcgen.sim.native` and their Python reference
(:mod:`nrcgen.sim.loops`) add the very same doubles:

* the sensor noise n[k] (measured units) is added to the position y(t_k) before the ADC
  quantizes it: the controller sees y + n, the plant's position stays y;
* the disturbance d[k] (command units) is added to the command u[k] at the plant input and
  held with it over [t_k, t_k+1) (a process disturbance through the DAC's ZOH).

Each from its own generator, ``numpy.random.default_rng([seed, 0])`` for the sensor and
``default_rng([seed, 1])`` for the disturbance, scaled by the rms
(:meth:`nrcgen.design.schema.Noise.sensor_rms_at`: a one-sided density D gives
D sqrt(fs/2)): the same seed gives the same samples, one signal's samples do not depend on
whether the other is declared, and a shorter record is a prefix of a longer one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nrcgen.design.schema import Noise

#: The generator stream of each signal: default_rng([seed, stream]).
SENSOR_STREAM, DISTURBANCE_STREAM = 0, 1


@dataclass(frozen=True)
class NoiseSamples:
    """Per-sample noise of one run: ``sensor`` (measured units, added to y before the ADC)
    and ``disturbance`` (command units, added to the held command), float64 arrays of the
    record's length, or None for a signal without noise (a level not given, or 0)."""

    sensor: np.ndarray | None = None
    disturbance: np.ndarray | None = None

    @property
    def any(self) -> bool:
        return self.sensor is not None or self.disturbance is not None


def _white(seed: int, stream: int, rms: float, samples: int) -> np.ndarray | None:
    if rms == 0.0:
        return None
    return rms * np.random.default_rng([seed, stream]).standard_normal(samples)


def noise_samples(noise: Noise | None, samples: int, sample_time_s: float) -> NoiseSamples:
    """The sensor noise and the disturbance of a run of ``samples`` samples at T =
    ``sample_time_s`` (None: no noise)."""
    if noise is None:
        return NoiseSamples()
    return NoiseSamples(
        _white(noise.seed, SENSOR_STREAM, noise.sensor_rms_at(sample_time_s), samples),
        _white(noise.seed, DISTURBANCE_STREAM, noise.disturbance_rms_at(sample_time_s), samples),
    )


def describe(noise: Noise | None, sample_time_s: float) -> dict[str, float | int] | None:
    """report.json's ``closed_loop.noise``: the rms levels per sample (a density converted)
    and the seed; None when the design declares no noise."""
    if noise is None or not noise.declared:
        return None
    return {
        "sensor_rms": noise.sensor_rms_at(sample_time_s),
        "disturbance_rms": noise.disturbance_rms_at(sample_time_s),
        "seed": noise.seed,
    }
