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
    d = entry["default"]
    # float() reads the non-finite defaults, written as strings ("inf")
    return tuple(float(v) for v in d) if isinstance(d, list) else float(d)


def _fields(self) -> dict[str, float]:
    """Values by manifest field name of this table's vector."""
    out = {}
    for entry in declarations()[self._vector]["keys"]:
        value = getattr(self, entry["key"])
        if isinstance(value, tuple):
            out.update({f: float(v) for f, v in zip(entry["fields"], value, strict=True)})
        else:
            out[entry["fields"][0]] = float(value)
    return out


def declared_table(vector: str, class_name: str, module: str) -> type:
    """The dataclass of the declared vector ``vector``'s scenario table.

    One attribute per key, typed ``float`` or ``tuple[float, ...]`` of the key's fields'
    count, with the declared default; ``fields()`` as the hand-written tables have it.
    ``module``: where the class is bound (so that it pickles, for campaign workers).
    """
    decl = declarations()[vector]
    specs = []
    for entry in decl["keys"]:
        default = _default(entry)
        if isinstance(default, tuple):
            hint = tuple[(float,) * len(default)]
            specs.append((entry["key"], hint, dataclasses.field(default=default)))
        else:
            specs.append((entry["key"], float, dataclasses.field(default=default)))
    keys = "; ".join(f"``{e['key']}`` [{e['unit']}]: {e['doc']}" for e in decl["keys"])
    cls = dataclasses.make_dataclass(
        class_name, specs, namespace={"fields": _fields, "_vector": vector}
    )
    cls.__module__ = module
    cls.__doc__ = f"{decl['doc']} Declared keys (codegen/params.py): {keys}."
    return cls


def keys_table() -> str:
    """The Markdown table of every declared key: its table, default, unit and meaning."""
    rows = ["| table | key | default | unit | meaning |", "| --- | --- | --- | --- | --- |"]
    for decl in declarations().values():
        for entry in decl["keys"]:
            default = _default(entry)
            shown = (
                "[" + ", ".join(_shown(v) for v in default) + "]"
                if isinstance(default, tuple)
                else _shown(default)
            )
            rows.append(
                f"| `[{decl['table']}]` | `{entry['key']}` | {shown} | {entry['unit']} "
                f"| {entry['doc']} |"
            )
    return "\n".join(rows)


def _shown(v: float) -> str:
    return "inf" if math.isinf(v) else f"{v:g}"
