"""Wind on each quadrotor: a constant force plus (1 - cos) gusts, world frame."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class GustParams:
    """One (1 - cos) gust: the force rises from 0 to ``peak_n`` and back over ``duration_s``."""

    start_s: float = 10.0
    """Start of the gust [s]."""
    duration_s: float = 2.0
    """Length of the gust [s]."""
    peak_n: tuple[float, float, float] = (0.5, 0.0, 0.0)
    """Peak force [N], world frame."""


@dataclass
class WindParams:
    """Wind force on one quadrotor, world frame."""

    constant_n: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Constant force [N]."""
    gusts: tuple[GustParams, ...] = field(default_factory=tuple)
    """Gusts added to the constant force."""

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Force [N] and its rate [N/s] at times ``t``: two arrays (len(t), 3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        force = np.tile(np.asarray(self.constant_n, dtype=float), (t.size, 1))
        rate = np.zeros_like(force)
        for g in self.gusts:
            phase = (t - g.start_s) / g.duration_s
            inside = ((phase >= 0) & (phase <= 1))[:, None]
            peak = np.asarray(g.peak_n, dtype=float)
            w = 2 * np.pi * phase[:, None]
            force += np.where(inside, 0.5 * peak * (1 - np.cos(w)), 0.0)
            rate += np.where(inside, 0.5 * peak * np.sin(w) * 2 * np.pi / g.duration_s, 0.0)
        return force, rate


def stacked(winds: list[WindParams], t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both agents' force and rate side by side: arrays (len(t), 6)."""
    parts = [w.evaluate(t) for w in winds]
    return np.hstack([p[0] for p in parts]), np.hstack([p[1] for p in parts])
