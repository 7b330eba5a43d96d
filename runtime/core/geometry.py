"""Geometry of the recorded load shared by the figures, the videos and the checks."""

from __future__ import annotations

import numpy as np


def bar_direction(load_att: np.ndarray) -> np.ndarray:
    """The bar's unit axis ``d(alpha, beta)`` (T, 3) of (6) from ``[alpha, beta]`` (T, 2)."""
    a, b = load_att[:, 0], load_att[:, 1]
    return np.stack([np.cos(b) * np.cos(a), np.cos(b) * np.sin(a), np.sin(b)], axis=1)


def bar_ends(load_pos: np.ndarray, load_att: np.ndarray, length: float) -> np.ndarray:
    """Attachment points (T, 2, 3) of a bar at ``load_pos`` (T, 3) along ``d(alpha, beta)``.

    Cable 1 hangs from ``p - (l/2) d``, cable 2 from ``p + (l/2) d`` (the load's (7)-(9);
    on the swinging plant ``load_att`` is the payload's own body-x axis, the same points).
    """
    d = bar_direction(load_att)
    return np.stack([load_pos - 0.5 * length * d, load_pos + 0.5 * length * d], axis=1)


def rotation_from_quaternion(quat: np.ndarray) -> np.ndarray:
    """World-from-body rotations (T, 3, 3) of quaternions ``[w, x, y, z]`` (T, 4), normalised."""
    q = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def load_points(sc, signals: dict[str, np.ndarray]) -> np.ndarray:
    """The recorded payload's attachment points (T, N, 3) for the scenario ``sc``.

    A team's from its payload's pose (``payload_quat``) and attachment points; the paper's
    bar's from ``bar_ends``.
    """
    if sc.plant == "team":
        rot = rotation_from_quaternion(signals["payload_quat"])
        arms = rot @ np.array(sc.team_payload.attach_m).T  # (T, 3, N)
        return signals["load_pos"][:, None, :] + arms.transpose(0, 2, 1)
    return bar_ends(signals["load_pos"], signals["load_att"], sc.load.length_m)


def payload_name(sc) -> str:
    """What the payload is, to label it: a team's kind (``box``, ``plate`` ...), else ``bar``."""
    return sc.payload.kind if sc.plant == "team" else "bar"


def fitted_box(points: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounds ``(lo, hi)`` (3,) of ``points`` (..., 3), ``margin`` [m] on every side.

    NaN is ignored. A view fitted to the data, to be drawn at equal scales.
    """
    pts = points.reshape(-1, 3)
    return np.nanmin(pts, axis=0) - margin, np.nanmax(pts, axis=0) + margin
