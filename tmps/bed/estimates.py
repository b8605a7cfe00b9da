r"""Published estimates of bedrock (and concrete) wear to set beside a run's own.

The saltation-abrasion model of Sklar & Dietrich (2004, Water Resour. Res. 40, W06301), its
eq. 24 with the transport capacity of Fernandez Luque & van Beek (1976):

.. math::
   E = \frac{0.08\, R_b\, g\, Y}{k_v \sigma_T^2}\, q_s \left(\frac{\tau^*}{\tau^*_c} - 1\right)^{-1/2}
       \left(1 - \frac{q_s}{q_t}\right) \left(1 - \left(\frac{u^*}{w_f}\right)^2\right)^{3/2},
   \qquad q_t = 5.7\, \rho_s \sqrt{R_b g D^3}\, (\tau^* - \tau^*_c)^{3/2}

E the vertical erosion rate (m/s), q_s the supply per unit width (kg/(m s)), R_b = rho_s/rho - 1,
D the grain diameter, tau* the Shields stress u*^2 / (R_b g D), w_f the settling velocity. The
model has no wear where the grains do not move (tau* <= tau*_c), where they are carried in
suspension (u* >= w_f) or where the supply covers the bed (q_s >= q_t).
"""

from __future__ import annotations

import math

#: the critical Shields stress Sklar & Dietrich use
TAU_C = 0.03


def sklar_dietrich(q_s: float, D: float, u_star: float, w_f: float, rho_s: float, rho: float, g: float,
                   youngs_modulus: float, tensile_strength: float, k_v: float, tau_c: float = TAU_C) -> dict:
    """The saltation-abrasion erosion rate E (m/s) of one grain class and the terms it is made of."""
    R_b = rho_s / rho - 1.0
    tau = u_star ** 2 / (R_b * g * D)
    q_t = 5.7 * rho_s * math.sqrt(R_b * g * D ** 3) * max(tau - tau_c, 0.0) ** 1.5
    out = {"tau_star": tau, "tau_star_c": tau_c, "q_s": q_s, "q_t": q_t, "u_star_over_w_f": u_star / w_f,
           "E": 0.0, "why_zero": ""}
    if tau <= tau_c:
        out["why_zero"] = "tau* <= tau*_c: the grains do not move"
    elif u_star >= w_f:
        out["why_zero"] = "u* >= w_f: the grains are carried in suspension"
    elif q_s >= q_t:
        out["why_zero"] = "q_s >= q_t: the supply covers the bed"
    else:
        out["E"] = (0.08 * R_b * g * youngs_modulus / (k_v * tensile_strength ** 2) * q_s
                    * (tau / tau_c - 1.0) ** -0.5 * (1.0 - q_s / q_t) * (1.0 - (u_star / w_f) ** 2) ** 1.5)
    return out
