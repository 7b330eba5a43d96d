"""``python -m runtime.compare``: every controller over the same cases, tables and figure."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_compare_writes_a_row_per_case_and_controller(tmp_path):
    """Two controllers, no faults: 2 plants x 3 paces x 2 controllers = 12 rows, each with
    a finished run's figures; the figure is written; the one-line progress per run."""
    cmd = [sys.executable, "-m", "runtime.compare", "--out", str(tmp_path),
           "--controllers", "paper", "geometric", "--no-faults", "--no-measurements"]  # fmt: skip
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("completed") == 12
    table = (tmp_path / "comparison.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| quasi") or
            line.startswith("| swinging")]  # fmt: skip
    assert len(rows) == 12
    assert all(" completed " in r for r in rows)
    assert sum("| geometric |" in r for r in rows) == 6
    assert (tmp_path / "figures" / "comparison.png").stat().st_size > 10_000


def test_compare_rejects_an_unknown_controller(tmp_path):
    cmd = [sys.executable, "-m", "runtime.compare", "--out", str(tmp_path),
           "--controllers", "lqr"]  # fmt: skip
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert "invalid choice: 'lqr'" in res.stderr
    assert not (tmp_path / "comparison.md").exists()


def test_measurement_table_flies_every_reading(lib):
    """The swing feedback's measurement table: one completed run per reading of
    MEASUREMENTS at the given pace, each in the Markdown under its label."""
    from runtime.compare import MEASUREMENTS, markdown, run_measurements

    rows = run_measurements(lib, (3.0,), lambda _line: None)
    assert [r.controller for r in rows] == list(MEASUREMENTS)
    assert all(r.metrics["status"] == "completed" for r in rows)
    swing = {r.controller: r.metrics["swing"]["rms_after_settle_m"] for r in rows}
    assert swing["markers, 100 ms"] != swing["markers, exact"]  # the lag does act
    table = markdown([], rows)
    for label in MEASUREMENTS:
        assert f"| swinging 3x | {label} | completed |" in table
