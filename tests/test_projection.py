"""Parameter projection of the adaptive laws: estimates stay in their box, and the projected
laws never make V_dot larger than the paper's (while the true values lie inside the box)."""

import json
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from runtime.scenario.params import ControllerGains, ProjectionParams, pack
from symbolic.projection import EstimateBounds, project_rate
from tests.test_lyapunov import IDENTITY_TOL, design_record, matched_loop, random_design_case

ROOT = Path(__file__).resolve().parent.parent


def _projection_function():
    est, rate, lo, hi, f, on = (ca.SX.sym(n) for n in ("est", "rate", "lo", "hi", "f", "on"))
    out = project_rate(est, rate, EstimateBounds(on, lo, hi, f))
    return ca.Function("proj", [est, rate, lo, hi, f, on], [out])


def test_projected_estimate_never_leaves_its_box(rng):
    """dest/dt = proj(rate(t)) under a strong rate that pushes outwards and back (SciPy's
    adaptive RK45, tight tolerances): the estimate enters each layer, never crosses a bound
    (1e-9 of the box), and away from the layers the rate is the unprojected one."""
    proj = _projection_function()
    for _ in range(20):
        lo = rng.uniform(-2, 1)
        hi = lo + rng.uniform(0.5, 3)
        frac = rng.uniform(0.02, 0.2)
        amp, w = rng.uniform(2, 10) * (hi - lo), rng.uniform(0.5, 2)

        def rate(t, amp=amp, w=w):
            return amp * np.sin(w * t)

        def rhs(t, y, lo=lo, hi=hi, frac=frac, rate=rate):
            return [float(proj(y[0], rate(t), lo, hi, frac, 1.0))]

        y0 = rng.uniform(lo + 0.3 * (hi - lo), hi - 0.3 * (hi - lo))
        sol = solve_ivp(rhs, (0, 20), [y0], rtol=1e-10, atol=1e-12, max_step=0.01)
        y = sol.y[0]
        tol = 1e-9 * (hi - lo)
        assert y.min() >= lo - tol and y.max() <= hi + tol
        width = frac * (hi - lo)
        assert y.min() < lo + width and y.max() > hi - width  # both layers were entered
        # unprojected without the flag, and inside the box away from its layers
        for est in rng.uniform(lo + width, hi - width, 5):
            r = rng.normal()
            assert float(proj(est, r, lo, hi, frac, 1.0)) == r
            assert float(proj(rng.uniform(lo - 1, hi + 1), r, lo, hi, frac, 0.0)) == r


def _named(lib, vector: str, vec: np.ndarray) -> dict[str, np.ndarray]:
    """Fields of a parameter vector by the manifest's names; ``name_x/_y/_z`` and
    ``name_1/_2/_3`` stacked under ``name``."""
    out: dict[str, list[float]] = {}
    for name, v in zip(lib.parameter_fields(vector), vec, strict=True):
        stem, _, tail = name.rpartition("_")
        key = stem if tail in ("x", "y", "z", "1", "2", "3") else name
        out.setdefault(key, []).append(float(v))
    return {k: np.array(v) for k, v in out.items()}


def _box_around(rng, values: np.ndarray, frac: float) -> tuple[float, float]:
    """A box whose layers (``frac`` of its width) leave ``values`` strictly inside."""
    span = values.max() - values.min() + 0.1 * np.abs(values).max() + 1e-3
    lo = values.min() - rng.uniform(0.3, 1.0) * span
    hi = values.max() + rng.uniform(0.3, 1.0) * span
    # widen until each layer ends before the nearest true value
    while frac * (hi - lo) >= min(values.min() - lo, hi - values.max()):
        lo, hi = lo - span, hi + span
    return float(lo), float(hi)


def _place(rng, lo: float, hi: float, width: float) -> float:
    """An estimate in the lower layer, the upper layer or in between."""
    where = rng.integers(3)
    if where == 0:
        return lo + rng.uniform(0, 1) * width
    if where == 1:
        return hi - rng.uniform(0, 1) * width
    return rng.uniform(lo + width, hi - width)


def test_projection_never_raises_vdot_on_the_design_model(lib, vectors, rng):
    """500 random design-model states, random arms, unknowns and unequal gains; per agent a
    box around its true values, the estimates placed in the layers or between them: the
    projected laws' V_dot is at most the unprojected one (1e-9 relative), strictly lower
    where an estimate is pushed outwards inside a layer, the difference is exactly the
    recorded ``residual_projection`` and the design model's residual is the wind-rate term
    plus it."""
    frac = 0.1
    ctrl_fields = lib.parameter_fields("ctrl")
    n_lower, worst_excess, worst_identity = 0, 0.0, 0.0
    for _ in range(500):
        x, load_ref, params = random_design_case(rng, lib, vectors)
        wind, wind_rate = rng.normal(scale=0.3, size=(3, 2)), rng.normal(size=(3, 2))
        ctrl_on = np.array(params["ctrl"])
        for i in range(2):
            t = _named(lib, "truth", params["truth"][:, i])
            ix, iy, iz = t["inertia"]
            true = {
                "mass_kg": t["mass"],
                "inertia_kg_m2": t["inertia"],
                "theta": np.array([(iy - iz) / ix, (iz - ix) / iy, (ix - iy) / iz]),
                "force_n": t["force"] + wind[:, i],  # the wind adds to F_dis
                "torque_n_m": t["torque"],
                "link_mass_kg": _named(lib, "arm", params["arm"][:, i])["link_mass"],
                "tip_load_n": t["tip_load"],
            }
            boxes = {k: _box_around(rng, v, frac) for k, v in true.items()}
            proj = ProjectionParams(enabled=True, layer_fraction=frac, **boxes)
            ctrl_on[:, i] = pack(ctrl_fields, params["gains"][i].fields(proj), "ctrl")
            # the 17 estimates: controller state entries 11..27 of the agent's 46
            x[46 * i + 29 : 46 * i + 46] = [
                _place(rng, lo, hi, frac * (hi - lo)) for lo, hi in proj.boxes()
            ]
        off = design_record(lib, vectors, x, load_ref, params, wind, wind_rate)
        on = design_record(lib, vectors, x, load_ref, {**params, "ctrl": ctrl_on}, wind, wind_rate)
        scale = np.abs(off["Vdot"]) + np.abs(on["Vdot"])
        assert np.all(off["residual_projection"] == 0)
        worst_excess = max(worst_excess, float(np.max((on["Vdot"] - off["Vdot"]) / scale)))
        n_lower += int(np.sum(on["Vdot"] < off["Vdot"] - 1e-6 * scale))
        diff = on["Vdot"] - off["Vdot"]
        worst_identity = max(
            worst_identity,
            float(np.max(np.abs(diff - on["residual_projection"]) / scale)),
            float(
                np.max(
                    np.abs(
                        on["Vdot_residual"]
                        - on["residual_disturbance_rate"]
                        - on["residual_projection"]
                    )
                    / scale
                )
            ),
        )
        assert np.all(on["V"] == off["V"])
    assert worst_excess <= IDENTITY_TOL
    assert worst_identity <= IDENTITY_TOL
    assert n_lower >= 200  # the projection acted in many of the 1000 agent samples
    print(f"projection lowered V_dot in {n_lower} of 1000; worst excess {worst_excess:.1e}")


def test_paper_run_with_projection_keeps_every_estimate_in_bounds(tmp_path):
    """``scenarios/paper_projection.toml``: the link-mass estimate that falls to 0.050 kg with
    the paper's laws stops at its 0.08 kg bound and Theta_psi at 1; every estimate stays in
    its box at every sample; the projection's share of V_dot is never positive (the true
    values lie inside the boxes) and the scenario still meets its criterion."""
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "runtime.simulate", "--scenario",
           str(ROOT / "scenarios" / "paper_projection.toml"), "--out", str(out), "--no-plots"]  # fmt: skip
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert json.loads((out / "metrics.json").read_text())["criterion"]["passed"]
    r = np.load(out / "result.npz")
    names = list(r["estimate_names"])
    est = r["estimates"]
    box = ProjectionParams(enabled=True, link_mass_kg=(0.08, 0.2), tip_load_n=(0.0, 2.0)).boxes()
    for j, (lo, hi) in enumerate(box):
        tol = 1e-9 * (hi - lo)
        assert est[:, :, j].min() >= lo - tol, names[j]
        assert est[:, :, j].max() <= hi + tol, names[j]
    m2 = names.index("m2_hat")
    assert abs(est[:, :, m2].min() - 0.08) < 1e-3  # stopped at its bound (0.050 without)
    theta_psi = names.index("Theta_psi_hat")
    assert est[:, 0, theta_psi].max() > 0.99  # held at 1 (5.1 without)
    p = r["residual_projection"]
    assert p.max() <= 0.0 and p.min() < 0.0


def test_matched_run_with_projection_keeps_the_certificate(lib, vectors, rng):
    """The design model with Table I unknowns, projection on, boxes whose layers hold the
    initial estimates (so that the projection acts from the start) and leave the true
    values outside: along 5 s, V_dot <= 1e-9 (1 + V) at every step, the projection's share
    is never positive and not always zero, and V_dot = nominal + projection (1e-9)."""
    boxes = {
        "mass_kg": (0.95, 3.0),
        "inertia_kg_m2": (2.95e-3, 6e-3),
        "force_n": (-1.0, 1.0),
        "torque_n_m": (-0.1, 0.1),
        "link_mass_kg": (0.079, 0.3),
        "tip_load_n": (0.15, 2.0),
    }
    proj = ProjectionParams(enabled=True, layer_fraction=0.05, **boxes)
    fields = lib.parameter_fields("ctrl")
    gains = [ControllerGains(), ControllerGains(gamma_theta=(1e3, 1e3, 1e4))]  # conftest's
    ctrl = np.asfortranarray(np.column_stack([pack(fields, g.fields(proj), "ctrl") for g in gains]))
    loop, x0 = matched_loop(lib, vectors, rng, table=True, ctrl=ctrl)
    res = loop.run(x0, 5.0, record_every=1)
    assert not res.stopped_early
    s = res.signals
    v, v_dot, p = s["V"], s["Vdot"], s["residual_projection"]
    assert np.all(v_dot <= 1e-9 * (1 + v))
    assert p.max() <= 0.0 and p.min() < 0.0
    scale = 1 + np.abs(v_dot).max()
    assert np.abs(v_dot - s["Vdot_nominal"] - p).max() <= 1e-9 * scale
