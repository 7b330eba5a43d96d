"""Parameter vectors (symbols) -> the typed symbolic parameter objects of ``symbolic/``."""

from __future__ import annotations

import casadi as ca

from codegen.params import (
    ARM,
    BAR_CABLES,
    CTRL,
    GEOMETRIC,
    LOAD,
    LOAD_AWARE,
    OBSTACLE,
    PAYLOAD,
    TRUTH,
    UAV,
    WORLD,
    ParamVector,
    payload_vector,
    team_reference_vector,
)
from symbolic import arm as arm_mod
from symbolic import closed_loop as cl
from symbolic import geometric as geo
from symbolic import load_aware as la
from symbolic import load_measurement as lm
from symbolic.arm import ArmModel
from symbolic.backstepping import BacksteppingGains
from symbolic.controller import ESTIMATE_NAMES, ControllerParams, Extensions
from symbolic.nsb import NsbGains
from symbolic.payload import PayloadModel
from symbolic.projection import EstimateBounds

SX = ca.SX


def arm_model(vec: SX) -> ArmModel:
    """An ``arm`` vector as an ArmModel."""
    return ArmModel(
        link_mass=ARM.get(vec, "link_mass", 3),
        link_length=ARM.get(vec, "link_length", 3),
        com_fraction=ARM.get(vec, "com_fraction", 3),
        link_inertia=ca.vertcat(
            *[vec[ARM.index(f"link_{k}_inertia_{a}")] for k in (1, 2, 3) for a in "xyz"]
        ),
        mount=ARM.get_xyz(vec, "mount"),
    )


def uav_inertia(vec: SX) -> SX:
    """``[I_x, I_y, I_z]`` of a ``uav`` vector."""
    return UAV.get_xyz(vec, "inertia")


def gravity(world: SX) -> SX:
    """G of a ``world`` vector."""
    return WORLD.get(world, "gravity")


def load_params(vec: SX, mass: SX | None = None) -> cl.LoadParams:
    """A ``load`` vector, optionally with its mass replaced (events)."""
    return cl.LoadParams(
        mass=LOAD.get(vec, "mass") if mass is None else mass,
        length=LOAD.get(vec, "length"),
        cable_length_1=LOAD.get(vec, "cable_length_1"),
        cable_length_2=LOAD.get(vec, "cable_length_2"),
    )


def controller_params(
    ctrl: SX, obstacle: SX, arm_nominal: SX, world: SX, load_aware_agent: bool = False
) -> ControllerParams:
    """One agent's ControllerParams from its ``ctrl`` vector and the shared inputs.

    ``load_aware_agent``: with the load-aware agent's ``Extensions`` (else the paper's).
    """
    g = CTRL.get
    nsb = NsbGains(
        main_gain=CTRL.get_xyz(ctrl, "nsb_gain"),
        obstacle=OBSTACLE.get_xyz(obstacle, "position"),
        obstacle_vertical_weight=OBSTACLE.get(obstacle, "vertical_weight"),
        activation_radius=g(ctrl, "activation_radius"),
        blend_width=g(ctrl, "blend_width"),
        obstacle_gain=g(ctrl, "obstacle_gain"),
        obstacle_above_main=g(ctrl, "obstacle_above_main"),
        joint_lower=g(ctrl, "joint_lower", 3),
        joint_upper=g(ctrl, "joint_upper", 3),
        joint_margin=g(ctrl, "joint_margin"),
        joint_gain=g(ctrl, "joint_gain"),
        rest_posture=ca.vertcat(g(ctrl, "rest_psi"), g(ctrl, "rest_eta", 3)),
        rest_gain=g(ctrl, "rest_gain"),
        damping_max=g(ctrl, "damping_max"),
        damping_threshold=g(ctrl, "damping_threshold"),
    )
    gains = BacksteppingGains(
        c1=CTRL.get_xyz(ctrl, "c1"),
        c2=CTRL.get_xyz(ctrl, "c2"),
        c_att=ca.vertcat(*[g(ctrl, f"c{k}") for k in range(3, 9)]),
        gamma_m=g(ctrl, "gamma_m"),
        gamma_inertia=ca.vertcat(*[g(ctrl, f"gamma_I{a}") for a in "xyz"]),
        gamma_theta=ca.vertcat(*[g(ctrl, f"gamma_Theta_{a}") for a in ("phi", "theta", "psi")]),
        gamma_force=ca.vertcat(*[g(ctrl, f"gamma_F{a}") for a in "xyz"]),
        gamma_torque=ca.vertcat(*[g(ctrl, f"gamma_tau_{a}") for a in "xyz"]),
    )
    return ControllerParams(
        nsb=nsb,
        backstepping=gains,
        arm_lambda=g(ctrl, "arm_lambda"),
        arm_kd=g(ctrl, "arm_kd"),
        arm_gamma=ca.vertcat(g(ctrl, "arm_gamma", 3), g(ctrl, "arm_gamma_tip")),
        filter_omega=g(ctrl, "filter_omega"),
        filter_damping=g(ctrl, "filter_damping"),
        arm=arm_model(arm_nominal),
        gravity=gravity(world),
        bounds=EstimateBounds(
            enabled=g(ctrl, "projection"),
            lower=ca.vertcat(*[g(ctrl, f"{n}_lower") for n in ESTIMATE_NAMES]),
            upper=ca.vertcat(*[g(ctrl, f"{n}_upper") for n in ESTIMATE_NAMES]),
            layer_fraction=g(ctrl, "projection_layer"),
        ),
        extensions=extensions(ctrl) if load_aware_agent else None,
    )


def design_truth(vec: SX) -> cl.DesignTruth:
    """A ``truth`` vector as DesignTruth."""
    return cl.DesignTruth(
        mass=TRUTH.get(vec, "mass"),
        inertia=TRUTH.get_xyz(vec, "inertia"),
        force=TRUTH.get_xyz(vec, "force"),
        torque=TRUTH.get_xyz(vec, "torque"),
        tip_load=TRUTH.get(vec, "tip_load"),
    )


def payload_model(vec: SX, n_cables: int, mass: SX | None = None) -> PayloadModel:
    """A ``payload`` vector as a PayloadModel; with ``mass`` the inertia scales with it."""
    layout = PAYLOAD if n_cables == BAR_CABLES else payload_vector(n_cables)
    nominal = layout.get(vec, "mass")
    inertia = _inertia(layout, vec)
    if mass is not None:
        inertia = inertia * (mass / nominal)
    return PayloadModel(
        mass=nominal if mass is None else mass,
        inertia=inertia,
        attach=ca.horzcat(*[layout.get_xyz(vec, f"attach_{i + 1}") for i in range(n_cables)]),
        cable_length=layout.get(vec, "cable_length", n_cables),
        stiffness=layout.get(vec, "stiffness", n_cables),
        damping=layout.get(vec, "damping", n_cables),
    )


def _inertia(layout: ParamVector, vec: SX) -> SX:
    """The symmetric inertia tensor from its six ``inertia_*`` fields."""
    xx, yy, zz, xy, xz, yz = (
        layout.get(vec, f"inertia_{e}") for e in ("xx", "yy", "zz", "xy", "xz", "yz")
    )
    return ca.vertcat(ca.horzcat(xx, xy, xz), ca.horzcat(xy, yy, yz), ca.horzcat(xz, yz, zz))


def team_nominal_payload(vec: SX, n_agents: int) -> PayloadModel:
    """The team references' payload model from its ``load_aware`` vector (no damping)."""
    layout = team_reference_vector(n_agents)
    return PayloadModel(
        mass=layout.get(vec, "mass"),
        inertia=_inertia(layout, vec),
        attach=ca.horzcat(*[layout.get_xyz(vec, f"attach_{i + 1}") for i in range(n_agents)]),
        cable_length=layout.get(vec, "cable_length", n_agents),
        stiffness=layout.get(vec, "stiffness", n_agents),
        damping=ca.SX.zeros(n_agents),
    )


def team_measurement_model(vec: SX, g: SX, n_agents: int) -> lm.MeasurementModel:
    """What a team's swing feedback measures; ``g`` [m/s^2].

    Each cable's length under its share of the nominal weight at rest, the shares from the
    references' own split (``load_aware.distribute_wrench`` at the payload's level pose).
    """
    layout = team_reference_vector(n_agents)
    model = team_nominal_payload(vec, n_agents)
    weight = model.mass * g * ca.DM([0.0, 0.0, 1.0])
    shares = la.distribute_wrench(weight, ca.SX.zeros(3), model.attach)
    stretched = ca.vertcat(
        *[
            model.cable_length[i] + ca.norm_2(shares[:, i]) / model.stiffness[i]
            for i in range(n_agents)
        ]
    )
    return lm.MeasurementModel(
        layout.get(vec, "measurement_from_cables"), layout.get(vec, "measurement_delay"), stretched
    )


def nominal_payload(vec: SX) -> PayloadModel:
    """The load-aware references' payload model from the ``load_aware`` vector."""
    return la.bar_model(
        LOAD_AWARE.get(vec, "mass"),
        LOAD_AWARE.get(vec, "length"),
        LOAD_AWARE.get(vec, "cable_length", BAR_CABLES),
        LOAD_AWARE.get(vec, "stiffness", BAR_CABLES),
        LOAD_AWARE.get(vec, "radius"),
    )


def feedback_gains(vec: SX, layout: ParamVector = LOAD_AWARE) -> la.FeedbackGains:
    """The swing feedback's gains from the ``load_aware`` vector (of ``layout``)."""
    return la.FeedbackGains(
        layout.get(vec, "feedback_position"),
        layout.get(vec, "feedback_velocity"),
        layout.get(vec, "feedback_swing_rate"),
        layout.get(vec, "feedback_swing_washout"),
        layout.get(vec, "filter_omega"),
        layout.get(vec, "filter_damping"),
        layout.get(vec, "swing_arm_share"),
        layout.get(vec, "correction_arm_share"),
        layout.get(vec, "swing_rate_measured_top"),
    )


def tilt_model(
    vec: SX, arm_nominal: SX, ctrl: SX, layout: ParamVector = LOAD_AWARE
) -> la.TiltModel:
    """The tilt-aware references' model of the vehicles (``load_aware.TiltModel``).

    ``vec`` the ``load_aware`` vector (of ``layout``: its ``tilt_feedforward`` weight);
    ``arm_nominal``, ``ctrl`` one column per agent: each nominal arm at its rest posture.
    """
    n = ctrl.shape[1]
    ee_body = []
    for i in range(n):
        rest = ca.vertcat(CTRL.get(ctrl[:, i], "rest_eta", 3))
        ee_body.append(arm_mod.ee_position_body(rest, arm_model(arm_nominal[:, i])))
    yaw = ca.vertcat(*[CTRL.get(ctrl[:, i], "rest_psi") for i in range(n)])
    return la.TiltModel(layout.get(vec, "tilt_feedforward"), ca.horzcat(*ee_body), yaw)


def extensions(ctrl: SX) -> Extensions:
    """The load-aware agent's additions to the paper's controller, from its ``ctrl`` vector."""
    return Extensions(
        CTRL.get(ctrl, "arm_path_threshold"),
        CTRL.get(ctrl, "joint_reaction"),
        ca.vertcat(*[CTRL.get(ctrl, f"dead_zone_{k}") for k in ("position", "attitude", "arm")]),
    )


def measurement_model(vec: SX, g: SX) -> lm.MeasurementModel:
    """What the swing feedback measures, from the ``load_aware`` vector; ``g`` [m/s^2].

    Each cable's length under its static share of the nominal weight (``load_measurement``).
    """
    share = LOAD_AWARE.get(vec, "mass") * g / BAR_CABLES
    stretched = LOAD_AWARE.get(vec, "cable_length", BAR_CABLES) + share / LOAD_AWARE.get(
        vec, "stiffness", BAR_CABLES
    )
    return lm.MeasurementModel(
        LOAD_AWARE.get(vec, "measurement_from_cables"),
        LOAD_AWARE.get(vec, "measurement_delay"),
        stretched,
    )


def geometric_gains(vec: SX) -> geo.GeometricGains:
    """The geometric baseline's gains from the ``geometric`` vector."""
    return geo.GeometricGains(**{f.name: GEOMETRIC.get(vec, f.name) for f in GEOMETRIC.fields})
