"""``python -m runtime.compare``: every controller over the same cases, tables and figure."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_compare_writes_a_row_per_case_and_controller(tmp_path):
    """Two controllers, no faults: 2 plants x 3 paces x 2 obstacle handlings (each
    controller's own, none) x 2 controllers = 24 rows, each with a finished run's figures;
    the figure is written; the one-line progress per run."""
    cmd = [sys.executable, "-m", "runtime.compare", "--out", str(tmp_path),
           "--controllers", "paper", "geometric", "--no-faults", "--no-measurements",
           "--no-sampled"]  # fmt: skip
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("completed") == 24
    table = (tmp_path / "comparison.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| quasi") or
            line.startswith("| swinging")]  # fmt: skip
    assert len(rows) == 24
    assert all(" completed " in r for r in rows)
    assert sum("| geometric |" in r for r in rows) == 12
    assert sum("no obstacle task | paper |" in r for r in rows) == 6
    assert (tmp_path / "figures" / "comparison.png").stat().st_size > 10_000


def test_compare_rejects_an_unknown_controller(tmp_path):
    cmd = [sys.executable, "-m", "runtime.compare", "--out", str(tmp_path),
           "--controllers", "lqr"]  # fmt: skip
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert "invalid choice: 'lqr'" in res.stderr
    assert not (tmp_path / "comparison.md").exists()


def test_measurement_table_flies_every_reading(lib):
    """The swing feedback's measurement table: one run per reading of MEASUREMENTS at the
    given pace, each in the Markdown under its label. The tuned feedback reads the payload
    through a lag: every reading up to 20 ms late completes, and the load error grows with
    the lag (3x, measured 1.80, 2.04, 3.28 cm RMS exact, 20 ms, 50 ms; 100 ms diverges)."""
    from runtime.studies.compare import MEASUREMENTS, markdown, run_measurements

    rows = run_measurements(lib, (3.0,), lambda _line: None)
    assert [r.controller for r in rows] == list(MEASUREMENTS)
    by = {r.controller: r.metrics for r in rows}
    for label, m in by.items():
        if "50 ms" not in label and "100 ms" not in label:
            assert m["status"] == "completed", label
    rms = [by[f"markers, {k}"]["load_position_error"]["after_settle"]["rms_m"]
           for k in ("exact", "20 ms", "50 ms")]  # fmt: skip
    assert rms[0] < rms[1] < rms[2], rms
    swing = {k: m["swing"]["rms_after_settle_m"] for k, m in by.items()}
    assert swing["markers, 100 ms"] != swing["markers, exact"]  # the lag does act
    table = markdown([], rows)
    for label in MEASUREMENTS:
        assert f"| swinging 3x | {label} | {by[label]['status']} |" in table


def test_sampled_table_flies_each_controller_and_reads_its_spectral_radius(lib, monkeypatch):
    """The sampled-data table at one rate: a 60 s run per controller and one of the tuned
    load-aware controller's own scenario of the case, each with the spectral radius of its
    sampled loop at the hover; the paper's controller as written (Table I) is unstable
    there at 200 Hz (measured 1.0112), the gradient-tuned load-aware one stable."""
    import runtime.studies.compare as compare

    case = {"200 Hz, 1 mm / 1 mrad": (200, 0.001, 0.001, "zoh_200hz_noise.toml")}
    monkeypatch.setattr(compare, "SAMPLED", case)
    shipped = "load_aware_gradient"
    rows = compare.run_sampled(lib, ["paper", shipped], lambda _line: None)
    radius = {r.controller: r.metrics["sampling"]["radius"] for r in rows}
    assert list(radius) == ["paper", shipped, f"{shipped}, zoh_200hz_noise.toml"]
    assert radius[shipped] < 1.0 + 1e-4 < radius["paper"], radius
    # the shipped scenario is the tuned configuration with the case's noise: the same run
    assert rows[1].metrics["load_position_error"] == rows[2].metrics["load_position_error"]
    table = compare.markdown([], None, rows)
    assert "## Sampled data" in table
    assert f"| {radius[shipped]:.4f} |" in table


def test_a_controller_flies_the_shipped_fault_files_with_its_own_gains(tmp_path):
    """``load_aware_best`` over the shipped load-aware fault files (the gradient-tuned
    gains) with ``fault_overrides`` is the scenario of the fault's own base, the search's
    gains and the shipped file's own tables, as a file would write it: every field equal."""
    from runtime.scenario import load_scenario, read_scenario_data
    from runtime.studies.compare import OWN_FAULTS, fault_overrides

    gains = ROOT / "scenarios" / "gains" / "load_aware.toml"
    files = sorted(OWN_FAULTS["load_aware_best"].glob("*.toml"))
    assert len(files) == 6
    for f in files:
        text = f.read_text()
        base = ROOT / "scenarios" / "faults" / f.name
        assert read_scenario_data(f)["name"].startswith("load_aware_")
        lines = [ln for ln in text.splitlines() if not ln.startswith("base")]
        own = tmp_path / f.name
        own.write_text(f'base = ["{base}", "{gains}"]\n' + "\n".join(lines) + "\n")
        want = load_scenario(own, [], check_start=False)
        got = load_scenario(f, fault_overrides("load_aware_best", f), check_start=False)
        assert repr(got).replace(str(f), "F") == repr(want).replace(str(own), "F"), f.name
        assert fault_overrides("load_aware_gradient", f) == []


def test_compare_writes_no_tracked_file_unless_asked():
    """``make compare`` and the command's default write to out/compare/, an ignored folder;
    only ``make docs-compare`` names docs/."""
    import subprocess as sp

    from runtime.studies.compare import parser

    out = parser().parse_args([]).out
    assert out == ROOT / "out" / "compare"
    for f in ("comparison.md", "figures/comparison.png"):
        rel = (out / f).relative_to(ROOT)
        assert sp.run(["git", "check-ignore", "-q", str(rel)], cwd=ROOT).returncode == 0
    plain = sp.run(["make", "-n", "compare"], cwd=ROOT, capture_output=True, text=True)
    docs = sp.run(["make", "-n", "docs-compare"], cwd=ROOT, capture_output=True, text=True)
    line = [x for x in plain.stdout.splitlines() if "runtime.compare" in x]
    assert line and "--out" not in line[0]
    assert any("runtime.compare --out docs" in x for x in docs.stdout.splitlines())


def test_a_controller_is_refused_only_where_its_sampled_loop_does_not_exist():
    """Read from the scenario, not its file name: the quasi-static plant's zero-order-hold
    loop is the paper's; the swinging plant has every family's; continuous runs fly all."""
    from runtime.studies.compare import _supported

    zoh = ROOT / "scenarios" / "faults" / "zoh_200hz.toml"
    assert _supported(zoh, "paper") == _supported(zoh, "paper_tuned") == ""
    for ctl in ("paper_tilt", "load_aware", "load_aware_best", "geometric"):
        assert "zero-order-hold loop runs the paper's controller" in _supported(zoh, ctl)
    swing_zoh = ROOT / "scenarios" / "load_aware" / "zoh_200hz_noise.toml"
    for ctl in ("paper", "load_aware_best", "geometric"):
        assert _supported(swing_zoh, ctl) == ""
        assert _supported(ROOT / "scenarios" / "faults" / "wind.toml", ctl) == ""
