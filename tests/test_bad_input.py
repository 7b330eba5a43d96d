"""Every bad input gets one line naming the file and the key, exit code 2, no traceback,
and nothing written. The CLI runs as a subprocess, as a user would run it."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.bad_scenarios import ROOT, SCENARIO_CASES


def run(args, cwd=ROOT, root_python=sys.executable):
    return subprocess.run(
        [root_python, "-m", "runtime.simulate", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
    )


def assert_clean_failure(res, *needles):
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    for n in needles:
        assert n in lines[0], lines[0]


@pytest.mark.parametrize("case, text, needle", SCENARIO_CASES, ids=[c[0] for c in SCENARIO_CASES])
def test_bad_scenario_file(tmp_path, case, text, needle):
    f = tmp_path / f"{case}.toml"
    f.write_text(text)
    out = tmp_path / "out"
    res = run(["--scenario", str(f), "--out", str(out), "--no-plots"])
    assert_clean_failure(res, str(f), needle)
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == [f.name]


#: The cases whose error is the start state's (``runtime.scenario.start``).
START_CASES = [
    c
    for c in SCENARIO_CASES
    if c[0]
    in (
        "team-cable-starts-slack",
        "team-uavs-too-close",
        "cables-cannot-reach",
        "cables-too-close",
        "obstacle-at-start",
    )
]


@pytest.mark.parametrize("case, text, needle", START_CASES, ids=[c[0] for c in START_CASES])
def test_a_start_the_scenario_cannot_have_is_an_error_of_loading(tmp_path, case, text, needle):
    """``load_scenario`` raises it (no library of the run built, nothing flown); a scenario
    built without the check still fails the flight with the same error."""
    from runtime.analysis.flight import fly
    from runtime.scenario import (
        ScenarioError,
        load_scenario,
        read_scenario_data,
        scenario_from_data,
    )

    f = tmp_path / f"{case}.toml"
    f.write_text(text)
    assert len(START_CASES) == 5
    with pytest.raises(ScenarioError, match="start") as loading:
        load_scenario(f)
    assert needle in str(loading.value) and str(loading.value).startswith(str(f))
    sc = scenario_from_data(read_scenario_data(f), f, check_start=False)
    with pytest.raises(ScenarioError) as flying:
        fly(sc, duration_s=0.01)
    assert str(flying.value) == str(loading.value)


CLI_CASES = [
    ("unknown-flag", ["--frobnicate"], "unrecognized arguments: --frobnicate"),
    (
        "unknown-scenario",
        ["--scenario", "scenarios/nope.toml"],
        "scenarios/nope.toml: no such scenario file",
    ),
    (
        "bad-set",
        ["--set", "simulation.duration_s"],
        "--set simulation.duration_s: expected KEY=VALUE",
    ),
    (
        "bad-set-value",
        ["--set", "simulation.duration_s=fast"],
        "--set simulation.duration_s=fast: simulation.duration_s: expected a number",
    ),
    (
        "set-value-neither-toml-nor-word",
        ["--set", "load.mass_kg=1..2"],
        "--set load.mass_kg=1..2: '1..2' is neither a TOML value nor a plain word",
    ),
    (
        "set-quoted-number-is-a-string",
        ["--set", 'load.mass_kg="0.1"'],
        "load.mass_kg: expected a number, got the string '0.1'",
    ),
    (
        "set-number-with-a-unit",
        ["--set", "simulation.duration_s=10s"],
        "'10s' is a number with a unit; units are in the key's name (e.g. _s, _m, _kg): "
        "write simulation.duration_s=10",
    ),
    (
        "two-scenarios",
        ["scenarios/paper.toml", "--scenario", "scenarios/matched.toml"],
        "two scenarios given: scenarios/paper.toml and --scenario scenarios/matched.toml",
    ),
    (
        "set-plain-string-is-checked",
        ["--set", "plant=toy"],
        "--set plant=toy: plant: expected one of paper, design, swing",
    ),
    (
        "set-names-the-override-in-a-cross-check",
        ["--set", "agents.2.controller.activation_radius_m=0.5"],
        "--set agents.2.controller.activation_radius_m=0.5: agents.2.controller."
        "activation_radius_m: R = 0.5 m must exceed",
    ),
    (
        "set-unknown-key",
        ["--set", "load.weight=3"],
        "--set load.weight=3: load.weight: unknown key",
    ),
    ("negative-duration", ["--duration", "-1"], "--duration: must be > 0, got -1.0"),
    (
        "duration-past-trajectory",
        ["--duration", "100"],
        "--duration 100: trajectory.times_s: the trajectory ends at 60.0 s, before the run's end",
    ),
    (
        "duration-shorter-than-a-step",
        ["--duration", "0.0001"],
        "--duration 0.0001: simulation.duration_s: shorter than one step",
    ),
    ("duration-not-a-number", ["--duration", "soon"], "argument --duration: invalid float value"),
]


@pytest.mark.parametrize("case, args, needle", CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_bad_command_line(tmp_path, case, args, needle):
    res = run([*args, "--out", str(tmp_path / "out"), "--no-plots"])
    assert_clean_failure(res, needle)
    assert not (tmp_path / "out").exists()


def test_unwritable_output_path(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    res = run(["--out", str(blocker / "out"), "--no-plots", "--duration", "1"])
    assert_clean_failure(res, str(blocker / "out"), f"cannot be made: {blocker} is not a folder")
    res = run(["--out", str(blocker), "--no-plots", "--duration", "1"])
    assert_clean_failure(res, str(blocker), "output path exists and is not a folder")


def copy_repo(tmp_path: Path) -> Path:
    root = tmp_path / "repo"
    for d in ("symbolic", "codegen", "runtime", "scenarios", "generated"):
        shutil.copytree(ROOT / d, root / d, ignore=shutil.ignore_patterns("__pycache__", "build"))
    return root


def test_missing_library_says_make_codegen(tmp_path):
    root = copy_repo(tmp_path)
    (root / "generated" / "libacm.so").unlink()
    assert_clean_failure(run(["--no-plots"], cwd=root), "libacm.so not found: run `make codegen`")


def test_stale_library_says_make_codegen(tmp_path):
    root = copy_repo(tmp_path)
    p = root / "symbolic" / "nsb.py"
    p.write_text(p.read_text() + "\n# edited\n")
    assert_clean_failure(run(["--no-plots"], cwd=root), "stale", "run `make codegen`")


def test_casadi_version_mismatch_is_refused(tmp_path):
    root = copy_repo(tmp_path)
    m = root / "generated" / "manifest.json"
    m.write_text(m.read_text().replace('"casadi_version": "3.8.2"', '"casadi_version": "3.6.0"'))
    assert_clean_failure(run(["--no-plots"], cwd=root), "CasADi 3.6.0", "installed is 3.8.2")


def test_no_c_compiler_is_one_clear_line(tmp_path):
    res = subprocess.run(
        ["make", "-s", "lib", "CC=/nonexistent/gcc"], cwd=ROOT, capture_output=True, text=True
    )
    assert res.returncode != 0
    assert "C compiler '/nonexistent/gcc' not found" in res.stderr + res.stdout


# the controller package's command lines (docs/deploying.md)
PACKAGE_CLI_CASES = [
    (
        "sil-continuous-controller",
        ["-m", "runtime.sil", "scenarios/paper.toml"],
        "scenarios/paper.toml: simulation.controller: the software-in-the-loop run needs",
    ),
    (
        "sil-unknown-key",
        ["-m", "runtime.sil", "--set", "load.weight=3"],
        "--set load.weight=3: load.weight: unknown key",
    ),
    (
        "package-params-geometric",
        ["-m", "runtime.package", "scenarios/paper.toml", "--set", "controller=geometric"],
        "controller: controller = 'geometric' has no C package",
    ),
    (
        "package-params-unwritable",
        ["-m", "runtime.package", "scenarios/paper.toml", "--out", "/nonexistent/dir/p.c"],
        "/nonexistent/dir/p.c: cannot write",
    ),
    (
        "cosim-paper-plant",
        ["examples/mujoco_cosim.py", "scenarios/paper.toml"],
        "scenarios/paper.toml: plant: MuJoCo flies the swinging plant, not 'paper'",
    ),
    (
        "cosim-rate",
        ["examples/mujoco_cosim.py", "--rate-hz", "300"],
        "--rate-hz 300: must divide 1000 Hz",
    ),
    (
        "cosim-duration",
        ["examples/mujoco_cosim.py", "--duration", "100"],
        "--duration 100: must be in (0, 60] s",
    ),
]


@pytest.mark.parametrize(
    "case, args, needle", PACKAGE_CLI_CASES, ids=[c[0] for c in PACKAGE_CLI_CASES]
)
def test_bad_package_command_line(case, args, needle):
    res = subprocess.run(
        [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert_clean_failure(res, needle)
