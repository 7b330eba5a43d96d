"""Flying a scenario, for every command: library, start, run, stop conditions, metrics.

``fly`` does it all; the pieces (``run_scenario``, ``initial_state``,
``measurement_noise``) serve the tools that need one of them alone.

``fly`` returns a ``Run``: the scenario, the library, the recorded result cut at its first
listed failure, the monitors' flags, the metrics with the criterion, and the labels of the
state, the records and the estimates from the manifest.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from runtime.analysis.metrics import Status, apply_stop_conditions, compute_metrics
from runtime.core import layout
from runtime.core.engine import ClosedLoop, RunResult
from runtime.core.initial import hover_state
from runtime.core.library import Library, team_library
from runtime.scenario import Scenario, ScenarioError
from runtime.scenario import team as team_mod


def scenario_library(sc: Scenario) -> Library:
    """The library that flies ``sc``: the main one, or its team's (built on first use)."""
    return Library() if sc.team_size is None else team_library(sc.kind, sc.team_size)


def initial_state(sc: Scenario, lib: Library, params: dict[str, np.ndarray]) -> np.ndarray:
    """Hover start of the scenario's agents (``runtime.core.initial``), checked.

    Raises ScenarioError when the arms cannot hold the bar on taut cables there (the
    arccos of (7)-(8) out of its domain, or a slack cable) or a quadrotor starts closer
    to the obstacle than the safety distance.
    """
    if sc.plant == "team":
        x0 = _team_start(sc, params)
    else:
        x0 = _paper_start(sc, lib, params)
    return _start_tail(sc, lib, x0, params)


#: Closest two quadrotors of a team may start [m] (centre to centre).
MIN_UAV_GAP_M = 0.5


def _team_start(sc: Scenario, params: dict[str, np.ndarray]) -> np.ndarray:
    """A team's agents and payload at rest (``runtime.scenario.team.rest_state``), checked.

    Each cable must be taut at the start (an initial offset may not slacken it, nor
    stretch it beyond ten times its share of the weight) and no two quadrotors closer
    than ``MIN_UAV_GAP_M``. The kinematics come from the main library (a team's has only
    its loop).
    """
    model, f = Library(), sc.path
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
    """The states after the payload's, and the check of the start against the obstacle."""
    f, n_agent = sc.path, len(lib.manifest["state"]["agent"])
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
    o = np.array(sc.obstacle.position_m)
    w = np.array([1.0, 1.0, 1.0 if sc.obstacle.shape == "point" else 0.0])
    for i in range(len(sc.agents)):
        d = float(np.sqrt(np.sum(w * (x0[n_agent * i : n_agent * i + 3] - o) ** 2)))
        if d < sc.obstacle.safety_distance_m:
            raise ScenarioError(
                f"{f}: obstacle.position_m: UAV{i + 1} starts {d:.3f} m from the obstacle, inside "
                f"the safety distance r = {sc.obstacle.safety_distance_m} m"
            )
    return x0


def measurement_noise(sc: Scenario, n_steps: int, rows: int = 9) -> np.ndarray | None:
    """Seeded per-step measurement errors (n_steps, rows * agents), or None without noise.

    Each agent's block of ``rows`` is its own nine (``[agents.*.noise]``) then, where the
    family measures the payload (``rows`` > 9), its cable's six (``[load_measurement]``).
    """
    cable_std = sc.load_measurement.stds()
    if all(
        a.noise.position_std_m == a.noise.angle_std_rad == a.noise.joint_std_rad == 0
        for a in sc.agents
    ) and (rows == 9 or not cable_std.any()):
        return None
    n_cable = rows - 9
    cable = np.random.default_rng(sc.load_measurement.seed).standard_normal(
        (n_steps, n_cable * len(sc.agents))
    )
    cols = []
    for i, a in enumerate(sc.agents):
        n = a.noise
        std = np.repeat([n.position_std_m, n.angle_std_rad, n.joint_std_rad], 3)
        cols.append(np.random.default_rng(n.seed).standard_normal((n_steps, 9)) * std)
        cols.append(cable[:, n_cable * i : n_cable * (i + 1)] * cable_std[:n_cable])
    return np.hstack(cols)


def run_scenario(
    sc: Scenario, lib: Library, duration: float | None = None
) -> tuple[RunResult, float]:
    """Integrate the scenario; returns the result and the wall time of the integration [s]."""
    params = sc.param_arrays(lib.parameter_fields)
    zoh = sc.simulation.controller == "zoh"
    loop = ClosedLoop(
        lib, sc.kind, params, sc.trajectory, sc.simulation.dt_s, [a.wind for a in sc.agents], zoh
    )
    x0 = initial_state(sc, lib, params)
    horizon = sc.simulation.duration_s if duration is None else duration
    n_macro = int(round(horizon / sc.simulation.dt_s)) // loop.sub + 1
    noise = measurement_noise(sc, n_macro, loop.n_noise // len(sc.agents))
    start = time.perf_counter()
    res = loop.run(
        x0,
        horizon,
        sc.simulation.record_every,
        stats_every_step=sc.simulation.lyapunov_every_step,
        noise=noise,
    )
    wall = time.perf_counter() - start
    res.first_non_finite = loop.first_non_finite
    return res, wall


@dataclass
class Run:
    """One flown scenario: what ``fly`` returns.

    ``result`` is cut at the first failure listed in ``monitor.stop_on``; ``stop`` names
    it (None: not stopped by a monitor); ``flags`` are the monitors per sample and agent;
    ``metrics`` the figures of ``metrics.json`` with the criterion; ``wall_s`` the
    integration's wall time [s].
    """

    scenario: Scenario
    library: Library
    result: RunResult
    stop: Status | None
    flags: dict
    metrics: dict
    wall_s: float

    @property
    def t(self) -> np.ndarray:
        """Recorded times [s] (T,)."""
        return self.result.t

    @property
    def state_names(self) -> list[str]:
        """One agent's state entries, in order (the manifest's ``state.agent``)."""
        return list(self.library.manifest["state"]["agent"])

    @property
    def estimate_names(self) -> list[str]:
        """The estimates' names, axis 2 of ``estimates`` (the manifest's)."""
        return list(self.library.manifest["state"]["estimate_names"])

    @property
    def signal_names(self) -> list[str]:
        """The recorded signals, by name."""
        return list(self.result.signals)

    def __getitem__(self, name: str) -> np.ndarray:
        """A recorded signal by name, time on axis 0 (``run["load_pos"]``)."""
        try:
            return self.result.signals[name]
        except KeyError:
            raise KeyError(f"{name!r} is not a recorded signal of this run "
                           f"(one of {', '.join(self.signal_names)})") from None  # fmt: skip


def fly(sc: Scenario, lib: Library | None = None, duration_s: float | None = None) -> Run:
    """Fly ``sc``: its stop conditions applied, its metrics computed.

    ``lib``: the library (default: the scenario's own); ``duration_s`` (default: the
    scenario's).

    Raises ScenarioError for a start the scenario cannot have (the start-state checks).
    """
    lib = lib or scenario_library(sc)
    res, wall = run_scenario(sc, lib, duration_s)
    res, stop, flags = apply_stop_conditions(sc, res)
    state = lib.manifest["state"]
    metrics = compute_metrics(sc, res, wall, stop, flags, state["agent"], state.get("payload"))
    return Run(sc, lib, res, stop, flags, metrics, wall)
