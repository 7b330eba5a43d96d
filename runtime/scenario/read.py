"""Reading a scenario file: its bases merged, its overrides applied, its tables built."""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from pathlib import Path

import numpy as np

from runtime.core import layout
from runtime.core.library import ROOT
from runtime.core.trajectory import PROFILES, Waypoints
from runtime.core.wind import WindParams
from runtime.scenario import start
from runtime.scenario.checks import BAR_TABLES, check_consistency, check_plausible
from runtime.scenario.convert import MONITORED, _convert, build
from runtime.scenario.errors import ScenarioError, _fail
from runtime.scenario.keys import TOP_KEYS, TRAJECTORY_KEYS, _blame_override, apply_override
from runtime.scenario.params import (
    ArmParams,
    ControllerGains,
    DesignTruthParams,
    LoadParams,
    ObstacleParams,
    ProjectionParams,
    UavParams,
    WorldParams,
)
from runtime.scenario.plant_params import (
    LimitsParams,
    LoadMeasurementTable,
    NoiseParams,
)
from runtime.scenario.tables import (
    PLANTS,
    AgentConfig,
    CriterionParams,
    EventParams,
    GeometricTable,
    InitialParams,
    LoadAwareTable,
    MonitorParams,
    PayloadTable,
    Scenario,
    SimulationParams,
)
from runtime.scenario.team import (
    MAX_AGENTS,
    MIN_AGENTS,
    PAPER_AGENTS,
    PayloadError,
    TeamPayloadTable,
    static_tensions,
)


def _agent_count(path: Path, plant: str, agents_table: dict) -> int:
    """``agents.count``: 2 to 8 agents in a team, the paper's two otherwise."""
    if "count" not in agents_table:
        return PAPER_AGENTS
    count = agents_table["count"]
    if isinstance(count, bool) or not isinstance(count, int):
        _fail(path, "agents.count", f"expected an integer, got {count!r}")
    if plant != "team" and count != PAPER_AGENTS:
        _fail(
            path,
            "agents.count",
            f'the paper\'s plants fly {PAPER_AGENTS} agents; plant = "team" flies {count}',
        )
    if not MIN_AGENTS <= count <= MAX_AGENTS:
        _fail(path, "agents.count", f"expected {MIN_AGENTS} to {MAX_AGENTS} agents, got {count}")
    return count


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _agent(file: Path, table: dict, prefix: str) -> AgentConfig:
    known = {f.name for f in dataclasses.fields(AgentConfig)}
    for key in table:
        if key not in known:
            close = difflib.get_close_matches(key, list(known), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            _fail(file, f"{prefix}.{key}", f"unknown key{hint}")
    cfg = AgentConfig(
        uav=build(UavParams, table.get("uav", {}), file, f"{prefix}.uav"),
        arm=build(ArmParams, table.get("arm", {}), file, f"{prefix}.arm"),
        controller=build(
            ControllerGains, table.get("controller", {}), file, f"{prefix}.controller"
        ),
        initial=build(InitialParams, table.get("initial", {}), file, f"{prefix}.initial"),
        truth=build(DesignTruthParams, table.get("truth", {}), file, f"{prefix}.truth"),
        wind=build(WindParams, table.get("wind", {}), file, f"{prefix}.wind"),
        limits=build(LimitsParams, table.get("limits", {}), file, f"{prefix}.limits"),
        noise=build(NoiseParams, table.get("noise", {}), file, f"{prefix}.noise"),
        projection=build(
            ProjectionParams, table.get("projection", {}), file, f"{prefix}.projection"
        ),
    )
    if "arm_nominal" in table:
        cfg.arm_nominal = build(ArmParams, table["arm_nominal"], file, f"{prefix}.arm_nominal")
    return cfg


#: Waypoints already built, by their table's text: a campaign's runs share one trajectory,
#: whose per-segment matrices cost 2-3 ms to build (measured), so it is built once
_BUILT_TRAJECTORIES: dict[str, tuple[Waypoints, float]] = {}


def _trajectory(file: Path, table) -> tuple[Waypoints, float]:
    """The waypoints, their times divided by ``pace``, and the pace.

    A table already built gives the same (immutable) ``Waypoints``.
    """
    text = repr(table)
    if text in _BUILT_TRAJECTORIES:
        return _BUILT_TRAJECTORIES[text]
    built = _new_trajectory(file, table)
    if len(_BUILT_TRAJECTORIES) >= 64:  # a sweep of the trajectory: keep the memo small
        _BUILT_TRAJECTORIES.clear()
    _BUILT_TRAJECTORIES[text] = built
    return built


def _new_trajectory(file: Path, table) -> tuple[Waypoints, float]:
    """``_trajectory``'s checks and build."""
    if not isinstance(table, dict):
        _fail(file, "trajectory", "expected a table with times_s and poses")
    for key in table:
        if key not in TRAJECTORY_KEYS:
            _fail(file, f"trajectory.{key}", "unknown key (expected times_s, poses, pace, profile)")
    for key in ("times_s", "poses"):
        if key not in table:
            _fail(file, f"trajectory.{key}", "missing required key")
    times = _convert(file, "trajectory.times_s", "times_s", table["times_s"], tuple[float, ...])
    if not isinstance(table["poses"], list) or len(table["poses"]) != len(times):
        _fail(file, "trajectory.poses", f"expected {len(times)} poses, one per time")
    poses = [
        _convert(
            file, f"trajectory.poses[{i}]", "pose", p, tuple[float, float, float, float, float]
        )
        for i, p in enumerate(table["poses"])
    ]
    if not times or times[0] != 0.0:
        _fail(file, "trajectory.times_s[0]", "the first waypoint must be at 0 s")
    for i in range(1, len(times)):
        if times[i] <= times[i - 1]:
            _fail(file, f"trajectory.times_s[{i}]", "waypoint times must increase strictly")
    pace = _convert(file, "trajectory.pace", "pace", table.get("pace", 1.0), float)  # > 0
    profile = _convert(
        file, "trajectory.profile", "profile", table.get("profile", "minimum_jerk"), str
    )
    if profile not in PROFILES:
        _fail(file, "trajectory.profile", f"expected one of {', '.join(PROFILES)}, got {profile!r}")
    return Waypoints(np.array(times) / pace, np.array(poses), profile), pace


def load_scenario(
    path: Path,
    overrides: list[str] | None = None,
    duration_s: float | None = None,
    check_start: bool = True,
) -> Scenario:
    """Read and check a scenario file, with optional ``KEY=VALUE`` overrides.

    ``duration_s`` (the command line's ``--duration``) replaces the run's simulated time
    after the pace is applied, and goes through the same checks as
    ``simulation.duration_s``; an error it causes names ``--duration``. ``check_start``:
    check the start state (it needs the compiled main library).
    """
    path = Path(path)
    overrides = list(overrides or [])
    data = read_scenario_data(path)
    for assignment in overrides:
        apply_override(data, assignment, path)
    if duration_s is not None:
        if not (isinstance(duration_s, int | float) and math.isfinite(duration_s)):
            raise ScenarioError(f"--duration: must be a finite number of seconds, got {duration_s}")
        if duration_s <= 0:
            raise ScenarioError(f"--duration: must be > 0, got {duration_s}")
    try:
        return scenario_from_data(data, path, duration_s, check_start)
    except ScenarioError as exc:
        rest = str(exc).removeprefix(f"{path}: ")
        if duration_s is not None and rest.startswith(_DURATION_KEYS):
            raise ScenarioError(f"--duration {duration_s:g}: {rest}") from None
        raise _blame_override(exc, path, overrides) from None


#: Errors of these keys with --duration given are about the duration.
#: the scenario a command flies when it is given none (the paper's)
DEFAULT_SCENARIO = ROOT / "scenarios" / "paper.toml"
_DURATION_KEYS = ("simulation.duration_s:", "trajectory.times_s: the trajectory ends at")


def read_scenario_data(path: Path) -> dict:
    """The parsed TOML of a scenario file (not yet checked)."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such scenario file") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: {exc}") from None
    if "base" in data:  # a scenario may be a set of changes to others
        base = data.pop("base")
        bases = [base] if isinstance(base, str) else base
        if not isinstance(bases, list) or not bases or not all(isinstance(b, str) for b in bases):
            raise ScenarioError(
                f"{path}: base: expected the path of a scenario file, or a list of them"
            )
        base_data: dict = {}
        for b in bases:  # merged in order, each later one over the earlier ones
            part = read_scenario_data(path.parent / b)
            part.pop("criterion", None)  # a derived scenario states its own pass criterion
            base_data = _merge(base_data, part)
        if data.get("plant") == "team" and base_data.get("plant") != "team":
            for key in BAR_TABLES:  # the paper's bar and its mass step are not a team's
                base_data.pop(key, None)
        data = _merge(base_data, data)
    return data


def scenario_from_data(
    data: dict, path: Path, duration_s: float | None = None, check_start: bool = True
) -> Scenario:
    """Check parsed scenario data and build the Scenario (errors name ``path``).

    ``duration_s``: the run's simulated time instead of the file's (after the pace);
    ``check_start``: check the start state too (``start.check_start``; a caller whose flight
    follows in the same ``try`` may leave it to the flight, which checks it again).
    """
    path = Path(path)
    for key in data:
        if key not in TOP_KEYS:
            close = difflib.get_close_matches(key, TOP_KEYS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            _fail(path, key, f"unknown key{hint}")
    for key in ("name", "plant", "trajectory"):
        if key not in data:
            _fail(path, key, "missing required key")
    name = _convert(path, "name", "name", data["name"], str)
    plant = _convert(path, "plant", "plant", data["plant"], str)
    if plant not in PLANTS:
        _fail(path, "plant", f"expected one of {', '.join(PLANTS)}, got {plant!r}")
    agents = _agents(path, plant, data.get("agents", {}))
    n_agents = len(agents)
    obstacle = build(ObstacleParams, data.get("obstacle", {}), path, "obstacle")
    monitor = build(MonitorParams, data.get("monitor", {}), path, "monitor")
    for i, name in enumerate(monitor.stop_on):
        if name not in MONITORED:
            _fail(
                path,
                f"monitor.stop_on[{i}]",
                f"expected one of {', '.join(MONITORED)}, got {name!r}",
            )
    trajectory, pace = _trajectory(path, data["trajectory"])
    sc = Scenario(
        name=name,
        path=path,
        description=_convert(path, "description", "description", data.get("description", ""), str),
        plant=plant,
        simulation=build(SimulationParams, data.get("simulation", {}), path, "simulation"),
        trajectory=trajectory,
        load=build(LoadParams, data.get("load", {}), path, "load"),
        events=build(EventParams, data.get("events", {}), path, "events"),
        world=build(WorldParams, data.get("world", {}), path, "world"),
        obstacle=obstacle,
        agents=agents,
        monitor=monitor,
        criterion=build(CriterionParams, data.get("criterion", {}), path, "criterion"),
        payload=build(
            TeamPayloadTable if plant == "team" else PayloadTable,
            data.get("payload", {}),
            path,
            "payload",
        ),
        controller=_convert(path, "controller", "controller", data.get("controller", "paper"), str),
        load_aware=build(LoadAwareTable, data.get("load_aware", {}), path, "load_aware"),
        geometric=build(GeometricTable, data.get("geometric", {}), path, "geometric"),
        load_measurement=build(
            LoadMeasurementTable, data.get("load_measurement", {}), path, "load_measurement"
        ),
    )
    if plant == "team":
        _team_payload(sc, n_agents, "events" in data)
    # pace k: the run's duration and the load-mass step come k times sooner too
    sc.simulation.duration_s /= pace
    sc.events.load_mass_step_time_s /= pace
    if duration_s is not None:
        sc.simulation.duration_s = float(duration_s)
    check_consistency(sc, data)
    sc.warnings = check_plausible(sc, data)
    if check_start:
        start.check_start(sc)
    return sc


def _agents(path: Path, plant: str, agents_table) -> list[AgentConfig]:
    """The ``[agents]`` table: ``common`` merged under each numbered agent's own values."""
    if not isinstance(agents_table, dict):
        _fail(path, "agents", "expected a table")
    n_agents = _agent_count(path, plant, agents_table)
    numbers = [str(i) for i in range(1, n_agents + 1)]
    for key in agents_table:
        if key not in ("common", "count", *numbers):
            expected = f"common, count, 1 .. {n_agents}"
            _fail(
                path,
                f"agents.{key}",
                f"unknown key (expected {expected}; agents.count = {n_agents})",
            )
    common = agents_table.get("common", {})
    _agent(path, common, "agents.common")  # so that an error in a shared value names its key
    return [_agent(path, _merge(common, agents_table.get(i, {})), f"agents.{i}") for i in numbers]


def _team_payload(sc: Scenario, n_agents: int, has_events: bool) -> None:
    """A team's payload from its table, checked to hang at rest; no mass step unless asked."""
    try:
        sc.team_payload = sc.payload.params(n_agents)
        pose = sc.trajectory.poses[0]  # held still at the start (team.rest_state)
        alpha, beta = np.asarray(pose, float)[layout.block("load_pose", "attitude")]
        static_tensions(sc.team_payload, alpha, beta, sc.world.gravity_m_s2)
    except PayloadError as e:
        _fail(sc.path, f"payload.{e.key}", e.msg)
    if not has_events:
        sc.events = EventParams(sc.team_payload.mass_kg, math.inf)
