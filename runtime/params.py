"""Typed physical parameters with the paper's Table I values as defaults.

Each dataclass turns into the named fields of one parameter vector of the generated
library (``generated/manifest.json`` gives the order); units are in the field names.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _xyz(prefix: str, values) -> dict[str, float]:
    return {f"{prefix}_{a}": float(v) for a, v in zip("xyz", values, strict=True)}


def _series(prefix: str, values) -> dict[str, float]:
    return {f"{prefix}_{k + 1}": float(v) for k, v in enumerate(values)}


@dataclass
class UavParams:
    """Quadrotor body (Table I)."""

    mass_kg: float = 0.9
    """Body mass without the arm [kg]."""
    inertia_kg_m2: tuple[float, float, float] = (3.2e-3, 3.2e-3, 5e-3)
    """Principal inertia ``(I_x, I_y, I_z)`` [kg m^2]."""

    def fields(self) -> dict[str, float]:
        """Values by manifest field name of the ``uav`` vector."""
        return {"mass": float(self.mass_kg), **_xyz("inertia", self.inertia_kg_m2)}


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


@dataclass
class LoadParams:
    """The bar and its cables (Table I)."""

    mass_kg: float = 0.1
    """Load mass ``m_L`` [kg]."""
    length_m: float = 2.0
    """Bar length ``L_L`` [m]."""
    cable_length_m: tuple[float, float] = (0.5, 0.5)
    """Cable lengths ``L_str,1``, ``L_str,2`` [m]."""

    def fields(self) -> dict[str, float]:
        """Values by manifest field name of the ``load`` vector."""
        return {
            "mass": float(self.mass_kg),
            "length": float(self.length_m),
            "cable_length_1": float(self.cable_length_m[0]),
            "cable_length_2": float(self.cable_length_m[1]),
        }


@dataclass
class WorldParams:
    """Environment."""

    gravity_m_s2: float = 9.81
    """Gravitational acceleration [m/s^2]."""

    def fields(self) -> dict[str, float]:
        """Values by manifest field name of the ``world`` vector."""
        return {"gravity": float(self.gravity_m_s2)}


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
