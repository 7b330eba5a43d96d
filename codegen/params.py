"""Layouts of the parameter vectors that every generated function takes as inputs.

A physical parameter is never a constant in the C: it is one field of a named vector.
The field order and units are written into ``generated/manifest.json`` so that the
runtime (and anyone calling the C directly) can pack the vectors by name.
"""

from __future__ import annotations

import math

from codegen.declare import Field, Key, ParamVector, _series, _xyz, key, key_series, key_xyz
from symbolic.controller import ESTIMATE_NAMES

UAV = ParamVector.declared(
    "uav",
    "Quadrotor body (Table I).",
    "agents.N.uav",
    (
        key("mass_kg", 0.9, "mass", "kg", "quadrotor body mass, without the arm"),
        key_xyz(
            "inertia_kg_m2", (3.2e-3, 3.2e-3, 5e-3), "inertia", "kg m^2",
            "principal inertia of the quadrotor body",
        ),
    ),
)  # fmt: skip

_LINK_INERTIA = [
    Field(f"link_{k + 1}_inertia_{a}", "kg m^2", f"inertia of link {k + 1} about its own {a}")
    for k in range(3)
    for a in "xyz"
]

ARM = ParamVector(
    "arm",
    "3-DOF arm (Table I); geometry documented in symbolic/arm.py.",
    (
        *_series("link_mass", 3, "kg", "link mass"),
        *_series("link_length", 3, "m", "link length"),
        *_series("com_fraction", 3, "1", "centre of mass along the link, from its proximal joint"),
        *_LINK_INERTIA,
        *_xyz("mount", "m", "position of joint 1 in the quadrotor body frame"),
    ),
)

LOAD = ParamVector.declared(
    "load",
    "Cable-suspended bar (Table I).",
    "load",
    (
        key("mass_kg", 0.1, "mass", "kg", "load mass m_L"),
        key("length_m", 2.0, "length", "m", "bar length L_L"),
        Key(
            "cable_length_m", (0.5, 0.5), "cable lengths L_str,1, L_str,2",
            (
                Field("cable_length_1", "m", "cable length of agent 1, L_str,1"),
                Field("cable_length_2", "m", "cable length of agent 2, L_str,2"),
            ),
        ),
    ),
)  # fmt: skip

WORLD = ParamVector.declared(
    "world",
    "Environment.",
    "world",
    (key("gravity_m_s2", 9.81, "gravity", "m/s^2", "gravitational acceleration g"),),
)

MODEL_VECTORS = (UAV, ARM, LOAD, WORLD)

#: One agent's estimates (``symbolic.controller.ESTIMATE_NAMES``) and their units, in order:
#: mass, inertias, Theta, forces, torques, link masses, tip load.
_ESTIMATE_UNITS = tuple(
    zip(
        ESTIMATE_NAMES,
        ("kg",) + ("kg m^2",) * 3 + ("1",) * 3 + ("N",) * 3 + ("N m",) * 3 + ("kg",) * 3 + ("N",),
        strict=True,
    )
)

CTRL = ParamVector(
    "ctrl",
    "One agent's controller: backstepping (17)-(20), NSB (16) with subtasks, arm, filter.",
    (
        *_xyz("c1", "1/s", "backstepping gain c1"),
        *_xyz("c2", "1/s", "backstepping gain c2"),
        *[Field(f"c{k}", "1/s", f"backstepping gain c{k}") for k in range(3, 9)],
        Field("gamma_m", "1", "adaptation rate of m_hat (19)"),
        Field("gamma_Ix", "1", "adaptation rate of Ix_hat (19)"),
        Field("gamma_Iy", "1", "adaptation rate of Iy_hat (19)"),
        Field("gamma_Iz", "1", "adaptation rate of Iz_hat (19)"),
        Field("gamma_Theta_phi", "1", "adaptation rate of Theta_phi_hat (19)"),
        Field("gamma_Theta_theta", "1", "adaptation rate of Theta_theta_hat (19)"),
        Field("gamma_Theta_psi", "1", "adaptation rate of Theta_psi_hat (19)"),
        Field("gamma_Fx", "1", "adaptation rate of Fx_hat (20)"),
        Field("gamma_Fy", "1", "adaptation rate of Fy_hat (20)"),
        Field("gamma_Fz", "1", "adaptation rate of Fz_hat (20)"),
        Field("gamma_tau_x", "1", "adaptation rate of tau_x_hat (20)"),
        Field("gamma_tau_y", "1", "adaptation rate of tau_y_hat (20)"),
        Field("gamma_tau_z", "1", "adaptation rate of tau_z_hat (20)"),
        *_xyz("nsb_gain", "1/s", "Lambda_NSB of the main task (16)"),
        Field("activation_radius", "m", "R: obstacle task active inside this distance"),
        Field("blend_width", "m", "obstacle task fades in between R and R - blend_width"),
        Field("obstacle_gain", "1/s", "gain of the obstacle task"),
        Field("obstacle_above_main", "1", "0: tracking outranks avoidance (paper); 1: reverse"),
        *_series("joint_lower", 3, "rad", "lower joint limit"),
        *_series("joint_upper", 3, "rad", "upper joint limit"),
        Field("joint_margin", "rad", "joint-limit task active within this margin"),
        Field("joint_gain", "1/s", "gain of the joint-limit task"),
        Field("rest_psi", "rad", "rest yaw"),
        *_series("rest_eta", 3, "rad", "rest joint angle"),
        Field("rest_gain", "1/s", "gain of the rest-posture task"),
        Field("damping_max", "m", "largest damping of the pseudo-inverse"),
        Field("damping_threshold", "m^3", "damping acts below this sqrt(det(Jc Jc^T))"),
        Field("arm_lambda", "1/s", "Slotine-Li Lambda (Table I K_p)"),
        Field("arm_kd", "N m s/rad", "Slotine-Li K_D (Table I K_d)"),
        *_series("arm_gamma", 3, "1", "adaptation rate of the link mass estimate (Table I K_eta)"),
        Field("arm_gamma_tip", "1", "adaptation rate of the tip-load estimate"),
        Field("filter_omega", "rad/s", "natural frequency of the roll/pitch command filter"),
        Field("filter_damping", "1", "damping ratio of the roll/pitch command filter"),
        Field(
            "arm_path_threshold",
            "m^3",
            "load-aware agent: the collocated path's inverse is damped below this "
            "sqrt(det(J_a J_a^T))",
        ),
        Field(
            "joint_reaction",
            "1",
            "load-aware agent: 1 adds the reactions of joints 1 and 2 to the body torque; 0 the "
            "paper's",
        ),
        Field("dead_zone_position", "m/s", "load-aware agent: dead zone of m_hat, F_hat on |e2|"),
        Field(
            "dead_zone_attitude",
            "rad/s",
            "load-aware agent: dead zone of each axis's I, Theta, tau estimates on |e_att_rate|",
        ),
        Field("dead_zone_arm", "rad/s", "load-aware agent: dead zone of the arm estimates on |s|"),
        Field("projection", "1", "0: the paper's adaptive laws; 1: estimates projected"),
        Field("projection_layer", "1", "projection layer width, fraction of upper - lower"),
        *[
            Field(f"{name}_{side}", unit, f"{side} bound of the estimate {name}")
            for name, unit in _ESTIMATE_UNITS
            for side in ("lower", "upper")
        ],
    ),
)

OBSTACLE = ParamVector(
    "obstacle",
    "The obstacle the quadrotors avoid.",
    (
        *_xyz("position", "m", "obstacle position (a point on the pole's axis for a pole)"),
        Field("vertical_weight", "1", "1: point obstacle (3-D distance); 0: vertical pole"),
    ),
)

TRUTH = ParamVector.declared(
    "truth",
    "Constant unknowns of the design model (matched scenario), per agent.",
    "agents.N.truth",
    (
        key("mass_kg", 1.2, "mass", "kg", "mass m of the translational design model"),
        key_xyz(
            "inertia_kg_m2", (3.2e-3, 3.2e-3, 5e-3), "inertia", "kg m^2",
            "inertia of the attitude design model",
        ),
        key_xyz(
            "force_n", (0.1, -0.05, -0.5), "force", "N",
            "constant disturbance force F_dis, world frame",
        ),
        key_xyz(
            "torque_n_m", (0.01, -0.02, 0.005), "torque", "N m",
            "constant disturbance torque tau_dis, body frame",
        ),
        key("tip_load_n", 0.49, "tip_load", "N", "constant downward pull on the end-effector"),
    ),
)  # fmt: skip

EVENTS = ParamVector.declared(
    "events",
    "Plant changes at a given time, applied from the first step that starts at or after it "
    "(the paper's load-mass step, Section V).",
    "events",
    (
        key("load_mass_after_kg", 0.2, "load_mass_after", "kg", "load mass after the step"),
        key(
            "load_mass_step_time_s", 40.0, "load_mass_step_time", "s", "time of the load-mass step"
        ),
    ),
)

LIMITS = ParamVector.declared(
    "limits",
    "Actuator limits of one agent; the paper plant saturates the commands (inf: none).",
    "agents.N.limits",
    (
        key("thrust_max_n", math.inf, "thrust_max", "N", "largest thrust (thrust is also >= 0)"),
        key_xyz(
            "torque_max_n_m", (math.inf,) * 3, "torque_max", "N m",
            "largest body torque magnitude per axis",
        ),
        key_series(
            "joint_torque_max_n_m", (math.inf,) * 3, "joint_torque_max", "N m",
            "largest joint torque magnitude",
        ),
    ),
)  # fmt: skip

#: Cables of the rigid payload: the paper's bar (a team's N: closed_loop.team_functions).
N_CABLES = 2

_INERTIA_ENTRIES = ("xx", "yy", "zz", "xy", "xz", "yz")


def payload_vector(n_cables: int) -> ParamVector:
    """The rigid payload on ``n_cables`` pull-only cables (``symbolic/payload.py``)."""
    per_cable = []
    for i in range(1, n_cables + 1):
        per_cable += [
            *_xyz(f"attach_{i}", "m", f"attachment point of cable {i}, body frame from the CoM"),
            Field(f"cable_length_{i}", "m", f"unstretched length of cable {i}"),
            Field(f"stiffness_{i}", "N/m", f"stiffness of cable {i} (pulls only)"),
            Field(f"damping_{i}", "N s/m", f"damping of cable {i}, while taut"),
        ]
    return ParamVector(
        "payload",
        f"Rigid payload on {n_cables} pull-only spring-damper cables.",
        (
            Field("mass", "kg", "payload mass"),
            *[
                Field(f"inertia_{e}", "kg m^2", f"inertia tensor about the CoM, body frame, {e}")
                for e in _INERTIA_ENTRIES
            ],
            *per_cable,
        ),
    )


PAYLOAD = payload_vector(N_CABLES)

#: The swing feedback, its measurement and the references' options: the last fields of the
#: bar's ``LOAD_AWARE`` and of a team's ``team_reference_vector``.
_FEEDBACK_FIELDS = (
    Field("feedback_position", "1/s^2", "swing feedback: payload position error gain"),
    Field("feedback_velocity", "1/s", "swing feedback: payload velocity error gain"),
    Field("feedback_swing_rate", "1/s", "swing feedback: acceleration per swing rate"),
    Field("feedback_swing_washout", "rad/s", "swing feedback: washout of that correction"),
    Field("filter_omega", "rad/s", "natural frequency of the correction's filter"),
    Field("filter_damping", "-", "damping ratio of the correction's filter"),
    Field(
        "measurement_from_cables",
        "-",
        "swing feedback's source: 0 markers at the attachment points, 1 cable directions",
    ),
    Field("measurement_delay", "s", "swing feedback's measurement lag (0: none)"),
    Field(
        "tilt_feedforward",
        "-",
        "1: references for the vehicle at its feedforward tilt; 0: level, as (16)",
    ),
    Field(
        "cable_lead",
        "-",
        "1: each cable along the force that moves the payload on its path; 0: vertical, as (6)",
    ),
    Field(
        "swing_arm_share", "-", "fraction of the swing-damping correction the joints realise alone"
    ),
    Field(
        "correction_arm_share",
        "-",
        "fraction of the position/velocity correction the joints realise alone",
    ),
    Field(
        "swing_rate_measured_top",
        "-",
        "swing rate against 1: each end-effector's measured velocity (vehicle level); 0: its "
        "reference velocity",
    ),
)

LOAD_AWARE = ParamVector(
    "load_aware",
    "The load-aware references' model of the payload (beyond the paper): a bar, a solid "
    "cylinder with a cable at each end. Nominal values, not changed by the load-mass step.",
    (
        Field("mass", "kg", "payload mass"),
        Field("length", "m", "bar length, between the attachment points"),
        Field("radius", "m", "bar radius (axial inertia m r^2 / 2)"),
        *_series("cable_length", N_CABLES, "m", "unstretched cable length"),
        *_series("stiffness", N_CABLES, "N/m", "cable stiffness (the references add the stretch)"),
        *_FEEDBACK_FIELDS,
    ),
)


def team_reference_vector(n_agents: int) -> ParamVector:
    """The team references' nominal payload (any rigid body, ``n_agents`` cables).

    Named ``load_aware`` as the bar's: the same role, a general layout (mass, inertia
    tensor, attachment points, cable lengths and stiffness, then the swing feedback's
    gains and measurement). The paper's controller of a team reads only its geometry.
    """
    per_cable = []
    for i in range(1, n_agents + 1):
        per_cable += [
            *_xyz(f"attach_{i}", "m", f"attachment point of cable {i}, body frame from the CoM"),
            Field(f"cable_length_{i}", "m", f"unstretched length of cable {i}"),
            Field(f"stiffness_{i}", "N/m", f"stiffness of cable {i} (references add its stretch)"),
        ]
    return ParamVector(
        "load_aware",
        f"The references' model of a rigid payload on {n_agents} cables (nominal values, "
        "not changed by the load-mass step), and the swing feedback's gains.",
        (
            Field("mass", "kg", "payload mass"),
            *[
                Field(f"inertia_{e}", "kg m^2", f"inertia tensor about the CoM, body frame, {e}")
                for e in _INERTIA_ENTRIES
            ],
            *per_cable,
            *_FEEDBACK_FIELDS,
        ),
    )


GEOMETRIC = ParamVector.declared(
    "geometric",
    "The geometric baseline's loops (symbolic/geometric.py; beyond the paper). Its payload "
    "model is the [load_aware] table's; natural frequencies nested from the payload "
    "(slowest) to the attitude (fastest), all critically damped by default.",
    "geometric",
    (
        key(
            "payload_omega_rad_s", 0.5, "payload_omega", "rad/s",
            "natural frequency of the payload's horizontal loop (it acts through the "
            "swinging cables)",
        ),
        key(
            "payload_vertical_omega_rad_s", 3.0, "payload_vertical_omega", "rad/s",
            "natural frequency of the payload's vertical loop (the vehicles move with it on "
            "taut cables)",
        ),
        key(
            "payload_damping", 1.0, "payload_damping", "-",
            "damping ratio of the payload position and attitude loops",
        ),
        key(
            "payload_integral", 0.5, "payload_integral", "-",
            "integral gain of the payload loops, times omega^3 (a loop is stable below 2 z)",
        ),
        key(
            "payload_attitude_omega_rad_s", 0.5, "payload_attitude_omega", "rad/s",
            "natural frequency of the payload attitude loop",
        ),
        key(
            "cable_omega_rad_s", 2.0, "cable_omega", "rad/s",
            "natural frequency of each cable-direction loop (faster than the payload's, "
            "slower than attitude)",
        ),
        key(
            "cable_damping", 1.0, "cable_damping", "-",
            "damping ratio of each cable-direction loop",
        ),
        key(
            "attitude_omega_rad_s", 15.0, "attitude_omega", "rad/s",
            "natural frequency of each quadrotor's attitude loop",
        ),
        key(
            "attitude_damping", 1.0, "attitude_damping", "-",
            "damping ratio of each quadrotor's attitude loop",
        ),
    ),
)  # fmt: skip

ALL_VECTORS = (
    UAV,
    ARM,
    LOAD,
    WORLD,
    CTRL,
    OBSTACLE,
    TRUTH,
    EVENTS,
    LIMITS,
    PAYLOAD,
    LOAD_AWARE,
    GEOMETRIC,
)
