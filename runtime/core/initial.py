"""Initial states: each aerial manipulator hovering with its end-effector at the desired point."""

from __future__ import annotations

import numpy as np

from runtime.core import layout
from runtime.core.library import Library
from runtime.core.trajectory import Waypoints

CONTROLLED = [0, 1, 2, 5, 6, 7, 8]


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def hover_state(
    lib: Library,
    arm: np.ndarray,
    load: np.ndarray,
    trajectory: Waypoints,
    eta: list[np.ndarray],
    psi: list[float],
    estimates: list[np.ndarray],
    offsets: list[np.ndarray] | None = None,
    ee_targets: np.ndarray | None = None,
) -> np.ndarray:
    """Closed-loop state at t = 0: level quadrotors at rest, arms at ``eta``.

    Each end-effector sits at its desired position from (6) for the trajectory's first
    pose, or at column i of ``ee_targets`` (3, N) when given (a team, ``load`` unused;
    plus ``offsets[i]`` [m] for the quadrotor, if given); the NSB references start
    at the measured coordinates, the command filter at level, the estimates as given
    (17 per agent, ``manifest['state']['estimate_names']`` order).
    """
    if ee_targets is None:
        des = lib.function("ee_desired_from_load")(
            load_pose=trajectory.evaluate([0.0])[0, : layout.size("load_pose")], load=load
        )
        ee_targets = np.column_stack([des[f"ee_{i + 1}"] for i in range(len(eta))])
    kin = lib.function("arm_kinematics")
    parts = []
    for i in range(len(eta)):
        ee_body = kin(eta=eta[i], arm=arm[:, i])["ee"]
        zeta = ee_targets[:, i] - _rz(psi[i]) @ ee_body
        if offsets is not None:
            zeta = zeta + offsets[i]
        q = np.concatenate([zeta, [0.0, 0.0, psi[i]], eta[i]])
        xc = np.concatenate([q[CONTROLLED], np.zeros(4), estimates[i]])
        parts.append(np.concatenate([q, np.zeros(9), xc]))
    return np.concatenate(parts)
