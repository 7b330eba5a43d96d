"""The closed-loop state built from its parts: each agent's block, the payload's, the filters'."""

from __future__ import annotations

import casadi as ca

from symbolic import payload as payload_mod
from symbolic.controller import N_STATE
from symbolic.layout import COORDINATES

SX = ca.SX


E3 = ca.DM([0.0, 0.0, 1.0])


#: An agent's plant state: its coordinates q and their rates.
N_PLANT = 2 * COORDINATES.size


N_AGENT = N_PLANT + N_STATE


N_REF = 20


#: Rows of an agent's measurement error (its ``q``); a family may stack more below them.
N_NOISE = 9


def agent_slice(i: int) -> slice:
    """Slice of agent ``i`` (from 0) in the closed-loop state."""
    return slice(N_AGENT * i, N_AGENT * (i + 1))


def split_agent(x_agent: SX) -> tuple[SX, SX, SX]:
    """``(q, q_dot, xc)`` of one agent's state."""
    n_q = COORDINATES.size
    return x_agent[0:n_q], x_agent[n_q:N_PLANT], x_agent[N_PLANT:N_AGENT]


def payload_slice(n_agents: int) -> slice:
    """Slice of the payload's state in the swinging closed loop's state (after the agents)."""
    return slice(n_agents * N_AGENT, n_agents * N_AGENT + payload_mod.N_STATE)


def reference_filter_slice(n_filter: int, n_agents: int) -> slice:
    """Slice of the ``n_filter`` states after the payload's (the references' filter)."""
    start = payload_slice(n_agents).stop
    return slice(start, start + n_filter)


def measurement_lag_slice(n_filter: int, n_lag: int, n_agents: int) -> slice:
    """Slice of the ``n_lag`` states after the references' filter (the measurement's lag)."""
    start = reference_filter_slice(n_filter, n_agents).stop
    return slice(start, start + n_lag)
