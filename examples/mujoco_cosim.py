"""Use the controller in your own simulator: the packaged C controller flying MuJoCo.

    python examples/mujoco_cosim.py [SCENARIO] [--duration S] [--rate-hz HZ]
                                    [--against-project]

The default scenario is the paper's on the swinging plant (``scenarios/paper_swing.toml``):
two aerial manipulators carry the bar on two cables, which MuJoCo simulates as a free body
on two pull-only tendons. Nothing of the project's own integrator runs here: MuJoCo moves
the bodies, the controller package (``generated/package/paper``, ``docs/deploying.md``)
closes the loop, exactly as it would inside Gazebo, Isaac or a flight computer.

Step by step:

1. **The plant in your simulator.** ``runtime.deploy.mujoco_model.mjcf`` writes the MJCF from the
   scenario: each quadrotor a free body with its three-link arm, the bar, the cables, a
   body-fixed thrust and torque motor per vehicle, a motor per joint, and the sensors a
   flight computer reads (position, world velocity, attitude quaternion, gyro, joints).
2. **The controller.** ``runtime.deploy.package.Package`` compiles the package's two C files
   and loads them (from C, include ``acm_paper.h`` and compile the same two files).
3. **Parameters.** Each agent's vectors (``arm_nominal``, ``ctrl``, ``obstacle``,
   ``world``) packed from the scenario by name (the indices are ``#define`` lines of the header).
4. **Start.** The vehicles hover with the bar at rest on taut cables; each controller
   starts from its first measurement (``acm_paper_init``).
5. **The loop**, every physics step of 1 ms, in this order:

   a. ``mj_step1``: positions, velocities and *the sensors of the current state*;
   b. every 2nd step (500 Hz; ``--rate-hz``): read the sensors, convert the quaternion
      and gyro (``acm_paper_measurement_from_quaternion``), make
      each agent's reference from the load's (``acm_paper_references``), step each
      controller with ``dt = 2 ms`` and write the commands, clipped at the vehicle's
      limits, into ``ctrl`` (held until the next controller step);
   c. at the scenario's load-mass step, the bar's mass and inertia scaled to the new mass
      (``[events]``, as the project's plant does);
   d. each cable's damper (``runtime.deploy.mujoco_model.set_cable_dampers``): MuJoCo's tendon
      damping would act while a cable is slack too, so a motor on each tendon adds what
      the project's pull-only cable adds to its spring;
   e. ``mj_step2``: actuation, accelerations, integration; stop if MuJoCo reports an
      unstable simulation (it would reset the state and carry on).

   At 200 Hz (the project's zero-order-hold rate) this run diverges at 42.7 s: the yaw and
   the first joint, which turn about the same axis, start to oscillate against each other
   at 42.2 s (measured); at 500 Hz and at 1 kHz it flies the whole 60 s (docs/deploying.md).

   **The trap:** after ``mj_step`` the state ``qpos``/``qvel`` is at the new time but the
   sensors and the body poses are still those of the step's start (MuJoCo computes them
   before it integrates). A controller reading sensors after ``mj_step`` runs on a state
   one step old: a hidden 1 ms delay. Splitting the step as above reads them at the
   current state. MuJoCo's RK4 cannot be split (``mj_step2`` then integrates with Euler),
   so the model uses the semi-implicit Euler integrator; with RK4 and ``mj_step``, read
   ``qpos``/``qvel`` themselves before each step instead of the sensors.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from runtime.analysis.flight import initial_state  # noqa: E402
from runtime.core.library import Library, LibraryError  # noqa: E402
from runtime.deploy.mujoco_model import apply_inputs, mjcf, set_cable_dampers, set_state  # noqa: E402
from runtime.deploy.package import Package, agent_vectors  # noqa: E402
from runtime.scenario import Scenario, ScenarioError, load_scenario  # noqa: E402

DEFAULT = ROOT / "scenarios" / "paper_swing.toml"
PHYSICS_DT_S = 1e-3
DEFAULT_RATE_HZ = 500.0


@dataclass
class Flight:
    """What the co-simulation recorded at each controller step."""

    t: np.ndarray
    """Times [s] (T,)."""
    load: np.ndarray
    """The bar's position in MuJoCo [m] (T, 3)."""
    load_desired: np.ndarray
    """The load's desired position [m] (T, 3)."""
    ee: np.ndarray
    """Each end-effector's position in MuJoCo [m] (T, N, 3)."""
    ee_desired: np.ndarray
    """Each end-effector's reference [m] (T, N, 3)."""

    @property
    def load_error(self) -> np.ndarray:
        """Distance of the bar from its desired position [m] (T,)."""
        return np.linalg.norm(self.load - self.load_desired, axis=1)


def _reading(model, data, name: str) -> np.ndarray:
    sensor = model.sensor(name)
    return data.sensordata[sensor.adr[0] : sensor.adr[0] + sensor.dim[0]].copy()


def measure(pkg: Package, model, data, i: int):
    """Agent ``i``'s measurement (1-based sensor names) in the controller's coordinates."""
    k = i + 1
    joints = [_reading(model, data, f"eta{j}_{k}")[0] for j in (1, 2, 3)]
    rates = [_reading(model, data, f"eta{j}_dot_{k}")[0] for j in (1, 2, 3)]
    return pkg.measurement_from_quaternion(
        _reading(model, data, f"pos{k}"), _reading(model, data, f"vel{k}"),
        _reading(model, data, f"quat{k}"), _reading(model, data, f"gyro{k}"), joints, rates,
    )  # fmt: skip


def cable_readings(model, data, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Each cable's unit vector (end-effector to attachment point) and its rate, (3, n) each.

    What an encoder on a cable gimbal would read (the load-aware package's load measurement).
    """
    import mujoco

    direction, rate = np.zeros((3, n)), np.zeros((3, n))
    for i in range(n):
        ends = [model.site(f"ee{i + 1}").id, model.site(f"a{i + 1}").id]
        span = data.site_xpos[ends[1]] - data.site_xpos[ends[0]]
        vel = []
        for site in ends:
            v6 = np.zeros(6)  # [angular, linear], world frame
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, site, v6, 0)
            vel.append(v6[3:])
        length = np.linalg.norm(span)
        direction[:, i] = span / length
        relative = vel[1] - vel[0]
        rate[:, i] = (relative - direction[:, i] * (direction[:, i] @ relative)) / length
    return direction, rate


def check(sc: Scenario, duration_s: float, rate_hz: float) -> int:
    """Physics steps per controller step; ValueError naming the file and key otherwise."""
    if sc.controller not in ("paper", "load_aware"):
        raise ValueError(f"{sc.path}: controller: {sc.controller!r} has no C package")
    if sc.plant != "swing":
        raise ValueError(f"{sc.path}: plant: MuJoCo flies the swinging plant, not {sc.plant!r}")
    end = sc.trajectory.times_s[-1]
    if not 0 < duration_s <= end:
        raise ValueError(f"--duration {duration_s:g}: must be in (0, {end:g}] s, the trajectory")
    every = int(round(1.0 / (rate_hz * PHYSICS_DT_S))) if rate_hz > 0 else 0
    if every < 1 or abs(every * PHYSICS_DT_S * rate_hz - 1) > 1e-9:
        raise ValueError(f"--rate-hz {rate_hz:g}: must divide {1 / PHYSICS_DT_S:g} Hz")
    return every


def fly(sc: Scenario, duration_s: float, rate_hz: float = DEFAULT_RATE_HZ) -> Flight:
    """The scenario in MuJoCo with the packaged controller at ``rate_hz`` for ``duration_s``.

    The scenario's controller picks the package: ``paper`` (references from (6)) or
    ``load_aware`` (references from the payload as the cables' directions show it, read
    exactly and at once: the scenario's measurement noise and delay are not simulated here).
    Raises ValueError on a scenario it cannot fly (``check``), RuntimeError when the
    controller refuses a step or MuJoCo's state blows up.
    """
    import mujoco

    every = check(sc, duration_s, rate_hz)  # physics steps per controller step

    lib = Library()
    n = len(sc.agents)
    # 1. the plant in MuJoCo
    model = mujoco.MjModel.from_xml_string(
        mjcf(sc, PHYSICS_DT_S, "Euler", sensors=True, cable_dampers=True)
    )
    data = mujoco.MjData(model)
    # 2. the controller
    pkg = Package(sc.controller)
    derivatives = pkg.n_load_ref // 5 - 1  # of the load pose its references read
    # 3. parameters, per agent
    p = sc.param_arrays(lib.parameter_fields)

    params = [pkg.params(*agent_vectors(p, i)) for i in range(n)]
    limits = [a.limits for a in sc.agents]
    generator = pkg.reference_state() if sc.controller == "load_aware" else None
    # 4. start: the project's hover state, then each controller from its first reading
    n_agent = len(lib.manifest["state"]["agent"])
    set_state(model, data, initial_state(sc, lib, p), n_agent)
    mujoco.mj_step1(model, data)
    states = [pkg.init(measure(pkg, model, data, i), sc.agents[i].initial.estimates())
              for i in range(n)]  # fmt: skip
    bar = model.body("bar").id
    ee_sites = [model.site(f"ee{i + 1}").id for i in range(n)]
    rows: dict[str, list] = {k: [] for k in ("t", "load", "load_desired", "ee", "ee_desired")}
    n_steps = int(round(duration_s / PHYSICS_DT_S))
    thrust, torque, joint_torque = np.zeros(n), np.zeros((3, n)), np.zeros((3, n))
    mass_step = sc.events.load_mass_after_kg / model.body_mass[bar]
    stepped = False
    for step in range(n_steps + 1):
        if step:
            mujoco.mj_step1(model, data)  # 5a. sensors of the current state
        if step % every == 0:  # 5b. the controller
            t, dt = step * PHYSICS_DT_S, every * PHYSICS_DT_S
            load_ref = sc.trajectory.evaluate([t], derivatives=derivatives)[0]
            measured = [measure(pkg, model, data, i) for i in range(n)]
            refs = _references(pkg, model, data, p, params, generator, measured, load_ref, t, dt)
            for i in range(n):
                code, u = pkg.step(states[i], params[i], measured[i], refs[i], dt)
                if code:
                    raise RuntimeError(f"agent {i + 1}: {pkg.prefix}_step returned {code} at {t} s")
                thrust[i], torque[:, i], joint_torque[:, i] = _saturated(u, limits[i])
            apply_inputs(model, data, thrust, torque, joint_torque)
            rows["t"].append(t)
            rows["load"].append(data.xpos[bar].copy())
            rows["load_desired"].append(load_ref[:3])
            rows["ee"].append(np.array([data.site_xpos[s] for s in ee_sites]))
            rows["ee_desired"].append(np.array([np.array(r.p) for r in refs]))
        if not stepped and step * PHYSICS_DT_S >= sc.events.load_mass_step_time_s:
            model.body_mass[bar] *= mass_step  # 5c. the load-mass step (principal axes kept)
            model.body_inertia[bar] *= mass_step
            stepped = True
        if step < n_steps:
            set_cable_dampers(model, data, sc)  # 5d. the cables' dampers, as the project's
            mujoco.mj_step2(model, data)  # 5e. actuation and integration
            if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
                # (MuJoCo has reset the state: report the step's time, not data.time)
                t_bad = (step + 1) * PHYSICS_DT_S
                raise RuntimeError(f"MuJoCo: the simulation became unstable at {t_bad:.3f} s")
    return Flight(**{k: np.array(v) for k, v in rows.items()})


def _references(pkg, model, data, p, params, generator, measured, load_ref, t, dt) -> list:
    """Each agent's reference: from (6), or load-aware from the payload the cables show.

    Load-aware: the payload from the cables, each at its vehicle's end-effector.
    """
    if generator is None:
        return pkg.references(load_ref, p["load"])
    n = len(params)
    ee = np.array([pkg.end_effector(params[i], measured[i]) for i in range(n)])
    direction, rate = cable_readings(model, data, n)
    load = pkg.load_from_cables(p["load_aware"], p["world"], ee[:, 0].T,
                                ee[:, 1].T, direction, rate)  # fmt: skip
    code, refs = pkg.load_aware_references(
        generator, params, p["load_aware"], p["world"], load_ref, load, measured, dt
    )
    if code:
        raise RuntimeError(f"acm_load_aware_references returned {code} at {t} s")
    return refs


def _saturated(u, lim) -> tuple:
    """The commands as the actuators apply them: thrust in [0, max], torques within +-max."""
    tau_max = np.array(lim.torque_max_n_m)
    joint_max = np.array(lim.joint_torque_max_n_m)
    return (
        np.clip(u.thrust, 0.0, lim.thrust_max_n),
        np.clip(u.torque, -tau_max, tau_max),
        np.clip(u.joint_torque, -joint_max, joint_max),
    )


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point: fly, then print the tracking figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", nargs="?", type=Path, default=DEFAULT)
    parser.add_argument("--duration", type=float, default=5.0, metavar="S")
    parser.add_argument("--rate-hz", type=float, default=DEFAULT_RATE_HZ, metavar="HZ")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument(
        "--against-project",
        action="store_true",
        help="also fly the scenario on the project's own plant and compare",
    )
    args = parser.parse_args(argv)
    try:  # bad input: exit 2, one line
        sc = load_scenario(args.scenario, args.set)
        check(sc, args.duration, args.rate_hz)
    except (ScenarioError, LibraryError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        flight = fly(sc, args.duration, args.rate_hz)
    except RuntimeError as exc:  # the flight failed
        print(f"error: {exc}", file=sys.stderr)
        return 1
    err = flight.load_error
    ee_err = np.linalg.norm(flight.ee - flight.ee_desired, axis=2)
    settle = sc.simulation.settle_time_s
    print(
        f"MuJoCo, {flight.t[-1]:g} s of {sc.path.name} with the packaged controller at "
        f"{args.rate_hz:g} Hz:\n"
        f"  load error: RMS {100 * np.sqrt(np.mean(err**2)):.2f} cm, "
        f"max {100 * err.max():.2f} cm\n"
        f"  end-effector error: max {100 * ee_err.max():.2f} cm"
    )
    if args.against_project and flight.t[-1] > settle:
        mine = settled_rms(flight.t, err, settle)
        theirs = settled_rms(*project_load_error(sc, args.duration), settle)
        print(
            f"  load RMS for t >= {settle:g} s: MuJoCo {100 * mine:.3f} cm, the project's "
            f"plant {100 * theirs:.3f} cm (continuous controller): "
            f"{100 * (mine / theirs - 1):+.1f} %"
        )
    return 0


def settled_rms(t: np.ndarray, err: np.ndarray, settle_s: float) -> float:
    """RMS of ``err`` over ``t >= settle_s``."""
    return float(np.sqrt(np.mean(err[t >= settle_s] ** 2)))


def project_load_error(sc: Scenario, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The scenario on the project's plant: the record times and load position error [m]."""
    from runtime.analysis.flight import run_scenario

    res, _ = run_scenario(sc, Library(), duration_s)
    return res.t, np.linalg.norm(res.signals["load_pos"] - res.signals["load_pos_des"], axis=1)


if __name__ == "__main__":
    sys.exit(main())
