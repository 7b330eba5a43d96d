"""Figures, the video and the browser replay fill their space and say what they show.

The commands run as subprocesses, as a user runs them; the pictures are checked by their
pixels (the drawn area), their axes (limits and layout) and, for the replay, in headless
Chromium over the DevTools protocol (what the page shows after a measured wall time)."""

import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from runtime.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def simulate(*args):
    return subprocess.run([sys.executable, "-m", "runtime.simulate", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)  # fmt: skip


def command(*args):
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)  # fmt: skip


@pytest.fixture(scope="module")
def paper60(tmp_path_factory):
    """The whole paper run, without figures."""
    out = tmp_path_factory.mktemp("paper60") / "run"
    res = simulate("--no-plots", "--out", str(out))
    assert res.returncode == 0, res.stderr
    return out


@pytest.fixture(scope="module")
def box4(tmp_path_factory):
    """The four-agent box, 3 s."""
    out = tmp_path_factory.mktemp("box4") / "run"
    res = simulate("scenarios/team/box4.toml", "--no-plots", "--duration", "3", "--out", str(out))
    assert res.returncode in (0, 3), res.stderr
    return out


def drawn_box(image: np.ndarray) -> tuple[float, float]:
    """The share of the width and of the height that holds anything but white."""
    ink = np.argwhere((image < 245).any(axis=2))
    (r0, c0), (r1, c1) = ink.min(0), ink.max(0)
    return (c1 - c0 + 1) / image.shape[1], (r1 - r0 + 1) / image.shape[0]


# ---- the video ----------------------------------------------------------------------------


def test_animation_draws_the_recorded_geometry_and_writes_a_video(tmp_path, lib):
    """python -m runtime.animate: the drawn arm ends at the recorded end-effector (1e-9 m:
    the drawing's rotation and the arm's kinematics agree with the plant's); the MP4 is
    1280 px wide with an even height, drawn edge to edge (margins trimmed), one frame per
    1/20 s, its frames change; --format gif writes a GIF; a folder without a run: exit 2."""
    from runtime.viz.animate import frames

    out = tmp_path / "run"
    assert simulate("--no-plots", "--duration", "3", "--scenario",
                    "scenarios/paper_swing.toml", "--out", str(out)).returncode == 0  # fmt: skip
    f = frames(out, lib, fps=20.0, speed=1.0)
    for i in range(2):
        assert np.abs(f["arms"][i][:, -1] - f["ee"][:, i]).max() <= 1e-9
    res = command("runtime.animate", str(out))
    assert res.returncode == 0, res.stderr
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(out / "animation.mp4"))
    meta = next(reader)
    width, height = meta["size"]
    shots = [np.frombuffer(b, np.uint8).reshape(height, width, 3) for b in reader]
    assert width >= 1280 and height % 2 == 0 and len(shots) == 61
    assert np.abs(shots[0].astype(int) - shots[-1].astype(int)).mean() > 0.1
    w, h = drawn_box(shots[-1])
    assert w >= 0.95 and h >= 0.95, (w, h)
    gif = command("runtime.animate", str(out), "--format", "gif", "--fps", "5")
    assert gif.returncode == 0, gif.stderr
    from PIL import Image

    with Image.open(out / "animation.gif") as im:
        assert im.n_frames == 16
    bad = command("runtime.animate", str(tmp_path / "none"))
    assert bad.returncode == 2 and "no result.npz" in bad.stderr


def test_the_video_names_the_payload_and_fills_both_views(box4, lib):
    """The box team's video: its legend says "box" (not "bar") at a legible size; the top
    and side views share x, are at equal scales (a metre is as long on both axes) and
    hold the whole recorded geometry."""
    import matplotlib.pyplot as plt

    from runtime.viz.animate import LEGEND_PT, frames, video_figure

    f = frames(box4, lib, fps=5.0, speed=1.0)
    fig, artists, _ = video_figure(f)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "box" in labels and "bar" not in labels and "UAV4 and arm" in labels
    assert min(t.get_fontsize() for t in fig.legends[0].get_texts()) >= LEGEND_PT >= 10
    fig.canvas.draw()
    for ax, a, b, *_ in artists:
        pos = ax.get_position()
        x0, x1 = ax.get_xlim()
        y0, y1 = ax.get_ylim()
        w_px, h_px = pos.width * fig.bbox.width, pos.height * fig.bbox.height
        assert (w_px / (x1 - x0)) == pytest.approx(h_px / (y1 - y0), rel=0.02)  # equal scale
        pts = np.concatenate([f["uav_all"].reshape(-1, 3), f["load"], f["ends"].reshape(-1, 3)])
        assert x0 <= pts[:, a].min() and pts[:, a].max() <= x1
        assert y0 <= pts[:, b].min() and pts[:, b].max() <= y1
        assert (x1 - x0) <= np.ptp(pts[:, a]) + 2 * 0.3 + 2 * 1.5  # fitted, not a cube
    plt.close(fig)


# ---- the figures --------------------------------------------------------------------------


def _figures_of(monkeypatch, make, *args):
    """The matplotlib figures a plotting function makes (kept open to inspect)."""
    import runtime.viz.plots as plots

    kept = []
    monkeypatch.setattr(plots.plt, "close", lambda fig=None: kept.append(fig))
    make(*args)
    return kept


def _run_result(folder: Path):
    from runtime.core.engine import RunResult

    with np.load(folder / "result.npz") as z:
        arrays = {k: z[k] for k in z.files}
    res = RunResult.__new__(RunResult)
    res.t, res.signals = arrays["t"], arrays
    return res


def test_fig4_fits_its_box_to_the_paths_at_equal_scales(paper60, monkeypatch, tmp_path):
    """Fig. 4's 3-D box: each axis spans the paths plus a margin (no empty cube), and the
    box's sides are in proportion to the spans (equal scales)."""
    import runtime.viz.plots as plots

    sc = load_scenario(ROOT / "scenarios" / "paper.toml")
    res = _run_result(paper60)
    (fig,) = _figures_of(monkeypatch, plots.fig_paths, sc, res, tmp_path / "f4.png")
    ax = fig.axes[0]
    s = res.signals
    pts = np.concatenate([s["uav_pos"].reshape(-1, 3), s["load_pos"]])
    lims = np.array([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()])
    spans = lims[:, 1] - lims[:, 0]
    assert np.all(lims[:, 0] <= pts.min(0)) and np.all(pts.max(0) <= lims[:, 1])
    assert spans[2] <= np.ptp(pts[:, 2]) + 1.0  # z: 1-2.5 m of paths, not the x span
    aspect = np.array(ax.get_box_aspect())
    np.testing.assert_allclose(aspect / aspect[0], spans / spans[0], rtol=1e-6)


def test_fig9_of_a_team_has_a_row_per_agent(box4, monkeypatch, tmp_path):
    """The box team's Fig. 9: four rows of six panels (one row per agent), not one strip."""
    from PIL import Image

    import runtime.viz.plots as plots

    sc = load_scenario(ROOT / "scenarios" / "team" / "box4.toml", [], 3.0)
    (fig,) = _figures_of(monkeypatch, plots.fig_joints, sc, _run_result(box4), tmp_path / "f9.png")
    with Image.open(tmp_path / "f9.png") as im:
        width, height = im.size
    assert width / height < 2.5, (width, height)
    rows = {round(ax.get_position().y0, 3) for ax in fig.axes}
    assert len(rows) == 4 and len(fig.axes) == 24


def test_campaign_histograms_count_runs_and_draw_the_bounds():
    """Whole runs on the y axes; the criterion's bound drawn on each metric it checks."""
    from matplotlib.ticker import MaxNLocator

    from runtime.studies.campaign import distributions_figure

    rng = np.random.default_rng(3)
    runs = {
        i: {"metrics": {"load_rms_m": float(rng.uniform(0.004, 0.012)),
                        "min_obstacle_distance_m": float(rng.uniform(0.5, 0.8))}}
        for i in range(7)
    }  # fmt: skip
    limits = {"load_rms_max_m": 0.01, "min_obstacle_distance_m": 0.6, "load_error_max_m": 0.06}
    fig = distributions_figure(runs, limits)
    used = [ax for ax in fig.axes if ax.get_xlabel()]
    assert [ax.get_xlabel() for ax in used] == ["load_rms_m", "min_obstacle_distance_m"]
    for ax, bound in zip(used, (0.01, 0.6), strict=True):
        assert isinstance(ax.yaxis.get_major_locator(), MaxNLocator)
        fig.canvas.draw()
        ticks = [t for t in ax.get_yticks() if ax.get_ylim()[0] <= t <= ax.get_ylim()[1]]
        assert all(float(t).is_integer() for t in ticks)
        assert any(np.allclose(line.get_xdata(), bound) for line in ax.get_lines())


# ---- the browser replay -------------------------------------------------------------------


def _chromium(url: str, *extra: str) -> subprocess.CompletedProcess:
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
           "--enable-logging=stderr", "--v=0", "--virtual-time-budget=5000",
           "--window-size=1000,700", "--host-resolver-rules=MAP * ~NOTFOUND",  # offline
           *extra, url]  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_replay_page_fits_the_data_and_has_a_complete_legend(paper60, lib):
    """The page's scene: the box fitted to the data (every drawn point inside, each side at
    most the data's span plus the margins), its aspect the spans' (equal scales); the
    rings of r and R; a legend entry for every trace, end-effectors included."""
    from runtime.viz.animate import frames
    from runtime.viz.replay import page_data

    f = frames(paper60, lib, 2.0, 1.0)
    d = page_data(f, 2.0)
    box = np.array(d["box"])
    spans = box[:, 1] - box[:, 0]
    pts = np.concatenate([f["uav_all"].reshape(-1, 3), f["load"], f["ends"].reshape(-1, 3)])
    assert np.all(box[:, 0] <= pts.min(0)) and np.all(pts.max(0) <= box[:, 1])
    r_big = f["sc"].agents[0].controller.activation_radius_m
    assert np.all(spans <= np.ptp(pts, axis=0) + 2 * 0.3 + 2 * r_big)
    assert spans[2] < 0.5 * spans[0]  # z is not stretched to x's span: no cube
    aspect = np.array([d["aspect"][a] for a in "xyz"])
    np.testing.assert_allclose(aspect, spans / spans.max(), rtol=1e-9)
    names = [t["name"] for t in d["traces"]]
    assert all(names) and not any(t.get("showlegend") is False for t in d["traces"])
    assert {"end-effector 1", "end-effector 2", "UAV1", "arm 2", "cable 1", "bar"} <= set(names)
    assert any(n.startswith("R = ") for n in names) and any(n.startswith("r = ") for n in names)
    assert len(d["frames"]) == len(d["t"]) == 121  # 60 s at 2 frames per second
    assert all(len(fr) == len(d["moving"]) - 1 for fr in d["frames"])  # the trail is separate


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium (.ci/run installs it)")
def test_browser_replay_loads_offline(tmp_path):
    """python -m runtime.replay writes one self-contained HTML file (no network: plotly.js
    inline); in headless Chromium it loads without console errors and stays at its first
    frame until played (playback: the next test)."""
    out = tmp_path / "run"
    assert simulate("--no-plots", "--duration", "4", "--out", str(out)).returncode == 0
    res = command("runtime.replay", str(out))
    assert res.returncode == 0, res.stderr
    page = out / "replay.html"
    html = page.read_text()
    assert re.findall(r"<script[^>]*\ssrc=", html) == []  # everything inline
    still = _chromium(page.as_uri(), "--dump-dom")
    assert still.returncode == 0, still.stderr[-2000:]
    assert "replay ready: 41 frames" in still.stderr  # 4 s at 10 frames per second
    assert "Uncaught" not in still.stderr and "ERROR:CONSOLE" not in still.stderr
    assert 'data-frame="0"' in still.stdout


def _devtools(url: str, expression: str, ready, span_s: float, patience_s: float = 90.0):
    """Open ``url`` in headless Chromium; evaluate ``expression`` (JSON) every half second
    until ``ready(value)`` (at most ``patience_s``), then once more ``span_s`` later.
    Returns ``[(wall time, value, screenshot), ...]`` of those two evaluations (the
    screenshots as base64 PNG)."""
    from websockets.sync.client import connect

    proc = subprocess.Popen(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
         "--window-size=1200,800", "--remote-debugging-port=0",
         "--host-resolver-rules=MAP * ~NOTFOUND", "about:blank"],
        stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    try:
        address = next(m.group(1) for line in proc.stderr
                       if (m := re.search(r"DevTools listening on (ws://\S+)", line)))  # fmt: skip
        with connect(address, max_size=None) as ws:
            ids = iter(range(1, 10**6))

            def call(method, params, session=None):
                n = next(ids)
                ws.send(json.dumps({"id": n, "method": method, "params": params,
                                    **({"sessionId": session} if session else {})}))  # fmt: skip
                while (reply := json.loads(ws.recv())).get("id") != n:
                    pass
                return reply["result"]

            def probe():
                value = call("Runtime.evaluate", {"expression": expression,
                                                  "returnByValue": True}, session)  # fmt: skip
                text = value["result"].get("value")
                shot = call("Page.captureScreenshot", {"format": "png"}, session)["data"]
                return time.monotonic(), (json.loads(text) if text else None), shot

            target = call("Target.createTarget", {"url": url})["targetId"]
            session = call("Target.attachToTarget", {"targetId": target, "flatten": True})
            session = session["sessionId"]
            start = time.monotonic()
            first = probe()
            while first[1] is None or not ready(first[1]):
                assert time.monotonic() - start < patience_s, f"not ready: {first[1]}"
                time.sleep(0.5)
                first = probe()
            time.sleep(span_s)
            return [first, probe()]
    finally:
        proc.kill()
        proc.wait()


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium (.ci/run installs it)")
def test_browser_replay_plays_the_run_at_its_own_pace(paper60):
    """The 60 s paper run's replay, #play, in headless Chromium (software WebGL): measured
    over 12 s of wall time once it plays (a loaded machine takes longer to open the page,
    which is not playback), the simulated time shown advances at 0.9-1.05
    of the wall clock (a 60 s run plays in about 60 s; frames it cannot draw are skipped,
    not slowed), it draws at least a frame a second, the plot's title, the slider and the
    time label show the same frame, and the picture on screen changed."""
    res = command("runtime.replay", str(paper60))
    assert res.returncode == 0, res.stderr
    # the page's own clock, read with the simulated time it shows (the probes' wall times
    # also hold the screenshot, seconds long on a busy machine)
    expression = ("typeof D === 'undefined' ? null : JSON.stringify({data: "
                  "document.body.dataset, slider: slider.value, title: plot.layout.title.text, "
                  "label: label.textContent, t: D.t, now_ms: performance.now()})")  # fmt: skip
    url = (paper60 / "replay.html").as_uri() + "#play"
    (_, first, shot0), (_, last, shot1) = _devtools(
        url, expression, lambda v: "rate" in v["data"], 12.0
    )
    wall = (last["now_ms"] - first["now_ms"]) / 1000.0
    assert wall >= 12.0, wall
    advanced = float(last["data"]["time"]) - float(first["data"]["time"])
    rate = advanced / wall
    drawn = (int(last["data"]["drawn"]) - int(first["data"]["drawn"])) / wall
    print(f"replay: {rate:.3f} s simulated per s, {drawn:.1f} frames drawn per s")
    assert 0.9 <= rate <= 1.05, rate
    assert drawn >= 1.0, drawn  # measured 6.3 a second quiet, 1.5-2.1 with both cores busy
    frame = int(last["data"]["frame"])
    shown = f"t = {last['t'][frame]:.2f} s"
    assert last["slider"] == str(frame) and last["label"] == shown and shown in last["title"]
    import base64
    import io

    from PIL import Image, ImageChops

    pictures = [Image.open(io.BytesIO(base64.b64decode(p))).convert("RGB") for p in (shot0, shot1)]
    assert ImageChops.difference(*pictures).getbbox() is not None  # it moved on screen too


def test_a_run_whose_scenario_changed_is_not_drawn(tmp_path):
    """The video and the replay draw the arms from the run's scenario file: one edited
    after the run is refused (exit 2, one line), not drawn with other dimensions."""
    scenario = tmp_path / "mine.toml"
    scenario.write_text(f'base = "{ROOT / "scenarios" / "paper.toml"}"\nname = "mine"\n')
    out = tmp_path / "run"
    assert (
        simulate(str(scenario), "--no-plots", "--duration", "1", "--out", str(out)).returncode == 0
    )
    scenario.write_text(
        scenario.read_text() + "[agents.common.arm]\nlink_length_m = [0.3, 0.3, 0.2]\n"
    )
    for tool in ("runtime.animate", "runtime.replay"):
        res = command(tool, str(out))
        assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
        assert "changed after the run" in res.stderr and len(res.stderr.strip().splitlines()) == 1
