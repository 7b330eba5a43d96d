"""The chunked C loop against a per-step loop, and the load-mass event's timing."""

import numpy as np
import pytest

from runtime.analysis.flight import initial_state
from runtime.core.engine import ClosedLoop
from runtime.core.library import Library
from runtime.core.wind import GustParams, WindParams, stacked
from runtime.scenario import load_scenario

SCENARIO = "scenarios/paper.toml"


@pytest.fixture(scope="module")
def setup():
    lib = Library()
    sc = load_scenario(SCENARIO, ["events.load_mass_step_time_s=0.1"])
    params = sc.param_arrays(lib.parameter_fields)
    winds = [
        WindParams(constant_n=(0.1, 0.0, 0.0)),
        WindParams(gusts=(GustParams(0.05, 0.1, (0.0, 0.3, 0.0)),)),
    ]
    return lib, sc, params, winds


def per_step(lib, sc, params, winds, x0, n, noise=None, zoh=False):
    """The same integration, one generated step (or ZOH period) per Python call."""
    sub = lib.manifest["zoh_substeps"] if zoh else 1
    step = lib.function("paper_zoh_period" if zoh else "paper_step")
    dt = sc.simulation.dt_s
    xs = [x0]
    x = x0
    for k in range(n):
        t = (k * sub + np.arange(2 * sub + 1) / 2) * dt
        refs = np.asfortranarray(sc.trajectory.evaluate(t).T)
        wind = np.asfortranarray(stacked(winds, t)[0].T)
        args = {
            "x": x,
            "t": [k * sub * dt],
            "dt": [dt],
            "load_ref_stages": refs,
            "wind_stages": wind,
            "noise": np.zeros(18) if noise is None else noise[k],
        }
        args.update({p: params[p] for p in step.input_names() if p in params})
        x = step(**args)["x_next"]
        xs.append(x)
    return np.array(xs)


@pytest.mark.parametrize("zoh", [False, True])
def test_chunked_loop_equals_per_step_loop(setup, zoh):
    lib, sc, params, winds = setup
    loop = ClosedLoop(lib, "paper", params, sc.trajectory, sc.simulation.dt_s, winds, zoh=zoh)
    x0 = initial_state(sc, lib, params)
    # three chunks of 1000 (each of the two input buffers used, one twice) and 250 single
    # steps; ZOH: 650 periods, three chunks of 200 and a last chunk that runs 50 and drops 150
    n = 3250
    noise = np.random.default_rng(7).normal(scale=1e-3, size=(n, 18))
    res = loop.run(x0, n * sc.simulation.dt_s, record_every=loop.sub, noise=noise)
    ref = per_step(lib, sc, params, winds, x0, n // loop.sub, noise, zoh)
    assert res.x.shape == ref.shape
    assert np.abs(res.x - ref).max() <= 1e-12


def test_mass_step_takes_effect_at_its_time(setup):
    lib, sc, params, winds = setup
    loop = ClosedLoop(lib, "paper", params, sc.trajectory, sc.simulation.dt_s, winds)
    res = loop.run(initial_state(sc, lib, params), 0.2, record_every=1)
    tz = res.signals["tension"][:, 0, 2]
    k = int(round(0.1 / sc.simulation.dt_s))
    assert np.all(tz[:k] < 0.5) and np.all(tz[k:] > 0.9)
    # the state one step after the event already felt the heavier load, the one at it not
    before = per_step(
        lib,
        sc,
        params | {"events": np.array([0.2, 100.0])},
        winds,
        res.x[0],
        k + 1,
    )
    assert np.abs(before[k] - res.x[k]).max() <= 1e-12
    assert np.abs(before[k + 1] - res.x[k + 1]).max() > 1e-9


@pytest.mark.parametrize("kind", ["paper", "design"])
def test_noiseless_loop_equals_noisy_step_with_zero_noise(kind):
    """Without noise the loop runs the ``*_noiseless`` functions, in which the controllers
    share work with the plant; they must give the noisy step's trajectory at zero noise."""
    lib = Library()
    path = SCENARIO if kind == "paper" else "scenarios/matched.toml"
    sc = load_scenario(path, ["events.load_mass_step_time_s=0.1"])
    params = sc.param_arrays(lib.parameter_fields)
    winds = [WindParams(constant_n=(0.1, 0.0, 0.0)), WindParams()]
    loop = ClosedLoop(lib, kind, params, sc.trajectory, sc.simulation.dt_s, winds)
    x0 = initial_state(sc, lib, params)
    n = 150
    res = loop.run(x0, n * sc.simulation.dt_s, record_every=1)
    step = lib.function(f"{kind}_step")
    assert loop._loops[False]["chunks"] is not loop._loops[True]["chunks"]
    x, worst = x0, 0.0
    dt = sc.simulation.dt_s
    for k in range(n):
        t = (k + np.arange(3) / 2) * dt
        args = {
            "x": x,
            "t": [k * dt],
            "dt": [dt],
            "load_ref_stages": np.asfortranarray(sc.trajectory.evaluate(t).T),
            "wind_stages": np.asfortranarray(stacked(winds, t)[0].T),
            "noise": np.zeros(18),
        }
        args.update({p: params[p] for p in step.input_names() if p in params})
        x = step(**args)["x_next"]
        worst = max(worst, float(np.abs(x - res.x[k + 1]).max()))
    assert worst <= 1e-12


def test_records_from_the_background_thread_equal_single_sample_records(setup):
    """Records computed in batches on the second thread while the loop runs, read straight
    from the run's arrays, equal the one-sample record function called on each state."""
    from runtime.core.records import unpack

    lib, sc, params, winds = setup
    loop = ClosedLoop(lib, "paper", params, sc.trajectory, sc.simulation.dt_s, winds)
    res = loop.run(initial_state(sc, lib, params), 2.35, record_every=7)  # 3 chunks, 336 rows
    assert res.t.size == 2350 // 7 + 1
    record = lib.function("paper_record")
    mass_after, step_time = params["events"]
    # rows at batch edges (batches of 100), before and after the mass step, and the last
    rows = [0, 1, 13, 14, 15, 99, 100, 101, 199, 200, 299, 300, 334, 335]
    assert res.t[13] < step_time <= res.t[15]
    for i in rows:
        t = res.t[i]
        load = params["load"].copy()
        if t >= step_time:
            load[0] = mass_after
        wind, rate = stacked(winds, [t])
        args = {
            "x": res.x[i],
            "load_ref": sc.trajectory.evaluate([t])[0],
            "wind": wind.reshape(3, 2, order="F"),
            "wind_rate": rate.reshape(3, 2, order="F"),
            "noise": np.zeros((9, 2)),
            "load": load,
        }
        args.update({p: params[p] for p in record.input_names() if p not in args})
        one = unpack(loop.layout, record(**args)["record"].reshape(1, -1))
        for name, value in one.items():
            assert np.array_equal(res.signals[name][i], value[0], equal_nan=True), (i, name)


def test_run_shorter_than_a_step_records_the_initial_state(setup):
    lib, sc, params, winds = setup
    loop = ClosedLoop(lib, "paper", params, sc.trajectory, sc.simulation.dt_s, winds)
    x0 = initial_state(sc, lib, params)
    res = loop.run(x0, 0.4 * sc.simulation.dt_s, record_every=10)
    assert res.steps == 0 and res.t.tolist() == [0.0]
    assert np.array_equal(res.x[0], x0) and np.isfinite(res.signals["V"]).all()
