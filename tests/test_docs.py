"""What the README and docs/ claim with numbers is what the code and the committed results
say: the results table, the counts a reader can check, the links, the index; and the
project speaks for itself (no development history)."""

import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
DOCS = sorted((ROOT / "docs").glob("*.md"))
PAPER_METRICS = json.loads((ROOT / "docs" / "figures" / "paper_metrics.json").read_text())


def row(text: str, label: str) -> list[str]:
    """The cells after ``label`` of the Markdown table row that starts with it."""
    line = next(x for x in text.splitlines() if x.startswith(f"| {label} |"))
    return [c.strip() for c in line.strip("|").split("|")][1:]


def test_the_front_page_fits():
    """About 150 lines: what it is, set up, one figure and the results, the command line,
    the docs index."""
    assert len(README.splitlines()) <= 160
    for heading in ("## Set up", "## Results", "## Command line", "## Documentation"):
        assert heading in README


def test_the_results_table_is_the_committed_paper_runs():
    """Each number of the README's results table, as the committed metrics round it
    (tests/test_simulate.py checks those metrics against a fresh run)."""
    m = PAPER_METRICS
    lp = m["load_position_error"]
    cm = lambda v: f"{100 * v:.2f} cm"  # noqa: E731
    assert row(README, "load position error RMS, t ≥ 5 s")[0] == cm(lp["after_settle"]["rms_m"])
    assert row(README, "peak load error after the mass step at 40 s")[0] == cm(
        lp["after_mass_step"]["max_m"]
    )
    assert row(README, "back within 2 cm after the step")[0] == f"{lp['recovery_time_s']:.2f} s"
    assert row(README, "min UAV–obstacle distance (UAV2)")[0] == (
        f"{m['obstacle']['min_distance_m'][1]:.3f} m"
    )
    lo, hi = m["thrust_range_n"]
    assert row(README, "thrust per UAV")[0] == f"{lo:.2f}–{hi:.2f} N"
    crit = tomllib.loads((ROOT / "scenarios" / "paper.toml").read_text())["criterion"]
    assert (
        row(README, "load position error RMS, t ≥ 5 s")[1]
        == f"≤ {100 * crit['load_rms_max_m']:g} cm"
    )
    assert row(README, "peak load error after the mass step at 40 s")[1] == (
        f"≤ {100 * crit['load_error_max_m']:g} cm"
    )
    assert (
        row(README, "back within 2 cm after the step")[1] == f"≤ {crit['recovery_time_max_s']:g} s"
    )


def test_the_run_without_the_obstacle_task_is_as_the_readme_says(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "runtime.simulate", "--no-plots", "--duration", "30", "--set",
         "agents.common.controller.obstacle_gain=0", "--out", str(tmp_path / "o")],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 3, res.stderr  # it crosses r: the criterion fails
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    closest = f"{min(m['obstacle']['min_distance_m']):.3f} m"
    assert row(README, "same without the obstacle subtask")[0] == closest


def test_counts_come_from_the_code():
    """The mutation counts of docs/testing.md and the campaigns of docs/campaigns.md."""
    from tests.mutate import MUTATIONS

    testing = (ROOT / "docs" / "testing.md").read_text()
    n_sym = sum(m.file.startswith("symbolic/") for m in MUTATIONS)
    n_gen = sum(m.file.startswith("codegen/") for m in MUTATIONS)
    n_run = sum(m.file.startswith("runtime/") for m in MUTATIONS)
    n_team = sum(m.team is not None for m in MUTATIONS)
    assert n_sym + n_gen + n_run == len(MUTATIONS)
    claim = (f"**{len(MUTATIONS)} mutations**: {n_sym} in `symbolic/`, {n_gen} in `codegen/` "
             f"(its wiring and the package\ntemplates), {n_run} in `runtime/`")  # fmt: skip
    assert claim in testing
    assert f"payload kinds); {n_team} are checked against a team library" in testing
    listed = testing.split("| mutation | file | planted bug | result |")[1]
    rows = [x for x in listed.splitlines() if x.startswith("| `")]
    assert sorted(r.split("`")[1] for r in rows) == sorted(m.name for m in MUTATIONS)
    campaigns = sorted(p.name for p in (ROOT / "scenarios" / "campaigns").glob("*.toml"))
    text = (ROOT / "docs" / "campaigns.md").read_text()
    table = [x.split("`")[1] for x in text.splitlines() if x.startswith("| `") and ".toml`" in x]
    assert sorted(table) == campaigns
    words = {2: "Two", 3: "Three", 4: "Four", 5: "Five"}
    assert f"{words[len(campaigns)]} campaigns come with the project" in text


LINK = re.compile(r"\]\(([^)#]+)(?:#[^)]*)?\)")


@pytest.mark.parametrize("page", [ROOT / "README.md", ROOT / "CHANGELOG.md", *DOCS],
                         ids=lambda p: p.name)  # fmt: skip
def test_links_point_at_files_that_exist(page):
    text = page.read_text()
    for target in LINK.findall(text):
        if "://" in target:
            continue
        assert (page.parent / target).exists(), (page.name, target)
    assert "](http" not in text  # the project stands on its own


def test_the_docs_index_lists_every_page():
    listed = set(re.findall(r"\]\(docs/([a-z_]+\.md)\)", README.split("## Documentation")[1]))
    assert listed == {p.name for p in DOCS}


HISTORY = re.compile(
    r"\bsessions?\b|\bissues? ?#?\d|\bthe issue\b|\bissue's\b|\bearlier (?:session|run|version)s?\b"
    r"|\bprevious (?:version|commit|session)\b|\bwhat was (?:done|changed)\b",
    re.IGNORECASE,
)


def _prose_files():
    yield ROOT / "README.md"
    yield from (p for p in DOCS if p.name != "comparison.md")
    yield from sorted((ROOT / "scenarios").rglob("*.toml"))


@pytest.mark.parametrize("path", list(_prose_files()), ids=lambda p: str(p.relative_to(ROOT)))
def test_the_project_speaks_for_itself(path):
    """No development history in the README, the docs or the scenarios' comments."""
    text = path.read_text()
    hits = [m.group(0) for m in HISTORY.finditer(text)]
    assert not hits, hits


def test_license_and_citation():
    """BSD-3-Clause in LICENSE, pyproject.toml and CITATION.cff; the citation names the
    paper by the title the README gives and its three authors."""
    import yaml

    assert (ROOT / "LICENSE").read_text().startswith("BSD 3-Clause License")
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == {"text": "BSD-3-Clause"}
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["license"] == "BSD-3-Clause"
    assert cff["version"] == project["version"]
    paper = cff["references"][0]
    title = re.search(r"paper \*([^*]+)\*", README.replace("\n", " ")).group(1)
    assert paper["title"] == title
    assert [a["family-names"] for a in paper["authors"]] == ["Hung", "Liu", "Lee"]
