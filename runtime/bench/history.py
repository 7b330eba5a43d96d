"""What a benchmark report remembers, and two reports compared.

A report (``out/benchmark.json``) names its machine: CPU model, cores, the CPU's vector
extensions, compiler, flags, Python and CasADi, the date. ``compare`` reads an old report
beside a new one and gives, for each loop, its speed against its own bare C loop in both
and the quotient of the two. The bare loop runs the same generated step with nothing
around it, so the machine's speed cancels in that ratio: a quotient below 1 is the
project's loop grown slower around its step, on whatever machine each report was made.
Reference reports of the machines the figures in docs/performance.md come from live in
``docs/bench/``.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
from pathlib import Path

#: The CPU flags that decide the vector width of the generated code and of libm.
VECTOR_FLAGS = ("sse2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512vl")


def machine() -> dict:
    """The machine a report was measured on: CPU, cores, vector flags, tools, date."""
    model, flags = "unknown", set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and model == "unknown":
                model = value.strip()
            elif key.strip() == "flags" and not flags:
                flags = set(value.split())
    except OSError:  # not Linux: the platform's name for the processor
        model = platform.processor() or "unknown"
    return {
        "cpu_model": model,
        "cores": os.cpu_count(),
        "vector_flags": [f for f in VECTOR_FLAGS if f in flags],
        "compiler": _first_line([os.environ.get("CC", "gcc"), "--version"]),
        "python": platform.python_version(),
        "casadi": _casadi_version(),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d"),
    }


def _first_line(cmd: list[str]) -> str:
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    return out.splitlines()[0] if out else "unknown"


def _casadi_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("casadi")
    except PackageNotFoundError:
        return "unknown"


class ReportError(ValueError):
    """A report that cannot be compared: ``str`` is the one-line message."""


def read_report(path: Path) -> dict:
    """A benchmark report, or ReportError naming the file and what is wrong."""
    try:
        report = json.loads(Path(path).read_text())
    except OSError as exc:
        raise ReportError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise ReportError(f"{path}: not JSON: {exc.msg} (line {exc.lineno})") from None
    if not isinstance(report, dict) or not isinstance(report.get("rows"), dict):
        raise ReportError(f"{path}: rows: missing (not a report of python -m runtime.benchmark)")
    return report


def loop_ratios(report: dict) -> dict[str, float]:
    """Each loop's real-time factor over its own bare C loop's, same report.

    (a), (c), (d) against (b); (e) against (f); each team's simulate loop against its bare
    loop (``teams N``). A loop missing from the report is left out.
    """
    rows, out = report["rows"], {}

    def rtf(row: dict) -> float:
        return row["horizon_s"] / row["median_s"]

    bare = {"b_bare_c_loop": ("a_simulate_loop", "c_casadi_interpreter", "d_solve_ivp_rk45"),
            "f_swing_bare_c_loop": ("e_swing_simulate_loop",)}  # fmt: skip
    for base, loops in bare.items():
        if base not in rows:
            continue
        for name in loops:
            if name in rows:
                out[name] = rtf(rows[name]) / rtf(rows[base])
    for n, row in report.get("teams", {}).items():
        out[f"teams N = {n}"] = row["bare_c_loop"]["median_s"] / row["simulate_loop"]["median_s"]
    return out


def compare(old: dict, new: dict) -> list[dict]:
    """For every loop both reports have: its ratio to its bare loop in each, and new / old."""
    before, after = loop_ratios(old), loop_ratios(new)
    return [
        {
            "loop": name,
            "old": before[name],
            "new": after[name],
            "change": after[name] / before[name],
        }
        for name in after
        if name in before
    ]


def comparison_lines(old: dict, new: dict, old_name: str, new_name: str) -> list[str]:
    """The comparison as the terminal shows it, the two machines named first."""
    lines = []
    for label, rep in (("old", old), ("new", new)):
        m = rep.get("machine", {})
        name = old_name if label == "old" else new_name
        lines.append(
            f"{label}: {name}: {m.get('cpu_model', 'machine not recorded')}, "
            f"{m.get('cores', '?')} cores, {m.get('date', 'no date')}"
        )
    lines.append(f"  {'loop':<26}{'old vs bare':>13}{'new vs bare':>13}{'new / old':>11}")
    for row in compare(old, new):
        lines.append(
            f"  {row['loop']:<26}{row['old']:>13.3f}{row['new']:>13.3f}{row['change']:>11.3f}"
        )
    return lines
