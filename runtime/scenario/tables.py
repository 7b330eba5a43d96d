"""The tables of a scenario file as typed dataclasses, and the checked ``Scenario``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from runtime.core.trajectory import Waypoints
from runtime.core.wind import WindParams
from runtime.scenario.declared import declared_table
from runtime.scenario.params import (
    ArmParams,
    ControllerGains,
    DesignTruthParams,
    LoadParams,
    ObstacleParams,
    ProjectionParams,
    UavParams,
    WorldParams,
    pack,
    pack_agents,
)
from runtime.scenario.plant_params import (
    LimitsParams,
    LoadMeasurementTable,
    NoiseParams,
    PayloadParams,
)
from runtime.scenario.team import (
    TeamPayloadTable,
    reference_fields,
)

#: The plants a scenario can fly (top-level ``plant``).
PLANTS = ("paper", "design", "swing", "team")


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


EventParams = declared_table("events", "EventParams", __name__)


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


#: The geometric baseline's loops (``controller = "geometric"``, ``symbolic/geometric.py``);
#: its payload model is the ``[load_aware]`` table's.
GeometricTable = declared_table("geometric", "GeometricTable", __name__)


@dataclass
class LoadAwareTable(declared_table("load_aware", "_LoadAwareKeys", __name__)):
    """The controllers' payload model and the load-aware references' swing feedback.

    Read by ``controller = "load_aware"`` and ``"geometric"``. The feedback's keys are
    declared with the ``load_aware`` vector (``codegen/params.py``), its measurement is the
    ``[load_measurement]`` table's. The model's keys not set are the scenario's own: the
    mass from [load] (nominal, so the load-mass step does not change it), the radius and
    the cables' stiffness from [payload].
    """

    mass_kg: float | None = None
    """Payload mass the references are built for [kg]."""
    radius_m: float | None = None
    """Bar radius [m] (its axial inertia; the references cannot use it on two cables)."""
    stiffness_n_m: float | None = None
    """Cable stiffness [N/m]: the references add the stretch ``|T| / k`` to each cable."""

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
            **super().fields(),
            "measurement_from_cables": float(measurement.source == "cables"),
            "measurement_delay": measurement.delay_s,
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
    """The bar's table (``swing``), or a team's payload (``team``, ``runtime/scenario/team.py``)."""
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
    """What is merely unusual in the file (``runtime/scenario/plausibility.py``), one line each."""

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
        events = self.events
        if self.plant == "design":  # no load in the design model: an event that never fires
            events = EventParams(self.load.mass_kg, math.inf)
        out["events"] = pack(f("events"), events.fields(), "events")
        return out
