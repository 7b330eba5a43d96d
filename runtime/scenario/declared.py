"""The scenario tables of the parameter vectors declared by their keys (``codegen/params.py``).

A vector declared with ``Key``s lists, in the manifest, each key's name (its unit in the
name), default, unit, meaning and the fields it fills. Its table here is built from that
declaration alone: a typed dataclass with one attribute per key, its default, and
``fields()`` giving the vector's values by field name. A key added to the declaration
reaches the scenario files (``[world] air_density_kg_m3 = ...``), the manifest, the package
headers and the docs' table of declared keys without another edit.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math

from runtime.core.library import GENERATED


@functools.cache
def declarations() -> dict[str, dict]:
    """Each declared vector's manifest entry (``table``, ``keys``), by vector name."""
    vectors = json.loads((GENERATED / "manifest.json").read_text())["parameter_vectors"]
    return {name: v for name, v in vectors.items() if "keys" in v}


def _default(entry: dict):
    return _value(entry["default"], "choices" in entry)


def _value(d, named: bool):
    """A manifest default as the table's value: a tuple for a list, a flag, a name, a float."""
    if isinstance(d, list):
        return tuple(_value(v, named) for v in d)
    if isinstance(d, bool) or named:
        return d
    return float(d)  # float() reads the non-finite defaults, written as strings ("inf")


def _hint(default):
    if isinstance(default, tuple):
        return tuple[tuple(_hint(v) for v in default)]
    return type(default)


def _flat(value) -> list:
    return [e for v in value for e in _flat(v)] if isinstance(value, tuple) else [value]


def _fields(self) -> dict[str, float]:
    """Values by manifest field name of the fields this table's keys fill."""
    out = {}
    for entry in declarations()[self._vector]["keys"]:
        values = _flat(getattr(self, entry["key"]))
        if "choices" in entry:
            values = [entry["choices"][v] for v in values]
        out.update({f: float(v) for f, v in zip(entry["fields"], values, strict=True)})
    return out


def keyed_fields(table) -> dict[str, float]:
    """The values of the fields ``table``'s declared keys fill, by field name."""
    return _fields(table)


def declared_table(vector: str, class_name: str, module: str) -> type:
    """The dataclass of the declared vector ``vector``'s scenario table.

    One attribute per key, typed by its default (``float``, ``bool``, ``str``, or a tuple
    of these of the default's shape), with the declared default; ``fields()`` gives the
    values of the fields the keys fill, by field name (a table whose vector has derived
    fields subclasses this one and adds them). ``_choices``: the names a key of choices
    accepts (``convert.build`` checks them). ``module``: where the class is bound (so that
    it pickles, for campaign workers).
    """
    decl = declarations()[vector]
    specs = [
        (e["key"], _hint(_default(e)), dataclasses.field(default=_default(e))) for e in decl["keys"]
    ]
    keys = "; ".join(f"``{e['key']}`` [{e['unit']}]: {e['doc']}" for e in decl["keys"])
    choices = {e["key"]: tuple(e["choices"]) for e in decl["keys"] if "choices" in e}
    cls = dataclasses.make_dataclass(
        class_name,
        specs,
        namespace={"fields": _fields, "_vector": vector, "_choices": choices},
    )
    cls.__module__ = module
    cls.__doc__ = f"{decl['doc']} Declared keys (codegen/params.py): {keys}."
    return cls


def keys_table() -> str:
    """The Markdown table of every declared key: its table, default, unit and meaning."""
    rows = ["| table | key | default | unit | meaning |", "| --- | --- | --- | --- | --- |"]
    for decl in declarations().values():
        for entry in decl["keys"]:
            shown = _shown(_default(entry))
            if "choices" in entry:
                shown += " (" + ", ".join(f'"{c}"' for c in entry["choices"]) + ")"
            rows.append(
                f"| `[{decl['table']}]` | `{entry['key']}` | {shown} | {entry['unit']} "
                f"| {entry['doc']} |"
            )
    return "\n".join(rows)


def _shown(v) -> str:
    if isinstance(v, tuple):
        return "[" + ", ".join(_shown(e) for e in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    return "inf" if math.isinf(v) else f"{v:g}"
