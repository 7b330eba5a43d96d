"""The swinging plant of a scenario as a MuJoCo model (MJCF), an engine not written here.

For the tests to compare against, and for ``examples/mujoco_cosim.py`` to fly the packaged
controller in.

Each aerial manipulator is a free body (the quadrotor, inertia about its centre of mass)
with three hinged links as the docs describe them: joint 1 about body z at the mount,
joints 2 and 3 about the turned y axis, links hanging along -z at zero angles, centres of
mass at their fractions, diagonal inertias in the links' frames. The bar is a free body
with its full inertia tensor (any rigid payload of a team: its attachment points and tensor
from ``runtime/scenario/team.py``). Each cable is a spatial tendon between an end-effector site
and an attachment site with a dead-band spring (``springlength="0 L"``): no force up to its
length, ``k (l - L)`` beyond it, the same pull-only spring as ``symbolic/payload.py``
(MuJoCo's tendon damping would also act while slack, so the tendons are undamped; with
``cable_dampers`` a motor on each tendon carries the cable's damper, set every step by
``set_cable_dampers`` to what the project's cable adds to the spring: the tension
``max(0, k s + c s_dot)`` while taut, zero while slack). With ``sensors`` each
vehicle carries what a flight computer reads: the position, world velocity, attitude
quaternion and gyro (body rates) at its centre of mass, and each joint's angle and rate.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from runtime.core import layout
from runtime.scenario import Scenario


def _v(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def mjcf(
    sc: Scenario,
    dt: float,
    integrator: str = "RK4",
    sensors: bool = False,
    cable_dampers: bool = False,
) -> str:
    """The MJCF text of the scenario's swinging plant, ``integrator`` at step ``dt`` [s].

    ``cable_dampers``: a motor on each cable after the agents' seven each (its force set by
    ``set_cable_dampers`` before every step).
    """
    agents = []
    for i, a in enumerate(sc.agents, start=1):
        arm = a.arm
        lengths, frac = arm.link_length_m, arm.com_fraction
        links = ""
        # innermost last: build link 3, then wrap it in link 2, then in link 1
        for k in (2, 1, 0):
            axis = "0 0 1" if k == 0 else "0 1 0"
            pos = arm.mount_m if k == 0 else (0.0, 0.0, -lengths[k - 1])
            site = f'<site name="ee{i}" pos="0 0 {-lengths[2]!r}"/>' if k == 2 else ""
            links = (
                f'<body name="link{k + 1}_{i}" pos="{_v(pos)}">'
                f'<joint name="eta{k + 1}_{i}" type="hinge" axis="{axis}"/>'
                f'<inertial pos="0 0 {-frac[k] * lengths[k]!r}" mass="{arm.link_mass_kg[k]!r}" '
                f'diaginertia="{_v(arm.link_inertia_kg_m2[k])}"/>{site}{links}</body>'
            )
        agents.append(
            f'<body name="uav{i}"><freejoint/>'
            f'<inertial pos="0 0 0" mass="{a.uav.mass_kg!r}" '
            f'diaginertia="{_v(a.uav.inertia_kg_m2)}"/>'
            f'<site name="rotor{i}"/>{links}</body>'
        )
    # body-fixed thrust and torques (a site's frame moves with the body within each RK4
    # stage, as the project's plant's thrust does), then the joint motors
    motors = ""
    for i in range(1, len(sc.agents) + 1):
        for gear in ("0 0 1 0 0 0", "0 0 0 1 0 0", "0 0 0 0 1 0", "0 0 0 0 0 1"):
            motors += f'<motor site="rotor{i}" gear="{gear}" ctrllimited="false"/>'
        for k in range(1, 4):
            motors += f'<motor joint="eta{k}_{i}" gear="1" ctrllimited="false"/>'
    p = cable_params(sc)
    if cable_dampers:
        for i in range(len(p.cable_length_m)):
            motors += f'<motor tendon="cable{i + 1}" gear="1" ctrllimited="false"/>'
    sites = "".join(f'<site name="a{i + 1}" pos="{_v(pt)}"/>' for i, pt in enumerate(p.attach_m))
    bar = (
        f'<body name="bar"><freejoint/><inertial pos="0 0 0" mass="{p.mass_kg!r}" '
        f'fullinertia="{_v(p.inertia_kg_m2)}"/>{sites}</body>'
    )
    tendons = "".join(
        f'<spatial name="cable{i + 1}" springlength="0 {p.cable_length_m[i]!r}" '
        f'stiffness="{p.stiffness_n_m[i]!r}" damping="0">'
        f'<site site="ee{i + 1}"/><site site="a{i + 1}"/></spatial>'
        for i in range(len(p.cable_length_m))
    )
    readings = ""
    if sensors:
        for i in range(1, len(sc.agents) + 1):
            readings += (
                f'<framepos name="pos{i}" objtype="site" objname="rotor{i}"/>'
                f'<framelinvel name="vel{i}" objtype="site" objname="rotor{i}"/>'
                f'<framequat name="quat{i}" objtype="site" objname="rotor{i}"/>'
                f'<gyro name="gyro{i}" site="rotor{i}"/>'
            )
            for k in (1, 2, 3):
                readings += f'<jointpos name="eta{k}_{i}" joint="eta{k}_{i}"/>'
                readings += f'<jointvel name="eta{k}_dot_{i}" joint="eta{k}_{i}"/>'
    return (
        '<mujoco model="swing"><compiler angle="radian"/>'
        f'<option timestep="{dt!r}" integrator="{integrator}" '
        f'gravity="0 0 {-sc.world.gravity_m_s2!r}"/>'
        f"<worldbody>{''.join(agents)}{bar}</worldbody><tendon>{tendons}</tendon>"
        f"<actuator>{motors}</actuator><sensor>{readings}</sensor></mujoco>"
    )


def cable_params(sc: Scenario):
    """The payload and cable parameters of a scenario's swinging or team plant."""
    return sc.team_payload if sc.plant == "team" else sc.payload.params(sc.load)


def n_agents(model) -> int:
    """The model's aerial manipulators (bodies ``uav1`` … ``uavN``)."""
    return sum(model.body(i).name.startswith("uav") for i in range(model.nbody))


def set_cable_dampers(model, data, sc: Scenario) -> None:
    """Each cable's damper force, from the tendons' lengths and rates of ``data``.

    The project's cable pulls with ``T = max(0, k s + c s_dot)`` while its stretch ``s``
    is positive and not at all while slack; MuJoCo's dead-band spring gives ``k s``, so the
    motor adds ``T - k s`` (a tension: negative along the tendon). Call it after
    ``mj_step1`` (lengths and rates of the current state), before ``mj_step2``.
    """
    p = cable_params(sc)
    first = 7 * n_agents(model)
    for i, length in enumerate(p.cable_length_m):
        s = data.ten_length[i] - length
        spring = p.stiffness_n_m[i] * s
        extra = max(-spring, p.damping_n_s_m[i] * data.ten_velocity[i]) if s > 0 else 0.0
        data.ctrl[first + i] = -extra


def zyx_quaternion(euler) -> np.ndarray:
    """``[w, x, y, z]`` of ``Rz(psi) Ry(theta) Rx(phi)``."""
    x, y, z, w = Rotation.from_euler("ZYX", [euler[2], euler[1], euler[0]]).as_quat()
    return np.array([w, x, y, z])


def set_state(model, data, x: np.ndarray, n_agent: int) -> None:
    """MuJoCo's ``qpos``/``qvel`` from the project's swing state (agents, then payload)."""
    import mujoco

    n = n_agents(model)
    n_q = layout.size("coordinates")
    position, euler = (layout.block("coordinates", b) for b in ("position", "euler"))
    for i in range(n):
        q = x[n_agent * i :][:n_q]
        q_dot = x[n_agent * i + n_q :][:n_q]
        j = model.jnt_qposadr[model.body_jntadr[model.body(f"uav{i + 1}").id]]
        d = model.jnt_dofadr[model.body_jntadr[model.body(f"uav{i + 1}").id]]
        data.qpos[j : j + 3] = q[position]
        data.qpos[j + 3 : j + 7] = zyx_quaternion(q[euler])
        phi, theta = (q[layout.index("coordinates", "euler", k)] for k in (0, 1))
        w_mat = np.array(
            [
                [1, 0, -np.sin(theta)],
                [0, np.cos(phi), np.sin(phi) * np.cos(theta)],
                [0, -np.sin(phi), np.cos(phi) * np.cos(theta)],
            ]
        )
        data.qvel[d : d + 3] = q_dot[position]
        data.qvel[d + 3 : d + 6] = w_mat @ q_dot[euler]  # body rates
        for k in range(3):
            jid = model.joint(f"eta{k + 1}_{i + 1}").id
            data.qpos[model.jnt_qposadr[jid]] = q[layout.index("coordinates", "joints", k)]
            data.qvel[model.jnt_dofadr[jid]] = q_dot[layout.index("coordinates", "joints", k)]
    xp = x[n * n_agent :][: layout.size("payload_state")]
    part = {b: xp[layout.block("payload_state", b)] for b in ("position", "velocity")}
    quat = xp[layout.block("payload_state", "quaternion")]
    omega = xp[layout.block("payload_state", "angular_velocity")]
    j = model.jnt_qposadr[model.body_jntadr[model.body("bar").id]]
    d = model.jnt_dofadr[model.body_jntadr[model.body("bar").id]]
    data.qpos[j : j + 3], data.qpos[j + 3 : j + 7] = part["position"], quat / np.linalg.norm(quat)
    data.qvel[d : d + 3], data.qvel[d + 3 : d + 6] = part["velocity"], omega
    mujoco.mj_forward(model, data)


def apply_inputs(model, data, thrust, torque, joint_torque) -> None:
    """Thrust along each body z, body torques and joint torques, for the next step."""
    ctrl = []
    for i in range(len(thrust)):
        ctrl += [thrust[i], *torque[:, i], *joint_torque[:, i]]
    data.ctrl[: len(ctrl)] = ctrl  # the agents' motors first (then the cables' dampers)
