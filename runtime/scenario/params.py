"""Typed physical parameters with the paper's Table I values as defaults.

Each dataclass turns into the named fields of one parameter vector of the generated
library (``generated/manifest.json`` gives the order); units are in the field names.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from runtime.scenario.declared import declared_table


def _xyz(prefix: str, values) -> dict[str, float]:
    return {f"{prefix}_{a}": float(v) for a, v in zip("xyz", values, strict=True)}


def _series(prefix: str, values) -> dict[str, float]:
    return {f"{prefix}_{k + 1}": float(v) for k, v in enumerate(values)}


UavParams = declared_table("uav", "UavParams", __name__)


@dataclass
class ArmParams:
    """3-DOF arm (Table I; geometry in ``symbolic/arm.py``)."""

    link_mass_kg: tuple[float, float, float] = (0.1, 0.1, 0.1)
    """Link masses [kg]."""
    link_length_m: tuple[float, float, float] = (0.4, 0.2, 0.2)
    """Link lengths [m]."""
    com_fraction: tuple[float, float, float] = (0.5, 0.5, 0.5)
    """Centre of mass of each link as a fraction of its length from its proximal joint [-]."""
    link_inertia_kg_m2: tuple[tuple[float, float, float], ...] = (
        (0.03, 0.03, 0.03),
        (0.03, 0.03, 0.03),
        (0.03, 0.03, 0.03),
    )
    """Diagonal inertia of each link about its own x, y, z [kg m^2] (Table I: 0.03)."""
    mount_m: tuple[float, float, float] = (0.0, 0.0, -0.1)
    """Joint 1 in the quadrotor body frame [m] (not in the paper: 10 cm below the centre)."""

    def fields(self) -> dict[str, float]:
        """Values by manifest field name of the ``arm`` vector."""
        out = {
            **_series("link_mass", self.link_mass_kg),
            **_series("link_length", self.link_length_m),
            **_series("com_fraction", self.com_fraction),
        }
        for k, diag in enumerate(self.link_inertia_kg_m2):
            out.update(_xyz(f"link_{k + 1}_inertia", diag))
        out.update(_xyz("mount", self.mount_m))
        return out


LoadParams = declared_table("load", "LoadParams", __name__)


WorldParams = declared_table("world", "WorldParams", __name__)


@dataclass
class ModelParams:
    """Everything physical about one aerial manipulator and the shared load."""

    uav: UavParams = field(default_factory=UavParams)
    arm: ArmParams = field(default_factory=ArmParams)
    load: LoadParams = field(default_factory=LoadParams)
    world: WorldParams = field(default_factory=WorldParams)


def pack(field_names: list[str], values: dict[str, float], vector: str) -> np.ndarray:
    """Order ``values`` as the manifest's ``field_names``; every field must be given once."""
    missing = [n for n in field_names if n not in values]
    extra = sorted(set(values) - set(field_names))
    if missing or extra:
        raise ValueError(f"parameter vector {vector!r}: missing {missing}, unknown {extra}")
    return np.array([values[n] for n in field_names], dtype=np.float64)


@dataclass
class ControllerGains:
    """One agent's controller parameters (Table I defaults; the rest documented choices)."""

    c1: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Backstepping gain c1 per axis [1/s] (Table I)."""
    c2: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Backstepping gain c2 per axis [1/s] (Table I)."""
    c_att: tuple[float, float, float, float, float, float] = (5.0, 5.0, 10.0, 10.0, 1.0, 1.0)
    """Attitude gains ``c3 .. c8`` [1/s] (Table I)."""
    gamma_m: float = 0.1
    """Rate of ``m_hat`` (19)."""
    gamma_inertia: tuple[float, float, float] = (0.5, 1.0, 100.0)
    """Rates of ``Ix_hat, Iy_hat, Iz_hat`` (19)."""
    gamma_theta: tuple[float, float, float] = (1e5, 1e5, 1e6)
    """Rates of ``Theta_phi, Theta_theta, Theta_psi`` (19): Table I's subscript 1 (agent 1)."""
    gamma_force: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Rates of the force estimates (20)."""
    gamma_torque: tuple[float, float, float] = (10.0, 10.0, 1.0)
    """Rates of the torque estimates (20)."""
    nsb_gain: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """``Lambda_NSB`` [1/s] (Table I)."""
    activation_radius_m: float = 0.9
    """``R`` of Table I: the obstacle task acts inside this distance [m]."""
    blend_width_m: float = 0.2
    """The obstacle task fades in over this width inside ``R`` [m]."""
    obstacle_gain: float = 10.0
    """Obstacle task gain [1/s] (NOTES: 3-10; 10 keeps r with the arm's short reach)."""
    obstacle_above_main: bool = False
    """Put obstacle avoidance above end-effector tracking."""
    joint_lower_rad: tuple[float, float, float] = (-3.0, -1.5, -2.5)
    """Lower joint limits [rad]."""
    joint_upper_rad: tuple[float, float, float] = (3.0, 1.5, 2.5)
    """Upper joint limits [rad]."""
    joint_margin_rad: float = 0.2
    """Joint-limit task margin [rad]."""
    joint_gain: float = 2.0
    """Joint-limit task gain [1/s]."""
    rest_psi_rad: float = 0.0
    """Rest yaw [rad]."""
    rest_eta_rad: tuple[float, float, float] = (0.0, -0.6, -0.3)
    """Rest joint angles [rad]: the arm reaching forward and down, end-effector 0.27 m ahead
    of the mount, so that joint 1 and yaw can move it sideways (with the end-effector on
    the joint-1 axis the quadrotor could not side-step an obstacle in the null space)."""
    rest_gain: float = 1.0
    """Rest-posture task gain [1/s]."""
    damping_max_m: float = 0.05
    """Largest pseudo-inverse damping [m]."""
    damping_threshold: float = 0.5
    """Damping acts below this ``sqrt(det(Jc Jc^T))`` [m^3]; ``Jc Jc^T >= I`` here."""
    arm_lambda: float = 1.0
    """Slotine-Li ``Lambda`` = Table I ``K_p`` [1/s]."""
    arm_kd: float = 1.0
    """Slotine-Li ``K_D`` = Table I ``K_d`` [N m s/rad]."""
    arm_gamma: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Link-mass adaptation rates = Table I ``K_eta``."""
    arm_gamma_tip: float = 1.0
    """Tip-load adaptation rate (not in the paper)."""
    filter_omega_rad_s: float = 30.0
    """Roll/pitch command-filter natural frequency [rad/s]."""
    filter_damping: float = 1.0
    """Roll/pitch command-filter damping ratio [-]."""
    arm_path_threshold_m3: float = 1e-2
    """Load-aware agent (beyond the paper): the collocated path's inverse ``J_a^+`` (the
    joints and the vehicle's height, ``symbolic/nsb.py``) is damped below this
    ``sqrt(det(J_a J_a^T))`` [m^3]."""
    joint_reaction: bool = False
    """Load-aware agent: add the reactions of the motors of joints 1 and 2 to the commanded
    body torque (joint 1 turns about body z, joint 2 about ``Rz(eta1) e_y``; the vehicle's
    yaw and pitch inertias, 0.005 and 0.0032 kg m^2, are small against the arm's, so the
    relative vehicle-joint modes are fast; ``symbolic/controller.py: Extensions``). The
    paper's controller leaves the reactions to its torque estimates."""
    dead_zone_position_m_s: float = 0.0
    """Load-aware agent: ``m_hat`` and ``F_hat`` adapt only while ``|e2|`` is above this
    [m/s] (fully from twice it; ``symbolic/controller.py: dead_zone_rates``; 0: always)."""
    dead_zone_attitude_rad_s: float = 0.0
    """Load-aware agent: each axis's inertia, Theta and torque estimates adapt only while its
    ``e_att_rate`` is above this [rad/s]."""
    dead_zone_arm_rad_s: float = 0.0
    """Load-aware agent: the arm's estimates adapt only while ``|s|`` is above this [rad/s]."""

    def fields(self, projection: ProjectionParams | None = None) -> dict[str, float]:
        """Values by manifest field name of the ``ctrl`` vector.

        ``projection``: the bounds of the estimates (default: projection off).
        """
        out = (projection or ProjectionParams()).fields()
        out.update({**_xyz("c1", self.c1), **_xyz("c2", self.c2)})
        out.update({f"c{k + 3}": float(v) for k, v in enumerate(self.c_att)})
        out["gamma_m"] = float(self.gamma_m)
        out.update(
            {f"gamma_I{a}": float(v) for a, v in zip("xyz", self.gamma_inertia, strict=True)}
        )
        out.update(
            {
                f"gamma_Theta_{a}": float(v)
                for a, v in zip(("phi", "theta", "psi"), self.gamma_theta, strict=True)
            }
        )
        out.update({f"gamma_F{a}": float(v) for a, v in zip("xyz", self.gamma_force, strict=True)})
        out.update(
            {f"gamma_tau_{a}": float(v) for a, v in zip("xyz", self.gamma_torque, strict=True)}
        )
        out.update(_xyz("nsb_gain", self.nsb_gain))
        out.update(
            activation_radius=float(self.activation_radius_m),
            blend_width=float(self.blend_width_m),
            obstacle_gain=float(self.obstacle_gain),
            obstacle_above_main=1.0 if self.obstacle_above_main else 0.0,
            joint_margin=float(self.joint_margin_rad),
            joint_gain=float(self.joint_gain),
            rest_psi=float(self.rest_psi_rad),
            rest_gain=float(self.rest_gain),
            damping_max=float(self.damping_max_m),
            damping_threshold=float(self.damping_threshold),
            arm_lambda=float(self.arm_lambda),
            arm_kd=float(self.arm_kd),
            arm_gamma_tip=float(self.arm_gamma_tip),
            filter_omega=float(self.filter_omega_rad_s),
            filter_damping=float(self.filter_damping),
            arm_path_threshold=float(self.arm_path_threshold_m3),
            joint_reaction=1.0 if self.joint_reaction else 0.0,
            dead_zone_position=float(self.dead_zone_position_m_s),
            dead_zone_attitude=float(self.dead_zone_attitude_rad_s),
            dead_zone_arm=float(self.dead_zone_arm_rad_s),
        )
        out.update(_series("joint_lower", self.joint_lower_rad))
        out.update(_series("joint_upper", self.joint_upper_rad))
        out.update(_series("rest_eta", self.rest_eta_rad))
        out.update(_series("arm_gamma", self.arm_gamma))
        return out


#: One agent's estimates, in state order (the manifest's ``state.estimate_names``).
ESTIMATE_NAMES = (
    "m_hat",
    *[f"I{a}_hat" for a in "xyz"],
    *[f"Theta_{a}_hat" for a in ("phi", "theta", "psi")],
    *[f"F{a}_hat" for a in "xyz"],
    *[f"tau_{a}_hat" for a in "xyz"],
    *[f"m{k}_hat" for k in (1, 2, 3)],
    "f_tip_hat",
)


@dataclass
class ProjectionParams:
    """Parameter projection of one agent's adaptive laws (beyond the paper).

    Off by default: the paper's laws (19)-(20) and Slotine-Li, unchanged. On, every estimate
    stays in its ``(lower, upper)`` box (``symbolic/projection.py``); the projected laws never
    make ``V_dot`` larger while the true values lie inside the box shrunk by the layer.
    A pair applies to every estimate of its group (the three axes, the three links).
    """

    enabled: bool = False
    """Project the estimates."""
    layer_fraction: float = 0.02
    """Width of the layer at each bound, as a fraction of ``upper - lower`` [-]. The V_dot
    guarantee needs the true values outside the layers: keep it small for wide boxes."""
    mass_kg: tuple[float, float] = (0.1, 10.0)
    """Bounds of ``m_hat`` [kg]."""
    inertia_kg_m2: tuple[float, float] = (1e-4, 1.0)
    """Bounds of ``Ix_hat, Iy_hat, Iz_hat`` [kg m^2]."""
    inertia_axes_kg_m2: (
        tuple[tuple[float, float], tuple[float, float], tuple[float, float]] | None
    ) = None
    """Bounds of ``Ix_hat``, ``Iy_hat``, ``Iz_hat`` each, ``[[lower, upper], ...]`` [kg m^2]
    (None: ``inertia_kg_m2`` for all three): the axes' inertias differ by twenty times
    when the joints' reactions are cancelled (``ControllerGains.joint_reaction``)."""
    theta: tuple[float, float] = (-1.0, 1.0)
    """Bounds of the ``Theta`` estimates [-]: ``|I_y - I_z| <= I_x`` for a rigid body."""
    force_n: tuple[float, float] = (-50.0, 50.0)
    """Bounds of each disturbance-force estimate [N]."""
    torque_n_m: tuple[float, float] = (-5.0, 5.0)
    """Bounds of each disturbance-torque estimate [N m]."""
    link_mass_kg: tuple[float, float] = (0.01, 2.0)
    """Bounds of each link-mass estimate [kg]."""
    tip_load_n: tuple[float, float] = (0.0, 20.0)
    """Bounds of the tip-load estimate [N]."""

    def boxes(self) -> list[tuple[float, float]]:
        """The 17 ``(lower, upper)`` pairs in estimate order."""
        axes = self.inertia_axes_kg_m2
        return (
            [self.mass_kg]
            + (list(axes) if axes else [self.inertia_kg_m2] * 3)
            + [self.theta] * 3
            + [self.force_n] * 3
            + [self.torque_n_m] * 3
            + [self.link_mass_kg] * 3
            + [self.tip_load_n]
        )

    def fields(self) -> dict[str, float]:
        """Values by manifest field name of the projection part of the ``ctrl`` vector."""
        out = {
            "projection": 1.0 if self.enabled else 0.0,
            "projection_layer": float(self.layer_fraction),
        }
        for name, (lo, hi) in zip(ESTIMATE_NAMES, self.boxes(), strict=True):
            out[f"{name}_lower"], out[f"{name}_upper"] = float(lo), float(hi)
        return out


@dataclass
class ObstacleParams:
    """The obstacle (paper Section V)."""

    position_m: tuple[float, float, float] = (2.5, 1.0, 0.5)
    """Obstacle position [m]; for a pole, a point on its vertical axis."""
    shape: str = "pole"
    """``"pole"`` (vertical, infinite) or ``"point"``."""
    safety_distance_m: float = 0.6
    """``r`` of Table I: the distance a quadrotor must never cross [m]."""

    def fields(self) -> dict[str, float]:
        """Values by manifest field name of the ``obstacle`` vector."""
        return {
            **_xyz("position", self.position_m),
            "vertical_weight": 1.0 if self.shape == "point" else 0.0,
        }


DesignTruthParams = declared_table("truth", "DesignTruthParams", __name__)


def pack_agents(field_names: list[str], objs: list, vector: str) -> np.ndarray:
    """Per-agent vectors as a Fortran-ordered ``(size, n_agents)`` matrix."""
    cols = [pack(field_names, o.fields(), vector) for o in objs]
    return np.asfortranarray(np.column_stack(cols))
