"""The closed loop linearised about the hover: CasADi's exact Jacobian, its eigenvalues.

What limits the swing feedback's gains is a question for the linearised closed loop: the
whole plant (agents, arms, payload on its cables), the controllers and the references'
filters, about a hover. ``hover_equilibrium`` flies a scenario's start with its load held
at the first pose until the adaptive estimates settle (the start is not an equilibrium:
the arm's offset weight is a torque the estimates must learn); ``jacobian`` is
``d x_dot / d x`` of the family's closed-loop expression (``codegen.closed_loop.Plant``,
exact by automatic differentiation) at that state, with the scenario's parameters;
``spectrum`` sorts its eigenvalues.

``python -m tests.linearise SCENARIO [--set KEY=VALUE ...] --sweep KEY LOW HIGH N`` prints
the eigenvalues of the swing's modes and the spectral abscissa along a gain sweep.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np

from codegen.closed_loop import Plant
from runtime.engine import ClosedLoop
from runtime.library import Library
from runtime.scenario import load_scenario
from runtime.simulate import initial_state, scenario_library
from runtime.trajectory import Waypoints

#: Eigenvalues this close to zero [1/s] are the adaptive laws' and integrators' directions
#: of equilibria (not isolated: e.g. any split of the thrust between m_hat and F_hat).
MARGINAL = 1e-6


def hover(sc):
    """The scenario with its load held at the trajectory's first pose, and no mass step."""
    first = sc.trajectory.poses[0]
    held = Waypoints(np.array([0.0]), first[None, :], sc.trajectory.profile)
    return replace(sc, trajectory=held, events=replace(sc.events, load_mass_step_time_s=np.inf))


def hover_equilibrium(sc, lib: Library, settle_s: float = 30.0) -> np.ndarray:
    """The state after ``settle_s`` of hover from the scenario's start (no noise, no wind)."""
    sc = hover(sc)
    params = sc.param_arrays(lib.parameter_fields)
    loop = ClosedLoop(lib, sc.kind, params, sc.trajectory, sc.simulation.dt_s)
    res = loop.run(initial_state(sc, lib, params), settle_s, record_every=1000)
    return res.x[-1]


class Linearisation:
    """``d x_dot / d x`` of one family's closed loop, as a CasADi Function of the parameters."""

    def __init__(self, kind: str, n_agents: int = 2):
        self.plant = Plant(kind, n_agents)
        ex = self.plant.build(with_lyapunov=False)
        exo = self.plant.exo
        self.names = ["x", "load_ref", "wind", "noise", *self.plant.inputs]
        ins = [self.plant.x, exo.load_ref, exo.wind, exo.noise, *self.plant.inputs.values()]
        x_dot = ex["x_dot"]
        self.function = ca.Function(
            "linearised", ins, [x_dot, ca.jacobian(x_dot, self.plant.x)], self.names,
            ["x_dot", "A"],
        )  # fmt: skip

    def __call__(self, sc, lib: Library, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``x_dot`` and ``A`` at state ``x`` of scenario ``sc`` (load at its first pose)."""
        params = sc.param_arrays(lib.parameter_fields)
        n_ref = self.plant.load_ref.shape[0]
        load_ref = np.zeros(n_ref)
        load_ref[:5] = sc.trajectory.poses[0]
        args = {"x": x, "load_ref": load_ref}
        args["wind"] = np.zeros(self.plant.exo.wind.shape)
        args["noise"] = np.zeros(self.plant.exo.noise.shape)
        for name in self.plant.inputs:
            args[name] = np.asarray(params[name], dtype=float)
        out = self.function(**args)
        return np.asarray(out["x_dot"]).ravel(), np.asarray(out["A"])


def spectrum(a: np.ndarray) -> dict:
    """Eigenvalues of ``a`` and the largest real part among those not marginal."""
    lam = np.linalg.eigvals(a)
    moving = lam[np.abs(lam) > MARGINAL]
    return {"eigenvalues": lam, "abscissa": float(moving.real.max())}


def modes_between(lam: np.ndarray, low: float, high: float) -> np.ndarray:
    """The eigenvalues with ``low <= |Im| <= high`` [rad/s], upper half-plane, by frequency."""
    pick = lam[(lam.imag >= low) & (lam.imag <= high)]
    return pick[np.argsort(pick.imag)]


def payload_modes(a: np.ndarray, payload: slice, share: float = 0.5) -> np.ndarray:
    """The oscillatory eigenvalues (upper half-plane) whose mode is mostly the payload's.

    The share of a mode is the part of its eigenvector's norm in the payload's position
    and velocity, each scaled to a common unit by the mode's frequency (``|lambda| p`` and
    ``v``), against the same for every position-velocity pair of the state: the swing
    modes of a payload hanging on cables.
    """
    lam, vec = np.linalg.eig(a)
    keep = []
    rows = np.arange(payload.start, payload.start + 6)
    for k in np.flatnonzero(lam.imag > MARGINAL):
        v = np.abs(vec[:, k])
        v_payload = np.concatenate([np.abs(lam[k]) * v[rows[:3]], v[rows[3:]]])
        if np.linalg.norm(v_payload) >= share * np.linalg.norm(v):
            keep.append(lam[k])
    keep = np.array(keep)
    return keep[np.argsort(keep.imag)]


def damping(lam: np.ndarray) -> np.ndarray:
    """Damping ratios ``-Re / |lambda|``."""
    return -lam.real / np.abs(lam)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point: eigenvalues along a gain sweep."""
    ap = argparse.ArgumentParser(prog="python -m tests.linearise", description=__doc__)
    ap.add_argument("scenario", type=Path)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--sweep", nargs=4, metavar=("KEY", "LOW", "HIGH", "N"))
    ap.add_argument("--settle", type=float, default=30.0, help="hover before linearising [s]")
    ap.add_argument(
        "--band", nargs=2, type=float, default=None, metavar=("LOW", "HIGH"),
        help="show the eigenvalues in this band of frequencies [rad/s] (default: the payload's)",
    )  # fmt: skip
    args = ap.parse_args(argv)
    sc = load_scenario(args.scenario, args.set)
    lib = scenario_library(sc)
    x = hover_equilibrium(sc, lib, args.settle)
    lin = Linearisation(sc.kind, sc.n_agents)
    x_dot, _ = lin(sc, lib, x)
    print(f"hover after {args.settle:g} s: |x_dot| = {np.linalg.norm(x_dot):.2e}")
    values = [None]
    if args.sweep:
        key, low, high, n = args.sweep
        values = np.linspace(float(low), float(high), int(n))
    for value in values:
        extra = [] if value is None else [f"{key}={value}"]
        sc_k = load_scenario(args.scenario, args.set + extra)
        _, a = lin(sc_k, lib, x)
        spec = spectrum(a)
        if args.band is None:
            block = lib.manifest["state"]["blocks"][sc.kind]["payload"]
            band = payload_modes(a, slice(*block))
        else:
            band = modes_between(spec["eigenvalues"], *args.band)
        shown = ", ".join(f"{m.real:+.3f}{m.imag:+.3f}j (zeta {damping(m):.3f})" for m in band)
        label = "" if value is None else f"{key} = {value:.4g}: "
        print(f"{label}abscissa {spec['abscissa']:+.4f} 1/s; modes: {shown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
