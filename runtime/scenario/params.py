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


ArmParams = declared_table("arm", "ArmParams", __name__)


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


class ControllerGains(declared_table("ctrl", "_ControllerKeys", __name__)):
    """One agent's controller parameters (Table I defaults; the rest documented choices).

    The keys are declared with the ``ctrl`` vector (``codegen/params.py``); the vector's
    last fields, the estimates' bounds, come from the ``[agents.N.projection]`` table.
    """

    def fields(self, projection: ProjectionParams | None = None) -> dict[str, float]:
        """Values by manifest field name of the ``ctrl`` vector.

        ``projection``: the bounds of the estimates (default: projection off).
        """
        out = (projection or ProjectionParams()).fields()
        out.update(super().fields())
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
class ObstacleParams(declared_table("obstacle", "_ObstacleKeys", __name__)):
    """The obstacle (paper Section V).

    Its keys are declared with the ``obstacle`` vector; the safety distance is the monitors'
    (no generated function reads it).
    """

    safety_distance_m: float = 0.6
    """``r`` of Table I: the distance a quadrotor must never cross [m]."""


DesignTruthParams = declared_table("truth", "DesignTruthParams", __name__)


def pack_agents(field_names: list[str], objs: list, vector: str) -> np.ndarray:
    """Per-agent vectors as a Fortran-ordered ``(size, n_agents)`` matrix."""
    cols = [pack(field_names, o.fields(), vector) for o in objs]
    return np.asfortranarray(np.column_stack(cols))
