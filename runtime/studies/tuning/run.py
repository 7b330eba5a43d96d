"""A tuning run: the optimiser over the tuning's objective, its log, resume and results.

Every evaluation of the objective (all scenarios at one point) is appended to
``evaluations.jsonl`` as it finishes. Both optimisers are deterministic, so ``--resume``
replays a stopped run: the evaluations it finds are answered from the log (keyed by the
exact variables), and the optimiser continues from where it stopped with the same history.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from runtime.studies.pool import worker_pool
from runtime.studies.tuning.draws import tails_value
from runtime.studies.tuning.file import Tuning
from runtime.studies.tuning.objective import scenario_objective

#: The objective of a point whose run cannot be read or does not stay finite, relative to
#: the start's: the line search steps back from it (its gradient is zero).
FAILED_FACTOR = 1e3


def _key(u: np.ndarray) -> str:
    return json.dumps([float(x) for x in u])  # repr of each double: exact


class Objective:
    """The tuning's objective ``sum_s weight_s F_s`` and its gradient, evaluated and logged.

    With the ``"worst"`` campaign draws' tails added (``draws.tails_value``). Scenarios
    are evaluated in ``pool``'s workers when given (one scenario per task).
    """

    def __init__(
        self,
        tuning: Tuning,
        log: Path,
        pool=None,
        resume: bool = False,
        on_evaluation: Callable[[dict], None] | None = None,
    ):
        self.tuning, self.log, self.pool, self.on_evaluation = tuning, log, pool, on_evaluation
        self.known: dict[str, dict] = {}
        if resume and log.exists():
            for line in log.read_text().splitlines():
                if line.strip():
                    rec = json.loads(line)
                    self.known[_key(np.asarray(rec["u"]))] = rec
        elif log.exists():
            raise FileExistsError(f"{log} exists: resume it, or write elsewhere")
        self.evaluations = 0
        self.replayed = 0
        self.reference: float | None = None

    def _scenarios(self, u: np.ndarray) -> list[dict]:
        n = len(self.tuning.scenarios)
        if self.pool is None:
            return [scenario_objective(self.tuning, i, list(u)) for i in range(n)]
        jobs = [self.pool.submit(scenario_objective, self.tuning, i, list(u)) for i in range(n)]
        return [j.result() for j in jobs]

    def evaluate(self, u: np.ndarray) -> dict:
        """The record of the evaluation at ``u`` (from the log when it is there)."""
        key = _key(u)
        self.evaluations += 1
        if key in self.known:
            self.replayed += 1
            rec = self.known[key]
        else:
            start = time.perf_counter()
            per = self._scenarios(u)
            failed = [p for p in per if p["value"] is None]
            weights = [w for _, w, _ in self.tuning.scenarios]
            if failed:
                value, grad = None, [0.0] * u.size
            else:
                value, tail_grad = tails_value(self.tuning.tails, per, u.size)
                value += sum(w * p["value"] for w, p in zip(weights, per, strict=True))
                grad = np.sum(
                    [w * np.asarray(p["gradient"]) for w, p in zip(weights, per, strict=True)],
                    axis=0,
                )
                grad = (grad + tail_grad).tolist()
            rec = {
                "u": [float(x) for x in u],
                "values": self.tuning.decode(u),
                "value": value,
                "gradient": grad,
                "seconds": time.perf_counter() - start,
                "scenarios": [{k: v for k, v in p.items() if k != "gradient"} for p in per],
            }
            with open(self.log, "a") as f:
                f.write(json.dumps(rec) + "\n")
            self.known[key] = rec
        if self.reference is None and rec["value"] is not None:
            self.reference = abs(rec["value"]) or 1.0
        if self.on_evaluation:
            self.on_evaluation(rec)
        return rec

    def __call__(self, u: np.ndarray) -> tuple[float, np.ndarray]:
        """The objective and its gradient at ``u``, as the optimisers take them."""
        rec = self.evaluate(np.asarray(u, float))
        if rec["value"] is None:
            return FAILED_FACTOR * (self.reference or 1.0), np.zeros(np.size(u))
        return float(rec["value"]), np.asarray(rec["gradient"])


def _lbfgsb(objective: Objective, u0, bounds, iterations: int, on_iteration) -> dict:
    from scipy.optimize import minimize

    res = minimize(
        objective,
        u0,
        jac=True,
        method="L-BFGS-B",
        bounds=list(zip(*bounds, strict=True)),
        options={"maxiter": iterations, "maxfun": 4 * iterations},
        callback=lambda u: on_iteration(np.asarray(u)),
    )
    return {"u": np.asarray(res.x), "message": str(res.message), "iterations": int(res.nit)}


def _ipopt(objective: Objective, u0, bounds, iterations: int, on_iteration) -> dict:
    from runtime.studies.tuning.ipopt import minimize_ipopt

    return minimize_ipopt(objective, u0, bounds, iterations, on_iteration)


OPTIMISE = {"lbfgsb": _lbfgsb, "ipopt": _ipopt}


def tune(
    tuning: Tuning,
    out: Path,
    workers: int,
    resume: bool,
    progress: bool,
    iterations: int | None = None,
) -> dict:
    """Run the tuning into ``out``; returns the history and the tuned point."""
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    budget = iterations or tuning.iterations
    history: list[dict] = []
    bar = tqdm(
        total=budget, unit="iteration", disable=not progress, desc=tuning.name, dynamic_ncols=True
    )
    start = time.perf_counter()
    processes = worker_pool(min(workers, len(tuning.scenarios))) if workers > 1 else nullcontext()
    with processes as pool:
        objective = Objective(tuning, out / "evaluations.jsonl", pool, resume)

        def on_iteration(u: np.ndarray) -> None:
            # the optimiser's iterate, evaluated already (by its line search)
            rec = objective.known.get(_key(u)) or objective.evaluate(u)
            history.append(
                {
                    "iteration": len(history) + 1,
                    "value": rec["value"],
                    "evaluations": objective.evaluations,
                    "elapsed_s": time.perf_counter() - start,
                }
            )
            bar.update(1)
            bar.set_postfix(cost=f"{rec['value']:.5g}" if rec["value"] is not None else "failed")

        u0 = tuning.start()
        first = objective.evaluate(u0)
        if first["value"] is None:
            bar.close()
            why = "; ".join(s.get("why", "") for s in first["scenarios"] if s["value"] is None)
            raise RuntimeError(f"the scenarios as written cannot be tuned: {why}")
        objective.evaluations = objective.replayed = 0  # the optimiser's own from here
        result = OPTIMISE[tuning.optimizer](objective, u0, tuning.bounds(), budget, on_iteration)
        best = objective.known.get(_key(result["u"])) or objective.evaluate(result["u"])
    bar.close()
    return {
        "start": first,
        "tuned": best,
        "history": history,
        "message": result["message"],
        "iterations": result["iterations"],
        "evaluations": objective.evaluations,
        "replayed": objective.replayed,
        "elapsed_s": time.perf_counter() - start,
    }
