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

    ``key``: the TOML name, its unit in the name; ``default``: a number, or a tuple of
    numbers for a key of several fields; ``fields``: the vector's fields it fills, in order
    (one per entry of a tuple). The runtime's table, the manifest, the package headers and
    the docs' table of declared keys all follow from it.
    """

    key: str
    default: float | tuple[float, ...]
    doc: str
    fields: tuple[Field, ...]

    def manifest(self) -> dict:
        """The key as written to the manifest (a non-finite default as a string)."""

        def number(v: float):
            return v if math.isfinite(v) else str(v)

        multi = isinstance(self.default, tuple)
        default = [number(v) for v in self.default] if multi else number(self.default)
        return {
            "key": self.key,
            "default": default,
            "unit": self.fields[0].unit,
            "doc": self.doc,
            "fields": [f.name for f in self.fields],
        }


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

    A vector with ``keys`` is declared by them: its fields are theirs, in order, and its
    scenario table (``table``) is built from them at run time (``runtime.scenario.declared``).
    """

    name: str
    doc: str
    fields: tuple[Field, ...]
    table: str | None = None
    keys: tuple[Key, ...] = ()

    @classmethod
    def declared(cls, name: str, doc: str, table: str, keys: tuple[Key, ...]) -> ParamVector:
        """The vector of ``keys``' fields, with its scenario table."""
        return cls(name, doc, tuple(f for k in keys for f in k.fields), table, keys)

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
