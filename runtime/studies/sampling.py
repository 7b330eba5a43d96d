"""``python -m runtime.sampling SCENARIO``: the sampled controllers' stability at the hover.

A controller sampled every ``T`` with its inputs held (``simulation.controller = "zoh"``)
is a map ``x_(k+1) = F(x_k)`` of the whole closed loop over one period, the generated
``<kind>_zoh_period``. At a hover its fixed point is the continuous loop's equilibrium
(the controller's rates vanish there, so its inputs stay put); the loop is stable there
when every eigenvalue of ``dF/dx`` lies inside the unit circle, but for the directions of
equilibria of the adaptive laws (eigenvalue 1). ``spectral_radius`` settles the hover with
the continuous loop, differentiates the period map by central differences in the
generated C, and returns the largest modulus with the state entries of its mode: a gain
too high for ``T`` shows as a mode outside the circle, often at ``-1`` (the input's sign
alternating every sample). The check reads the gains against the sample period of the
scenario as written (its ``dt_s`` times the manifest's ``zoh_substeps``).
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from runtime.core import layout
from runtime.core.engine import ClosedLoop
from runtime.core.library import Library, LibraryError
from runtime.core.trajectory import Waypoints
from runtime.io.cli import CommandParser
from runtime.scenario import Scenario, ScenarioError, load_scenario

#: Eigenvalues within this of 1 are the adaptive laws' directions of equilibria.
UNIT = 1e-5


def hover_scenario(sc: Scenario) -> Scenario:
    """The scenario with its load held at the trajectory's first pose, and no mass step."""
    first = sc.trajectory.poses[0]
    held = Waypoints(np.array([0.0]), first[None, :], sc.trajectory.profile)
    return replace(sc, trajectory=held, events=replace(sc.events, load_mass_step_time_s=np.inf))


def settled_hover(sc: Scenario, lib: Library, settle_s: float = 40.0) -> np.ndarray:
    """The state after ``settle_s`` of hover (continuous controllers, no noise, no wind)."""
    from runtime.analysis.flight import initial_state

    sc = hover_scenario(sc)
    params = sc.param_arrays(lib.parameter_fields)
    loop = ClosedLoop(lib, sc.kind, params, sc.trajectory, sc.simulation.dt_s)
    res = loop.run(initial_state(sc, lib, params), settle_s, record_every=1000)
    return res.x[-1]


def period_jacobian(sc: Scenario, lib: Library, x: np.ndarray, step: float = 1e-6):
    """``dF/dx`` of the zero-order-hold period at state ``x``, central differences [-].

    Each entry is perturbed by ``step (1 + |x_j|)``; the hover's reference, no wind, no
    noise, no mass step. Returns the matrix and ``|F(x) - x|`` (0 at a fixed point).
    """
    sc = hover_scenario(sc)
    params = sc.param_arrays(lib.parameter_fields)
    fn = lib.function(f"{sc.kind}_zoh_period")
    shapes = {p.name: p for p in fn.inputs}
    n_ref, n_stages = shapes["load_ref_stages"].shape
    ref = np.zeros(n_ref)
    ref[: layout.size("load_pose")] = sc.trajectory.poses[0]  # at rest: no derivatives
    given = {
        "t": np.zeros(1),
        "dt": np.array([sc.simulation.dt_s]),
        "load_ref_stages": np.asfortranarray(np.tile(ref[:, None], (1, n_stages))),
        "wind_stages": shapes["wind_stages"].array(),
        "noise": shapes["noise"].array(),
        "events": np.array([sc.events.load_mass_after_kg, np.inf]),
    }
    for name in shapes:
        if name not in given and name != "x":
            given[name] = np.asfortranarray(np.asarray(params[name], dtype=float))

    def period(state):
        return fn(x=np.asarray(state, dtype=float), **given)["x_next"].ravel()

    jac = np.empty((x.size, x.size))
    for j in range(x.size):
        h = step * (1 + abs(x[j]))
        up, down = x.copy(), x.copy()
        up[j] += h
        down[j] -= h
        jac[:, j] = (period(up) - period(down)) / (2 * h)
    return jac, float(np.linalg.norm(period(x) - x))


def spectral_radius(sc: Scenario, lib: Library, settle_s: float = 40.0) -> dict:
    """The largest eigenvalue modulus of the period map at the hover, and its mode.

    Returns ``radius``, ``period_s``, ``fixed_point_error`` and ``modes``: the three
    largest, each with its modulus, its angle [rad] (pi: the sign alternating each
    sample) and the five state entries that carry most of it.
    """
    if sc.simulation.controller != "zoh":
        raise ScenarioError(f"{sc.path}: simulation.controller: not a zero-order-hold scenario")
    x = settled_hover(sc, lib, settle_s)
    jac, fixed = period_jacobian(sc, lib, x)
    lam, vec = np.linalg.eig(jac)
    moving = np.flatnonzero(np.abs(lam - 1) > UNIT)
    order = moving[np.argsort(-np.abs(lam[moving]))]
    names = state_names(lib, sc.kind, x.size)
    modes = []
    for k in order[:6]:
        if lam[k].imag < 0:  # one of each conjugate pair
            continue
        v = np.abs(vec[:, k])
        top = np.argsort(-v)[:5]
        modes.append(
            {
                "modulus": float(abs(lam[k])),
                "angle_rad": float(abs(np.angle(lam[k]))),
                "states": [names[i] for i in top],
            }
        )
    sub = int(lib.manifest["zoh_substeps"])
    return {
        "radius": float(np.abs(lam[moving]).max()) if moving.size else 0.0,
        "period_s": sub * sc.simulation.dt_s,
        "fixed_point_error": fixed,
        "modes": modes[:3],
    }


def state_names(lib: Library, kind: str, n_x: int) -> list[str]:
    """Names of the closed-loop state's entries: each agent's (``x[UAV1]``), then the rest's."""
    agent = lib.manifest["state"]["agent"]
    blocks = lib.manifest["state"]["blocks"][kind]
    n_agents = blocks["agents"][1] // len(agent)
    names = [f"{a}[UAV{i + 1}]" for i in range(n_agents) for a in agent]
    for block, (lo, hi) in blocks.items():
        if block != "agents":
            names += [f"{block}[{j}]" for j in range(hi - lo)]
    return names + [f"x[{j}]" for j in range(len(names), n_x)]


def describe(check: dict) -> str:
    """One line: stable or not at the sample rate, with the largest mode."""
    rate = 1.0 / check["period_s"]
    mode = check["modes"][0] if check["modes"] else None
    shown = (
        ""
        if mode is None
        else (
            f"; largest mode {mode['modulus']:.4f} at {mode['angle_rad']:.2f} rad/sample "
            f"({', '.join(mode['states'][:3])})"
        )
    )
    verdict = "stable" if check["radius"] < 1 else "UNSTABLE"
    return (
        f"sampled at {rate:.0f} Hz the loop is {verdict} at the hover "
        f"(spectral radius {check['radius']:.4f}{shown})"
    )


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    from runtime.analysis.flight import scenario_library

    parser = CommandParser(
        "python -m runtime.sampling",
        __doc__,
        "exit codes: 0 stable at the hover; 1 unstable; 2 bad input",
    )
    parser.add_argument("scenario", type=Path, help="a scenario with simulation.controller = zoh")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a scenario value (TOML syntax)")  # fmt: skip
    parser.add_argument("--settle", type=float, default=40.0, help="hover before the check [s]")
    args = parser.parse_args(argv)
    try:
        sc = load_scenario(args.scenario, args.set)
        lib = scenario_library(sc)
        check = spectral_radius(sc, lib, args.settle)
    except (ScenarioError, LibraryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(describe(check))
    for mode in check["modes"]:
        print(
            f"  {mode['modulus']:.5f} at {mode['angle_rad']:.3f} rad: {', '.join(mode['states'])}"
        )
    return 0 if check["radius"] < 1 else 1


if __name__ == "__main__":
    sys.exit(main())
