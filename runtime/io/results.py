"""A run's output folder: whether it can be written and replaced, and what it holds.

The files themselves are written by ``Run.write`` (``runtime.analysis.output``, re-exported
here): every file first to a temporary folder beside the output folder, then moved in
(``metrics.json`` last); files of the folder that the run does not write are kept.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from runtime.analysis.output import result_arrays, write_outputs
from runtime.scenario import ScenarioError

__all__ = ["check_writable", "result_arrays", "write_outputs"]


def check_writable(out_dir: Path) -> None:
    """Raise ScenarioError unless ``out_dir`` can be created and written."""
    parent = Path(out_dir).resolve().parent
    for up in [parent, *parent.parents]:  # the first existing ancestor must be a folder
        if up.exists():
            if not up.is_dir():
                raise ScenarioError(
                    f"{out_dir}: output folder cannot be made: {up} is not a folder"
                )
            break
    try:
        parent.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=parent, prefix=".write-test.", delete=True)
        probe.close()
    except OSError as exc:
        raise ScenarioError(
            f"{out_dir}: output folder cannot be written: {exc.strerror or exc}"
        ) from None
    if Path(out_dir).exists() and not Path(out_dir).is_dir():
        raise ScenarioError(f"{out_dir}: output path exists and is not a folder")
