"""What a scenario's plant adds to the paper's model.

Actuator limits, measurement noise, the payload measurement of the swing feedback, and the
rigid payload on pull-only cables.

Each dataclass turns into the named fields of one parameter vector of the generated
library (``generated/manifest.json`` gives the order); units are in the field names.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.scenario.declared import declared_table
from runtime.scenario.params import _series, _xyz

LimitsParams = declared_table("limits", "LimitsParams", __name__)


@dataclass
class NoiseParams:
    """Gaussian measurement noise on what one controller measures, held over a step."""

    position_std_m: float = 0.0
    """Standard deviation of the position error [m]."""
    angle_std_rad: float = 0.0
    """Standard deviation of the roll, pitch, yaw error [rad]."""
    joint_std_rad: float = 0.0
    """Standard deviation of the joint-angle error [rad]."""
    seed: int = 0
    """Seed of this agent's noise sequence."""


@dataclass
class LoadMeasurementTable:
    """What the load-aware swing feedback measures of the payload (``symbolic/load_measurement``).

    Read on the swinging plant with ``controller = "load_aware"``. Errors are Gaussian, drawn
    per step and held over it, independent per cable and axis.
    """

    source: str = "markers"
    """``"markers"``: motion capture at each attachment point; ``"cables"``: each cable's
    direction and its rate, measured at its vehicle."""
    delay_s: float = 0.0
    """Time constant of the measurement's first-order lag [s] (0: none; else at least dt)."""
    position_std_m: float = 0.0
    """Markers: standard deviation of each attachment point's position error [m]."""
    velocity_std_m_s: float = 0.0
    """Markers: standard deviation of each attachment point's velocity error [m/s]."""
    direction_std_rad: float = 0.0
    """Cables: standard deviation of each cable direction's error [rad] (per axis)."""
    direction_rate_std_rad_s: float = 0.0
    """Cables: standard deviation of each cable direction's rate error [rad/s]."""
    seed: int = 0
    """Seed of the errors' sequence."""

    SOURCES = ("markers", "cables")

    def stds(self) -> np.ndarray:
        """Each cable's six error standard deviations (``load_measurement.NOISE_PER_CABLE``)."""
        if self.source == "cables":
            return np.repeat([self.direction_std_rad, self.direction_rate_std_rad_s], 3)
        return np.repeat([self.position_std_m, self.velocity_std_m_s], 3)


@dataclass
class PayloadParams:
    """A rigid payload on pull-only cables (beyond the paper; ``symbolic/payload.py``).

    Defaults: the paper's bar (0.1 kg, 2 m) as a solid cylinder of 1 cm radius along its body
    x axis, its cables at its ends. Cable stiffness 1.5e4 N/m: the static stretch under the
    0.98 N of the heavier (0.2 kg) bar's share is 0.065 mm; the payload's bounce on two
    cables is then sqrt(2 k / m) = 548 rad/s (0.55 rad per 1 ms RK4 step).
    """

    mass_kg: float = 0.1
    """Payload mass [kg]."""
    inertia_kg_m2: tuple[float, float, float, float, float, float] = (
        0.1 * 0.01**2 / 2,
        0.1 * (3 * 0.01**2 + 2.0**2) / 12,
        0.1 * (3 * 0.01**2 + 2.0**2) / 12,
        0.0,
        0.0,
        0.0,
    )
    """Inertia tensor about the centre of mass, body frame ``(xx, yy, zz, xy, xz, yz)``
    [kg m^2]."""
    attach_m: tuple[tuple[float, float, float], ...] = ((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    """Attachment point of each cable, body frame from the centre of mass [m]."""
    cable_length_m: tuple[float, ...] = (0.5, 0.5)
    """Unstretched cable lengths [m]."""
    stiffness_n_m: tuple[float, ...] = (1.5e4, 1.5e4)
    """Cable stiffness [N/m]."""
    damping_n_s_m: tuple[float, ...] = (2.0, 2.0)
    """Cable damping while taut [N s/m]."""

    @classmethod
    def bar(cls, mass_kg, length_m, radius_m, cable_length_m, stiffness_n_m, damping_n_s_m):
        """A bar along body x (a solid cylinder), a cable at each end, equal cables' springs.

        Inertia ``diag(m r^2 / 2, m (3 r^2 + L^2) / 12, same)``; the defaults are this bar
        for the paper's 0.1 kg, 2 m, radius 1 cm.
        """
        m, length, r = mass_kg, length_m, radius_m
        transverse = m * (3 * r**2 + length**2) / 12
        n = len(cable_length_m)
        return cls(
            mass_kg=m,
            inertia_kg_m2=(m * r**2 / 2, transverse, transverse, 0.0, 0.0, 0.0),
            attach_m=((-length / 2, 0.0, 0.0), (length / 2, 0.0, 0.0)),
            cable_length_m=tuple(cable_length_m),
            stiffness_n_m=(stiffness_n_m,) * n,
            damping_n_s_m=(damping_n_s_m,) * n,
        )

    def fields(self) -> dict[str, float]:
        """Values by manifest field name of the ``payload`` vector."""
        out = {"mass": float(self.mass_kg)}
        names = ("xx", "yy", "zz", "xy", "xz", "yz")
        out.update(
            {f"inertia_{n}": float(v) for n, v in zip(names, self.inertia_kg_m2, strict=True)}
        )
        for i, point in enumerate(self.attach_m, start=1):
            out.update(_xyz(f"attach_{i}", point))
        out.update(_series("cable_length", self.cable_length_m))
        out.update(_series("stiffness", self.stiffness_n_m))
        out.update(_series("damping", self.damping_n_s_m))
        return out
