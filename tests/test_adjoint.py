"""The gradient of a run's cost (``runtime/core/adjoint.py``) against what it did not compute.

The cost J, the load's position error squared integrated over the run, is checked against
the same integral of the main library's records (``load_pos``, ``load_pos_des``, every step).
Its gradient, from the gradient library's reverse sweep over chunks, is checked against
central differences of that recorded J, flown by the main library's own chunks
(``ClosedLoop``). The checks run at seeded random points: perturbed gains, masses, cable
lengths and start offsets. Each run spans three chunks, the last one partial, so the
adjoint's chaining from chunk to chunk and its mask past the run's end are both exercised.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from runtime.analysis.flight import initial_state
from runtime.core.adjoint import ADJOINT_KINDS, RunGradient
from runtime.core.engine import ClosedLoop
from runtime.core.library import Library
from runtime.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
#: Three chunks of 1000 steps, the last half full.
HORIZON_S = 2.5


def _build(folder: Path, kind: str) -> Library:
    cmd = [sys.executable, "-m", "codegen", "--adjoint", "--kind", kind, "--out", str(folder)]
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True)
    subprocess.run(["make", "-s", "lib", f"GEN={folder}"], cwd=ROOT, check=True,
                   capture_output=True)  # fmt: skip
    return Library(folder)


@pytest.fixture(scope="module")
def adjoint_lib(tmp_path_factory) -> Library:
    return _build(tmp_path_factory.mktemp("adjoint"), "paper")


def _point(seed: int) -> list[str]:
    """A random point: gains, masses, a cable, the start offset (scenario overrides)."""
    rng = np.random.default_rng(seed)
    c1, c2 = rng.uniform(0.8, 1.25, (2, 3))
    return [
        f"agents.1.controller.c1=[{c1[0]}, {c1[1]}, {c1[2]}]",
        f"agents.2.controller.c2=[{c2[0]}, {c2[1]}, {c2[2]}]",
        f"agents.1.uav.mass_kg={rng.uniform(0.85, 0.95)}",
        f"load.mass_kg={rng.uniform(0.08, 0.12)}",
        f"load.cable_length_m=[{rng.uniform(0.45, 0.55)}, {rng.uniform(0.45, 0.55)}]",
        "agents.1.initial.offset_m=[{}, {}, {}]".format(*rng.normal(0.0, 0.03, 3)),
    ]


def _recorded_cost(lib: Library, sc, params: dict, x0: np.ndarray) -> float:
    """J from the main library's records: sum over steps 1 ... n of dt |p_load - p_d|^2."""
    winds = [a.wind for a in sc.agents]
    loop = ClosedLoop(lib, sc.kind, params, sc.trajectory, sc.simulation.dt_s, winds)
    res = loop.run(x0, HORIZON_S, record_every=1)
    error = res.signals["load_pos"][1:] - res.signals["load_pos_des"][1:]
    return sc.simulation.dt_s * float(np.sum(error**2))


def _gradient(adj: Library, lib: Library, sc, params: dict):
    winds = [a.wind for a in sc.agents]
    rg = RunGradient(adj, lib, sc.kind, params, sc.trajectory, sc.simulation.dt_s, winds)
    return rg.run(initial_state(sc, lib, params), HORIZON_S)


def test_the_runtime_knows_the_families_a_gradient_is_generated_for():
    from codegen.closed_loop import ADJOINT_KINDS as generated

    assert ADJOINT_KINDS == generated


@pytest.mark.parametrize("seed", [1, 2])
def test_the_cost_is_the_recorded_load_error_integrated(adjoint_lib, seed):
    lib = Library()
    sc = load_scenario(ROOT / "scenarios" / "paper.toml", _point(seed))
    params = sc.param_arrays(lib.parameter_fields)
    got = _gradient(adjoint_lib, lib, sc, params)
    assert got.steps == 2500 and got.checkpoints == 3  # one start state kept per chunk
    want = _recorded_cost(lib, sc, params, initial_state(sc, lib, params))
    assert want > 1e-5  # the start offset gives the load an error to follow
    assert abs(got.cost - want) <= 1e-12 * want  # measured: 1e-15


#: (vector, field, agent column) of the parameters checked one by one, and the direction
#: of the joint check: gains of both agents, masses and inertias, the arms, the load.
ONE_BY_ONE = [("ctrl", "c1_x", 0), ("uav", "mass", 0), ("load", "mass", 0),
              ("load", "cable_length_2", 0), ("arm", "link_mass_2", 1)]  # fmt: skip
DIRECTION = {
    "ctrl": ["c1_x", "c1_y", "c1_z", "c2_x", "c2_y", "c2_z", "c3", "c5", "gamma_m"],
    "uav": ["mass", "inertia_x", "inertia_z"],
    "arm": ["link_mass_1", "link_mass_3", "com_fraction_2"],
    "load": ["mass", "cable_length_1"],
}


def _shifted(params: dict, steps: dict[str, np.ndarray], eps: float) -> dict:
    out = {k: np.array(v, float, copy=True) for k, v in params.items()}
    for name, step in steps.items():
        out[name] = out[name] + eps * step.reshape(out[name].shape)
    return out


@pytest.mark.parametrize("seed", [3, 4])
def test_the_gradient_agrees_with_central_differences(adjoint_lib, seed):
    """Relative 1e-6: each of five parameters (step 1e-4 of its value), a random direction
    over 17 fields of both agents and the load (step 1e-4 of each field), and the start
    state (the gradient holds it given: a cable's length also moves the hover start)."""
    lib = Library()
    sc = load_scenario(ROOT / "scenarios" / "paper.toml", _point(seed))
    params = sc.param_arrays(lib.parameter_fields)
    grads = _gradient(adjoint_lib, lib, sc, params).grads
    x0 = initial_state(sc, lib, params)  # held: the gradient is at a given start state

    def central(steps: dict, eps: float = 1e-4) -> float:
        up = _recorded_cost(lib, sc, _shifted(params, steps, eps), x0)
        down = _recorded_cost(lib, sc, _shifted(params, steps, -eps), x0)
        return (up - down) / (2 * eps)

    for vector, field, col in ONE_BY_ONE:
        i = lib.parameter_fields(vector).index(field)
        step = np.zeros(np.shape(params[vector]))
        step.reshape(step.shape[0], -1)[i, col] = params[vector].reshape(step.shape[0], -1)[i, col]
        want = central({vector: step})
        got = float(np.sum(grads[vector].reshape(step.shape) * step))
        assert abs(got - want) <= 1e-6 * abs(want), (vector, field, col, got, want)
    rng = np.random.default_rng(seed)
    steps = {}
    for vector, names in DIRECTION.items():
        p = np.asarray(params[vector], float)
        step = np.zeros(p.shape)
        rows = [lib.parameter_fields(vector).index(n) for n in names]
        flat, pflat = step.reshape(p.shape[0], -1), p.reshape(p.shape[0], -1)
        flat[rows] = pflat[rows] * rng.uniform(-1.0, 1.0, (len(rows), flat.shape[1]))
        steps[vector] = step
    want = central(steps)
    got = sum(float(np.sum(grads[v].reshape(s.shape) * s)) for v, s in steps.items())
    assert abs(got - want) <= 1e-6 * abs(want), (got, want)
    # the start state: agent 1's position and joint angles, agent 2's attitude rates and
    # mass estimate (steps of 1e-6: the error of a central difference in y and in the roll
    # rate falls as the step squared, 1e-4 relative at steps of 1e-4, measured)
    names = lib.manifest["state"]["agent"]
    picked = [names.index(n) for n in ("x", "y", "z", "eta1", "eta2", "eta3")]
    picked += [len(names) + names.index(n) for n in ("phi_dot", "theta_dot", "m_hat")]
    direction = np.zeros(x0.size)
    direction[picked] = rng.uniform(0.5e-6, 1e-6, len(picked))
    up = _recorded_cost(lib, sc, params, x0 + direction)
    down = _recorded_cost(lib, sc, params, x0 - direction)
    want = (up - down) / 2
    got = float(grads["x0"] @ direction)
    assert abs(got - want) <= 1e-6 * abs(want), (got, want)


def test_the_swinging_plants_cost_is_its_recorded_payload_error_integrated(tmp_path):
    """The swinging plant's library: its cost is the payload's recorded error (its gradient
    is not yet checked here: the vehicle mass's differs from central differences by 0.8 %)."""
    lib = Library()
    sc = load_scenario(ROOT / "scenarios" / "paper_swing.toml", _point(5))
    params = sc.param_arrays(lib.parameter_fields)
    got = _gradient(_build(tmp_path / "swing", "swing"), lib, sc, params)
    want = _recorded_cost(lib, sc, params, initial_state(sc, lib, params))
    assert want > 1e-5
    assert abs(got.cost - want) <= 1e-12 * want  # measured: 2e-16


def test_a_gradient_library_of_another_family_is_refused(adjoint_lib):
    lib = Library()
    sc = load_scenario(ROOT / "scenarios" / "paper_swing.toml")
    params = sc.param_arrays(lib.parameter_fields)
    with pytest.raises(ValueError, match="not the gradient library of swing"):
        RunGradient(adjoint_lib, lib, "swing", params, sc.trajectory, sc.simulation.dt_s)
