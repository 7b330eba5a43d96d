"""Parameter projection of the adaptive laws (beyond the paper).

The paper's laws (19)-(20) and the arm's Slotine-Li law let the estimates wander anywhere:
on the paper run an arm link-mass estimate falls to half its value and a coupling estimate
``Theta_psi`` reaches 5 where a rigid body allows ``|Theta| <= 1``. Projection keeps every
estimate in a box ``[lower, upper]`` without giving up the Lyapunov argument.

The smooth (Lipschitz) box projection, one coordinate at a time (the adaptation gains are
diagonal): inside a layer of width ``w = layer_fraction (upper - lower)`` at each bound the
component of the rate that points outwards is scaled down linearly, to zero at the bound,

    rate_p = rate - c_lo min(rate, 0) - c_hi max(rate, 0),
    c_lo = clip((lower + w - est) / w, 0, 1),   c_hi = clip((est - upper + w) / w, 0, 1).

So an estimate that starts in ``[lower, upper]`` stays there, and the rate is continuous
(RK4 sees no switch). Each estimate enters ``V`` as ``(theta - est)^2 / (2 g)`` with a
positive weight ``1 / g``; the change of ``V_dot`` the projection makes is

    V_dot_p - V_dot = sum (theta - est) (rate - rate_p) / g,

and each term is <= 0 whenever the true value ``theta`` lies in ``[lower + w, upper - w]``
(in the lower layer ``theta - est >= 0`` and ``rate - rate_p = c_lo min(rate, 0) <= 0``;
mirrored in the upper one). The projected law never makes ``V_dot`` larger.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

SX = ca.SX


@dataclass(frozen=True)
class EstimateBounds:
    """Box of one agent's estimates (``controller.ESTIMATE_NAMES`` order).

    ``enabled`` 0 (the paper's laws, unchanged to the bit) or 1; ``lower``, ``upper`` (17,)
    in each estimate's unit; ``layer_fraction`` [-] the width of the layer at each bound as
    a fraction of ``upper - lower``.
    """

    enabled: SX
    lower: SX
    upper: SX
    layer_fraction: SX


def project_rate(estimate: SX, rate: SX, bounds: EstimateBounds) -> SX:
    """The projected rate (module docstring) of ``estimate`` under the unprojected ``rate``.

    With ``bounds.enabled = 0`` the result is ``rate - 0``: the unprojected rate exactly.
    """
    width = bounds.layer_fraction * (bounds.upper - bounds.lower)
    c_lo = ca.fmin(1, ca.fmax(0, (bounds.lower + width - estimate) / width))
    c_hi = ca.fmin(1, ca.fmax(0, (estimate - bounds.upper + width) / width))
    cut = c_lo * ca.fmin(rate, 0) + c_hi * ca.fmax(rate, 0)
    return rate - bounds.enabled * cut


def lyapunov_change(true_value: SX, estimate: SX, rate: SX, projected: SX, weight: SX) -> SX:
    """``sum weight (true - est) (rate - projected)``: what projection adds to ``V_dot``.

    ``weight`` (same size) is each estimate's ``1 / g`` in ``V``.
    """
    return ca.sum1(weight * (true_value - estimate) * (rate - projected))
