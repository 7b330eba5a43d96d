"""Shared fixtures: the compiled library and packed parameter vectors."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.core.library import Library
from runtime.scenario import LoadAwareTable, PayloadTable
from runtime.scenario.params import (
    ControllerGains,
    DesignTruthParams,
    ModelParams,
    ObstacleParams,
    pack,
    pack_agents,
)
from runtime.scenario.plant_params import (
    LimitsParams,
    LoadMeasurementTable,
    PayloadParams,
)


@pytest.fixture(scope="session")
def lib() -> Library:
    return Library()


@pytest.fixture(scope="session")
def vectors(lib: Library) -> dict[str, np.ndarray]:
    """Default (Table I) parameter vectors, packed in manifest order; per-agent as (n, 2)."""
    p = ModelParams()
    f = lib.parameter_fields
    out = {
        name: pack(f(name), getattr(p, name).fields(), name)
        for name in ("uav", "arm", "load", "world")
    }
    out["ctrl"] = pack(f("ctrl"), ControllerGains().fields(), "ctrl")
    out["obstacle"] = pack(f("obstacle"), ObstacleParams().fields(), "obstacle")
    out["truth"] = pack(f("truth"), DesignTruthParams().fields(), "truth")
    out["events"] = np.array([0.2, 40.0])
    out["payload"] = pack(f("payload"), PayloadParams().fields(), "payload")
    out["arm_nominal"] = out["arm"]
    # the swing feedback on, so that the generated functions' comparison exercises it
    la = LoadAwareTable(
        feedback_position_per_s2=0.7, feedback_velocity_per_s=0.4, feedback_swing_rate_per_s=1.3
    )
    out["load_aware"] = pack(
        f("load_aware"), la.fields(p.load, PayloadTable(), LoadMeasurementTable()), "load_aware"
    )
    gains = [ControllerGains(), ControllerGains(gamma_theta=(1e3, 1e3, 1e4))]
    out["agents"] = {
        "uav": pack_agents(f("uav"), [p.uav, p.uav], "uav"),
        "arm": pack_agents(f("arm"), [p.arm, p.arm], "arm"),
        "arm_nominal": pack_agents(f("arm"), [p.arm, p.arm], "arm"),
        "ctrl": pack_agents(f("ctrl"), gains, "ctrl"),
        "truth": pack_agents(f("truth"), [DesignTruthParams(), DesignTruthParams()], "truth"),
        # finite limits far above the loads seen: saturation code runs, never binds
        "limits": pack_agents(
            f("limits"), [LimitsParams(50.0, (5.0,) * 3, (5.0,) * 3)] * 2, "limits"
        ),
    }
    return out


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)
