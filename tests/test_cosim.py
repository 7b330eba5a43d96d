"""``examples/mujoco_cosim.py``: the packaged controllers flying a MuJoCo model of the scenario.

MuJoCo integrates the bodies (semi-implicit Euler, 1 ms, the cables' dampers as the
project's), the package runs
at 500 Hz from MuJoCo's sensors (and, for the load-aware one, the cables' directions read
from MuJoCo's sites): nothing of the project's integrator or closed-loop code is in that
loop. Each is compared with the project's own run of the same scenario (RK4, the continuous
controller from the library).
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

from runtime.analysis.flight import run_scenario
from runtime.core.library import ROOT
from runtime.scenario import load_scenario

mujoco = pytest.importorskip("mujoco")
sys.path.insert(0, str(ROOT / "examples"))
import mujoco_cosim  # noqa: E402

#: The paper's controller on the swinging plant; the tuned load-aware one (swing feedback
#: from the cables, read exactly and at once, as the example reads them).
BEST = ROOT / "scenarios" / "load_aware" / "best.toml"
TUNED = ROOT / "scenarios" / "load_aware" / "tuned.toml"
CASES = {"paper": (mujoco_cosim.DEFAULT, []), "load_aware": (BEST, []),
         "load_aware_tuned": (TUNED, [])}  # fmt: skip


@pytest.fixture(scope="module", params=list(CASES))
def flights(lib, request):
    path, overrides = CASES[request.param]
    sc = load_scenario(path, overrides)
    res, _ = run_scenario(sc, lib, 5.0)
    return mujoco_cosim.fly(sc, 5.0), res


def test_cosim_tracks_the_load_for_5_s(flights):
    """Load within 4 cm of its desired position over the first 5 s (measured: paper 3.43 cm
    max, 1.70 cm RMS; load-aware 0.44 and 0.19 cm; the project's own runs 3.40, 0.44 cm)."""
    flight, _ = flights
    assert flight.t[-1] == pytest.approx(5.0)
    assert np.all(np.isfinite(flight.load))
    assert flight.load_error.max() < 0.04
    assert np.sqrt(np.mean(flight.load_error**2)) < 0.02


def test_cosim_flies_as_the_project_flies(flights):
    """MuJoCo + package against the runtime's run: load and end-effectors within 1 mm.

    Measured at most over 5 s: paper 0.26 mm (load), 0.15 mm (end-effectors); load-aware
    0.046 and 0.051 mm (the same with MuJoCo's cables undamped: the damping's share is
    below 0.1 µm). The hold is most of it, the rest the integrator.
    """
    flight, res = flights
    idx = np.searchsorted(flight.t, res.t)
    np.testing.assert_allclose(flight.t[idx], res.t, atol=1e-12)
    load = np.linalg.norm(flight.load[idx] - res.signals["load_pos"], axis=1)
    ee = np.linalg.norm(flight.ee[idx] - res.signals["ee_pos"], axis=2)
    assert load.max() < 1e-3
    assert ee.max() < 1e-3


def test_sensors_after_mj_step_are_one_step_old():
    """The trap the example avoids: after ``mj_step`` the sensors lag ``qpos`` by a step;
    after ``mj_step1`` they are the current state's."""
    sc = load_scenario(mujoco_cosim.DEFAULT)
    model = mujoco.MjModel.from_xml_string(mujoco_cosim.mjcf(sc, 1e-3, "Euler", sensors=True))
    data = mujoco.MjData(model)
    data.qpos[2] = 1.0
    mujoco.mj_forward(model, data)
    adr = model.sensor("pos1").adr[0]
    for _ in range(20):  # the vehicle falls: its height changes every step
        mujoco.mj_step(model, data)
    z_qpos, z_sensor = data.qpos[2], data.sensordata[adr + 2]
    assert abs(z_sensor - z_qpos) > 1e-6  # stale
    mujoco.mj_step1(model, data)
    assert data.sensordata[adr + 2] == data.qpos[2]


def test_cosim_applies_the_load_mass_step_as_the_project_does(lib):
    """The scenario's load-mass step, moved to 1 s: MuJoCo's bar gains the mass and inertia
    at the step as the project's plant does, and the two runs stay within 0.2 mm over
    2.5 s (measured 0.054 mm), where the step itself moves the load by 11 mm (the same
    project run without it)."""
    sc = load_scenario(BEST, ["events.load_mass_step_time_s=1.0"])
    flight = mujoco_cosim.fly(sc, 2.5)
    res, _ = run_scenario(sc, lib, 2.5)
    still, _ = run_scenario(load_scenario(BEST, ["events.load_mass_step_time_s=100.0"]), lib, 2.5)
    idx = np.searchsorted(flight.t, res.t)
    apart = np.linalg.norm(flight.load[idx] - res.signals["load_pos"], axis=1)
    moved = np.linalg.norm(still.signals["load_pos"] - res.signals["load_pos"], axis=1)
    assert moved.max() > 5e-3
    assert apart.max() < 2e-4
