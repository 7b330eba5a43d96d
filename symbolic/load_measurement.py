"""What the swing feedback measures of the payload (beyond the paper): source, noise, delay.

The load-aware references' swing feedback (``load_aware.feedback_references``) reads the
payload's position and velocity and each attachment point's velocity. Two sources give
them, as in the cable-suspended-payload literature:

- **markers** (``from_cables = 0``): motion capture at each attachment point, its position
  and velocity with an error ``(delta_p, delta_v)`` per point;
- **cable directions** (``from_cables = 1``): each vehicle measures its cable's unit vector
  ``q_i`` (end-effector to attachment point, e.g. an encoder on a cable gimbal) and its rate;
  the attachment point is then ``e_i + l_i q_i`` at ``e_i`` the end-effector, with
  ``l_i = L_i + m g / (N k_i)`` the cable's length under its static share of the weight
  (the nominal model: a swing or an uneven share changes the real stretch, an error of this
  source that markers do not have). Errors: ``q_i + delta_q`` normalised again (a small
  rotation of the measured direction, [rad]) and ``q_i' + delta_q'`` [rad/s].

The payload's position and velocity are the mean of the attachment points' (exact for the
nominal bar, whose attachment points are symmetric about its centre).

A measurement that arrives late is modelled by a first-order lag of time constant
``delay`` (its phase at the pendulum's 4.4 rad/s, ``atan(w tau)``, is within 0.3 % of a
pure delay's ``w tau`` for ``tau <= 20 ms``): states ``m' = (y - m) / tau``, the feedback
reads ``m``. With ``delay = 0`` it reads ``y`` and ``m`` stays still.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

SX = ca.SX
#: Error entries per cable: a 3-vector of position (or direction) and one of its rate.
NOISE_PER_CABLE = 6
#: Lag states per cable: the measured attachment point's position and velocity.
STATES_PER_CABLE = 6


@dataclass(frozen=True)
class MeasurementModel:
    """Which source the swing feedback reads and how late.

    ``from_cables`` [-]: 0 for markers at the attachment points, 1 for cable directions;
    ``delay`` [s]: time constant of the first-order lag (0: none);
    ``cable_length`` (N,) [m]: each cable's length under its static share of the weight.
    """

    from_cables: SX
    delay: SX
    cable_length: SX


def measured_attachments(
    attach_pos: SX,
    attach_vel: SX,
    ee_pos: SX,
    ee_vel: SX,
    noise: SX,
    model: MeasurementModel,
) -> tuple[SX, SX]:
    """The attachment points' measured positions and velocities (3, N) each, no delay.

    ``attach_pos``, ``attach_vel``, ``ee_pos``, ``ee_vel`` (3, N): the true attachment
    points and end-effectors [m, m/s]; ``noise`` (6, N): each cable's measurement error,
    ``[delta_p; delta_v]`` [m, m/s] from markers or ``[delta_q; delta_q']`` [rad, rad/s]
    from cable directions.
    """
    n = attach_pos.shape[1]
    pos, vel = [], []
    for i in range(n):
        e, v_e = ee_pos[:, i], ee_vel[:, i]
        span = attach_pos[:, i] - e
        span_len = ca.norm_2(span)
        q = span / span_len
        # the unit vector's rate: the relative velocity's part normal to the cable
        q_dot = (attach_vel[:, i] - v_e - q * ca.dot(q, attach_vel[:, i] - v_e)) / span_len
        q_meas = q + noise[0:3, i]
        q_meas = q_meas / ca.norm_2(q_meas)
        q_dot_meas = q_dot + noise[3:6, i]
        from_cable_pos, from_cable_vel = from_cable(
            e, v_e, q_meas, q_dot_meas, model.cable_length[i]
        )
        marker_pos = attach_pos[:, i] + noise[0:3, i]
        marker_vel = attach_vel[:, i] + noise[3:6, i]
        c = model.from_cables
        pos.append((1 - c) * marker_pos + c * from_cable_pos)
        vel.append((1 - c) * marker_vel + c * from_cable_vel)
    return ca.horzcat(*pos), ca.horzcat(*vel)


def from_cable(ee_pos: SX, ee_vel: SX, direction: SX, direction_rate: SX, length: SX):
    """An attachment point's position and velocity from its cable's unit vector and rate.

    ``ee_pos``, ``ee_vel`` (3,): the cable's top, the end-effector [m, m/s]; ``direction``
    (3,): the unit vector from it to the attachment point, ``direction_rate`` its rate
    [1/s]; ``length`` [m]: the cable's length (under its static share of the weight).
    """
    return ee_pos + length * direction, ee_vel + length * direction_rate


def delayed(measured: SX, lag_state: SX, delay: SX) -> tuple[SX, SX]:
    """What the feedback reads and the lag's rate: ``(m, (y - m) / tau)``, or ``(y, 0)``.

    ``measured`` ``y`` and ``lag_state`` ``m`` are stacked alike (``STATES_PER_CABLE`` per
    cable); ``delay`` ``tau`` [s].
    """
    on = ca.if_else(delay > 0, 1, 0)
    rate = on * (measured - lag_state) / ca.fmax(delay, 1e-12)
    return on * lag_state + (1 - on) * measured, rate


def stack(pos: SX, vel: SX) -> SX:
    """``[p_1; v_1; p_2; v_2; ...]`` of (3, N) positions and velocities (the lag's layout)."""
    return ca.vertcat(*[ca.vertcat(pos[:, i], vel[:, i]) for i in range(pos.shape[1])])


def unstack(y: SX, n: int) -> tuple[SX, SX]:
    """Inverse of ``stack``: (3, n) positions and velocities."""
    k = STATES_PER_CABLE
    pos = ca.horzcat(*[y[k * i : k * i + 3] for i in range(n)])
    vel = ca.horzcat(*[y[k * i + 3 : k * i + 6] for i in range(n)])
    return pos, vel


def payload_motion(pos: SX, vel: SX) -> tuple[SX, SX]:
    """The payload's position and velocity [m, m/s]: the attachment points' mean."""
    n = pos.shape[1]
    return ca.sum2(pos) / n, ca.sum2(vel) / n
