"""What produced a result, and where it goes: provenance and the output-folder rule.

Every ``metrics.json`` (key ``provenance``) and ``result.npz`` (array ``provenance``, a
JSON string) records the scenario file and its bases with their SHA-256, every
override, the duration, the library's source hash, the CasADi and project versions, the
commit (when the repository is a git checkout) and the command that reproduces the run.

The rule for output folders (simulate and campaign): the default folder is
``out/<scenario name>/`` for the scenario as written, and ``out/<name>-<run key>/`` when
overrides or a duration are given (the run key: 8 hex digits of the SHA-256 of the
scenario's files, the overrides and the duration). An existing folder is replaced only by
the same run (the same run key, e.g. ``make run`` again after a code change); a folder
holding anything else is refused, exit code 2, unless ``--force``.
"""

from __future__ import annotations

import hashlib
import json
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

from runtime.core.library import ROOT, Library


class OutputError(ValueError):
    """An output folder that this run must not replace."""


def scenario_files(path: Path) -> list[Path]:
    """The scenario file and the files it is based on (``base``: one or a list), the file first.

    Depth first, each base's own bases after it.
    """
    files, seen = [], set()

    def visit(p: Path) -> None:
        if p.resolve() in seen:
            return
        seen.add(p.resolve())
        files.append(p)
        try:
            base = tomllib.loads(p.read_text()).get("base")
        except (OSError, tomllib.TOMLDecodeError):
            return
        for b in [base] if isinstance(base, str) else base if isinstance(base, list) else []:
            if isinstance(b, str):
                visit(p.parent / b)

    visit(Path(path))
    return files


def _display(path: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(ROOT))
    except ValueError:
        return str(Path(path).resolve())


def scenario_sha256(path: Path) -> str:
    """SHA-256 over ``name NUL content NUL`` of the scenario file and its bases, in order."""
    h = hashlib.sha256()
    for f in scenario_files(path):
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def run_key(path: Path, overrides: list[str], duration_s: float | None) -> str:
    """8 hex digits naming the run: the scenario's files, the overrides, the duration."""
    spec = json.dumps([scenario_sha256(path), list(overrides), duration_s])
    return hashlib.sha256(spec.encode()).hexdigest()[:8]


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(
            ["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=10, check=True
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def project_version() -> str:
    """The version in ``pyproject.toml``."""
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def command_line(
    tool: str, scenario: Path, overrides: list[str], duration_s: float | None, extra=()
) -> str:
    """The shell command that repeats a run, quoted to paste as printed."""
    args = ["python", "-m", tool, "--scenario", _display(scenario)]
    for o in overrides:
        args += ["--set", o]
    if duration_s is not None:
        args += ["--duration", f"{duration_s:g}"]
    return shlex.join([*args, *extra])


def provenance(
    scenario: Path, overrides: list[str], duration_s: float | None, lib: Library
) -> dict:
    """What produced a run (``metrics.json``: ``provenance``)."""
    commit = _git("rev-parse", "HEAD")
    dirty = _git("status", "--porcelain", "--untracked-files=no")
    return {
        "scenario": _display(scenario),
        "scenario_files": [_display(f) for f in scenario_files(scenario)],
        "scenario_sha256": scenario_sha256(scenario),
        "overrides": list(overrides),
        "duration_s": duration_s,
        "run_key": run_key(scenario, overrides, duration_s),
        "library_source_hash": lib.manifest["source_hash"],
        "casadi_version": lib.manifest["casadi_version"],
        "project_version": project_version(),
        "commit": commit,
        "commit_dirty": None if dirty is None else bool(dirty),
        "python": sys.version.split()[0],
        "command": command_line("runtime.simulate", scenario, overrides, duration_s),
    }


def default_folder(name: str, scenario: Path, overrides: list[str], duration_s) -> Path:
    """``out/<name>/``, or ``out/<name>-<run key>/`` for a run with overrides or a duration."""
    if not overrides and duration_s is None:
        return ROOT / "out" / name
    return ROOT / "out" / f"{name}-{run_key(scenario, overrides, duration_s)}"


def check_replaceable(out_dir: Path, key: str, force: bool, what: str = "metrics.json") -> None:
    """Raise OutputError unless ``out_dir`` is absent, empty, the same run's or ``force``."""
    out_dir = Path(out_dir)
    if force or not out_dir.is_dir() or not any(out_dir.iterdir()):
        return
    try:
        held = json.loads((out_dir / what).read_text())["provenance"]["run_key"]
    except (OSError, ValueError, KeyError, TypeError):
        held = None
    if held == key:
        return
    about = "another run's results" if held else "files that are not this run's results"
    raise OutputError(
        f"{out_dir}: holds {about}; pass --force to replace them, or choose another --out"
    )
