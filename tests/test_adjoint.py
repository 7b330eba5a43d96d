"""The gradient of a run's cost (``runtime/core/adjoint.py``) against what it did not compute.

Each cost term, summed over the run by the gradient library's forward pass, is checked
against the same sum of the main library's records (``load_pos``, ``swing_residual``,
``torque``, ``uav_euler``, ``cable_tension``, ``obstacle_distance``), for every family a
gradient is generated for, continuous and sampled, exact and noisy, with and without
projection. The gradient, from the reverse sweep over chunks, is checked against central
differences: of the recorded load error flown by the main library's own chunks
(``ClosedLoop``) for the paper's family, and of the forward pass (checked against the
records) for the others, Richardson-extrapolated (error of order step^4). The checks run
at seeded random points: perturbed gains, masses, cable lengths and start offsets. Each
run spans three chunks, the last one partial, so the chaining from chunk to chunk and the
mask past the run's end are both exercised.
"""

import numpy as np
import pytest

from runtime.analysis.flight import initial_state, measurement_noise
from runtime.core.adjoint import ADJOINT_KINDS, COST_TERMS, CostLimits, RunGradient
from runtime.core.engine import ClosedLoop
from runtime.core.library import ROOT, Library, adjoint_library
from runtime.scenario import load_scenario, overrides_from_file

#: Three chunks of 1000 steps, the last half full (200 periods a chunk with the hold).
HORIZON_S = 2.5
#: Limits where every penalty acts during the run: the tilt past 5e-5 rad, tensions below
#: 0.6 N (the hover.s are 0.5 N), the obstacle within 2.1 m.
ACTIVE = CostLimits(tilt_max_rad=5e-5, tension_min_n=0.6, clearance_min_m=2.1)
#: Every term weighted, effort and tension scaled to the load's error.
WEIGHTS = {
    "load_error_m2": 1.0,
    "swing_residual_m2": 1.0,
    "effort_n2m2": 1e-4,
    "tilt_excess_rad2": 1.0,
    "tension_deficit_n2": 1.0,
    "clearance_deficit_m2": 1.0,
}


@pytest.fixture(scope="module")
def lib() -> Library:
    return Library()


def _point(seed: int, offset: bool = True) -> list[str]:
    """A random point: gains, masses, a cable, the start offset (scenario overrides; the
    swinging plant's bar takes its mass and cables from ``[load]``).

    On the swinging plant the run starts at hover (``offset=False``): from an offset start
    its cables go slack (382 of 2500 samples), and a cable's tension jumps where it goes
    taut with its damping acting, so the cost jumps with the step at which that happens and
    central differences do not converge (measured); from hover they stay taut.
    """
    rng = np.random.default_rng(seed)
    c1, c2 = rng.uniform(0.8, 1.25, (2, 3))
    return [
        f"agents.1.controller.c1=[{c1[0]}, {c1[1]}, {c1[2]}]",
        f"agents.2.controller.c2=[{c2[0]}, {c2[1]}, {c2[2]}]",
        f"agents.1.uav.mass_kg={rng.uniform(0.85, 0.95)}",
        f"load.mass_kg={rng.uniform(0.08, 0.12)}",
        f"load.cable_length_m=[{rng.uniform(0.45, 0.55)}, {rng.uniform(0.45, 0.55)}]",
        *(
            ["agents.1.initial.offset_m=[{}, {}, {}]".format(*rng.normal(0.0, 0.03, 3))]
            if offset
            else []
        ),
    ]


def _noise(std: float) -> list[str]:
    out = []
    for i in (1, 2):
        out += [f"agents.{i}.noise.{k}={std}" for k in ("position_std_m", "angle_std_rad")]
        out += [f"agents.{i}.noise.joint_std_rad={std}", f"agents.{i}.noise.seed={i}"]
    return out


#: (case, family, scenario file, overrides): the families on their plants, continuous and
#: with the hold, exact (the noiseless chunks) and noisy, projected (the load-aware
#: configuration) and not.
CASES = {
    "paper": ("paper", "paper.toml", []),
    "paper, 200 Hz hold, noise": (
        "paper",
        "paper.toml",
        ['simulation.controller="zoh"', *_noise(1e-3)],
    ),
    "swing": ("swing", "paper_swing.toml", []),
    # continuous: projecting, it flies the measured-state chunk with zero error
    "load-aware, projected": ("swing_load_aware", "load_aware/best.toml", []),
    "load-aware, projected, 200 Hz hold, noise": (
        "swing_load_aware",
        "load_aware/best.toml",
        ['simulation.controller="zoh"', *_noise(1e-3)],
    ),
    "geometric": (
        "swing_geometric",
        "paper_swing.toml",
        overrides_from_file(ROOT / "scenarios" / "gains" / "geometric.toml"),
    ),
}


def _case(name: str, lib: Library, seed: int):
    kind, file, extra = CASES[name]
    sc = load_scenario(ROOT / "scenarios" / file, [*_point(seed, kind == "paper"), *extra])
    assert sc.kind == kind
    params = sc.param_arrays(lib.parameter_fields)
    return sc, params, initial_state(sc, lib, params)


def _gradient(lib, sc, params, limits=ACTIVE) -> RunGradient:
    zoh = sc.simulation.controller == "zoh"
    winds = [a.wind for a in sc.agents]
    return RunGradient(adjoint_library(sc.kind), lib, sc.kind, params, sc.trajectory,
                       sc.simulation.dt_s, winds, zoh, limits)  # fmt: skip


def _noise_of(sc, loop) -> np.ndarray | None:
    n_macro = int(round(HORIZON_S / sc.simulation.dt_s)) // loop.sub + 1
    return measurement_noise(sc, n_macro, loop.n_noise // len(sc.agents))


def _recorded_terms(lib, sc, params, x0, limits=ACTIVE) -> dict[str, float]:
    """Each cost term from the main library's records, at every (controller) step."""
    zoh = sc.simulation.controller == "zoh"
    winds = [a.wind for a in sc.agents]
    loop = ClosedLoop(lib, sc.kind, params, sc.trajectory, sc.simulation.dt_s, winds, zoh)
    res = loop.run(x0, HORIZON_S, record_every=loop.sub, noise=_noise_of(sc, loop))
    s = {k: v[1:] for k, v in res.signals.items()}  # the states that end a step
    step = loop.sub * sc.simulation.dt_s
    swinging = "cable_tension" in s
    tension = s["cable_tension"] if swinging else np.linalg.norm(s["tension"], axis=-1)
    per_step = {
        "load_error_m2": np.sum((s["load_pos"] - s["load_pos_des"]) ** 2, axis=1),
        "swing_residual_m2": np.sum(s["swing_residual"] ** 2, axis=1) if swinging else 0.0,
        "effort_n2m2": np.sum(s["torque"] ** 2, axis=(1, 2))
        + np.sum(s["joint_torque"] ** 2, axis=(1, 2)),
        "tilt_excess_rad2": np.sum(
            np.maximum(0, np.abs(s["uav_euler"][..., :2]) - limits.tilt_max_rad) ** 2,
            axis=(1, 2),
        ),
        "tension_deficit_n2": np.sum(np.maximum(0, limits.tension_min_n - tension) ** 2, axis=1),
        "clearance_deficit_m2": np.sum(
            np.maximum(0, limits.clearance_min_m - s["obstacle_distance"]) ** 2, axis=1
        ),
    }
    return {t: step * float(np.sum(v)) for t, v in per_step.items()}


def test_the_runtime_knows_the_families_and_terms_the_libraries_are_generated_for():
    from codegen.closed_loop import ADJOINT_KINDS as generated
    from codegen.closed_loop.adjoint import COST_LIMITS
    from codegen.closed_loop.adjoint import COST_TERMS as generated_terms

    assert ADJOINT_KINDS == generated and COST_TERMS == generated_terms
    assert COST_LIMITS == tuple(CostLimits.__dataclass_fields__)


@pytest.mark.parametrize("case", list(CASES))
def test_every_cost_term_is_its_recorded_signal_summed(lib, case):
    """Relative 1e-12 for each term (measured: 1e-15 or below), every penalty active."""
    sc, params, x0 = _case(case, lib, 1)
    rg = _gradient(lib, sc, params)
    fwd = rg.forward(x0, HORIZON_S, _noise_of(sc, rg.loop))
    assert fwd.steps * rg.loop.sub == 2500  # the run's steps, in controller samples
    assert fwd.checkpoints.shape[0] == 3  # one start state kept per chunk
    want = _recorded_terms(lib, sc, params, x0)
    if sc.kind == "paper":  # the start offset gives the load an error to follow
        assert want["load_error_m2"] > 1e-5
    for term in COST_TERMS:
        if term == "swing_residual_m2" and sc.kind == "paper":
            assert fwd.terms[term] == 0.0  # the quasi-static bar does not swing
            continue
        assert want[term] > 0, (case, term)  # each term acts in the run
        assert abs(fwd.terms[term] - want[term]) <= 1e-12 * want[term], (case, term)
    g = rg.backward(fwd, WEIGHTS)
    assert g.cost == pytest.approx(sum(WEIGHTS[t] * fwd.terms[t] for t in COST_TERMS), rel=1e-15)


@pytest.mark.parametrize("case", ["paper", "load-aware, projected, 200 Hz hold, noise"])
def test_chunks_integrated_again_give_the_kept_columns_gradient(lib, case):
    """Past the memory for the forward pass's columns (``keep_mb``) a chunk is integrated
    again backwards from its checkpoint: the same gradient, bit for bit, with every chunk
    kept, one of the three, or none."""
    sc, params, x0 = _case(case, lib, 2)
    rg = _gradient(lib, sc, params)
    noise = _noise_of(sc, rg.loop)
    kept = rg.run(x0, HORIZON_S, WEIGHTS, noise)
    chunk_mb = rg.forward_fn.outputs[0].size * 8 / 2**20
    for keep_mb, again in ((1.5 * chunk_mb, 2), (0.0, 3)):
        rg.keep_mb = keep_mb
        g = rg.run(x0, HORIZON_S, WEIGHTS, noise)
        assert (kept.integrated_again, g.integrated_again) == (0, again)
        assert g.cost == kept.cost
        for name, value in kept.grads.items():
            assert np.array_equal(g.grads[name], value), (case, keep_mb, name)
    assert np.count_nonzero(kept.grads["x0"]) > 0


def _load_cost(lib, sc, params, x0) -> float:
    """J of the load error from the main library's records (``ClosedLoop``)."""
    winds = [a.wind for a in sc.agents]
    loop = ClosedLoop(lib, sc.kind, params, sc.trajectory, sc.simulation.dt_s, winds)
    res = loop.run(x0, HORIZON_S, record_every=1)
    error = res.signals["load_pos"][1:] - res.signals["load_pos_des"][1:]
    return sc.simulation.dt_s * float(np.sum(error**2))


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


def _field_step(lib, params, vector, field, col) -> np.ndarray:
    i = lib.parameter_fields(vector).index(field)
    step = np.zeros(np.shape(params[vector]))
    value = params[vector].reshape(step.shape[0], -1)[i, col]
    step.reshape(step.shape[0], -1)[i, col] = value if value != 0 else 1.0
    return step


def _along(grads, steps) -> float:
    return sum(float(np.sum(grads[v].reshape(s.shape) * s)) for v, s in steps.items())


@pytest.mark.parametrize("seed", [3, 4])
def test_the_paper_gradient_agrees_with_central_differences_of_the_records(lib, seed):
    """Relative 1e-6: each of five parameters (step 1e-4 of its value), a random direction
    over 17 fields of both agents and the load (step 1e-4 of each field), and the start
    state (the gradient holds it given: a cable's length also moves the hover start)."""
    sc, params, x0 = _case("paper", lib, seed)
    grads = _gradient(lib, sc, params).run(x0, HORIZON_S).grads

    def central(steps: dict, eps: float = 1e-4) -> float:
        up = _load_cost(lib, sc, _shifted(params, steps, eps), x0)
        down = _load_cost(lib, sc, _shifted(params, steps, -eps), x0)
        return (up - down) / (2 * eps)

    for vector, field, col in ONE_BY_ONE:
        step = {vector: _field_step(lib, params, vector, field, col)}
        want, got = central(step), _along(grads, step)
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
    want, got = central(steps), _along(grads, steps)
    assert abs(got - want) <= 1e-6 * abs(want), (got, want)
    # the start state: agent 1's position and joint angles, agent 2's attitude rates and
    # mass estimate (steps of 1e-6: the error of a central difference in y and in the roll
    # rate falls as the step squared, 1e-4 relative at steps of 1e-4, measured)
    names = lib.manifest["state"]["agent"]
    picked = [names.index(n) for n in ("x", "y", "z", "eta1", "eta2", "eta3")]
    picked += [len(names) + names.index(n) for n in ("phi_dot", "theta_dot", "m_hat")]
    direction = np.zeros(x0.size)
    direction[picked] = rng.uniform(0.5e-6, 1e-6, len(picked))
    up = _load_cost(lib, sc, params, x0 + direction)
    down = _load_cost(lib, sc, params, x0 - direction)
    want = (up - down) / 2
    got = float(grads["x0"] @ direction)
    assert abs(got - want) <= 1e-6 * abs(want), (got, want)


#: Each family's own parameters checked beside the shared ones: (vector, field, column).
OWN = {
    "swing": [("payload", "mass", 0), ("payload", "attach_1_x", 0)],
    "swing_load_aware": [("load_aware", "feedback_velocity", 0),
                         ("load_aware", "feedback_swing_rate", 0), ("payload", "mass", 0)],
    "paper": [("load", "mass", 0)],
    "swing_geometric": [("geometric", "cable_omega", 0),
                        ("geometric", "payload_omega", 0), ("payload", "mass", 0)],
}  # fmt: skip
SHARED = [("ctrl", "c1_x", 0), ("ctrl", "c2_z", 1), ("uav", "mass", 0), ("uav", "mass", 1),
          ("arm", "link_mass_2", 1), ("arm", "com_fraction_3", 0)]  # fmt: skip


#: The terms checked together; the penalties on tension and clearance apart (below).
SMOOTH = {
    t: w for t, w in WEIGHTS.items() if t not in ("tension_deficit_n2", "clearance_deficit_m2")
}
#: The bound of each case: 1e-6, and 1e-5 with noise, projection and dead zones, whose
#: central differences spread by up to 2e-6 between steps of 1e-3 and 1e-4 (the dead
#: zones' ramps switching with the noise at every step; measured).
BOUND = {"load-aware, projected, 200 Hz hold, noise": 1e-5}


def _differences(lib, sc, params, x0, noise, weights):
    def cost(p) -> float:
        fwd = _gradient(lib, sc, p).forward(x0, HORIZON_S, noise)
        return sum(weights.get(t, 0.0) * fwd.terms[t] for t in COST_TERMS)

    def central(step, eps):
        return (cost(_shifted(params, step, eps)) - cost(_shifted(params, step, -eps))) / (2 * eps)

    return central


def _checked(sc) -> list[tuple[str, str, int]]:
    return [
        (vector, field, col)
        for vector, field, col in SHARED + OWN[sc.kind]
        # the baseline's vehicle loop has gains of its own
        if not (vector == "ctrl" and sc.kind == "swing_geometric" and field.startswith("c"))
    ]


@pytest.mark.parametrize("case", [c for c in CASES if c != "paper"])
def test_every_term_s_gradient_agrees_with_extrapolated_central_differences(lib, case):
    """Relative 1e-6 (``BOUND``; measured: up to 5e-7, and 8e-7 with noise and dead
    zones), the load's error, its swing, the effort and the tilt penalty (active) together.

    The differences are of the forward pass (checked against the records above), at steps
    of 2e-4 and 1e-4 of each value combined by Richardson's rule: a plain central
    difference of the vehicle mass on the swinging plant is 2e-4 off at 1e-4 and 5e-6 at
    1e-5 (its error falls as the step squared), the run being strongly curved in it.
    Where the run is not smooth the gradient is of the branch the run takes (a cable going
    slack, above; an estimate onto its projection's edge; a saturation engaging).
    """
    sc, params, x0 = _case(case, lib, 2)
    rg = _gradient(lib, sc, params)
    noise = _noise_of(sc, rg.loop)
    grads = rg.run(x0, HORIZON_S, SMOOTH, noise).grads
    central = _differences(lib, sc, params, x0, noise, SMOOTH)
    for vector, field, col in _checked(sc):
        step = {vector: _field_step(lib, params, vector, field, col)}
        want = (4 * central(step, 1e-4) - central(step, 2e-4)) / 3
        got = _along(grads, step)
        bound = BOUND.get(case, 1e-6)
        assert abs(got - want) <= bound * abs(want), (case, vector, field, col, got, want)


@pytest.mark.parametrize("case", ["swing", "geometric"])
@pytest.mark.parametrize("term", ["tension_deficit_n2", "clearance_deficit_m2"])
def test_the_tension_and_clearance_penalties_agree_with_central_differences(lib, case, term):
    """Relative 3e-3 for the penalties on tension below 0.6 N and on the obstacle closer
    than 2.1 m, each alone, against Richardson-extrapolated differences at steps 1e-3 and
    5e-4 (measured: 2e-10 .. 5e-4), at the parameters that move the term by at least 1e-6
    of itself for a change of 100 % (three or more here). The terms' own noise sets both:
    their differences at 2e-4 and below spread by up to 2e-3 (the stiff cables' tension;
    the closest of the agent's points to the obstacle changing), and by up to 3e-2 at a
    parameter below that threshold (a vehicle's mass on the tension: 4e-7 of it; measured).
    """
    sc, params, x0 = _case(case, lib, 2)
    rg = _gradient(lib, sc, params)
    noise = _noise_of(sc, rg.loop)
    weights = {term: 1.0}
    g = rg.run(x0, HORIZON_S, weights, noise)
    central = _differences(lib, sc, params, x0, noise, weights)
    checked = 0
    for vector, field, col in _checked(sc):
        step = {vector: _field_step(lib, params, vector, field, col)}
        got = _along(g.grads, step)
        if abs(got) < 1e-6 * g.terms[term]:
            continue
        checked += 1
        want = (4 * central(step, 5e-4) - central(step, 1e-3)) / 3
        assert abs(got - want) <= 3e-3 * abs(want), (case, term, vector, field, col, got, want)
    assert checked >= 3


def test_a_gradient_library_of_another_family_is_refused(lib):
    sc = load_scenario(ROOT / "scenarios" / "paper_swing.toml")
    params = sc.param_arrays(lib.parameter_fields)
    with pytest.raises(ValueError, match="not the gradient library of swing"):
        RunGradient(adjoint_library("paper"), lib, "swing", params, sc.trajectory, 0.001)


def test_unknown_cost_terms_are_refused(lib):
    sc, params, x0 = _case("paper", lib, 1)
    with pytest.raises(ValueError, match="unknown cost terms"):
        _gradient(lib, sc, params).run(x0, 0.1, {"load_rms": 1.0})


@pytest.mark.parametrize("case", list(CASES))
def test_forward_sensitivities_are_the_reverse_gradient_along_each_direction(lib, case):
    """The tangent pass (CasADi's forward mode of the step, carried over the chunks) along
    six directions (two blocks of the library's four, the second partial): four
    parameters one by one, a random direction over every parameter vector and the start
    state, and the start state alone; each term's derivative against the reverse sweep's
    gradient of that term along the direction. Relative 1e-9 of the largest of the six
    (measured: up to 1.1e-13); the terms equal the forward pass's to 1e-13."""
    sc, params, x0 = _case(case, lib, 5)
    rg = _gradient(lib, sc, params)
    noise = _noise_of(sc, rg.loop)
    rng = np.random.default_rng(7)
    directions = [{v: _field_step(lib, params, v, f, c)} for v, f, c in _checked(sc)[:4]]
    directions.append({n: rng.standard_normal(np.shape(params[n])) * np.abs(params[n])
                       for n in rg.wrt if n != "x0"})  # fmt: skip
    directions[-1] = {n: np.where(np.isfinite(d), d, 0.0) for n, d in directions[-1].items()}
    directions[-1]["x0"] = 1e-3 * rng.standard_normal(x0.size)
    directions.append({"x0": 1e-3 * rng.standard_normal(x0.size)})
    assert rg.directions < len(directions) < 2 * rg.directions
    tan = rg.tangent(x0, HORIZON_S, directions, noise)
    fwd = rg.forward(x0, HORIZON_S, noise)
    for term in COST_TERMS:
        assert tan.terms[term] == pytest.approx(fwd.terms[term], rel=1e-13, abs=1e-300)
        g = rg.backward(fwd, {term: 1.0}).grads
        want = np.array([_along(g, {k: v for k, v in d.items() if k != "x0"})
                         + float(g["x0"] @ d.get("x0", np.zeros(x0.size)))
                         for d in directions])  # fmt: skip
        scale = np.max(np.abs(want))
        if term == "swing_residual_m2" and sc.kind == "paper":
            assert scale == 0.0 and not np.any(tan.d_terms[term])
            continue
        assert scale > 0, (case, term)
        assert np.max(np.abs(tan.d_terms[term] - want)) <= 1e-9 * scale, (case, term)
