"""The loop algebra of the dual loop, once for the continuous and the sampled analyses.

u = C_t (r - y) - C_d y around the plant G (paper Sec. II): the inner loop
G_d = G/(1 + G C_d) (Sec. III), the outer loop L = C_t G_d (Sec. IV), and the dual-loop
functions T_yr = G C_t/(1 + G (C_t + C_d)), S_yn = 1/(...), PS_yd = G/(...),
T'_xr = (1 + G C_d)/(...) = 1 - T_yr, S_xn = -G (C_t + C_d)/(...) = S_yn - 1
(ERRATA 12), from the responses of G, C_t and C_d at the same frequencies (s = jw or
z = e^{jwT}).
"""

from __future__ import annotations

import numpy as np

Array = np.ndarray


def loop_functions(g: Array, c_t: Array, c_d: Array) -> dict[str, Array]:
    """G, C_t, C_d, G_d, L, L_D = G (C_t + C_d), T_yr, S_yn, PS_yd, T'_xr, S_xn."""
    inner = 1.0 + g * c_d
    dual = inner + g * c_t
    return {
        "G": g,
        "C_t": c_t,
        "C_d": c_d,
        "G_d": g / inner,
        "L": c_t * g / inner,
        "L_D": g * (c_t + c_d),
        "T_yr": g * c_t / dual,
        "S_yn": 1.0 / dual,
        "PS_yd": g / dual,
        "T_xr_prime": inner / dual,
        "S_xn": -g * (c_t + c_d) / dual,
    }
