"""Every bad input gets one line naming the file and the key, exit code 2, no traceback,
and nothing written. The CLI runs as a subprocess, as a user would run it."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAPER = (ROOT / "scenarios" / "paper.toml").read_text()


def edit(old: str, new: str) -> str:
    assert old in PAPER, old
    return PAPER.replace(old, new, 1)


SWING = PAPER.replace('plant = "paper"', 'plant = "swing"', 1)
LOAD_AWARE_SWING = SWING.replace('plant = "swing"', 'plant = "swing"\ncontroller = "load_aware"', 1)

TEAM = (ROOT / "scenarios" / "team" / "triangle3.toml").read_text()
TEAM = TEAM.replace('base = "../paper.toml"', f'base = "{ROOT / "scenarios" / "paper.toml"}"', 1)
CUSTOM3 = "thickness_m = 0.01\n"


def team(old: str, new: str) -> str:
    assert old in TEAM, old
    return TEAM.replace(old, new, 1)


TEAM_CASES = [
    (
        "team-too-many",
        team("count = 3", "count = 9"),
        "agents.count: expected 2 to 8 agents, got 9",
    ),
    ("team-of-one", team("count = 3", "count = 1"), "agents.count: expected 2 to 8 agents, got 1"),
    (
        "paper-plant-of-three",
        PAPER + "\n[agents]\ncount = 3\n",
        'agents.count: the paper\'s plants fly 2 agents; plant = "team" flies 3',
    ),
    (
        "agent-beyond-count",
        TEAM + "\n[agents.4.uav]\nmass_kg = 1.0\n",
        "agents.4: unknown key (expected common, count, 1 .. 3",
    ),
    (
        "team-unknown-kind",
        team('kind = "triangle"', 'kind = "disc"'),
        "payload.kind: expected one of bar, triangle, plate, box, custom, got 'disc'",
    ),
    (
        "team-kind-for-another-count",
        team('kind = "triangle"', 'kind = "bar"\nlength_m = 2.0'),
        "payload.kind: 2 attachment points for 3 agents (agents.count)",
    ),
    (
        "team-duplicate-points",
        team(
            CUSTOM3, CUSTOM3 + "attach_m = [[0.5, 0.0, 0.0], [-0.5, 0.5, 0.0], [0.5, 0.0, 0.0]]\n"
        ),
        "payload.attach_m: attachment points 1 and 3 are the same point",
    ),
    (
        "team-points-on-a-line",
        team(
            CUSTOM3, CUSTOM3 + "attach_m = [[-1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]\n"
        ),
        "payload.attach_m: the attachment points lie on one line",
    ),
    (
        "team-points-for-another-count",
        team(CUSTOM3, CUSTOM3 + "attach_m = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]\n"),
        "payload.attach_m: 2 attachment points for 3 agents",
    ),
    (
        "team-plate-of-five",
        team('kind = "triangle"', 'kind = "plate"\nsize_m = [2.0, 1.0]').replace(
            "count = 3", "count = 5"
        ),
        "payload.attach_m: a plate has no default points for 5 cables: give them",
    ),
    (
        "team-centre-of-mass-outside",
        team(CUSTOM3, CUSTOM3 + "com_offset_m = [1.5, 0.0, 0.0]\n"),
        "payload.com_offset_m: cable 3 would have to push (-0.612 N)",
    ),
    (
        "team-cables-per-cable",
        team("cable_length_m = [0.5]", "cable_length_m = [0.5, 0.5]"),
        "payload.cable_length_m: expected 1 value or 3 (one per cable), got 2",
    ),
    (
        "team-bad-inertia",
        team(CUSTOM3, CUSTOM3 + "inertia_kg_m2 = [0.01, 0.01, 0.05]\n"),
        "payload.inertia_kg_m2: principal moments",
    ),
    (
        "team-with-a-load-table",
        TEAM + "\n[load]\nmass_kg = 0.3\n",
        "load.mass_kg: a team's payload is [payload], not [load]",
    ),
    (
        "team-geometric",
        team('controller = "load_aware"', 'controller = "geometric"'),
        'controller: a team flies "paper" or "load_aware"',
    ),
    (
        "team-cable-starts-slack",
        TEAM + "\n[agents.2.initial]\noffset_m = [0.0, 0.0, -0.2]\n",
        "agents.2.initial.offset_m: cable 2 starts slack",
    ),
    (
        "team-uavs-too-close",
        team("side_m = 1.6", "side_m = 0.3"),
        "payload.attach_m: UAV1 and UAV2 start 0.30 m apart",
    ),
]

# (case id, scenario text, text the one-line message must contain)
SCENARIO_CASES = TEAM_CASES + [
    (
        "payload-zero-radius",
        SWING + "\n[payload]\nradius_m = 0.0\n",
        "payload.radius_m: must be > 0",
    ),
    (
        "payload-negative-stiffness",
        SWING + "\n[payload]\nstiffness_n_m = -1.0\n",
        "payload.stiffness_n_m: must be > 0",
    ),
    (
        "payload-negative-damping",
        SWING + "\n[payload]\ndamping_n_s_m = -2.0\n",
        "payload.damping_n_s_m: must be >= 0",
    ),
    (
        "zero-pace",
        edit("times_s = [0.0, 5.0,", "pace = 0.0\ntimes_s = [0.0, 5.0,"),
        "trajectory.pace: must be > 0",
    ),
    (
        "unknown-profile",
        edit("times_s = [0.0, 5.0,", 'profile = "minimum_snap"\ntimes_s = [0.0, 5.0,'),
        "trajectory.profile: expected one of minimum_jerk, minimum_crackle",
    ),
    (
        "unknown-controller",
        SWING.replace('plant = "swing"', 'plant = "swing"\ncontroller = "lee_sreenath"', 1),
        "controller: expected one of paper, load_aware, geometric",
    ),
    (
        "load-aware-zero-mass",
        LOAD_AWARE_SWING + "\n[load_aware]\nmass_kg = 0.0\n",
        "load_aware.mass_kg: must be > 0",
    ),
    (
        "load-aware-lead-above-one",
        LOAD_AWARE_SWING + "\n[load_aware]\ncable_lead = 1.5\n",
        "load_aware.cable_lead: must be within [0, 1], got 1.5",
    ),
    (
        "load-aware-negative-arm-share",
        LOAD_AWARE_SWING + "\n[load_aware]\nswing_arm_share = -0.2\n",
        "load_aware.swing_arm_share: must be within [0, 1], got -0.2",
    ),
    (
        "load-aware-zoh",
        edit("[simulation]", '[simulation]\ncontroller = "zoh"').replace(
            'plant = "paper"', 'plant = "paper"\ncontroller = "load_aware"', 1
        ),
        "simulation.controller: the zero-order-hold loop runs the paper's controller",
    ),
    (
        "projection-bounds-reversed",
        PAPER + "\n[agents.common.projection]\nlink_mass_kg = [0.2, 0.08]\n",
        "agents.common.projection.link_mass_kg: needs lower < upper, got 0.2, 0.08",
    ),
    (
        "projection-layer-too-wide",
        PAPER + "\n[agents.common.projection]\nlayer_fraction = 0.5\n",
        "agents.common.projection.layer_fraction: must be within (0, 0.5), got 0.5",
    ),
    (
        "projection-initial-estimate-outside",
        PAPER + "\n[agents.2.projection]\nenabled = true\nlink_mass_kg = [0.12, 0.2]\n",
        "agents.common.initial.link_mass_hat_kg[0]: 0.1 is outside the projection bounds [0.12, 0.2]",
    ),
    (
        "geometric-on-design-model",
        edit('plant = "paper"', 'plant = "design"\ncontroller = "geometric"'),
        'controller: the geometric baseline needs a payload: plant "paper" or "swing"',
    ),
    (
        "geometric-lyapunov-every-step",
        edit('plant = "paper"', 'plant = "paper"\ncontroller = "geometric"').replace(
            "lyapunov_every_step = false", "lyapunov_every_step = true"
        ),
        "simulation.lyapunov_every_step: the geometric baseline has no Lyapunov function",
    ),
    (
        "load-measurement-without-swing-feedback",
        PAPER + "\n[load_measurement]\ndelay_s = 0.02\n",
        'load_measurement.delay_s: only the swing feedback measures the payload (plant = "swing"',
    ),
    (
        "load-measurement-unknown-source",
        LOAD_AWARE_SWING + '\n[load_measurement]\nsource = "lidar"\n',
        "load_measurement.source: expected one of markers, cables, got 'lidar'",
    ),
    (
        "load-measurement-key-of-the-other-source",
        LOAD_AWARE_SWING + "\n[load_measurement]\ndirection_std_rad = 0.01\n",
        'load_measurement.direction_std_rad: applies to source = "cables", not "markers"',
    ),
    (
        "load-measurement-delay-below-the-step",
        LOAD_AWARE_SWING + "\n[load_measurement]\ndelay_s = 0.0004\n",
        "load_measurement.delay_s: 0.0004 s is shorter than the step dt_s = 0.001 s",
    ),
    (
        "load-measurement-negative-noise",
        LOAD_AWARE_SWING + "\n[load_measurement]\nposition_std_m = -0.01\n",
        "load_measurement.position_std_m: must be >= 0",
    ),
    (
        "bar-far-outside-any-vehicle",
        edit("length_m = 2.0", "length_m = 1e9"),
        "load.length_m: 1e+09 m is far outside any aerial manipulator (a bar above 100 m)",
    ),
    (
        "vehicle-mass-far-outside",
        edit("mass_kg = 0.9", "mass_kg = 5000.0"),
        "agents.common.uav.mass_kg: 5000 kg is far outside any aerial manipulator",
    ),
    (
        "waypoint-far-away",
        edit("[6.0, 1.0, 1.5, 0.55, 0.20],", "[6.0e5, 1.0, 1.5, 0.55, 0.20],"),
        "trajectory.poses[5]: 600000 m is far outside any aerial manipulator",
    ),
    (
        "trajectory-needs-more-thrust-than-the-limit",
        PAPER + "\n[agents.common.limits]\nthrust_max_n = 12.5\n",
        "trajectory.times_s: at t = 48.17 s UAV1's end-effector reference needs 12.76 N of "
        "thrust, more than agents.common.limits.thrust_max_n = 12.5 N",
    ),
    ("malformed-toml", PAPER.replace("[load]", "[load", 1), "malformed TOML"),
    (
        "unknown-key-did-you-mean",
        edit("[simulation]", "[simulaton]"),
        "simulaton: unknown key (did you mean 'simulation'?)",
    ),
    (
        "unknown-nested-key",
        edit("link_length_m = [0.4, 0.2, 0.2]", "link_lenght_m = [0.4, 0.2, 0.2]"),
        "agents.common.arm.link_lenght_m: unknown key (did you mean 'link_length_m'?)",
    ),
    ("missing-required-key", edit('plant = "paper"', ""), "plant: missing required key"),
    (
        "wrong-type",
        edit("duration_s = 60.0", 'duration_s = "long"'),
        "simulation.duration_s: expected a number",
    ),
    (
        "unknown-plant",
        edit('plant = "paper"', 'plant = "toy"'),
        "plant: expected one of paper, design",
    ),
    (
        "negative-mass",
        edit("mass_kg = 0.9", "mass_kg = -0.9"),
        "agents.common.uav.mass_kg: must be > 0",
    ),
    (
        "zero-length",
        edit("link_length_m = [0.4, 0.2, 0.2]", "link_length_m = [0.4, 0.0, 0.2]"),
        "agents.common.arm.link_length_m[1]: must be > 0",
    ),
    (
        "wrong-length",
        edit("link_length_m = [0.4, 0.2, 0.2]", "link_length_m = [0.4, 0.2]"),
        "agents.common.arm.link_length_m: expected 3 values",
    ),
    (
        "zero-inertia",
        edit("inertia_kg_m2 = [3.2e-3, 3.2e-3, 5e-3]", "inertia_kg_m2 = [0.0, 3.2e-3, 5e-3]"),
        "agents.common.uav.inertia_kg_m2[0]: must be > 0",
    ),
    ("zero-time-step", edit("dt_s = 0.001", "dt_s = 0.0"), "simulation.dt_s: must be > 0"),
    ("coarse-time-step", edit("dt_s = 0.001", "dt_s = 0.05"), "simulation.dt_s"),
    ("non-finite", edit("mass_kg = 0.1", "mass_kg = nan"), "load.mass_kg: must be finite"),
    ("infinite", edit("length_m = 2.0", "length_m = inf"), "load.length_m: must be finite"),
    (
        "inertia-not-physical",
        edit(
            "[0.03, 0.03, 0.03], [0.03, 0.03, 0.03], [0.03, 0.03, 0.03]",
            "[0.03, 0.03, 0.03], [0.01, 0.01, 0.05], [0.03, 0.03, 0.03]",
        ),
        "agents.common.arm.link_inertia_kg_m2[1]: [0.01, 0.01, 0.05] is not positive definite and physical",
    ),
    (
        "inertia-negative",
        edit(
            "[0.03, 0.03, 0.03], [0.03, 0.03, 0.03], [0.03, 0.03, 0.03]",
            "[0.03, 0.03, 0.03], [0.03, -0.03, 0.03], [0.03, 0.03, 0.03]",
        ),
        "agents.common.arm.link_inertia_kg_m2[1][1]: must be > 0",
    ),
    (
        "com-outside-link",
        edit("com_fraction = [0.5, 0.5, 0.5]", "com_fraction = [0.5, 1.5, 0.5]"),
        "agents.common.arm.com_fraction[1]: must be within [0, 1]",
    ),
    (
        "cables-cannot-reach",
        PAPER + "\n[agents.2.initial]\noffset_m = [1.5, 0.0, 0.0]\n",
        "load.cable_length_m: the end-effectors start",
    ),
    (
        "cables-too-close",
        PAPER + "\n[agents.2.initial]\noffset_m = [-1.2, 0.0, 0.0]\n",
        "load.cable_length_m: the end-effectors start",
    ),
    (
        "obstacle-at-start",
        edit("position_m = [2.5, 1.0, 0.5]", "position_m = [-1.2, 0.0, 0.5]"),
        "obstacle.position_m: UAV1 starts",
    ),
    (
        "trajectory-shorter-than-run",
        edit("duration_s = 60.0", "duration_s = 80.0"),
        "trajectory.times_s: the trajectory ends at 60.0 s, before the run's end (80.0 s)",
    ),
    (
        "trajectory-not-differentiable",
        edit(
            "times_s = [0.0, 5.0, 20.0, 35.0, 45.0, 60.0]",
            "times_s = [0.0, 5.0, 20.0, 20.0, 45.0, 60.0]",
        ),
        "trajectory.times_s[3]: waypoint times must increase strictly",
    ),
    (
        "trajectory-pose-count",
        edit(
            "times_s = [0.0, 5.0, 20.0, 35.0, 45.0, 60.0]", "times_s = [0.0, 5.0, 20.0, 35.0, 60.0]"
        ),
        "trajectory.poses: expected 5 poses",
    ),
    (
        "mass-step-before-start",
        edit("load_mass_step_time_s = 40.0", "load_mass_step_time_s = -1.0"),
        "events.load_mass_step_time_s: must be > 0, got -1.0",
    ),
    (
        "joint-limits-inverted",
        edit("joint_upper_rad = [3.0, 1.5, 2.5]", "joint_upper_rad = [3.0, -1.6, 2.5]"),
        "agents.common.controller.joint_upper_rad[1]",
    ),
    (
        "rest-outside-limits",
        edit("rest_eta_rad = [0.0, -0.6, -0.3]", "rest_eta_rad = [0.0, -2.0, -0.3]"),
        "agents.common.controller.rest_eta_rad[1]",
    ),
    (
        "activation-inside-safety",
        edit("activation_radius_m = 0.9", "activation_radius_m = 0.5"),
        "agents.common.controller.activation_radius_m",
    ),
    (
        "unknown-stop-condition",
        PAPER + '\n[monitor]\nstop_on = ["tilt", "boredom"]\n',
        "monitor.stop_on[1]",
    ),
    (
        "unknown-controller-mode",
        edit("lyapunov_every_step = false", 'lyapunov_every_step = false\ncontroller = "fast"'),
        "simulation.controller: expected one of continuous, zoh",
    ),
    (
        "bool-as-number",
        edit("obstacle_above_main = false", "obstacle_above_main = 0"),
        "agents.common.controller.obstacle_above_main: expected true or false",
    ),
]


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
