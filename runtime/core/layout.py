"""The vectors' blocks by name, from the manifest's ``layouts`` (``symbolic/layout.py``).

A state, a record or a load reference is sliced by block name: ``block("payload_state",
"quaternion")``, never by a position written here. The layouts are the same in every
library (a team's too), so they are read once from the main manifest; reading the file
needs no compiled library.
"""

from __future__ import annotations

import functools
import json

from runtime.core.library import GENERATED


@functools.cache
def _layouts() -> dict:
    return json.loads((GENERATED / "manifest.json").read_text())["layouts"]


def block(layout: str, name: str, level: int = 0) -> slice:
    """The entries of block ``name`` of ``layout``.

    ``level``: in a vector stacking the layout and its derivatives (the load reference),
    that derivative's copy.
    """
    entry = _layouts()[layout]
    start, stop = entry["blocks"][name]["range"]
    offset = level * entry["size"]
    return slice(offset + start, offset + stop)


def index(layout: str, name: str, k: int = 0) -> int:
    """The position of entry ``k`` of block ``name``."""
    s = block(layout, name)
    if not 0 <= k < s.stop - s.start:
        raise IndexError(f"{layout}.{name} has no entry {k}")
    return s.start + k


def size(layout: str) -> int:
    """The length of a vector of ``layout``."""
    return _layouts()[layout]["size"]
