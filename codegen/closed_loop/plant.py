"""One family's symbols and its closed-loop expressions (``Plant``), and the state blocks."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca

from codegen.closed_loop.kinds import (
    ALL_KINDS,
    MULTIBODY,
    OWN_CONTROLLER,
    PAPER_AGENTS,
    SWINGING,
    SX,
    _per_agent,
)
from codegen.params import (
    ARM,
    CTRL,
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


def state_blocks(kind: str, n: int = PAPER_AGENTS) -> dict[str, list[int]]:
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

    def __init__(self, kind: str, n: int = PAPER_AGENTS):
        self.kind = kind
        self.plant, self.references = ALL_KINDS[kind]
        if self.plant != "team" and n != PAPER_AGENTS:
            raise ValueError(f"{kind}: the paper's plants have {PAPER_AGENTS} agents, not {n}")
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
            for i in range(n)
        ]
        arms = [arm_model(p["arm"][:, i]) for i in range(n)]
        truths = [design_truth(p["truth"][:, i]) for i in range(n)]
        return cl.design_closed_loop(
            self.x, self.exo, arms, truths, ctrls, load, g, with_lyapunov, refs
        )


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
