"""The gradient's reverse step (``codegen/closed_loop/gradient.py``) against CasADi's own AD.

The reverse of an RK4 step is written out by hand, its four stages each a product of the
right-hand side whose agents' products run in SIMD lanes (``codegen/closed_loop/vjp.py``),
and the parameters in effect at the step's time are chained back to the given ones. Here
it is checked against CasADi's reverse mode of the forward step itself
(``casadi.gradient`` of ``lam . x_next + seed . terms``), evaluated by CasADi's virtual
machine, for every family a gradient is generated for, measured (noise an input) and
exact (the noiseless step), at seeded random points: an offset state, measurement errors,
perturbed references and wind, random adjoint and seeds, every penalty acting, and after
the load-mass event (its inertia scaled with the mass). The zero-order-hold periods'
reverse (CasADi's, of the period) is checked the same way. The gradient library's C of
each reverse step (the products' lanes rewritten from CasADi's scalar C,
``codegen/lanes.py``) gives the same values at the same bound.
Measured agreement: 1e-16 to 1e-15 of each output's largest entry; bound 1e-12.
"""

import casadi as ca
import numpy as np
import pytest

from codegen.closed_loop import adjoint_functions
from runtime.analysis.flight import initial_state
from runtime.core.library import ROOT, Library, adjoint_library
from runtime.scenario import load_scenario, overrides_from_file

#: family -> (scenario file, overrides)
SCENARIOS = {
    "paper": ("paper.toml", []),
    "swing": ("paper_swing.toml", []),
    "swing_load_aware": ("load_aware/best.toml", []),
    "swing_geometric": (
        "paper_swing.toml",
        overrides_from_file(ROOT / "scenarios" / "gains" / "geometric.toml"),
    ),
}


@pytest.fixture(scope="module")
def lib() -> Library:
    return Library()


_FUNCTIONS: dict[str, dict[str, ca.Function]] = {}


def _functions(kind: str) -> dict[str, ca.Function]:
    """The family's gradient Functions by name, built once per test process."""
    if kind not in _FUNCTIONS:
        _FUNCTIONS[kind] = {f.name(): f for f in adjoint_functions(kind)}
    return _FUNCTIONS[kind]


def _point(step: ca.Function, kind: str, lib: Library, seed: int) -> dict[str, np.ndarray]:
    """Inputs of ``step`` at a random point after the load-mass event (at 0.1 s, +30 %)."""
    file, extra = SCENARIOS[kind]
    sc = load_scenario(ROOT / "scenarios" / file, extra)
    params = sc.param_arrays(lib.parameter_fields)
    x0 = initial_state(sc, lib, params)
    rng = np.random.default_rng(seed)
    events = dict(zip(lib.parameter_fields("events"), params["events"], strict=True))
    events["load_mass_step_time"] = 0.1
    mass = params["payload"][0] if "payload" in params else params["load"][0]
    events["load_mass_after"] = 1.3 * float(np.ravel(mass)[0])
    params["events"] = np.array([events[f] for f in lib.parameter_fields("events")])
    vals = {}
    for i, name in enumerate(step.name_in()):
        shape = step.sparsity_in(i).shape
        if name == "x":
            vals[name] = x0 + 2e-3 * rng.standard_normal(x0.size)
        elif name in params:
            vals[name] = np.asarray(params[name], float).reshape(shape, order="F")
        elif name == "t":
            vals[name] = np.array(0.3)
        elif name == "dt":
            vals[name] = np.array(1e-3)
        elif name == "cost_limits":  # tilt, tension, clearance: every penalty acts
            vals[name] = np.array([5e-5, 1e3, 2.1])
        else:  # references, wind, noise: small random values
            vals[name] = 1e-3 * rng.standard_normal(shape)
    return vals


def _casadi_reverse(step: ca.Function, lam: np.ndarray, seed: np.ndarray) -> ca.Function:
    syms = [ca.MX.sym(n, step.sparsity_in(i)) for i, n in enumerate(step.name_in())]
    col, terms = step(*syms)
    nx = lam.size
    value = ca.dot(ca.DM(lam), col[:nx]) + ca.dot(ca.DM(seed), terms)
    return ca.Function("g", syms, [ca.gradient(value, s) for s in syms], step.name_in(),
                       [f"g_{n}" for n in step.name_in()])  # fmt: skip


@pytest.mark.parametrize("kind", list(SCENARIOS))
def test_reverse_step_is_casadis_reverse_mode(kind, lib):
    functions = _functions(kind)
    pairs = [(f"{base}_step_grad", f"{base}_step_grad_reverse")
             for base in (kind, f"{kind}_noiseless")]  # fmt: skip
    if f"{kind}_zoh_period_grad" in functions:
        pairs.append((f"{kind}_zoh_period_grad", f"{kind}_zoh_period_grad_reverse"))
    for seed, (fwd_name, rev_name) in enumerate(pairs):
        step, reverse = functions[fwd_name], functions[rev_name]
        vals = _point(step, kind, lib, seed)
        nx = vals["x"].size
        rng = np.random.default_rng(100 + seed)
        lam, term_seed = rng.standard_normal(nx), rng.uniform(0.5, 2.0, 6)
        col = np.asarray(step(**vals)["x_stages"]).ravel()
        terms = np.asarray(step(**vals)["terms"]).ravel()
        assert np.all(terms[[0, 3, 4, 5]] > 0), f"{fwd_name}: a penalty does not act: {terms}"
        ref = _casadi_reverse(step, lam, term_seed)(**vals)
        given = dict(vals, term_seed=term_seed, lam_next=lam)
        if "stages" in reverse.name_in():
            given["stages"] = col[nx:]
        got = reverse(**given)
        compiled = adjoint_library(kind).function(rev_name)(**given)  # the library's C
        checked = 0
        for out in reverse.name_out():
            want = np.asarray(ref["g_x" if out == "lam" else f"g_{out[2:]}"]).ravel()
            scale = max(np.max(np.abs(want)), 1e-300)
            for have in (np.asarray(got[out]).ravel(), np.ravel(compiled[out])):
                assert np.max(np.abs(have - want)) <= 1e-12 * scale, (rev_name, out)
            checked += scale > 1e-300
        # the state and most parameter vectors have a nonzero gradient
        assert checked >= len(reverse.name_out()) - 2, (rev_name, checked)


@pytest.mark.parametrize("kind", list(SCENARIOS))
def test_tangent_step_is_the_transpose_of_the_reverse_step(kind, lib):
    """Forward sensitivities (CasADi's forward mode of the step) against the reverse step
    (written out by hand): for random tangents ``dx``, ``dp`` of the start state and the
    parameters and random ``lam``, ``seed``, ``lam . dx_next + seed . d_terms`` equals
    ``lam_x . dx + sum d_p . dp``, every direction; the tangent step's end state is the
    step's. Measured: 1e-16 to 1e-15 relative; bound 1e-12. The library's C the same."""
    functions = _functions(kind)
    bases = [f"{kind}_step", f"{kind}_noiseless_step"]
    if f"{kind}_zoh_period_grad" in functions:
        bases.append(f"{kind}_zoh_period")
    for seed, base in enumerate(bases):
        step, reverse = functions[f"{base}_grad"], functions[f"{base}_grad_reverse"]
        tangent = functions[f"{base}_grad_tangent"]
        vals = _point(step, kind, lib, seed)
        nx = vals["x"].size
        rng = np.random.default_rng(200 + seed)
        lam, term_seed = rng.standard_normal(nx), rng.uniform(0.5, 2.0, 6)
        col = np.asarray(step(**vals)["x_stages"]).ravel()
        given = dict(vals, term_seed=term_seed, lam_next=lam)
        if "stages" in reverse.name_in():
            given["stages"] = col[nx:]
        back = reverse(**given)
        seeds = {n: rng.standard_normal(tangent.size_in(n)) for n in tangent.name_in()
                 if n == "dx" or n.startswith("d_")}  # fmt: skip
        m = seeds["dx"].shape[1]
        compiled = adjoint_library(kind).function(tangent.name())(**vals, **seeds)
        for got in (tangent(**vals, **seeds), compiled):
            dx_next, d_terms = np.asarray(got["dx_next"]), np.asarray(got["d_terms"])
            assert np.max(np.abs(np.ravel(got["x_next"]) - col[:nx])) <= 1e-12 * np.max(
                np.abs(col[:nx])
            )
            for j in range(m):
                lhs = lam @ dx_next[:, j] + term_seed @ d_terms[:, j]
                rhs = float(np.ravel(back["lam"]) @ seeds["dx"][:, j])
                for out in reverse.name_out()[1:]:
                    cols = vals[out[2:]].shape[1] if np.ndim(vals[out[2:]]) == 2 else 1
                    part = seeds[out][:, j * cols : (j + 1) * cols]
                    rhs += float(np.sum(np.asarray(back[out]).reshape(part.shape) * part))
                assert abs(lhs - rhs) <= 1e-12 * max(abs(rhs), 1.0), (base, j, lhs, rhs)
