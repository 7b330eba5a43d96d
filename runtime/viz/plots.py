"""The figures of a run, after the paper's Figs. 4-9, plus the Lyapunov function."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from runtime.core.engine import RunResult  # noqa: E402
from runtime.core.geometry import fitted_box, load_points, payload_name  # noqa: E402
from runtime.io.figures import save_figure  # noqa: E402
from runtime.scenario import Scenario  # noqa: E402
from runtime.scenario.params import ESTIMATE_NAMES  # noqa: E402

#: Agent i's colour: matplotlib's cycle (C0 tab:blue, C1 tab:orange, ...), for any N.
AGENT_COLORS = tuple(f"C{i}" for i in range(10))
FIGURES = (
    "fig4_paths_3d.png",
    "fig5_load_tracking.png",
    "fig6_uav1_estimates.png",
    "fig6_uav2_estimates.png",
    "fig7_obstacle_distance.png",
    "fig8_uav_tracking_errors.png",
    "fig9_arm_joints.png",
    "fig10_lyapunov.png",
)
#: Written for the swinging plant only.
SWING_FIGURE = "fig11_swing.png"


def _mark_step(ax, sc: Scenario):
    if sc.plant != "design":
        ax.axvline(sc.events.load_mass_step_time_s, color="0.5", ls=":", lw=1)


def equal_axes_3d(ax, points: np.ndarray, margin: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """A 3-D axes fitted to ``points`` (n, 3) plus ``margin`` [m], at equal scales.

    The box's sides are in proportion to the ranges of x, y and z; returns ``(lo, hi)``.
    """
    lo, hi = fitted_box(points, margin)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo), zoom=1.3)
    return lo, hi


def fig_paths(sc: Scenario, res: RunResult, path: Path):
    """Fig. 4: 3-D paths of load, end-effectors and quadrotors, with the obstacle."""
    s = res.signals
    fig = plt.figure(figsize=(12, 7))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*s["load_pos_des"].T, "k--", lw=1, label="load, desired")
    ax.plot(*s["load_pos"].T, "k", lw=1.5, label="load")
    for i in range(s["uav_pos"].shape[1]):
        c = AGENT_COLORS[i]
        ax.plot(*s["uav_pos"][:, i].T, color=c, lw=1.5, label=f"UAV{i + 1}")
        ax.plot(*s["ee_pos"][:, i].T, color=c, lw=1, ls="-.", label=f"end-effector {i + 1}")
    # the payload and its cables from the recorded geometry, every 10 s (a team's payload as
    # the outline of its attachment points)
    ends = load_points(sc, s)
    what = payload_name(sc)
    o = np.array(sc.obstacle.position_m)
    radius_r = sc.obstacle.safety_distance_m
    radius_big = max(a.controller.activation_radius_m for a in sc.agents)
    # the rings' extent in x and y, at a height the paths already span
    ring = o[:2] + max(radius_r, radius_big) * np.array([[1.0, 1.0], [-1.0, -1.0]])
    ring = np.c_[ring, s["load_pos"][:2, 2]]
    pts = np.concatenate([s["uav_pos"].reshape(-1, 3), s["ee_pos"].reshape(-1, 3),
                          s["load_pos"], s["load_pos_des"], ends.reshape(-1, 3), ring])  # fmt: skip
    lo, hi = equal_axes_3d(ax, pts)
    for n, k in enumerate(np.unique(np.searchsorted(res.t, np.arange(0, res.t[-1] + 1e-9, 10)))):
        k = min(k, res.t.size - 1)
        outline = np.concatenate([ends[k], ends[k][:1]]) if ends.shape[1] > 2 else ends[k]
        ax.plot(*outline.T, color="0.45", lw=2.5, label=f"{what}, every 10 s" if n == 0 else None)
        for i in range(s["uav_pos"].shape[1]):
            cable = np.stack([s["ee_pos"][k, i], ends[k, i]])
            ax.plot(*cable.T, color="0.6", lw=0.8, label="cables" if n == 0 and i == 0 else None)
    if sc.plant != "design" and sc.events.load_mass_step_time_s <= res.t[-1]:
        k = int(np.searchsorted(res.t, sc.events.load_mass_step_time_s))
        k = min(k, res.t.size - 1)
        ax.scatter(*s["load_pos"][k], color="k", marker="*", s=90,
                   label=f"load-mass step ({sc.events.load_mass_step_time_s:g} s)")  # fmt: skip
    z = np.array([lo[2], hi[2]])
    th = np.linspace(0, 2 * np.pi, 60)
    if sc.obstacle.shape == "pole":
        ax.plot([o[0], o[0]], [o[1], o[1]], z, color="red", lw=3, label="obstacle (pole)")
        for n, zz in enumerate((z[0], np.mean(s["uav_pos"][..., 2]))):
            rings = ((radius_r, "r", "r", "safety"), (radius_big, "r:", "R", "activation"))
            for radius, style, what, role in rings:
                label = f"{what} = {radius:g} m ({role})" if n == 0 else None
                circle = (o[0] + radius * np.cos(th), o[1] + radius * np.sin(th))
                ax.plot(*circle, zz, style, lw=0.8, label=label)
    else:
        ax.scatter(*o, color="red", s=40, label="obstacle (point)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("Paths of the load, end-effectors and quadrotors (equal axis scales)")
    ax.legend(loc="upper left", fontsize=8, ncol=2)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.95)
    save_figure(fig, path, tight=False)


def fig_load(sc: Scenario, res: RunResult, path: Path):
    """Fig. 5: load position and attitude against the desired ones, and the error."""
    s, t = res.signals, res.t
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    labels = ["x [m]", "y [m]", "z [m]"]
    for k in range(3):
        ax = axes[k, 0]
        ax.plot(t, s["load_pos_des"][:, k], "k--", lw=1, label="desired")
        ax.plot(t, s["load_pos"][:, k], "tab:green", lw=1.2, label="load")
        ax.set_ylabel(labels[k])
        _mark_step(ax, sc)
    axes[0, 0].legend(fontsize=8)
    for k, name in enumerate(("alpha", "beta")):
        ax = axes[k, 1]
        ax.plot(t, np.degrees(s["load_att_des"][:, k]), "k--", lw=1, label="desired")
        ax.plot(t, np.degrees(s["load_att"][:, k]), "tab:green", lw=1.2, label="load")
        ax.set_ylabel(f"{name} [deg]")
        _mark_step(ax, sc)
    err = np.linalg.norm(s["load_pos"] - s["load_pos_des"], axis=1)
    ax = axes[2, 1]
    ax.plot(t, 100 * err, "tab:red", lw=1, label="|position error|")
    ax.axhline(2.0, color="0.5", ls="--", lw=0.8, label="2 cm (recovery band)")
    ax.set_ylabel("|position error| [cm]")
    _mark_step(ax, sc)
    twin = ax.twinx()
    att_err = np.degrees(np.abs(s["load_att"] - s["load_att_des"]))
    twin.plot(t, att_err[:, 0], "tab:blue", lw=0.8, label="|alpha error|")
    twin.plot(t, att_err[:, 1], "tab:cyan", lw=0.8, label="|beta error|")
    twin.set_ylabel("attitude error [deg]")
    lines = ax.get_legend_handles_labels()
    more = twin.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=7, loc="upper left")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle("Load position and attitude (dotted line: load-mass step)")
    save_figure(fig, path)


#: Fig. 6's panels: a title and the estimates it draws (the manifest's names), labelled.
ESTIMATE_PANELS = (
    ("m [kg]", ("m_hat",), ("m",)),
    ("I [kg m^2]", ("Ix_hat", "Iy_hat", "Iz_hat"), ("Ix", "Iy", "Iz")),
    ("Theta [-]", ("Theta_phi_hat", "Theta_theta_hat", "Theta_psi_hat"), ("phi", "theta", "psi")),
    ("F_dis [N] (world)", ("Fx_hat", "Fy_hat", "Fz_hat"), ("x", "y", "z")),
    ("tau_dis [N m] (body)", ("tau_x_hat", "tau_y_hat", "tau_z_hat"), ("x", "y", "z")),
    ("arm link masses [kg]", ("m1_hat", "m2_hat", "m3_hat"), ("m1", "m2", "m3")),
    ("tip load [N]", ("f_tip_hat",), ("f_tip",)),
)


def fig_estimates(
    sc: Scenario, res: RunResult, path: Path, agent: int = 0, names: list[str] | None = None
):
    """Fig. 6: one agent's estimates (``agent``, from 0) against the true values, and the forces.

    ``names``: the estimates' names in the order of the record (the manifest's
    ``state.estimate_names``; by default the runtime's copy of it).
    """
    s, t = res.signals, res.t
    est, true = s["estimates"][:, agent], s["estimates_true"][:, agent]
    fig, axes = plt.subplots(3, 3, figsize=(13, 9), sharex=True)
    order = list(names or ESTIMATE_NAMES)
    groups = [
        (title, [order.index(n) for n in which], list(labels))
        for title, which, labels in ESTIMATE_PANELS
    ]
    inertia = groups[1][1]
    colors = ("tab:blue", "tab:orange", "tab:green")
    uav = sc.agents[agent].uav
    table_one = {0: [uav.mass_kg], 1: list(uav.inertia_kg_m2)}  # the scenario's (Table I)
    for n_ax, (ax, (title, idx, names)) in enumerate(zip(axes.flat, groups, strict=False)):
        for j, (k, n) in enumerate(zip(idx, names, strict=True)):
            ax.plot(t, est[:, k], color=colors[j], lw=1.2, label=n)
            ax.plot(t, true[:, k], color=colors[j], lw=0.8, ls="--")
        if idx == inertia and sc.plant != "design":
            locked = s["inertia_locked_arm"][:, agent]
            for j in range(3):
                ax.plot(t, locked[:, j], color=colors[j], lw=0.8, ls=":")
        for j, value in enumerate(table_one.get(n_ax, [])):
            ax.axhline(value, color=colors[j], lw=0.6, ls=(0, (1, 3)), alpha=0.9)
            ax.annotate("Table I", (t[-1], value), fontsize=6, ha="right", va="bottom",
                        color=colors[j])  # fmt: skip
        ax.set_ylabel(title)
        _mark_step(ax, sc)
        ax.legend(fontsize=7, ncol=3, loc="best")
    ax = axes.flat[7]
    ax.plot(t, s["tension"][:, agent, 2], "k", lw=1, label="cable tension z")
    ax.plot(t, np.linalg.norm(s["tension"][:, agent], axis=1), "k:", lw=1, label="|tension|")
    ax.set_ylabel("cable force [N]")
    ax.legend(fontsize=7)
    _mark_step(ax, sc)
    ax = axes.flat[8]
    ax.plot(t, s["thrust"][:, agent], "tab:purple", lw=1)
    ax.set_ylabel("thrust [N]")
    _mark_step(ax, sc)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(
        f"UAV{agent + 1}: estimates (solid), true values (dashed: for F_dis, tau_dis the plant's "
        "interaction forces), inertia with the arm held (dotted), Table I values (fine dots)",
        fontsize=10,
    )
    save_figure(fig, path)


def fig_distance(sc: Scenario, res: RunResult, path: Path):
    """Fig. 7: UAV-obstacle distance with R and r."""
    s, t = res.signals, res.t
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for i in range(s["uav_pos"].shape[1]):
        ax.plot(t, s["obstacle_distance"][:, i], color=AGENT_COLORS[i], label=f"UAV{i + 1}")
        act = s["obstacle_activation"][:, i] > 0
        if act.any():
            ax.fill_between(
                t,
                0,
                1,
                where=act,
                color=AGENT_COLORS[i],
                alpha=0.12,
                transform=ax.get_xaxis_transform(),
                label=f"UAV{i + 1} task active",
            )
    big_r = sc.agents[0].controller.activation_radius_m
    ax.axhline(big_r, color="tab:red", ls=":", label=f"R = {big_r} m (activation)")
    ax.axhline(
        sc.obstacle.safety_distance_m,
        color="tab:red",
        label=f"r = {sc.obstacle.safety_distance_m} m (safety)",
    )
    top = max(float(s["obstacle_distance"].max()), big_r)
    ax.set_ylim(0, 1.05 * top)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("distance to obstacle [m]")
    ax.set_title("Distance between the quadrotors and the obstacle")
    ax.legend(fontsize=8)
    save_figure(fig, path)


def fig_uav_errors(sc: Scenario, res: RunResult, path: Path):
    """Fig. 8: quadrotor tracking errors (position and attitude)."""
    s, t = res.signals, res.t
    n = s["uav_pos"].shape[1]
    fig, axes = plt.subplots(2, n, figsize=(5.5 * n, 6.5), sharex=True, squeeze=False)
    for i in range(s["uav_pos"].shape[1]):
        e = s["uav_pos"][:, i] - s["uav_pos_des"][:, i]
        for k, n in enumerate("xyz"):
            axes[0, i].plot(t, 100 * e[:, k], lw=1, label=f"e_{n}")
        ea = np.degrees(s["uav_euler"][:, i] - s["uav_euler_des"][:, i])
        for k, n in enumerate(("roll", "pitch", "yaw")):
            axes[1, i].plot(t, ea[:, k], lw=1, label=n)
        axes[0, i].set_title(f"UAV{i + 1}")
        axes[0, i].set_ylabel("position error [cm]")
        axes[1, i].set_ylabel("attitude error [deg]")
        axes[1, i].set_xlabel("t [s]")
        for ax in axes[:, i]:
            ax.legend(fontsize=7)
            _mark_step(ax, sc)
    fig.suptitle("Quadrotor tracking errors (actual minus NSB reference)")
    save_figure(fig, path)


def fig_joints(sc: Scenario, res: RunResult, path: Path):
    """Fig. 9: end-effector tracking (the paper's Fig. 9) next to the joint angles.

    One row per agent: its end-effector's x, y, z against their references, then its arm's
    three joints against the NSB's references.
    """
    s, t = res.signals, res.t
    n = s["uav_pos"].shape[1]
    fig, axes = plt.subplots(n, 6, figsize=(18, 2.6 * n + 0.9), sharex=True, squeeze=False)
    for i in range(n):
        c = AGENT_COLORS[i % len(AGENT_COLORS)]
        for k, name in enumerate("xyz"):
            ax = axes[i, k]
            ax.plot(t, s["ee_pos_des"][:, i, k], "k--", lw=1, label="reference")
            ax.plot(t, s["ee_pos"][:, i, k], color=c, lw=1.2, label="end-effector")
            ax.set_ylabel(f"{name} [m]")
            ax.set_title(f"end-effector {i + 1}: {name} (world)", fontsize=10)
            _mark_step(ax, sc)
            ax = axes[i, 3 + k]
            ax.plot(t, np.degrees(s["eta_des"][:, i, k]), "k--", lw=1, label="NSB reference")
            ax.plot(t, np.degrees(s["eta"][:, i, k]), color=c, lw=1.2, label="joint")
            ax.set_ylabel(f"eta{k + 1} [deg]")
            ax.set_title(f"arm {i + 1}: joint {k + 1}", fontsize=10)
            _mark_step(ax, sc)
        axes[i, 0].legend(fontsize=8)
        axes[i, 3].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle("End-effector tracking and arm joints, one row per agent "
                 "(dotted line: load-mass step)")  # fmt: skip
    save_figure(fig, path)


def fig_lyapunov(sc: Scenario, res: RunResult, path: Path):
    """V per agent, and V_dot split into the nominal part (22) and the attributed residual."""
    s, t = res.signals, res.t
    n = s["uav_pos"].shape[1]
    fig, axes = plt.subplots(3, n, figsize=(5.5 * n, 8), sharex=True, squeeze=False)
    for i in range(n):
        axes[0, i].semilogy(t, np.maximum(s["V"][:, i], 1e-16), color=AGENT_COLORS[i])
        axes[0, i].set_ylabel("V [mixed units]")
        axes[0, i].set_title(f"UAV{i + 1} and its arm")
        axes[1, i].plot(t, s["Vdot"][:, i], "k", lw=1, label="V_dot")
        axes[1, i].plot(
            t, s["Vdot_nominal"][:, i], "tab:green", lw=1, label="nominal -sum c e^2 (22)"
        )
        axes[1, i].set_ylabel("V_dot [mixed units / s]")
        axes[1, i].set_yscale("symlog", linthresh=1e-3)
        axes[2, i].set_yscale("symlog", linthresh=1e-3)
        axes[1, i].legend(fontsize=7)
        for name, c in (
            ("lag", "tab:red"),
            ("disturbance_rate", "tab:purple"),
            ("arm_coupling", "tab:brown"),
            ("projection", "tab:cyan"),
        ):
            if name == "projection" and not np.any(s["residual_projection"][:, i]):
                continue  # the paper's laws: nothing to draw
            axes[2, i].plot(
                t, s[f"residual_{name}"][:, i], color=c, lw=1, label=name.replace("_", " ")
            )
        axes[2, i].set_ylabel("residual [mixed units / s]")
        axes[2, i].set_xlabel("t [s]")
        axes[2, i].legend(fontsize=7)
        for ax in axes[:, i]:
            _mark_step(ax, sc)
            for tw in sc.trajectory.times_s[1:-1]:
                ax.axvline(tw, color="0.75", ls="--", lw=0.6)
    fig.suptitle(
        "Lyapunov function (21) + arm (V sums squared errors of mixed units); V_dot = nominal "
        "+ residual (attitude lag, disturbance rate, arm coupling, projection); symlog axes\n"
        "dashed: waypoint times, where a minimum-jerk reference's jerk jumps (the rates the "
        "loops feed forward jump, and V_dot with them); dotted: the load-mass step",
        fontsize=9,
    )
    save_figure(fig, path)


def fig_swing(sc: Scenario, res: RunResult, path: Path):
    """The swinging payload: its swing, each cable's angle from the vertical and tension."""
    s, t = res.signals, res.t
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    swing = 100 * s["swing"]
    for k, n in enumerate("xyz"):
        axes[0].plot(t, swing[:, k], lw=1, label=f"swing {n}")
    axes[0].plot(t, np.linalg.norm(swing, axis=1), color="k", lw=1.2, label="|swing|")
    # the paper's bar: from its quasi-static pose (7)-(9); a team's: symbolic.team.swing
    what = "mean cable offset" if sc.plant == "team" else "payload - quasi-static"
    axes[0].set_ylabel(f"{what} [cm]")
    for i in range(s["uav_pos"].shape[1]):
        c = AGENT_COLORS[i]
        axes[1].plot(t, np.degrees(s["cable_angle"][:, i]), color=c, lw=1, label=f"cable {i + 1}")
        axes[2].plot(t, s["cable_tension"][:, i], color=c, lw=1, label=f"cable {i + 1}")
        slack = s["cable_taut"][:, i] <= 0
        if slack.any():
            band = axes[2].get_xaxis_transform()
            axes[2].fill_between(
                t, 0, 1, where=slack, color=c, alpha=0.2, transform=band, label=f"{i + 1} slack"
            )
    axes[1].set_ylabel("angle from vertical [deg]")
    axes[2].set_ylabel("tension [N]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.legend(fontsize=7)
        _mark_step(ax, sc)
    fig.suptitle("Swinging payload: swing, cable angles, tensions")
    save_figure(fig, path)


def make_figures(
    out_dir: Path, sc: Scenario, res: RunResult, estimate_names: list[str] | None = None
) -> list[Path]:
    """Write every figure into ``out_dir``; returns their paths."""
    makers = (
        fig_paths,
        fig_load,
        lambda sc_, res_, p_: fig_estimates(sc_, res_, p_, agent=0, names=estimate_names),
        lambda sc_, res_, p_: fig_estimates(sc_, res_, p_, agent=1, names=estimate_names),
        fig_distance,
        fig_uav_errors,
        fig_joints,
        fig_lyapunov,
    )
    paths = []
    for name, maker in zip(FIGURES, makers, strict=True):
        if maker is fig_lyapunov and "V" not in res.signals:
            continue  # a controller without a Lyapunov function (the geometric baseline)
        p = Path(out_dir) / name
        maker(sc, res, p)
        paths.append(p)
    for agent in range(2, res.signals["uav_pos"].shape[1]):  # a team's agents from the third
        paths.append(Path(out_dir) / f"fig6_uav{agent + 1}_estimates.png")
        fig_estimates(sc, res, paths[-1], agent=agent, names=estimate_names)
    if sc.plant in ("swing", "team"):
        paths.append(Path(out_dir) / SWING_FIGURE)
        fig_swing(sc, res, paths[-1])
    return paths
