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
