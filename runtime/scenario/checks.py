"""The cross-checks of a built scenario (``check_consistency``) and its plausibility warnings."""

from __future__ import annotations

from pathlib import Path

from runtime.scenario import plausibility
from runtime.scenario.convert import CONTROLLERS, REFERENCE_CONTROLLERS, ZOH_KINDS
from runtime.scenario.errors import _fail
from runtime.scenario.keys import lookup
from runtime.scenario.tables import AgentConfig, Scenario


def _check_load_aware_fractions(sc: Scenario) -> None:
    """The ``[load_aware]`` fractions lie in [0, 1]."""
    for key in ("cable_lead", "swing_arm_share", "correction_arm_share"):
        value = getattr(sc.load_aware, key)
        if not 0.0 <= value <= 1.0:
            _fail(sc.path, f"load_aware.{key}", f"must be within [0, 1], got {value}")


def _check_load_measurement(sc: Scenario, data: dict) -> None:
    """``[load_measurement]``: only where the swing feedback reads it, each key its source's."""
    f, m = sc.path, sc.load_measurement
    given = data.get("load_measurement", {})
    if given and not (sc.plant in ("swing", "team") and sc.controller == "load_aware"):
        _fail(
            f,
            f"load_measurement.{next(iter(given))}",
            'only the swing feedback measures the payload (plant = "swing" or "team", '
            'controller = "load_aware")',
        )
    if m.source not in m.SOURCES:
        _fail(
            f,
            "load_measurement.source",
            f"expected one of {', '.join(m.SOURCES)}, got {m.source!r}",
        )
    other = "cables" if m.source == "markers" else "markers"
    keys = {"markers": ("position_std_m", "velocity_std_m_s"),
            "cables": ("direction_std_rad", "direction_rate_std_rad_s")}  # fmt: skip
    for key in keys[other]:
        if getattr(m, key):
            _fail(f, f"load_measurement.{key}", f'applies to source = "{other}", not "{m.source}"')
    if 0 < m.delay_s < sc.simulation.dt_s:
        _fail(
            f,
            "load_measurement.delay_s",
            f"{m.delay_s} s is shorter than the step dt_s = {sc.simulation.dt_s} s (0 for none)",
        )


#: Tables of a paper scenario that describe its bar: a team based on it does not inherit them.
BAR_TABLES = ("load", "payload", "load_aware", "events")


def _check_team(sc: Scenario, data: dict) -> None:
    """A team: its keys where they apply (the bar's tables do not)."""
    f = sc.path
    if sc.load_aware.radius_m is not None:
        _fail(f, "load_aware.radius_m", "a bar's radius: a team's references use [payload]")
    if data.get("load"):
        _fail(f, f"load.{next(iter(data['load']))}", "a team's payload is [payload], not [load]")


def _inertia_ok(diag) -> bool:
    a, b, c = diag
    return a + b >= c and b + c >= a and a + c >= b


#: ``initial`` keys of the estimates, with their ``projection`` groups' sizes.
_PROJECTED_INITIAL = (
    ("mass_kg", "m_hat_kg", 1),
    ("inertia_kg_m2", "inertia_hat_kg_m2", 3),
    ("theta", "theta_hat", 3),
    ("force_n", "force_hat_n", 3),
    ("torque_n_m", "torque_hat_n_m", 3),
    ("link_mass_kg", "link_mass_hat_kg", 3),
    ("tip_load_n", "tip_load_hat_n", 1),
)


def _check_projection(f: Path, data: dict, i: int, a: AgentConfig) -> None:
    """Bounds ordered, a layer that fits, and (when on) initial estimates inside the box."""
    p = a.projection
    if not 0 < p.layer_fraction < 0.5:
        _fail(
            f,
            _agent_key(data, i, "projection.layer_fraction"),
            f"must be within (0, 0.5), got {p.layer_fraction}",
        )
    estimates = a.initial.estimates()
    boxes = p.boxes()  # one (lower, upper) per estimate
    k = 0
    for group, initial_key, n in _PROJECTED_INITIAL:
        for j in range(n):
            lo, hi = boxes[k + j]
            if not lo < hi:
                key = group if n == 1 or group != "inertia_kg_m2" else "inertia_axes_kg_m2"
                if key == "inertia_axes_kg_m2" and p.inertia_axes_kg_m2 is None:
                    key = group
                elif key == "inertia_axes_kg_m2":
                    key = f"{key}[{j}]"
                _fail(
                    f,
                    _agent_key(data, i, f"projection.{key}"),
                    f"needs lower < upper, got {lo}, {hi}",
                )
            if p.enabled and not lo <= estimates[k + j] <= hi:
                key = initial_key if n == 1 else f"{initial_key}[{j}]"
                _fail(
                    f,
                    _agent_key(data, i, f"initial.{key}"),
                    f"{estimates[k + j]} is outside the projection bounds [{lo}, {hi}]",
                )
        k += n


def _agent_key(data: dict, i: int, sub: str) -> str:
    """``agents.<i>.<sub>`` as written in the file: the agent's own table, else ``common``."""
    if (
        lookup(data, f"agents.{i}.{sub}") is None
        and lookup(data, f"agents.common.{sub}") is not None
    ):
        return f"agents.common.{sub}"
    return f"agents.{i}.{sub}"


def check_plausible(sc: Scenario, data: dict) -> list[str]:
    """Refuse what no aerial manipulator could fly; the warnings for what is unusual."""

    def fail(key, msg):
        _fail(sc.path, key, msg)

    def agent_key(i, sub):
        return _agent_key(data, i, sub)

    warnings = plausibility.check_geometry(sc, fail, agent_key)
    if sc.plant != "design":
        warnings += plausibility.check_thrust(sc, fail, agent_key)
    return warnings


def check_consistency(sc: Scenario, data: dict) -> None:
    """Checks that involve more than one value (each error names the key to change).

    In order: the controller and its family, the payload measurement, the load-aware
    fractions, the simulation's settings, then each agent's bodies, gains, projection
    bounds and wind (the first problem found is the one reported).
    """
    _check_controller(sc, data)
    _check_load_measurement(sc, data)
    _check_load_aware_fractions(sc)
    _check_simulation(sc)
    # (a load-mass step after the run's end does not happen: its metrics are not applicable)
    for i, a in enumerate(sc.agents, start=1):
        _check_bodies(sc.path, data, i, a)
        _check_gains(sc, data, i, a)
        _check_projection(sc.path, data, i, a)
        _check_wind(sc.path, data, i, a)


def _check_controller(sc: Scenario, data: dict) -> None:
    """The controller exists, has the sampled loop asked for, and suits the plant."""
    f, sim = sc.path, sc.simulation
    if sc.controller not in REFERENCE_CONTROLLERS:
        _fail(
            f,
            "controller",
            f"expected one of {', '.join(REFERENCE_CONTROLLERS)}, got {sc.controller!r}",
        )
    if sim.controller == "zoh" and sc.kind not in ZOH_KINDS:
        _fail(
            f,
            "simulation.controller",
            "the zero-order-hold loop runs the paper's controller (plant paper or swing), and "
            "the load-aware one and the geometric baseline on the swinging plant",
        )
    if sc.plant == "team":
        _check_team(sc, data)
    if sc.controller == "geometric":
        if sc.plant == "team":
            _fail(f, "controller", 'a team flies "paper" or "load_aware" (no geometric baseline)')
        if sc.plant == "design":
            _fail(
                f, "controller", 'the geometric baseline needs a payload: plant "paper" or "swing"'
            )
        if sim.lyapunov_every_step:
            _fail(
                f,
                "simulation.lyapunov_every_step",
                "the geometric baseline has no Lyapunov function",
            )


def _check_simulation(sc: Scenario) -> None:
    """The integration settings: the sampled loop, the step, the run within the trajectory."""
    f, sim = sc.path, sc.simulation
    if sim.controller not in CONTROLLERS:
        _fail(
            f,
            "simulation.controller",
            f"expected one of {', '.join(CONTROLLERS)}, got {sim.controller!r}",
        )
    if sim.controller == "zoh":
        if sim.record_every % 5:
            _fail(
                f,
                "simulation.record_every",
                "must be a multiple of 5 (the controller sample) with zoh",
            )
    if sim.dt_s > 0.01:
        _fail(
            f,
            "simulation.dt_s",
            f"{sim.dt_s} s is too coarse for the attitude loops (at most 0.01 s)",
        )
    if sim.duration_s < sim.dt_s:
        _fail(f, "simulation.duration_s", "shorter than one step")
    end = sc.trajectory.end_s
    if end < sim.duration_s:
        _fail(
            f,
            "trajectory.times_s",
            f"the trajectory ends at {end} s, before the run's end "
            f"({sim.duration_s} s): add a final waypoint",
        )


def _check_bodies(f, data: dict, i: int, a: AgentConfig) -> None:
    """Agent ``i``'s vehicle and arms: physical inertias, three links, centres of mass."""
    if not _inertia_ok(a.uav.inertia_kg_m2):
        _fail(
            f,
            _agent_key(data, i, "uav.inertia_kg_m2"),
            "not a physical inertia: each principal moment must be at "
            "most the sum of the other two",
        )
    for arm_name, arm in (("arm", a.arm), ("arm_nominal", a.arm_nominal)):
        if arm is None:
            continue
        for k, diag in enumerate(arm.link_inertia_kg_m2):
            if len(diag) != 3:
                _fail(
                    f,
                    _agent_key(data, i, f"{arm_name}.link_inertia_kg_m2[{k}]"),
                    "expected 3 values",
                )
            if min(diag) <= 0 or not _inertia_ok(diag):
                _fail(
                    f,
                    _agent_key(data, i, f"{arm_name}.link_inertia_kg_m2[{k}]"),
                    f"{list(diag)} is not positive "
                    "definite and physical (moments > 0, each at most the sum of the others)",
                )
        if len(arm.link_inertia_kg_m2) != 3:
            _fail(f, _agent_key(data, i, f"{arm_name}.link_inertia_kg_m2"), "expected 3 links")
        for k, c in enumerate(arm.com_fraction):
            if c > 1:
                _fail(
                    f,
                    _agent_key(data, i, f"{arm_name}.com_fraction[{k}]"),
                    f"must be within [0, 1], got {c}",
                )


def _check_gains(sc: Scenario, data: dict, i: int, a: AgentConfig) -> None:
    """Agent ``i``'s joint limits with their margins, rest and start inside them; R > r."""
    f = sc.path
    c = a.controller
    for k in range(3):
        lo, hi = c.joint_lower_rad[k], c.joint_upper_rad[k]
        if lo + 2 * c.joint_margin_rad >= hi:
            _fail(
                f,
                _agent_key(data, i, f"controller.joint_upper_rad[{k}]"),
                f"the range [{lo}, {hi}] rad leaves no "
                f"room inside its margins ({c.joint_margin_rad} rad)",
            )
        if not lo <= c.rest_eta_rad[k] <= hi:
            _fail(
                f,
                _agent_key(data, i, f"controller.rest_eta_rad[{k}]"),
                f"{c.rest_eta_rad[k]} rad is outside the joint limits [{lo}, {hi}]",
            )
        if not lo <= a.initial.eta_rad[k] <= hi:
            _fail(
                f,
                _agent_key(data, i, f"initial.eta_rad[{k}]"),
                f"{a.initial.eta_rad[k]} rad is outside the joint limits [{lo}, {hi}]",
            )
    if c.activation_radius_m <= sc.obstacle.safety_distance_m:
        _fail(
            f,
            _agent_key(data, i, "controller.activation_radius_m"),
            f"R = {c.activation_radius_m} m must exceed the "
            f"safety distance r = {sc.obstacle.safety_distance_m} m",
        )
    if c.blend_width_m >= c.activation_radius_m:
        _fail(
            f,
            _agent_key(data, i, "controller.blend_width_m"),
            "must be smaller than activation_radius_m",
        )


def _check_wind(f, data: dict, i: int, a: AgentConfig) -> None:
    """Agent ``i``'s gusts start at t >= 0."""
    for name, g in enumerate(a.wind.gusts):
        if g.start_s < 0:
            _fail(f, _agent_key(data, i, f"wind.gusts[{name}].start_s"), "must be >= 0")
