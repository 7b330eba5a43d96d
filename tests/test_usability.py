"""What a new user meets: results never lost, provenance, commands that paste, exit codes,
help text, the terminal summary, the campaign summary, the build's compiler. The CLIs run
as subprocesses, as a user would run them."""

import json
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from runtime.io.provenance import default_folder, run_key
from runtime.scenario import load_scenario
from runtime.studies.campaign import METRICS, Campaign, run_campaign, status_line, summarize

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "scenarios" / "paper.toml"


def simulate(*args, merged=False):
    return subprocess.run(
        [sys.executable, "-m", "runtime.simulate", "--no-plots", *args],
        cwd=ROOT,
        capture_output=not merged,
        stdout=subprocess.PIPE if merged else None,
        stderr=subprocess.STDOUT if merged else None,
        text=True,
        timeout=300,
    )


def test_a_run_never_replaces_another_runs_results(tmp_path):
    """The same folder: a different run is refused (exit 2, files untouched), the same run
    again rewrites its own files, --force writes over another run's."""
    out = tmp_path / "out"
    first = simulate("--duration", "1", "--out", str(out))
    assert first.returncode == 0, first.stderr
    before = (out / "metrics.json").read_bytes()
    other = simulate("--duration", "1", "--set", "load.mass_kg=0.12", "--out", str(out))
    assert other.returncode == 2
    assert f"{out}: holds another run's results; pass --force" in other.stderr
    assert (out / "metrics.json").read_bytes() == before
    assert simulate("--duration", "1", "--out", str(out)).returncode == 0
    forced = simulate("--duration", "1", "--set", "load.mass_kg=0.12", "--out", str(out), "--force")
    assert forced.returncode == 0
    assert json.loads((out / "metrics.json").read_text())["provenance"]["overrides"] == [
        "load.mass_kg=0.12"
    ]
    # a folder of other files is not a run's: refused too
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    res = simulate("--duration", "1", "--out", str(tmp_path / "mine"))
    assert res.returncode == 2 and "files that are not this run's results" in res.stderr


def test_a_rerun_keeps_every_file_it_does_not_write(tmp_path):
    """A run with figures, its replay and its animation; the same run again without plots
    rewrites result.npz and metrics.json, keeps every other file byte for byte and names
    them. Even --force with another run deletes nothing. The folders follow the umask."""
    import os

    out = tmp_path / "run"
    umask = lambda: os.umask(0o022)  # noqa: E731
    first = subprocess.run(
        [sys.executable, "-m", "runtime.simulate", "--duration", "1", "--replay", "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=300, preexec_fn=umask,
    )  # fmt: skip
    assert first.returncode == 0, first.stderr
    assert out.stat().st_mode & 0o777 == 0o755
    anim = subprocess.run([sys.executable, "-m", "runtime.animate", str(out), "--format", "gif",
                           "--fps", "4"], cwd=ROOT, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert anim.returncode == 0, anim.stderr
    (out / "notes.txt").write_text("mine")
    theirs = {f.name: f.read_bytes() for f in out.iterdir() if f.suffix != ".json" and
              f.name != "result.npz"}  # fmt: skip
    assert {"replay.html", "animation.gif", "notes.txt"} <= set(theirs)
    assert sum(n.endswith(".png") for n in theirs) >= 5
    metrics = (out / "metrics.json").stat().st_mtime_ns
    again = simulate("--duration", "1", "--out", str(out))
    assert again.returncode == 0, again.stderr
    assert (out / "metrics.json").stat().st_mtime_ns != metrics
    assert {n: (out / n).read_bytes() for n in theirs} == theirs
    kept = re.search(r"kept, not rewritten by this run: (.*)", again.stdout).group(1)
    assert set(kept.split(", ")) == set(theirs)
    forced = simulate("--duration", "1", "--set", "load.mass_kg=0.12", "--out", str(out), "--force")
    assert forced.returncode == 0, forced.stderr
    assert {n: (out / n).read_bytes() for n in theirs} == theirs
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")]  # no temporary left


def test_default_folders_differ_per_distinct_run():
    """The scenario as written: out/<name>/; any override or duration: its own folder."""
    assert default_folder("paper", PAPER, [], None) == ROOT / "out" / "paper"
    a = default_folder("paper", PAPER, ["agents.common.controller.obstacle_gain=0"], None)
    b = default_folder("paper", PAPER, [], 10.0)
    assert len({a, b, ROOT / "out" / "paper"}) == 3
    assert a.name == f"paper-{run_key(PAPER, ['agents.common.controller.obstacle_gain=0'], None)}"


def test_a_run_is_reproduced_from_its_own_metrics(tmp_path):
    """metrics.json and result.npz name what produced them; the recorded command, pasted
    into a shell, gives the same arrays to the bit."""
    out = tmp_path / "a"
    res = simulate("--duration", "1.5", "--set", "load.mass_kg=0.11", "--out", str(out))
    assert res.returncode == 0, res.stderr
    prov = json.loads((out / "metrics.json").read_text())["provenance"]
    manifest = json.loads((ROOT / "generated" / "manifest.json").read_text())
    assert prov["scenario"] == "scenarios/paper.toml"
    assert prov["overrides"] == ["load.mass_kg=0.11"] and prov["duration_s"] == 1.5
    assert prov["library_source_hash"] == manifest["source_hash"]
    assert prov["casadi_version"] == manifest["casadi_version"]
    assert len(prov["scenario_sha256"]) == 64 and prov["project_version"]
    with np.load(out / "result.npz") as z:
        assert json.loads(str(z["provenance"])) == prov
        first = {k: z[k] for k in z.files if k != "provenance"}
    cmd = shlex.split(prov["command"])
    assert cmd[:3] == ["python", "-m", "runtime.simulate"]
    again = simulate(*cmd[3:], "--out", str(tmp_path / "b"))
    assert again.returncode == 0, again.stderr
    with np.load(tmp_path / "b" / "result.npz") as z:
        for k, v in first.items():
            assert np.array_equal(z[k], v), k


def test_set_takes_plain_strings():
    """--set plant=design, as typed in a shell, is the string "design"."""
    sc = load_scenario(PAPER, ["plant=design", 'simulation.controller="continuous"'])
    assert sc.plant == "design" and sc.simulation.controller == "continuous"


def test_exit_code_3_for_a_failed_criterion_and_not_applicable_checks(tmp_path):
    """A completed run that fails its criterion: exit 3, distinct from bad input (2) and a
    failed run (1); a run shorter than the settle time: its settled-error checks are not
    applicable (null in metrics.json), not a FAIL."""
    out = str(tmp_path / "out")
    res = simulate("--duration", "6", "--set", "criterion.load_rms_max_m=1e-6", "--out", out)
    assert res.returncode == 3, res.stderr
    assert "criterion: FAIL (load_rms_max_m)" in res.stdout
    short = simulate("--duration", "2", "--out", out, "--force")
    assert short.returncode == 0, short.stderr
    assert "not applicable: load_error_max_m, load_rms_max_m" in short.stdout
    crit = json.loads((tmp_path / "out" / "metrics.json").read_text())["criterion"]
    assert crit["checks"]["load_rms_max_m"] is None and crit["passed"]
    # the recovery after the mass step at 40 s (2.01 s in the paper run): bounded at 1 s it
    # fails; 1 s after the step it cannot be told yet
    slow = simulate("--duration", "44", "--set", "criterion.recovery_time_max_s=1.0",
                    "--out", out, "--force")  # fmt: skip
    assert slow.returncode == 3 and "criterion: FAIL (recovery_time_max_s)" in slow.stdout
    early = simulate("--duration", "41", "--out", out, "--force")
    assert "not applicable: recovery_time_max_s (not in this run: no load-mass step, or too " \
        "short a time after it)" in early.stdout  # fmt: skip


def test_summary_says_which_side_of_the_bound_and_whether_the_obstacle_task_acted(tmp_path):
    """On the design model V never grows, and the summary says so; without the obstacle
    gain, UAV2 still enters the activation radius but the task does not act."""
    res = simulate("--scenario", "scenarios/matched.toml", "--duration", "22", "--set",
                   "agents.common.controller.obstacle_gain=0", "--out", str(tmp_path / "m"))  # fmt: skip
    assert res.returncode in (0, 3), res.stderr
    lines = res.stdout.splitlines()
    ly = next(line for line in lines if "max V_dot / (1 + V)" in line)
    assert float(ly.split()[6]) <= 1e-9 and "(at most 1e-9: V never grew;" in ly
    ob = next(line for line in lines if line.strip().startswith("obstacle task"))
    assert ob.split("obstacle task", 1)[1].strip() == "UAV1 never inside R, UAV2 inside R, gain 0"
    m = json.loads((tmp_path / "m" / "metrics.json").read_text())["obstacle"]
    assert m["inside_activation_radius"] == [False, True] and m["task_acted"] == [False, False]
    acted = simulate("--duration", "22", "--out", str(tmp_path / "p"))
    ob = next(line for line in acted.stdout.splitlines() if line.strip().startswith("obstacle"))
    assert ob.split("obstacle task", 1)[1].strip() == "UAV1 never inside R, UAV2 acted"


def test_terminal_summary_names_agents_and_warns_before_the_last_line(tmp_path):
    """Per-agent values named UAV1, UAV2; the V_dot ratio explained; a warning (the
    saturation fault saturates both vehicles after the mass step) before 'results in'."""
    res = simulate(
        "--scenario", "scenarios/faults/saturation.toml", "--out", str(tmp_path / "s"), merged=True
    )
    assert res.returncode == 0, res.stdout
    lines = res.stdout.splitlines()
    dist = next(line for line in lines if "min UAV-obstacle distance" in line)
    assert "UAV1 " in dist and ", UAV2 " in dist and dist.count(" m") >= 2
    ly = next(line for line in lines if "max V_dot / (1 + V)" in line)
    assert float(ly.split()[6]) > 1e-9 and "(above 1e-9: V grew somewhere" in ly  # off design
    warn = next(i for i, line in enumerate(lines) if line.startswith("warning: saturation"))
    assert "UAV1 " in lines[warn] and "UAV2 " in lines[warn]
    assert lines[-1].startswith("results in ") and warn < len(lines) - 1


COMMANDS = [
    "runtime.simulate",
    "runtime.animate",
    "runtime.export",
    "runtime.replay",
    "runtime.campaign",
    "runtime.margin",
    "runtime.compare",
    "runtime.benchmark",
    "codegen",
    "tests.mutate",
]


@pytest.mark.parametrize("module", COMMANDS)
def test_help_is_plain_text_with_every_argument_explained(module):
    res = subprocess.run(
        [sys.executable, "-m", module, "--help"], cwd=ROOT, capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr
    assert "`" not in res.stdout  # no reStructuredText literals
    options = res.stdout.split("options:")[1]
    entries = [line for line in options.splitlines() if line.startswith("  -")]
    for entry in entries:  # an argument's help on its line or on the next
        parts = re.split(r"\s{2,}", entry.strip())
        nxt = options.split(entry, 1)[1].splitlines()[1:2]
        explained = parts[1] if len(parts) > 1 else (nxt[0].strip() if nxt else "")
        assert explained and not explained.startswith("-"), entry
    assert "None" not in res.stdout


def test_campaign_worst_runs_and_reproduction_lines(tmp_path):
    """Where small is bad (obstacle distance, tension) the worst runs are the smallest;
    statuses read as words; a worst run's printed command, pasted, reproduces its metric."""
    runs = {
        i: {
            "index": i,
            "seed": [1, i],
            "values": {"load.mass_kg": 0.1 + i / 100},
            "status": "completed" if i else "tilt_exceeded",
            "metrics": {"min_obstacle_distance_m": d, "tension_z_min_n": d, "load_rms_m": d},
        }
        for i, d in enumerate([0.7, 0.5, 0.9])
    }
    camp = Campaign("t", "t.toml", str(PAPER), 3, 1, 6.0, 20, {})
    s = summarize(camp, runs, 3, 1.0, 1)
    assert not METRICS["min_obstacle_distance_m"] and not METRICS["tension_z_min_n"]
    assert [w["value"] for w in s["worst"]["min_obstacle_distance_m"]] == [0.5, 0.7, 0.9]
    assert [w["value"] for w in s["worst"]["load_rms_m"]] == [0.9, 0.7, 0.5]
    assert status_line(s["statuses"]) == "2 completed, 1 tilt exceeded"
    # a real campaign of two 6 s runs, then its worst run again from the printed line
    camp = Campaign("t", "t.toml", str(PAPER), 2, 7, 6.0, 20, {
        "load.mass_kg": {"dist": "uniform", "low": 0.08, "high": 0.12},
        "load.cable_length_m": {"dist": "uniform", "low": 0.45, "high": 0.55},
    })  # fmt: skip
    summary = run_campaign(camp, tmp_path / "c", workers=1, progress=False)
    worst = summary["worst"]["load_rms_m"][0]
    cmd = shlex.split(worst["reproduce"])
    assert "--duration" in cmd and "simulation.record_every=20" in cmd
    res = simulate(*cmd[3:], "--out", str(tmp_path / "again"))
    assert res.returncode == 0, res.stderr
    m = json.loads((tmp_path / "again" / "metrics.json").read_text())
    assert m["load_position_error"]["after_settle"]["rms_m"] == worst["value"]


def test_the_robustness_campaign_checks_a_criterion_that_fits_its_window(tmp_path):
    """robustness.toml flies 10 s with the mass step inside 5-10 s: its [criterion] drops
    the 5-60 s RMS bound and keeps the step's (peak, recovery). Its printed line says whose
    bounds, which checks failed and which could not be told; a worst run's command (with
    criterion.load_rms_max_m=inf) reproduces it; a bad criterion key exits 2."""
    camp_file = ROOT / "scenarios" / "campaigns" / "robustness.toml"
    res = subprocess.run([sys.executable, "-m", "runtime.campaign", str(camp_file), "--runs",
                          "6", "--workers", "1", "--quiet", "--no-plots", "--out",
                          str(tmp_path / "c")], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr
    line = next(x for x in res.stdout.splitlines() if "criterion (" in x)
    assert line.strip().startswith(
        "criterion (the scenario's, with the campaign's load_rms_max_m = inf): 6 passed, 0 failed"
    ), line
    summary = json.loads((tmp_path / "c" / "summary.json").read_text())
    runs = [json.loads(x) for x in (tmp_path / "c" / "runs.jsonl").read_text().splitlines()]
    # the scenario's RMS bound would have failed most of them: the window is the transient
    assert sum(r["metrics"]["load_rms_m"] > 0.01 for r in runs) >= 3
    assert all(r["criterion_checks"]["load_error_max_m"] for r in runs)
    worst = summary["worst"]["load_rms_m"][0]
    cmd = shlex.split(worst["reproduce"])
    assert "criterion.load_rms_max_m=inf" in cmd
    again = simulate(*cmd[3:], "--out", str(tmp_path / "again"))
    assert again.returncode == 0, again.stderr  # passes its criterion, as in the campaign
    bad = tmp_path / "bad.toml"
    bad.write_text(camp_file.read_text().replace('scenario = "../paper.toml"',
                   f'scenario = "{ROOT / "scenarios" / "paper.toml"}"').replace(
                   "load_rms_max_m = inf", "load_rms_m = 0.02"))  # fmt: skip
    res = subprocess.run([sys.executable, "-m", "runtime.campaign", str(bad)], cwd=ROOT,
                         capture_output=True, text=True)  # fmt: skip
    assert res.returncode == 2
    assert res.stderr.startswith(f"error: {bad}: criterion.load_rms_m: unknown key")


def test_a_campaign_covers_the_obstacle_pass():
    """scenarios/campaigns/obstacle_pass.toml runs past the obstacle (UAV2's subtask is
    active from 13.3 s to 26.3 s in the paper run) and the mass step at 40 s."""
    from runtime.studies.campaign import load_campaign

    camp = load_campaign(ROOT / "scenarios" / "campaigns" / "obstacle_pass.toml")
    assert camp.duration_s >= 41 and "obstacle.position_m" in camp.parameters


def test_make_takes_gcc_unless_cc_is_given():
    """make's built-in CC is cc; the Makefile takes gcc, and honours CC=."""

    def compile_line(*extra):
        res = subprocess.run(
            ["make", "-n", "-B", "generated/build/acm_meta.o", *extra],
            cwd=ROOT, capture_output=True, text=True, check=True,
        )  # fmt: skip
        return next(line for line in res.stdout.splitlines() if " -c generated/acm_meta.c" in line)

    assert compile_line().startswith("gcc ")
    assert compile_line("CC=clang").startswith("clang ")


def test_result_npz_matches_the_manifest_and_the_csv(tmp_path):
    """Each recorded array of result.npz has the manifest's shape (time first, then the
    agent); --csv writes every number once, the state too, named by signal, agent and entry
    (the estimates and the state by the manifest's names), with units in timeseries.json."""
    out = tmp_path / "r"
    res = simulate("--duration", "1", "--csv", "--out", str(out), "--scenario",
                   "scenarios/paper_swing.toml")  # fmt: skip
    assert res.returncode == 0, res.stderr
    manifest = json.loads((ROOT / "generated" / "manifest.json").read_text())
    with np.load(out / "result.npz") as z:
        arrays = {k: z[k] for k in z.files}
    t = arrays["t"].size
    layout = manifest["records"]["swing"]
    for e in layout:
        assert list(arrays[e["name"]].shape) == [t, *e["shape"][1:]], e["name"]
    import csv

    with open(out / "timeseries.csv") as f:
        rows = list(csv.reader(f))
    header, values = rows[0], np.array(rows[1:], float)
    n_x = arrays["state"].shape[1]
    assert values.shape == (t, 1 + sum(int(np.prod(e["shape"][1:])) for e in layout) + n_x)
    col = header.index("uav_pos[UAV2][1]")
    assert np.array_equal(values[:, col], arrays["uav_pos"][:, 1, 1])
    assert np.array_equal(values[:, header.index("swing[2]")], arrays["swing"][:, 2])
    # the estimates and the state by name, from the manifest; every column's unit beside it
    names = manifest["state"]["estimate_names"]
    k = names.index("Theta_psi_hat")
    col = header.index("estimates[UAV2][Theta_psi_hat]")
    assert np.array_equal(values[:, col], arrays["estimates"][:, 1, k])
    n_agent = len(manifest["state"]["agent"])
    eta1 = manifest["state"]["agent"].index("eta1")
    col = header.index("state[UAV2][eta1]")
    assert np.array_equal(values[:, col], arrays["state"][:, n_agent + eta1])
    col = header.index("state[payload][qw]")
    assert np.array_equal(values[:, col], arrays["state"][:, 2 * n_agent + 6])
    side = json.loads((out / "timeseries.json").read_text())["columns"]
    assert [c["name"] for c in side] == header
    unit = {c["name"]: c["unit"] for c in side}
    assert unit["t"] == "s" and unit["uav_pos[UAV2][1]"] == "m"
    assert unit["estimates[UAV1][Ix_hat]"] == "kg m^2" and unit["estimates[UAV1][m_hat]"] == "kg"
    assert unit["state[UAV1][eta2_dot]"] == "rad/s" and unit["state[payload][vz]"] == "m/s"
    assert all(c["unit"] and c["meaning"] for c in side)


def test_the_results_reference_is_current_and_its_example_runs():
    """docs/results.md's table is the manifest's (python -m runtime.export --write-doc), and
    its Python example runs as written."""
    from runtime.io.export import TABLE_END, TABLE_START, results_table

    doc = (ROOT / "docs" / "results.md").read_text()
    manifest = json.loads((ROOT / "generated" / "manifest.json").read_text())
    table = doc.split(TABLE_START, 1)[1].split(TABLE_END, 1)[0].strip()
    assert table == results_table(manifest)
    example = doc.split("```python", 1)[1].split("```", 1)[0]
    scope: dict = {}
    exec(compile(example, "docs/results.md", "exec"), scope)  # noqa: S102
    assert scope["error"].shape[1] == 3 and scope["run"].metrics["status"] == "completed"


def test_unusual_values_are_warned_about_before_the_run(tmp_path):
    """A 12 m bar is flown, with a warning naming the key before the run starts; a
    trajectory 30 times faster needs more tilt than the tilt monitor allows: warned too."""
    res = simulate("--duration", "1.5", "--set", "trajectory.pace=30", "--out",
                   str(tmp_path / "w"), merged=True)  # fmt: skip
    lines = res.stdout.splitlines()
    warn = [i for i, line in enumerate(lines) if "needs a tilt of" in line]
    assert warn and warn[0] < next(i for i, s in enumerate(lines) if s.startswith("running "))
    assert "trajectory.times_s: at t = " in lines[warn[0]]
    sc = load_scenario(PAPER, ["load.length_m=12.0"])
    assert sc.warnings == ["load.length_m: a 12 m bar is unusually long (above 10 m)"]
    assert load_scenario(PAPER).warnings == []


def test_thrust_the_references_need_brackets_the_paper_runs_thrust():
    """The plausibility bound (own, arm and half the load's mass along the end-effector
    reference's acceleration) against the paper run's measured thrust 12.16-13.05 N: the
    bound's largest value, 12.76 N, lies inside that range."""
    from runtime.scenario import plausibility

    sc = load_scenario(PAPER)
    t, acc = plausibility.end_effector_accelerations(sc)
    g = np.array([0.0, 0.0, sc.world.gravity_m_s2])
    share = 0.5 * np.where(t < 40.0, 0.1, 0.2)
    need = (0.9 + 0.3 + share)[:, None] * np.linalg.norm(acc + g, axis=2)
    assert 12.16 <= need.max() <= 13.05
    assert np.isclose(need[0, 0], (0.9 + 0.3 + 0.05) * 9.81)  # at rest: the weight


def test_end_effector_accelerations_are_kept_by_what_they_read():
    """Kept once per path, horizon and bar (a campaign's runs share them): a longer bar or
    a shorter horizon gets its own, equal to a fresh computation, and none can be written."""
    from runtime.scenario import plausibility

    first = plausibility.end_effector_accelerations(load_scenario(PAPER))
    for change in (["load.length_m=1.4"], ["simulation.duration_s=20"], []):
        sc = load_scenario(PAPER, change)
        t, acc = plausibility.end_effector_accelerations(sc)
        t_new, acc_new = plausibility._end_effector_accelerations(sc)
        assert np.array_equal(t, t_new) and np.array_equal(acc, acc_new), change
        assert (acc is first[1]) == (not change), change
        with pytest.raises(ValueError, match="read-only"):
            acc[0, 0, 0] = 1.0


def test_make_mcu_says_what_it_installs_and_asks_first(tmp_path):
    """Without the cross compiler and without INSTALL=yes, make mcu names the packages it
    needs and stops (exit 2) instead of installing them."""
    make = shutil.which("make")
    res = subprocess.run([make, "-s", "mcu-toolchain"], cwd=ROOT, capture_output=True,
                         text=True, stdin=subprocess.DEVNULL,
                         env={"PATH": str(tmp_path), "HOME": str(tmp_path)})  # fmt: skip
    assert res.returncode == 2
    assert "gcc-arm-none-eabi libnewlib-arm-none-eabi" in res.stdout
    assert "installing" not in res.stdout
    assert "run make mcu INSTALL=yes" in res.stderr


def test_make_run_builds_only_the_main_library_and_says_how_long():
    """make run generates and compiles the main library alone (make codegen adds the team
    libraries) and, before a first build, prints the time a fresh clone takes."""
    make = shutil.which("make")
    run = subprocess.run([make, "-n", "run"], cwd=ROOT, capture_output=True, text=True)
    full = subprocess.run([make, "-n", "codegen"], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0 and full.returncode == 0, run.stderr + full.stderr
    assert "runtime.simulate --replay" in run.stdout and "-m codegen --if-stale" in run.stdout
    assert "--agents" not in run.stdout and "generated/team/" not in run.stdout
    assert "--agents" in full.stdout  # the team libraries: make codegen
    seconds = re.search(r"make run: about (\d+) s on a fresh clone", run.stdout)
    assert seconds and 60 <= int(seconds.group(1)) <= 300
    assert "no team or batch library" in run.stdout  # what it builds
