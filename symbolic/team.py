"""N aerial manipulators and any rigid payload (beyond the paper's two agents and a bar).

The payload is a ``payload.PayloadModel`` with one cable per agent (cable i to agent i).
Its desired pose keeps the reference layout of (6), ``[x, y, z, alpha, beta]`` of the
centre of mass: the desired rotation is ``load_aware.bar_rotation(alpha, beta)``
(``Rz(alpha) Ry(-beta)``), so body x points along heading ``alpha`` at elevation ``beta``
and body y stays horizontal (no desired roll). For the bar this is the paper's attitude.

Two kinds of references, each agent's from the same desired motion:

* ``vertical_references``: the paper's controller for any N. The rigid-body generalisation
  of (6): each end-effector straight above its attachment point at its cable's length,
  ``e_i = p + R a_i + L_i e3`` (quasi-static, vertical, unstretched cables). For the bar
  (``a_{1,2} = -/+ (L_L / 2) e1``) it is (6).
* the load-aware references of ``symbolic/load_aware.py``, whose wrench split
  (``distribute_wrench``) already takes any attachment points: the lever rule for two on
  one line, the minimum-norm cable forces of the grasp matrix for N >= 3 points not on
  one line. With the swing feedback, what is measured is the attachment points' centroid;
  ``centroid_offset`` turns it into the centre of mass along the desired attitude.
"""

from __future__ import annotations

import casadi as ca

from symbolic.load_aware import bar_rotation
from symbolic.payload import PayloadModel, attachment_points

SX = ca.SX
E3 = ca.DM([0.0, 0.0, 1.0])


def _levels(load_ref: SX, n: int) -> list[SX]:
    return [load_ref[5 * k : 5 * k + 5] for k in range(n)]


def _differentiate(p: SX, levels: list[SX], n_rates: int) -> list[SX]:
    """``p`` and its first ``n_rates`` time derivatives along ``levels`` (exact)."""
    out = [p]
    for k in range(n_rates):
        out.append(ca.jtimes(out[-1], ca.vertcat(*levels[: k + 1]), ca.vertcat(*levels[1 : k + 2])))
    return out


def vertical_targets(pose: SX, model: PayloadModel) -> list[SX]:
    """End-effector positions above each attachment point of the payload at ``pose``."""
    rot = bar_rotation(pose[3], pose[4])
    return [
        pose[0:3] + rot @ model.attach[:, i] + model.cable_length[i] * E3
        for i in range(model.n_cables)
    ]


def vertical_references(load_ref: SX, model: PayloadModel) -> list[dict[str, SX]]:
    """Each agent's desired end-effector ``p``, ``v``, ``a``, ``j`` (the rigid-body (6)).

    ``load_ref`` stacks the pose and at least three derivatives (5 entries each).
    """
    levels = _levels(load_ref, 4)
    out = []
    for target in vertical_targets(levels[0], model):
        p, v, a, j = _differentiate(target, levels, 3)
        out.append({"p": p, "v": v, "a": a, "j": j})
    return out


def centroid_offset(load_ref: SX, model: PayloadModel) -> tuple[SX, SX]:
    """Desired position and velocity of the attachment points' centroid relative to the CoM.

    ``R_d a_mean`` and its rate along the desired attitude: zero for a payload whose
    attachment points are centred on its centre of mass (the bar, a centred triangle).
    """
    levels = _levels(load_ref, 2)
    mean = ca.sum2(model.attach) / model.n_cables
    offset = bar_rotation(levels[0][3], levels[0][4]) @ mean
    return offset, ca.jtimes(offset, levels[0], levels[1])


def swing(x_payload: SX, ee_pos: SX, model: PayloadModel) -> SX:
    """How far the payload hangs off its end-effectors [m]: the swing of a payload of N cables.

    ``mean_i (a_i - e_i) + mean_i(L_i) e3``: the mean offset of each attachment point from
    its end-effector, less the cables' mean length straight down. At rest on vertical
    cables it is the cables' mean stretch, downwards (sub-millimetre for stiff cables); its
    horizontal part is the mean pendulum displacement of the cables.
    """
    attach_pos, _ = attachment_points(x_payload, model)
    n = model.n_cables
    return ca.sum2(attach_pos - ee_pos) / n + (ca.sum1(model.cable_length) / n) * E3
