"""Dotted keys: looking them up, setting them, the ``--set`` grammar, the known tables."""

from __future__ import annotations

import dataclasses
import json
import re
import tomllib
from pathlib import Path

from runtime.core.wind import WindParams
from runtime.scenario.errors import ScenarioError
from runtime.scenario.params import (
    ArmParams,
    ControllerGains,
    DesignTruthParams,
    LoadParams,
    ObstacleParams,
    ProjectionParams,
    UavParams,
    WorldParams,
)
from runtime.scenario.plant_params import (
    LimitsParams,
    LoadMeasurementTable,
    NoiseParams,
)
from runtime.scenario.tables import (
    CriterionParams,
    EventParams,
    GeometricTable,
    InitialParams,
    LoadAwareTable,
    MonitorParams,
    PayloadTable,
    SimulationParams,
)
from runtime.scenario.team import (
    TeamPayloadTable,
)

#: The keys of ``[trajectory]``.
TRAJECTORY_KEYS = ("times_s", "poses", "pace", "profile")

TOP_KEYS = (
    "payload",
    "controller",
    "load_aware",
    "geometric",
    "load_measurement",
    "name",
    "description",
    "plant",
    "simulation",
    "trajectory",
    "load",
    "events",
    "world",
    "obstacle",
    "agents",
    "monitor",
    "criterion",
    "base",
)


_TABLES = {
    "payload": PayloadTable,
    "load_aware": LoadAwareTable,
    "geometric": GeometricTable,
    "load_measurement": LoadMeasurementTable,
    "simulation": SimulationParams,
    "load": LoadParams,
    "events": EventParams,
    "world": WorldParams,
    "obstacle": ObstacleParams,
    "monitor": MonitorParams,
    "criterion": CriterionParams,
}
_AGENT_TABLES = {
    "uav": UavParams,
    "arm": ArmParams,
    "arm_nominal": ArmParams,
    "controller": ControllerGains,
    "initial": InitialParams,
    "truth": DesignTruthParams,
    "wind": WindParams,
    "limits": LimitsParams,
    "noise": NoiseParams,
    "projection": ProjectionParams,
}


_PART = re.compile(r"^([A-Za-z0-9_]+)((?:\[\d+\])*)$")


def lookup(data: dict, dotted: str):
    """The value at ``dotted`` (tables only, an index suffix is ignored) or None."""
    node = data
    for part in dotted.split("[")[0].split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def set_value(data: dict, key: str, value, all_elements: bool = False) -> None:
    """Set ``key`` in parsed scenario data: dotted tables, optional ``[i]`` list indices.

    With ``all_elements`` a list at ``key`` gets ``value`` in every element.
    """
    node = data
    parts = key.strip().split(".")
    for n, part in enumerate(parts):
        m = _PART.match(part)
        if not m or not isinstance(node, dict):
            raise ScenarioError(f"{key}: {part!r} is not a table or a list element")
        name, idx = m.group(1), [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
        last = n == len(parts) - 1
        if last and not idx:
            if all_elements and isinstance(node.get(name), list):
                value = [value] * len(node[name])
            node[name] = value
            return
        node = node.setdefault(name, [] if idx else {})
        for j, i in enumerate(idx):
            if not isinstance(node, list) or i >= len(node):
                raise ScenarioError(f"{key}: index {i} does not exist in the scenario")
            if last and j == len(idx) - 1:
                node[i] = value
                return
            node = node[i]


def effective_value(data: dict, dotted: str):
    """The value ``dotted`` takes in parsed scenario ``data``.

    Set there, else inherited from ``agents.common``, else the dataclass default; None for
    an unknown key.
    """
    parts = dotted.split(".")
    value = lookup(data, dotted)
    if value is None and parts[0] == "agents" and len(parts) > 1 and parts[1] != "common":
        value = lookup(data, ".".join(["agents", "common", *parts[2:]]))
    if value is not None:
        return value
    cls = None
    if len(parts) == 2:
        cls = _TABLES.get(parts[0])
        if parts[0] == "payload" and data.get("plant") == "team":
            cls = TeamPayloadTable
    elif len(parts) == 4 and parts[0] == "agents":
        cls = _AGENT_TABLES.get(parts[2])
    if cls is None or parts[-1] not in {f.name for f in dataclasses.fields(cls)}:
        return None
    default = getattr(cls(), parts[-1])
    return list(default) if isinstance(default, tuple) else default


def flatten_keys(table: dict, prefix: str = "", leaf=None) -> dict:
    """``{"a": {"b": 1}}`` and ``{"a.b": 1}`` alike as ``{"a.b": 1}`` (TOML's dotted keys).

    ``leaf(table) -> bool``: a nested table it accepts is a value, not more keys.
    """
    out = {}
    for key, value in table.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict) and not (leaf is not None and leaf(value)):
            out.update(flatten_keys(value, f"{dotted}.", leaf))
        else:
            out[dotted] = value
    return out


def read_toml(path: Path, what: str = "file", error: type = ScenarioError) -> dict:
    """A TOML file's data; ``error`` (one line naming the file) when missing or malformed."""
    try:
        return tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: malformed TOML: {exc}") from None


def read_study_file(path: Path, what: str, keys, required, error: type) -> dict:
    """A study's TOML file (campaign, search, tuning), its top-level keys checked.

    Every key among ``keys``, the ``required`` ones there; else ``error`` naming the file
    and the key.
    """
    data = read_toml(path, what, error)
    for key in data:
        if key not in keys:
            raise error(f"{path}: {key}: unknown key (expected one of {', '.join(keys)})")
    for key in required:
        if key not in data:
            raise error(f"{path}: {key}: missing required key")
    return data


def overrides_from_file(path: Path) -> list[str]:
    """A partial scenario file (a set of gains, say) as ``--set`` overrides, one per value."""
    data = read_toml(Path(path))
    return [f"{k}={json.dumps(v)}" for k, v in flatten_keys(data).items()]


def is_key(data: dict, dotted: str) -> bool:
    """Whether ``dotted`` names a value of the scenario.

    Set in ``data``, or a table's field (one whose default is None, unset, included).
    """
    if effective_value(data, dotted) is not None:
        return True
    parts = dotted.split(".")
    if len(parts) == 1:  # a top-level value (controller, plant, ...), not a table
        return parts[0] in TOP_KEYS and parts[0] not in _TABLES and parts[0] != "agents"
    if parts[0] == "trajectory":
        return len(parts) == 2 and parts[1] in TRAJECTORY_KEYS
    cls = None
    if len(parts) == 2:
        cls = _TABLES.get(parts[0])
    elif len(parts) == 4 and parts[0] == "agents":
        cls = _AGENT_TABLES.get(parts[2])
    return cls is not None and parts[-1] in {f.name for f in dataclasses.fields(cls)}


_BARE_WORD = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")
_NUMBER_WITH_UNIT = re.compile(r"^([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*[A-Za-z%°µ/].*$")


def parse_override(assignment: str) -> tuple[str, object]:
    """``KEY=VALUE`` -> ``(key, value)``: VALUE in TOML syntax, or a bare word as a string."""
    if "=" not in assignment:
        raise ScenarioError(
            f"--set {assignment}: expected KEY=VALUE, e.g. simulation.duration_s=10"
        )
    key, _, text = assignment.partition("=")
    key, text = key.strip(), text.strip()
    if not key:
        raise ScenarioError(f"--set {assignment}: the key before '=' is empty")
    try:
        return key, tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if _BARE_WORD.match(text) and text not in ("true", "false", "inf", "nan"):
            return key, text  # plant=design: a plain string, as a shell user types it
        unit = _NUMBER_WITH_UNIT.match(text)
        if unit:
            raise ScenarioError(
                f"--set {assignment}: {text!r} is a number with a unit; units are in the "
                f"key's name (e.g. _s, _m, _kg): write {key}={unit.group(1)}"
            ) from None
        raise ScenarioError(
            f"--set {assignment}: {text!r} is neither a TOML value nor a plain word"
        ) from None


def apply_override(data: dict, assignment: str, file: Path) -> None:
    """Apply ``dotted.key=value`` (``parse_override``) to the parsed scenario ``data``."""
    key, value = parse_override(assignment)
    try:
        set_value(data, key, value)
    except ScenarioError as exc:
        raise ScenarioError(f"--set {assignment}: {exc}") from None


def _generic_key(key: str) -> str:
    """``agents.2.uav.mass_kg`` -> ``agents.common.uav.mass_kg`` (to match either spelling)."""
    return re.sub(r"^agents\.\d+\.", "agents.common.", key)


def _blame_override(exc: ScenarioError, path: Path, overrides: list[str]) -> ScenarioError:
    """``exc`` reworded to name the ``--set`` whose key it is about, if one is."""
    msg, prefix = str(exc), f"{path}: "
    if not msg.startswith(prefix):
        return exc
    rest = msg[len(prefix) :]
    key = _generic_key(rest.split(":", 1)[0])
    for assignment in reversed(overrides):
        k = _generic_key(assignment.partition("=")[0].strip())
        if key == k or key.startswith((k + ".", k + "[")):
            return ScenarioError(f"--set {assignment}: {rest}")
    return exc
