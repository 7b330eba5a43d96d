"""IPOPT through CasADi's ``nlpsol`` over a tuning's objective, given as CasADi callbacks.

The objective and its gradient come from the tuning's reverse sweeps (``Objective``), not
from CasADi expressions: ``Value`` evaluates the objective and hands IPOPT ``Gradient`` as
its Jacobian; the Hessian is IPOPT's limited-memory approximation. ``Iterations`` reports
each accepted iterate.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np


class Gradient(ca.Callback):
    """The objective's gradient (a row) at ``u``: inputs ``u`` and the nominal value."""

    def __init__(self, objective: Callable, n: int):
        ca.Callback.__init__(self)
        self.objective, self.n = objective, n
        self.construct("tuning_gradient", {})

    def get_n_in(self):  # noqa: D102
        return 2

    def get_n_out(self):  # noqa: D102
        return 1

    def get_sparsity_in(self, i):  # noqa: D102
        return ca.Sparsity.dense(self.n, 1) if i == 0 else ca.Sparsity.dense(1, 1)

    def get_sparsity_out(self, i):  # noqa: D102
        return ca.Sparsity.dense(1, self.n)

    def eval(self, arg):  # noqa: D102
        return [ca.DM(self.objective(np.asarray(arg[0]).ravel())[1]).T]


class Value(ca.Callback):
    """The objective at ``u``, with ``Gradient`` as its Jacobian."""

    def __init__(self, objective: Callable, n: int):
        ca.Callback.__init__(self)
        self.objective, self.n = objective, n
        self.grad = Gradient(objective, n)
        self.construct("tuning_objective", {})

    def get_n_in(self):  # noqa: D102
        return 1

    def get_n_out(self):  # noqa: D102
        return 1

    def get_sparsity_in(self, i):  # noqa: D102
        return ca.Sparsity.dense(self.n, 1)

    def has_jacobian(self):  # noqa: D102
        return True

    def get_jacobian(self, name, inames, onames, opts):  # noqa: D102
        return self.grad

    def eval(self, arg):  # noqa: D102
        return [self.objective(np.asarray(arg[0]).ravel())[0]]


class Iterations(ca.Callback):
    """``on_iteration(u)`` at each of IPOPT's iterations after its start (iteration 0)."""

    def __init__(self, n: int, on_iteration: Callable[[np.ndarray], None]):
        ca.Callback.__init__(self)
        self.n, self.calls, self.on_iteration = n, 0, on_iteration
        self.construct("tuning_iterations", {})

    def get_n_in(self):  # noqa: D102
        return ca.nlpsol_n_out()

    def get_n_out(self):  # noqa: D102
        return 1

    def get_name_in(self, i):  # noqa: D102
        return ca.nlpsol_out(i)

    def get_sparsity_in(self, i):  # noqa: D102
        name = ca.nlpsol_out(i)
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.n, 1)
        return ca.Sparsity.dense(1, 1) if name == "f" else ca.Sparsity(0, 0)

    def eval(self, arg):  # noqa: D102
        self.calls += 1
        if self.calls > 1:
            self.on_iteration(np.asarray(arg[0]).ravel())
        return [0]


def minimize_ipopt(objective: Callable, u0, bounds, iterations: int, on_iteration) -> dict:
    """IPOPT from ``u0`` within ``bounds`` for at most ``iterations``: the point, its status."""
    n = len(u0)
    value, steps = Value(objective, n), Iterations(n, on_iteration)
    x = ca.MX.sym("u", n)
    opts = {
        "ipopt": {
            "max_iter": iterations,
            "hessian_approximation": "limited-memory",
            "print_level": 0,
            "sb": "yes",
        },
        "print_time": False,
        "iteration_callback": steps,
    }
    solver = ca.nlpsol("tuning", "ipopt", {"x": x, "f": value(x)}, opts)
    sol = solver(x0=u0, lbx=bounds[0], ubx=bounds[1])
    stats = solver.stats()
    return {
        "u": np.asarray(sol["x"]).ravel(),
        "message": str(stats["return_status"]),
        "iterations": int(stats["iter_count"]),
    }
