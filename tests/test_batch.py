"""Several runs in one loop (``codegen/closed_loop/batch.py``): each run bit-identical alone.

A batch library of the paper family holds four runs' states side by side, their eight
agents in shared SIMD lanes (one octet where the compiler has AVX-512, else quads, or
forced to quads here). Four runs that differ in what a campaign draws (vehicle mass,
obstacle position, cable lengths, gains, wind, measurement noise, the load-mass step's
time) integrate 1000 steps in one call of the batch's chunk; each run's block of the result
must equal, bit for bit, the main library's chunk flown with that run alone.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from runtime.analysis.flight import fly, fly_batch, initial_state, measurement_noise
from runtime.core.library import Library
from runtime.core.trajectory import Waypoints
from runtime.core.wind import stacked
from runtime.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
RUNS = 4

#: What differs between the runs (all of them things a campaign draws).
DRAWS = [
    ["agents.common.uav.mass_kg=0.85", "agents.1.noise.position_std_m=0.002",
     "agents.1.noise.seed=3"],
    ["obstacle.position_m=[2.4, 1.1, 0.5]", "load.cable_length_m=[0.47, 0.52]",
     "agents.2.wind.constant_n=[0.05, -0.02, 0.0]"],
    ["agents.2.controller.c1=[1.2, 0.9, 1.1]", "events.load_mass_step_time_s=0.4",
     "agents.2.noise.angle_std_rad=0.001", "agents.2.noise.seed=8"],
    ["agents.1.uav.inertia_kg_m2=[0.0035, 0.003, 0.0052]", "world.gravity_m_s2=9.8",
     "agents.common.arm.link_mass_kg=[0.11, 0.09, 0.1]"],
]  # fmt: skip


def _build(folder: Path, lanes: int | None, kind: str = "paper") -> Library:
    cmd = [sys.executable, "-m", "codegen", "--kind", kind, "--runs", str(RUNS)]
    cmd += ["--out", str(folder)] + ([] if lanes is None else ["--lanes", str(lanes)])
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True)
    subprocess.run(["make", "-s", "lib", f"GEN={folder}"], cwd=ROOT, check=True,
                   capture_output=True)  # fmt: skip
    return Library(folder)


def noise_rows(chunk) -> int:
    """The rows of a chunk's noise input (0 for an exact-measurement chunk)."""
    ports = {q.name: q for q in chunk.inputs}
    return ports["noise"].shape[0] if "noise" in ports else 0


def _chunk_inputs(sc, lib: Library, chunk) -> dict[str, np.ndarray]:
    """One run's inputs of its family's ``chunk`` (as the engine fills them)."""
    k = chunk.inputs[1].shape[1]
    dt = sc.simulation.dt_s
    params = sc.param_arrays(lib.parameter_fields)
    t_half = np.arange(2 * k + 1) * (dt / 2)
    noise = measurement_noise(sc, k)
    return {
        "x0": initial_state(sc, lib, params),
        "t": (np.arange(k) * dt)[None, :],
        "dt": np.array([dt]),
        "load_ref_half_steps": sc.trajectory.evaluate(t_half).T,
        "wind_half_steps": stacked([a.wind for a in sc.agents], t_half, rate=False)[0].T,
        "noise": np.zeros((noise_rows(chunk), k)) if noise is None else noise.T,
        **params,
    }


#: family, its scenario, measured with errors, lanes (None: the widest the machine has)
CASES = [
    ("paper", "paper.toml", True, None),
    ("paper", "paper.toml", True, 4),
    ("paper", "paper.toml", False, None),  # the state is the agents' alone: passed whole
    ("swing", "paper_swing.toml", True, None),  # the payload's states between the runs'
]


@pytest.mark.parametrize(("kind", "scenario", "noisy", "lanes"), CASES)
def test_each_run_of_a_batch_is_bit_identical_to_the_run_alone(
    tmp_path, kind, scenario, noisy, lanes
):
    lib = Library()
    name = kind if noisy else f"{kind}_noiseless"
    single = lib.function(f"{name}_chunk")
    assert ("noise" in [q.name for q in single.inputs]) == noisy
    runs = [_chunk_inputs(load_scenario(ROOT / "scenarios" / scenario, d), lib, single)
            for d in DRAWS]  # fmt: skip
    batch_lib = _build(tmp_path / "batch", lanes, kind)
    groups = batch_lib.manifest["lanes"]["groups"]
    assert sorted(a for g in groups for a in dict.fromkeys(g)) == list(range(2 * RUNS))
    if lanes == 4:
        assert groups == [[0, 1, 2, 3], [4, 5, 6, 7]]
    batch = batch_lib.function(f"{name}_batch{RUNS}_chunk")
    stacked_in = {}
    for port in batch.inputs:
        values = [r[port.name] for r in runs]
        if port.name in ("t", "dt"):
            assert all(np.array_equal(v, values[0]) for v in values)
            stacked_in[port.name] = values[0]
        elif port.name in ("x0", "load_ref_half_steps", "wind_half_steps", "noise"):
            stacked_in[port.name] = np.concatenate([np.asarray(v).reshape(-1, *np.shape(v)[1:])
                                                    for v in values])  # fmt: skip
        else:  # parameter vectors and events: one column per agent or per run
            stacked_in[port.name] = np.hstack(
                [np.asarray(v).reshape(v.shape[0], -1) for v in values]
            )
    got = batch(**stacked_in)["x"]
    n_x = single.inputs[0].size
    for r, run in enumerate(runs):
        alone = single(**{p.name: run[p.name] for p in single.inputs})["x"]
        assert np.isfinite(alone).all()
        block = got[n_x * r : n_x * (r + 1)]
        assert np.array_equal(block.view(np.uint64), alone.view(np.uint64)), f"run {r + 1}"
    # the runs differ: a batch that repeated one run would not pass
    assert not np.array_equal(got[:n_x], got[n_x : 2 * n_x])


@pytest.fixture(scope="module")
def batch_lib(tmp_path_factory) -> Library:
    return _build(tmp_path_factory.mktemp("batch"), None)


#: Every run measured with errors (a batch flies all noisy or all exact), the fourth one
#: diverging within its first 100 steps (its c2 far too high).
NOISY = [
    [*d, "agents.common.noise.angle_std_rad=0.0005", f"agents.common.noise.seed={i}"]
    for i, d in enumerate(DRAWS[:3])
] + [["agents.1.controller.c2=[400.0, 400.0, 400.0]", "agents.common.noise.seed=9",
      "agents.common.noise.angle_std_rad=0.0005"]]  # fmt: skip


def test_fly_batch_gives_each_run_as_flown_alone(batch_lib):
    """``fly_batch``: every run's states, records and metrics those of ``fly`` alone (wall
    time aside); the diverging run cut at the same step, the other three flown to the end."""
    scenarios = [
        load_scenario(ROOT / "scenarios" / "paper.toml", [*d, "simulation.duration_s=2.5"])
        for d in NOISY
    ]
    # runs 1, 3 and 4 share one trajectory (as a campaign's runs: sampled once); run 2 has
    # its own, the waypoints 0.1 m further along y
    tr = scenarios[1].trajectory
    assert all(sc.trajectory is tr for sc in scenarios)
    scenarios[1].trajectory = Waypoints(tr.times_s, tr.poses + [0, 0.1, 0, 0, 0], tr.profile)
    batch = fly_batch(scenarios, batch_lib)
    timing = {"wall_time_s", "real_time_factor"}
    for r, (sc, got) in enumerate(zip(scenarios, batch, strict=True)):
        alone = fly(sc)
        assert np.array_equal(got.result.x, alone.result.x), f"run {r + 1}"
        assert np.array_equal(got.t, alone.t)
        for name, v in alone.result.signals.items():
            assert np.array_equal(got[name], v, equal_nan=True), (r, name)
        assert got.result.first_non_finite == alone.result.first_non_finite
        assert {k: v for k, v in got.metrics.items() if k not in timing} == {
            k: v for k, v in alone.metrics.items() if k not in timing
        }
        assert got.result.stopped_early == (r == 3)
    assert batch[3].result.first_non_finite[0] < 100  # diverged in the first chunk
    assert [b.t[-1] for b in batch[:3]] == [2.5] * 3  # the others flew on to the end


def test_a_batch_refuses_runs_of_another_structure(batch_lib):
    paper = ROOT / "scenarios" / "paper.toml"
    noisy = [load_scenario(paper, d) for d in NOISY[:3]]
    with pytest.raises(ValueError, match="all measured with errors, or all exactly"):
        fly_batch([*noisy, load_scenario(paper)], batch_lib, duration_s=0.01)
    with pytest.raises(ValueError, match="differs from the batch's"):
        fly_batch([*noisy, load_scenario(paper, ["simulation.dt_s=0.002", *NOISY[3]])], batch_lib)


def test_the_runtime_knows_the_families_a_batch_is_generated_for():
    from codegen.closed_loop import BATCH_KINDS as generated
    from runtime.core.batch import BATCH_KINDS

    assert BATCH_KINDS == generated


def test_a_campaign_batch_out_of_range_is_one_line_and_exit_2(tmp_path):
    campaign = ROOT / "scenarios" / "campaigns" / "robustness.toml"
    res = subprocess.run(
        [sys.executable, "-m", "runtime.campaign", str(campaign), "--batch", "9",
         "--out", str(tmp_path / "c")],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 2 and "--batch: expected 1 to 8 runs, got 9" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and not (tmp_path / "c").exists()
