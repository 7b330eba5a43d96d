"""Named CasADi Functions of the model (Sections II-III of the paper)."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from codegen.optimize import merge_commuted
from codegen.params import ARM, LOAD, UAV, WORLD
from codegen.unpack import arm_model, uav_inertia
from symbolic import aerial_manipulator as am
from symbolic import arm as arm_mod
from symbolic import load as load_mod
from symbolic import quadrotor as quad
from symbolic.rotations import euler_rate_matrix, rotation_matrix

SX = ca.SX


def make(name: str, inputs: dict[str, SX], outputs: dict[str, SX]) -> ca.Function:
    """A Function with named inputs and dense named outputs.

    Common subexpressions are eliminated over all outputs together (``casadi.cse``):
    the symbolic derivations repeat work (mass matrices, Jacobians) that the C need
    compute only once; ``merge_commuted`` then also merges ``a*b`` with ``b*a``.
    """
    dense = [ca.densify(ca.SX(v)) for v in outputs.values()]
    stacked = ca.cse(ca.vertcat(*[ca.vec(v) for v in dense])) if dense else ca.SX()
    parts, offset = [], 0
    for v in dense:
        n = v.numel()
        parts.append(ca.reshape(stacked[offset : offset + n], v.size1(), v.size2()))
        offset += n
    return merge_commuted(
        ca.Function(name, list(inputs.values()), parts, list(inputs.keys()), list(outputs.keys()))
    )


@dataclass(frozen=True)
class _Symbols:
    """The model Functions' shared inputs: coordinates, parameter vectors, body-frame loads."""

    euler: SX
    eta: SX
    eta_dot: SX
    q: SX
    q_dot: SX
    q_ddot: SX
    p_uav: SX
    p_arm: SX
    p_load: SX
    p_world: SX
    gravity_body: SX
    tau: SX
    force_body: SX
    thrust: SX
    torque: SX

    @property
    def arm(self):
        """The arm's model from its parameter vector."""
        return arm_model(self.p_arm)

    @property
    def g(self) -> SX:
        """Gravity [m/s^2]."""
        return WORLD.get(self.p_world, "gravity")


def functions() -> list[ca.Function]:
    """Every model Function that goes into ``generated/model.c``, in the file's order."""
    p_uav, p_arm, p_load, p_world = (v.symbol() for v in (UAV, ARM, LOAD, WORLD))
    s = _Symbols(
        euler=SX.sym("euler", 3), eta=SX.sym("eta", 3), eta_dot=SX.sym("eta_dot", 3),
        q=SX.sym("q", 9), q_dot=SX.sym("q_dot", 9), q_ddot=SX.sym("q_ddot", 9),
        p_uav=p_uav, p_arm=p_arm, p_load=p_load, p_world=p_world,
        gravity_body=SX.sym("gravity_body", 3), tau=SX.sym("tau", 3),
        force_body=SX.sym("force_ee_body", 3), thrust=SX.sym("thrust"), torque=SX.sym("torque", 3),
    )  # fmt: skip
    return [
        *_frames(s),
        *_arm_functions(s),
        *_arm_torque_functions(s),
        *_manipulator_functions(s),
        *_multibody_functions(s),
        *_load_functions(s),
    ]


def _frames(s: _Symbols) -> list[ca.Function]:
    """The rotation and the Euler-rate matrix."""
    euler = s.euler
    out: list[ca.Function] = []
    out.append(make("rotation_matrix", {"euler": euler}, {"R": rotation_matrix(euler)}))
    out.append(make("euler_rate_matrix", {"euler": euler}, {"T": euler_rate_matrix(euler)}))
    return out


def _arm_functions(s: _Symbols) -> list[ca.Function]:
    """The arm alone: link and end-effector kinematics, its dynamics and energy."""
    eta, eta_dot, p_arm, arm, gravity_body = s.eta, s.eta_dot, s.p_arm, s.arm, s.gravity_body
    out: list[ca.Function] = []
    coms = arm_mod.link_com_positions(eta, arm)
    ee_b = arm_mod.ee_position_body(eta, arm)
    out.append(
        make(
            "arm_kinematics",
            {"eta": eta, "arm": p_arm},
            {
                "com_1": coms[0],
                "com_2": coms[1],
                "com_3": coms[2],
                "ee": ee_b,
                "ee_jacobian": ca.jacobian(ee_b, eta),
                "com_1_jacobian": ca.jacobian(coms[0], eta),
                "com_2_jacobian": ca.jacobian(coms[1], eta),
                "com_3_jacobian": ca.jacobian(coms[2], eta),
            },
        )
    )
    out.append(
        make(
            "arm_dynamics",
            {"eta": eta, "eta_dot": eta_dot, "arm": p_arm, "gravity_body": gravity_body},
            {
                "M": arm_mod.mass_matrix(eta, arm),
                "M_dot": ca.jtimes(arm_mod.mass_matrix(eta, arm), eta, eta_dot),
                "C": arm_mod.coriolis_matrix(eta, eta_dot, arm),
                "G": arm_mod.gravity_vector(eta, arm, gravity_body),
                "kinetic_energy": arm_mod.kinetic_energy(eta, eta_dot, arm),
                "potential_energy": arm_mod.potential_energy(eta, arm, gravity_body),
            },
        )
    )
    return out


def _arm_torque_functions(s: _Symbols) -> list[ca.Function]:
    """The arm's joint accelerations and the Newton-Euler torque of a reference."""
    eta, eta_dot, p_arm, arm, gravity_body, tau = (
        s.eta,
        s.eta_dot,
        s.p_arm,
        s.arm,
        s.gravity_body,
        s.tau,
    )
    force_body = s.force_body
    out: list[ca.Function] = []
    out.append(
        make(
            "arm_joint_acceleration",
            {
                "eta": eta,
                "eta_dot": eta_dot,
                "tau": tau,
                "force_ee_body": force_body,
                "arm": p_arm,
                "gravity_body": gravity_body,
            },
            {
                "eta_ddot": arm_mod.joint_acceleration(
                    eta, eta_dot, tau, force_body, arm, gravity_body
                )
            },
        )
    )

    eta_dot_ref, eta_ddot_ref = SX.sym("eta_dot_ref", 3), SX.sym("eta_ddot_ref", 3)
    tau_ne = arm_mod.newton_euler_torque(
        eta, eta_dot, eta_dot_ref, eta_ddot_ref, arm, gravity_body, force_body
    )
    out.append(
        make(
            "arm_reference_torque",
            {
                "eta": eta,
                "eta_dot": eta_dot,
                "eta_dot_ref": eta_dot_ref,
                "eta_ddot_ref": eta_ddot_ref,
                "arm": p_arm,
                "gravity_body": gravity_body,
                "force_ee_body": force_body,
            },
            {
                "tau": tau_ne,
                "M": ca.jacobian(tau_ne, eta_ddot_ref),
                "C": ca.jacobian(tau_ne, eta_dot_ref),
            },
        )
    )
    return out


def _manipulator_functions(s: _Symbols) -> list[ca.Function]:
    """The end-effector's kinematics and the quadrotor alone."""
    euler, q, p_uav, p_arm, p_world, arm = s.euler, s.q, s.p_uav, s.p_arm, s.p_world, s.arm
    g, thrust, torque = s.g, s.thrust, s.torque
    out: list[ca.Function] = []
    jc, ju = am.ee_jacobian_split(q, arm)
    out.append(
        make(
            "ee_kinematics",
            {"q": q, "arm": p_arm},
            {
                "ee": am.ee_position(q, arm),
                "J": am.ee_jacobian(q, arm),
                "Jc": jc,
                "Ju": ju,
            },
        )
    )

    f_ext = SX.sym("force_ext", 3)
    t_ext = SX.sym("torque_ext", 3)
    euler_rate = SX.sym("euler_rate", 3)
    mass = SX.sym("mass")
    out.append(
        make(
            "quadrotor_dynamics",
            {
                "euler": euler,
                "euler_rate": euler_rate,
                "thrust": thrust,
                "torque": torque,
                "force_ext": f_ext,
                "torque_ext": t_ext,
                "mass": mass,
                "uav": p_uav,
                "world": p_world,
            },
            {
                "zeta_ddot": quad.translational_acceleration(euler, thrust, f_ext, mass, g),
                "euler_ddot": quad.attitude_acceleration(
                    euler_rate, torque, t_ext, uav_inertia(p_uav)
                ),
            },
        )
    )
    return out


def _multibody_functions(s: _Symbols) -> list[ca.Function]:
    """The whole aerial manipulator: its dynamics, energy and the arm's reaction on the base."""
    q, q_dot, q_ddot, p_uav, p_arm, p_world = s.q, s.q_dot, s.q_ddot, s.p_uav, s.p_arm, s.p_world
    arm, g, thrust, torque = s.arm, s.g, s.thrust, s.torque
    out: list[ca.Function] = []
    joint_torque = SX.sym("joint_torque", 3)
    force_ee = SX.sym("force_ee", 3)
    force_uav = SX.sym("force_uav", 3)
    m_q = UAV.get(p_uav, "mass")
    acc = am.accelerations(
        q, q_dot, thrust, torque, joint_torque, force_ee, m_q, uav_inertia(p_uav), arm, g, force_uav
    )
    out.append(
        make(
            "aerial_manipulator_dynamics",
            {
                "q": q,
                "q_dot": q_dot,
                "thrust": thrust,
                "torque": torque,
                "joint_torque": joint_torque,
                "force_ee": force_ee,
                "force_uav": force_uav,
                "uav": p_uav,
                "arm": p_arm,
                "world": p_world,
            },
            {
                "q_ddot": acc,
                "q_ddot_hamel": am.accelerations_body(
                    q,
                    q_dot,
                    thrust,
                    torque,
                    joint_torque,
                    force_ee,
                    m_q,
                    uav_inertia(p_uav),
                    arm,
                    g,
                    force_uav,
                ),
            },
        )
    )
    f_mani, t_mani = am.arm_reaction_on_base(q, q_dot, q_ddot, arm, g)
    out.append(
        make(
            "aerial_manipulator_energy",
            {"q": q, "q_dot": q_dot, "uav": p_uav, "arm": p_arm, "world": p_world},
            {
                "kinetic_energy": am.kinetic_energy(q, q_dot, m_q, uav_inertia(p_uav), arm),
                "potential_energy": am.potential_energy(q, m_q, arm, g),
                "M": am.mass_matrix(q, m_q, uav_inertia(p_uav), arm),
            },
        )
    )
    out.append(
        make(
            "arm_reaction",
            {"q": q, "q_dot": q_dot, "q_ddot": q_ddot, "arm": p_arm, "world": p_world},
            {"force_mani": f_mani, "torque_mani": t_mani},
        )
    )
    return out


def _load_functions(s: _Symbols) -> list[ca.Function]:
    """The quasi-static bar: end-effector references, its pose and tensions, its pull."""
    euler, p_load, p_world, g = s.euler, s.p_load, s.p_world, s.g
    out: list[ca.Function] = []
    load_pose = SX.sym("load_pose", 5)
    l_len = LOAD.get(p_load, "length")
    l1 = LOAD.get(p_load, "cable_length_1")
    l2 = LOAD.get(p_load, "cable_length_2")
    e1, e2 = load_mod.ee_desired_from_load(load_pose, l_len, l1, l2)
    out.append(
        make(
            "ee_desired_from_load",
            {"load_pose": load_pose, "load": p_load},
            {"ee_1": e1, "ee_2": e2},
        )
    )
    p1 = SX.sym("ee_1", 3)
    p2 = SX.sym("ee_2", 3)
    pose = load_mod.load_pose_from_ee(p1, p2, l_len, l1, l2)
    m_l = LOAD.get(p_load, "mass")
    t1 = load_mod.cable_tension(p1, pose["attach_1"], m_l, g)
    t2 = load_mod.cable_tension(p2, pose["attach_2"], m_l, g)
    out.append(
        make(
            "load_from_ee",
            {"ee_1": p1, "ee_2": p2, "load": p_load, "world": p_world},
            {
                "attach_1": pose["attach_1"],
                "attach_2": pose["attach_2"],
                "centre": pose["centre"],
                "attitude": ca.vertcat(pose["alpha"], pose["beta"]),
                "splay_cos": ca.vertcat(pose["splay_cos_1"], pose["splay_cos_2"]),
                "tension_1": t1,
                "tension_2": t2,
            },
        )
    )
    p_u = SX.sym("zeta", 3)
    p_e = SX.sym("ee", 3)
    tension = SX.sym("tension", 3)
    f_l, t_l = load_mod.load_interaction(p_u, p_e, rotation_matrix(euler), tension)
    out.append(
        make(
            "load_interaction",
            {"zeta": p_u, "euler": euler, "ee": p_e, "tension": tension},
            {"force_load": f_l, "torque_load": t_l},
        )
    )
    return out
