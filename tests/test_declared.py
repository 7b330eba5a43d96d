"""Parameters declared once (``codegen/params.py``: ``Key``) and everything that follows.

The runtime's tables of the declared vectors are built from the manifest alone; a key added
to a declaration, and nowhere else, reaches the scenario files, the manifest, the package
headers and the docs' table.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

from runtime.scenario import ScenarioError, load_scenario
from runtime.scenario.declared import declarations, keyed_fields, keys_table
from runtime.scenario.params import (
    ArmParams,
    ControllerGains,
    DesignTruthParams,
    LoadParams,
    ObstacleParams,
    UavParams,
    WorldParams,
)
from runtime.scenario.plant_params import LimitsParams, LoadMeasurementTable
from runtime.scenario.tables import EventParams, GeometricTable, LoadAwareTable, PayloadTable

ROOT = Path(__file__).resolve().parent.parent
#: Each declared vector's table, and how the table fills the whole vector (derived fields
#: included: the estimates' bounds of ``ctrl``, the payload model of ``load_aware``).
TABLES = {
    "uav": (UavParams, lambda t: t.fields()),
    "arm": (ArmParams, lambda t: t.fields()),
    "load": (LoadParams, lambda t: t.fields()),
    "world": (WorldParams, lambda t: t.fields()),
    "ctrl": (ControllerGains, lambda t: t.fields()),
    "obstacle": (ObstacleParams, lambda t: t.fields()),
    "truth": (DesignTruthParams, lambda t: t.fields()),
    "limits": (LimitsParams, lambda t: t.fields()),
    "geometric": (GeometricTable, lambda t: t.fields()),
    "events": (EventParams, lambda t: t.fields()),
    "load_aware": (
        LoadAwareTable,
        lambda t: t.fields(LoadParams(), PayloadTable(), LoadMeasurementTable()),
    ),
}


def _flat(v) -> list:
    return [e for x in v for e in _flat(x)] if isinstance(v, list | tuple) else [v]


def test_every_declared_vector_has_its_table_and_the_tables_fill_the_vectors():
    """Each table fills exactly its vector's fields; its keys fill theirs, in the manifest's
    order, from the declared defaults (a flag as 1 or 0, a choice by its value); a table
    attribute per key, first, typed by the key's shape."""
    manifest = json.loads((ROOT / "generated" / "manifest.json").read_text())
    assert set(declarations()) == set(TABLES)
    for name, (cls, whole) in TABLES.items():
        vector = manifest["parameter_vectors"][name]
        names = [f["name"] for f in vector["fields"]]
        assert sorted(whole(cls())) == sorted(names), name
        values = keyed_fields(cls())
        assert list(values) == [f for e in vector["keys"] for f in e["fields"]], name
        assert set(values) <= set(names)
        for entry in vector["keys"]:
            got = _flat(getattr(cls(), entry["key"]))
            wanted = [
                v if isinstance(v, bool) or "choices" in entry else float(v)  # "inf" too
                for v in _flat(entry["default"])
            ]
            assert got == wanted, (name, entry["key"])
            if "choices" in entry:
                got = [entry["choices"][v] for v in got]
            assert [values[f] for f in entry["fields"]] == [float(v) for v in got]
        keys = [e["key"] for e in vector["keys"]]
        assert [f.name for f in dataclasses.fields(cls)][: len(keys)] == keys


def test_flags_and_choices_of_declared_keys():
    """A flag's field is 1 or 0; a choice's field its value, and an unknown name refused."""
    sc = load_scenario(
        ROOT / "scenarios" / "paper.toml",
        ['obstacle.shape="point"', "agents.1.controller.joint_reaction=true"],
    )
    assert sc.obstacle.fields()["vertical_weight"] == 1.0
    assert ObstacleParams().fields()["vertical_weight"] == 0.0
    assert sc.agents[0].controller.fields()["joint_reaction"] == 1.0
    assert sc.agents[1].controller.fields()["joint_reaction"] == 0.0
    try:
        load_scenario(ROOT / "scenarios" / "paper.toml", ['obstacle.shape="cube"'])
    except ScenarioError as e:
        assert "obstacle.shape: expected 'pole' or 'point', got 'cube'" in str(e)
    else:
        raise AssertionError("an unknown obstacle shape was accepted")


def test_declared_values_reach_the_packed_vectors():
    """A scenario's values of declared keys land in the vectors the C reads, by field."""
    sc = load_scenario(
        ROOT / "scenarios" / "paper.toml",
        [
            "world.gravity_m_s2=9.79",
            "agents.2.uav.inertia_kg_m2=[0.004, 0.005, 0.006]",
            "agents.1.limits.thrust_max_n=30.5",
            "load.cable_length_m=[0.45, 0.55]",
        ],
    )
    manifest = json.loads((ROOT / "generated" / "manifest.json").read_text())
    vectors = manifest["parameter_vectors"]
    p = sc.param_arrays(lambda v: [f["name"] for f in vectors[v]["fields"]])

    def at(vector, field):
        return [f["name"] for f in vectors[vector]["fields"]].index(field)

    assert p["world"][at("world", "gravity")] == 9.79
    assert p["uav"][at("uav", "inertia_y"), 1] == 0.005
    assert p["uav"][at("uav", "inertia_y"), 0] == 3.2e-3  # agent 1 keeps the default
    assert p["limits"][at("limits", "thrust_max"), 0] == 30.5
    assert math.isinf(p["limits"][at("limits", "thrust_max"), 1])
    assert list(p["load"][[at("load", "cable_length_1"), at("load", "cable_length_2")]]) == [
        0.45,
        0.55,
    ]


def test_the_docs_table_of_declared_keys_is_current():
    from runtime.io.export import TABLE_END, TABLE_START

    doc = (ROOT / "docs" / "scenarios.md").read_text()
    table = doc.split(TABLE_START, 1)[1].split(TABLE_END, 1)[0].strip()
    assert table == keys_table()
    assert "| `[world]` | `gravity_m_s2` | 9.81 | m/s^2 |" in table


NEW_KEY = 'key("air_density_kg_m3", 1.225, "air_density", "kg/m^3", "density of the air"),'
#: and a per-agent one, in the controller's vector, before its derived fields
NEW_AGENT_KEY = 'key("yaw_damping_s", 0.2, "yaw_damping", "s", "yaw damping time"),'


def test_a_key_declared_in_one_place_reaches_scenarios_manifest_headers_and_docs(tmp_path):
    """In a copy of the sources, one line added to ``WORLD``'s declaration; then
    ``python -m codegen`` and nothing else. The new key is in the manifest with its default,
    in both packages' headers, in the docs' table, and a scenario may set it: its value
    lands in the world vector (and a misspelt key is still refused)."""
    copy = tmp_path / "repo"
    for name in ("symbolic", "codegen", "runtime", "scenarios", "docs"):
        shutil.copytree(ROOT / name, copy / name, ignore=shutil.ignore_patterns("__pycache__"))
    params = copy / "codegen" / "params.py"
    text = params.read_text()
    anchor = '(key("gravity_m_s2", 9.81, "gravity", "m/s^2", "gravitational acceleration g"),)'
    assert text.count(anchor) == 1
    added = anchor.replace('g"),)', f'g"), {NEW_KEY})')
    text = text.replace(anchor, added)
    agent_anchor = "    ),\n    # the projection's fields"
    assert text.count(agent_anchor) == 1
    params.write_text(text.replace(agent_anchor, f"        {NEW_AGENT_KEY}\n{agent_anchor}"))
    env = {"PYTHONPATH": str(copy), "PATH": "/usr/bin:/bin"}
    gen = subprocess.run(
        [sys.executable, "-m", "codegen", "--out", str(copy / "generated")],
        cwd=copy, env=env, capture_output=True, text=True,
    )  # fmt: skip
    assert gen.returncode == 0, gen.stderr
    check = f"""
import json, sys
from pathlib import Path
root = Path({str(copy)!r})
m = json.loads((root / "generated" / "manifest.json").read_text())
world = m["parameter_vectors"]["world"]
assert [f["name"] for f in world["fields"]] == ["gravity", "air_density"], world
assert world["keys"][1]["key"] == "air_density_kg_m3" and world["keys"][1]["default"] == 1.225
ctrl = [f["name"] for f in m["parameter_vectors"]["ctrl"]["fields"]]
at = ctrl.index("yaw_damping")
assert ctrl[at - 1] == "dead_zone_arm" and ctrl[at + 1] == "projection", ctrl
for kind in ("paper", "load_aware"):
    header = (root / "generated" / "package" / kind / f"acm_{{kind}}.h").read_text()
    assert f"ACM_{{kind.upper()}}_WORLD_AIR_DENSITY 1" in header, kind
    assert f"ACM_{{kind.upper()}}_CTRL_YAW_DAMPING {{at}} " in header, kind
from runtime.scenario.declared import keys_table
assert "| `[world]` | `air_density_kg_m3` | 1.225 | kg/m^3 | density of the air |" in keys_table()
assert "| `[agents.N.controller]` | `yaw_damping_s` | 0.2 | s | yaw damping time |" in keys_table()
from runtime.scenario import ScenarioError, load_scenario
# the copy has its C but no compiled library, which the start state's check needs
sc = load_scenario(
    root / "scenarios" / "paper.toml",
    ["world.air_density_kg_m3=1.1", "agents.2.controller.yaw_damping_s=0.3"],
    check_start=False,
)
assert sc.world.air_density_kg_m3 == 1.1 and sc.world.fields()["air_density"] == 1.1
fields = lambda v: [f["name"] for f in m["parameter_vectors"][v]["fields"]]
p = sc.param_arrays(fields)
assert list(p["world"]) == [9.81, 1.1]
assert list(p["ctrl"][at]) == [0.2, 0.3], p["ctrl"][at]
try:
    load_scenario(root / "scenarios" / "paper.toml", ["world.air_densty_kg_m3=1.1"], None, False)
except ScenarioError as e:
    assert "air_density_kg_m3" in str(e), e  # the close match is suggested
else:
    sys.exit("a misspelt key was accepted")
print("ok")
"""
    run = subprocess.run(
        [sys.executable, "-c", check], cwd=copy, env=env, capture_output=True, text=True
    )
    assert run.returncode == 0 and run.stdout.strip() == "ok", run.stderr + run.stdout
