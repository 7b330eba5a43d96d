"""python -m runtime.replay RUN_DIR: the run as an interactive 3-D replay in one HTML file.

Writes RUN_DIR/replay.html: a self-contained page (plotly.js inline: no server, no
network) with play and pause buttons and a time slider; the quadrotors with their arms,
the cables, the bar, the load's desired path and trail and the obstacle with its safety
distance r, drawn from the same geometry as python -m runtime.animate. Opening the file
with #play after its name starts the replay at once.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from matplotlib.colors import to_hex

from runtime.animate import frames
from runtime.cli import no_run_in, run_folder_parser
from runtime.library import Library, LibraryError
from runtime.plots import AGENT_COLORS
from runtime.scenario import ScenarioError

#: After the page has drawn: start on #play, and record the frame shown (for tests and
#: for anyone scripting the page) in document.body.dataset.frame.
_SCRIPT = """
var plot = document.getElementsByClassName('plotly-graph-div')[0];
document.body.dataset.frame = '0';
plot.on('plotly_animated', function () {
  var s = plot._fullLayout.sliders[0];
  document.body.dataset.frame = String(s.active);
});
plot.on('plotly_sliderchange', function (e) {
  document.body.dataset.frame = String(e.slider.active);
});
if (window.location.hash === '#play') {
  Plotly.animate(plot, null, {frame: {duration: 40, redraw: true}, fromcurrent: true,
                              transition: {duration: 0}, mode: 'immediate'});
}
console.log('replay ready: ' + plot._transitionData._frames.length + ' frames');
"""


def _line(points: np.ndarray, **style) -> dict:
    return {"type": "scatter3d", "mode": "lines", "x": points[:, 0], "y": points[:, 1],
            "z": points[:, 2], **style}  # fmt: skip


def _moving(f: dict, k: int) -> list[dict]:
    """The traces that move, at frame ``k`` (the same order in every frame)."""
    out = [_line(f["load"][: k + 1], line={"color": "black", "width": 4}, name="load")]
    out.append(_line(f["outline"][k], line={"color": "dimgray", "width": 10}, name="payload"))
    for i in range(len(f["arms"])):
        c = to_hex(AGENT_COLORS[i])
        cable = np.stack([f["ee"][k, i], f["ends"][k, i]])
        out.append(_line(cable, line={"color": "gray", "width": 2}, name=f"cable {i + 1}"))
        out.append(_line(f["crosses"][i][k], line={"color": c, "width": 6}, name=f"UAV{i + 1}"))
        out.append(_line(f["arms"][i][k], line={"color": c, "width": 3}, name=f"arm {i + 1}"))
    return out


def figure(f: dict) -> dict:
    """The plotly figure (a plain dict): static traces, frames, buttons, slider."""
    sc = f["sc"]
    o = np.array(sc.obstacle.position_m)
    th = np.linspace(0, 2 * np.pi, 60)
    r = sc.obstacle.safety_distance_m
    z0 = float(f["load_des"][:, 2].min()) - 0.5
    z1 = float(f["uav_all"][..., 2].max()) + 0.3
    static = [
        _line(
            f["load_des"], line={"color": "black", "width": 2, "dash": "dash"}, name="load, desired"
        ),  # fmt: skip
        _line(
            np.array([[o[0], o[1], z0], [o[0], o[1], z1]]),
            line={"color": "red", "width": 8},
            name="obstacle",
        ),  # fmt: skip
    ]
    for zz in (z0, float(np.mean(f["uav_all"][..., 2]))):
        ring = np.stack([o[0] + r * np.cos(th), o[1] + r * np.sin(th), np.full_like(th, zz)], 1)
        static.append(_line(ring, line={"color": "red", "width": 2}, name=f"r = {r:g} m",
                            showlegend=zz == z0))  # fmt: skip
    n_static = len(static)
    step = sc.events.load_mass_step_time_s if sc.plant != "design" else np.inf
    frames_ = []
    for k, t in enumerate(f["t"]):
        mark = f"  (load mass {sc.events.load_mass_after_kg:g} kg)" if t >= step else ""
        frames_.append(
            {
                "name": str(k),
                "data": _moving(f, k),
                "traces": list(range(n_static, n_static + len(_moving(f, 0)))),
                "layout": {"title": {"text": f"{sc.name}   t = {t:6.2f} s{mark}"}},
            }
        )
    pts = np.concatenate([f["uav_all"].reshape(-1, 3), f["load_des"], o[None]])
    lo, hi = pts.min(0) - 0.5, pts.max(0) + 0.5
    half = float((hi - lo).max()) / 2
    centre = (lo + hi) / 2
    axes = {
        f"{a}axis": {"range": [centre[j] - half, centre[j] + half], "title": f"{a} [m]"}
        for j, a in enumerate("xyz")
    }
    play = {"frame": {"duration": 40, "redraw": True}, "fromcurrent": True,
            "transition": {"duration": 0}, "mode": "immediate"}  # fmt: skip
    pause = {"frame": {"duration": 0, "redraw": False}, "mode": "immediate"}
    layout = {
        "title": {"text": f"{sc.name}   t = {f['t'][0]:6.2f} s"},
        "scene": {**axes, "aspectmode": "cube"},
        "updatemenus": [
            {
                "type": "buttons",
                "direction": "left",
                "x": 0.05,
                "y": 0.02,
                "buttons": [
                    {"label": "play", "method": "animate", "args": [None, play]},
                    {"label": "pause", "method": "animate", "args": [[None], pause]},
                ],
            }
        ],
        "sliders": [
            {
                "active": 0,
                "x": 0.2,
                "len": 0.78,
                "y": 0.02,
                "currentvalue": {"prefix": "t = ", "suffix": " s"},
                "steps": [
                    {
                        "label": f"{t:.2f}",
                        "method": "animate",
                        "args": [
                            [str(k)],
                            {"frame": {"duration": 0, "redraw": True}, "mode": "immediate"},
                        ],
                    }  # fmt: skip
                    for k, t in enumerate(f["t"])
                ],
            }
        ],
        "legend": {"x": 0.0, "y": 1.0},
        "margin": {"l": 0, "r": 0, "t": 40, "b": 0},
    }
    return {"data": static + _moving(f, 0), "layout": layout, "frames": frames_}


def write_replay(run_dir: Path, lib: Library, fps: float = 4.0) -> Path:
    """``replay.html`` of a run folder, one frame per ``1 / fps`` simulated seconds."""
    import plotly.graph_objects as go

    fig = go.Figure(figure(frames(Path(run_dir), lib, fps, 1.0)))
    path = Path(run_dir) / "replay.html"
    fig.write_html(path, include_plotlyjs=True, full_html=True, post_script=_SCRIPT,
                   auto_play=False)  # fmt: skip
    return path


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = run_folder_parser("python -m runtime.replay", __doc__)
    parser.add_argument(
        "--fps", type=float, default=4.0, help="frames per simulated second in the replay"
    )
    args = parser.parse_args(argv)
    if no_run_in(args.run_dir):
        return 2
    if not args.fps > 0:
        print("error: --fps must be > 0", file=sys.stderr)
        return 2
    start = time.perf_counter()
    try:
        path = write_replay(args.run_dir, Library(), args.fps)
    except (ScenarioError, LibraryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    size = path.stat().st_size / 1e6
    print(f"written {path} ({size:.1f} MB) in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
