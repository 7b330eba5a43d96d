"""Every command takes every kind of scenario, or refuses it with one line and exit code 2.

Each command runs as a subprocess, as a user runs it, on a short scenario of each plant kind
(the paper's quasi-static plant, the design model, the swinging plant, a team of three) and
of each controller (the paper's, the load-aware one, the geometric baseline). A traceback or
exit code 1 from bad input is the failure these tests look for."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
S = ROOT / "scenarios"

#: name -> (base scenario, a number every scenario of that kind has)
KINDS = {
    "paper": (S / "paper.toml", "load.mass_kg"),
    "design": (S / "matched.toml", "load.mass_kg"),
    "swing": (S / "paper_swing.toml", "load.mass_kg"),
    "team": (S / "team" / "triangle3.toml", "payload.mass_kg"),
    "load_aware": (S / "load_aware" / "best.toml", "load.mass_kg"),
    "geometric": ([S / "paper_swing.toml", S / "gains" / "geometric.toml"], "load.mass_kg"),
}


def short(tmp_path: Path, kind: str, seconds: float = 6.0) -> Path:
    """A scenario of ``kind`` cut to ``seconds`` (criterion restated: bases drop theirs)."""
    base, _ = KINDS[kind]
    bases = ", ".join(f'"{b}"' for b in (base if isinstance(base, list) else [base]))
    path = tmp_path / f"{kind}.toml"
    path.write_text(
        f'base = [{bases}]\nname = "{kind}_short"\n[simulation]\nduration_s = {seconds}\n'
        "[criterion]\nload_error_max_m = 0.5\n"
    )
    return path


def run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )


def accepted_or_refused(res: subprocess.CompletedProcess, ok=(0,)) -> str:
    """``ran`` or ``refused``; fails on a traceback, on an unexplained code, on a refusal of
    more than one line."""
    assert "Traceback" not in res.stderr, res.stderr[-3000:]
    if res.returncode == 2:
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(("error:", "python -m")), res.stderr
        return "refused"
    assert res.returncode in ok, (res.returncode, res.stdout[-2000:], res.stderr[-2000:])
    return "ran"


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """One short run folder per kind (python -m runtime.simulate)."""
    tmp = tmp_path_factory.mktemp("kinds")
    out = {}
    for kind in KINDS:
        folder = tmp / f"run_{kind}"
        res = run("-m", "runtime.simulate", str(short(tmp, kind)), "--no-plots", "--out",
                  str(folder))  # fmt: skip
        assert accepted_or_refused(res, ok=(0, 3)) == "ran", kind
        out[kind] = folder
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_run_folder_commands_take_every_kind(runs, kind, capsys):
    """export, replay and animate read a run of any kind (their command lines, called in
    this process: an exception would fail the test as a traceback would)."""
    from runtime.io import export
    from runtime.viz import animate, replay

    folder = runs[kind]
    assert export.main([str(folder)]) == 0
    assert (folder / "timeseries.csv").stat().st_size > 0
    assert replay.main([str(folder), "--fps", "2"]) == 0
    assert (folder / "replay.html").stat().st_size > 0
    assert animate.main([str(folder), "--format", "gif", "--fps", "1"]) == 0
    assert (folder / "animation.gif").stat().st_size > 0
    assert "error" not in capsys.readouterr().err


@pytest.mark.parametrize("kind", KINDS)
def test_scenario_commands_take_or_refuse_every_kind(kind, tmp_path):
    """margin, campaign, sampling, package and sil: each runs the kind or refuses it in one
    line."""
    path = short(tmp_path, kind)
    key = KINDS[kind][1]
    campaign = tmp_path / "campaign.toml"
    campaign.write_text(
        f'name = "{kind}_campaign"\nscenario = "{path}"\nruns = 2\nseed = 1\nduration_s = 2.0\n'
        f'[parameters]\n"{key}" = {{ dist = "uniform", low = 0.09, high = 0.11 }}\n'
    )
    res = run("-m", "runtime.campaign", str(campaign), "--workers", "1", "--no-plots", "--quiet",
              "--out", str(tmp_path / "campaign"))  # fmt: skip
    assert accepted_or_refused(res) == "ran", kind
    records = (tmp_path / "campaign" / "runs.jsonl").read_text().splitlines()
    assert sorted(json.loads(r)["status"] for r in records) == ["completed"] * 2, records
    margin = run("-m", "runtime.margin", str(path), key, "0.09", "0.11", "--iterations", "0")
    assert accepted_or_refused(margin) == "ran", kind  # every kind has a criterion to bisect
    assert json.loads(margin.stdout)["key"] == key
    outcomes = {
        "sampling": accepted_or_refused(
            run("-m", "runtime.sampling", str(path), "--settle", "1"), ok=(0, 1)
        ),
        "package": accepted_or_refused(
            run("-m", "runtime.package", str(path), "--out", str(tmp_path / "p.c"))
        ),
        "sil": accepted_or_refused(run("-m", "runtime.sil", str(path), "--duration", "1")),
    }
    # what each refuses is what it cannot do: the zero-order-hold loops (sampling, sil)
    # and the packages (the paper's and the load-aware controllers, two agents)
    assert outcomes["sil"] == outcomes["sampling"] == "refused"  # continuous-time scenarios
    packaged = kind in ("paper", "design", "swing", "load_aware")
    assert outcomes["package"] == ("ran" if packaged else "refused"), kind
