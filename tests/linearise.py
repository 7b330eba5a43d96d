"""The closed loop linearised about the hover: CasADi's exact Jacobian, its eigenvalues.

What limits the swing feedback's gains is a question for the linearised closed loop: the
whole plant (agents, arms, payload on its cables), the controllers and the references'
filters, about a hover. ``runtime.studies.sampling.settled_hover`` flies a scenario's start with
its load held at the first pose until the adaptive estimates settle (the start is not an
equilibrium: the arm's offset weight is a torque the estimates must learn);
``Linearisation`` is ``d x_dot / d x`` of the family's closed-loop expression
(``codegen.closed_loop.Plant``, exact by automatic differentiation) at that state, with the
scenario's parameters; ``swing_locus`` follows the payload's horizontal swing modes (along
the bar, across it, and its twist) as a gain moves, from where they are at its first value.

``python -m tests.linearise SCENARIO [--set KEY=VALUE ...] --sweep KEY LOW HIGH N`` prints
the spectral abscissa and the swing modes along the sweep, and the first value at which
the loop is unstable.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import casadi as ca
import numpy as np

from codegen.closed_loop import Plant
from runtime.analysis.flight import scenario_library
from runtime.core.library import Library
from runtime.scenario import load_scenario
from runtime.studies.sampling import settled_hover

#: Eigenvalues this close to zero [1/s] are the adaptive laws' and integrators' directions
#: of equilibria (not isolated: e.g. any split of the thrust between m_hat and F_hat).
MARGINAL = 1e-6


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


def abscissa(lam: np.ndarray) -> float:
    """The largest real part among the eigenvalues that are not marginal [1/s]."""
    return float(lam[np.abs(lam) > MARGINAL].real.max())


def swing_modes(a: np.ndarray, payload_start: int, band=(3.0, 30.0)) -> np.ndarray:
    """The oscillatory eigenvalues whose mode is mostly the payload's horizontal motion.

    Upper half-plane, ``|lambda|`` in ``band`` [rad/s], with the payload's horizontal
    velocity or yaw rate (state entries ``vx, vy, wz`` after ``payload_start``) the
    largest entry of the eigenvector within half: the swings along and across the bar and
    its twist, at hover.
    """
    lam, vec = np.linalg.eig(a)
    rows = [payload_start + 3, payload_start + 4, payload_start + 12]
    out = []
    for k in range(lam.size):
        if lam[k].imag <= MARGINAL or not band[0] <= abs(lam[k]) <= band[1]:
            continue
        v = np.abs(vec[:, k])
        if v[rows].max() >= 0.5 * v.max():
            out.append(lam[k])
    return np.array(sorted(out, key=lambda z: z.imag))


def swing_locus(scenario: Path, overrides: list[str], key: str, values, settle_s: float = 60.0):
    """The swing modes and the abscissa along ``key``'s ``values`` (each an override).

    The modes are followed from the first value by nearest eigenvalue, on a grid four times
    finer than ``values``. Returns ``rows`` (value, abscissa, modes) at ``values`` and the
    first grid value at which the abscissa is positive (None: stable throughout).
    """
    values = np.asarray(values, float)
    sc = load_scenario(scenario, overrides)
    lib = scenario_library(sc)
    x = settled_hover(sc, lib, settle_s)
    lin = Linearisation(sc.kind, sc.n_agents)
    start = lib.manifest["state"]["blocks"][sc.kind]["payload"][0]
    fine = np.unique(np.concatenate([np.linspace(values[0], values[-1], 4 * len(values)), values]))
    tracked, rows, limit = None, [], None
    for v in fine:
        _, a = lin(load_scenario(scenario, [*overrides, f"{key}={v}"]), lib, x)
        lam = np.linalg.eigvals(a)
        upper = lam[lam.imag > MARGINAL]
        if tracked is None:
            tracked = swing_modes(a, start)
        else:
            tracked = np.array([upper[np.argmin(np.abs(upper - t))] for t in tracked])
        ab = abscissa(lam)
        if limit is None and ab > MARGINAL:
            limit = float(v)
        if np.any(np.isclose(v, values)):
            rows.append((float(v), ab, tracked.copy()))
    return rows, limit


def damping(lam: np.ndarray) -> np.ndarray:
    """Damping ratios ``-Re / |lambda|``."""
    return -lam.real / np.abs(lam)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point: the swing modes along a gain sweep."""
    ap = argparse.ArgumentParser(prog="python -m tests.linearise", description=__doc__)
    ap.add_argument("scenario", type=Path)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--sweep", nargs=4, required=True, metavar=("KEY", "LOW", "HIGH", "N"))
    ap.add_argument("--settle", type=float, default=60.0, help="hover before linearising [s]")
    args = ap.parse_args(argv)
    key, low, high, n = args.sweep
    values = np.linspace(float(low), float(high), int(n))
    rows, limit = swing_locus(args.scenario, args.set, key, values, args.settle)
    for v, ab, modes in rows:
        shown = ", ".join(f"{abs(m):.2f} rad/s zeta {damping(m):.2f}" for m in modes)
        print(f"{key} = {v:.4g}: abscissa {ab:+.4f} 1/s; swing modes {shown}")
    print(f"unstable from {key} = {limit:.4g}" if limit is not None else "stable throughout")
    return 0


if __name__ == "__main__":
    sys.exit(main())
