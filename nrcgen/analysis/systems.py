"""The loops of a design as state-space systems (issue 16, item 3): C_d, C_t, G, G_d, L,
T_yr and S_yn, continuous or sampled, in nrcgen's :class:`~nrcgen.lti.system.LTI`
(``nrcgen.to_control`` converts them to python-control objects).

The loop algebra is that of :mod:`nrcgen.analysis.loops` (paper Sec. II-IV), closed in
state space: G_d = G/(1 + G C_d) (Sec. III), L = C_t G_d (Sec. IV),
T_yr = G C_t/(1 + G (C_t + C_d)), S_yn = 1/(1 + G (C_t + C_d)) (Sec. II).

* continuous: the sections of :func:`nrcgen.controller.sections.sections`; the plant's
  delay as the Pade approximation the continuous analysis chooses (python-control's
  StateSpace holds no pure delay);
* sampled: the plant sampled exactly for a ZOH command with its delay as shift registers
  (:func:`nrcgen.lti.plant.sampled_plant`) and a discrete controller (the float one, or the
  quantized one that the caller gives: :func:`nrcgen.fixed.quantize.fixed_controller`).
"""

from __future__ import annotations

from nrcgen.analysis.continuous import choose_pade_order, frequency_grid_rad_s
from nrcgen.controller.sections import DiscreteController, sections
from nrcgen.design.schema import Design
from nrcgen.lti.plant import plant_ss, sampled_plant
from nrcgen.lti.system import LTI

#: The systems, in the order they are returned.
NAMES = ("C_d", "C_t", "G", "G_d", "L", "T_yr", "S_yn")


def loop_systems(g: LTI, c_t: LTI, c_d: LTI) -> dict[str, LTI]:
    """C_d, C_t, G, G_d, L, T_yr and S_yn of the dual loop u = C_t (r - y) - C_d y around G
    (every system at G's time base)."""
    inner = g.feedback(c_d)  # G/(1 + G C_d)
    controller = c_t.parallel(c_d)
    dual = g.feedback(controller)  # G/(1 + G (C_t + C_d))
    one = LTI.gain(1.0, g.dt)
    return {
        "C_d": c_d,
        "C_t": c_t,
        "G": g,
        "G_d": inner,
        "L": c_t.series(inner),
        "T_yr": c_t.series(dual),
        "S_yn": one.feedback(g.series(controller)),
    }


def continuous_systems(design: Design) -> dict[str, LTI]:
    """The continuous loops (the delay as the continuous analysis's Pade approximation)."""
    parts = sections(design)
    order, _ = choose_pade_order(design, frequency_grid_rad_s(design), parts)
    g = plant_ss(design.plant, order)
    return loop_systems(g, parts.state_space("tracker"), parts.state_space("damping"))


def sampled_systems(design: Design, controller: DiscreteController) -> dict[str, LTI]:
    """The sampled loops with ``controller`` (the float discretization or the quantized
    coefficients), dt = the sample time."""
    g = sampled_plant(design).system()
    return loop_systems(g, controller.tracker_ss(), controller.damping_ss())
