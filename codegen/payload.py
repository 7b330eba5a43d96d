"""Named CasADi Functions of the rigid payload on pull-only cables (``symbolic/payload.py``)."""

from __future__ import annotations

import casadi as ca

from codegen.model import make
from codegen.params import BAR_CABLES, LOAD_AWARE, PAYLOAD, WORLD
from codegen.unpack import feedback_gains, gravity, nominal_payload, payload_model
from symbolic import load_aware as la
from symbolic import payload as pl
from symbolic.layout import LOAD_POSE, PAYLOAD_STATE

SX = ca.SX


def functions() -> list[ca.Function]:
    """``payload_dynamics``, ``payload_rest_state`` and the load-aware references.

    The first gives the payload's rate, its cables and its energy, end-effectors given.
    """
    x = SX.sym("x_payload", pl.N_STATE)
    ee_pos = SX.sym("ee_pos", 3, BAR_CABLES)
    ee_vel = SX.sym("ee_vel", 3, BAR_CABLES)
    p_payload, p_world = PAYLOAD.symbol(), WORLD.symbol()
    model = payload_model(p_payload, BAR_CABLES)
    g = gravity(p_world)
    cables = pl.cable_tensions(x, ee_pos, ee_vel, model)
    energy = pl.energy(x, ee_pos, model, g)
    return (
        [
            make(
                "payload_dynamics",
                {
                    "x_payload": x,
                    "ee_pos": ee_pos,
                    "ee_vel": ee_vel,
                    "payload": p_payload,
                    "world": p_world,
                },
                {
                    "x_dot": pl.payload_rate(x, cables["force_payload"], model, g),
                    "tension": cables["tension"],
                    "force_payload": cables["force_payload"],
                    "stretch": cables["stretch"],
                    "taut": cables["taut"],
                    "attach_pos": cables["attach_pos"],
                    "rotation": pl.rotation_from_quaternion(x[PAYLOAD_STATE.slice("quaternion")]),
                    "kinetic_energy": energy["kinetic"],
                    "potential_energy": energy["potential"],
                    "cable_energy": energy["cable"],
                },
            )
        ]
        + rest_functions()
        + [load_aware_references(), load_aware_feedback()]
    )


def rest_functions() -> list[ca.Function]:
    """``payload_rest_state``: the bar hanging at rest at a load pose (the swing run's start)."""
    pose = SX.sym("load_pose", 5)
    p_payload, p_world = PAYLOAD.symbol(), WORLD.symbol()
    model = payload_model(p_payload, BAR_CABLES)
    return [
        make(
            "payload_rest_state",
            {"load_pose": pose, "payload": p_payload, "world": p_world},
            {"x_payload": pl.bar_rest_state(pose, model, gravity(p_world))},
        )
    ]


def load_aware_references() -> ca.Function:
    """``load_aware_references``: each end-effector's load-aware reference and its rates.

    Columns are the agents; ``forces`` are the cable forces on the payload the references
    are built for (``symbolic/load_aware.py``).
    """
    load_ref = SX.sym("load_ref", la.N_REF)
    vec, p_world = LOAD_AWARE.symbol(), WORLD.symbol()
    model, g = nominal_payload(vec), gravity(p_world)
    lead = LOAD_AWARE.get(vec, "cable_lead")
    refs = la.feedforward_trajectory(load_ref, model, g, lead=lead)
    n_pose = LOAD_POSE.size  # the pose, its rate and acceleration, level by level
    levels = [load_ref[n_pose * k : n_pose * (k + 1)] for k in range(3)]
    built = la.bar_ee_references(levels, model, g, lead)
    return make(
        "load_aware_references",
        {"load_ref": load_ref, "load_aware": vec, "world": p_world},
        {
            **{f"{k}_d": ca.horzcat(*[r[k] for r in refs]) for k in ("p", "v", "a", "j")},
            **{k: built[k] for k in ("forces", "rotation", "omega", "omega_dot")},
        },
    )


def load_aware_feedback() -> ca.Function:
    """``load_aware_feedback``: the references corrected by the measured payload.

    The payload's position, velocity and attachment points' velocities are read from its
    state ``x_payload``; ``filter`` is the correction filter's state (12 per cable),
    ``filter_rate`` its rate.
    """
    load_ref = SX.sym("load_ref", la.N_REF)
    x = SX.sym("x_payload", pl.N_STATE)
    filt = SX.sym("filter", la.FILTER_STATES_PER_CABLE * BAR_CABLES)
    vec, p_world = LOAD_AWARE.symbol(), WORLD.symbol()
    model = nominal_payload(vec)
    _, attach_vel = pl.attachment_points(x, model)
    refs, rate = la.feedback_references(
        load_ref, model, gravity(p_world), x[PAYLOAD_STATE.slice("position")],
        x[PAYLOAD_STATE.slice("velocity")], filt, feedback_gains(vec), attach_vel,
        lead=LOAD_AWARE.get(vec, "cable_lead"),
    )  # fmt: skip
    return make(
        "load_aware_feedback",
        {"load_ref": load_ref, "x_payload": x, "filter": filt, "load_aware": vec, "world": p_world},
        {
            **{f"{k}_d": ca.horzcat(*[r[k] for r in refs]) for k in ("p", "v", "a")},
            "filter_rate": rate,
        },
    )
