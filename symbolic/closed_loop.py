"""The closed loops: the agents, their controllers, the load; and the controllers' design model.

State of agent i (46): ``[q (9), q_dot (9), controller state (28)]``; the closed loop
stacks the agents in order (92 for the paper's two; the swinging payload's 13 after them).
``load_ref`` (20) is the desired load pose and its first three derivatives (30, five
derivatives, for the load-aware references of ``load_aware``, which any closed loop takes
as ``refs``).

Two plants:

* ``paper``: each aerial manipulator is the coupled multibody of
  ``aerial_manipulator`` (exact (3) + (5), its Hamel form in body velocities, which the
  tests check against the Euler-angle Lagrangian), the load is quasi-static (7)-(10) and
  pulls each end-effector with ``-T_L,i``;
* ``design``: each agent is the controllers' design model: ``m zeta_ddot = u - m g mu3 +
  F_dis`` with the commanded thrust vector, attitude (4), arm (5) with a constant tip
  load; constant unknown ``m``, ``I``, ``F_dis``, ``tau_dis``, link masses, tip load.

For both, ``V`` per agent (quadrotor (21) + arm) is a function of the state, and
``V_dot`` is its derivative along the closed-loop vector field (``jtimes``), split as
nominal (22) + residual. For the paper plant the design model's unknowns are defined
from the plant itself (module ``lyapunov``):
``m = m_uav + sum m_k``, ``I`` = the whole aerial manipulator's inertia with the joints
held at the rest posture (``locked_inertia``),
``F_dis = m zeta_ddot - R mu3 F + m g mu3``, ``tau_dis = I Phi_ddot - (I_y - I_z)
theta_dot psi_dot - tau`` (and cyclic), tip load = vertical cable tension. The residual
is then exactly ``lag + disturbance_rate + arm_coupling + projection`` -- an accounting
identity about the controller, true for any plant since the disturbances are defined by the
plant, not evidence that the plant is right:

* ``lag = e2^T (R mu3 F - u) / m`` (attitude lags the commanded thrust vector);
* ``disturbance_rate = F~^T g_F^-1 F_dis_dot / m + sum tau~ tau_dis_dot / (g_tau I)
  + f~_tip f_tip_dot / g_tip`` (the last zero on the quasi-static plant, whose cables' vertical
  pull is constant between load-mass steps);
* ``arm_coupling = s^T (d + Phi_n(a_hat) - Phi_t(a) + Y_n a~)``, with ``d`` the torque
  the fixed-base arm model (5) misses (base motion, horizontal cable pull);
* ``projection = sum (theta - est) (rate - rate_projected) / g`` over the 17 estimates:
  zero with the paper's laws, <= 0 while the true values lie inside the bounds' inner box
  (``symbolic/projection.py``).
On the design model the residual is ``disturbance_rate + projection``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca

from symbolic import aerial_manipulator as am
from symbolic import arm as arm_mod
from symbolic import arm_control as armc
from symbolic import geometric as geo
from symbolic import load as load_mod
from symbolic import load_aware as la
from symbolic import lyapunov as lyap
from symbolic import nsb as nsb_mod
from symbolic import payload as payload_mod
from symbolic import quadrotor as quad
from symbolic.arm import ArmModel
from symbolic.backstepping import euler_couplings
from symbolic.controller import N_STATE, ControllerParams, agent_controller
from symbolic.payload import PayloadModel
from symbolic.projection import lyapunov_change
from symbolic.rotations import rotation_matrix

SX = ca.SX
E3 = ca.DM([0.0, 0.0, 1.0])
N_PLANT = 18
N_AGENT = N_PLANT + N_STATE
N_REF = 20
#: Rows of an agent's measurement error (its ``q``); a family may stack more below them.
N_NOISE = 9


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


def agent_slice(i: int) -> slice:
    """Slice of agent ``i`` (from 0) in the closed-loop state."""
    return slice(N_AGENT * i, N_AGENT * (i + 1))


def split_agent(x_agent: SX) -> tuple[SX, SX, SX]:
    """``(q, q_dot, xc)`` of one agent's state."""
    return x_agent[0:9], x_agent[9:18], x_agent[18:N_AGENT]


def _agent_terms(q, q_dot, q_ddot, ctl, cp: ControllerParams, true_arm, a_true, truth, gravity):
    """V, nominal rate and the explicit residual terms that do not need a time derivative."""
    gains = cp.backstepping
    est = ctl["estimates"]
    v_uav = lyap.uav_lyapunov(
        ctl["e1"], ctl["e2"], ctl["e_att"], ctl["e_att_rate"], est, truth, gains
    )
    nom_uav = lyap.uav_nominal_rate(ctl["e1"], ctl["e2"], ctl["e_att"], ctl["e_att_rate"], gains)
    eta, eta_dot = q[6:9], q_dot[6:9]
    s = ctl["s"]
    a_hat = ctl["a_hat"]
    a_tilde = a_true - a_hat
    m_true = arm_mod.mass_matrix(eta, true_arm)
    v_arm = lyap.arm_lyapunov(s, m_true, a_tilde, cp.arm_gamma)
    nom_arm = lyap.arm_nominal_rate(s, cp.arm_kd)
    up_body = rotation_matrix(q[3:6]).T @ E3
    eta_dot_r = eta_dot - s
    eta_ddot_r = ctl["q_ddot_cd"][4:7] - cp.arm_lambda * (eta_dot - ctl["q_dot_cd"][4:7])
    # torque the true fixed-base arm model (5) needs for the actual joint acceleration
    needed = armc.arm_torque_model(
        eta, eta_dot, eta_dot, q_ddot[6:9], a_true, true_arm, gravity, up_body
    )
    d = needed - ctl["joint_torque"]
    # the controller's own model term, as it evaluated it (at the measured state):
    # tau = Phi_n(a_hat) - K_D s
    phi_n = ctl["joint_torque"] + cp.arm_kd * s
    phi_t = armc.arm_torque_model(
        eta, eta_dot, eta_dot_r, eta_ddot_r, a_true, true_arm, gravity, up_body
    )
    arm_coupling = ca.dot(s, d + phi_n - phi_t + ctl["Y"] @ a_tilde)
    # what the projection of the estimates adds to V_dot (symbolic/projection.py): each
    # estimate's weight 1/g in V as in lyap.uav_lyapunov and lyap.arm_lyapunov
    true_values = ca.vertcat(
        truth.mass, truth.inertia, truth.theta, truth.force, truth.torque, a_true
    )
    weights = ca.vertcat(
        1 / (gains.gamma_m * truth.mass),
        1 / (gains.gamma_inertia * truth.inertia),
        1 / gains.gamma_theta,
        1 / (gains.gamma_force * truth.mass),
        1 / (gains.gamma_torque * truth.inertia),
        1 / cp.arm_gamma,
    )
    estimates = ca.vertcat(est.mass, est.inertia, est.theta, est.force, est.torque, a_hat)
    projection = lyapunov_change(
        true_values, estimates, ctl["estimate_rate"], ctl["estimate_rate_projected"], weights
    )
    return {
        "V_uav": v_uav,
        "V_arm": v_arm,
        "V": v_uav + v_arm,
        "nominal_uav": nom_uav,
        "nominal_arm": nom_arm,
        "arm_coupling": arm_coupling,
        "projection": projection,
        "arm_disturbance": d,
    }


def _total_rate(expr: SX, x: SX, x_dot: SX, exo: Exogenous) -> SX:
    """Time derivative of ``expr(x, exo)`` along the closed loop and the inputs.

    The measurement noise is held over a step: it has no rate. ``load_ref`` stacks the pose
    and its derivatives, each the rate of the one before; nothing depends on the rate of the
    last (jerk, or crackle for the load-aware references).
    """
    ref_dot = ca.vertcat(exo.load_ref[5:], ca.SX.zeros(5))
    return (
        ca.jtimes(expr, x, x_dot)
        + ca.jtimes(expr, exo.load_ref, ref_dot)
        + ca.jtimes(expr, ca.vec(exo.wind), ca.vec(exo.wind_rate))
    )


def paper_references(load_ref: SX, load: LoadParams) -> list[dict[str, SX]]:
    """Each agent's desired end-effector trajectory from the load's, (6)."""
    return load_mod.ee_desired_trajectory(
        load_ref, load.length, load.cable_length_1, load.cable_length_2
    )


def load_coupling(
    x: SX,
    load_ref: SX,
    plants: list[AgentPlant],
    load: LoadParams,
    gravity: SX,
    refs: list[dict[str, SX]] | None = None,
) -> dict[str, SX]:
    """What ties the two agents together: load pose, tensions and references.

    The load pose and cable tensions (7)-(10) follow from both end-effectors; each agent's
    desired end-effector trajectory is ``refs``, by default the paper's (6).
    """
    refs = paper_references(load_ref, load) if refs is None else refs
    p_ee = [am.ee_position(x[agent_slice(i)][0:9], plants[i].arm) for i in range(2)]
    pose = load_mod.load_pose_from_ee(
        p_ee[0], p_ee[1], load.length, load.cable_length_1, load.cable_length_2
    )
    attach = [pose["attach_1"], pose["attach_2"]]
    tension = [load_mod.cable_tension(p_ee[i], attach[i], load.mass, gravity) for i in range(2)]
    return {"refs": refs, "p_ee": p_ee, "pose": pose, "tension": tension}


def agent_closed_loop(
    x_agent: SX,
    tension: SX,
    refs: dict[str, SX],
    wind: SX,
    noise: SX,
    plant: AgentPlant,
    controller: ControllerParams,
    gravity: SX,
    held: dict[str, SX] | None = None,
    control: Callable[[SX, SX, SX], dict[str, SX]] | None = None,
) -> dict[str, SX]:
    """One agent of the paper closed loop, given its cable's tension and its references.

    The controller sees ``q + noise``; the plant saturates the commands (or, with
    ``held``, is driven by held inputs while the controller state stays put) and pulls
    the end-effector with ``-tension``. ``control(q_measured, q_dot, xc)``: another
    controller than the paper's (``geometric_controls``). Returns ``x_dot`` (46),
    ``q_ddot`` and the controller's signals ``ctl`` (with the applied inputs).
    """
    q, q_dot, xc = split_agent(x_agent)
    if control is None:
        arm_ref = (refs["arm_v"], refs["arm_a"]) if "arm_v" in refs else None
        ctl = agent_controller(
            q + noise, q_dot, xc, refs["p"], refs["v"], refs["a"], controller, arm_ref
        )
    else:
        ctl = control(q + noise, q_dot, xc)
    if held is None:
        cmd = (ctl["thrust"], ctl["torque"], ctl["joint_torque"])
    else:
        cmd = (held["thrust"], held["torque"], held["joint_torque"])
    lim = plant.limits
    applied = (
        ca.fmin(ca.fmax(cmd[0], 0), lim.thrust_max),
        saturate(cmd[1], lim.torque_max),
        saturate(cmd[2], lim.joint_torque_max),
    )
    ctl["applied_thrust"], ctl["applied_torque"], ctl["applied_joint_torque"] = applied
    # (10)-(11): T_L,i is the cable's force on the load; the end-effector is pulled by -T_L,i
    ctl["cable_force_ee"] = -tension
    q_ddot = am.accelerations_body(
        q,
        q_dot,
        applied[0],
        applied[1],
        applied[2],
        ctl["cable_force_ee"],
        plant.uav_mass,
        plant.uav_inertia,
        plant.arm,
        gravity,
        wind,
    )
    xc_dot = ctl["xc_dot"] if held is None else ca.SX.zeros(xc.shape[0])
    return {"x_dot": ca.vertcat(q_dot, q_ddot, xc_dot), "q_ddot": q_ddot, "ctl": ctl}


def paper_closed_loop(
    x: SX,
    exo: Exogenous,
    plants: list[AgentPlant],
    controllers: list[ControllerParams],
    load: LoadParams,
    gravity: SX,
    with_lyapunov: bool = True,
    held: dict[str, SX] | None = None,
    refs: list[dict[str, SX]] | None = None,
    controls: list | None = None,
) -> dict[str, SX]:
    """Closed loop with the multibody plant and the quasi-static load.

    The plant saturates the commands at each agent's limits. With ``held`` (``thrust``
    (2,), ``torque`` and ``joint_torque`` (3x2)) the plant is driven by those inputs
    instead and the controller state does not move (the zero-order-hold plant). ``refs``:
    the end-effector references, by default the paper's (6); ``controls``: other
    controllers than the paper's (``_multibody_agents``).
    Returns ``x_dot`` and named signals for recording (per agent lists).
    """
    tied = load_coupling(x, exo.load_ref, plants, load, gravity, refs)
    out = _multibody_agents(
        x, exo, plants, controllers, tied["refs"], tied["tension"], gravity, with_lyapunov, held,
        controls=controls,
    )  # fmt: skip
    out.update({"p_ee": tied["p_ee"], "pose": tied["pose"]})
    return out


def _multibody_agents(
    x: SX,
    exo: Exogenous,
    plants: list[AgentPlant],
    controllers: list[ControllerParams],
    refs: list[dict[str, SX]],
    tension: list[SX],
    gravity: SX,
    with_lyapunov: bool,
    held: dict[str, SX] | None = None,
    payload_rate: SX | None = None,
    controls: list | None = None,
) -> dict[str, SX]:
    """The multibody agents (one per entry of ``plants``) pulled by their cables.

    With them, the Lyapunov bookkeeping.

    ``tension`` is each cable's force on the load; the design model's unknowns are defined
    from the agents' motion.

    ``payload_rate``: the rate of state entries after the agents' (the swinging payload),
    appended to ``x_dot`` so that time derivatives along the loop see it. ``controls``:
    per agent, another controller than the paper's (``agent_closed_loop``); it has no
    Lyapunov function (``with_lyapunov`` must be False).
    """
    assert controls is None or not with_lyapunov
    n = len(plants)
    agents = [split_agent(x[agent_slice(i)]) for i in range(n)]

    x_dot_parts, sig = [], {k: [] for k in ("ctl", "q_ddot", "truth", "thrust_vector")}
    for i in range(n):
        q, q_dot, xc = agents[i]
        pl = plants[i]
        held_i = None
        if held is not None:
            held_i = {
                "thrust": held["thrust"][i],
                "torque": held["torque"][:, i],
                "joint_torque": held["joint_torque"][:, i],
            }
        agent = agent_closed_loop(
            x[agent_slice(i)],
            tension[i],
            refs[i],
            exo.wind[:, i],
            exo.noise[:N_NOISE, i],
            pl,
            controllers[i],
            gravity,
            held_i,
            None if controls is None else controls[i],
        )
        ctl, q_ddot = agent["ctl"], agent["q_ddot"]
        applied = (ctl["applied_thrust"], ctl["applied_torque"], ctl["applied_joint_torque"])
        x_dot_parts.append(agent["x_dot"])
        rot = rotation_matrix(q[3:6])
        m_true = pl.uav_mass + ca.sum1(pl.arm.link_mass)
        thrust_vec = rot @ E3 * applied[0]
        f_dis = m_true * q_ddot[0:3] - thrust_vec + m_true * gravity * E3
        coupling = euler_couplings(q_dot[3:6])
        inertia = locked_inertia(pl, controllers[i].nsb.rest_posture[1:4])
        ix, iy, iz = inertia[0], inertia[1], inertia[2]
        gyro = ca.vertcat((iy - iz) * coupling[0], (iz - ix) * coupling[1], (ix - iy) * coupling[2])
        tau_dis = inertia * q_ddot[3:6] - gyro - ctl["torque"]
        truth = lyap.UavTruth(m_true, inertia, f_dis, tau_dis)
        sig["ctl"].append(ctl)
        sig["q_ddot"].append(q_ddot)
        sig["truth"].append(truth)
        sig["thrust_vector"].append(thrust_vec)
    if payload_rate is not None:
        x_dot_parts.append(payload_rate)
    x_dot = ca.vertcat(*x_dot_parts)
    out = {"x_dot": x_dot, "tension": tension, "refs": refs, **sig}
    if not with_lyapunov:
        return out
    lyap_terms = []
    for i in range(n):
        q, q_dot, _ = agents[i]
        pl, cp = plants[i], controllers[i]
        a_true = ca.vertcat(pl.arm.link_mass, tension[i][2])
        terms = _agent_terms(
            q, q_dot, sig["q_ddot"][i], sig["ctl"][i], cp, pl.arm, a_true, sig["truth"][i], gravity
        )
        lyap_terms.append(terms)
    # one forward sweep for every quantity whose time derivative is needed
    # with the tip load (the cable's vertical pull, constant on the quasi-static plant, not
    # on the swinging one), whose rate is the arm's share of the disturbance rate
    stacked = ca.vertcat(
        *[
            ca.vertcat(t["V_uav"], t["V_arm"], tr.force, tr.torque, tension[i][2])
            for i, (t, tr) in enumerate(zip(lyap_terms, sig["truth"], strict=True))
        ]
    )
    rates = _total_rate(stacked, x, x_dot, exo)
    for i in range(n):
        r = rates[9 * i : 9 * i + 9]
        terms, ctl, truth = lyap_terms[i], sig["ctl"][i], sig["truth"][i]
        est, gains = ctl["estimates"], controllers[i].backstepping
        terms["V_dot_uav"], terms["V_dot_arm"] = r[0], r[1]
        terms["lag"] = ca.dot(ctl["e2"], sig["thrust_vector"][i] - ctl["u"]) / truth.mass
        dist = ca.dot((truth.force - est.force) / gains.gamma_force, r[2:5]) / truth.mass
        dist += ca.dot((truth.torque - est.torque) / (gains.gamma_torque * truth.inertia), r[5:8])
        tip_tilde = tension[i][2] - ctl["a_hat"][3]
        dist += tip_tilde * r[8] / controllers[i].arm_gamma[3]
        terms["disturbance_rate"] = dist
    out["lyapunov"] = lyap_terms
    return out


def swing_closed_loop(
    x: SX,
    exo: Exogenous,
    plants: list[AgentPlant],
    controllers: list[ControllerParams],
    load: LoadParams | None,
    payload: PayloadModel,
    gravity: SX,
    with_lyapunov: bool = True,
    held: dict[str, SX] | None = None,
    refs: list[dict[str, SX]] | None = None,
    extra_rate: SX | None = None,
    controls: list | None = None,
) -> dict[str, SX]:
    """Closed loop with the multibody agents and the swinging payload on pull-only cables.

    The state is the agents' (``agent_slice``, one per cable) then the payload's 13
    (``payload_slice``). The controllers are the paper's, unchanged; their references are
    ``refs``, by default (6) with the load's nominal geometry (``load``, the paper's bar; None
    for another payload, with ``refs`` given), as if the cables hung vertically.
    ``held`` as for ``paper_closed_loop`` (the plant driven by given inputs, the
    controllers still). ``extra_rate``: the rate of states after the payload's (the
    load-aware references' correction filter), appended. ``controls`` as for
    ``paper_closed_loop``.
    """
    tied = swing_coupling(x, exo.load_ref, plants, load, payload, gravity, refs)
    rate = (
        tied["payload_rate"] if extra_rate is None else ca.vertcat(tied["payload_rate"], extra_rate)
    )
    out = _multibody_agents(
        x, exo, plants, controllers, tied["refs"], tied["tension"], gravity, with_lyapunov,
        held, payload_rate=rate, controls=controls,
    )  # fmt: skip
    out.update({k: tied[k] for k in ("p_ee", "pose", "cables", "quasi_static")})
    return out


def payload_slice(n_agents: int = 2) -> slice:
    """Slice of the payload's state in the swinging closed loop's state (after the agents)."""
    return slice(n_agents * N_AGENT, n_agents * N_AGENT + payload_mod.N_STATE)


def reference_filter_slice(n_filter: int, n_agents: int = 2) -> slice:
    """Slice of the ``n_filter`` states after the payload's (the references' filter)."""
    start = payload_slice(n_agents).stop
    return slice(start, start + n_filter)


def measurement_lag_slice(n_filter: int, n_lag: int, n_agents: int = 2) -> slice:
    """Slice of the ``n_lag`` states after the references' filter (the measurement's lag)."""
    start = reference_filter_slice(n_filter, n_agents).stop
    return slice(start, start + n_lag)


def swing_coupling(
    x: SX,
    load_ref: SX,
    plants: list[AgentPlant],
    load: LoadParams | None,
    payload: PayloadModel,
    gravity: SX,
    refs: list[dict[str, SX]] | None = None,
) -> dict[str, SX]:
    """What ties the agents to the swinging payload: cable forces, payload rate, references.

    One agent per cable (``len(plants)`` of each). Also the quasi-static pose (7)-(9) of the
    same end-effectors (the reference the swing is measured from; only for the paper's bar,
    ``load``: None for another payload, whose ``quasi_static`` is None and whose ``refs``
    must be given) and the payload's own pose as ``centre``, ``alpha``, ``beta`` of its body
    x axis (the bar's direction from attachment point 1 to 2). ``refs`` as for
    ``load_coupling``.
    """
    n = len(plants)
    if refs is None:
        refs = paper_references(load_ref, load)
    x_payload = x[payload_slice(n)]
    p_ee, v_ee = [], []
    for i in range(n):
        q, q_dot, _ = split_agent(x[agent_slice(i)])
        p = am.ee_position(q, plants[i].arm)
        p_ee.append(p)
        v_ee.append(ca.jtimes(p, q, q_dot))
    cables = payload_mod.cable_tensions(x_payload, ca.horzcat(*p_ee), ca.horzcat(*v_ee), payload)
    rate = payload_mod.payload_rate(x_payload, cables["force_payload"], payload, gravity)
    quasi = None
    if load is not None:
        quasi = load_mod.load_pose_from_ee(
            p_ee[0], p_ee[1], load.length, load.cable_length_1, load.cable_length_2
        )
    return {
        "refs": refs,
        "tension": [cables["force_payload"][:, i] for i in range(n)],
        "payload_rate": rate,
        "p_ee": p_ee,
        "cables": cables,
        "pose": payload_mod.bar_pose(x_payload),
        "quasi_static": quasi,
    }


def design_closed_loop(
    x: SX,
    exo: Exogenous,
    arms: list[ArmModel],
    truths: list[DesignTruth],
    controllers: list[ControllerParams],
    load: LoadParams,
    gravity: SX,
    with_lyapunov: bool = True,
    refs: list[dict[str, SX]] | None = None,
) -> dict[str, SX]:
    """Closed loop of the agents, each on the controllers' design model (matched case).

    The wind adds to each agent's constant ``F_dis``. ``refs`` as for ``load_coupling``.
    """
    wind, wind_rate = exo.wind, exo.wind_rate
    refs = paper_references(exo.load_ref, load) if refs is None else refs
    x_dot_parts, sig = [], {k: [] for k in ("ctl", "q_ddot", "truth", "thrust_vector")}
    p_ee = []
    n = len(truths)
    agents = [split_agent(x[agent_slice(i)]) for i in range(n)]
    for i in range(n):
        q, q_dot, xc = agents[i]
        tr, cp = truths[i], controllers[i]
        ctl = agent_controller(
            q + exo.noise[:N_NOISE, i], q_dot, xc, refs[i]["p"], refs[i]["v"], refs[i]["a"], cp
        )
        ctl["applied_thrust"] = ctl["thrust"]
        ctl["applied_torque"], ctl["applied_joint_torque"] = ctl["torque"], ctl["joint_torque"]
        ctl["cable_force_ee"] = -tr.tip_load * E3  # world frame: the body-frame pull below
        force = tr.force + wind[:, i]
        zeta_ddot = quad.translational_acceleration_from_force(ctl["u"], force, tr.mass, gravity)
        euler_ddot = quad.attitude_acceleration(q_dot[3:6], ctl["torque"], tr.torque, tr.inertia)
        up_body = rotation_matrix(q[3:6]).T @ E3
        eta_ddot = arm_mod.joint_acceleration(
            q[6:9],
            q_dot[6:9],
            ctl["joint_torque"],
            -tr.tip_load * up_body,
            arms[i],
            gravity * up_body,
        )
        q_ddot = ca.vertcat(zeta_ddot, euler_ddot, eta_ddot)
        x_dot_parts += [q_dot, q_ddot, ctl["xc_dot"]]
        sig["ctl"].append(ctl)
        sig["q_ddot"].append(q_ddot)
        sig["truth"].append(lyap.UavTruth(tr.mass, tr.inertia, force, tr.torque))
        sig["thrust_vector"].append(ctl["u"])
        p_ee.append(am.ee_position(q, arms[i]))
    x_dot = ca.vertcat(*x_dot_parts)
    pose = load_mod.load_pose_from_ee(
        p_ee[0], p_ee[1], load.length, load.cable_length_1, load.cable_length_2
    )
    out = {"x_dot": x_dot, "p_ee": p_ee, "pose": pose, "refs": refs, **sig}
    if not with_lyapunov:
        return out
    lyap_terms = []
    for i in range(n):
        q, q_dot, _ = agents[i]
        ctl, truth, tr = sig["ctl"][i], sig["truth"][i], truths[i]
        a_true = ca.vertcat(arms[i].link_mass, tr.tip_load)
        terms = _agent_terms(
            q, q_dot, sig["q_ddot"][i], ctl, controllers[i], arms[i], a_true, truth, gravity
        )
        terms["lag"] = ca.SX(0)  # the thrust vector is the commanded one
        est, gains = ctl["estimates"], controllers[i].backstepping
        terms["disturbance_rate"] = (
            ca.dot((truth.force - est.force) / gains.gamma_force, wind_rate[:, i]) / truth.mass
        )
        lyap_terms.append(terms)
    stacked = ca.vertcat(*[ca.vertcat(t["V_uav"], t["V_arm"]) for t in lyap_terms])
    rates = _total_rate(stacked, x, x_dot, exo)
    for i in range(n):
        lyap_terms[i]["V_dot_uav"], lyap_terms[i]["V_dot_arm"] = rates[2 * i], rates[2 * i + 1]
    out["lyapunov"] = lyap_terms
    return out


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
    agents = [split_agent(x[agent_slice(i)]) for i in range(2)]
    p_ee = [am.ee_position(agents[i][0], plants[i].arm) for i in range(2)]
    if load is None:
        x_payload = x[payload_slice()]
        p, v, quat, omega_b = payload_mod.split_state(x_payload)
        rot = payload_mod.rotation_from_quaternion(quat)
        measured = geo.PayloadMeasurement(p, v, rot, rot @ omega_b)
        attach, attach_vel = payload_mod.attachment_points(x_payload, model)
    else:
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
    # (the geometric controller has no NSB reference there), both integrating the same error
    integral = 0.5 * (agents[0][2][0:3] + agents[1][2][0:3])
    vehicle_mass = ca.vertcat(
        *[plants[i].uav_mass + ca.sum1(controllers[i].arm.link_mass) for i in range(2)]
    )
    wrench = geo.cable_forces(measured, load_ref, model, gains, gravity, integral, vehicle_mass)
    # each vehicle's desired cable direction, its rates and attitude, from the desired motion
    rest_yaw = ca.vertcat(*[controllers[i].nsb.rest_posture[0] for i in range(2)])
    desired = geo.feedforward(load_ref, model, vehicle_mass, rest_yaw, gravity)
    controls = []
    for i in range(2):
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
