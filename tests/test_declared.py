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

from runtime.scenario import load_scenario
from runtime.scenario.declared import declarations, keys_table
from runtime.scenario.params import DesignTruthParams, LoadParams, UavParams, WorldParams
from runtime.scenario.plant_params import LimitsParams
from runtime.scenario.tables import EventParams, GeometricTable

ROOT = Path(__file__).resolve().parent.parent
TABLES = {
    "uav": UavParams,
    "load": LoadParams,
    "world": WorldParams,
    "truth": DesignTruthParams,
    "limits": LimitsParams,
    "geometric": GeometricTable,
    "events": EventParams,
}


def test_every_declared_vector_has_its_table_and_the_tables_fill_the_vectors():
    """Each table's ``fields()`` gives exactly the vector's fields, in the manifest's order,
    from the declared defaults; a table attribute per key, typed by the key's shape."""
    manifest = json.loads((ROOT / "generated" / "manifest.json").read_text())
    assert set(declarations()) == set(TABLES)
    for name, cls in TABLES.items():
        vector = manifest["parameter_vectors"][name]
        values = cls().fields()
        assert list(values) == [f["name"] for f in vector["fields"]], name
        for entry in vector["keys"]:
            default = getattr(cls(), entry["key"])
            wanted = entry["default"] if isinstance(entry["default"], list) else [entry["default"]]
            got = list(default) if isinstance(default, tuple) else [default]
            assert [float(v) for v in wanted] == got, (name, entry["key"])
            assert [values[f] for f in entry["fields"]] == got
        assert [f.name for f in dataclasses.fields(cls)] == [e["key"] for e in vector["keys"]]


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
    params.write_text(text.replace(anchor, added))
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
for kind in ("paper", "load_aware"):
    header = (root / "generated" / "package" / kind / f"acm_{{kind}}.h").read_text()
    assert f"ACM_{{kind.upper()}}_WORLD_AIR_DENSITY 1" in header, kind
from runtime.scenario.declared import keys_table
assert "| `[world]` | `air_density_kg_m3` | 1.225 | kg/m^3 | density of the air |" in keys_table()
from runtime.scenario import ScenarioError, load_scenario
sc = load_scenario(root / "scenarios" / "paper.toml", ["world.air_density_kg_m3=1.1"])
assert sc.world.air_density_kg_m3 == 1.1 and sc.world.fields()["air_density"] == 1.1
fields = lambda v: [f["name"] for f in m["parameter_vectors"][v]["fields"]]
assert list(sc.param_arrays(fields)["world"]) == [9.81, 1.1]
try:
    load_scenario(root / "scenarios" / "paper.toml", ["world.air_densty_kg_m3=1.1"])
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
