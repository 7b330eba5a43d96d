"""python -m runtime.animate RUN_DIR: the run as a video (MP4, or GIF without ffmpeg).

Reads RUN_DIR/result.npz and, for the arms' geometry, the scenario named in its
provenance; draws a top view (x-y) and a side view (x-z) at equal scales: each quadrotor
as its rotor cross, its arm through the links' centres of mass to the end-effector, the
cables to the bar's ends, the bar (swinging on the swinging plant), the load's desired
path and its trail, the obstacle with its safety distance r and activation radius R, a
time stamp and the load-mass step. Writes RUN_DIR/animation.mp4 (ffmpeg from the
imageio-ffmpeg wheel), or animation.gif when ffmpeg is not there or --format gif.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from runtime.core.geometry import fitted_box, load_points, payload_name  # noqa: E402
from runtime.core.library import ROOT, Library, LibraryError  # noqa: E402
from runtime.io.cli import no_run_in, run_folder_parser  # noqa: E402
from runtime.io.provenance import scenario_sha256  # noqa: E402
from runtime.scenario import ScenarioError, load_scenario  # noqa: E402
from runtime.scenario.params import pack_agents  # noqa: E402
from runtime.viz.plots import AGENT_COLORS  # noqa: E402

#: Half the rotor-to-rotor span of the drawn quadrotor [m] (a picture, not the model).
ROTOR_ARM_M = 0.2


def rotation(euler: np.ndarray) -> np.ndarray:
    """World-from-body rotations (T, 3, 3) of ZYX Euler angles (T, 3) (1)."""
    phi, theta, psi = euler[:, 0], euler[:, 1], euler[:, 2]
    c1, s1, c2, s2 = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    c3, s3 = np.cos(psi), np.sin(psi)
    return np.stack(
        [
            np.stack([c3 * c2, c3 * s2 * s1 - s3 * c1, c3 * s2 * c1 + s3 * s1], -1),
            np.stack([s3 * c2, s3 * s2 * s1 + c3 * c1, s3 * s2 * c1 - c3 * s1], -1),
            np.stack([-s2, c2 * s1, c2 * c1], -1),
        ],
        -2,
    )


def arm_polylines(lib: Library, arm: np.ndarray, eta: np.ndarray, rot, base) -> np.ndarray:
    """Each arm in the world (T, 5, 3): base, the three links' centres of mass, end-effector."""
    kin = lib.function("arm_kinematics")
    out = np.zeros((eta.shape[0], 5, 3))
    for k in range(eta.shape[0]):
        r = kin(eta=eta[k], arm=arm)
        body = np.stack([np.zeros(3), *(np.ravel(r[n]) for n in ("com_1", "com_2", "com_3", "ee"))])
        out[k] = base[k] + body @ rot[k].T
    return out


def frames(run_dir: Path, lib: Library, fps: float, speed: float) -> dict:
    """What the video draws, sampled at the video's frame times.

    ``lib``: the main library (its arm kinematics; a team's library has only its loop).
    """
    with np.load(run_dir / "result.npz") as z:
        r = {k: z[k] for k in z.files}
    prov = json.loads(str(r["provenance"])) if "provenance" in r else None
    if prov is None:
        raise ScenarioError(
            f"{run_dir}: result.npz has no provenance (written by an older version)"
        )
    path = ROOT / prov["scenario"]
    if path.is_file() and scenario_sha256(path) != prov["scenario_sha256"]:
        raise ScenarioError(
            f"{run_dir}: its scenario {prov['scenario']} (or a base) changed after the run, "
            "so the drawing's geometry may not be the run's: run it again"
        )
    sc = load_scenario(path, prov["overrides"], prov["duration_s"])
    t = r["t"]
    want = np.arange(0.0, t[-1] + 1e-9, speed / fps)
    idx = np.minimum(np.searchsorted(t, want - 1e-9), t.size - 1)
    arm = pack_agents(lib.parameter_fields("arm"), [a.arm for a in sc.agents], "arm")
    arms, crosses = [], []
    for i in range(len(sc.agents)):
        rot = rotation(r["uav_euler"][idx, i])
        base = r["uav_pos"][idx, i]
        arms.append(arm_polylines(lib, arm[:, i], r["eta"][idx, i], rot, base))
        ex, ey = rot[:, :, 0] * ROTOR_ARM_M, rot[:, :, 1] * ROTOR_ARM_M
        crosses.append(np.stack([base - ex, base + ex, base * np.nan, base - ey, base + ey], 1))
    ends = load_points(sc, r)[idx]
    return {
        "sc": sc,
        "t": t[idx],
        "idx": idx,
        "arms": arms,
        "crosses": crosses,
        "ends": ends,
        # the payload drawn through its attachment points (a team's closed around them)
        "outline": np.concatenate([ends, ends[:, :1]], axis=1) if ends.shape[1] > 2 else ends,
        "ee": r["ee_pos"][idx],
        "load": r["load_pos"][idx],
        "load_des": r["load_pos_des"],
        "uav_all": r["uav_pos"],
    }


#: Width of the video [px] (at 80 dots per inch), and the legend's font size [pt].
WIDTH_PX, DPI, LEGEND_PT = 1280, 80, 12


def video_figure(f: dict):
    """The video's figure: a top view (x-y) above a side view (x-z), sharing x.

    Each view is fitted to the data at equal scales and sized to fill the frame, with a
    legend across the top.

    Returns ``(fig, artists, stamp)``: per view its axes, the two coordinates it shows and
    its moving lines; the time stamp.
    """
    sc = f["sc"]
    o = np.array(sc.obstacle.position_m)
    r_small = sc.obstacle.safety_distance_m
    r_big = max(a.controller.activation_radius_m for a in sc.agents)
    rings = o + np.array([[r_big, r_big, 0.0], [-r_big, -r_big, 0.0]])
    rings[:, 2] = f["load"][0, 2]
    lo, hi = fitted_box(np.concatenate([f["uav_all"].reshape(-1, 3), f["load_des"], f["load"],
                                        f["ends"].reshape(-1, 3), rings]), 0.3)  # fmt: skip
    span = hi - lo
    width_in = WIDTH_PX / DPI
    left, right, gap, top_in, bottom = 0.75, 0.25, 0.55, 1.25, 0.55  # inches
    scale = (width_in - left - right) / span[0]  # inches per metre, both views
    h_top, h_side = span[1] * scale, span[2] * scale
    height_in = top_in + h_top + gap + h_side + bottom
    height_in = 2 * round(height_in * DPI / 2) / DPI  # an even number of pixels
    fig = plt.figure(figsize=(width_in, height_in), dpi=DPI)
    w = (width_in - left - right) / width_in
    top = fig.add_axes((left / width_in, (bottom + h_side + gap) / height_in, w, h_top / height_in))
    side = fig.add_axes((left / width_in, bottom / height_in, w, h_side / height_in), sharex=top)
    views = ((top, (0, 1), "y [m]"), (side, (0, 2), "z [m]"))
    th = np.linspace(0, 2 * np.pi, 80)
    kind = payload_name(sc)
    artists = []
    for ax, (a, b), ylabel in views:
        ax.plot(f["load_des"][:, a], f["load_des"][:, b], "k--", lw=0.8, label="load, desired")
        if b == 1:
            ax.plot(o[0] + r_small * np.cos(th), o[1] + r_small * np.sin(th), "r", lw=1,
                    label=f"r = {r_small:g} m")  # fmt: skip
            ax.plot(o[0] + r_big * np.cos(th), o[1] + r_big * np.sin(th), "r:", lw=1,
                    label=f"R = {r_big:g} m")  # fmt: skip
            ax.plot(*o[:2], "rs", ms=6, label="obstacle")
        elif sc.obstacle.shape == "pole":
            ax.axvspan(o[0] - r_small, o[0] + r_small, color="r", alpha=0.08)
            ax.axvline(o[0], color="r", lw=2)
        else:
            ax.plot(o[0], o[2], "rs", ms=6)
        ax.set_xlim(lo[a], hi[a])
        ax.set_ylim(lo[b], hi[b])
        ax.set_aspect("equal")
        ax.set_ylabel(ylabel, fontsize=11)
        trail, = ax.plot([], [], "k", lw=1, label=f"{kind} centre")  # fmt: skip
        bar, = ax.plot([], [], color="0.3", lw=3, label=kind)  # fmt: skip
        per_agent = []
        for i in range(len(sc.agents)):
            c = AGENT_COLORS[i % len(AGENT_COLORS)]
            cross, = ax.plot([], [], color=c, lw=2, label=f"UAV{i + 1} and arm")  # fmt: skip
            arm, = ax.plot([], [], color=c, lw=1.2, marker="o", ms=2)  # fmt: skip
            cable, = ax.plot([], [], color="0.55", lw=0.8,
                             label="cables" if i == 0 else None)  # fmt: skip
            per_agent.append((cross, arm, cable))
        artists.append((ax, a, b, trail, bar, per_agent))
    plt.setp(top.get_xticklabels(), visible=False)
    side.set_xlabel("x [m]", fontsize=11)
    top.text(0.005, 0.98, "top view", transform=top.transAxes, va="top", fontsize=11)
    side.text(0.005, 0.96, "side view", transform=side.transAxes, va="top", fontsize=11)
    handles, labels = top.get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 1 - 0.42 / height_in),
               ncol=min(len(labels), 7), fontsize=LEGEND_PT, frameon=False)  # fmt: skip
    stamp = fig.text(0.5, 1 - 0.12 / height_in, "", ha="center", va="top", fontsize=14)
    return fig, artists, stamp


def render(run_dir: Path, lib: Library, fmt: str, fps: float, speed: float) -> Path:
    """Write the video; returns its path."""
    f = frames(run_dir, lib, fps, speed)
    sc = f["sc"]
    fig, artists, stamp = video_figure(f)
    step_t = sc.events.load_mass_step_time_s if sc.plant != "design" else np.inf
    before = sc.team_payload.mass_kg if sc.plant == "team" else sc.load.mass_kg
    mass = (before, sc.events.load_mass_after_kg)

    def draw(k):
        for _ax, a, b, trail, bar, per_agent in artists:
            trail.set_data(f["load"][: k + 1, a], f["load"][: k + 1, b])
            bar.set_data(f["outline"][k, :, a], f["outline"][k, :, b])
            for i, (cross, arm, cable) in enumerate(per_agent):
                cross.set_data(f["crosses"][i][k, :, a], f["crosses"][i][k, :, b])
                arm.set_data(f["arms"][i][k, :, a], f["arms"][i][k, :, b])
                line = np.stack([f["ee"][k, i], f["ends"][k, i]])
                cable.set_data(line[:, a], line[:, b])
        t = f["t"][k]
        event = (
            f"   load mass {mass[0]:g} -> {mass[1]:g} kg at {step_t:g} s"
            if t >= step_t
            else f"   load-mass step at {step_t:g} s"
            if np.isfinite(step_t)
            else ""
        )
        stamp.set_text(f"{sc.name}   t = {t:6.2f} s{event}")
        stamp.set_color("tab:red" if 0 <= t - step_t < 2 else "k")
        return []

    moving = [stamp] + [x for *_, trail, bar, agents in artists for x in (trail, bar)]
    moving += [x for *_, agents in artists for group in agents for x in group]
    for artist in moving:
        artist.set_animated(True)
    # the static picture once; each frame restores it and draws only what moves
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    width, height = canvas.get_width_height()
    sink, path = _sink(run_dir, fmt, fps, (width, height))
    for k in range(len(f["t"])):
        canvas.restore_region(background)
        draw(k)
        for artist in moving:
            fig.draw_artist(artist)
        sink(np.asarray(canvas.buffer_rgba())[:, :, :3].copy())
    sink(None)
    plt.close(fig)
    return path


def _sink(run_dir: Path, fmt: str, fps: float, size: tuple[int, int]):
    """A function taking RGB frames (None: the end) and the file it writes."""
    if fmt in ("mp4", "auto"):
        try:
            import imageio_ffmpeg

            path = run_dir / "animation.mp4"
            gen = imageio_ffmpeg.write_frames(
                str(path), size, fps=fps, codec="libx264", quality=7, macro_block_size=2
            )
            gen.send(None)

            def mp4(frame):
                if frame is None:
                    gen.close()
                else:
                    gen.send(frame.tobytes())

            return mp4, path
        except (ImportError, RuntimeError, OSError):
            if fmt == "mp4":
                raise
    from PIL import Image

    path, images = run_dir / "animation.gif", []

    def gif(frame):
        if frame is not None:
            images.append(Image.fromarray(frame).quantize(colors=64))
        elif images:
            images[0].save(path, save_all=True, append_images=images[1:],
                           duration=int(round(1000 / fps)), loop=0)  # fmt: skip

    return gif, path


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = run_folder_parser("python -m runtime.animate", __doc__)
    parser.add_argument(
        "--format",
        choices=("auto", "mp4", "gif"),
        default="auto",
        help="auto: MP4 when ffmpeg is there, else GIF",
    )
    parser.add_argument("--fps", type=float, default=20.0, help="frames per second of the video")
    parser.add_argument(
        "--speed", type=float, default=1.0, help="simulated seconds per second of video"
    )
    args = parser.parse_args(argv)
    if no_run_in(args.run_dir):
        return 2
    if not (args.fps > 0 and args.speed > 0):
        print("error: --fps and --speed must be > 0", file=sys.stderr)
        return 2
    start = time.perf_counter()
    try:
        lib = Library()
        print(f"rendering {args.run_dir} ...", flush=True)
        path = render(args.run_dir, lib, args.format, args.fps, args.speed)
    except (ScenarioError, LibraryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"written {path} in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
