"""Named CasADi Functions of the closed loops: right-hand sides, Lyapunov rates, records, RK4.

Per-agent parameters are matrices with one column per agent (``arm`` is 21x2, ...).
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca

from codegen import two_lane
from codegen.model import make
from codegen.optimize import trigonometry_as_input
from codegen.params import (
    ARM,
    CTRL,
    EVENTS,
    GEOMETRIC,
    LIMITS,
    LOAD,
    LOAD_AWARE,
    OBSTACLE,
    PAYLOAD,
    TRUTH,
    UAV,
    WORLD,
    ParamVector,
    payload_vector,
    team_reference_vector,
)
from codegen.unpack import (
    arm_model,
    controller_params,
    design_truth,
    feedback_gains,
    geometric_gains,
    gravity,
    load_params,
    measurement_model,
    nominal_payload,
    payload_model,
    team_measurement_model,
    team_nominal_payload,
    tilt_model,
    uav_inertia,
)
from symbolic import aerial_manipulator as am
from symbolic import closed_loop as cl
from symbolic import load_aware as la
from symbolic import load_measurement as lm
from symbolic import nsb as nsb_mod
from symbolic import payload as payload_mod
from symbolic import team
from symbolic.controller import ESTIMATE_SLICE

SX = ca.SX
N = 2
#: Integration steps per call of a chunk function: Python runs once per chunk.
CHUNK_STEPS = 1000
#: States per call of a record chunk: small, as a last partial batch is padded.
RECORD_BATCH = 100
#: Integration steps per controller sample in the zero-order-hold mode (200 Hz at 1 kHz).
ZOH_SUBSTEPS = 5


def _per_agent(vec, n: int, name: str | None = None) -> SX:
    return SX.sym(name or vec.name, vec.size, n)


#: Plants whose agents are the multibody aerial manipulators.
MULTIBODY = ("paper", "swing", "team")
#: Plants with the swinging payload: the paper's bar (``swing``), or any rigid payload on
#: one cable per agent (``team``, ``symbolic/team.py``; its own library per N, TEAM_KINDS).
SWINGING = ("swing", "team")
#: Function families: name -> (plant, references). ``paper`` references are (6), the
#: paper's; ``load_aware`` ones lead the payload (``symbolic/load_aware.py``); with those
#: the controllers are the paper's. ``geometric``: the baseline of ``symbolic/geometric.py``.
KINDS = {
    "paper": ("paper", "paper"),
    "design": ("design", "paper"),
    "swing": ("swing", "paper"),
    "swing_load_aware": ("swing", "load_aware"),
    "paper_load_aware": ("paper", "load_aware"),
    "design_load_aware": ("design", "load_aware"),
    "paper_geometric": ("paper", "geometric"),
    "swing_geometric": ("swing", "geometric"),
}
#: Families whose controller is not the paper's: the geometric baseline, its own controller
#: per agent (``closed_loop.geometric_controls``), without a Lyapunov function.
OWN_CONTROLLER = ("geometric",)
#: Families of N agents and any rigid payload, generated per N into their own library
#: (``team_functions``): the paper's controller with the rigid-body (6) and the load-aware one.
TEAM_KINDS = {"team": ("team", "paper"), "team_load_aware": ("team", "load_aware")}
ALL_KINDS = {**KINDS, **TEAM_KINDS}
#: The largest team a library is generated for (the scenarios' range is 2 to 8).
MAX_AGENTS = 8


def state_blocks(kind: str, n: int = N) -> dict[str, list[int]]:
    """``[start, stop)`` of each block of a family's closed-loop state (for the manifest)."""
    plant = Plant(kind, n)
    blocks = {"agents": [0, cl.N_AGENT * n]}
    if plant.plant in SWINGING:
        blocks["payload"] = [cl.payload_slice(n).start, cl.payload_slice(n).stop]
    if plant.n_filter:
        f = cl.reference_filter_slice(plant.n_filter, n)
        lag = cl.measurement_lag_slice(plant.n_filter, plant.n_lag, n)
        blocks["reference_filter"] = [f.start, f.stop]
        blocks["measurement_lag"] = [lag.start, lag.stop]
    return blocks


class Plant:
    """Symbols and closed-loop expression builder of one function family (``KINDS``).

    Plants: ``paper`` (multibody agents, quasi-static load), ``swing`` (multibody agents,
    swinging payload: 13 more states), ``design`` (the controllers' design model), or
    ``team``: ``n`` multibody agents and any rigid payload on one cable each
    (``TEAM_KINDS``; the others have the paper's two agents).
    """

    def __init__(self, kind: str, n: int = N):
        self.kind = kind
        self.plant, self.references = ALL_KINDS[kind]
        if self.plant != "team" and n != N:
            raise ValueError(f"{kind}: the paper's plants have {N} agents, not {n}")
        self.n = n
        n_extra = payload_mod.N_STATE if self.plant in SWINGING else 0
        # the swing feedback needs a measured payload: its correction filter's states last,
        # then the measurement's lag; each agent's column of noise gains its cable's errors
        self.n_filter = self.n_lag = 0
        self.noise_rows = cl.N_NOISE
        if self.plant in SWINGING and self.references == "load_aware":
            self.n_filter = la.FILTER_STATES_PER_CABLE * n
            self.n_lag = lm.STATES_PER_CABLE * n
            self.noise_rows += lm.NOISE_PER_CABLE
        n_extra += self.n_filter + self.n_lag
        # the load-aware references and the baseline's feedforward read the payload's pose
        # and five derivatives; (6) its pose and three
        n_ref = la.N_REF if self.references in ("load_aware", "geometric") else cl.N_REF
        self.x = SX.sym("x", cl.N_AGENT * n + n_extra)
        self.exo = cl.Exogenous(
            load_ref=SX.sym("load_ref", n_ref),
            wind=SX.sym("wind", 3, n),
            wind_rate=SX.sym("wind_rate", 3, n),
            noise=SX.sym("noise", cl.N_NOISE, n),
        )
        self.agent_noise = self.exo.noise  # each agent's measurement error (N_NOISE rows)
        self.cable_noise = None
        if self.n_lag:
            self.cable_noise = SX.sym("cable_noise", lm.NOISE_PER_CABLE, n)
            self.exo = replace(self.exo, noise=ca.vertcat(self.exo.noise, self.cable_noise))
        self.held = {
            "thrust": SX.sym("thrust", n),
            "torque": SX.sym("torque", 3, n),
            "joint_torque": SX.sym("joint_torque", 3, n),
        }
        self.inputs: dict[str, SX] = {}
        if self.plant in MULTIBODY:
            self.inputs["uav"] = _per_agent(UAV, n)
            self.inputs["limits"] = _per_agent(LIMITS, n)
        self.inputs["arm"] = _per_agent(ARM, n)
        if self.plant == "design":
            self.inputs["truth"] = _per_agent(TRUTH, n)
        self.inputs["arm_nominal"] = _per_agent(ARM, n, "arm_nominal")
        self.inputs["ctrl"] = _per_agent(CTRL, n)
        if self.plant != "team":  # the paper's bar (the quasi-static load's geometry)
            self.inputs["load"] = LOAD.symbol()
        self.inputs["world"] = WORLD.symbol()
        self.inputs["obstacle"] = OBSTACLE.symbol()
        if self.plant == "swing":
            self.inputs["payload"] = PAYLOAD.symbol()
        if self.plant == "team":  # the payload, and the references' nominal model of it
            self.inputs["payload"] = payload_vector(n).symbol()
            self.inputs["load_aware"] = team_reference_vector(n).symbol()
        elif self.references in ("load_aware", "geometric"):  # the controllers' payload model
            self.inputs["load_aware"] = LOAD_AWARE.symbol()
        if self.references == "geometric":
            self.inputs["geometric"] = GEOMETRIC.symbol()

    @property
    def load_ref(self) -> SX:
        """The load-reference symbol."""
        return self.exo.load_ref

    def refs(self) -> list[dict[str, SX]] | None:
        """The end-effector references of this family; None for the paper's (6).

        With a swinging payload the load-aware references take its measured position and
        velocity (swing feedback); ``filter_rate`` is then their correction filter's rate.
        """
        self.filter_rate = None
        if self.plant == "team" and self.references == "paper":  # the rigid-body (6)
            return team.vertical_references(self.load_ref, self.reference_model())
        if self.references != "load_aware":
            return None
        vec = self.inputs["load_aware"]
        model, g = self.reference_model(), gravity(self.inputs["world"])
        layout = self.reference_layout
        tilt = tilt_model(vec, self.inputs["arm_nominal"], self.inputs["ctrl"], layout)
        lead = layout.get(vec, "cable_lead")
        if not self.n_filter:
            return la.feedforward_trajectory(self.load_ref, model, g, tilt, lead)
        n = self.n
        lag = self.x[cl.measurement_lag_slice(self.n_filter, self.n_lag, n)]
        measured, lag_rate = lm.delayed(self.measurement(), lag, self._measurement_model().delay)
        pos, vel = lm.unstack(measured, n)
        self.reading = (pos, vel)
        p_payload, v_payload = lm.payload_motion(pos, vel)
        if self.plant == "team":  # the centroid measured, the centre of mass compared
            offset, offset_rate = team.centroid_offset(self.load_ref, model)
            p_payload, v_payload = p_payload - offset, v_payload - offset_rate
        refs, self.filter_rate = la.feedback_references(
            self.load_ref, model, g, p_payload, v_payload,
            self.x[cl.reference_filter_slice(self.n_filter, n)], feedback_gains(vec, layout), vel,
            tilt, self.level_ee_velocity(), lead,
        )  # fmt: skip
        self.filter_rate = ca.vertcat(self.filter_rate, lag_rate)
        return refs

    def level_ee_velocity(self) -> SX:
        """Each end-effector's velocity as the NSB (16) sees it (3, N).

        From the measured coordinates (``q`` plus the agent's ``noise``) and rates, the
        vehicle level (``nsb.nsb_coordinates``) and the nominal arm: the vehicles' and arms'
        own motion without the attitude's (the swing feedback's measured cable top).
        """
        out = []
        for i in range(self.n):
            q, q_dot, _ = cl.split_agent(self.x[cl.agent_slice(i)])
            q_c = (q + self.agent_noise[:, i])[am.CONTROLLED]
            arm = arm_model(self.inputs["arm_nominal"][:, i])
            out.append(nsb_mod.level_ee_velocity(q_c, q_dot[am.CONTROLLED], arm))
        return ca.horzcat(*out)

    def measurement(self) -> SX:
        """What the swing feedback measures now (``load_measurement.stack``), before the lag.

        The attachment points are the nominal bar's on the true payload state (markers),
        or found from each cable's direction at the true end-effector (the agent's own
        measurement error is its column of ``noise[:9]``); the errors are ``cable_noise``
        (the rows of ``noise`` below ``N_NOISE``).
        """
        p = self.inputs
        model, meas = self.reference_model(), self._measurement_model()
        x_payload = self.x[cl.payload_slice(self.n)]
        attach_pos, attach_vel = payload_mod.attachment_points(x_payload, model)
        ee_pos, ee_vel = [], []
        for i in range(self.n):
            q, q_dot, _ = cl.split_agent(self.x[cl.agent_slice(i)])
            e = am.ee_position(q, arm_model(p["arm"][:, i]))
            ee_pos.append(e)
            ee_vel.append(ca.jtimes(e, q, q_dot))
        pos, vel = lm.measured_attachments(
            attach_pos, attach_vel, ca.horzcat(*ee_pos), ca.horzcat(*ee_vel), self.cable_noise, meas
        )
        return lm.stack(pos, vel)

    def reference_model(self) -> payload_mod.PayloadModel:
        """The controllers' nominal payload model (the bar's, or a team's rigid body)."""
        if self.plant == "team":
            return team_nominal_payload(self.inputs["load_aware"], self.n)
        return nominal_payload(self.inputs["load_aware"])

    def _measurement_model(self):
        g = gravity(self.inputs["world"])
        if self.plant == "team":
            return team_measurement_model(self.inputs["load_aware"], g, self.n)
        return measurement_model(self.inputs["load_aware"], g)

    def payload_model(self) -> payload_mod.PayloadModel:
        """The true payload (swinging plants), from the ``payload`` input."""
        return payload_model(self.inputs["payload"], self.n)

    @property
    def load_aware_agent(self) -> bool:
        """Whether the agents are the load-aware agent (``controller.Extensions``)."""
        return self.references == "load_aware"

    @property
    def agent_variant(self) -> str:
        """The agents' controller, of ``AGENT_VARIANTS``."""
        return "load_aware" if self.load_aware_agent else "paper"

    @property
    def reference_layout(self) -> ParamVector:
        """The layout of the ``load_aware`` input: the bar's, or a team's."""
        return team_reference_vector(self.n) if self.plant == "team" else LOAD_AWARE

    @property
    def has_lyapunov(self) -> bool:
        """Whether the family's controller has the paper's Lyapunov function."""
        return self.references not in OWN_CONTROLLER

    def build(self, with_lyapunov: bool = True, held: bool = False) -> dict:
        """The closed-loop expressions (symbolic/closed_loop.py) for these symbols.

        ``with_lyapunov`` is ignored for a family without a Lyapunov function.
        """
        p, n = self.inputs, self.n
        load = load_params(p["load"]) if "load" in p else None
        g = gravity(p["world"])
        refs = self.refs()
        with_lyapunov = with_lyapunov and self.has_lyapunov
        controls = None
        if self.plant in MULTIBODY:
            cols = [{k: v[:, i] if v.shape[1] == n else v for k, v in p.items()} for i in range(n)]
            agents = [_agent_models(c, self.load_aware_agent) for c in cols]
            plants, ctrls = zip(*agents, strict=True)
            if self.references == "geometric":
                controls = cl.geometric_controls(
                    self.x, self.load_ref, list(plants), list(ctrls),
                    nominal_payload(p["load_aware"]), geometric_gains(p["geometric"]), g,
                    None if self.plant == "swing" else load,
                )  # fmt: skip
        if self.plant in SWINGING:
            payload = self.payload_model()
            extra = self.filter_rate
            if held and self.n_filter:  # the references' filter is the controller's: still
                extra = ca.vertcat(SX.zeros(self.n_filter), extra[self.n_filter :])
            return cl.swing_closed_loop(
                self.x, self.exo, list(plants), list(ctrls), load, payload, g, with_lyapunov,
                self.held if held else None, refs, extra, controls,
            )  # fmt: skip
        if self.plant == "paper":
            return cl.paper_closed_loop(
                self.x, self.exo, list(plants), list(ctrls), load, g, with_lyapunov,
                self.held if held else None, refs, controls,
            )  # fmt: skip
        ctrls = [
            controller_params(
                p["ctrl"][:, i],
                p["obstacle"],
                p["arm_nominal"][:, i],
                p["world"],
                self.load_aware_agent,
            )  # fmt: skip
            for i in range(N)
        ]
        arms = [arm_model(p["arm"][:, i]) for i in range(N)]
        truths = [design_truth(p["truth"][:, i]) for i in range(N)]
        return cl.design_closed_loop(
            self.x, self.exo, arms, truths, ctrls, load, g, with_lyapunov, refs
        )


def record_layout(kind: str, n: int = N) -> list[tuple[str, tuple[int, ...]]]:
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
    x = plant.x
    pose = ex["pose"]
    load_ref = plant.load_ref
    n = plant.n
    agents = [cl.split_agent(x[cl.agent_slice(i)]) for i in range(n)]
    ctl, lyap = ex["ctl"], ex.get("lyapunov")

    def cols(fn):
        return ca.horzcat(*[fn(i) for i in range(n)])

    zeros = ca.SX.zeros(1, 1)
    truth_estimates = []
    for i in range(n):
        tr = ex["truth"][i]
        arm = arm_model(plant.inputs["arm"][:, i])
        if plant.plant in MULTIBODY:
            tip = ex["tension"][i][2]
        else:
            tip = design_truth(plant.inputs["truth"][:, i]).tip_load
        truth_estimates.append(
            ca.vertcat(tr.mass, tr.inertia, tr.theta, tr.force, tr.torque, arm.link_mass, tip)
        )

    def locked_inertia(i):
        # diagonal of the Euler-angle block of the multibody inertia: the inertia the
        # attitude loops see with the joints held, at the current pose (paper plant)
        if plant.plant == "design":
            return design_truth(plant.inputs["truth"][:, i]).inertia
        q = agents[i][0]
        uav = plant.inputs["uav"][:, i]
        m = am.mass_matrix(
            q, UAV.get(uav, "mass"), uav_inertia(uav), arm_model(plant.inputs["arm"][:, i])
        )
        return ca.diag(m[3:6, 3:6])

    rec = {
        "inertia_locked_arm": cols(locked_inertia),
        "load_pos": pose["centre"],
        "load_att": ca.vertcat(pose["alpha"], pose["beta"]),
        "load_pos_des": load_ref[0:3],
        "load_att_des": load_ref[3:5],
        "uav_pos": cols(lambda i: agents[i][0][0:3]),
        "uav_pos_des": cols(lambda i: ctl[i]["q_cd"][0:3]),
        "uav_euler": cols(lambda i: agents[i][0][3:6]),
        "uav_euler_des": cols(lambda i: ctl[i]["att_d"]),
        "ee_pos": cols(lambda i: ex["p_ee"][i]),
        "ee_pos_des": cols(lambda i: ex["refs"][i].get("ee_p", ex["refs"][i]["p"])),
        "eta": cols(lambda i: agents[i][0][6:9]),
        "eta_des": cols(lambda i: ctl[i]["q_cd"][4:7]),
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
        rec.update(
            {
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
        )
    if plant.n_lag:
        rec["attach_pos_read"], rec["attach_vel_read"] = plant.reading
    if plant.plant in SWINGING:
        cables, quasi = ex["cables"], ex["quasi_static"]
        x_payload = x[cl.payload_slice(n)]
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
                "payload_quat": x_payload[6:10],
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


def functions() -> list[ca.Function]:
    """RHS, record, RK4 step and chunk functions for every plant, and the ZOH loop."""
    pairs = {
        variant: {noisy: {2: _agent_pair(noisy, 2, variant)} for noisy in (True, False)}
        for variant in AGENT_VARIANTS
    }
    out = []
    for kind in KINDS:
        out += _family(Plant(kind), pairs)
    return out


#: The agents' controllers: the paper's (the paper's families and the geometric baseline's
#: arm loop), and the load-aware agent (``symbolic.controller.Extensions``).
AGENT_VARIANTS = ("paper", "load_aware")
#: The family that emits each variant's agent Functions (every family of a variant calls them).
_EMITS_AGENTS = {"paper": "paper", "load_aware": "swing_load_aware"}


def lane_groups(n: int) -> list[list[int]]:
    """The agents' groups, each one call of the pair (2 lanes) or of the quad (4 lanes).

    Four at a time while four are left; then three go in a quad and one lane is dropped,
    two in a pair, one in a pair whose second lane is dropped (a padded lane repeats the
    group's last agent). Two agents are one pair, as the paper's two.
    """
    groups, first = [], 0
    while first < n:
        left = n - first
        width = 4 if left >= 3 else 2
        take = min(width, left)
        groups.append([first + k for k in range(take)] + [first + take - 1] * (width - take))
        first += take
    return groups


def team_functions(kind: str, n: int) -> list[ca.Function]:
    """The family ``kind`` of ``TEAM_KINDS`` for ``n`` agents, with the agent pair it calls."""
    widths = sorted({len(g) for g in lane_groups(n)})
    # the measured-state agents only: no exact-measurement loop (a team's library compiles
    # in about half the time; that loop would be about 9 % faster)
    plant = Plant(kind, n)
    agents = {True: {w: _agent_pair(True, w, plant.agent_variant) for w in widths}}
    return [*agents[True].values(), *_family(plant, {plant.agent_variant: agents})]


def _family(plant: Plant, pairs: dict[bool, dict[int, ca.Function]]) -> list[ca.Function]:
    """Every Function of one family (``plant.kind``): rhs, record, step, chunks, ..."""
    kind = plant.kind
    x, exo = plant.x, plant.exo
    # multibody plants flying the paper's controller: the agents in two SIMD lanes
    two_lanes = plant.plant in MULTIBODY and plant.has_lyapunov
    ex_fast = plant.build(with_lyapunov=False) if not two_lanes or kind in ZOH_KINDS else None
    base = {"x": x, "load_ref": exo.load_ref, "wind": exo.wind, "noise": exo.noise}
    if two_lanes:
        # two agents in one pass of two SIMD lanes (codegen/two_lane.py)
        variant = plant.agent_variant
        agents = pairs[variant]
        coupling = _coupling(plant)
        rhs = _two_lane_rhs(plant, coupling, agents[True], noisy=True)
        rhs_exact = (
            _two_lane_rhs(plant, coupling, agents[False], noisy=False) if False in agents else None
        )
        pair_parts = [coupling]
        if _EMITS_AGENTS[variant] == kind:
            pair_parts = [agents[True][2], coupling, agents[False][2]]
    else:
        rhs = make(f"{kind}_rhs", {**base, **plant.inputs}, {"x_dot": ex_fast["x_dot"]})
    ex = plant.build(with_lyapunov=True)
    rec_inputs = {**base, "wind_rate": exo.wind_rate, **plant.inputs}
    layout = record_layout(kind, plant.n)
    record = make(f"{kind}_record", rec_inputs, {"record": _flatten(_record(plant, ex), layout)})
    step = _step(rhs, plant, kind)
    # Exact measurement: with the noise structurally zero the controllers and the plant
    # share their trigonometry, rotations and arm kinematics (a seventh of the C).
    quiet = {k: v for k, v in base.items() if k != "noise"}
    if not two_lanes:
        x_dot_exact = ca.substitute(ex_fast["x_dot"], exo.noise, SX.zeros(exo.noise.shape))
        pair_parts = []
        rhs_exact = make(f"{kind}_noiseless_rhs", {**quiet, **plant.inputs}, {"x_dot": x_dot_exact})
    out = [
        rhs,
        record,
        step,
        _chunk(step, kind, CHUNK_STEPS),
        _record_map(record, plant, kind),
        *pair_parts,
    ]
    if rhs_exact is not None:  # the exact-measurement loop (not for a team)
        step_exact = _step(rhs_exact, plant, f"{kind}_noiseless")
        out += [rhs_exact, step_exact, _chunk(step_exact, f"{kind}_noiseless", CHUNK_STEPS)]
    if kind in ZOH_KINDS:
        out += _zoh_functions(plant, ex_fast)
    if plant.n_lag:  # the swing feedback's reading (its lag starts at the exact one)
        used = {k: plant.inputs[k] for k in ("arm", "world", "load_aware")}
        out.append(
            make(
                f"{kind}_measurement",
                {"x": x, "cable_noise": plant.cable_noise, **used},
                {"y": plant.measurement()},
            )  # fmt: skip
        )
    if kind not in ZOH_KINDS and (kind == "swing" or plant.plant == "team"):  # MuJoCo tests
        held = plant.build(with_lyapunov=False, held=True)
        out.append(
            make(
                f"{kind}_plant_rhs",
                {**base, **plant.held, **plant.inputs},
                {"x_dot": held["x_dot"]},
            )  # fmt: skip
        )
    return out


def _coupling(plant: Plant) -> ca.Function:
    """``<kind>_coupling``: what ties the agents together, for a multibody plant.

    Each cable's force on the load (``closed_loop.load_coupling``, or for ``swing`` the
    payload's cables and its rate, ``closed_loop.swing_coupling``), each agent's references,
    and the sine and cosine of each agent's angles, which the two-lane agents read instead of
    computing them again.
    """
    p, n = plant.inputs, plant.n
    arms = [arm_model(p["arm"][:, i]) for i in range(n)]
    stub = [cl.AgentPlant(None, None, arms[i], None) for i in range(n)]
    load, g = (load_params(p["load"]) if "load" in p else None), gravity(p["world"])
    ins = {"x": plant.x, "load_ref": plant.load_ref, "arm": p["arm"]}
    if load is not None:
        ins["load"] = p["load"]
    extra = {}
    refs = plant.refs()
    if plant.plant in SWINGING:
        payload = plant.payload_model()
        tied = cl.swing_coupling(plant.x, plant.load_ref, stub, load, payload, g, refs)
        ins["payload"] = p["payload"]
        extra["payload_rate"] = tied["payload_rate"]
    else:
        tied = cl.load_coupling(plant.x, plant.load_ref, stub, load, g, refs)
    if refs is not None:
        ins["load_aware"] = p["load_aware"]
    if plant.references == "load_aware":  # the tilt-aware references' vehicles
        ins["arm_nominal"], ins["ctrl"] = p["arm_nominal"], p["ctrl"]
    if plant.n_filter:  # the swing feedback's measured end-effectors
        ins["agent_noise"] = plant.agent_noise
    if plant.cable_noise is not None:
        ins["cable_noise"] = plant.cable_noise
    if plant.filter_rate is not None:
        extra["filter_rate"] = plant.filter_rate
    ins["world"] = p["world"]
    return make(
        f"{plant.kind}_coupling",
        ins,
        {
            "tension": ca.horzcat(*tied["tension"]),
            **{f"{k}_d": ca.horzcat(*[r[k] for r in tied["refs"]]) for k in ("p", "v", "a")},
            **(_arm_references(tied["refs"]) if plant.load_aware_agent else {}),
            "trig": ca.horzcat(*[_trig(plant.x[cl.agent_slice(i)]) for i in range(n)]),
            **extra,
        },
    )


def _arm_references(refs: list[dict[str, SX]]) -> dict[str, SX]:
    """``arm_v_d``, ``arm_a_d`` (3, N): what the arm realises alone of each reference.

    Zero where the references have no such part (no swing feedback).
    """
    return {f"arm_{k}_d": ca.horzcat(*[r.get(f"arm_{k}", SX.zeros(3)) for r in refs]) for k in "va"}


def _agent_pair(noisy: bool, lanes: int = 2, variant: str = "paper") -> ca.Function:
    """One agent's closed loop (``agent_closed_loop``), run for both agents as two SIMD lanes.

    With ``noisy`` each agent's controller sees its state plus its column of ``noise``. The
    same pair serves every multibody plant of its ``variant`` (``AGENT_VARIANTS``): only the
    coupling differs. Without ``noisy`` the estimates are not projected (the paper's laws;
    9 % fewer instructions in the pair, measured): a run that projects uses the noisy pair
    with zero noise (``runtime.engine``). The load-aware agent also takes ``arm_v_d``,
    ``arm_a_d`` (``_arm_references``).
    """
    load_aware = variant == "load_aware"
    arm_refs = {"arm_v_d": SX.sym("arm_v_d", 3), "arm_a_d": SX.sym("arm_a_d", 3)}
    xa = SX.sym("x", cl.N_AGENT)
    single = {
        "x": xa,
        "tension": SX.sym("tension", 3),
        "p_d": SX.sym("p_d", 3),
        "v_d": SX.sym("v_d", 3),
        "a_d": SX.sym("a_d", 3),
        **(arm_refs if load_aware else {}),
        "wind": SX.sym("wind", 3),
        **({"noise": SX.sym("noise", cl.N_NOISE)} if noisy else {}),
        "uav": UAV.symbol(),
        "limits": LIMITS.symbol(),
        "arm": ARM.symbol(),
        "arm_nominal": ARM.symbol("arm_nominal"),
        "ctrl": CTRL.symbol(),
        "world": WORLD.symbol(),
        "obstacle": OBSTACLE.symbol(),
    }
    plants, ctrls = _agent_models(single, load_aware)
    if not noisy:
        ctrls = replace(ctrls, bounds=None)
    refs = {"p": single["p_d"], "v": single["v_d"], "a": single["a_d"]}
    if load_aware:
        refs.update(arm_v=single["arm_v_d"], arm_a=single["arm_a_d"])
    agent = cl.agent_closed_loop(
        xa,
        single["tension"],
        refs,
        single["wind"],
        single["noise"] if noisy else SX.zeros(cl.N_NOISE),
        plants,
        ctrls,
        gravity(single["world"]),
    )
    one = make(f"{variant}_agent", single, {"x_dot": agent["x_dot"]})
    # the coupling already takes sine and cosine of every attitude and joint angle
    one = trigonometry_as_input(one, "x", ANGLES, "trig")
    group = "pair" if lanes == 2 else "quad"
    pair_name = f"{variant}_noisy_agent_{group}" if noisy else f"{variant}_agent_{group}"
    return two_lane.pair_function(one, pair_name, {"world", "obstacle"}, lanes)


def _two_lane_rhs(plant: Plant, coupling: ca.Function, pair: dict[int, ca.Function], noisy: bool):
    """``<kind>_rhs`` (``<kind>_noiseless_rhs``): the coupling, then the agents in lanes.

    The load ties the agents together only through ``coupling`` (small); the rest is the
    agent Function of each group of ``lane_groups`` (``pair[lanes]``: two lanes, or four
    for a team). For a swinging payload the coupling also gives its rate, appended.
    """
    n = plant.n
    ins = {
        "x": ca.MX.sym("x", plant.x.shape[0]),
        "load_ref": ca.MX.sym("load_ref", plant.load_ref.shape[0]),
        "wind": ca.MX.sym("wind", 3, n),
        **({"noise": ca.MX.sym("noise", plant.noise_rows, n)} if noisy else {}),
        **_mx_params(plant),
    }
    given = dict(ins)
    if plant.cable_noise is not None:  # the payload measurement's errors (exact: zero)
        rows = plant.noise_rows - cl.N_NOISE
        given["cable_noise"] = ins["noise"][cl.N_NOISE :, :] if noisy else ca.MX(rows, n)
        given["agent_noise"] = ins["noise"][: cl.N_NOISE, :] if noisy else ca.MX(cl.N_NOISE, n)
    c = coupling(**{k: given[k] for k in coupling.name_in()})
    per_agent = {
        "x": ca.reshape(ins["x"][: cl.N_AGENT * n], cl.N_AGENT, n),
        **{k: c[k] for k in ("tension", "p_d", "v_d", "a_d", "arm_v_d", "arm_a_d") if k in c},
        **{k: ins[k] for k in ("wind", "uav", "limits", "arm", "arm_nominal", "ctrl")},
        **({"noise": ins["noise"][: cl.N_NOISE, :]} if noisy else {}),
        "trig": c["trig"],
    }
    parts = []
    for group in lane_groups(n):
        args = {k: v[:, group] for k, v in per_agent.items()}
        args.update({"world": ins["world"], "obstacle": ins["obstacle"]})
        out = pair[len(group)](**args)["x_dot"]
        kept = len(dict.fromkeys(group))  # padded lanes repeat the last agent: dropped
        parts.append(out if kept == len(group) else out[:, :kept])
    x_dot = ca.vec(ca.horzcat(*parts))
    if plant.plant in SWINGING:
        x_dot = ca.vertcat(x_dot, c["payload_rate"])
    if plant.n_filter:
        x_dot = ca.vertcat(x_dot, c["filter_rate"])
    name = f"{plant.kind}_rhs" if noisy else f"{plant.kind}_noiseless_rhs"
    return ca.Function(name, list(ins.values()), [x_dot], list(ins), ["x_dot"])


#: Entries of an agent's state whose sine and cosine the dynamics use: roll, pitch, yaw
#: and the three joints.
ANGLES = [3, 4, 5, 6, 7, 8]


def _trig(x_agent: SX) -> SX:
    """``[sin, cos]`` of each of an agent's ``ANGLES``, interleaved (``trigonometry_as_input``)."""
    return ca.vertcat(*[f(x_agent[k]) for k in ANGLES for f in (ca.sin, ca.cos)])


def _agent_models(single: dict[str, SX], load_aware: bool = False) -> tuple[cl.AgentPlant, object]:
    """One agent's plant and controller parameters from its single-column symbols.

    Keys ``uav``, ``limits``, ``arm``, ``arm_nominal``, ``ctrl``, ``obstacle``, ``world``;
    ``load_aware``: the load-aware agent's controller (``controller.Extensions``).
    """
    lim = single["limits"]
    limits = cl.Limits(
        LIMITS.get(lim, "thrust_max"),
        LIMITS.get_xyz(lim, "torque_max"),
        LIMITS.get(lim, "joint_torque_max", 3),
    )
    uav = single["uav"]
    plant = cl.AgentPlant(UAV.get(uav, "mass"), uav_inertia(uav), arm_model(single["arm"]), limits)
    ctrl = controller_params(
        single["ctrl"], single["obstacle"], single["arm_nominal"], single["world"], load_aware
    )
    return plant, ctrl


def _mx_params(plant: Plant) -> dict[str, ca.MX]:
    return {k: ca.MX.sym(k, v.sparsity()) for k, v in plant.inputs.items()}


def _mx_exo(n_stages: int, n_ref: int = cl.N_REF, noise_rows: int = cl.N_NOISE, n: int = N) -> dict:
    return {
        "load_ref_stages": ca.MX.sym("load_ref_stages", n_ref, n_stages),
        "wind_stages": ca.MX.sym("wind_stages", 3 * n, n_stages),
        "noise": ca.MX.sym("noise", noise_rows * n),
    }


def _rk4(f, x, h, n_sub: int):
    """``n_sub`` RK4 steps of ``x' = f(x, stage)``, stages 0, 1, ..., 2 n_sub at half steps."""
    for j in range(n_sub):
        k1 = f(x, 2 * j)
        k2 = f(x + 0.5 * h * k1, 2 * j + 1)
        k3 = f(x + 0.5 * h * k2, 2 * j + 1)
        k4 = f(x + h * k3, 2 * j + 2)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def _step(rhs: ca.Function, plant: Plant, name: str) -> ca.Function:
    """One RK4 step calling ``rhs`` four times (MX, so the C calls rather than inlines it).

    ``load_ref_stages`` (20x3, or 30x3 for the load-aware references) and ``wind_stages``
    (6x3: both agents' forces, stacked) are
    the inputs at ``t``, ``t + dt/2`` and ``t + dt``; ``noise`` (18) is held over the step.
    For the paper plant the load mass of the whole step is chosen at its start from
    ``events``, so the mass step happens exactly at the first step starting at or after
    ``load_mass_step_time``. ``name`` is ``kind`` or ``kind_noiseless`` (an ``rhs``
    without the noise input).
    """
    x, t, h = ca.MX.sym("x", rhs.size1_in(0)), ca.MX.sym("t"), ca.MX.sym("dt")
    exo = _mx_exo(3, plant.load_ref.shape[0], plant.noise_rows, plant.n)
    with_noise = "noise" in rhs.name_in()
    if not with_noise:
        del exo["noise"]
    events = ca.MX.sym("events", EVENTS.size)
    params = _mx_params(plant)
    args = _with_events(plant.plant, params, events, t)
    fixed = list(args.values())
    noise = [ca.reshape(exo["noise"], plant.noise_rows, plant.n)] if with_noise else []

    def f(xx, k):
        wind = ca.reshape(exo["wind_stages"][:, k], 3, plant.n)
        return rhs(xx, exo["load_ref_stages"][:, k], wind, *noise, *fixed)

    ins = {"x": x, "t": t, "dt": h, **exo, **params, "events": events}
    return ca.Function(
        f"{name}_step", list(ins.values()), [_rk4(f, x, h, 1)], list(ins), ["x_next"]
    )


#: Inputs of a step that change from step to step; a chunk takes them side by side.
PER_STEP = ("t", "load_ref_stages", "wind_stages", "noise")
#: Stage inputs (samples at the step's half steps): a chunk takes each half step once.
STAGED = {"load_ref_stages": "load_ref_half_steps", "wind_stages": "wind_half_steps"}
#: chunk name -> (step name, steps per call): the chunks whose C ``codegen/chunk.py`` writes.
CHUNKS: dict[str, tuple[str, int]] = {}


def _chunk(step: ca.Function, kind: str, k: int, name: str | None = None) -> ca.Function:
    """``k`` steps of ``step`` in one call; returns every state (n x k).

    Inputs that change per step (``PER_STEP``) are given for all ``k`` steps side by side;
    the rest once. A stage input of ``n_s`` columns (the samples at the step's half steps,
    ``STAGED``) is given as the ``(n_s - 1) k + 1`` samples at every half step of the chunk:
    step ``j`` reads columns ``(n_s - 1) j ... (n_s - 1) j + n_s - 1``, so consecutive steps
    share their end sample and the runtime fills the buffer with one contiguous copy of its
    trajectory samples. The Function (a ``mapaccum``) defines the chunk and its manifest
    entry; its C is a plain loop over the step (``codegen/chunk.py``), because
    ``mapaccum``'s C copies every fixed input ``k`` times and every state through its
    nested blocks.
    """
    acc = step.mapaccum(f"{name or kind + '_step'}_acc", k)
    per_step = set(PER_STEP)
    ins, args = {}, []
    for i in range(step.n_in()):
        n, sp = step.name_in(i), step.sparsity_in(i)
        if i == 0:
            ins["x0"] = ca.MX.sym("x0", sp)
            args.append(ins["x0"])
        elif n in STAGED:
            n_s = sp.size2()
            ins[STAGED[n]] = ca.MX.sym(STAGED[n], sp.size1(), (n_s - 1) * k + 1)
            cols = [(n_s - 1) * j + s for j in range(k) for s in range(n_s)]
            args.append(ins[STAGED[n]][:, cols])
        elif n in per_step:
            ins[n] = ca.MX.sym(n, sp.size1(), sp.size2() * k)
            args.append(ins[n])
        else:
            ins[n] = ca.MX.sym(n, sp)
            args.append(ca.repmat(ins[n], 1, k))
    chunk = ca.Function(name or f"{kind}_chunk", list(ins.values()), [acc(*args)], list(ins), ["x"])
    CHUNKS[chunk.name()] = (step.name(), k)
    return chunk


#: Families with a zero-order-hold loop: the paper's controller on both of its plants, the
#: load-aware controller of the C package (its references' filter sampled with it) and the
#: geometric baseline, on the swinging plant.
ZOH_KINDS = ("paper", "swing", "swing_load_aware", "swing_geometric")


def _zoh_functions(plant: Plant, ex_fast: dict) -> list[ca.Function]:
    """The controllers sampled every ``ZOH_SUBSTEPS`` steps, their inputs held in between.

    ``<kind>_zoh_period``: at the period's start each controller computes its inputs and
    its state rate from the (noisy) measurement; the plant runs ``ZOH_SUBSTEPS`` RK4 steps
    with those inputs held; the controller state advances by forward Euler over the period
    (a discrete-time implementation, as on an embedded computer). The controller state is
    each agent's (references, command filter, estimates) and, for the load-aware
    references, their correction filter; the payload measurement's lag is the sensor's and
    runs with the plant. Also ``<kind>_controllers``, ``<kind>_plant_rhs`` (the plant with
    held inputs), ``<kind>_plant_period`` (the plant alone over a period, for the
    software-in-the-loop program) and ``<kind>_zoh_chunk``.
    """
    kind, n = plant.kind, plant.n
    x, exo = plant.x, plant.exo
    ctl = ex_fast["ctl"]
    ctrl_out = {
        "thrust": ca.vertcat(*[c["thrust"] for c in ctl]),
        "torque": ca.horzcat(*[c["torque"] for c in ctl]),
        "joint_torque": ca.horzcat(*[c["joint_torque"] for c in ctl]),
        "xc_dot": ca.vertcat(*[c["xc_dot"] for c in ctl]),
    }
    if plant.n_filter:
        ctrl_out["filter_rate"] = plant.filter_rate[: plant.n_filter]
    base = {"x": x, "load_ref": exo.load_ref, "wind": exo.wind, "noise": exo.noise}
    controllers = make(f"{kind}_controllers", {**base, **plant.inputs}, ctrl_out)
    held_ex = plant.build(with_lyapunov=False, held=True)
    plant_rhs = make(
        f"{kind}_plant_rhs", {**base, **plant.held, **plant.inputs}, {"x_dot": held_ex["x_dot"]}
    )

    sub = ZOH_SUBSTEPS
    xs, t, h = ca.MX.sym("x", x.numel()), ca.MX.sym("t"), ca.MX.sym("dt")
    exo_mx = _mx_exo(2 * sub + 1, plant.load_ref.shape[0], plant.noise_rows, n)
    events = ca.MX.sym("events", EVENTS.size)
    params = _mx_params(plant)
    fixed = list(_with_events(plant.plant, params, events, t).values())
    noise = ca.reshape(exo_mx["noise"], plant.noise_rows, n)
    wind0 = ca.reshape(exo_mx["wind_stages"][:, 0], 3, n)
    c = controllers(xs, exo_mx["load_ref_stages"][:, 0], wind0, noise, *fixed)
    u = c[:3]

    def f(xx, k):
        wind = ca.reshape(exo_mx["wind_stages"][:, k], 3, n)
        return plant_rhs(xx, exo_mx["load_ref_stages"][:, k], wind, noise, *u, *fixed)

    x_end = _rk4(f, xs, h, sub)
    # controller states: forward Euler over the period (the plant rhs leaves them still)
    n_xc = cl.N_AGENT - cl.N_PLANT
    xc_step = ca.MX.zeros(x.numel())
    for i in range(n):
        lo = cl.N_AGENT * i + cl.N_PLANT
        xc_step[lo : lo + n_xc] = c[3][n_xc * i : n_xc * (i + 1)]
    if plant.n_filter:
        block = cl.reference_filter_slice(plant.n_filter, n)
        xc_step[block] = c[4]
    x_next = x_end + sub * h * xc_step
    ins = {"x": xs, "t": t, "dt": h, **exo_mx, **params, "events": events}
    period = ca.Function(f"{kind}_zoh_period", list(ins.values()), [x_next], list(ins), ["x_next"])
    k_periods = CHUNK_STEPS // sub
    # the plant alone over one period, driven by held inputs (the software-in-the-loop
    # program flies the packaged controller on it): the same RK4 as the period above
    held = {k: ca.MX.sym(k, v.sparsity()) for k, v in plant.held.items()}
    u_held = list(held.values())

    def f_held(xx, k):
        wind = ca.reshape(exo_mx["wind_stages"][:, k], 3, n)
        return plant_rhs(xx, exo_mx["load_ref_stages"][:, k], wind, noise, *u_held, *fixed)

    ins_plant = {"x": xs, "t": t, "dt": h, **exo_mx, **held, **params, "events": events}
    plant_period = ca.Function(
        f"{kind}_plant_period", list(ins_plant.values()), [_rk4(f_held, xs, h, sub)],
        list(ins_plant), ["x_next"],
    )  # fmt: skip
    return [
        controllers, plant_rhs, period, plant_period,
        _chunk(period, kind, k_periods, f"{kind}_zoh_chunk"),
    ]  # fmt: skip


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


def _with_events(kind: str, params: dict[str, ca.MX], events: ca.MX, t: ca.MX) -> dict:
    """The parameters in effect at ``t`` (a scalar or a row of times).

    The load-mass step changes the quasi-static load's mass (``paper``) or the payload's,
    with its inertia (``swing``); the design plant has no load.
    """
    args = dict(params)
    if kind == "paper":
        args["load"] = _event_load(params["load"], events, t)
    if kind in SWINGING:
        args["payload"] = _event_payload(params["payload"], events, t)
    return args


def _event_payload(payload: ca.MX, events: ca.MX, t: ca.MX) -> ca.MX:
    """The ``payload`` vector at times ``t``.

    After the step its mass is ``load_mass_after`` and its inertia tensor scales with it.
    """
    n = t.size2()
    mass = payload[PAYLOAD.index("mass")]
    ratio = ca.if_else(
        t >= events[EVENTS.index("load_mass_step_time")],
        ca.repmat(events[EVENTS.index("load_mass_after")] / mass, 1, n),
        ca.DM.ones(1, n),
    )
    inertia = [PAYLOAD.index(f"inertia_{e}") for e in ("xx", "yy", "zz", "xy", "xz", "yz")]
    assert inertia == list(range(1, 7))  # mass, then the six inertia entries
    return ca.vertcat(
        mass * ratio, ca.repmat(payload[1:7], 1, n) * ca.repmat(ratio, 6, 1),
        ca.repmat(payload[7:], 1, n),
    )  # fmt: skip


def _event_load(load: ca.MX, events: ca.MX, t: ca.MX) -> ca.MX:
    """The ``load`` vector in effect at times ``t`` (a scalar or a row): one column per time.

    The mass switches at ``load_mass_step_time``; a step uses the value at its start.
    """
    n = t.size2()
    mass = ca.if_else(
        t >= events[EVENTS.index("load_mass_step_time")],
        ca.repmat(events[EVENTS.index("load_mass_after")], 1, n),
        ca.repmat(load[LOAD.index("mass")], 1, n),
    )
    rest = ca.repmat(load[1:], 1, n)
    return ca.vertcat(mass, rest)
