"""``examples/mujoco_cosim.py``: the packaged controllers flying a MuJoCo model of the scenario.

MuJoCo integrates the bodies (semi-implicit Euler, 1 ms, the cables' dampers as the
project's), the package runs
at 500 Hz from MuJoCo's sensors (and, for the load-aware one, the cables' directions read
from MuJoCo's sites): nothing of the project's integrator or closed-loop code is in that
loop. Each is compared with the project's own run of the same scenario: with its
zero-order hold at the package's rate, and continuous (RK4, the controller at every stage).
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


def _held(path, overrides, sc, lib):
    """The scenario with the project's zero-order hold at the example's controller rate,
    recorded at the continuous run's times."""
    dt = 1.0 / (mujoco_cosim.DEFAULT_RATE_HZ * lib.manifest["zoh_substeps"])
    every = round(sc.simulation.record_every * sc.simulation.dt_s / dt)
    held = ['simulation.controller="zoh"', f"simulation.dt_s={dt!r}",
            f"simulation.record_every={every}"]  # fmt: skip
    return load_scenario(path, [*overrides, *held])


@pytest.fixture(scope="module", params=list(CASES))
def flights(lib, request):
    path, overrides = CASES[request.param]
    sc = load_scenario(path, overrides)
    res, _ = run_scenario(sc, lib, 5.0)
    held, _ = run_scenario(_held(path, overrides, sc, lib), lib, 5.0)
    return mujoco_cosim.fly(sc, 5.0), res, held


def test_cosim_tracks_the_load_for_5_s(flights):
    """Load within 4 cm of its desired position over the first 5 s (measured: paper 3.43 cm
    max, 1.70 cm RMS; load-aware 0.44 and 0.19 cm; the project's own runs 3.40, 0.44 cm)."""
    flight, _, _ = flights
    assert flight.t[-1] == pytest.approx(5.0)
    assert np.all(np.isfinite(flight.load))
    assert flight.load_error.max() < 0.04
    assert np.sqrt(np.mean(flight.load_error**2)) < 0.02


def _apart(a, b, what: str) -> float:
    return float(np.max(np.linalg.norm(a.signals[what] - b.signals[what], axis=-1)))


def test_cosim_flies_as_the_project_flies(flights):
    """MuJoCo + package against the project's run with the same hold (the package at
    500 Hz, the project's zero-order hold at that rate, RK4 at a fifth of it): load and
    end-effectors within 0.1 mm over 5 s (measured at most: paper 0.032 mm (load), 0.041 mm
    (end-effectors); load-aware 0.009 and 0.012 mm; tuned load-aware 0.031 and 0.035 mm).

    Against the continuous run (RK4, the controller at every stage) MuJoCo differs by what
    the hold changes, within 0.1 mm of the project's own held run's difference (measured:
    paper 0.26 against 0.27 mm; load-aware 0.046 against 0.048 mm; the tuned load-aware
    one, its gains the most sensitive to the hold, 1.12 against 1.10 mm).
    """
    flight, res, held = flights
    idx = np.searchsorted(flight.t, res.t)
    np.testing.assert_allclose(flight.t[idx], res.t, atol=1e-12)
    np.testing.assert_allclose(held.t, res.t, atol=1e-12)
    mj = {"load_pos": flight.load[idx], "ee_pos": flight.ee[idx]}
    for what in ("load_pos", "ee_pos"):
        to_held = np.linalg.norm(mj[what] - held.signals[what], axis=-1)
        to_continuous = np.linalg.norm(mj[what] - res.signals[what], axis=-1)
        assert to_held.max() < 1e-4, what
        assert to_continuous.max() < _apart(held, res, what) + 1e-4, what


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
