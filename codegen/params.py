"""Layouts of the parameter vectors that every generated function takes as inputs.

A physical parameter is never a constant in the C: it is one field of a named vector.
The field order and units are written into ``generated/manifest.json`` so that the
runtime (and anyone calling the C directly) can pack the vectors by name.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca


@dataclass(frozen=True)
class Field:
    """One scalar parameter: its name, unit and meaning."""

    name: str
    unit: str
    doc: str


@dataclass(frozen=True)
class ParamVector:
    """An ordered vector of scalar parameters."""

    name: str
    doc: str
    fields: tuple[Field, ...]

    @property
    def size(self) -> int:
        """Number of scalar fields."""
        return len(self.fields)

    def symbol(self, name: str | None = None) -> ca.SX:
        """A fresh column symbol of the vector's size."""
        return ca.SX.sym(name or self.name, self.size)

    def index(self, name: str) -> int:
        """Position of field ``name``."""
        for i, f in enumerate(self.fields):
            if f.name == name:
                return i
        raise KeyError(f"{self.name} has no field {name!r}")

    def get(self, vec: ca.SX, name: str, n: int | None = None) -> ca.SX:
        """Field ``name`` of ``vec``, or fields ``name_1 .. name_n`` stacked."""
        if n is None:
            return vec[self.index(name)]
        return ca.vertcat(*[vec[self.index(f"{name}_{k + 1}")] for k in range(n)])

    def get_xyz(self, vec: ca.SX, name: str) -> ca.SX:
        """Fields ``name_x, name_y, name_z`` of ``vec`` stacked."""
        return ca.vertcat(*[vec[self.index(f"{name}_{a}")] for a in "xyz"])

    def manifest(self) -> dict:
        """The layout as written to the manifest."""
        return {
            "doc": self.doc,
            "size": self.size,
            "fields": [{"name": f.name, "unit": f.unit, "doc": f.doc} for f in self.fields],
        }


def _series(name: str, n: int, unit: str, doc: str) -> list[Field]:
    return [Field(f"{name}_{k + 1}", unit, f"{doc} ({k + 1})") for k in range(n)]


def _xyz(name: str, unit: str, doc: str) -> list[Field]:
    return [Field(f"{name}_{a}", unit, f"{doc}, {a}") for a in "xyz"]


UAV = ParamVector(
    "uav",
    "Quadrotor body (Table I).",
    (
        Field("mass", "kg", "quadrotor body mass, without the arm"),
        *_xyz("inertia", "kg m^2", "principal inertia of the quadrotor body"),
    ),
)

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

LOAD = ParamVector(
    "load",
    "Cable-suspended bar (Table I).",
    (
        Field("mass", "kg", "load mass m_L"),
        Field("length", "m", "bar length L_L"),
        Field("cable_length_1", "m", "cable length of agent 1, L_str,1"),
        Field("cable_length_2", "m", "cable length of agent 2, L_str,2"),
    ),
)

WORLD = ParamVector(
    "world",
    "Environment.",
    (Field("gravity", "m/s^2", "gravitational acceleration g"),),
)

MODEL_VECTORS = (UAV, ARM, LOAD, WORLD)
