"""The geometric baseline's controls for every agent (``symbolic/geometric.py``)."""

from __future__ import annotations

import functools
import operator
from collections.abc import Callable

import casadi as ca

from symbolic import aerial_manipulator as am
from symbolic import geometric as geo
from symbolic import load as load_mod
from symbolic import load_aware as la
from symbolic import nsb as nsb_mod
from symbolic import payload as payload_mod
from symbolic.closed_loop.layout import SX, agent_slice, payload_slice, split_agent
from symbolic.closed_loop.parts import AgentPlant, LoadParams
from symbolic.controller import ControllerParams
from symbolic.payload import PayloadModel


def geometric_controls(
    x: SX,
    load_ref: SX,
    plants: list[AgentPlant],
    controllers: list[ControllerParams],
    model: PayloadModel,
    gains: geo.GeometricGains,
    gravity: SX,
    load: LoadParams | None = None,
) -> list[Callable[[SX, SX, SX], dict[str, SX]]]:
    """The geometric baseline's per-agent controllers (``symbolic/geometric.py``).

    The payload is measured from the swinging plant's state, or with ``load`` (the
    quasi-static plant) from the pose (7)-(9) of the end-effectors and its rate. ``model``:
    the baseline's payload model; each agent's rest posture, arm gains and nominal arm
    from ``controllers``, its quadrotor's mass and inertia from ``plants``.
    """
    n = len(plants)
    agents = [split_agent(x[agent_slice(i)]) for i in range(n)]
    p_ee = [am.ee_position(agents[i][0], plants[i].arm) for i in range(n)]
    if load is None:
        x_payload = x[payload_slice(n)]
        p, v, quat, omega_b = payload_mod.split_state(x_payload)
        rot = payload_mod.rotation_from_quaternion(quat)
        measured = geo.PayloadMeasurement(p, v, rot, rot @ omega_b)
        attach, attach_vel = payload_mod.attachment_points(x_payload, model)
    else:  # the quasi-static bar (7)-(9) hangs from two end-effectors
        if n != 2:
            raise ValueError(f"the quasi-static bar is carried by two agents, not {n}")
        q_all = ca.vertcat(agents[0][0], agents[1][0])
        q_dot_all = ca.vertcat(agents[0][1], agents[1][1])
        pose = load_mod.load_pose_from_ee(
            p_ee[0], p_ee[1], load.length, load.cable_length_1, load.cable_length_2
        )
        att = ca.vertcat(pose["alpha"], pose["beta"])
        att_rate = ca.jtimes(att, q_all, q_dot_all)
        omega = la.bar_angular_velocity(att, att_rate)
        measured = geo.PayloadMeasurement(
            pose["centre"], ca.jtimes(pose["centre"], q_all, q_dot_all),
            la.bar_rotation(att[0], att[1]), omega,
        )  # fmt: skip
        pts = [pose["attach_1"], pose["attach_2"]]
        attach = ca.horzcat(*pts)
        attach_vel = ca.horzcat(*[ca.jtimes(a, q_all, q_dot_all) for a in pts])
    # the payload's integral state: the first three controller-state entries of each agent
    # (the geometric controller has no NSB reference there), all integrating the same error
    integral = (1.0 / n) * functools.reduce(operator.add, [a[2][0:3] for a in agents])
    vehicle_mass = ca.vertcat(
        *[plants[i].uav_mass + ca.sum1(controllers[i].arm.link_mass) for i in range(n)]
    )
    wrench = geo.cable_forces(measured, load_ref, model, gains, gravity, integral, vehicle_mass)
    # each vehicle's desired cable direction, its rates and attitude, from the desired motion
    rest_yaw = ca.vertcat(*[controllers[i].nsb.rest_posture[0] for i in range(n)])
    desired = geo.feedforward(load_ref, model, vehicle_mass, rest_yaw, gravity)
    controls = []
    for i in range(n):
        cp = controllers[i]

        def control(q_m, q_dot, xc, i=i, cp=cp):
            out = geo.agent_controller(
                q_m, q_dot, xc, attach[:, i], attach_vel[:, i], wrench["forces"][:, i],
                desired[i], plants[i].uav_mass, plants[i].uav_inertia, cp.arm,
                cp.nsb.rest_posture, (cp.arm_lambda, cp.arm_kd, cp.arm_gamma), gains, gravity,
                wrench["position_error"],
            )  # fmt: skip
            # what the records read of the NSB: the distance; no subtask acts
            dist = nsb_mod.obstacle_distance(
                q_m[0:3], cp.nsb.obstacle, cp.nsb.obstacle_vertical_weight
            )
            out["nsb"] = {
                "obstacle_distance": dist,
                "obstacle_activation": SX(0),
                "joint_activation": SX.zeros(3),
                "damping": SX(0),
            }
            return out

        controls.append(control)
    return controls
