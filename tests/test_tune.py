"""Tuning by the gradient of whole runs (python -m runtime.tune): the tuning file, the
variables, the objective's gradient through the scenario's reading, a short tuning by each
optimiser, its results and its resume, and the shipped tuning files' fairness."""

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from runtime.scenario import effective_value, flatten_keys, load_scenario, read_scenario_data
from runtime.studies.tuning import load_tuning, main
from runtime.studies.tuning.objective import scenario_objective

ROOT = Path(__file__).resolve().parent.parent
TUNINGS = sorted((ROOT / "scenarios" / "tuning").glob("*.toml"))


def _short_tuning(tmp_path: Path, optimizer: str = "lbfgsb", extra: str = "") -> Path:
    """A tuning over 3 s of the load-aware configuration on the swinging plant (1x and 2x),
    a tied, a per-element, a linear, a load-aware key and one of the start state (the
    inertia estimates'), every penalty."""
    (tmp_path / "short.toml").write_text(
        f'base = "{ROOT / "scenarios" / "load_aware" / "best.toml"}"\nname = "short"\n'
        "[simulation]\nduration_s = 3.0\nsettle_time_s = 1.0\nrecord_every = 1\n"
    )
    path = tmp_path / "tuning.toml"
    path.write_text(
        f'name = "short"\noptimizer = "{optimizer}"\niterations = 3\n'
        '[[scenarios]]\nfile = "short.toml"\nweight = 2.0\n'
        '[[scenarios]]\nfile = "short.toml"\nweight = 1.0\nset = { "trajectory.pace" = 2.0 }\n'
        '[[held_out]]\nfile = "short.toml"\nset = { "simulation.controller" = "zoh", "simulation.record_every" = 5 }\n'
        '[fixed]\n"agents.common.controller.gamma_m" = 0.2\n'
        # the dead zones off: their ramps make the run's cost rough at 1e-6 (measured)
        '"agents.common.controller.dead_zone_position_m_s" = 0.0\n'
        '"agents.common.controller.dead_zone_attitude_rad_s" = 0.0\n'
        '"agents.common.controller.dead_zone_arm_rad_s" = 0.0\n'
        "[parameters]\n"
        '"agents.common.controller.c1" = { low = 0.5, high = 8.0, tie = true }\n'
        '"agents.common.controller.c2" = { low = 0.5, high = 8.0 }\n'
        '"agents.common.controller.filter_omega_rad_s" = { low = 10.0, high = 30.0, scale = "linear" }\n'
        '"load_aware.feedback_velocity_per_s" = { low = 0.0, high = 2.0, scale = "linear" }\n'
        '"agents.common.initial.inertia_hat_kg_m2" = { low = [0.1, 0.05, 0.002], '
        "high = [0.3, 0.15, 0.01] }\n"
        "[objective]\nload_rms_m = 1.0\nswing_residual_rms_m = 1.0\neffort_rms_n_m = 0.001\n"
        "[penalties]\ntilt_max_rad = { limit = 0.0005, weight = 1.0 }\n"
        "tension_min_n = { limit = 0.1, weight = 1.0 }\n"
        "clearance_min_m = { limit = 0.6, weight = 1.0 }\n" + extra
    )
    return path


def test_the_variables_read_back_the_values_within_their_bounds(tmp_path):
    tuning = load_tuning(_short_tuning(tmp_path))
    assert tuning.n_vars == 1 + 3 + 1 + 1 + 3  # c1 tied, c2 and the estimates per axis
    u = tuning.start()
    values = tuning.decode(u)
    assert values["agents.common.controller.c1"] == pytest.approx([3.808988563341081] * 3)
    assert np.array_equal(tuning.encode(values), u)
    lo, hi = tuning.bounds()
    assert np.all(lo <= u) and np.all(u <= hi)
    # log scale: a variable is the value's logarithm; linear: the value over the range
    assert u[0] == pytest.approx(np.log(3.808988563341081))
    moved = tuning.decode(u + 0.1)
    assert moved["agents.common.controller.c1"][0] == pytest.approx(3.808988563341081 * np.exp(0.1))
    assert moved["agents.common.controller.filter_omega_rad_s"] == pytest.approx(30.0 + 0.1 * 20)
    assert "agents.common.controller.gamma_m" in tuning.fixed


def test_the_objective_s_gradient_agrees_with_central_differences_in_the_variables(tmp_path):
    """Relative 1e-6 for every variable, through the scenario's reading (the chain from
    keys to vectors and start state) and the RMS figures' roots, the tilt penalty active:
    Richardson-extrapolated central differences of the objective at steps 2e-4, 1e-4."""
    tuning = load_tuning(_short_tuning(tmp_path))
    u = tuning.start() * 0.97  # off the search's point, inside the bounds
    got = scenario_objective(tuning, 1, list(u))
    fig = got["figures"]
    assert all(fig[k] > 0 for k in ("load_rms_m", "swing_residual_rms_m", "effort_rms_n_m"))
    assert fig["tilt_max_rad"] > 0 and fig["tension_min_n"] == fig["clearance_min_m"] == 0
    grad = np.asarray(got["gradient"])

    def value(v) -> float:
        return scenario_objective(tuning, 1, list(v), gradient=False)["value"]

    def central(j, h):
        e = np.zeros(u.size)
        e[j] = h
        return (value(u + e) - value(u - e)) / (2 * h)

    for j in range(u.size):
        want = (4 * central(j, 1e-4) - central(j, 2e-4)) / 3
        assert abs(grad[j] - want) <= 1e-6 * abs(want), (j, grad[j], want)


def test_a_variable_on_its_bound_is_differenced_inside_its_range(tmp_path):
    """The swing feedback's velocity gain on its lower bound (0: below it the key does not
    read): the reading's difference is one-sided there, and the gradient agrees with
    one-sided Richardson differences of the objective at steps 1e-4, 2e-4 (1e-6)."""
    tuning = load_tuning(_short_tuning(tmp_path))
    low, _ = tuning.bounds()
    j = [t.key for t in tuning.tuned].index("load_aware.feedback_velocity_per_s")
    j = sum(t.n_vars for t in tuning.tuned[:j])
    u = tuning.start() * 0.97
    u[j] = low[j]
    assert low[j] == 0.0
    grad = np.asarray(scenario_objective(tuning, 1, list(u))["gradient"])

    def value(v) -> float:
        return scenario_objective(tuning, 1, list(v), gradient=False)["value"]

    e = np.zeros(u.size)
    e[j] = 1.0
    at = value(u)
    forward = {h: (value(u + h * e) - at) / h for h in (1e-4, 2e-4)}
    want = 2 * forward[1e-4] - forward[2e-4]
    assert abs(grad[j] - want) <= 1e-6 * abs(want), (grad[j], want)


def test_forward_sensitivities_give_the_reverse_sweep_s_gradient(tmp_path):
    """The objective's gradient by forward sensitivities (nine variables: three passes of four
    directions) and by the reverse sweep at the same point, the sampled
    held-out scenario as a tuned one too: relative 1e-9 of the largest entry (measured:
    3e-15), the same value to 1e-13. ``auto`` picks by the variables' count
    and the measured costs."""
    from runtime.core.adjoint import prefer_tangent
    from runtime.studies.tuning.objective import by_tangent

    path = _short_tuning(tmp_path)
    text = path.read_text().replace("[[held_out]]", "[[scenarios]]\nweight = 1.0")
    modes = {}
    for mode in ("forward", "reverse", "auto"):
        path.write_text(f'sensitivities = "{mode}"\n' + text)
        modes[mode] = load_tuning(path)
    assert by_tangent(modes["forward"]) and not by_tangent(modes["reverse"])
    assert by_tangent(modes["auto"]) == prefer_tangent(modes["auto"].n_vars)
    u = modes["forward"].start() * 0.97
    for index in (1, 2):  # the 2x run, and the sampled one with its hold
        fwd = scenario_objective(modes["forward"], index, list(u))
        rev = scenario_objective(modes["reverse"], index, list(u))
        assert fwd["value"] == pytest.approx(rev["value"], rel=1e-13)
        g_fwd, g_rev = np.asarray(fwd["gradient"]), np.asarray(rev["gradient"])
        # three variables do not move these 3 s (measured: exactly 0 in both modes): c2 and
        # the inertia estimate along y, and the swing feedback's velocity gain
        assert np.count_nonzero(g_rev) == u.size - 3 and np.array_equal(g_fwd == 0, g_rev == 0)
        assert np.max(np.abs(g_fwd - g_rev)) <= 1e-9 * np.max(np.abs(g_rev)), (g_fwd, g_rev)


def _draws_tuning(tmp_path: Path, draws: str | None = None) -> Path:
    """A tuning of two variables over campaign draws only: a campaign of five runs of 2 s
    of the short scenario (the bar's mass and agent 1's wind drawn); its first two runs
    by their mean (weight 1), its first four by the mean of the worst half (weight 2)."""
    _short_tuning(tmp_path)
    (tmp_path / "draws.toml").write_text(
        'name = "draws"\nscenario = "short.toml"\nruns = 5\nseed = 7\nduration_s = 2.0\n'
        "[parameters]\n"
        '"load.mass_kg" = { dist = "uniform", low = 0.08, high = 0.12 }\n'
        '"agents.1.wind.constant_n" = { dist = "normal", mean = 0.0, std = 0.2 }\n'
    )
    if draws is None:
        draws = (
            '[[draws]]\ncampaign = "draws.toml"\nruns = 2\n'
            '[[draws]]\ncampaign = "draws.toml"\nruns = 4\nweight = 2.0\n'
            'measure = "worst"\nfraction = 0.5\n'
        )
    path = tmp_path / "draws_tuning.toml"
    path.write_text(
        'name = "draws"\niterations = 2\n' + draws + "[fixed]\n"
        '"agents.common.controller.dead_zone_position_m_s" = 0.0\n'
        '"agents.common.controller.dead_zone_attitude_rad_s" = 0.0\n'
        '"agents.common.controller.dead_zone_arm_rad_s" = 0.0\n'
        "[parameters]\n"
        '"agents.common.controller.c1" = { low = 0.5, high = 8.0, tie = true }\n'
        '"load_aware.feedback_velocity_per_s" = { low = 0.0, high = 2.0, scale = "linear" }\n'
        "[objective]\nload_rms_m = 1.0\nswing_residual_rms_m = 1.0\n"
    )
    return path


def test_campaign_draws_fly_the_campaign_s_runs_and_count_by_their_measure(tmp_path):
    """Each draw is the campaign's run of the same index (its values, its duration); the
    mean counts each with weight / runs, the tail the mean of the worst half (1e-12 against
    the scenarios' own objectives); the objective's gradient, the tail's included, agrees
    with Richardson-extrapolated central differences (steps 2e-4, 1e-4) to 1e-6."""
    from runtime.studies.campaign.file import draw, load_campaign
    from runtime.studies.tuning.draws import Tail
    from runtime.studies.tuning.run import Objective

    tuning = load_tuning(_draws_tuning(tmp_path))
    campaign = load_campaign(tmp_path / "draws.toml")
    base = read_scenario_data(tmp_path / "short.toml")
    assert len(tuning.scenarios) == 6
    for i, (file, weight, own) in enumerate(tuning.scenarios):
        run = i if i < 2 else i - 2
        assert file == str((tmp_path / "short.toml").resolve())
        assert own == {"simulation.duration_s": 2.0, **draw(campaign, base, run)}
        assert weight == (0.5 if i < 2 else 0.0)
    assert tuning.tails == (Tail((2, 3, 4, 5), 2.0, 2),)
    masses = {tuple(own["load.mass_kg"]) if isinstance(own["load.mass_kg"], list)
              else own["load.mass_kg"] for _, _, own in tuning.scenarios[2:]}  # fmt: skip
    assert len(masses) == 4  # four different draws
    u = tuning.start() * 0.97
    objective = Objective(tuning, tmp_path / "log.jsonl")
    rec = objective.evaluate(u)
    per = [scenario_objective(tuning, i, list(u))["value"] for i in range(6)]
    worst = sorted(per[2:], reverse=True)[:2]
    assert rec["value"] == pytest.approx(0.5 * (per[0] + per[1]) + 2 * np.mean(worst), rel=1e-12)
    assert sorted(per[2:])[0] < worst[-1]  # the tail leaves out the better draws

    def central(j, h):
        e = np.zeros(u.size)
        e[j] = h
        return (objective(u + e)[0] - objective(u - e)[0]) / (2 * h)

    for j in range(u.size):
        want = (4 * central(j, 1e-4) - central(j, 2e-4)) / 3
        assert abs(rec["gradient"][j] - want) <= 1e-6 * abs(want), (j, rec["gradient"][j], want)


BAD_DRAWS = [
    ('campaign = "gone.toml"', "draws[0].campaign", "no such campaign file"),
    ('campaign = "draws.toml"\nruns = 6', "draws[0].runs", "1..5"),
    ('campaign = "draws.toml"\nmeasure = "median"', "draws[0].measure", "mean, worst"),
    ('campaign = "draws.toml"\nfraction = 0.5', "draws[0].fraction", "worst"),
    ('campaign = "draws.toml"\nseed = 1', "draws[0].seed", "unknown key"),
]


@pytest.mark.parametrize("case", range(len(BAD_DRAWS)))
def test_a_bad_draws_entry_is_one_line_naming_the_file_and_key(tmp_path, capsys, case):
    line, key, words = BAD_DRAWS[case]
    path = _draws_tuning(tmp_path, f"[[draws]]\n{line}\n")
    code, _, err = _run([str(path), "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and str(path) in err and key in err, err
    assert words in err, err
    assert not (tmp_path / "out").exists()


def _run(args: list[str], capsys) -> tuple[int, str, str]:
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("optimizer", ["lbfgsb", "ipopt"])
def test_a_short_tuning_lowers_its_objective_and_writes_its_results(tmp_path, capsys, optimizer):
    path = _short_tuning(tmp_path, optimizer)
    out = tmp_path / "out"
    code, stdout, err = _run([str(path), "--out", str(out), "--quiet", "--workers", "1"], capsys)
    assert code == 0, err
    report = json.loads((out / "report.json").read_text())
    assert report["objective_tuned"] < report["objective_start"]
    history = [h["value"] for h in report["history"]]
    assert 1 <= len(history) <= 3 and history[-1] <= history[0]
    assert [r["group"] for r in report["after"]] == ["tuned", "tuned", "held out"]
    # the objective's figures are the flown metrics (every step recorded, after the settle
    # time): the load and swing RMS of the tuned point, flown by the main library
    tuned_point = json.loads((out / "evaluations.jsonl").read_text().splitlines()[-1])
    for fig, flown in zip(tuned_point["scenarios"], report["after"][:2], strict=True):
        for key in ("load_rms_m", "swing_residual_rms_m"):
            assert fig["figures"][key] == pytest.approx(flown["metrics"][key], rel=1e-9), key
    assert all(r["status"] == "completed" for r in report["after"])
    for name in ("evaluations.jsonl", "report.md", "report.png", "tuned.toml"):
        assert (out / name).stat().st_size > 0
    # tuned.toml, laid over the scenario, flies the tuned values
    tuned = flatten_keys(tomllib.loads((out / "tuned.toml").read_text()))
    assert tuned["agents.common.controller.gamma_m"] == 0.2  # the fixed values with them
    (tmp_path / "flown.toml").write_text(
        f'base = ["short.toml", "{out / "tuned.toml"}"]\nname = "flown"\n'
    )
    sc = load_scenario(tmp_path / "flown.toml")
    c2 = report["values_tuned"]["agents.common.controller.c2"]
    assert list(sc.agents[0].controller.c2) == c2 and c2 != [3.52137333467129] * 3
    # a second run into the same folder must be asked to resume; resumed, it replays
    code, _, err = _run([str(path), "--out", str(out), "--quiet"], capsys)
    assert code == 2 and "--resume" in err
    code, _, err = _run([str(path), "--out", str(out), "--quiet", "--resume", "--workers", "1"],
                        capsys)  # fmt: skip
    assert code == 0, err
    again = json.loads((out / "report.json").read_text())
    assert again["replayed"] == again["evaluations"]  # every point read from the log
    assert again["values_tuned"] == report["values_tuned"]


BAD = [
    ('optimizer = "newton"\n', "optimizer", "lbfgsb"),
    ("iterations = 0\n", "iterations", None),
    ("colour = 1\n", "colour", "unknown key"),
    ('sensitivities = "adjoint"\n', "sensitivities", "auto, reverse, forward"),
]
BAD_PARAMETERS = [
    ('"agents.common.controller.c1" = { low = 0.5 }', "parameters.agents.common.controller.c1",
     "low and high"),
    ('"agents.common.controller.c1" = { low = 4.0, high = 8.0 }',
     "parameters.agents.common.controller.c1", "outside"),
    ('"agents.common.controller.c1" = { low = 0.0, high = 8.0 }',
     "parameters.agents.common.controller.c1.low", "> 0"),
    ('"agents.common.controller.joint_reaction" = { low = 0.0, high = 1.0, scale = "linear" }',
     "parameters.agents.common.controller.joint_reaction", "numbers"),
    ('"agents.common.controller.c9" = { low = 0.5, high = 8.0 }',
     "parameters.agents.common.controller.c9", "not a key"),
    ('"agents.common.controller.c1" = { low = 0.5, high = 8.0, scale = "cubic" }',
     "parameters.agents.common.controller.c1.scale", "log"),
]  # fmt: skip


def _replace_parameters(text: str, line: str) -> str:
    head, rest = text.split("[parameters]\n")
    return head + "[parameters]\n" + line + "\n[objective]" + rest.split("[objective]", 1)[1]


@pytest.mark.parametrize("case", range(len(BAD) + len(BAD_PARAMETERS) + 3))
def test_a_bad_tuning_file_is_one_line_naming_the_file_and_key_and_exit_2(tmp_path, capsys, case):
    path = _short_tuning(tmp_path)
    text = path.read_text()
    if case < len(BAD):
        line, key, words = BAD[case]
        text = line + text if not line.startswith(("optimizer", "iterations")) else text.replace(
            text.split("\n")[1 if line.startswith("optimizer") else 2], line.strip())  # fmt: skip
    elif case < len(BAD) + len(BAD_PARAMETERS):
        line, key, words = BAD_PARAMETERS[case - len(BAD)]
        text = _replace_parameters(text, line)
    elif case == len(BAD) + len(BAD_PARAMETERS):
        text, key, words = (
            text.replace("load_rms_m = 1.0", "load_peak_m = 1.0"),
            "objective.load_peak_m",
            "load_rms_m",
        )
    elif case == len(BAD) + len(BAD_PARAMETERS) + 1:
        text, key, words = (
            text.replace("{ limit = 0.0005, weight = 1.0 }", "{ limit = 0.02 }"),
            "penalties.tilt_max_rad",
            "limit and weight",
        )
    else:
        text, key, words = (
            text.replace('file = "short.toml"\nweight = 2.0', 'file = "gone.toml"'),
            "scenarios[0].file",
            "no such",
        )
    path.write_text(text)
    code, _, err = _run([str(path), "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and str(path) in err and key in err, err
    if words:
        assert words in err, err
    assert not (tmp_path / "out").exists()  # nothing written


def test_a_missing_tuning_file_is_exit_2(tmp_path, capsys):
    code, _, err = _run([str(tmp_path / "none.toml")], capsys)
    assert code == 2 and "no such tuning file" in err


@pytest.mark.parametrize("path", TUNINGS, ids=lambda p: p.stem)
def test_shipped_tunings_share_their_scenarios_budget_objective_and_ranges(path):
    """Every controller is tuned on the same scenarios (the paper's path on the swinging
    plant at 1x, 2x and 3x, and at 1x sampled at 200 Hz with noise), weights, objective,
    penalties, optimiser and budget, the ranges of the keys they share being the same: the
    comparison's fairness."""
    ref, t = load_tuning(TUNINGS[0]), load_tuning(path)
    same = ("optimizer", "iterations", "objective", "penalties")
    assert [getattr(t, k) for k in same] == [getattr(ref, k) for k in same]
    paces = [own.get("trajectory.pace") or effective_value(read_scenario_data(Path(f)),
             "trajectory.pace") or 1.0 for f, _, own in t.scenarios]  # fmt: skip
    assert paces == [1.0, 2.0, 3.0, 1.0]
    assert [own for _, _, own in t.scenarios] == [own for _, _, own in ref.scenarios]
    assert t.scenarios[-1][2]["simulation.controller"] == "zoh"
    plants = {load_scenario(Path(f)).plant for f, _, _ in t.scenarios}
    assert plants == {"swing"}
    assert [w for _, w, _ in t.scenarios] == [w for _, w, _ in ref.scenarios]
    assert [own for _, _, own in t.held_out] == [own for _, _, own in ref.held_out]
    ranges = {p.key: (p.low, p.high, p.log) for p in ref.tuned}
    for p in t.tuned:
        if p.key in ranges:
            assert (p.low, p.high, p.log) == ranges[p.key], p.key


GAINS = ROOT / "scenarios" / "gains"


def test_gradient_tuned_paper_gains_keep_the_design_model_s_certificate(lib, vectors, rng):
    """The tuned gains are positive (log-scaled keys inside positive bounds), so the
    certificate's conditions hold: on the matched design model with the tuned paper
    controller's parameter vectors, V_dot <= 1e-9 (1 + V) at every step of 5 s and V falls.
    (The load-aware configuration's extensions are outside the paper's certificate: with
    the search's gains V_dot / (1 + V) reaches 118 there, and with the tuned ones it is
    positive too, measured.)"""
    name, kind = "paper_gradient", "design"
    from tests.test_lyapunov import matched_loop

    tuned = load_tuning(ROOT / "scenarios" / "tuning" / f"{name.removesuffix('_gradient')}.toml")
    values = flatten_keys(tomllib.loads((GAINS / f"{name}.toml").read_text()))
    for t in tuned.tuned:
        assert np.all(np.asarray(values[t.key]) > 0) or not t.log, t.key
    overrides = [f"{k}={json.dumps(v)}" for k, v in values.items() if k.startswith("agents.")]
    sc = load_scenario(ROOT / "scenarios" / "matched.toml", overrides)
    ctrl = sc.param_arrays(lib.parameter_fields)["ctrl"]
    loop, x0 = matched_loop(lib, vectors, rng, table=True, kind=kind, ctrl=ctrl)
    res = loop.run(x0, 5.0, record_every=1)
    assert not res.stopped_early
    v, v_dot = res.signals["V"], res.signals["Vdot"]
    assert np.all(v_dot <= 1e-9 * (1 + v))
    assert np.all(v[-1] < v[0])
