"""Bad scenario files, each with the words its one-line error must hold (``test_bad_input``).

Each case is ``(name, scenario text, needle)``: the paper's scenario (or a team's) with one
value or key broken.
"""

from pathlib import Path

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
