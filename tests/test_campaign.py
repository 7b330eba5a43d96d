"""Monte Carlo campaigns: reproducible in serial, on local workers and on Dask; resumable."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from runtime.studies.campaign import Campaign, load_campaign, read_runs, run_campaign

ROOT = Path(__file__).resolve().parent.parent
CAMPAIGN = ROOT / "scenarios" / "campaigns" / "robustness.toml"


def small(runs=6, duration=1.0) -> Campaign:
    c = load_campaign(CAMPAIGN)
    return Campaign(**{**c.__dict__, "runs": runs, "duration_s": duration})


def comparable(runs: dict) -> dict:
    """A run's record without its wall time."""
    return {i: {k: v for k, v in r.items() if k != "wall_time_s"} for i, r in runs.items()}


def test_same_seed_same_metrics_serial_local_and_dask(tmp_path):
    """The same runs in serial, on local workers, on Dask, and in batches of four runs a
    loop (``--batch 4``: a batch of four and a padded one of two) locally and on Dask."""
    import dask
    from distributed import LocalCluster

    camp = small()
    run_campaign(camp, tmp_path / "serial", workers=1, progress=False)
    run_campaign(camp, tmp_path / "again", workers=1, progress=False)
    run_campaign(camp, tmp_path / "local", workers=2, progress=False)
    scratch = tmp_path / "dask-scratch"  # scheduler and workers: not the system's temp folder
    with (
        dask.config.set({"temporary-directory": str(scratch)}),
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            host="127.0.0.1",
            dashboard_address=None,
            processes=True,
            local_directory=scratch,
        ) as cluster,
    ):
        run_campaign(
            camp, tmp_path / "dask", workers=1, scheduler=cluster.scheduler_address, progress=False
        )
        run_campaign(camp, tmp_path / "dask_batch", workers=1,
                     scheduler=cluster.scheduler_address, progress=False, batch=4)  # fmt: skip
    run_campaign(camp, tmp_path / "batch", workers=2, progress=False, batch=4)
    ref = comparable(read_runs(tmp_path / "serial" / "runs.jsonl"))
    assert sorted(ref) == list(range(6))
    assert all(r["status"] == "completed" for r in ref.values())
    for name in ("again", "local", "dask", "batch", "dask_batch"):
        assert comparable(read_runs(tmp_path / name / "runs.jsonl")) == ref, name
    # different runs really draw different values
    assert len({json.dumps(r["values"], sort_keys=True) for r in ref.values()}) == 6


def test_killed_campaign_resumes_to_the_same_runs(tmp_path):
    n = 30
    camp_file = tmp_path / "c.toml"
    text = CAMPAIGN.read_text().replace(
        'scenario = "../paper.toml"', f'scenario = "{ROOT / "scenarios" / "paper.toml"}"'
    )
    text = text.replace("runs = 1000", f"runs = {n}").replace(
        "duration_s = 10.0", "duration_s = 2.0"
    )
    camp_file.write_text(text)
    full = tmp_path / "full"
    run_campaign(load_campaign(camp_file), full, workers=1, progress=False)
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "runtime.campaign",
        str(camp_file),
        "--out",
        str(out),
        "--workers",
        "1",
        "--quiet",
        "--no-plots",
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    runs = out / "runs.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline:
        if runs.exists() and len(runs.read_text().splitlines()) >= 5:
            break
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = read_runs(runs)
    assert 5 <= len(partial) < n
    with open(runs, "a") as f:  # a torn last line, as a kill in the middle of a write leaves
        f.write('{"index": 99, "seed": [1')
    res = subprocess.run(cmd + ["--resume"], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert comparable(read_runs(runs)) == comparable(read_runs(full / "runs.jsonl"))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == n and summary["new_runs"] == n - len(partial)


def test_existing_output_needs_resume(tmp_path):
    camp = small(runs=1)
    run_campaign(camp, tmp_path / "o", workers=1, progress=False)
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "runtime.campaign",
            str(CAMPAIGN),
            "--out",
            str(tmp_path / "o"),
            "--runs",
            "1",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2 and "--resume" in res.stderr and "Traceback" not in res.stderr


@pytest.mark.parametrize(
    "bad, key",
    [
        ("runs = 0", "runs"),
        ("nonsense = 1", "nonsense"),
        (
            '[parameters]\n"load.mass_kg" = { dist = "gamma", low = 1 }',
            "parameters.load.mass_kg.dist",
        ),
        (
            '[parameters]\n"load.mass_kg" = { dist = "uniform", low = 1 }',
            "parameters.load.mass_kg.high",
        ),
        (
            '[parameters]\n"load.masss_kg" = { dist = "uniform", low = 1, high = 2 }',
            "parameters.load.masss_kg",
        ),
    ],
)
def test_bad_campaign_file_is_one_line_exit_2(tmp_path, bad, key):
    base = f'name = "x"\nscenario = "{ROOT / "scenarios" / "paper.toml"}"\nruns = 2\nseed = 1\n'
    if bad.startswith("runs"):
        base = base.replace("runs = 2\n", "")
    f = tmp_path / "bad.toml"
    f.write_text(base + bad + "\n")
    res = subprocess.run(
        [sys.executable, "-m", "runtime.campaign", str(f), "--out", str(tmp_path / "o")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert key in res.stderr and str(f) in res.stderr
    assert not (tmp_path / "o").exists()
