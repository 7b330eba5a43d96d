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

    def evaluate(
        self, t: np.ndarray, force: np.ndarray | None = None, rate: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Force [N] and its rate [N/s] at times ``t``: two arrays (len(t), 3).

        Writes into ``force`` and ``rate`` when given (views are fine); with ``force``
        given and ``rate`` not, the rate is not computed.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        want_rate = force is None or rate is not None
        force = np.empty((t.size, 3)) if force is None else force
        force[:] = np.asarray(self.constant_n, dtype=float)
        if want_rate:
            rate = np.zeros((t.size, 3)) if rate is None else rate
            rate[:] = 0.0
        for g in self.gusts:
            phase = (t - g.start_s) / g.duration_s
            inside = (phase >= 0) & (phase <= 1)
            if not inside.any():
                continue
            peak = np.asarray(g.peak_n, dtype=float)
            w = 2 * np.pi * phase[inside, None]
            force[inside] += 0.5 * peak * (1 - np.cos(w))
            if want_rate:
                rate[inside] += 0.5 * peak * np.sin(w) * 2 * np.pi / g.duration_s
        return force, rate


def stacked(
    winds: list[WindParams], t: np.ndarray, rate: bool = True, out: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """Both agents' force and rate side by side: arrays (len(t), 6); no rate if not ``rate``.

    The force goes into ``out`` (len(t), 6) when given (a view is fine).
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    force = np.empty((t.size, 3 * len(winds))) if out is None else out
    rates = np.empty((t.size, 3 * len(winds))) if rate else None
    for i, w in enumerate(winds):
        cols = slice(3 * i, 3 * i + 3)
        w.evaluate(t, force[:, cols], rates[:, cols] if rate else None)
    return force, rates
