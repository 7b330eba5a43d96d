"""How a parameter is declared: a field of a vector, a scenario key, a vector of them.

``codegen/params.py`` declares every parameter vector with these; ``Key`` carries the
scenario key's name (its unit in the name), default and meaning once, for the runtime's
tables, the manifest, the package headers and the docs' table of declared keys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca


@dataclass(frozen=True)
class Field:
    """One scalar parameter: its name, unit and meaning."""

    name: str
    unit: str
    doc: str


@dataclass(frozen=True)
class Key:
    """One scenario key of a vector's table, declared once: name, unit, shape, default.

    ``key``: the TOML name, its unit in the name; ``default``: a number, a flag (its field
    1 or 0), a name among ``choices`` (its field the chosen value), or a tuple of these, of
    tuples for a matrix, one entry per field; ``fields``: the vector's fields it fills, in
    order (the default's entries flattened row by row). The runtime's table, the manifest,
    the package headers and the docs' table of declared keys all follow from it.
    """

    key: str
    default: float | bool | str | tuple
    doc: str
    fields: tuple[Field, ...]
    choices: tuple[tuple[str, float], ...] = ()

    def __post_init__(self):
        if len(_flat(self.default)) != len(self.fields):
            raise ValueError(f"key {self.key!r}: {len(self.fields)} fields for its default")

    def manifest(self) -> dict:
        """The key as written to the manifest (a non-finite default as a string)."""

        def entry(v):
            if isinstance(v, tuple):
                return [entry(e) for e in v]
            if isinstance(v, bool | str) or math.isfinite(v):
                return v
            return str(v)

        out = {
            "key": self.key,
            "default": entry(self.default),
            "unit": self.fields[0].unit,
            "doc": self.doc,
            "fields": [f.name for f in self.fields],
        }
        if self.choices:
            out["choices"] = dict(self.choices)
        return out


def _flat(v) -> list:
    return [e for x in v for e in _flat(x)] if isinstance(v, tuple) else [v]


def key(name: str, default: float, field: str, unit: str, doc: str) -> Key:
    """A key of one field."""
    return Key(name, default, doc, (Field(field, unit, doc),))


def key_xyz(name: str, default: tuple, field: str, unit: str, doc: str) -> Key:
    """A key of three fields ``field_x``, ``field_y``, ``field_z``."""
    return Key(name, tuple(default), doc, tuple(_xyz(field, unit, doc)))


def key_series(name: str, default: tuple, field: str, unit: str, doc: str) -> Key:
    """A key of fields ``field_1`` ... ``field_n``, one per entry of ``default``."""
    return Key(name, tuple(default), doc, tuple(_series(field, len(default), unit, doc)))


@dataclass(frozen=True)
class ParamVector:
    """An ordered vector of scalar parameters.

    A vector with ``keys`` is declared by them: its fields are theirs, and its scenario
    table (``table``) is built from them at run time (``runtime.scenario.declared``). Fields
    no key fills are derived: the runtime computes them from other tables (a payload's
    inertia from its shape, the estimates' bounds from their groups' boxes).
    """

    name: str
    doc: str
    fields: tuple[Field, ...]
    table: str | None = None
    keys: tuple[Key, ...] = ()

    def __post_init__(self):
        names = [f.name for f in self.fields]
        keyed = [f.name for k in self.keys for f in k.fields]
        if len(set(names)) != len(names) or not set(keyed) <= set(names):
            raise ValueError(f"vector {self.name!r}: fields repeated, or keys fill no field")
        if len(set(keyed)) != len(keyed):
            raise ValueError(f"vector {self.name!r}: a field filled by two keys")

    @classmethod
    def declared(
        cls, name: str, doc: str, table: str, keys: tuple[Key, ...], derived: tuple = ()
    ) -> ParamVector:
        """The vector of ``keys``' fields, then the ``derived`` ones, with its scenario table."""
        return cls(name, doc, (*(f for k in keys for f in k.fields), *derived), table, keys)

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
        """The layout as written to the manifest (with the declared keys, if any)."""
        out = {
            "doc": self.doc,
            "size": self.size,
            "fields": [{"name": f.name, "unit": f.unit, "doc": f.doc} for f in self.fields],
        }
        if self.keys:
            out["table"] = self.table
            out["keys"] = [k.manifest() for k in self.keys]
        return out


def _series(name: str, n: int, unit: str, doc: str) -> list[Field]:
    return [Field(f"{name}_{k + 1}", unit, f"{doc} ({k + 1})") for k in range(n)]


def _xyz(name: str, unit: str, doc: str) -> list[Field]:
    return [Field(f"{name}_{a}", unit, f"{doc}, {a}") for a in "xyz"]
