"""The closed loops: the agents, their controllers, the load; and the controllers' design model.

State of agent i (46): ``[q (9), q_dot (9), controller state (28)]``; the closed loop
stacks the agents in order (92 for the paper's two; the swinging payload's 13 after them).
``load_ref`` (20) is the desired load pose and its first three derivatives (30, five
derivatives, for the load-aware references of ``load_aware``, which any closed loop takes
as ``refs``).

Two plants:

* ``paper``: each aerial manipulator is the coupled multibody of
  ``aerial_manipulator`` (exact (3) + (5), its Hamel form in body velocities, which the
  tests check against the Euler-angle Lagrangian), the load is quasi-static (7)-(10) and
  pulls each end-effector with ``-T_L,i``;
* ``design``: each agent is the controllers' design model: ``m zeta_ddot = u - m g mu3 +
  F_dis`` with the commanded thrust vector, attitude (4), arm (5) with a constant tip
  load; constant unknown ``m``, ``I``, ``F_dis``, ``tau_dis``, link masses, tip load.

For both, ``V`` per agent (quadrotor (21) + arm) is a function of the state, and
``V_dot`` is its derivative along the closed-loop vector field (``jtimes``), split as
nominal (22) + residual. For the paper plant the design model's unknowns are defined
from the plant itself (module ``lyapunov``):
``m = m_uav + sum m_k``, ``I`` = the whole aerial manipulator's inertia with the joints
held at the rest posture (``locked_inertia``),
``F_dis = m zeta_ddot - R mu3 F + m g mu3``, ``tau_dis = I Phi_ddot - (I_y - I_z)
theta_dot psi_dot - tau`` (and cyclic), tip load = vertical cable tension. The residual
is then exactly ``lag + disturbance_rate + arm_coupling + projection`` -- an accounting
identity about the controller, true for any plant since the disturbances are defined by the
plant, not evidence that the plant is right:

* ``lag = e2^T (R mu3 F - u) / m`` (attitude lags the commanded thrust vector);
* ``disturbance_rate = F~^T g_F^-1 F_dis_dot / m + sum tau~ tau_dis_dot / (g_tau I)
  + f~_tip f_tip_dot / g_tip`` (the last zero on the quasi-static plant, whose cables' vertical
  pull is constant between load-mass steps);
* ``arm_coupling = s^T (d + Phi_n(a_hat) - Phi_t(a) + Y_n a~)``, with ``d`` the torque
  the fixed-base arm model (5) misses (base motion, horizontal cable pull);
* ``projection = sum (theta - est) (rate - rate_projected) / g`` over the 17 estimates:
  zero with the paper's laws, <= 0 while the true values lie inside the bounds' inner box
  (``symbolic/projection.py``).
On the design model the residual is ``disturbance_rate + projection``.

The stages, each a module: ``layout`` (the state built from its parts), ``parts`` (the
parameters as symbols), ``agent`` (one agent in the loop), ``multibody`` (the paper's and
the swinging plant), ``design`` (the design model), ``baseline`` (the geometric controls).
"""

from symbolic.closed_loop.agent import agent_closed_loop
from symbolic.closed_loop.baseline import geometric_controls
from symbolic.closed_loop.design import design_closed_loop
from symbolic.closed_loop.layout import (
    E3,
    N_AGENT,
    N_NOISE,
    N_PLANT,
    N_REF,
    agent_slice,
    measurement_lag_slice,
    payload_slice,
    reference_filter_slice,
    split_agent,
)
from symbolic.closed_loop.multibody import (
    load_coupling,
    paper_closed_loop,
    paper_references,
    swing_closed_loop,
    swing_coupling,
)
from symbolic.closed_loop.parts import (
    AgentPlant,
    DesignTruth,
    Exogenous,
    Limits,
    LoadParams,
    locked_inertia,
    saturate,
)

__all__ = [
    "AgentPlant",
    "DesignTruth",
    "E3",
    "Exogenous",
    "Limits",
    "LoadParams",
    "N_AGENT",
    "N_NOISE",
    "N_PLANT",
    "N_REF",
    "agent_closed_loop",
    "agent_slice",
    "design_closed_loop",
    "geometric_controls",
    "load_coupling",
    "locked_inertia",
    "measurement_lag_slice",
    "paper_closed_loop",
    "paper_references",
    "payload_slice",
    "reference_filter_slice",
    "saturate",
    "split_agent",
    "swing_closed_loop",
    "swing_coupling",
]
