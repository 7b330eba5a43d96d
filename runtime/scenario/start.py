"""The start of a flight: the agents hovering at the trajectory's start, checked.

A start the scenario cannot have (arms that cannot hold the bar on taut cables, a slack
or overstretched cable, quadrotors too close together or to the obstacle) is an error of
the scenario: ``read.scenario_from_data`` runs ``check_start`` when it loads one.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np

from runtime.core import layout
from runtime.core.initial import hover_state
from runtime.core.library import Library, team_library
from runtime.scenario import team as team_mod
from runtime.scenario.errors import ScenarioError
from runtime.scenario.params import pack_agents

if TYPE_CHECKING:
    from runtime.scenario.tables import Scenario


def scenario_library(sc: Scenario) -> Library:
    """The library that flies ``sc``: the main one, or its team's (built on first use)."""
    return Library() if sc.team_size is None else team_library(sc.kind, sc.team_size)


def initial_state(sc: Scenario, lib: Library, params: dict[str, np.ndarray]) -> np.ndarray:
    """Hover start of the scenario's agents (``runtime.core.initial``), checked.

    Raises ScenarioError when the arms cannot hold the bar on taut cables there (the
    arccos of (7)-(8) out of its domain, or a slack cable) or a quadrotor starts closer
    to the obstacle than the safety distance.
    """
    if sc.plant == "team":  # the kinematics from the main library (a team's has only its loop)
        x0 = _team_start(sc, params, Library())
    else:
        x0 = _paper_start(sc, lib, params)
    _check_obstacle(sc, len(lib.manifest["state"]["agent"]), x0)
    return _start_tail(sc, lib, x0, params)


def check_start(sc: Scenario) -> None:
    """The start-state checks of ``initial_state``, with the main library only.

    ``read.scenario_from_data`` runs them, so that a start the scenario cannot have is an
    error of loading. A team's start is computed with the main library's kinematics too,
    so its own library need not be built to check it.
    """
    lib = _main_library()
    if sc.plant == "team":  # a team's start reads only the arms of its parameters
        arms = pack_agents(lib.parameter_fields("arm"), [a.arm for a in sc.agents], "arm")
        x0 = _team_start(sc, {"arm": arms}, lib)
    else:
        x0 = _paper_start(sc, lib, sc.param_arrays(lib.parameter_fields))
    _check_obstacle(sc, len(lib.manifest["state"]["agent"]), x0)


@functools.cache
def _main_library() -> Library:
    """The main library of the checks at loading: loaded once, used by one thread."""
    return Library()


def _check_obstacle(sc: Scenario, n_agent: int, x0: np.ndarray) -> None:
    o = np.array(sc.obstacle.position_m)
    w = np.array([1.0, 1.0, 1.0 if sc.obstacle.shape == "point" else 0.0])
    for i in range(len(sc.agents)):
        d = float(np.sqrt(np.sum(w * (x0[n_agent * i : n_agent * i + 3] - o) ** 2)))
        if d < sc.obstacle.safety_distance_m:
            raise ScenarioError(
                f"{sc.path}: obstacle.position_m: UAV{i + 1} starts {d:.3f} m from the obstacle, "
                f"inside the safety distance r = {sc.obstacle.safety_distance_m} m"
            )


#: Closest two quadrotors of a team may start [m] (centre to centre).
MIN_UAV_GAP_M = 0.5


def _team_start(sc: Scenario, params: dict[str, np.ndarray], model: Library) -> np.ndarray:
    """A team's agents and payload at rest (``runtime.scenario.team.rest_state``), checked.

    Each cable must be taut at the start (an initial offset may not slacken it, nor
    stretch it beyond ten times its share of the weight) and no two quadrotors closer
    than ``MIN_UAV_GAP_M``. ``model``: the main library, for the kinematics (a team's has
    only its loop).
    """
    f = sc.path
    pose = sc.trajectory.evaluate([0.0])[0, : layout.size("load_pose")]
    payload = sc.team_payload
    try:
        x_payload, rest_ee = team_mod.rest_state(payload, pose, sc.world.gravity_m_s2)
    except team_mod.PayloadError as exc:
        raise ScenarioError(f"{f}: payload.{exc.key}: {exc.msg}") from None
    x0 = hover_state(
        model, params["arm"], None, sc.trajectory,
        [np.array(a.initial.eta_rad) for a in sc.agents],
        [a.initial.psi_rad for a in sc.agents],
        [a.initial.estimates() for a in sc.agents],
        [np.array(a.initial.offset_m) for a in sc.agents],
        ee_targets=rest_ee,
    )  # fmt: skip
    kin, n_agent = model.function("ee_kinematics"), len(model.manifest["state"]["agent"])
    n_q = layout.size("coordinates")
    n = sc.n_agents
    ee = np.column_stack(
        [kin(q=x0[n_agent * i :][:n_q], arm=params["arm"][:, i])["ee"] for i in range(n)]
    )
    alpha, beta = np.asarray(pose, float)[layout.block("load_pose", "attitude")]
    centre = x_payload[layout.block("payload_state", "position")]
    points = centre[:, None] + team_mod.rotation(alpha, beta) @ np.array(payload.attach_m).T
    length = np.array(payload.cable_length_m)
    stretch = np.linalg.norm(ee - points, axis=0) - length
    rest = np.linalg.norm(rest_ee - points, axis=0) - length
    for i in range(n):
        key = f"agents.{i + 1}.initial.offset_m"
        if stretch[i] <= 0:
            raise ScenarioError(
                f"{f}: {key}: cable {i + 1} starts slack ({stretch[i] * 1e3:.1f} mm)"
            )
        if stretch[i] > 10 * rest[i]:
            raise ScenarioError(
                f"{f}: {key}: cable {i + 1} starts stretched by {stretch[i] * 1e3:.2f} mm, "
                f"{stretch[i] / rest[i]:.0f} times its stretch under its share of the weight"
            )
    uav = np.column_stack([x0[n_agent * i : n_agent * i + 3] for i in range(n)])
    for i in range(n):
        for j in range(i):
            gap = float(np.linalg.norm(uav[:, i] - uav[:, j]))
            if gap < MIN_UAV_GAP_M:
                raise ScenarioError(
                    f"{f}: payload.attach_m: UAV{j + 1} and UAV{i + 1} start {gap:.2f} m apart "
                    f"(less than {MIN_UAV_GAP_M} m): spread the attachment points"
                )
    return np.concatenate([x0, x_payload])


def _paper_start(sc: Scenario, lib: Library, params: dict[str, np.ndarray]) -> np.ndarray:
    """The paper's two agents hovering (and the bar at rest below them on ``swing``)."""
    x0 = hover_state(
        lib,
        params["arm"],
        params["load"],
        sc.trajectory,
        [np.array(a.initial.eta_rad) for a in sc.agents],
        [a.initial.psi_rad for a in sc.agents],
        [a.initial.estimates() for a in sc.agents],
        [np.array(a.initial.offset_m) for a in sc.agents],
    )
    kin, n_agent = lib.function("ee_kinematics"), len(lib.manifest["state"]["agent"])
    ee = [
        kin(q=x0[n_agent * i : n_agent * i + 9], arm=params["arm"][:, i])["ee"]
        for i in range(len(sc.agents))
    ]
    load = lib.function("load_from_ee")(
        ee_1=ee[0], ee_2=ee[1], load=params["load"], world=params["world"]
    )
    f = sc.path
    gap = float(np.linalg.norm(ee[0] - ee[1]))
    if sc.plant != "design":
        if not np.all(np.abs(load["splay_cos"]) < 1):
            raise ScenarioError(
                f"{f}: load.cable_length_m: the end-effectors start {gap:.3f} m apart; cables of "
                f"{sc.load.cable_length_m} m cannot hold a {sc.load.length_m} m bar there "
                "(the arccos of (7)-(8) leaves its domain)"
            )
        for i, t in enumerate((load["tension_1"], load["tension_2"]), start=1):
            if not (np.isfinite(t).all() and t[2] > 0):
                raise ScenarioError(f"{f}: agents.{i}.initial.offset_m: cable {i} starts slack")
    if sc.plant == "swing":  # the payload hangs at rest below the start pose
        rest = lib.function("payload_rest_state")(
            load_pose=sc.trajectory.evaluate([0.0])[0, : layout.size("load_pose")],
            payload=params["payload"],
            world=params["world"],
        )["x_payload"]
        x0 = np.concatenate([x0, rest])
    return x0


def _start_tail(
    sc: Scenario, lib: Library, x0: np.ndarray, params: dict[str, np.ndarray]
) -> np.ndarray:
    """The states after the payload's: the correction filter's, the measurement's lag."""
    # states past the payload's (the load-aware references' correction filter) start at rest,
    # the payload measurement's lag (last) at the exact reading
    n_x = lib.function(f"{sc.kind}_step").inputs[0].size
    x0 = np.concatenate([x0, np.zeros(n_x - x0.size)])
    if f"{sc.kind}_measurement" in lib.function_names:
        measure = lib.function(f"{sc.kind}_measurement")
        quiet = np.zeros(next(p.shape for p in measure.inputs if p.name == "cable_noise"))
        y = measure(
            x=x0, cable_noise=quiet, **{k: params[k] for k in ("arm", "world", "load_aware")}
        )["y"]
        x0[n_x - y.size :] = y.ravel()
    if sc.controller == "geometric":  # where the NSB reference was: the payload-error integral
        names = lib.manifest["state"]["agent"]
        for i in range(len(sc.agents)):
            for n in ("x_d", "y_d", "z_d"):
                x0[len(names) * i + names.index(n)] = 0.0
    return x0
