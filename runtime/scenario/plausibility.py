"""Plausibility of a scenario before it runs: what no aerial vehicle could fly is refused.

Refused (``ScenarioError``, exit code 2, naming the key): a length, mass or position far
outside any aerial manipulator (``REFUSE``), and a trajectory whose end-effector references
need more thrust than a vehicle's ``limits.thrust_max_n`` allows. The thrust the references
need: each vehicle carries its own mass, its arm's and its share of the load (half, the
mass before or after the load-mass step) along the acceleration of its end-effector's
reference ((6) of the load's desired motion) against gravity; the controller's transients
come on top (the paper run's thrust, 12.16-13.05 N, against 12.26-12.76 N from this).
Warned about (``Scenario.warnings``): values merely unusual (``WARN``), and references that
need more tilt than ``monitor.tilt_limit_rad``.
"""

from __future__ import annotations

import math
import typing

import numpy as np

from runtime.core import layout
from runtime.core.geometry import bar_direction
from runtime.scenario.team import rotation, static_tensions

if typing.TYPE_CHECKING:
    from runtime.scenario import Scenario

#: Refused beyond these: lengths [m], masses [kg], coordinates [m].
REFUSE = {"length_m": 100.0, "mass_kg": 1000.0, "position_m": 1e4}
#: Warned about beyond these.
WARN = {"bar_m": 10.0, "cable_m": 20.0, "link_m": 2.0, "uav_kg": 25.0}
#: Samples per second of the trajectory for the thrust and tilt bounds.
SAMPLES_PER_S = 200


def _refuse(fail, key: str, value: float, what: str, limit: float, unit: str) -> None:
    fail(
        key,
        f"{value:g} {unit} is far outside any aerial manipulator ({what} above {limit:g} {unit})",
    )


def check_geometry(sc: Scenario, fail, agent_key) -> list[str]:
    """Refuse absurd sizes, masses and positions; warn about unusual ones."""
    warnings = []
    load = sc.load
    if sc.plant == "team":  # its payload in [payload]: the span of its attachment points
        team = sc.team_payload
        points = np.array(team.attach_m)
        span = float(np.linalg.norm(points[:, None] - points[None], axis=2).max())
        lengths = [("payload.attach_m", span, "a payload")]
        lengths += [
            (f"payload.cable_length_m[{k}]", v, "a cable")
            for k, v in enumerate(team.cable_length_m)
        ]
        masses = [("payload.mass_kg", team.mass_kg)]
        cables = list(enumerate(team.cable_length_m))
    else:
        lengths = [("load.length_m", load.length_m, "a bar")]
        lengths += [
            (f"load.cable_length_m[{k}]", v, "a cable") for k, v in enumerate(load.cable_length_m)
        ]
        masses = [("load.mass_kg", load.mass_kg)]
        cables = list(enumerate(load.cable_length_m))
    masses.append(("events.load_mass_after_kg", sc.events.load_mass_after_kg))
    for i, a in enumerate(sc.agents, start=1):
        for k, v in enumerate(a.arm.link_length_m):
            lengths.append((agent_key(i, f"arm.link_length_m[{k}]"), v, "a link"))
            if WARN["link_m"] < v <= REFUSE["length_m"]:
                warnings.append(
                    f"{agent_key(i, f'arm.link_length_m[{k}]')}: a {v:g} m link is "
                    f"unusually long (above {WARN['link_m']:g} m)"
                )
        masses.append((agent_key(i, "uav.mass_kg"), a.uav.mass_kg))
        masses += [
            (agent_key(i, f"arm.link_mass_kg[{k}]"), v) for k, v in enumerate(a.arm.link_mass_kg)
        ]
        if WARN["uav_kg"] < a.uav.mass_kg <= REFUSE["mass_kg"]:
            warnings.append(
                f"{agent_key(i, 'uav.mass_kg')}: {a.uav.mass_kg:g} kg is a heavy vehicle "
                f"(above {WARN['uav_kg']:g} kg)"
            )
    for key, value, what in lengths:
        if value > REFUSE["length_m"]:
            _refuse(fail, key, value, what, REFUSE["length_m"], "m")
    for key, value in masses:
        if value > REFUSE["mass_kg"]:
            _refuse(fail, key, value, "a mass", REFUSE["mass_kg"], "kg")
    far = REFUSE["position_m"]
    for k, pose in enumerate(sc.trajectory.poses):
        position = np.asarray(pose)[layout.block("load_pose", "position")]
        if np.abs(position).max() > far:
            top = float(np.abs(position).max())
            _refuse(fail, f"trajectory.poses[{k}]", top, "a coordinate", far, "m")
    if np.abs(sc.obstacle.position_m).max() > far:
        top = float(np.abs(sc.obstacle.position_m).max())
        _refuse(fail, "obstacle.position_m", top, "a coordinate", far, "m")
    key, size, what = lengths[0]
    if WARN["bar_m"] < size:
        warnings.append(
            f"{key}: {what} of {size:g} m is unusually long (above {WARN['bar_m']:g} m)"
            if sc.plant == "team"
            else f"{key}: a {size:g} m bar is unusually long (above {WARN['bar_m']:g} m)"
        )
    table = "payload" if sc.plant == "team" else "load"
    for k, v in cables:
        if WARN["cable_m"] < v:
            warnings.append(
                f"{table}.cable_length_m[{k}]: a {v:g} m cable is unusually long "
                f"(above {WARN['cable_m']:g} m)"
            )
    return warnings


#: ``end_effector_accelerations`` by what it reads: a campaign's runs draw masses and gains,
#: rarely the path, and its 1-2 ms (measured) are then spent once
_ACCELERATIONS: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def end_effector_accelerations(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Times (n,) and each end-effector reference's acceleration (n, N, 3) from (6), read-only.

    Kept by what it reads (the path, the horizon, the bar's length or the attachments).
    """
    tr = sc.trajectory
    shape = tuple(map(tuple, sc.team_payload.attach_m)) if sc.plant == "team" else sc.load.length_m
    key = (tr.times_s.tobytes(), tr.poses.tobytes(), tr.profile, sc.simulation.duration_s,
           sc.plant, shape)  # fmt: skip
    if key not in _ACCELERATIONS:
        if len(_ACCELERATIONS) >= 64:
            _ACCELERATIONS.clear()
        t, acc = _end_effector_accelerations(sc)
        t.flags.writeable = acc.flags.writeable = False
        _ACCELERATIONS[key] = (t, acc)
    return _ACCELERATIONS[key]


def _end_effector_accelerations(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """``end_effector_accelerations``, computed.

    ``e_i = p -/+ (l / 2) d(alpha, beta) + const``: the load centre's acceleration plus
    the bar's end's, the latter by central differences of ``d`` on the sample grid. A
    team's ``e_i = p + R(alpha, beta) a_i + const`` (the rigid-body (6)) likewise.
    """
    end = min(sc.simulation.duration_s, sc.trajectory.end_s)
    n = max(3, int(math.ceil(end * SAMPLES_PER_S)) + 1)
    t = np.linspace(0.0, end, n)
    rows = sc.trajectory.evaluate(t, derivatives=2)
    h = t[1] - t[0]
    attitude = layout.block("load_pose", "attitude")
    d = bar_direction(rows[:, attitude])
    d_ddot = np.zeros_like(d)
    d_ddot[1:-1] = (d[2:] - 2 * d[1:-1] + d[:-2]) / h**2
    a_load = rows[:, layout.block("load_pose", "position", level=2)]
    if sc.plant == "team":
        rot = np.array([rotation(a, b) for a, b in rows[:, attitude]])  # (n, 3, 3)
        arms = rot @ np.array(sc.team_payload.attach_m).T  # (n, 3, N)
        arms_ddot = np.zeros_like(arms)
        arms_ddot[1:-1] = (arms[2:] - 2 * arms[1:-1] + arms[:-2]) / h**2
        return t, a_load[:, None, :] + arms_ddot.transpose(0, 2, 1)
    half = 0.5 * sc.load.length_m
    return t, np.stack([a_load - half * d_ddot, a_load + half * d_ddot], 1)


def check_thrust(sc: Scenario, fail, agent_key) -> list[str]:
    """Refuse references that need more thrust than a vehicle has; warn about steep tilt."""
    g = sc.world.gravity_m_s2
    t, acc = end_effector_accelerations(sc)
    need = acc + np.array([0.0, 0.0, g])
    ev = sc.events
    if sc.plant == "team":  # each cable's static share of the payload's weight
        team = sc.team_payload
        shares = static_tensions(team, 0.0, 0.0, g) / (team.mass_kg * g)
        before = team.mass_kg
    else:
        shares, before = np.full(2, 0.5), sc.load.mass_kg
    load_mass = np.where(t < ev.load_mass_step_time_s, before, ev.load_mass_after_kg)
    warnings = []
    for i, a in enumerate(sc.agents, start=1):
        mass = a.uav.mass_kg + sum(a.arm.link_mass_kg) + shares[i - 1] * load_mass
        thrust = mass * np.linalg.norm(need[:, i - 1], axis=1)
        k = int(np.argmax(thrust))
        if thrust[k] > a.limits.thrust_max_n:
            limit = agent_key(i, "limits.thrust_max_n")
            fail(
                "trajectory.times_s",
                f"at t = {t[k]:.2f} s UAV{i}'s end-effector reference needs {thrust[k]:.2f} N "
                f"of thrust, more than {limit} = {a.limits.thrust_max_n:g} N (slow the "
                "trajectory down or raise the limit)",
            )
        tilt = np.arctan2(np.linalg.norm(need[:, i - 1, :2], axis=1), need[:, i - 1, 2])
        k = int(np.argmax(tilt))
        if tilt[k] > sc.monitor.tilt_limit_rad:
            warnings.append(
                f"trajectory.times_s: at t = {t[k]:.2f} s UAV{i}'s end-effector reference needs "
                f"a tilt of {math.degrees(tilt[k]):.1f} deg, beyond monitor.tilt_limit_rad "
                f"({math.degrees(sc.monitor.tilt_limit_rad):.1f} deg)"
            )
    return warnings
