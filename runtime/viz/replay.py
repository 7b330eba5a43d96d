"""python -m runtime.replay RUN_DIR: the run as an interactive 3-D replay in one HTML file.

Writes RUN_DIR/replay.html: a self-contained page (plotly.js inline: no server, no
network). The quadrotors with their arms and end-effectors, the cables, the payload, the
load's desired path and trail and the obstacle with its safety distance r and activation
radius R, drawn from the same geometry as python -m runtime.animate, in a box fitted to the
data at equal scales. Play and pause, a time slider, and four views: the whole scene, a
camera that follows the payload, top and side. Playback runs at the simulation's pace
(a 60 s run plays in 60 s): when the browser draws slower than the frame rate, frames are
skipped, never time. Opening the file with #play after its name starts it at once.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
from matplotlib.colors import to_hex

from runtime.core.geometry import fitted_box, payload_name
from runtime.core.library import Library, LibraryError
from runtime.io.cli import no_run_in, run_folder_parser
from runtime.scenario import ScenarioError
from runtime.viz.animate import frames
from runtime.viz.plots import AGENT_COLORS

#: Default frames per simulated second.
FPS = 10.0
#: Half the side of the cube the follow camera keeps around the payload [m].
FOLLOW_HALF_M = 1.8

_PAGE = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ margin: 0; font-family: sans-serif; font-size: 14px; }}
#controls {{ display: flex; gap: 8px; align-items: center; padding: 4px 8px; }}
#slider {{ flex: 1; }}
#plot {{ width: 100vw; height: calc(100vh - 36px); }}
</style>
<script type="text/javascript">{plotly}</script>
</head><body>
<div id="controls">
<button id="play">play</button><button id="pause">pause</button>
<input id="slider" type="range" min="0" max="{last}" value="0" step="1">
<span id="time"></span>
<label>view <select id="view">
<option value="whole">whole scene</option><option value="follow">follow the payload</option>
<option value="top">top</option><option value="side">side</option>
</select></label>
</div>
<div id="plot"></div>
<script type="text/javascript">
var D = {data};
{player}
</script>
</body></html>
"""

#: The player: one function draws frame k everywhere (plot, title, slider, time), so
#: they always agree; playback follows the wall clock and skips frames it cannot draw.
_PLAYER = """
var plot = document.getElementById('plot'), slider = document.getElementById('slider');
var label = document.getElementById('time'), view = document.getElementById('view');
var N = D.t.length, k = 0, playing = false, busy = false, t0 = 0, k0 = 0, drawn = 0;
var CAMERAS = {
  whole: {eye: {x: -1.3, y: -1.6, z: 0.8}, up: {x: 0, y: 0, z: 1}},
  follow: {eye: {x: -1.3, y: -1.6, z: 0.8}, up: {x: 0, y: 0, z: 1}},
  top: {eye: {x: 0, y: 0, z: 2.4}, up: {x: 0, y: 1, z: 0}},
  side: {eye: {x: 0, y: -2.4, z: 0.15}, up: {x: 0, y: 0, z: 1}}
};
function ranges(j) {
  if (view.value !== 'follow') {
    return {'scene.xaxis.range': D.box[0], 'scene.yaxis.range': D.box[1],
            'scene.zaxis.range': D.box[2], 'scene.aspectmode': 'manual',
            'scene.aspectratio': D.aspect};
  }
  var c = D.load[j], h = D.follow;
  return {'scene.xaxis.range': [c[0] - h, c[0] + h], 'scene.yaxis.range': [c[1] - h, c[1] + h],
          'scene.zaxis.range': [c[2] - h + 0.5, c[2] + h + 0.5], 'scene.aspectmode': 'cube'};
}
function show(j) {
  k = j;
  var f = D.frames[j], x = [], y = [], z = [];
  var trail = D.load.slice(0, j + 1);
  x.push(trail.map(function (p) { return p[0]; }));
  y.push(trail.map(function (p) { return p[1]; }));
  z.push(trail.map(function (p) { return p[2]; }));
  for (var i = 0; i < f.length; i++) { x.push(f[i][0]); y.push(f[i][1]); z.push(f[i][2]); }
  var text = D.name + '   t = ' + D.t[j].toFixed(2) + ' s' + (D.t[j] >= D.step ? D.stepText : '');
  var layout = ranges(j);
  layout['title.text'] = text;
  slider.value = j;
  label.textContent = 't = ' + D.t[j].toFixed(2) + ' s';
  var body = document.body.dataset;
  body.frame = String(j);
  body.time = D.t[j].toFixed(3);
  if (playing) {
    var wall = (performance.now() - t0) / 1000;
    if (wall > 0) { body.rate = ((D.t[j] - D.t[k0]) / wall).toFixed(3); }
  }
  drawn += 1;
  body.drawn = String(drawn);
  return Plotly.update(plot, {x: x, y: y, z: z}, layout, D.moving);
}
function tick() {
  if (!playing) { return; }
  var j = Math.min(N - 1, k0 + Math.floor((performance.now() - t0) / 1000 * D.fps));
  if (!busy && j !== k) {
    busy = true;
    show(j).then(function () { busy = false; });
  }
  if (j >= N - 1) { playing = false; document.body.dataset.done = '1'; return; }
  setTimeout(tick, 1000 / D.fps / 2);
}
function play() {
  if (playing) { return; }
  if (k >= N - 1) { show(0); }
  playing = true; k0 = k; t0 = performance.now() - 1; tick();
}
document.getElementById('play').onclick = play;
document.getElementById('pause').onclick = function () { playing = false; };
slider.oninput = function () { playing = false; show(parseInt(slider.value, 10)); };
view.onchange = function () {
  Plotly.relayout(plot, {'scene.camera': CAMERAS[view.value]}).then(function () { show(k); });
};
Plotly.newPlot(plot, D.traces, D.layout, {responsive: true}).then(function () {
  show(0);
  console.log('replay ready: ' + N + ' frames');
  if (window.location.hash === '#play') { play(); }
});
"""


def _xyz(points: np.ndarray) -> list[list]:
    """``[[x...], [y...], [z...]]`` of (n, 3) points, to 0.1 mm (NaN: a gap)."""
    p = np.round(np.asarray(points, float), 4)
    return [[None if not np.isfinite(v) else float(v) for v in p[:, j]] for j in range(3)]


def _trace(points: np.ndarray, name: str, **style) -> dict:
    x, y, z = _xyz(points)
    return {"type": "scatter3d", "mode": "lines", "x": x, "y": y, "z": z, "name": name, **style}


def _moving(f: dict, k: int) -> list[np.ndarray]:
    """The moving traces' points at frame ``k``, after the trail (the order of ``traces``)."""
    out = [f["outline"][k]]
    for i in range(len(f["arms"])):
        out += [
            np.stack([f["ee"][k, i], f["ends"][k, i]]),
            f["crosses"][i][k],
            f["arms"][i][k],
            f["ee"][k, i][None],
        ]
    return out


def page_data(f: dict, fps: float) -> dict:
    """Everything the page draws: static and moving traces, frames, box, views."""
    sc = f["sc"]
    o = np.array(sc.obstacle.position_m, float)
    th = np.linspace(0, 2 * np.pi, 72)
    r = sc.obstacle.safety_distance_m
    radii = sorted({a.controller.activation_radius_m for a in sc.agents})
    lo, hi = fitted_box(
        np.concatenate([f["uav_all"].reshape(-1, 3), f["load_des"], f["load"],
                        f["ends"].reshape(-1, 3), (o + [r, r, 0])[None], (o - [r, r, 0])[None]]),
        0.3,
    )  # fmt: skip
    pole_z = [lo[2], hi[2]] if sc.obstacle.shape == "pole" else [o[2], o[2]]
    ring_z = float(np.mean(f["uav_all"][..., 2]))

    def ring(radius: float) -> np.ndarray:
        return np.stack([o[0] + radius * np.cos(th), o[1] + radius * np.sin(th),
                         np.full_like(th, ring_z)], 1)  # fmt: skip

    static = [
        _trace(f["load_des"], "load, desired", line={"color": "black", "width": 2, "dash": "dash"}),
        _trace(np.array([[o[0], o[1], pole_z[0]], [o[0], o[1], pole_z[1]]]), "obstacle",
               line={"color": "red", "width": 8}),
        _trace(ring(r), f"r = {r:g} m (safety)", line={"color": "red", "width": 3}),
    ]  # fmt: skip
    for big in radii:
        ring = np.stack(
            [o[0] + big * np.cos(th), o[1] + big * np.sin(th), np.full_like(th, ring_z)], 1
        )
        static.append(_trace(ring, f"R = {big:g} m (obstacle task)",
                             line={"color": "red", "width": 2, "dash": "dot"}))  # fmt: skip
    kind = payload_name(sc)
    moving = [
        _trace(f["load"][:1], f"{kind} centre, trail", line={"color": "black", "width": 4}),
        _trace(f["outline"][0], kind, line={"color": "dimgray", "width": 10}),
    ]
    for i in range(len(f["arms"])):
        c, g = to_hex(AGENT_COLORS[i % len(AGENT_COLORS)]), f"agent{i + 1}"
        moving += [
            _trace(np.stack([f["ee"][0, i], f["ends"][0, i]]), f"cable {i + 1}", legendgroup=g,
                   line={"color": "gray", "width": 2}),
            _trace(f["crosses"][i][0], f"UAV{i + 1}", legendgroup=g, line={"color": c, "width": 6}),
            _trace(f["arms"][i][0], f"arm {i + 1}", legendgroup=g, line={"color": c, "width": 3}),
            {**_trace(f["ee"][0, i][None], f"end-effector {i + 1}", legendgroup=g),
             "mode": "markers", "marker": {"color": c, "size": 4, "symbol": "diamond"}},
        ]  # fmt: skip
    n_static = len(static)
    span = hi - lo
    step = sc.events.load_mass_step_time_s if sc.plant != "design" else None
    return {
        "name": sc.name,
        "fps": fps,
        "t": [round(float(t), 6) for t in f["t"]],
        "load": np.round(f["load"], 4).tolist(),
        "frames": [[_xyz(p) for p in _moving(f, k)] for k in range(len(f["t"]))],
        "moving": list(range(n_static, n_static + len(moving))),
        "traces": static + moving,
        "box": [[float(lo[j]), float(hi[j])] for j in range(3)],
        "aspect": {a: float(span[j] / span.max()) for j, a in enumerate("xyz")},
        "follow": FOLLOW_HALF_M,
        "step": 1e300 if step is None else float(step),
        "stepText": "" if step is None else f"  (load mass {sc.events.load_mass_after_kg:g} kg)",
        "layout": {
            "title": {"text": sc.name},
            "scene": {
                **{f"{a}axis": {"title": {"text": f"{a} [m]"}} for a in "xyz"},
                "camera": {"eye": {"x": -1.3, "y": -1.6, "z": 0.8}},
            },
            "legend": {"x": 0.0, "y": 1.0, "font": {"size": 12}},
            "margin": {"l": 0, "r": 0, "t": 40, "b": 0},
        },
    }


def write_replay(run_dir: Path, lib: Library, fps: float = FPS) -> Path:
    """``replay.html`` of a run folder, ``fps`` frames per simulated second."""
    from plotly.offline import get_plotlyjs

    f = frames(Path(run_dir), lib, fps, 1.0)
    data = page_data(f, fps)
    html = _PAGE.format(
        title=f"{f['sc'].name}: replay",
        plotly=get_plotlyjs(),
        last=len(data["t"]) - 1,
        data=json.dumps(data, separators=(",", ":")),
        player=_PLAYER,
    )
    path = Path(run_dir) / "replay.html"
    tmp = path.with_suffix(".html.tmp")
    tmp.write_text(html)
    tmp.replace(path)
    return path


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = run_folder_parser("python -m runtime.replay", __doc__)
    parser.add_argument(
        "--fps", type=float, default=FPS, help="frames per simulated second in the replay"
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
