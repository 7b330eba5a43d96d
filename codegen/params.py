"""Layouts of the parameter vectors that every generated function takes as inputs.

A physical parameter is never a constant in the C: it is one field of a named vector.
The field order and units are written into ``generated/manifest.json`` so that the
runtime (and anyone calling the C directly) can pack the vectors by name.
"""

from __future__ import annotations

import math

from codegen.declare import Field, Key, ParamVector, _series, _xyz, key, key_series, key_xyz
from symbolic.controller import ESTIMATE_NAMES
from symbolic.load import BAR_CABLES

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

ARM = ParamVector.declared(
    "arm",
    "3-DOF arm (Table I); geometry documented in symbolic/arm.py.",
    "agents.N.arm",
    (
        key_series("link_mass_kg", (0.1,) * 3, "link_mass", "kg", "link mass"),
        key_series("link_length_m", (0.4, 0.2, 0.2), "link_length", "m", "link length"),
        Key("com_fraction", (0.5,) * 3,
            "centre of mass of each link as a fraction of its length from its proximal joint",
            tuple(_series("com_fraction", 3, "1",
                          "centre of mass along the link, from its proximal joint"))),
        Key("link_inertia_kg_m2", ((0.03,) * 3,) * 3,
            "diagonal inertia of each link about its own x, y, z (Table I: 0.03)",
            tuple(Field(f"link_{k + 1}_inertia_{a}", "kg m^2",
                        f"inertia of link {k + 1} about its own {a}")
                  for k in range(3) for a in "xyz")),
        Key("mount_m", (0.0, 0.0, -0.1),
            "joint 1 in the quadrotor body frame (not in the paper: 10 cm below the centre)",
            tuple(_xyz("mount", "m", "position of joint 1 in the quadrotor body frame"))),
    ),
)  # fmt: skip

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

_G = "1/s"

CTRL = ParamVector.declared(
    "ctrl",
    "One agent's controller: backstepping (17)-(20), NSB (16) with subtasks, arm, filter.",
    "agents.N.controller",
    (
        Key("c1", (1.0,) * 3, "backstepping gain c1 per axis (Table I)",
            tuple(_xyz("c1", _G, "backstepping gain c1"))),
        Key("c2", (1.0,) * 3, "backstepping gain c2 per axis (Table I)",
            tuple(_xyz("c2", _G, "backstepping gain c2"))),
        Key("c_att", (5.0, 5.0, 10.0, 10.0, 1.0, 1.0), "attitude gains c3 .. c8 (Table I)",
            tuple(Field(f"c{k}", _G, f"backstepping gain c{k}") for k in range(3, 9))),
        key("gamma_m", 0.1, "gamma_m", "1", "adaptation rate of m_hat (19)"),
        Key("gamma_inertia", (0.5, 1.0, 100.0), "rates of Ix_hat, Iy_hat, Iz_hat (19)",
            tuple(Field(f"gamma_I{a}", "1", f"adaptation rate of I{a}_hat (19)") for a in "xyz")),
        Key("gamma_theta", (1e5, 1e5, 1e6),
            "rates of Theta_phi, Theta_theta, Theta_psi (19): Table I's subscript 1 (agent 1)",
            tuple(Field(f"gamma_Theta_{a}", "1", f"adaptation rate of Theta_{a}_hat (19)")
                  for a in ("phi", "theta", "psi"))),
        Key("gamma_force", (1.0,) * 3, "rates of the force estimates (20)",
            tuple(Field(f"gamma_F{a}", "1", f"adaptation rate of F{a}_hat (20)") for a in "xyz")),
        Key("gamma_torque", (10.0, 10.0, 1.0), "rates of the torque estimates (20)",
            tuple(Field(f"gamma_tau_{a}", "1", f"adaptation rate of tau_{a}_hat (20)")
                  for a in "xyz")),
        Key("nsb_gain", (1.0,) * 3, "Lambda_NSB (Table I)",
            tuple(_xyz("nsb_gain", _G, "Lambda_NSB of the main task (16)"))),
        Key("activation_radius_m", 0.9, "R of Table I: the obstacle task acts inside this "
            "distance", (Field("activation_radius", "m", "R: obstacle task active inside this "
                               "distance"),)),
        Key("blend_width_m", 0.2, "the obstacle task fades in over this width inside R",
            (Field("blend_width", "m", "obstacle task fades in between R and R - blend_width"),)),
        Key("obstacle_gain", 10.0, "obstacle task gain (3-10; 10 keeps r with the arm's short "
            "reach)", (Field("obstacle_gain", _G, "gain of the obstacle task"),)),
        Key("obstacle_above_main", False, "put obstacle avoidance above end-effector tracking",
            (Field("obstacle_above_main", "1", "0: tracking outranks avoidance (paper); 1: "
                   "reverse"),)),
        Key("joint_lower_rad", (-3.0, -1.5, -2.5), "lower joint limits",
            tuple(_series("joint_lower", 3, "rad", "lower joint limit"))),
        Key("joint_upper_rad", (3.0, 1.5, 2.5), "upper joint limits",
            tuple(_series("joint_upper", 3, "rad", "upper joint limit"))),
        Key("joint_margin_rad", 0.2, "joint-limit task margin",
            (Field("joint_margin", "rad", "joint-limit task active within this margin"),)),
        Key("joint_gain", 2.0, "joint-limit task gain",
            (Field("joint_gain", _G, "gain of the joint-limit task"),)),
        key("rest_psi_rad", 0.0, "rest_psi", "rad", "rest yaw"),
        Key("rest_eta_rad", (0.0, -0.6, -0.3),
            "rest joint angles: the arm reaching forward and down, the end-effector 0.27 m "
            "ahead of the mount, so that joint 1 and yaw can move it sideways (on the joint-1 "
            "axis the quadrotor could not side-step an obstacle in the null space)",
            tuple(_series("rest_eta", 3, "rad", "rest joint angle"))),
        Key("rest_gain", 1.0, "rest-posture task gain",
            (Field("rest_gain", _G, "gain of the rest-posture task"),)),
        Key("damping_max_m", 0.05, "largest pseudo-inverse damping",
            (Field("damping_max", "m", "largest damping of the pseudo-inverse"),)),
        Key("damping_threshold", 0.5, "damping acts below this sqrt(det(Jc Jc^T)) (Jc Jc^T >= I "
            "here)", (Field("damping_threshold", "m^3", "damping acts below this "
                            "sqrt(det(Jc Jc^T))"),)),
        Key("arm_lambda", 1.0, "Slotine-Li Lambda = Table I K_p",
            (Field("arm_lambda", _G, "Slotine-Li Lambda (Table I K_p)"),)),
        Key("arm_kd", 1.0, "Slotine-Li K_D = Table I K_d",
            (Field("arm_kd", "N m s/rad", "Slotine-Li K_D (Table I K_d)"),)),
        Key("arm_gamma", (1.0,) * 3, "link-mass adaptation rates = Table I K_eta",
            tuple(_series("arm_gamma", 3, "1", "adaptation rate of the link mass estimate "
                          "(Table I K_eta)"))),
        Key("arm_gamma_tip", 1.0, "tip-load adaptation rate (not in the paper)",
            (Field("arm_gamma_tip", "1", "adaptation rate of the tip-load estimate"),)),
        Key("filter_omega_rad_s", 30.0, "roll/pitch command-filter natural frequency",
            (Field("filter_omega", "rad/s", "natural frequency of the roll/pitch command "
                   "filter"),)),
        Key("filter_damping", 1.0, "roll/pitch command-filter damping ratio",
            (Field("filter_damping", "1", "damping ratio of the roll/pitch command filter"),)),
        Key("arm_path_threshold_m3", 1e-2,
            "load-aware agent (beyond the paper): the collocated path's inverse J_a^+ (the "
            "joints and the vehicle's height, symbolic/nsb.py) is damped below this "
            "sqrt(det(J_a J_a^T))",
            (Field("arm_path_threshold", "m^3", "load-aware agent: the collocated path's "
                   "inverse is damped below this sqrt(det(J_a J_a^T))"),)),
        Key("joint_reaction", False,
            "load-aware agent: add the reactions of the motors of joints 1 and 2 to the "
            "commanded body torque (symbolic/controller.py: Extensions); the paper's "
            "controller leaves them to its torque estimates",
            (Field("joint_reaction", "1", "load-aware agent: 1 adds the reactions of joints "
                   "1 and 2 to the body torque; 0 the paper's"),)),
        Key("dead_zone_position_m_s", 0.0,
            "load-aware agent: m_hat and F_hat adapt only while |e2| is above this (fully "
            "from twice it; symbolic/controller.py: dead_zone_rates; 0: always)",
            (Field("dead_zone_position", "m/s", "load-aware agent: dead zone of m_hat, F_hat "
                   "on |e2|"),)),
        Key("dead_zone_attitude_rad_s", 0.0,
            "load-aware agent: each axis's inertia, Theta and torque estimates adapt only "
            "while its e_att_rate is above this",
            (Field("dead_zone_attitude", "rad/s", "load-aware agent: dead zone of each axis's "
                   "I, Theta, tau estimates on |e_att_rate|"),)),
        Key("dead_zone_arm_rad_s", 0.0,
            "load-aware agent: the arm's estimates adapt only while |s| is above this",
            (Field("dead_zone_arm", "rad/s", "load-aware agent: dead zone of the arm "
                   "estimates on |s|"),)),
    ),
    # the projection's fields: from the [agents.N.projection] table's boxes, one per group
    derived=(
        Field("projection", "1", "0: the paper's adaptive laws; 1: estimates projected"),
        Field("projection_layer", "1", "projection layer width, fraction of upper - lower"),
        *[
            Field(f"{name}_{side}", unit, f"{side} bound of the estimate {name}")
            for name, unit in _ESTIMATE_UNITS
            for side in ("lower", "upper")
        ],
    ),
)  # fmt: skip

OBSTACLE = ParamVector.declared(
    "obstacle",
    "The obstacle the quadrotors avoid.",
    "obstacle",
    (
        Key("position_m", (2.5, 1.0, 0.5), "obstacle position; for a pole, a point on its "
            "vertical axis", tuple(_xyz("position", "m", "obstacle position (a point on the "
                                        "pole's axis for a pole)"))),
        Key("shape", "pole", "pole (vertical, infinite) or point",
            (Field("vertical_weight", "1", "1: point obstacle (3-D distance); 0: vertical "
                   "pole"),), (("pole", 0.0), ("point", 1.0))),
    ),
)  # fmt: skip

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

_INERTIA_ENTRIES = ("xx", "yy", "zz", "xy", "xz", "yz")


def _cable_fields(i: int, stiffness_note: str) -> list[Field]:
    """Cable ``i`` of a rigid payload: where it is attached, its length, its stiffness."""
    return [
        *_xyz(f"attach_{i}", "m", f"attachment point of cable {i}, body frame from the CoM"),
        Field(f"cable_length_{i}", "m", f"unstretched length of cable {i}"),
        Field(f"stiffness_{i}", "N/m", f"stiffness of cable {i} ({stiffness_note})"),
    ]


def payload_vector(n_cables: int) -> ParamVector:
    """The rigid payload on ``n_cables`` pull-only cables (``symbolic/payload.py``)."""
    per_cable = []
    for i in range(1, n_cables + 1):
        per_cable += [
            *_cable_fields(i, "pulls only"),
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


PAYLOAD = payload_vector(BAR_CABLES)

#: The swing feedback and the references' options: the keys of the ``[load_aware]`` table,
#: in the bar's ``LOAD_AWARE`` and a team's ``team_reference_vector``.
_FEEDBACK_KEYS = (
    key("feedback_position_per_s2", 0.0, "feedback_position", "1/s^2",
        "swing feedback: payload position error gain"),
    key("feedback_velocity_per_s", 0.0, "feedback_velocity", "1/s",
        "swing feedback: payload velocity error gain"),
    Key("feedback_swing_rate_per_s", 0.0,
        "swing feedback: each end-effector accelerated along its cable's measured swing rate "
        "(damping ratio k / (2 sqrt(g / L)) of the pendulum with ideal tracking)",
        (Field("feedback_swing_rate", "1/s", "swing feedback: acceleration per swing rate"),)),
    Key("feedback_swing_washout_rad_s", 0.5,
        "washout of that correction: the end-effector returns to its path",
        (Field("feedback_swing_washout", "rad/s", "swing feedback: washout of that "
               "correction"),)),
    key("filter_omega_rad_s", 10.0, "filter_omega", "rad/s",
        "natural frequency of the correction's filter"),
    key("filter_damping", 0.8, "filter_damping", "-", "damping ratio of the correction's filter"),
    Key("tilt_feedforward", False,
        "references for each vehicle at the tilt its feedforward thrust gives it (beyond (16), "
        "which sees the vehicle level): the end-effector, 0.79 m below the rotors, then lands "
        "on its target when the vehicle tilts to accelerate (load_aware.tilt_offsets)",
        (Field("tilt_feedforward", "-", "1: references for the vehicle at its feedforward "
               "tilt; 0: level, as (16)"),)),
    Key("cable_lead", 1.0,
        "each cable along the force that moves the payload on its path (1), or vertical as "
        "the paper's (6) (0; in between, a blend); 0 with tilt_feedforward is the paper's "
        "references made tilt-aware (load_aware.bar_ee_references)",
        (Field("cable_lead", "-", "1: each cable along the force that moves the payload on "
               "its path; 0: vertical, as (6)"),)),
    Key("swing_arm_share", 0.0,
        "fraction of the swing-damping correction the arm joints realise alone (0: the NSB's "
        "minimum-norm split of (16), through the vehicle's translation too)",
        (Field("swing_arm_share", "-", "fraction of the swing-damping correction the joints "
               "realise alone"),)),
    key("correction_arm_share", 0.0, "correction_arm_share", "-",
        "fraction of the position/velocity correction the joints realise alone"),
    Key("swing_rate_measured_top", False,
        "take each cable's swing rate against its end-effector's measured velocity (vehicle "
        "and arm, the vehicle level as (16) sees it, plus the feedforward tilt's rate) instead "
        "of its reference velocity (which lets tracking errors into the swing feedback)",
        (Field("swing_rate_measured_top", "-", "swing rate against 1: each end-effector's "
               "measured velocity (vehicle level); 0: its reference velocity"),)),
)  # fmt: skip

#: The last fields of both: the feedback's, with its measurement's (the
#: ``[load_measurement]`` table's) after the filter.
_FEEDBACK_FIELDS = (
    *(f for k in _FEEDBACK_KEYS[:6] for f in k.fields),
    Field(
        "measurement_from_cables",
        "-",
        "swing feedback's source: 0 markers at the attachment points, 1 cable directions",
    ),
    Field("measurement_delay", "s", "swing feedback's measurement lag (0: none)"),
    *(f for k in _FEEDBACK_KEYS[6:] for f in k.fields),
)

LOAD_AWARE = ParamVector(
    "load_aware",
    "The load-aware references' model of the payload (beyond the paper): a bar, a solid "
    "cylinder with a cable at each end. Nominal values, not changed by the load-mass step.",
    (
        Field("mass", "kg", "payload mass"),
        Field("length", "m", "bar length, between the attachment points"),
        Field("radius", "m", "bar radius (axial inertia m r^2 / 2)"),
        *_series("cable_length", BAR_CABLES, "m", "unstretched cable length"),
        *_series(
            "stiffness", BAR_CABLES, "N/m", "cable stiffness (the references add the stretch)"
        ),
        *_FEEDBACK_FIELDS,
    ),
    "load_aware",
    _FEEDBACK_KEYS,
)


def team_reference_vector(n_agents: int) -> ParamVector:
    """The team references' nominal payload (any rigid body, ``n_agents`` cables).

    Named ``load_aware`` as the bar's: the same role, a general layout (mass, inertia
    tensor, attachment points, cable lengths and stiffness, then the swing feedback's
    gains and measurement). The paper's controller of a team reads only its geometry.
    """
    per_cable = [
        f for i in range(1, n_agents + 1) for f in _cable_fields(i, "references add its stretch")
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
        "load_aware",
        _FEEDBACK_KEYS,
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
