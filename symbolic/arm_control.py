"""Adaptive (Slotine-Li) control of the arm under an unknown load (NOTES.md).

``q~ = eta - eta_d``, ``eta_dot_r = eta_dot_d - Lambda q~``, ``s = eta_dot - eta_dot_r``,
``tau = Y a_hat + b - K_D s``, ``a_hat_dot = -Gamma Y^T s``, with the regressor ``Y`` of
``M eta_ddot_r + C(eta, eta_dot) eta_dot_r + G - J^T f_tip = Y a + b`` in the unknown parameters
``a = [m1, m2, m3, f_tip]``: the link masses [kg] and the cable's vertical pull on the
end-effector [N] (the load's weight share); ``b`` holds the link inertias' share.
The inertias and geometry are the nominal ones.

Table I's arm gains are mapped as ``Lambda = K_p I``, ``K_D = K_d I``,
``Gamma = diag(K_eta, gamma_tip)``; the paper gives no rate for the tip load.
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca

from symbolic import arm as arm_mod
from symbolic.arm import ArmModel

SX = ca.SX

#: Names of the arm's adaptive estimates, in state order.
ESTIMATE_NAMES = ("m1_hat", "m2_hat", "m3_hat", "f_tip_hat")
#: Their units, in the same order.
ESTIMATE_UNITS = ("kg", "kg", "kg", "N")


def tip_down_body(up_body: SX) -> SX:
    """Unit "down" in the body frame from ``up_body = R^T mu3``."""
    return -up_body


def arm_torque_model(
    eta: SX,
    eta_dot: SX,
    eta_dot_r: SX,
    eta_ddot_r: SX,
    params: SX,
    arm: ArmModel,
    gravity: SX,
    up_body: SX,
) -> SX:
    """``M eta_ddot_r + C eta_dot_r + G - J^T f_tip (down)`` as a function of ``params`` (4,).

    Affine in ``params``: the link inertias (known) add a part that does not depend on them.
    Newton-Euler factorisation of ``C`` (``arm.newton_euler_torque``): ``M_dot - 2C`` is
    skew, as Slotine-Li requires, at a third of the Christoffel form's operations.
    """
    model = replace(arm, link_mass=params[0:3])
    return arm_mod.newton_euler_torque(
        eta,
        eta_dot,
        eta_dot_r,
        eta_ddot_r,
        model,
        gravity * up_body,
        params[3] * tip_down_body(up_body),
    )


def regressor(
    eta: SX, eta_dot: SX, eta_dot_r: SX, eta_ddot_r: SX, arm: ArmModel, gravity: SX, up_body: SX
) -> SX:
    """``Y`` (3x4) with ``arm_torque_model(a) = Y a + arm_torque_model(0)`` (exact, affine)."""
    a = SX.sym("a_regressor", 4)
    expr = arm_torque_model(eta, eta_dot, eta_dot_r, eta_ddot_r, a, arm, gravity, up_body)
    y = ca.jacobian(expr, a)
    return ca.substitute(y, a, ca.SX.zeros(4))


def arm_control(
    eta: SX,
    eta_dot: SX,
    eta_d: SX,
    eta_dot_d: SX,
    eta_ddot_d: SX,
    a_hat: SX,
    arm: ArmModel,
    gravity: SX,
    up_body: SX,
    lam: SX,
    k_d: SX,
    gamma: SX,
) -> dict[str, SX]:
    """Joint torques and estimate rates of the Slotine-Li controller.

    ``lam`` and ``k_d`` are scalars (``K_p``, ``K_d`` of Table I), ``gamma`` (4,).
    """
    q_err = eta - eta_d
    eta_dot_r = eta_dot_d - lam * q_err
    eta_ddot_r = eta_ddot_d - lam * (eta_dot - eta_dot_d)
    s = eta_dot - eta_dot_r
    y = regressor(eta, eta_dot, eta_dot_r, eta_ddot_r, arm, gravity, up_body)
    tau = (
        arm_torque_model(eta, eta_dot, eta_dot_r, eta_ddot_r, a_hat, arm, gravity, up_body)
        - k_d * s
    )
    return {"tau": tau, "a_hat_dot": -gamma * (y.T @ s), "s": s, "q_err": q_err, "Y": y}
