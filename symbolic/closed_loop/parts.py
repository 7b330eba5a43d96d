"""The closed loop's parameters as symbols: an agent's plant and limits, outside inputs, the bar."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from symbolic import aerial_manipulator as am
from symbolic.arm import ArmModel
from symbolic.closed_loop.layout import SX


@dataclass(frozen=True)
class Limits:
    """Actuator limits of one aerial manipulator (the plant saturates the commands).

    ``thrust_max`` [N] (thrust also cannot be negative), ``torque_max`` (3,) [N m] per
    body axis, ``joint_torque_max`` (3,) [N m] per joint; ``inf`` for none.
    """

    thrust_max: SX
    torque_max: SX
    joint_torque_max: SX


@dataclass(frozen=True)
class AgentPlant:
    """True physical parameters of one aerial manipulator."""

    uav_mass: SX
    uav_inertia: SX
    arm: ArmModel
    limits: Limits


@dataclass(frozen=True)
class Exogenous:
    """Inputs from outside the loop.

    ``load_ref`` (20,): load pose and three derivatives; ``wind`` (3xN): force on each
    quadrotor [N], world frame; ``wind_rate`` (3xN) [N/s] (Lyapunov rate only);
    ``noise`` (9xN): error added to each controller's measured ``q`` [m, rad] (rows
    ``N_NOISE``; a family whose references measure the payload stacks its errors below).
    """

    load_ref: SX
    wind: SX
    wind_rate: SX
    noise: SX


def saturate(value: SX, limit: SX) -> SX:
    """Clip ``value`` to ``[-limit, limit]`` elementwise."""
    return ca.fmin(ca.fmax(value, -limit), limit)


@dataclass(frozen=True)
class DesignTruth:
    """Constant unknowns of the design model.

    Mass [kg], inertia (3,) [kg m^2], F_dis (3,) [N], tau_dis (3,) [N m], tip load [N].
    """

    mass: SX
    inertia: SX
    force: SX
    torque: SX
    tip_load: SX


@dataclass(frozen=True)
class LoadParams:
    """Load mass [kg], bar length [m], cable lengths [m]."""

    mass: SX
    length: SX
    cable_length_1: SX
    cable_length_2: SX


def locked_inertia(plant: AgentPlant, eta: SX) -> SX:
    """Inertia of the whole aerial manipulator about its body axes, joints held at ``eta``.

    The diagonal of the Euler-angle block of the multibody inertia at level attitude. It is
    the design model's "true" ``I`` for the paper plant, as ``m`` is the whole aerial
    manipulator's mass (Section II: "m denotes the mass of the entire aerial manipulator").
    """
    q = ca.SX.sym("q_locked", 9)
    m = am.mass_matrix(q, plant.uav_mass, plant.uav_inertia, plant.arm)
    return ca.substitute(ca.diag(m[3:6, 3:6]), q, ca.vertcat(ca.SX.zeros(6), eta))
