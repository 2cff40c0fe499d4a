"""The critical bit force as a function of the flow, f_c,cr(U_i) (docs/model.md section 5).

f_c,cr depends on the flow through the fluid's pressures and stiffness, smoothly in U_i^2. The
optimiser needs it and its derivative at every iterate, and study files are checked against
it; an eigen-solve each time would be slow, so :class:`CriticalBitForce` fits a polynomial of
degree 3 in U_i^2 through 7 exact eigen-solves and reports the fit's error.
"""

from __future__ import annotations

import numpy as np

from drillopt.fe.fluid import fluid_state
from drillopt.reduced.prestress import critical_bit_force

#: the fit covers [0, CRITICAL_FLOW_MARGIN U_max] for a study whose flow is at most U_max, so
#: that the solvers may step a little past the bound
CRITICAL_FLOW_MARGIN = 1.05


class CriticalBitForce:
    """f_c,cr(U_in): a polynomial of degree 3 in U_in^2 through 7 exact eigen-solves on
    [0, u_max] (Chebyshev points in U_in^2), with its derivative. ``max_fit_error`` is the
    largest difference to exact solves at the midpoints (N)."""

    def __init__(self, model, u_max: float) -> None:
        fe = model.fe
        case = model.case
        #: what the fit was made of: the case and the range [0, u_max] of U_in (m/s)
        self.case, self.u_max = case, float(u_max)
        k = np.arange(7)
        s = 0.5 * u_max**2 * (1 - np.cos(np.pi * (k + 0.5) / 7))  # Chebyshev points in U^2
        vals = [critical_bit_force(fe, fluid_state(case, fe.mesh, float(np.sqrt(x)))) for x in s]
        self.coef = np.polyfit(s, vals, 3)
        mids = 0.5 * (s[1:] + s[:-1])
        exact = [
            critical_bit_force(fe, fluid_state(case, fe.mesh, float(np.sqrt(x)))) for x in mids
        ]
        self.max_fit_error = float(np.max(np.abs(np.polyval(self.coef, mids) - exact)))

    def __call__(self, u: float) -> float:
        return float(np.polyval(self.coef, u * u))

    def derivative(self, u: float) -> float:
        return float(np.polyval(np.polyder(self.coef), u * u) * 2 * u)


__all__ = ["CRITICAL_FLOW_MARGIN", "CriticalBitForce"]
