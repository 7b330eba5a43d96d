"""Flying a scenario, for every command: library, start, run, stop conditions, metrics.

``fly`` does it all; the pieces (``run_scenario``, ``initial_state``,
``measurement_noise``) serve the tools that need one of them alone.

``fly`` returns a ``Run``: the scenario, the library, the recorded result cut at its first
listed failure, the monitors' flags, the metrics with the criterion, and the labels of the
state, the records and the estimates from the manifest.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime.analysis.metrics import Status, apply_stop_conditions, compute_metrics
from runtime.analysis.output import write_outputs
from runtime.core.batch import BATCH_KINDS, BatchLoop, BatchRun
from runtime.core.engine import ClosedLoop, RunResult
from runtime.core.library import Library
from runtime.scenario import Scenario
from runtime.scenario.start import initial_state, scenario_library

__all__ = [
    "Run",
    "batch_key",
    "fly",
    "fly_batch",
    "initial_state",
    "measurement_noise",
    "run_scenario",
    "scenario_library",
]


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

    def write(self, out_dir: Path, writers: Sequence[Callable[[Path], object]] = ()) -> list[str]:
        """Write ``result.npz``, ``metrics.json`` and the ``writers``' files into ``out_dir``.

        Each file goes to a temporary folder first and is then moved in, ``metrics.json``
        last (``runtime.analysis.output.write_outputs``); returns the names of the folder's
        files this run did not write (kept, never deleted).
        """
        return write_outputs(out_dir, self.scenario, self.result, self.metrics, self.library,
                             writers)  # fmt: skip

    def __getitem__(self, name: str) -> np.ndarray:
        """A recorded signal by name, time on axis 0 (``run["load_pos"]``)."""
        try:
            return self.result.signals[name]
        except KeyError:
            raise KeyError(f"{name!r} is not a recorded signal of this run "
                           f"(one of {', '.join(self.signal_names)})") from None  # fmt: skip


def batch_key(sc: Scenario, duration_s: float | None = None) -> tuple | None:
    """What scenarios must share to fly in one batch (``fly_batch``); None: not batchable.

    The family (``runtime.core.batch.BATCH_KINDS``, continuous-time, not recorded at every
    step), time step, horizon, recording, and whether measured with errors (noise, or
    projection, which takes the measured-state loop).
    """
    s = sc.simulation
    if sc.kind not in BATCH_KINDS or s.controller != "continuous" or s.lyapunov_every_step:
        return None
    noisy = measurement_noise(sc, 1) is not None or any(a.projection.enabled for a in sc.agents)
    horizon = s.duration_s if duration_s is None else duration_s
    return (sc.kind, s.dt_s, horizon, s.record_every, noisy)


def fly_batch(
    scenarios: list[Scenario],
    batch: Library,
    lib: Library | None = None,
    duration_s: float | None = None,
) -> list[Run]:
    """Fly several scenarios of one family in one loop of the batch library ``batch``.

    Each ``Run`` is the one ``fly`` gives for its scenario alone (bit for bit, but the wall
    time: the batch's, shared out), a non-finite run cut without stopping the others. The
    scenarios share the family, time step, horizon and recording, are continuous-time, and
    are all measured with errors or all exactly (``runtime.core.batch``); ``lib``: the main
    library (default: loaded).
    """
    lib = lib or Library()
    first = scenarios[0]

    def structure(sc: Scenario) -> tuple:
        s = sc.simulation
        return (sc.kind, s.dt_s, s.duration_s, s.record_every, s.controller,
                s.lyapunov_every_step)  # fmt: skip

    for sc in scenarios[1:]:
        if structure(sc) != structure(first):
            raise ValueError(f"{sc.path}: {structure(sc)} differs from the batch's "
                             f"{structure(first)} (family, step, horizon, recording)")  # fmt: skip
    if first.simulation.controller != "continuous" or first.simulation.lyapunov_every_step:
        raise ValueError(f"{first.path}: a batch flies continuous-time runs recorded as usual")
    horizon = first.simulation.duration_s if duration_s is None else duration_s
    dt = first.simulation.dt_s
    n_macro = int(round(horizon / dt)) + 1
    runs = []
    for sc in scenarios:
        params = sc.param_arrays(lib.parameter_fields)
        x0 = initial_state(sc, lib, params)
        noise = measurement_noise(sc, n_macro)
        runs.append(BatchRun(params, sc.trajectory, [a.wind for a in sc.agents], x0, noise))
    start = time.perf_counter()
    results = BatchLoop(batch, lib, first.kind, runs, dt).run(
        horizon, first.simulation.record_every
    )
    wall = (time.perf_counter() - start) / len(scenarios)
    out = []
    state = lib.manifest["state"]
    for sc, res in zip(scenarios, results, strict=True):
        res, stop, flags = apply_stop_conditions(sc, res)
        metrics = compute_metrics(sc, res, wall, stop, flags, state["agent"], state.get("payload"))
        out.append(Run(sc, lib, res, stop, flags, metrics, wall))
    return out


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
