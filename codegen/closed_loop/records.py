"""What a recorded sample holds (``record_layout``) and its expressions, one batch at a time."""

from __future__ import annotations

import casadi as ca

from codegen.closed_loop.integrate import _mx_params, _with_events
from codegen.closed_loop.kinds import (
    ALL_KINDS,
    MULTIBODY,
    OWN_CONTROLLER,
    PAPER_AGENTS,
    RECORD_BATCH,
    SWINGING,
    SX,
)
from codegen.closed_loop.plant import Plant
from codegen.params import (
    EVENTS,
    UAV,
)
from codegen.unpack import (
    arm_model,
    design_truth,
    gravity,
    uav_inertia,
)
from symbolic import aerial_manipulator as am
from symbolic import closed_loop as cl
from symbolic import load_aware as la
from symbolic import payload as payload_mod
from symbolic import team
from symbolic.controller import ESTIMATE_SLICE
from symbolic.layout import CONTROLLED, COORDINATES, LOAD_POSE, PAYLOAD_STATE, level


def record_layout(kind: str, n: int = PAPER_AGENTS) -> list[tuple[str, tuple[int, ...]]]:
    """Names and shapes of one recorded sample; per-agent signals are ``(k, n)``.

    The same for every plant, and the swinging payload's own signals for ``swing``; without
    the Lyapunov function's terms for the geometric baseline. The
    design plant records zero tension and no lag. For ``swing``, ``load_pos``/``load_att``
    are the payload's actual pose, ``tension`` each cable's force on it, ``swing`` its
    position minus the quasi-static one (7)-(9) of the same end-effectors, ``cable_angle``
    each cable's angle from the vertical [rad]. A ``team`` (any payload) has no quasi-static
    pose nor splay: its ``swing`` is ``symbolic.team.swing``.
    """
    n_est = ESTIMATE_SLICE.stop - ESTIMATE_SLICE.start
    layout = [
        ("load_pos", (3,)),
        ("load_att", (2,)),
        ("load_pos_des", (3,)),
        ("load_att_des", (2,)),
        ("uav_pos", (3, n)),
        ("uav_pos_des", (3, n)),
        ("uav_euler", (3, n)),
        ("uav_euler_des", (3, n)),
        ("ee_pos", (3, n)),
        ("ee_pos_des", (3, n)),
        ("eta", (3, n)),
        ("eta_des", (3, n)),
        ("thrust", (1, n)),
        ("torque", (3, n)),
        ("joint_torque", (3, n)),
        ("thrust_cmd", (1, n)),
        ("torque_cmd", (3, n)),
        ("joint_torque_cmd", (3, n)),
        ("thrust_vector_cmd", (3, n)),
        ("tension", (3, n)),
        ("cable_force_ee", (3, n)),
        ("obstacle_distance", (1, n)),
        ("obstacle_activation", (1, n)),
        ("joint_activation", (3, n)),
        ("nsb_damping", (1, n)),
        ("estimates", (n_est, n)),
        ("estimates_true", (n_est, n)),
        ("inertia_locked_arm", (3, n)),
        ("V", (1, n)),
        ("V_uav", (1, n)),
        ("V_arm", (1, n)),
        ("Vdot", (1, n)),
        ("Vdot_uav", (1, n)),
        ("Vdot_arm", (1, n)),
        ("Vdot_nominal", (1, n)),
        ("Vdot_nominal_uav", (1, n)),
        ("Vdot_nominal_arm", (1, n)),
        ("Vdot_residual", (1, n)),
        ("residual_lag", (1, n)),
        ("residual_disturbance_rate", (1, n)),
        ("residual_arm_coupling", (1, n)),
        ("residual_projection", (1, n)),
    ]
    if ALL_KINDS[kind][0] != "team":  # the quasi-static pose's arccos arguments (7)-(8)
        layout.insert(4, ("splay_cos", (2,)))
    if ALL_KINDS[kind][1] in OWN_CONTROLLER:  # no Lyapunov function to record
        layout = [e for e in layout if not e[0].startswith(("V", "residual_"))]
    if ALL_KINDS[kind][0] in SWINGING:
        quasi = [("load_pos_quasi_static", (3,))] if ALL_KINDS[kind][0] == "swing" else []
        layout += [
            ("payload_quat", (4,)),
            *quasi,
            ("swing", (3,)),
            ("swing_residual", (3,)),
            ("cable_tension", (1, n)),
            ("cable_taut", (1, n)),
            ("cable_angle", (1, n)),
            ("cable_stretch", (1, n)),
        ]
    if (
        ALL_KINDS[kind][0] in SWINGING and ALL_KINDS[kind][1] == "load_aware"
    ):  # what the swing feedback reads (after the lag)
        layout += [("attach_pos_read", (3, n)), ("attach_vel_read", (3, n))]
    return layout


def _record(plant: Plant, ex: dict) -> dict[str, SX]:
    """The recorded signals as expressions, keyed as in ``record_layout``."""
    x, pose, load_ref, n = plant.x, ex["pose"], plant.load_ref, plant.n
    agents = [cl.split_agent(x[cl.agent_slice(i)]) for i in range(n)]
    ctl = ex["ctl"]

    def cols(fn):
        return ca.horzcat(*[fn(i) for i in range(n)])

    truth_estimates = _truth_estimates(plant, ex)
    rec = {
        "inertia_locked_arm": cols(lambda i: _locked_inertia(plant, agents[i][0], i)),
        "load_pos": pose["centre"],
        "load_att": ca.vertcat(pose["alpha"], pose["beta"]),
        "load_pos_des": load_ref[level(LOAD_POSE, "position", 0)],
        "load_att_des": load_ref[level(LOAD_POSE, "attitude", 0)],
        "uav_pos": cols(lambda i: agents[i][0][COORDINATES.slice("position")]),
        "uav_pos_des": cols(lambda i: ctl[i]["q_cd"][CONTROLLED.slice("position")]),
        "uav_euler": cols(lambda i: agents[i][0][COORDINATES.slice("euler")]),
        "uav_euler_des": cols(lambda i: ctl[i]["att_d"]),
        "ee_pos": cols(lambda i: ex["p_ee"][i]),
        "ee_pos_des": cols(lambda i: ex["refs"][i].get("ee_p", ex["refs"][i]["p"])),
        "eta": cols(lambda i: agents[i][0][COORDINATES.slice("joints")]),
        "eta_des": cols(lambda i: ctl[i]["q_cd"][CONTROLLED.slice("joints")]),
        "thrust": cols(lambda i: ctl[i]["applied_thrust"]),
        "torque": cols(lambda i: ctl[i]["applied_torque"]),
        "joint_torque": cols(lambda i: ctl[i]["applied_joint_torque"]),
        "thrust_cmd": cols(lambda i: ctl[i]["thrust"]),
        "torque_cmd": cols(lambda i: ctl[i]["torque"]),
        "joint_torque_cmd": cols(lambda i: ctl[i]["joint_torque"]),
        "thrust_vector_cmd": cols(lambda i: ctl[i]["u"]),
        "tension": cols(lambda i: ex["tension"][i] if "tension" in ex else ca.SX.zeros(3)),
        "cable_force_ee": cols(lambda i: ctl[i]["cable_force_ee"]),
        "obstacle_distance": cols(lambda i: ctl[i]["nsb"]["obstacle_distance"]),
        "obstacle_activation": cols(lambda i: ctl[i]["nsb"]["obstacle_activation"]),
        "joint_activation": cols(lambda i: ctl[i]["nsb"]["joint_activation"]),
        "nsb_damping": cols(lambda i: ctl[i]["nsb"]["damping"]),
        "estimates": cols(lambda i: agents[i][2][ESTIMATE_SLICE]),
        "estimates_true": cols(lambda i: truth_estimates[i]),
    }
    if plant.plant != "team":
        quasi = ex.get("quasi_static") or pose
        rec["splay_cos"] = ca.vertcat(*[quasi[f"splay_cos_{i + 1}"] for i in range(n)])
    if "lyapunov" in ex:  # the paper's controller: its Lyapunov function's terms
        rec.update(_lyapunov_record(ex["lyapunov"], cols))
    if plant.n_lag:
        rec["attach_pos_read"], rec["attach_vel_read"] = plant.reading
    if plant.plant in SWINGING:
        rec.update(_swing_record(plant, ex, cols))
    return rec


def _truth_estimates(plant: Plant, ex: dict) -> list[SX]:
    """Each agent's true values of what its adaptive laws estimate (``estimates_true``)."""
    out = []
    for i in range(plant.n):
        tr = ex["truth"][i]
        arm = arm_model(plant.inputs["arm"][:, i])
        if plant.plant in MULTIBODY:
            tip = ex["tension"][i][2]
        else:
            tip = design_truth(plant.inputs["truth"][:, i]).tip_load
        out.append(
            ca.vertcat(tr.mass, tr.inertia, tr.theta, tr.force, tr.torque, arm.link_mass, tip)
        )
    return out


def _locked_inertia(plant: Plant, q: SX, i: int) -> SX:
    """Agent ``i``'s attitude inertia with the joints held, at the pose ``q``.

    The diagonal of the Euler-angle block of the multibody inertia: what the attitude loops
    see (the design model's own inertia on the design plant).
    """
    if plant.plant == "design":
        return design_truth(plant.inputs["truth"][:, i]).inertia
    uav = plant.inputs["uav"][:, i]
    m = am.mass_matrix(
        q, UAV.get(uav, "mass"), uav_inertia(uav), arm_model(plant.inputs["arm"][:, i])
    )
    return ca.diag(m[3:6, 3:6])


def _lyapunov_record(lyap: list[dict], cols) -> dict[str, SX]:
    """The paper's Lyapunov function's terms per agent, and the residual's parts."""
    zeros = ca.SX.zeros(1, 1)
    return {
        "V": cols(lambda i: lyap[i]["V"]),
        "V_uav": cols(lambda i: lyap[i]["V_uav"]),
        "V_arm": cols(lambda i: lyap[i]["V_arm"]),
        "Vdot": cols(lambda i: lyap[i]["V_dot_uav"] + lyap[i]["V_dot_arm"]),
        "Vdot_uav": cols(lambda i: lyap[i]["V_dot_uav"]),
        "Vdot_arm": cols(lambda i: lyap[i]["V_dot_arm"]),
        "Vdot_nominal": cols(lambda i: lyap[i]["nominal_uav"] + lyap[i]["nominal_arm"]),
        "Vdot_nominal_uav": cols(lambda i: lyap[i]["nominal_uav"]),
        "Vdot_nominal_arm": cols(lambda i: lyap[i]["nominal_arm"]),
        "Vdot_residual": cols(
            lambda i: (
                lyap[i]["V_dot_uav"]
                + lyap[i]["V_dot_arm"]
                - lyap[i]["nominal_uav"]
                - lyap[i]["nominal_arm"]
            )
        ),
        "residual_lag": cols(lambda i: lyap[i]["lag"] + zeros),
        "residual_disturbance_rate": cols(lambda i: lyap[i]["disturbance_rate"] + zeros),
        "residual_arm_coupling": cols(lambda i: lyap[i]["arm_coupling"]),
        "residual_projection": cols(lambda i: lyap[i]["projection"]),
    }


def _swing_record(plant: Plant, ex: dict, cols) -> dict[str, SX]:
    """The swinging payload's signals: its swing (and the part no plan intends), cables."""
    pose, load_ref, n = ex["pose"], plant.load_ref, plant.n
    cables, quasi = ex["cables"], ex["quasi_static"]
    x_payload = plant.x[cl.payload_slice(n)]
    rec = {}
    if quasi is not None:
        rec["load_pos_quasi_static"] = quasi["centre"]
        rec["swing"] = pose["centre"] - quasi["centre"]
    else:
        rec["swing"] = team.swing(x_payload, ca.horzcat(*ex["p_ee"]), plant.payload_model())
    rec["swing_residual"] = rec["swing"]  # (6): the references mean vertical cables
    if plant.references != "paper":  # the planned cable lead is not swing
        model = plant.reference_model()
        g = gravity(plant.inputs["world"])
        lead = plant.reference_layout.get(plant.inputs["load_aware"], "cable_lead")
        intended = la.intended_attachments(load_ref, model, g, ca.horzcat(*ex["p_ee"]), lead)
        actual, _ = payload_mod.attachment_points(x_payload, plant.payload_model())
        rec["swing_residual"] = ca.sum2(actual - intended) / n
    rec.update(
        {
            "payload_quat": x_payload[PAYLOAD_STATE.slice("quaternion")],
            "cable_tension": cables["tension"].T,
            "cable_taut": cables["taut"].T,
            "cable_angle": cols(lambda i: ca.acos(cables["direction"][2, i])),
            "cable_stretch": cables["stretch"].T,
        }
    )
    return rec


def _flatten(rec: dict[str, SX], layout) -> SX:
    parts = []
    for name, shape in layout:
        e = ca.densify(ca.SX(rec[name]))
        size = int(ca.DM(shape).full().prod()) if len(shape) else 1
        assert e.numel() == size, (name, e.shape, shape)
        parts.append(ca.vec(e))
    return ca.vertcat(*parts)


def _record_map(record: ca.Function, plant: Plant, kind: str) -> ca.Function:
    """``record`` over ``RECORD_BATCH`` states at once, with the load-mass event applied."""
    k, n = RECORD_BATCH, plant.n
    mapped = record.map(k)
    ins = {
        "x": ca.MX.sym("x", record.size1_in(0), k),
        "load_ref": ca.MX.sym("load_ref", plant.load_ref.shape[0], k),
        "t": ca.MX.sym("t", 1, k),
        "wind": ca.MX.sym("wind", 3 * n, k),
        "wind_rate": ca.MX.sym("wind_rate", 3 * n, k),
        "noise": ca.MX.sym("noise", plant.noise_rows * n, k),
    }
    params = _mx_params(plant)
    events = ca.MX.sym("events", EVENTS.size)

    def side_by_side(m, rows):  # (rows*n, k) -> (rows, n*k): each step's matrix, column-major
        return ca.reshape(m, rows, n * k)

    args = [
        ins["x"],
        ins["load_ref"],
        side_by_side(ins["wind"], 3),
        side_by_side(ins["noise"], plant.noise_rows),
        side_by_side(ins["wind_rate"], 3),
    ]
    timed = _with_events(plant.plant, params, events, ins["t"])
    for name, sym in params.items():
        args.append(timed[name] if timed[name] is not sym else ca.repmat(sym, 1, k))
    ins.update(params)
    ins["events"] = events
    return ca.Function(
        f"{kind}_record_chunk", list(ins.values()), [mapped(*args)], list(ins), ["record"]
    )
