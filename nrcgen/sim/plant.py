"""The ZOH plant stepped sample by sample, with one fixed order of floating-point operations.

:class:`ZohPlant` steps x[k+1] = Phi x[k] + Gamma u[k], y[k] = c x[k] (the exact ZOH
model of :func:`nrcgen.lti.plant.sampled_plant`) over the nonzero entries of Phi, Gamma and c
only (:class:`PlantRows`), each sum from 0.0 in column order. The fast loop kernels of
:mod:`nrcgen.sim.native` run the very same rows in C without fused multiply-add, so the
Python loop and the C loop compute the same doubles (a matrix product through BLAS has no
fixed order). Skipping an exact zero term changes no sum: x + (+-0.0) == x for every x
except the sign of a zero, which no later product or rounding sees.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from nrcgen.design.schema import Design
from nrcgen.lti.plant import SampledPlant, sampled_plant


@dataclass(frozen=True)
class PlantRows:
    """Phi as sparse rows (CSR: ``row_start``, ``column``, ``phi``), Gamma dense, c sparse."""

    states: int
    row_start: tuple[int, ...]
    column: tuple[int, ...]
    phi: tuple[float, ...]
    gamma: tuple[float, ...]
    c_column: tuple[int, ...]
    c: tuple[float, ...]

    @classmethod
    def of(cls, plant: SampledPlant) -> PlantRows:
        phi = np.asarray(plant.phi, dtype=float)
        starts: list[int] = [0]
        columns: list[int] = []
        values: list[float] = []
        for row in phi:
            nonzero = np.flatnonzero(row)
            columns.extend(int(j) for j in nonzero)
            values.extend(float(row[j]) for j in nonzero)
            starts.append(len(columns))
        c = np.asarray(plant.c, dtype=float)[0]
        c_nonzero = np.flatnonzero(c)
        return cls(
            states=phi.shape[0],
            row_start=tuple(starts),
            column=tuple(columns),
            phi=tuple(values),
            gamma=tuple(float(g) for g in np.asarray(plant.gamma_u, dtype=float)[:, 0]),
            c_column=tuple(int(j) for j in c_nonzero),
            c=tuple(float(c[j]) for j in c_nonzero),
        )


class ZohPlant:
    """x[k+1] = Phi x[k] + Gamma u[k], y[k] = c x[k]: the plant between two sample instants.

    ``u[k]`` is held over [kT, (k+1)T) (the DAC); ``position()`` is y(kT), which depends on
    commands up to u[k-1] only (the plant has no feedthrough), so the controller can read it
    before computing u[k].
    """

    def __init__(self, rows: PlantRows) -> None:
        starts = rows.row_start
        self._rows = [
            (
                list(
                    zip(
                        rows.column[starts[i] : starts[i + 1]],
                        rows.phi[starts[i] : starts[i + 1]],
                        strict=True,
                    )
                ),
                rows.gamma[i],
            )
            for i in range(rows.states)
        ]
        self._c = list(zip(rows.c_column, rows.c, strict=True))
        self.x = [0.0] * rows.states

    def position(self) -> float:
        x = self.x
        y = 0.0
        for j, value in self._c:
            y += value * x[j]
        return y

    def advance(self, command: float) -> None:
        x = self.x
        new = []
        for terms, gamma in self._rows:
            acc = 0.0
            for j, value in terms:
                acc += value * x[j]
            if gamma != 0.0:
                acc += gamma * command
            new.append(acc)
        self.x = new


_ROWS: dict[str, PlantRows] = {}


def plant_rows(design: Design) -> PlantRows:
    """:class:`PlantRows` of the design's ZOH plant (:func:`nrcgen.lti.plant.sampled_plant`,
    which depends on the plant and T only), remembered per (plant, T) in this process."""
    key = json.dumps([design.plant.model_dump(mode="json"), design.sample_time_s], sort_keys=True)
    rows = _ROWS.get(key)
    if rows is None:
        if len(_ROWS) >= 64:
            _ROWS.clear()
        rows = _ROWS[key] = PlantRows.of(sampled_plant(design))
    return rows
