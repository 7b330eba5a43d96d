"""A run's output folder: ``result.npz``, ``metrics.json`` and the files beside them.

Every file is first written to a temporary folder beside the output folder, then moved in
(``metrics.json`` last); files of the folder that the run does not write are kept.
``Run.write`` (``runtime.analysis.flight``) writes a run this way.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from runtime.core.engine import RunResult
from runtime.core.library import Library
from runtime.scenario import Scenario


def result_arrays(
    sc: Scenario, res: RunResult, lib: Library, metrics: dict | None = None
) -> dict[str, np.ndarray]:
    """The arrays of ``result.npz`` (docs/results.md); ``metrics``: its provenance."""
    metrics = metrics or {}
    s = res.signals
    out = {"t": res.t, "state": res.x, "obstacle": np.array(sc.obstacle.position_m)}
    out.update({k: v for k, v in s.items()})
    out["estimate_names"] = np.array(lib.manifest["state"]["estimate_names"])
    if "provenance" in metrics:
        out["provenance"] = np.array(json.dumps(metrics["provenance"]))
    out["state_names"] = np.array(lib.manifest["state"]["agent"])
    return out


def write_outputs(
    out_dir: Path,
    sc: Scenario,
    res: RunResult,
    metrics: dict,
    lib: Library,
    writers: Sequence[Callable[[Path], object]] = (),
) -> list[str]:
    """Write every output to a temporary folder beside ``out_dir``, then move each file in.

    ``writers`` write the optional files (figures, CSV, replay), each called with the
    temporary folder after ``result.npz`` and ``metrics.json`` are in it. Files in
    ``out_dir`` that this run does not write (an animation, a replay, figures of an earlier
    run with plots) are kept, never deleted; their names are returned. ``metrics.json``
    moves last, so a folder whose ``metrics.json`` is this run's holds this run's
    ``result.npz``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)  # the umask's mode, like any other tool
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        np.savez_compressed(tmp / "result.npz", **result_arrays(sc, res, lib, metrics))
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")
        for write in writers:
            write(tmp)
        written = sorted(f.name for f in tmp.iterdir())
        for name in sorted(written, key=lambda n: n == "metrics.json"):
            os.replace(tmp / name, out_dir / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return sorted(f.name for f in out_dir.iterdir() if f.name not in written)
