"""Named CasADi Functions of the controller (paper Section IV)."""

from __future__ import annotations

import casadi as ca

from codegen.model import make
from codegen.params import ARM, CTRL, LOAD, OBSTACLE, WORLD
from codegen.unpack import controller_params
from symbolic import backstepping as bs
from symbolic import load as load_mod
from symbolic.controller import N_STATE, agent_controller
from symbolic.nsb import nsb_velocity

SX = ca.SX


def functions() -> list[ca.Function]:
    """Every controller Function that goes into ``generated/acm_controller.c``."""
    out: list[ca.Function] = []
    u = SX.sym("u", 3)
    psi_d = SX.sym("psi_d")
    f, phi_d, theta_d = bs.thrust_and_attitude(u, psi_d)
    out.append(
        make(
            "thrust_and_attitude",
            {"u": u, "psi_d": psi_d},
            {"thrust": f, "phi_d": phi_d, "theta_d": theta_d},
        )
    )

    p_load = LOAD.symbol()
    load_ref = SX.sym("load_ref", 20)
    refs = load_mod.ee_desired_trajectory(
        load_ref,
        LOAD.get(p_load, "length"),
        LOAD.get(p_load, "cable_length_1"),
        LOAD.get(p_load, "cable_length_2"),
    )
    outs = {f"{k}_{i + 1}": refs[i][k] for i in range(len(refs)) for k in ("p", "v", "a", "j")}
    out.append(make("ee_desired_trajectory", {"load_ref": load_ref, "load": p_load}, outs))

    p_arm, p_ctrl, p_obs, p_world = (
        ARM.symbol("arm_nominal"),
        CTRL.symbol(),
        OBSTACLE.symbol(),
        WORLD.symbol(),
    )
    cp = controller_params(p_ctrl, p_obs, p_arm, p_world)
    q_c, p_d, v_d = SX.sym("q_c", 7), SX.sym("p_d", 3), SX.sym("v_d", 3)
    nsb = nsb_velocity(q_c, p_d, v_d, cp.arm, cp.nsb)
    out.append(
        make(
            "nsb_velocity",
            {
                "q_c": q_c,
                "p_d": p_d,
                "v_d": v_d,
                "arm_nominal": p_arm,
                "ctrl": p_ctrl,
                "obstacle": p_obs,
            },
            {
                k: nsb[k]
                for k in (
                    "q_dot_cd",
                    "e_main",
                    "ee_level",
                    "Jc",
                    "N1",
                    "v_sub",
                    "obstacle_distance",
                    "obstacle_activation",
                    "joint_activation",
                    "damping",
                )
            },
        )
    )

    out.append(agent_function("agent_controller", AGENT_OUTPUTS))
    return out


#: The commands and the state rate: what a deployed controller needs of one agent.
COMMANDS = ("thrust", "torque", "joint_torque", "xc_dot")
#: ``agent_controller``'s outputs: the commands, then signals for the tests and records.
AGENT_OUTPUTS = (*COMMANDS, "u", "q_dot_cd", "q_ddot_cd", "phi_raw", "theta_raw")


def agent_function(name: str, outputs: tuple[str, ...], load_aware: bool = False) -> ca.Function:
    """One agent's controller (``symbolic/controller.py``) as a Function with ``outputs``.

    Inputs: the measured ``q``, ``q_dot`` (9), the controller state ``xc``, the desired
    end-effector ``p_d``, ``v_d``, ``a_d`` and the parameter vectors ``arm_nominal``,
    ``ctrl``, ``obstacle``, ``world``. ``load_aware``: the load-aware agent
    (``controller.Extensions``), which also takes ``arm_v_d``, ``arm_a_d``: the part of
    ``v_d`` the joints and the vehicle's height realise alone, and its rate.
    """
    p_arm, p_ctrl, p_obs, p_world = (
        ARM.symbol("arm_nominal"),
        CTRL.symbol(),
        OBSTACLE.symbol(),
        WORLD.symbol(),
    )
    cp = controller_params(p_ctrl, p_obs, p_arm, p_world, load_aware)
    q, q_dot, xc = SX.sym("q", 9), SX.sym("q_dot", 9), SX.sym("xc", N_STATE)
    p_d, v_d, a_d = SX.sym("p_d", 3), SX.sym("v_d", 3), SX.sym("a_d", 3)
    inputs = {"q": q, "q_dot": q_dot, "xc": xc, "p_d": p_d, "v_d": v_d, "a_d": a_d}
    arm_ref = None
    if load_aware:
        arm_ref = SX.sym("arm_v_d", 3), SX.sym("arm_a_d", 3)
        inputs.update(arm_v_d=arm_ref[0], arm_a_d=arm_ref[1])
    ctl = agent_controller(q, q_dot, xc, p_d, v_d, a_d, cp, arm_ref)
    inputs.update(arm_nominal=p_arm, ctrl=p_ctrl, obstacle=p_obs, world=p_world)
    return make(name, inputs, {k: ctl[k] for k in outputs})
