"""Scenario files (TOML) -> typed parameters, parameter arrays and the initial state.

Every table maps onto a dataclass of ``runtime.scenario.params``; unknown keys, wrong types,
non-finite numbers and non-positive physical quantities are reported as one line naming
the file and the key path (``ScenarioError``). The stages, each a module:

* ``errors``: ``ScenarioError``;
* ``tables``: the tables as dataclasses and the checked ``Scenario`` (its parameter arrays);
* ``convert``: TOML values to typed fields, number checks;
* ``keys``: dotted keys, ``--set`` overrides, the known tables;
* ``read``: reading a file, merging its bases, building the scenario (``load_scenario``);
* ``checks``: the cross-checks and the plausibility warnings.
"""

from runtime.scenario.checks import BAR_TABLES, check_consistency, check_plausible
from runtime.scenario.convert import CONTROLLERS, MONITORED, REFERENCE_CONTROLLERS, ZOH_KINDS, build
from runtime.scenario.errors import ScenarioError
from runtime.scenario.keys import (
    TOP_KEYS,
    TRAJECTORY_KEYS,
    apply_override,
    effective_value,
    flatten_keys,
    is_key,
    lookup,
    overrides_from_file,
    parse_override,
    read_study_file,
    read_toml,
    set_value,
)
from runtime.scenario.read import (
    DEFAULT_SCENARIO,
    load_scenario,
    read_scenario_data,
    scenario_from_data,
)
from runtime.scenario.tables import (
    PLANTS,
    AgentConfig,
    CriterionParams,
    EventParams,
    GeometricTable,
    InitialParams,
    LoadAwareTable,
    MonitorParams,
    PayloadTable,
    Scenario,
    SimulationParams,
)

__all__ = [
    "DEFAULT_SCENARIO",
    "AgentConfig",
    "BAR_TABLES",
    "CONTROLLERS",
    "CriterionParams",
    "EventParams",
    "GeometricTable",
    "InitialParams",
    "LoadAwareTable",
    "MONITORED",
    "MonitorParams",
    "PLANTS",
    "PayloadTable",
    "REFERENCE_CONTROLLERS",
    "Scenario",
    "ScenarioError",
    "SimulationParams",
    "TOP_KEYS",
    "TRAJECTORY_KEYS",
    "ZOH_KINDS",
    "apply_override",
    "build",
    "check_consistency",
    "check_plausible",
    "effective_value",
    "flatten_keys",
    "is_key",
    "load_scenario",
    "lookup",
    "overrides_from_file",
    "read_study_file",
    "read_toml",
    "parse_override",
    "read_scenario_data",
    "scenario_from_data",
    "set_value",
]
