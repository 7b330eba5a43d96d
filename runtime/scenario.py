"""Scenario files (TOML) -> typed parameters, parameter arrays and the initial state.

Every table maps onto a dataclass of ``runtime.params``; unknown keys, wrong types,
non-finite numbers and non-positive physical quantities are reported as one line naming
the file and the key path (``ScenarioError``).
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import json
import math
import re
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from runtime.params import (
    ArmParams,
    ControllerGains,
    DesignTruthParams,
    LimitsParams,
    LoadMeasurementTable,
    LoadParams,
    NoiseParams,
    ObstacleParams,
    PayloadParams,
    ProjectionParams,
    UavParams,
    WorldParams,
    pack,
    pack_agents,
)
from runtime.team import (
    MAX_AGENTS,
    MIN_AGENTS,
    PayloadError,
    TeamPayloadTable,
    reference_fields,
    static_tensions,
)
from runtime.trajectory import PROFILES, Waypoints
from runtime.wind import WindParams

PLANTS = ("paper", "design", "swing", "team")


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the key."""


@dataclass
class SimulationParams:
    """Integration settings."""

    duration_s: float = 60.0
    """Simulated time [s]."""
    dt_s: float = 0.001
    """RK4 step [s] (1 kHz)."""
    record_every: int = 10
    """Record every n-th step."""
    lyapunov_every_step: bool = False
    """Evaluate V and V_dot at every step for the statistics (not only at records)."""
    settle_time_s: float = 5.0
    """Metrics of the tracking error start here [s]."""
    controller: str = "continuous"
    """``"continuous"``, or ``"zoh"``: controllers sampled every 5 steps (200 Hz at 1 kHz),
    inputs held in between."""


@dataclass
class MonitorParams:
    """What counts as a failure during a run, and which failures stop it."""

    tilt_limit_rad: float = 1.2
    """Roll/pitch bound of the model (the Euler singularity is at pi/2) [rad]."""
    stop_on: tuple[str, ...] = ()
    """Failures that end the run: any of ``tilt`` (roll/pitch beyond the bound),
    ``singular`` (the NSB's damped pseudo-inverse active: ``Jc Jc^T`` near singular),
    ``slack_cable`` (non-positive tension), ``safety_distance`` (closer than r to the
    obstacle), ``saturation`` (a command beyond an actuator limit). A non-finite state
    always stops the run."""


@dataclass
class EventParams:
    """The load-mass step (paper Section V)."""

    load_mass_after_kg: float = 0.2
    """Load mass after the step [kg]."""
    load_mass_step_time_s: float = 40.0
    """Time of the step [s]."""


@dataclass
class PayloadTable:
    """The swinging payload (``plant = "swing"``); mass, length and cables come from [load].

    The bar is a solid cylinder along its axis, its cables at its two ends.
    """

    radius_m: float = 0.01
    """Radius of the bar [m] (its axial inertia ``m r^2 / 2``)."""
    stiffness_n_m: float = 1.5e4
    """Stiffness of each cable [N/m] (static stretch 0.065 mm under 0.98 N)."""
    damping_n_s_m: float = 2.0
    """Damping of each cable while taut [N s/m]."""

    def params(self, load: LoadParams) -> PayloadParams:
        """The payload's parameters for the bar of ``load``."""
        return PayloadParams.bar(
            load.mass_kg, load.length_m, self.radius_m, load.cable_length_m,
            self.stiffness_n_m, self.damping_n_s_m,
        )  # fmt: skip


@dataclass
class GeometricTable:
    """The geometric baseline's loops (``controller = "geometric"``, ``symbolic/geometric.py``).

    Its payload model is the ``[load_aware]`` table's. Natural frequencies nested from the
    payload (slowest) to the attitude (fastest), all critically damped by default.
    """

    payload_omega_rad_s: float = 0.5
    """Payload horizontal position loop [rad/s]: it acts through the swinging cables."""
    payload_vertical_omega_rad_s: float = 3.0
    """Payload vertical position loop [rad/s]: the vehicles move with it on taut cables."""
    payload_damping: float = 1.0
    """Damping ratio of the payload position and attitude loops [-]."""
    payload_integral: float = 0.5
    """Integral gain of the payload position loops, in units of ``omega^3`` [-] (a loop is
    stable below ``2 z``)."""
    payload_attitude_omega_rad_s: float = 0.5
    """Payload attitude loop [rad/s]."""
    cable_omega_rad_s: float = 2.0
    """Each cable-direction loop [rad/s]: faster than the payload's, slower than attitude."""
    cable_damping: float = 1.0
    """Damping ratio of the cable-direction loops [-]."""
    attitude_omega_rad_s: float = 15.0
    """Each quadrotor's attitude loop [rad/s]."""
    attitude_damping: float = 1.0
    """Damping ratio of the attitude loops [-]."""

    def fields(self) -> dict[str, float]:
        """Values by manifest field name of the ``geometric`` vector."""
        return {
            "payload_omega": self.payload_omega_rad_s,
            "payload_vertical_omega": self.payload_vertical_omega_rad_s,
            "payload_damping": self.payload_damping,
            "payload_integral": self.payload_integral,
            "payload_attitude_omega": self.payload_attitude_omega_rad_s,
            "cable_omega": self.cable_omega_rad_s,
            "cable_damping": self.cable_damping,
            "attitude_omega": self.attitude_omega_rad_s,
            "attitude_damping": self.attitude_damping,
        }


@dataclass
class LoadAwareTable:
    """The controllers' payload model and the load-aware references' swing feedback.

    Read by ``controller = "load_aware"`` and ``"geometric"``. What is not set is the
    scenario's own: the mass from [load] (nominal, so the load-mass step does not change it),
    the radius and the cables' stiffness from [payload].
    """

    mass_kg: float | None = None
    """Payload mass the references are built for [kg]."""
    radius_m: float | None = None
    """Bar radius [m] (its axial inertia; the references cannot use it on two cables)."""
    stiffness_n_m: float | None = None
    """Cable stiffness [N/m]: the references add the stretch ``|T| / k`` to each cable."""
    feedback_position_per_s2: float = 0.0
    """Swing feedback (swinging plant): gain on the payload's measured position error."""
    feedback_velocity_per_s: float = 0.0
    """Swing feedback: gain on the payload's measured velocity error."""
    feedback_swing_rate_per_s: float = 0.0
    """Swing feedback: each end-effector accelerated along its cable's measured swing rate
    [1/s] (damping ratio ``k / (2 sqrt(g / L))`` of the pendulum with ideal tracking)."""
    feedback_swing_washout_rad_s: float = 0.5
    """Washout of that correction [rad/s]: the end-effector returns to its path."""
    filter_omega_rad_s: float = 10.0
    """Natural frequency of the feedback correction's second-order filter."""
    filter_damping: float = 0.8
    """Damping ratio of that filter."""
    tilt_feedforward: bool = False
    """References for each vehicle at the tilt its feedforward thrust gives it (beyond
    (16), which sees the vehicle level): the end-effector, 0.79 m below the rotors, then
    lands on its target when the vehicle tilts to accelerate (``load_aware.tilt_offsets``)."""
    cable_lead: float = 1.0
    """Each cable along the force that moves the payload on its path (1), or vertical as
    the paper's (6) (0; in between, a blend) [-]: 0 with ``tilt_feedforward`` is the
    paper's references made tilt-aware (``load_aware.bar_ee_references``)."""
    swing_arm_share: float = 0.0
    """Fraction of the swing-damping correction the arm joints realise alone [-] (0: the
    NSB's minimum-norm split of (16), through the vehicle's translation too)."""
    correction_arm_share: float = 0.0
    """Fraction of the position/velocity correction the arm joints realise alone [-]."""
    swing_rate_measured_top: bool = False
    """Take each cable's swing rate against its end-effector's measured velocity (vehicle
    and arm, the vehicle level as (16) sees it, plus the feedforward tilt's rate) instead
    of its reference velocity (which lets tracking errors into the swing feedback)."""

    def fields(
        self, load: LoadParams, payload: PayloadTable, measurement: LoadMeasurementTable
    ) -> dict[str, float]:
        """Values by manifest field name of the ``load_aware`` vector."""
        k = payload.stiffness_n_m if self.stiffness_n_m is None else self.stiffness_n_m
        out = {
            "mass": load.mass_kg if self.mass_kg is None else self.mass_kg,
            "length": load.length_m,
            "radius": payload.radius_m if self.radius_m is None else self.radius_m,
            **self.feedback_fields(measurement),
        }
        for i, length in enumerate(load.cable_length_m, start=1):
            out[f"cable_length_{i}"] = length
            out[f"stiffness_{i}"] = k
        return out

    def feedback_fields(self, measurement: LoadMeasurementTable) -> dict[str, float]:
        """The swing feedback's fields of the ``load_aware`` vector (the bar's or a team's)."""
        return {
            "feedback_position": self.feedback_position_per_s2,
            "feedback_velocity": self.feedback_velocity_per_s,
            "feedback_swing_rate": self.feedback_swing_rate_per_s,
            "feedback_swing_washout": self.feedback_swing_washout_rad_s,
            "filter_omega": self.filter_omega_rad_s,
            "filter_damping": self.filter_damping,
            "measurement_from_cables": float(measurement.source == "cables"),
            "measurement_delay": measurement.delay_s,
            "tilt_feedforward": 1.0 if self.tilt_feedforward else 0.0,
            "cable_lead": self.cable_lead,
            "swing_arm_share": self.swing_arm_share,
            "correction_arm_share": self.correction_arm_share,
            "swing_rate_measured_top": 1.0 if self.swing_rate_measured_top else 0.0,
        }


@dataclass
class CriterionParams:
    """Pass criterion of a scenario (fault scenarios state theirs); unset checks pass."""

    load_error_max_m: float = math.inf
    """Largest load position error after the settle time [m]."""
    load_rms_max_m: float = math.inf
    """Largest RMS load position error after the settle time [m]."""
    min_obstacle_distance_m: float = 0.0
    """Smallest UAV-obstacle distance allowed [m]."""
    estimates_max_abs: float = math.inf
    """Bound on every estimate's magnitude (estimates bounded)."""
    recovery_time_max_s: float = math.inf
    """Longest time after the load-mass step until the load error stays within 2 cm [s]."""


@dataclass
class InitialParams:
    """One agent's initial state and initial estimates."""

    eta_rad: tuple[float, float, float] = (0.0, -0.6, -0.3)
    """Initial joint angles [rad]."""
    psi_rad: float = 0.0
    """Initial yaw [rad]."""
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Quadrotor offset from the hover point that puts the end-effector on target [m]."""
    m_hat_kg: float = 1.2
    """Initial mass estimate [kg]."""
    inertia_hat_kg_m2: tuple[float, float, float] = (3.2e-3, 3.2e-3, 5e-3)
    """Initial inertia estimates [kg m^2]."""
    theta_hat: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Initial Theta estimates [-]."""
    force_hat_n: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Initial disturbance-force estimate [N]."""
    torque_hat_n_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Initial disturbance-torque estimate [N m]."""
    link_mass_hat_kg: tuple[float, float, float] = (0.1, 0.1, 0.1)
    """Initial link-mass estimates [kg]."""
    tip_load_hat_n: float = 0.0
    """Initial tip-load estimate [N]."""

    def estimates(self) -> np.ndarray:
        """The 17 initial estimates in state order."""
        return np.array(
            [
                self.m_hat_kg,
                *self.inertia_hat_kg_m2,
                *self.theta_hat,
                *self.force_hat_n,
                *self.torque_hat_n_m,
                *self.link_mass_hat_kg,
                self.tip_load_hat_n,
            ],
            dtype=float,
        )


@dataclass
class AgentConfig:
    """Everything about one aerial manipulator."""

    uav: UavParams = field(default_factory=UavParams)
    arm: ArmParams = field(default_factory=ArmParams)
    arm_nominal: ArmParams | None = None
    """The controller's arm model; the true arm when not given."""
    controller: ControllerGains = field(default_factory=ControllerGains)
    initial: InitialParams = field(default_factory=InitialParams)
    truth: DesignTruthParams = field(default_factory=DesignTruthParams)
    """Unknowns of the design model (used by ``plant = "design"`` only)."""
    wind: WindParams = field(default_factory=WindParams)
    """Wind force on the quadrotor."""
    limits: LimitsParams = field(default_factory=LimitsParams)
    """Actuator limits (paper plant)."""
    noise: NoiseParams = field(default_factory=NoiseParams)
    """Measurement noise seen by this agent's controller."""
    projection: ProjectionParams = field(default_factory=ProjectionParams)
    """Parameter projection of the adaptive laws (off: the paper's laws)."""


@dataclass
class Scenario:
    """A whole scenario file."""

    name: str
    path: Path
    description: str
    plant: str
    simulation: SimulationParams
    trajectory: Waypoints
    load: LoadParams
    events: EventParams
    world: WorldParams
    obstacle: ObstacleParams
    agents: list[AgentConfig]
    monitor: MonitorParams = field(default_factory=MonitorParams)
    criterion: CriterionParams = field(default_factory=CriterionParams)
    payload: PayloadTable | TeamPayloadTable = field(default_factory=PayloadTable)
    """The bar's table (``swing``), or a team's payload (``team``, ``runtime/team.py``)."""
    team_payload: PayloadParams | None = None
    """A team's payload, resolved from ``payload`` (``plant = "team"``)."""
    controller: str = "paper"
    """``"paper"``: the paper's references (6); ``"load_aware"``: references that lead the
    payload (beyond the paper, ``symbolic/load_aware.py``), with the paper's NSB and loops;
    ``"geometric"``: the baseline cascade of ``symbolic/geometric.py``."""
    load_aware: LoadAwareTable = field(default_factory=LoadAwareTable)
    geometric: GeometricTable = field(default_factory=GeometricTable)
    load_measurement: LoadMeasurementTable = field(default_factory=LoadMeasurementTable)
    warnings: list[str] = field(default_factory=list)
    """What is merely unusual in the file (``runtime/plausibility.py``), one line each."""

    @property
    def kind(self) -> str:
        """The generated function family that runs this scenario (plant and controller)."""
        return self.plant if self.controller == "paper" else f"{self.plant}_{self.controller}"

    @property
    def n_agents(self) -> int:
        """Number of aerial manipulators."""
        return len(self.agents)

    @property
    def team_size(self) -> int | None:
        """The number of agents of a team (its library's), None for the paper's plants."""
        return self.n_agents if self.plant == "team" else None

    def param_arrays(self, field_names) -> dict[str, np.ndarray]:
        """Parameter vectors in manifest order; ``field_names(vector)`` gives the order."""
        f = field_names
        arms_nominal = [a.arm_nominal or a.arm for a in self.agents]
        out = {
            "uav": pack_agents(f("uav"), [a.uav for a in self.agents], "uav"),
            "arm": pack_agents(f("arm"), [a.arm for a in self.agents], "arm"),
            "arm_nominal": pack_agents(f("arm"), arms_nominal, "arm"),
            "ctrl": np.asfortranarray(
                np.column_stack(
                    [
                        pack(f("ctrl"), a.controller.fields(a.projection), "ctrl")
                        for a in self.agents
                    ]
                )
            ),
            "truth": pack_agents(f("truth"), [a.truth for a in self.agents], "truth"),
            "world": pack(f("world"), self.world.fields(), "world"),
            "obstacle": pack(f("obstacle"), self.obstacle.fields(), "obstacle"),
            "limits": pack_agents(f("limits"), [a.limits for a in self.agents], "limits"),
        }
        if self.plant == "team":  # the team library's layouts: no bar
            la = self.load_aware
            feedback = la.feedback_fields(self.load_measurement)
            fields = reference_fields(self.team_payload, la.mass_kg, la.stiffness_n_m, feedback)
            out["payload"] = pack(f("payload"), self.team_payload.fields(), "payload")
            out["load_aware"] = pack(f("load_aware"), fields, "load_aware")
        else:
            out["load"] = pack(f("load"), self.load.fields(), "load")
            out["payload"] = pack(f("payload"), self.payload.params(self.load).fields(), "payload")
            out["load_aware"] = pack(
                f("load_aware"),
                self.load_aware.fields(self.load, self.payload, self.load_measurement),
                "load_aware",
            )
            out["geometric"] = pack(f("geometric"), self.geometric.fields(), "geometric")
        if self.plant in ("paper", "swing", "team"):
            out["events"] = np.array(
                [self.events.load_mass_after_kg, self.events.load_mass_step_time_s]
            )
        else:  # no load in the design model: an event that never fires
            out["events"] = np.array([self.load.mass_kg, math.inf])
        return out


def _fail(file: Path, key: str, msg: str) -> typing.NoReturn:
    raise ScenarioError(f"{file}: {key}: {msg}")


# Key-name fragments of quantities that must be > 0 (or >= 0); estimates (``*_hat*``) are free.
_POSITIVE = (
    "mass",
    "inertia",
    "length",
    "dt_s",
    "duration",
    "gravity",
    "record_every",
    "safety_distance",
    "activation_radius",
    "blend_width",
    "filter",
    "gamma",
    "c1",
    "c2",
    "c_att",
    "nsb_gain",
    "arm_kd",
    "arm_lambda",
    "damping_threshold",
    "joint_margin",
    "radius",
    "stiffness",
    "pace",
    "_max_n",
)
_NON_NEGATIVE = (
    "feedback_",
    "delay_s",
    "com_fraction",
    "obstacle_gain",
    "joint_gain",
    "rest_gain",
    "damping_max",
    "damping_n_s_m",
    "settle",
    "_std_",
    "seed",
)
MONITORED = ("tilt", "singular", "slack_cable", "safety_distance", "saturation")
CONTROLLERS = ("continuous", "zoh")
#: Function families with a zero-order-hold loop (``<kind>_zoh_chunk`` in the manifest;
#: ``codegen/closed_loop.py: ZOH_KINDS``, tested against it).
ZOH_KINDS = ("paper", "swing", "swing_load_aware", "swing_geometric")
#: The controllers a scenario can fly (top-level ``controller``).
REFERENCE_CONTROLLERS = ("paper", "load_aware", "geometric")


def _kind_of(value) -> str:
    """``the string``, ``the list``...: what a wrong value is, to say in an error."""
    names = {str: "the string", bool: "the boolean", list: "the list", dict: "the table"}
    return names.get(type(value), f"a {type(value).__name__}")


def _check_number(file: Path, key: str, value, name: str, kind: type):
    if kind is bool:
        if not isinstance(value, bool):
            _fail(file, key, f"expected true or false, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        _fail(file, key, f"expected a number, got {_kind_of(value)} {value!r}")
    if kind is int and not isinstance(value, int):
        _fail(file, key, f"expected an integer, got {value!r}")
    unbounded_ok = name.endswith(("_max_n", "_max_n_m", "_max_m", "_max_abs"))  # limits
    if math.isnan(value) or value == -math.inf or (value == math.inf and not unbounded_ok):
        _fail(file, key, f"must be finite, got {value!r}")
    if "_hat" not in name and "products" not in name:  # estimates, products of inertia: free
        if any(p in name for p in _POSITIVE) and value <= 0:
            _fail(file, key, f"must be > 0, got {value!r}")
        if any(p in name for p in _NON_NEGATIVE) and value < 0:
            _fail(file, key, f"must be >= 0, got {value!r}")
    return kind(value)


def _convert(file: Path, key: str, name: str, value, hint):
    origin = typing.get_origin(hint)
    optional = [a for a in typing.get_args(hint) if a is not type(None)]
    if (
        origin in (typing.Union, types.UnionType)
        and len(optional) == 1
        and not (dataclasses.is_dataclass(optional[0]))
    ):  # ``float | None``: unset means "the scenario's own value"; TOML has no None
        return _convert(file, key, name, value, optional[0])
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list):
            _fail(file, key, f"expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(
                _convert(file, f"{key}[{i}]", name, v, args[0]) for i, v in enumerate(value)
            )
        if len(value) != len(args):
            _fail(file, key, f"expected {len(args)} values, got {len(value)}")
        return tuple(
            _convert(file, f"{key}[{i}]", name, v, a)
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if dataclasses.is_dataclass(hint):
        return build(hint, value, file, key)
    if hint is str:
        if not isinstance(value, str):
            _fail(file, key, f"expected a string, got {value!r}")
        return value
    if hint in (float, int, bool):
        return _check_number(file, key, value, name, hint)
    raise TypeError(f"unsupported field type {hint}")  # a programming error, not user input


@functools.cache
def _type_hints(cls) -> dict:
    """``typing.get_type_hints`` once per class (campaigns build a scenario per run)."""
    return typing.get_type_hints(cls)


def build(cls, table, file: Path, prefix: str):
    """A dataclass ``cls`` from a TOML table, checking every key."""
    if not isinstance(table, dict):
        _fail(file, prefix, f"expected a table, got {table!r}")
    hints = _type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else key
        if key not in fields:
            close = difflib.get_close_matches(key, list(fields), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            _fail(file, path, f"unknown key{hint}")
        kwargs[key] = _convert(file, path, key, value, hints[key])
    return cls(**kwargs)


def _agent_count(path: Path, plant: str, agents_table: dict) -> int:
    """``agents.count``: 2 to 8 agents in a team, the paper's two otherwise."""
    if "count" not in agents_table:
        return 2
    count = agents_table["count"]
    if isinstance(count, bool) or not isinstance(count, int):
        _fail(path, "agents.count", f"expected an integer, got {count!r}")
    if plant != "team" and count != 2:
        _fail(
            path, "agents.count", f'the paper\'s plants fly 2 agents; plant = "team" flies {count}'
        )
    if not MIN_AGENTS <= count <= MAX_AGENTS:
        _fail(path, "agents.count", f"expected {MIN_AGENTS} to {MAX_AGENTS} agents, got {count}")
    return count


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _agent(file: Path, table: dict, prefix: str) -> AgentConfig:
    known = {f.name for f in dataclasses.fields(AgentConfig)}
    for key in table:
        if key not in known:
            close = difflib.get_close_matches(key, list(known), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            _fail(file, f"{prefix}.{key}", f"unknown key{hint}")
    cfg = AgentConfig(
        uav=build(UavParams, table.get("uav", {}), file, f"{prefix}.uav"),
        arm=build(ArmParams, table.get("arm", {}), file, f"{prefix}.arm"),
        controller=build(
            ControllerGains, table.get("controller", {}), file, f"{prefix}.controller"
        ),
        initial=build(InitialParams, table.get("initial", {}), file, f"{prefix}.initial"),
        truth=build(DesignTruthParams, table.get("truth", {}), file, f"{prefix}.truth"),
        wind=build(WindParams, table.get("wind", {}), file, f"{prefix}.wind"),
        limits=build(LimitsParams, table.get("limits", {}), file, f"{prefix}.limits"),
        noise=build(NoiseParams, table.get("noise", {}), file, f"{prefix}.noise"),
        projection=build(
            ProjectionParams, table.get("projection", {}), file, f"{prefix}.projection"
        ),
    )
    if "arm_nominal" in table:
        cfg.arm_nominal = build(ArmParams, table["arm_nominal"], file, f"{prefix}.arm_nominal")
    return cfg


def _trajectory(file: Path, table) -> tuple[Waypoints, float]:
    """The waypoints, their times divided by ``pace``, and the pace."""
    if not isinstance(table, dict):
        _fail(file, "trajectory", "expected a table with times_s and poses")
    for key in table:
        if key not in TRAJECTORY_KEYS:
            _fail(file, f"trajectory.{key}", "unknown key (expected times_s, poses, pace, profile)")
    for key in ("times_s", "poses"):
        if key not in table:
            _fail(file, f"trajectory.{key}", "missing required key")
    times = _convert(file, "trajectory.times_s", "times_s", table["times_s"], tuple[float, ...])
    if not isinstance(table["poses"], list) or len(table["poses"]) != len(times):
        _fail(file, "trajectory.poses", f"expected {len(times)} poses, one per time")
    poses = [
        _convert(
            file, f"trajectory.poses[{i}]", "pose", p, tuple[float, float, float, float, float]
        )
        for i, p in enumerate(table["poses"])
    ]
    if not times or times[0] != 0.0:
        _fail(file, "trajectory.times_s[0]", "the first waypoint must be at 0 s")
    for i in range(1, len(times)):
        if times[i] <= times[i - 1]:
            _fail(file, f"trajectory.times_s[{i}]", "waypoint times must increase strictly")
    pace = _convert(file, "trajectory.pace", "pace", table.get("pace", 1.0), float)  # > 0
    profile = _convert(
        file, "trajectory.profile", "profile", table.get("profile", "minimum_jerk"), str
    )
    if profile not in PROFILES:
        _fail(file, "trajectory.profile", f"expected one of {', '.join(PROFILES)}, got {profile!r}")
    return Waypoints(np.array(times) / pace, np.array(poses), profile), pace


#: The keys of ``[trajectory]``.
TRAJECTORY_KEYS = ("times_s", "poses", "pace", "profile")

TOP_KEYS = (
    "payload",
    "controller",
    "load_aware",
    "geometric",
    "load_measurement",
    "name",
    "description",
    "plant",
    "simulation",
    "trajectory",
    "load",
    "events",
    "world",
    "obstacle",
    "agents",
    "monitor",
    "criterion",
    "base",
)


_TABLES = {
    "payload": PayloadTable,
    "load_aware": LoadAwareTable,
    "geometric": GeometricTable,
    "load_measurement": LoadMeasurementTable,
    "simulation": SimulationParams,
    "load": LoadParams,
    "events": EventParams,
    "world": WorldParams,
    "obstacle": ObstacleParams,
    "monitor": MonitorParams,
    "criterion": CriterionParams,
}
_AGENT_TABLES = {
    "uav": UavParams,
    "arm": ArmParams,
    "arm_nominal": ArmParams,
    "controller": ControllerGains,
    "initial": InitialParams,
    "truth": DesignTruthParams,
    "wind": WindParams,
    "limits": LimitsParams,
    "noise": NoiseParams,
    "projection": ProjectionParams,
}


_PART = re.compile(r"^([A-Za-z0-9_]+)((?:\[\d+\])*)$")


def lookup(data: dict, dotted: str):
    """The value at ``dotted`` (tables only, an index suffix is ignored) or None."""
    node = data
    for part in dotted.split("[")[0].split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def set_value(data: dict, key: str, value, all_elements: bool = False) -> None:
    """Set ``key`` in parsed scenario data: dotted tables, optional ``[i]`` list indices.

    With ``all_elements`` a list at ``key`` gets ``value`` in every element.
    """
    node = data
    parts = key.strip().split(".")
    for n, part in enumerate(parts):
        m = _PART.match(part)
        if not m or not isinstance(node, dict):
            raise ScenarioError(f"{key}: {part!r} is not a table or a list element")
        name, idx = m.group(1), [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
        last = n == len(parts) - 1
        if last and not idx:
            if all_elements and isinstance(node.get(name), list):
                value = [value] * len(node[name])
            node[name] = value
            return
        node = node.setdefault(name, [] if idx else {})
        for j, i in enumerate(idx):
            if not isinstance(node, list) or i >= len(node):
                raise ScenarioError(f"{key}: index {i} does not exist in the scenario")
            if last and j == len(idx) - 1:
                node[i] = value
                return
            node = node[i]


def effective_value(data: dict, dotted: str):
    """The value ``dotted`` takes in parsed scenario ``data``.

    Set there, else inherited from ``agents.common``, else the dataclass default; None for
    an unknown key.
    """
    parts = dotted.split(".")
    value = lookup(data, dotted)
    if value is None and parts[0] == "agents" and len(parts) > 1 and parts[1] != "common":
        value = lookup(data, ".".join(["agents", "common", *parts[2:]]))
    if value is not None:
        return value
    cls = None
    if len(parts) == 2:
        cls = _TABLES.get(parts[0])
        if parts[0] == "payload" and data.get("plant") == "team":
            cls = TeamPayloadTable
    elif len(parts) == 4 and parts[0] == "agents":
        cls = _AGENT_TABLES.get(parts[2])
    if cls is None or parts[-1] not in {f.name for f in dataclasses.fields(cls)}:
        return None
    default = getattr(cls(), parts[-1])
    return list(default) if isinstance(default, tuple) else default


def flatten_keys(table: dict, prefix: str = "") -> dict:
    """``{"a": {"b": 1}}`` and ``{"a.b": 1}`` alike as ``{"a.b": 1}`` (TOML's dotted keys)."""
    out = {}
    for key, value in table.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten_keys(value, f"{dotted}."))
        else:
            out[dotted] = value
    return out


def overrides_from_file(path: Path) -> list[str]:
    """A partial scenario file (a set of gains, say) as ``--set`` overrides, one per value."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: {exc}") from None
    return [f"{k}={json.dumps(v)}" for k, v in flatten_keys(data).items()]


def is_key(data: dict, dotted: str) -> bool:
    """Whether ``dotted`` names a value of the scenario.

    Set in ``data``, or a table's field (one whose default is None, unset, included).
    """
    if effective_value(data, dotted) is not None:
        return True
    parts = dotted.split(".")
    if len(parts) == 1:  # a top-level value (controller, plant, ...), not a table
        return parts[0] in TOP_KEYS and parts[0] not in _TABLES and parts[0] != "agents"
    if parts[0] == "trajectory":
        return len(parts) == 2 and parts[1] in TRAJECTORY_KEYS
    cls = None
    if len(parts) == 2:
        cls = _TABLES.get(parts[0])
    elif len(parts) == 4 and parts[0] == "agents":
        cls = _AGENT_TABLES.get(parts[2])
    return cls is not None and parts[-1] in {f.name for f in dataclasses.fields(cls)}


_BARE_WORD = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")
_NUMBER_WITH_UNIT = re.compile(r"^([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*[A-Za-z%°µ/].*$")


def parse_override(assignment: str) -> tuple[str, object]:
    """``KEY=VALUE`` -> ``(key, value)``: VALUE in TOML syntax, or a bare word as a string."""
    if "=" not in assignment:
        raise ScenarioError(
            f"--set {assignment}: expected KEY=VALUE, e.g. simulation.duration_s=10"
        )
    key, _, text = assignment.partition("=")
    key, text = key.strip(), text.strip()
    if not key:
        raise ScenarioError(f"--set {assignment}: the key before '=' is empty")
    try:
        return key, tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if _BARE_WORD.match(text) and text not in ("true", "false", "inf", "nan"):
            return key, text  # plant=design: a plain string, as a shell user types it
        unit = _NUMBER_WITH_UNIT.match(text)
        if unit:
            raise ScenarioError(
                f"--set {assignment}: {text!r} is a number with a unit; units are in the "
                f"key's name (e.g. _s, _m, _kg): write {key}={unit.group(1)}"
            ) from None
        raise ScenarioError(
            f"--set {assignment}: {text!r} is neither a TOML value nor a plain word"
        ) from None


def apply_override(data: dict, assignment: str, file: Path) -> None:
    """Apply ``dotted.key=value`` (``parse_override``) to the parsed scenario ``data``."""
    key, value = parse_override(assignment)
    try:
        set_value(data, key, value)
    except ScenarioError as exc:
        raise ScenarioError(f"--set {assignment}: {exc}") from None


def _generic_key(key: str) -> str:
    """``agents.2.uav.mass_kg`` -> ``agents.common.uav.mass_kg`` (to match either spelling)."""
    return re.sub(r"^agents\.\d+\.", "agents.common.", key)


def _blame_override(exc: ScenarioError, path: Path, overrides: list[str]) -> ScenarioError:
    """``exc`` reworded to name the ``--set`` whose key it is about, if one is."""
    msg, prefix = str(exc), f"{path}: "
    if not msg.startswith(prefix):
        return exc
    rest = msg[len(prefix) :]
    key = _generic_key(rest.split(":", 1)[0])
    for assignment in reversed(overrides):
        k = _generic_key(assignment.partition("=")[0].strip())
        if key == k or key.startswith((k + ".", k + "[")):
            return ScenarioError(f"--set {assignment}: {rest}")
    return exc


def load_scenario(
    path: Path, overrides: list[str] | None = None, duration_s: float | None = None
) -> Scenario:
    """Read and check a scenario file, with optional ``KEY=VALUE`` overrides.

    ``duration_s`` (the command line's ``--duration``) replaces the run's simulated time
    after the pace is applied, and goes through the same checks as
    ``simulation.duration_s``; an error it causes names ``--duration``.
    """
    path = Path(path)
    overrides = list(overrides or [])
    data = read_scenario_data(path)
    for assignment in overrides:
        apply_override(data, assignment, path)
    if duration_s is not None:
        if not (isinstance(duration_s, int | float) and math.isfinite(duration_s)):
            raise ScenarioError(f"--duration: must be a finite number of seconds, got {duration_s}")
        if duration_s <= 0:
            raise ScenarioError(f"--duration: must be > 0, got {duration_s}")
    try:
        return scenario_from_data(data, path, duration_s)
    except ScenarioError as exc:
        rest = str(exc).removeprefix(f"{path}: ")
        if duration_s is not None and rest.startswith(_DURATION_KEYS):
            raise ScenarioError(f"--duration {duration_s:g}: {rest}") from None
        raise _blame_override(exc, path, overrides) from None


#: Errors of these keys with --duration given are about the duration.
_DURATION_KEYS = ("simulation.duration_s:", "trajectory.times_s: the trajectory ends at")


def read_scenario_data(path: Path) -> dict:
    """The parsed TOML of a scenario file (not yet checked)."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such scenario file") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: {exc}") from None
    if "base" in data:  # a scenario may be a set of changes to others
        base = data.pop("base")
        bases = [base] if isinstance(base, str) else base
        if not isinstance(bases, list) or not bases or not all(isinstance(b, str) for b in bases):
            raise ScenarioError(
                f"{path}: base: expected the path of a scenario file, or a list of them"
            )
        base_data: dict = {}
        for b in bases:  # merged in order, each later one over the earlier ones
            part = read_scenario_data(path.parent / b)
            part.pop("criterion", None)  # a derived scenario states its own pass criterion
            base_data = _merge(base_data, part)
        if data.get("plant") == "team" and base_data.get("plant") != "team":
            for key in BAR_TABLES:  # the paper's bar and its mass step are not a team's
                base_data.pop(key, None)
        data = _merge(base_data, data)
    return data


def scenario_from_data(data: dict, path: Path, duration_s: float | None = None) -> Scenario:
    """Check parsed scenario data and build the Scenario (errors name ``path``).

    ``duration_s``: the run's simulated time instead of the file's (after the pace).
    """
    path = Path(path)
    for key in data:
        if key not in TOP_KEYS:
            close = difflib.get_close_matches(key, TOP_KEYS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            _fail(path, key, f"unknown key{hint}")
    for key in ("name", "plant", "trajectory"):
        if key not in data:
            _fail(path, key, "missing required key")
    name = _convert(path, "name", "name", data["name"], str)
    plant = _convert(path, "plant", "plant", data["plant"], str)
    if plant not in PLANTS:
        _fail(path, "plant", f"expected one of {', '.join(PLANTS)}, got {plant!r}")
    agents_table = data.get("agents", {})
    if not isinstance(agents_table, dict):
        _fail(path, "agents", "expected a table")
    n_agents = _agent_count(path, plant, agents_table)
    numbers = [str(i) for i in range(1, n_agents + 1)]
    for key in agents_table:
        if key not in ("common", "count", *numbers):
            expected = f"common, count, 1 .. {n_agents}"
            _fail(
                path,
                f"agents.{key}",
                f"unknown key (expected {expected}; agents.count = {n_agents})",
            )
    common = agents_table.get("common", {})
    _agent(path, common, "agents.common")  # so that an error in a shared value names its key
    agents = [_agent(path, _merge(common, agents_table.get(i, {})), f"agents.{i}") for i in numbers]
    obstacle = build(ObstacleParams, data.get("obstacle", {}), path, "obstacle")
    monitor = build(MonitorParams, data.get("monitor", {}), path, "monitor")
    for i, name in enumerate(monitor.stop_on):
        if name not in MONITORED:
            _fail(
                path,
                f"monitor.stop_on[{i}]",
                f"expected one of {', '.join(MONITORED)}, got {name!r}",
            )
    if obstacle.shape not in ("pole", "point"):
        _fail(path, "obstacle.shape", f"expected 'pole' or 'point', got {obstacle.shape!r}")
    trajectory, pace = _trajectory(path, data["trajectory"])
    sc = Scenario(
        name=name,
        path=path,
        description=_convert(path, "description", "description", data.get("description", ""), str),
        plant=plant,
        simulation=build(SimulationParams, data.get("simulation", {}), path, "simulation"),
        trajectory=trajectory,
        load=build(LoadParams, data.get("load", {}), path, "load"),
        events=build(EventParams, data.get("events", {}), path, "events"),
        world=build(WorldParams, data.get("world", {}), path, "world"),
        obstacle=obstacle,
        agents=agents,
        monitor=monitor,
        criterion=build(CriterionParams, data.get("criterion", {}), path, "criterion"),
        payload=build(
            TeamPayloadTable if plant == "team" else PayloadTable,
            data.get("payload", {}),
            path,
            "payload",
        ),
        controller=_convert(path, "controller", "controller", data.get("controller", "paper"), str),
        load_aware=build(LoadAwareTable, data.get("load_aware", {}), path, "load_aware"),
        geometric=build(GeometricTable, data.get("geometric", {}), path, "geometric"),
        load_measurement=build(
            LoadMeasurementTable, data.get("load_measurement", {}), path, "load_measurement"
        ),
    )
    if plant == "team":
        try:
            sc.team_payload = sc.payload.params(n_agents)
            pose = sc.trajectory.poses[0]  # held still at the start (runtime.team.rest_state)
            static_tensions(sc.team_payload, pose[3], pose[4], sc.world.gravity_m_s2)
        except PayloadError as e:
            _fail(path, f"payload.{e.key}", e.msg)
        if "events" not in data:  # no mass step unless the file asks for one
            sc.events = EventParams(sc.team_payload.mass_kg, math.inf)
    # pace k: the run's duration and the load-mass step come k times sooner too
    sc.simulation.duration_s /= pace
    sc.events.load_mass_step_time_s /= pace
    if duration_s is not None:
        sc.simulation.duration_s = float(duration_s)
    check_consistency(sc, data)
    sc.warnings = check_plausible(sc, data)
    return sc


def _check_load_aware_fractions(sc: Scenario) -> None:
    """The ``[load_aware]`` fractions lie in [0, 1]."""
    for key in ("cable_lead", "swing_arm_share", "correction_arm_share"):
        value = getattr(sc.load_aware, key)
        if not 0.0 <= value <= 1.0:
            _fail(sc.path, f"load_aware.{key}", f"must be within [0, 1], got {value}")


def _check_load_measurement(sc: Scenario, data: dict) -> None:
    """``[load_measurement]``: only where the swing feedback reads it, each key its source's."""
    f, m = sc.path, sc.load_measurement
    given = data.get("load_measurement", {})
    if given and not (sc.plant in ("swing", "team") and sc.controller == "load_aware"):
        _fail(
            f,
            f"load_measurement.{next(iter(given))}",
            'only the swing feedback measures the payload (plant = "swing" or "team", '
            'controller = "load_aware")',
        )
    if m.source not in m.SOURCES:
        _fail(
            f,
            "load_measurement.source",
            f"expected one of {', '.join(m.SOURCES)}, got {m.source!r}",
        )
    other = "cables" if m.source == "markers" else "markers"
    keys = {"markers": ("position_std_m", "velocity_std_m_s"),
            "cables": ("direction_std_rad", "direction_rate_std_rad_s")}  # fmt: skip
    for key in keys[other]:
        if getattr(m, key):
            _fail(f, f"load_measurement.{key}", f'applies to source = "{other}", not "{m.source}"')
    if 0 < m.delay_s < sc.simulation.dt_s:
        _fail(
            f,
            "load_measurement.delay_s",
            f"{m.delay_s} s is shorter than the step dt_s = {sc.simulation.dt_s} s (0 for none)",
        )


#: Tables of a paper scenario that describe its bar: a team based on it does not inherit them.
BAR_TABLES = ("load", "payload", "load_aware", "events")


def _check_team(sc: Scenario, data: dict) -> None:
    """A team: its keys where they apply (the bar's tables do not)."""
    f = sc.path
    if sc.load_aware.radius_m is not None:
        _fail(f, "load_aware.radius_m", "a bar's radius: a team's references use [payload]")
    if data.get("load"):
        _fail(f, f"load.{next(iter(data['load']))}", "a team's payload is [payload], not [load]")


def _inertia_ok(diag) -> bool:
    a, b, c = diag
    return a + b >= c and b + c >= a and a + c >= b


#: ``initial`` keys of the estimates, with their ``projection`` groups' sizes.
_PROJECTED_INITIAL = (
    ("mass_kg", "m_hat_kg", 1),
    ("inertia_kg_m2", "inertia_hat_kg_m2", 3),
    ("theta", "theta_hat", 3),
    ("force_n", "force_hat_n", 3),
    ("torque_n_m", "torque_hat_n_m", 3),
    ("link_mass_kg", "link_mass_hat_kg", 3),
    ("tip_load_n", "tip_load_hat_n", 1),
)


def _check_projection(f: Path, data: dict, i: int, a: AgentConfig) -> None:
    """Bounds ordered, a layer that fits, and (when on) initial estimates inside the box."""
    p = a.projection
    if not 0 < p.layer_fraction < 0.5:
        _fail(
            f,
            _agent_key(data, i, "projection.layer_fraction"),
            f"must be within (0, 0.5), got {p.layer_fraction}",
        )
    estimates = a.initial.estimates()
    boxes = p.boxes()  # one (lower, upper) per estimate
    k = 0
    for group, initial_key, n in _PROJECTED_INITIAL:
        for j in range(n):
            lo, hi = boxes[k + j]
            if not lo < hi:
                key = group if n == 1 or group != "inertia_kg_m2" else "inertia_axes_kg_m2"
                if key == "inertia_axes_kg_m2" and p.inertia_axes_kg_m2 is None:
                    key = group
                elif key == "inertia_axes_kg_m2":
                    key = f"{key}[{j}]"
                _fail(
                    f,
                    _agent_key(data, i, f"projection.{key}"),
                    f"needs lower < upper, got {lo}, {hi}",
                )
            if p.enabled and not lo <= estimates[k + j] <= hi:
                key = initial_key if n == 1 else f"{initial_key}[{j}]"
                _fail(
                    f,
                    _agent_key(data, i, f"initial.{key}"),
                    f"{estimates[k + j]} is outside the projection bounds [{lo}, {hi}]",
                )
        k += n


def _agent_key(data: dict, i: int, sub: str) -> str:
    """``agents.<i>.<sub>`` as written in the file: the agent's own table, else ``common``."""
    if (
        lookup(data, f"agents.{i}.{sub}") is None
        and lookup(data, f"agents.common.{sub}") is not None
    ):
        return f"agents.common.{sub}"
    return f"agents.{i}.{sub}"


def check_plausible(sc: Scenario, data: dict) -> list[str]:
    """Refuse what no aerial manipulator could fly; the warnings for what is unusual."""
    from runtime import plausibility

    def fail(key, msg):
        _fail(sc.path, key, msg)

    def agent_key(i, sub):
        return _agent_key(data, i, sub)

    warnings = plausibility.check_geometry(sc, fail, agent_key)
    if sc.plant != "design":
        warnings += plausibility.check_thrust(sc, fail, agent_key)
    return warnings


def check_consistency(sc: Scenario, data: dict) -> None:
    """Checks that involve more than one value (each error names the key to change)."""
    f, sim = sc.path, sc.simulation
    if sc.controller not in REFERENCE_CONTROLLERS:
        _fail(
            f,
            "controller",
            f"expected one of {', '.join(REFERENCE_CONTROLLERS)}, got {sc.controller!r}",
        )
    if sim.controller == "zoh" and sc.kind not in ZOH_KINDS:
        _fail(
            f,
            "simulation.controller",
            "the zero-order-hold loop runs the paper's controller (plant paper or swing), and "
            "the load-aware one and the geometric baseline on the swinging plant",
        )
    if sc.plant == "team":
        _check_team(sc, data)
    if sc.controller == "geometric":
        if sc.plant == "team":
            _fail(f, "controller", 'a team flies "paper" or "load_aware" (no geometric baseline)')
        if sc.plant == "design":
            _fail(
                f, "controller", 'the geometric baseline needs a payload: plant "paper" or "swing"'
            )
        if sim.lyapunov_every_step:
            _fail(
                f,
                "simulation.lyapunov_every_step",
                "the geometric baseline has no Lyapunov function",
            )
    _check_load_measurement(sc, data)
    _check_load_aware_fractions(sc)
    if sim.controller not in CONTROLLERS:
        _fail(
            f,
            "simulation.controller",
            f"expected one of {', '.join(CONTROLLERS)}, got {sim.controller!r}",
        )
    if sim.controller == "zoh":
        if sim.record_every % 5:
            _fail(
                f,
                "simulation.record_every",
                "must be a multiple of 5 (the controller sample) with zoh",
            )
    if sim.dt_s > 0.01:
        _fail(
            f,
            "simulation.dt_s",
            f"{sim.dt_s} s is too coarse for the attitude loops (at most 0.01 s)",
        )
    if sim.duration_s < sim.dt_s:
        _fail(f, "simulation.duration_s", "shorter than one step")
    end = sc.trajectory.end_s
    if end < sim.duration_s:
        _fail(
            f,
            "trajectory.times_s",
            f"the trajectory ends at {end} s, before the run's end "
            f"({sim.duration_s} s): add a final waypoint",
        )
    # (a load-mass step after the run's end does not happen: its metrics are not applicable)
    for i, a in enumerate(sc.agents, start=1):
        if not _inertia_ok(a.uav.inertia_kg_m2):
            _fail(
                f,
                _agent_key(data, i, "uav.inertia_kg_m2"),
                "not a physical inertia: each principal moment must be at "
                "most the sum of the other two",
            )
        for arm_name, arm in (("arm", a.arm), ("arm_nominal", a.arm_nominal)):
            if arm is None:
                continue
            for k, diag in enumerate(arm.link_inertia_kg_m2):
                if len(diag) != 3:
                    _fail(
                        f,
                        _agent_key(data, i, f"{arm_name}.link_inertia_kg_m2[{k}]"),
                        "expected 3 values",
                    )
                if min(diag) <= 0 or not _inertia_ok(diag):
                    _fail(
                        f,
                        _agent_key(data, i, f"{arm_name}.link_inertia_kg_m2[{k}]"),
                        f"{list(diag)} is not positive "
                        "definite and physical (moments > 0, each at most the sum of the others)",
                    )
            if len(arm.link_inertia_kg_m2) != 3:
                _fail(f, _agent_key(data, i, f"{arm_name}.link_inertia_kg_m2"), "expected 3 links")
            for k, c in enumerate(arm.com_fraction):
                if c > 1:
                    _fail(
                        f,
                        _agent_key(data, i, f"{arm_name}.com_fraction[{k}]"),
                        f"must be within [0, 1], got {c}",
                    )
        c = a.controller
        for k in range(3):
            lo, hi = c.joint_lower_rad[k], c.joint_upper_rad[k]
            if lo + 2 * c.joint_margin_rad >= hi:
                _fail(
                    f,
                    _agent_key(data, i, f"controller.joint_upper_rad[{k}]"),
                    f"the range [{lo}, {hi}] rad leaves no "
                    f"room inside its margins ({c.joint_margin_rad} rad)",
                )
            if not lo <= c.rest_eta_rad[k] <= hi:
                _fail(
                    f,
                    _agent_key(data, i, f"controller.rest_eta_rad[{k}]"),
                    f"{c.rest_eta_rad[k]} rad is outside the joint limits [{lo}, {hi}]",
                )
            if not lo <= a.initial.eta_rad[k] <= hi:
                _fail(
                    f,
                    _agent_key(data, i, f"initial.eta_rad[{k}]"),
                    f"{a.initial.eta_rad[k]} rad is outside the joint limits [{lo}, {hi}]",
                )
        if c.activation_radius_m <= sc.obstacle.safety_distance_m:
            _fail(
                f,
                _agent_key(data, i, "controller.activation_radius_m"),
                f"R = {c.activation_radius_m} m must exceed the "
                f"safety distance r = {sc.obstacle.safety_distance_m} m",
            )
        if c.blend_width_m >= c.activation_radius_m:
            _fail(
                f,
                _agent_key(data, i, "controller.blend_width_m"),
                "must be smaller than activation_radius_m",
            )
        _check_projection(f, data, i, a)
        for name, g in enumerate(a.wind.gusts):
            if g.start_s < 0:
                _fail(f, _agent_key(data, i, f"wind.gusts[{name}].start_s"), "must be >= 0")
