"""``make mutate``: plant plausible bugs one at a time; some test must kill each.

Each mutation is a textual edit of one source line of ``symbolic/`` (or of the parameter
wiring in ``codegen/``, or of the numbers ``runtime/`` computes: metrics, the criterion,
payload shapes, noise): a sign flipped, an index swapped, a frame forgotten, a term dropped
or doubled, the wrong parameter used. For each, in a scratch copy
of the repository (the working tree is never touched): apply it, regenerate the C
(``python -m codegen``), check that the generated code changed (else the mutation is
meaningless and reported ``NO EFFECT``), compile (``make lib``, ``-O1`` to save time), run
the relevant test files with ``pytest -x`` and record the first failing test. A mutation
of ``runtime/`` changes no C: it runs on the unmutated library, compiled once. A mutation
that no test kills is reported ``SURVIVED``; the exit code is 1 if any survived or had no
effect. Not part of ``make test`` (about 25 s per mutation here).

    python -m tests.mutate [--only NAME ...] [--list] [--jobs N]
"""

from __future__ import annotations

import argparse
import filecmp
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # for runtime.cli when run as a file
from runtime.cli import HelpFormatter, plain_help  # noqa: E402

ARM, AM, ROT = "tests/test_arm.py", "tests/test_aerial_manipulator.py", "tests/test_rotations.py"
LOAD, CTRL = "tests/test_load.py", "tests/test_controller.py"
LYAP, BAL = "tests/test_lyapunov.py", "tests/test_balance.py"
PAY, SW = "tests/test_payload.py", "tests/test_swing.py"
LA = "tests/test_load_aware.py"
PROJ = "tests/test_projection.py"
GEO = "tests/test_geometric.py"
AGENT = "tests/test_load_aware_agent.py"
MEAS = "tests/test_load_measurement.py"
PKGT = "tests/test_package.py"
TEAM = "tests/test_team.py"
TEAM3 = ("team_load_aware", 3)
METRIC, KINDS = "tests/test_metrics.py", "tests/test_payload_kinds.py"


@dataclass(frozen=True)
class Mutation:
    """One planted bug: replace ``old`` (which must occur exactly once) by ``new`` in ``file``."""

    name: str
    file: str
    old: str
    new: str
    tests: tuple[str, ...]
    """Test files to run, the likeliest killer first."""
    why: str
    team: tuple[str, int] | None = None
    """A team library's family and size whose C the bug changes (not the main library's):
    regenerated and compared instead; the tests build the other team libraries they need."""


MUTATIONS = (
    Mutation(
        "package_yaw_unwrapped_the_wrong_way",
        "codegen/templates/package.c",
        "return turns != 0 ? measured + turns * two_pi : measured;",
        "return turns != 0 ? measured - turns * two_pi : measured;",
        (f"{PKGT}::test_yaw_readings_that_jump_by_two_pi_change_nothing",),
        "the package's yaw unwrapping moving a jumped reading further away",
    ),
    Mutation(
        "package_state_advanced_without_dt",
        "codegen/templates/package.c",
        "state->x[i] += dt * rate[i];",
        "state->x[i] += rate[i] * (dt > 0);",
        (f"{PKGT}::test_sil_reproduces_the_runtime_zero_order_hold_run_to_the_bit",),
        "the package's forward-Euler step forgetting the period",
    ),
    Mutation(
        "package_filter_starts_level",
        "codegen/package.py",
        "x0 = ca.vertcat(q[am.CONTROLLED], q[3], 0, q[4], 0, estimates)",
        "x0 = ca.vertcat(q[am.CONTROLLED], 0, 0, 0, 0, estimates)",
        (PKGT,),
        "the package's command filter starting level whatever the measured attitude",
    ),
    Mutation(
        "package_load_aware_filter_without_dt",
        "codegen/templates/references_load_aware.c",
        "state->filter[i] += dt * rate[i];",
        "state->filter[i] += rate[i] * (dt > 0);",
        (f"{PKGT}::test_load_aware_references_are_the_closed_loops",),
        "the load-aware generator's filter advanced without the period",
    ),
    Mutation(
        "package_cables_at_unstretched_length",
        "codegen/package.py",
        "length = measurement_model(vec, g).cable_length",
        'length = LOAD_AWARE.get(vec, "cable_length", N_CABLES)',
        (
            f"{PKGT}::test_load_from_cables_puts_each_point_a_stretched_cable_below_its_end_effector",
        ),
        "the load from the cables at their unstretched length",
    ),
    Mutation(
        "package_swing_rate_from_positions",
        "codegen/package.py",
        "load_ref, model, g, p_payload, v_payload, filt, feedback_gains(vec), vel",
        "load_ref, model, g, p_payload, v_payload, filt, feedback_gains(vec), pos",
        (f"{PKGT}::test_load_aware_references_are_the_closed_loops",),
        "the package's swing rate from the attachment points' positions, not velocities",
    ),
    Mutation(
        "quaternion_pitch_sign",
        "symbolic/measurement.py",
        "theta = ca.asin(ca.fmin(ca.fmax(2 * (w * y - z * x), -1), 1))",
        "theta = ca.asin(ca.fmin(ca.fmax(2 * (w * y + z * x), -1), 1))",
        (f"{PKGT}::test_quaternion_and_body_rates_give_the_euler_coordinates",),
        "the quaternion's pitch with the wrong sign of its second product",
    ),
    Mutation(
        "body_rates_as_euler_rates",
        "symbolic/measurement.py",
        "return euler_rate_matrix(euler) @ omega_body",
        "return omega_body",
        (f"{PKGT}::test_quaternion_and_body_rates_give_the_euler_coordinates",),
        "body angular velocity passed on as Euler-angle rates",
    ),
    Mutation(
        "team_vertical_cable_down",
        "symbolic/team.py",
        "pose[0:3] + rot @ model.attach[:, i] + model.cable_length[i] * E3",
        "pose[0:3] + rot @ model.attach[:, i] - model.cable_length[i] * E3",
        (f"{TEAM}::test_vertical_references_are_the_rigid_body_6_and_its_rates",),
        "a team's paper references with each end-effector below its attachment point",
        ("team", 3),
    ),
    Mutation(
        "team_centroid_unrotated",
        "symbolic/team.py",
        "offset = bar_rotation(levels[0][3], levels[0][4]) @ mean",
        "offset = mean",
        (f"{TEAM}::test_centroid_offset_is_the_rotated_mean_point_and_its_rate",),
        "the swing feedback's centroid offset in the body frame, not the world's",
        TEAM3,
    ),
    Mutation(
        "team_swing_length_sign",
        "symbolic/team.py",
        "return ca.sum2(attach_pos - ee_pos) / n + (ca.sum1(model.cable_length) / n) * E3",
        "return ca.sum2(attach_pos - ee_pos) / n - (ca.sum1(model.cable_length) / n) * E3",
        (f"{TEAM}::test_team_swing_is_the_mean_offset_of_the_cables",),
        "a team's swing measured with the cables' length the wrong way",
        TEAM3,
    ),
    Mutation(
        "team_min_norm_cross_order",
        "symbolic/load_aware.py",
        "return ca.horzcat(*[force / n + ca.cross(mu, p) for p in spread])",
        "return ca.horzcat(*[force / n + ca.cross(p, mu) for p in spread])",
        (LA, TEAM),
        "the minimum-norm split's moment part with the cross product reversed",
        TEAM3,
    ),
    Mutation(
        "team_min_norm_centroid_moment",
        "symbolic/load_aware.py",
        "mu = k_inv @ (moment - ca.cross(centroid, force))",
        "mu = k_inv @ moment",
        (LA, TEAM),
        "the minimum-norm split's moment taken about the centre of mass, not the centroid",
        TEAM3,
    ),
    Mutation(
        "quad_lane_offset",
        "codegen/two_lane.py",
        'f"arg[{i}] ? arg[{i}][{j + lane * lane_in[i]}] : 0" for lane in range(lanes)',
        'f"arg[{i}] ? arg[{i}][{j + min(lane, 1) * lane_in[i]}] : 0" for lane in range(lanes)',
        (
            "tests/test_codegen.py::test_four_lane_quad_is_bit_identical_to_the_scalar_agent_four_times",
        ),
        "the quad's third and fourth lanes reading the second agent's inputs",
        TEAM3,
    ),
    Mutation(
        "rotation_xyz_order",
        "symbolic/rotations.py",
        "return rot_z(psi) @ rot_y(theta) @ rot_x(phi)",
        "return rot_x(phi) @ rot_y(theta) @ rot_z(psi)",
        (ROT, AM),
        "(1) composed in the wrong order (XYZ instead of ZYX)",
    ),
    Mutation(
        "body_rate_sign",
        "symbolic/rotations.py",
        "ca.horzcat(1, 0, -st), ca.horzcat(0, cp, sp * ct)",
        "ca.horzcat(1, 0, st), ca.horzcat(0, cp, sp * ct)",
        (AM, ROT),
        "W of (2) with a sign flipped",
    ),
    Mutation(
        "euler_rate_sign",
        "symbolic/rotations.py",
        "ca.horzcat(0, cp, -sp), ca.horzcat(0, sp / ct, cp / ct)",
        "ca.horzcat(0, cp, sp), ca.horzcat(0, sp / ct, cp / ct)",
        (ROT, AM),
        "T of (2) with a sign flipped",
    ),
    Mutation(
        "link_inertia_unrotated",
        "symbolic/arm.py",
        "out.append(rots[k] @ diag @ rots[k].T)",
        "out.append(diag)",
        (ARM, AM),
        "link inertia not rotated from its link frame into the body frame",
    ),
    Mutation(
        "com_from_distal_end",
        "symbolic/arm.py",
        "return [p[k] + arm.com_fraction[k] * (p[k + 1] - p[k]) for k in range(3)]",
        "return [p[k + 1] + arm.com_fraction[k] * (p[k] - p[k + 1]) for k in range(3)]",
        (ARM, AM),
        "centre of mass measured from the wrong end of its link",
    ),
    Mutation(
        "joint_axis_not_turned",
        "symbolic/arm.py",
        "axis_y = rot_z(eta[0]) @ ca.DM([0.0, 1.0, 0.0])",
        "axis_y = ca.DM([0.0, 1.0, 0.0])",
        (ARM, AM),
        "joints 2-3 angular Jacobian about body y, not turned by joint 1",
    ),
    Mutation(
        "link3_rotation_skips_joint2",
        "symbolic/arm.py",
        "r3 = r2 @ rot_y(eta[2])",
        "r3 = r1 @ rot_y(eta[2])",
        (ARM, AM),
        "link 3 rotated by joint 1 and 3 only (wrong chain)",
    ),
    Mutation(
        "christoffel_indices_swapped",
        "symbolic/arm.py",
        "0.5 * (dmk[k][i, j] + dmk[j][i, k] - dmk[i][j, k])",
        "0.5 * (dmk[k][i, j] + dmk[i][j, k] - dmk[j][i, k])",
        (ARM,),
        "Christoffel symbols with two indices swapped",
    ),
    Mutation(
        "slotine_li_inertia_unrotated",
        "symbolic/arm.py",
        "return rot @ (diag @ (rot.T @ v))  # I_k v, evaluated in the link frame",
        "return diag @ v",
        (ARM, LYAP),
        "controller's Newton-Euler model: link inertia not rotated",
    ),
    Mutation(
        "slotine_li_gyroscopic_dropped",
        "symbolic/arm.py",
        "moment = inertia_times(alpha) + ca.cross(jw @ sd, inertia_times(jw @ sr))",
        "moment = inertia_times(alpha)",
        (ARM, LYAP),
        "controller's Newton-Euler model without the gyroscopic term",
    ),
    Mutation(
        "fixed_base_tip_force_sign",
        "symbolic/arm.py",
        "return ca.jacobian(ee_position_body(eta, arm), eta).T @ force_body",
        "return -ca.jacobian(ee_position_body(eta, arm), eta).T @ force_body",
        (ARM, LYAP),
        "(5)'s J^T T_L with the wrong sign",
    ),
    Mutation(
        "ee_rotation_transposed",
        "symbolic/aerial_manipulator.py",
        "return zeta + rotation_matrix(euler) @ arm_mod.ee_position_body(eta, arm)",
        "return zeta + rotation_matrix(euler).T @ arm_mod.ee_position_body(eta, arm)",
        (AM, CTRL),
        "end-effector rotated with R^T (wrong frame)",
    ),
    Mutation(
        "hamel_coriolis_halved",
        "symbolic/aerial_manipulator.py",
        "+ 2 * ca.cross(sw, c_rel)",
        "+ ca.cross(sw, c_rel)",
        (AM,),
        "Coriolis term of the links' accelerations halved (Hamel form)",
    ),
    Mutation(
        "hamel_body_gyroscopic_dropped",
        "symbolic/aerial_manipulator.py",
        "b_w = ca.cross(sw, j_uav @ sw)",
        "b_w = ca.SX.zeros(3)",
        (AM,),
        "the quadrotor body's gyroscopic term dropped (Hamel form)",
    ),
    Mutation(
        "wind_not_rotated",
        "symbolic/aerial_manipulator.py",
        "f_b += rot.T @ force_uav",
        "f_b += force_uav",
        (AM,),
        "world-frame wind added in the body frame",
    ),
    Mutation(
        "body_torque_as_euler_torque",
        "symbolic/aerial_manipulator.py",
        "body_rate_matrix(euler).T @ torque, joint_torque)",
        "torque, joint_torque)",
        (AM,),
        "body torques used as Euler-angle generalised forces (Lagrangian)",
    ),
    Mutation(
        "cable_acts_at_last_com",
        "symbolic/aerial_manipulator.py",
        "tau_b += ca.cross(ee, fe)",
        "tau_b += ca.cross(coms[2], fe)",
        (AM, BAL),
        "cable force's moment taken at link 3's centre of mass, not the end-effector",
    ),
    Mutation(
        "desired_ee2_uses_cable1",
        "symbolic/load.py",
        "return centre - half + cable_length_1 * E3, centre + half + cable_length_2 * E3",
        "return centre - half + cable_length_1 * E3, centre + half + cable_length_1 * E3",
        (LOAD, BAL),
        "agent 2's desired end-effector (6) with cable 1's length",
    ),
    Mutation(
        "pose_ee2_uses_cable1",
        "symbolic/load.py",
        "z_2 = p_ee_2[2] - cable_length_2 * ca.sqrt(1 - cos_2**2)",
        "z_2 = p_ee_2[2] - cable_length_1 * ca.sqrt(1 - cos_2**2)",
        (LOAD, BAL),
        "agent 2's attach point (7)-(9) with cable 1's length",
    ),
    Mutation(
        "tension_whole_weight",
        "symbolic/load.py",
        "return load_mass * gravity * p / (2 * p[2])",
        "return load_mass * gravity * p / p[2]",
        (LOAD, BAL),
        "(10): each cable carries the whole weight",
    ),
    Mutation(
        "cable_pushes",
        "symbolic/closed_loop.py",
        'ctl["cable_force_ee"] = -tension',
        'ctl["cable_force_ee"] = tension',
        (BAL,),
        "the cable pushes the end-effector instead of pulling it",
    ),
    Mutation(
        "tension_from_cable1",
        "symbolic/closed_loop.py",
        "load_mod.cable_tension(p_ee[i], attach[i], load.mass, gravity)",
        "load_mod.cable_tension(p_ee[i], attach[0], load.mass, gravity)",
        (BAL,),
        "both cables pull towards attach point 1",
    ),
    Mutation(
        "joint_limit_sign",
        "symbolic/nsb.py",
        "(h_hi * (target_hi - eta) + h_lo * (target_lo - eta))",
        "(h_hi * (eta - target_hi) + h_lo * (eta - target_lo))",
        (CTRL, BAL),
        "joint-limit subtask pushes towards the limit",
    ),
    Mutation(
        "obstacle_sign",
        "symbolic/nsb.py",
        "gains.obstacle_gain * (gains.activation_radius - dist)",
        "gains.obstacle_gain * (dist - gains.activation_radius)",
        (CTRL,),
        "obstacle subtask pulls towards the obstacle",
    ),
    Mutation(
        "rest_posture_sign",
        "symbolic/nsb.py",
        "rest = gains.rest_posture - ca.vertcat(q_c[3], eta)",
        "rest = ca.vertcat(q_c[3], eta) - gains.rest_posture",
        (CTRL,),
        "rest-posture subtask drives away from rest",
    ),
    Mutation(
        "null_space_projector_sign",
        "symbolic/nsb.py",
        "return v - jc_pinv(jc @ v)",
        "return v + jc_pinv(jc @ v)",
        (CTRL,),
        "N1 = I + J^+ J: subtasks disturb the main task",
    ),
    Mutation(
        "nsb_yaw_in_roll_slot",
        "symbolic/nsb.py",
        "return ca.vertcat(q_c[0:3], 0, 0, q_c[3], q_c[4:7])",
        "return ca.vertcat(q_c[0:3], q_c[3], 0, 0, q_c[4:7])",
        (CTRL,),
        "the NSB's level vehicle takes the yaw as roll (index slip)",
    ),
    Mutation(
        "c2_for_c1",
        "symbolic/backstepping.py",
        "e2 = zeta_dot - zeta_dot_d + c1 * e1",
        "e2 = zeta_dot - zeta_dot_d + c2 * e1",
        (LYAP,),
        "c2 used where c1 belongs in e2 (backstepping)",
    ),
    Mutation(
        "c4_for_c3",
        "symbolic/backstepping.py",
        "e_b = euler_rate - att_dot_d + c_a * e_a",
        "e_b = euler_rate - att_dot_d + c_b * e_a",
        (LYAP,),
        "c4 (c6, c8) used where c3 (c5, c7) belongs (attitude backstepping)",
    ),
    Mutation(
        "mass_adaptation_sign",
        "symbolic/backstepping.py",
        "-gains.gamma_m * ca.dot(e2, f_bar)",
        "gains.gamma_m * ca.dot(e2, f_bar)",
        (LYAP,),
        "(19): m_hat adapts with the wrong sign",
    ),
    Mutation(
        "roll_command_sign",
        "symbolic/backstepping.py",
        "phi_d = ca.asin((u[0] * s - u[1] * c) / f)",
        "phi_d = ca.asin((u[1] * c - u[0] * s) / f)",
        (CTRL,),
        "desired roll from the thrust vector with the wrong sign",
    ),
    Mutation(
        "slotine_li_reference_sign",
        "symbolic/arm_control.py",
        "eta_ddot_r = eta_ddot_d - lam * (eta_dot - eta_dot_d)",
        "eta_ddot_r = eta_ddot_d + lam * (eta_dot - eta_dot_d)",
        (LYAP,),
        "Slotine-Li reference acceleration with the wrong sign",
    ),
    Mutation(
        "tip_load_upwards",
        "symbolic/arm_control.py",
        "return -up_body",
        "return up_body",
        (LYAP,),
        "the tip load's regressor pulls up",
    ),
    Mutation(
        "gyro_coupling_sign",
        "symbolic/quadrotor.py",
        "((iz - ix) * p * r + torque[1] + torque_ext[1]) / iy",
        "((ix - iz) * p * r + torque[1] + torque_ext[1]) / iy",
        (AM, LYAP),
        "(4): pitch gyroscopic coupling with the wrong sign",
    ),
    Mutation(
        "lyapunov_mass_term",
        "symbolic/lyapunov.py",
        "v += m_t**2 / (gains.gamma_m * truth.mass)",
        "v += m_t**2 / gains.gamma_m",
        (LYAP,),
        "(21): mass-error term without its 1/m",
    ),
    Mutation(
        "command_filter_antidamped",
        "symbolic/controller.py",
        "phi_f_ddot = w**2 * (phi_raw - phi_f) - 2 * z * w * phi_f_dot",
        "phi_f_ddot = w**2 * (phi_raw - phi_f) + 2 * z * w * phi_f_dot",
        (LYAP, BAL),
        "roll command filter with negative damping",
    ),
    # the swinging payload
    Mutation(
        "payload_cable_pushes",
        "symbolic/payload.py",
        "force = ca.horzcat(*[tension[i] * dirs[:, i] for i in range(model.n_cables)])",
        "force = ca.horzcat(*[-tension[i] * dirs[:, i] for i in range(model.n_cables)])",
        (PAY, SW),
        "the cables push the payload away from the end-effectors",
    ),
    Mutation(
        "payload_torque_in_world_frame",
        "symbolic/payload.py",
        "torque_body += ca.cross(model.attach[:, i], rot.T @ force_payload[:, i])",
        "torque_body += ca.cross(model.attach[:, i], force_payload[:, i])",
        (PAY, SW),
        "cable moments from world-frame forces at body-frame arms",
    ),
    Mutation(
        "quaternion_space_rate",
        "symbolic/payload.py",
        "w * omega_body + ca.cross(u, omega_body)",
        "w * omega_body - ca.cross(u, omega_body)",
        (PAY,),
        "quaternion driven by the body rate as if it were the world rate",
    ),
    Mutation(
        "damper_pushes",
        "symbolic/payload.py",
        "pull = ca.fmax(model.stiffness[i] * s + model.damping[i] * s_dot, 0)",
        "pull = model.stiffness[i] * s + model.damping[i] * s_dot",
        (PAY,),
        "a taut cable's damper pushes while it shortens",
    ),
    Mutation(
        "payload_inertia_not_scaled",
        "codegen/closed_loop.py",
        "ca.repmat(payload[1:7], 1, n) * ca.repmat(ratio, 6, 1)",
        "ca.repmat(payload[1:7], 1, n)",
        (SW,),
        "the load-mass step leaves the payload's inertia as it was",
    ),
    # the wiring from parameter vectors to the symbolic model (codegen/)
    Mutation(
        "unpack_c1_as_c2",
        "codegen/unpack.py",
        'c1=CTRL.get_xyz(ctrl, "c1")',
        'c1=CTRL.get_xyz(ctrl, "c2")',
        (LYAP,),
        "the controller reads c2 for c1 from its parameter vector",
    ),
    Mutation(
        "unpack_cable_1_as_2",
        "codegen/unpack.py",
        'cable_length_1=LOAD.get(vec, "cable_length_1")',
        'cable_length_1=LOAD.get(vec, "cable_length_2")',
        (LOAD, BAL),
        "cable 1's length read from cable 2's field",
    ),
    Mutation(
        "mass_step_inverted",
        "codegen/closed_loop.py",
        't >= events[EVENTS.index("load_mass_step_time")],\n        ca.repmat(events[EVENTS.index("load_mass_after")], 1, n)',
        't < events[EVENTS.index("load_mass_step_time")],\n        ca.repmat(events[EVENTS.index("load_mass_after")], 1, n)',
        (BAL,),
        "the load-mass step in effect before its time instead of after",
    ),
    Mutation(
        "load_aware_moment_sign",
        "symbolic/load_aware.py",
        "t1 = (s2 * force + ca.cross(d, moment)) / (s2 - s1)",
        "t1 = (s2 * force - ca.cross(d, moment)) / (s2 - s1)",
        (LA,),
        "the cables' moment about the bar's centre with the wrong sign",
    ),
    Mutation(
        "load_aware_lever_rule_swapped",
        "symbolic/load_aware.py",
        "t1 = (s2 * force + ca.cross(d, moment)) / (s2 - s1)",
        "t1 = (-s1 * force + ca.cross(d, moment)) / (s2 - s1)",
        (LA,),
        "the axial force shared with the lever arms swapped (unequal arms)",
    ),
    Mutation(
        "load_aware_gyroscopic_dropped",
        "symbolic/load_aware.py",
        "moment = rot @ (model.inertia @ wd_b + ca.cross(w_b, model.inertia @ w_b))",
        "moment = rot @ (model.inertia @ wd_b)",
        (LA,),
        "Euler's equation of the payload without its gyroscopic term",
    ),
    Mutation(
        "load_aware_no_stretch",
        "symbolic/load_aware.py",
        "reach = model.cable_length[i] + pull / model.stiffness[i]",
        "reach = model.cable_length[i]",
        (LA,),
        "the cables' stretch under tension left out of the references",
    ),
    Mutation(
        "load_aware_beta_rate_sign",
        "symbolic/load_aware.py",
        "return rate[0] * E3 - rate[1] * axis_y",
        "return rate[0] * E3 + rate[1] * axis_y",
        (LA,),
        "the bar's pitch rate with the wrong sign in its angular velocity",
    ),
    Mutation(
        "load_aware_gravity_dropped",
        "symbolic/load_aware.py",
        "force = model.mass * (accel + gravity * E3)",
        "force = model.mass * accel + gravity * E3",
        (LA,),
        "the payload's weight not scaled by its mass in the required force",
    ),
    Mutation(
        "swing_feedback_velocity_sign",
        "symbolic/load_aware.py",
        "+ gains.velocity * (levels[1][0:3] - payload_velocity)",
        "+ gains.velocity * (payload_velocity - levels[1][0:3])",
        (LA,),
        "the swing feedback's velocity error with the wrong sign",
    ),
    Mutation(
        "swing_feedback_filter_rate_unused",
        "symbolic/load_aware.py",
        'ref["v"] = ref["v"] + c_dot + d_dot',
        'ref["v"] = ref["v"] + d_dot',
        (LA,),
        "the correction added to the references' position but not to their rates",
    ),
    Mutation(
        "load_aware_jerk_level_skipped",
        "symbolic/load_aware.py",
        "a = ca.jtimes(v, ca.vertcat(*levels[:4]), ca.vertcat(*levels[1:5]))",
        "a = ca.jtimes(v, ca.vertcat(*levels[:3]), ca.vertcat(*levels[1:4]))",
        (LA,),
        "the reference's acceleration missing its dependence on the payload's jerk",
    ),
    Mutation(
        "projection_cuts_inward_rate",
        "symbolic/projection.py",
        "cut = c_lo * ca.fmin(rate, 0) + c_hi * ca.fmax(rate, 0)",
        "cut = c_lo * ca.fmax(rate, 0) + c_hi * ca.fmin(rate, 0)",
        (PROJ,),
        "projection cuts the rate that points back into the box, not the one leaving it",
    ),
    Mutation(
        "projection_ignores_flag",
        "symbolic/projection.py",
        "return rate - bounds.enabled * cut",
        "return rate - cut",
        (PROJ, LYAP),
        "projection acts with the flag off: the paper's laws changed",
    ),
    Mutation(
        "projection_layer_from_lower_bound_only",
        "symbolic/projection.py",
        "width = bounds.layer_fraction * (bounds.upper - bounds.lower)",
        "width = bounds.layer_fraction * bounds.upper",
        (PROJ,),
        "the layer width from the wrong span",
    ),
    Mutation(
        "projection_vdot_term_sign",
        "symbolic/projection.py",
        "return ca.sum1(weight * (true_value - estimate) * (rate - projected))",
        "return ca.sum1(weight * (estimate - true_value) * (rate - projected))",
        (PROJ, LYAP),
        "the projection's share of V_dot with its sign flipped",
    ),
    Mutation(
        "projection_vdot_weight_inertia_missing",
        "symbolic/closed_loop.py",
        "1 / (gains.gamma_inertia * truth.inertia),",
        "1 / gains.gamma_inertia,",
        (PROJ, LYAP),
        "the inertia estimates' weight in V without the inertia",
    ),
    Mutation(
        "geometric_cable_loop_sign",
        "symbolic/geometric.py",
        "angular = -k_q * e_q - k_w * e_w - ca.dot(q, w_d) * q_d_dot - qh @ (qh @ w_d_dot)",
        "angular = k_q * e_q - k_w * e_w - ca.dot(q, w_d) * q_d_dot - qh @ (qh @ w_d_dot)",
        (GEO,),
        "the cable-direction loop pushes the cable away from its desired direction",
    ),
    Mutation(
        "geometric_tension_not_projected",
        "symbolic/geometric.py",
        "parallel = q * ca.dot(q, mass * a + force) + mass * length * ca.sumsqr(w) * q",
        "parallel = q * ca.dot(q, mass * a) + force + mass * length * ca.sumsqr(w) * q",
        (GEO,),
        "the desired cable force added whole, not its part along the measured cable",
    ),
    Mutation(
        "geometric_vertical_moved_mass",
        "symbolic/geometric.py",
        "moved = ca.vertcat(model.mass, model.mass, model.mass + ca.sum1(vehicle_mass))",
        "moved = ca.vertcat(model.mass, model.mass, model.mass)",
        (GEO,),
        "the vertical payload loop scaled by the payload's mass alone",
    ),
    Mutation(
        "geometric_attitude_error_sign",
        "symbolic/geometric.py",
        "return 0.5 * vee(rot_d.T @ rot - rot.T @ rot_d)",
        "return 0.5 * vee(rot.T @ rot_d - rot_d.T @ rot)",
        (GEO,),
        "the SO(3) attitude error with its sign flipped",
    ),
    Mutation(
        "swing_rate_feedback_sign",
        "symbolic/load_aware.py",
        "d_ddot = gains.swing_rate * swing_rate - ws**2 * d - 2 * ws * d_dot",
        "d_ddot = -gains.swing_rate * swing_rate - ws**2 * d - 2 * ws * d_dot",
        (LA,),
        "the swing-rate correction accelerates the end-effector against the swing",
    ),
    Mutation(
        "swing_rate_correction_rate_unused",
        "symbolic/load_aware.py",
        'ref["p"] = ref["p"] + c + d',
        'ref["p"] = ref["p"] + c',
        (LA,),
        "the swing-rate correction in the references' rates but not in their position",
    ),
    Mutation(
        "cable_direction_rate_sign",
        "symbolic/load_measurement.py",
        "return ee_pos + length * direction, ee_vel + length * direction_rate",
        "return ee_pos + length * direction, ee_vel - length * direction_rate",
        (MEAS,),
        "the attachment point's velocity from its cable's rate with the sign flipped",
    ),
    Mutation(
        "delay_reads_the_reading",
        "symbolic/load_measurement.py",
        "return on * lag_state + (1 - on) * measured, rate",
        "return measured, rate",
        (MEAS,),
        "the lag integrated but the feedback reading the undelayed measurement",
    ),
    Mutation(
        "cable_length_unstretched",
        "codegen/unpack.py",
        'share = LOAD_AWARE.get(vec, "mass") * g / N_CABLES',
        "share = 0 * g",
        (MEAS,),
        "the cable-direction source at the unstretched length",
    ),
    Mutation(
        "marker_velocity_error_from_position_rows",
        "symbolic/load_measurement.py",
        "marker_vel = attach_vel[:, i] + noise[3:6, i]",
        "marker_vel = attach_vel[:, i] + noise[0:3, i]",
        (MEAS,),
        "the markers' velocity error taken from their position error's rows",
    ),
    Mutation(
        "tilt_offset_added",
        "symbolic/load_aware.py",
        "p = target if offset is None else target - offset",
        "p = target if offset is None else target + offset",
        (AGENT, LYAP),
        "the tilt-aware reference moved the way the tilt already moves the end-effector",
    ),
    Mutation(
        "tilt_thrust_without_gravity",
        "symbolic/load_aware.py",
        "_, phi, theta = thrust_and_attitude(accel + gravity * E3, yaw)",
        "_, phi, theta = thrust_and_attitude(accel + E3, yaw)",
        (AGENT,),
        "the feedforward tilt from the acceleration plus a unit vertical, not gravity",
    ),
    Mutation(
        "collocated_path_takes_the_vehicles_x",
        "symbolic/nsb.py",
        "COLLOCATED = [2, 4, 5, 6]",
        "COLLOCATED = [0, 4, 5, 6]",
        (AGENT,),
        "the collocated path moving the vehicle along x instead of its height",
    ),
    Mutation(
        "collocated_part_not_taken_from_the_main_task",
        "symbolic/nsb.py",
        "v_main = jc_pinv(v_d - realised + gains.main_gain * e_main) + by_arm",
        "v_main = jc_pinv(v_d + gains.main_gain * e_main) + by_arm",
        (AGENT,),
        "the collocated part realised twice: by the joints and again by the minimum-norm split",
    ),
    Mutation(
        "joint_1_reaction_sign",
        "symbolic/controller.py",
        "reaction = ca.vertcat(-ca.sin(eta1) * tau[1], ca.cos(eta1) * tau[1], tau[0])",
        "reaction = ca.vertcat(-ca.sin(eta1) * tau[1], ca.cos(eta1) * tau[1], -tau[0])",
        (AGENT,),
        "joint 1's reaction doubled instead of cancelled",
    ),
    Mutation(
        "dead_zone_groups_swapped",
        "symbolic/controller.py",
        "weights = ca.vertcat(w_pos, *w_att, *w_att, w_pos, w_pos, w_pos, *w_att, *([w_arm] * 4))",
        "weights = ca.vertcat(w_pos, *w_att, *w_att, w_arm, w_arm, w_arm, *w_att, *([w_pos] * 4))",
        (AGENT,),
        "the force estimates switched by the arm's dead zone and the arm's by the position's",
    ),
    Mutation(
        "residual_swing_from_the_wrong_side",
        "symbolic/load_aware.py",
        "return ca.horzcat(*[ee_pos[:, i] - r for i, r in enumerate(reach)])",
        "return ca.horzcat(*[ee_pos[:, i] + r for i, r in enumerate(reach)])",
        (AGENT,),
        "the planned attachment points above the end-effectors instead of below",
    ),
    Mutation(
        "zoh_reference_filter_not_advanced",
        "codegen/closed_loop.py",
        "        xc_step[block] = c[4]\n",
        "        xc_step[block] = 0 * c[4]\n",
        (AGENT,),
        "the sampled load-aware controller's correction filter left still",
    ),
    Mutation(
        "measured_top_ignored",
        "symbolic/load_aware.py",
        "v_top = v_top + gains.measured_top * (measured - v_top)",
        "v_top = v_top + 0 * gains.measured_top * (measured - v_top)",
        (AGENT,),
        "the swing rate against the reference's top whatever the option says",
    ),
    Mutation(
        "geometric_direction_feedforward_dropped",
        "symbolic/geometric.py",
        "angular = -k_q * e_q - k_w * e_w - ca.dot(q, w_d) * q_d_dot - qh @ (qh @ w_d_dot)",
        "angular = -k_q * e_q - k_w * e_w",
        (GEO,),
        "the desired cable direction's rates left out of the direction loop",
    ),
    Mutation(
        "geometric_ik_other_elbow",
        "symbolic/geometric.py",
        "eta3 = -ca.acos(ca.fmin(ca.fmax(cos3, -edge), edge))",
        "eta3 = ca.acos(ca.fmin(ca.fmax(cos3, -edge), edge))",
        (GEO,),
        "the inverse kinematics on the other elbow than the rest posture's",
    ),
    Mutation(
        "cable_lead_ignored",
        "symbolic/load_aware.py",
        "forces = lead * forces + (1 - lead) * still",
        "forces = forces + 0 * lead * still",
        (AGENT,),
        "the references' cables leading the payload whatever cable_lead says",
    ),
    Mutation(
        "geometric_ik_to_the_reach_limit",
        "symbolic/geometric.py",
        "edge = ca.cos(1e-3)",
        "edge = 1.0",
        ("tests/test_codegen.py",),
        "a target out of the arm's reach makes the joints' reference rates infinite",
    ),
    Mutation(
        "metrics_recovery_at_first_exit",
        "runtime/metrics.py",
        "float(t[above[-1]] - t_step + (t[1] - t[0]))",
        "float(t[above[0]] - t_step + (t[1] - t[0]))",
        (METRIC,),
        "the recovery time taken at the first exit from the band, not the last",
    ),
    Mutation(
        "metrics_settle_time_ignored",
        "runtime/metrics.py",
        "    settled = t >= sc.simulation.settle_time_s\n    m = {",
        "    settled = t >= 0.0 * sc.simulation.settle_time_s\n    m = {",
        (METRIC,),
        "the settled window starting at t = 0",
    ),
    Mutation(
        "metrics_rms_as_mean_magnitude",
        "runtime/metrics.py",
        'return {"rms_m": float(np.sqrt(np.mean(err**2))), "max_m": float(err.max())}',
        'return {"rms_m": float(np.mean(np.abs(err))), "max_m": float(err.max())}',
        (METRIC,),
        "the RMS error computed as a mean magnitude",
    ),
    Mutation(
        "metrics_tilt_includes_yaw",
        "runtime/metrics.py",
        'm["max_roll_pitch_rad"] = float(np.abs(s["uav_euler"][..., :2]).max())',
        'm["max_roll_pitch_rad"] = float(np.abs(s["uav_euler"][..., :3]).max())',
        (METRIC,),
        "the largest roll or pitch counting the yaw",
    ),
    Mutation(
        "metrics_tension_horizontal",
        "runtime/metrics.py",
        'float(s["tension"][..., 2].min()) if sc.plant',
        'float(s["tension"][..., 0].min()) if sc.plant',
        (METRIC,),
        "the smallest cable tension read from its x part",
    ),
    Mutation(
        "metrics_distance_mean",
        "runtime/metrics.py",
        '"min_distance_m": [float(v) for v in dist.min(axis=0)],',
        '"min_distance_m": [float(v) for v in dist.mean(axis=0)],',
        (METRIC,),
        "the closest obstacle distance as a mean",
    ),
    Mutation(
        "metrics_active_time_in_samples",
        "runtime/metrics.py",
        "float(v) for v in active.sum(axis=0) * (t[1] - t[0] if t.size > 1 else 0)",
        "float(v) for v in active.sum(axis=0) * 1.0",
        (METRIC,),
        "the obstacle task's active time counted in samples, not seconds",
    ),
    Mutation(
        "metrics_slack_events_on_tightening",
        "runtime/metrics.py",
        "events = [int(v) for v in (taut[:-1] & ~taut[1:]).sum(axis=0)]",
        "events = [int(v) for v in (~taut[:-1] & taut[1:]).sum(axis=0)]",
        (METRIC,),
        "slack events counted when a cable tightens",
    ),
    Mutation(
        "metrics_residual_swing_is_the_swing",
        "runtime/metrics.py",
        '"residual_rms_after_settle_m": rms(residual),',
        '"residual_rms_after_settle_m": rms(swing),',
        (METRIC,),
        "the residual swing's RMS taken of the raw swing",
    ),
    Mutation(
        "criterion_peak_against_rms",
        "runtime/metrics.py",
        '"load_error_max_m": None if lp["max_m"] is None else lp["max_m"] <= c.load_error_max_m,',
        '"load_error_max_m": None if lp["max_m"] is None else lp["rms_m"] <= c.load_error_max_m,',
        (METRIC,),
        "the peak bound checked against the RMS error",
    ),
    Mutation(
        "criterion_recovery_ignores_the_end",
        "runtime/metrics.py",
        'if lp["recovery_time_s"] <= bound_s and not lp["outside_band_at_end"]:',
        'if lp["recovery_time_s"] <= bound_s:',
        (METRIC,),
        "a run that ends outside the band counted as recovered",
    ),
    Mutation(
        "noise_channels_interleaved",
        "runtime/flight.py",
        "std = np.repeat([n.position_std_m, n.angle_std_rad, n.joint_std_rad], 3)",
        "std = np.tile([n.position_std_m, n.angle_std_rad, n.joint_std_rad], 3)",
        (METRIC,),
        "the measurement noise's standard deviations on the wrong channels",
    ),
    Mutation(
        "geometry_bar_ends_swapped",
        "runtime/geometry.py",
        "return np.stack([load_pos - 0.5 * length * d, load_pos + 0.5 * length * d], axis=1)",
        "return np.stack([load_pos + 0.5 * length * d, load_pos - 0.5 * length * d], axis=1)",
        (METRIC,),
        "the drawn bar's ends swapped between the cables",
    ),
    Mutation(
        "geometry_quaternion_transposed",
        "runtime/geometry.py",
        "np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),",
        "np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], -1),",
        (METRIC,),
        "the drawn team payload's rotation partly transposed",
    ),
    Mutation(
        "campaign_scale_added",
        "runtime/campaign/file.py",
        'v = np.asarray(current, float) * rng.uniform(spec["low"], spec["high"])',
        'v = np.asarray(current, float) + rng.uniform(spec["low"], spec["high"])',
        (METRIC,),
        "a scale draw added to the value instead of multiplying it",
    ),
    Mutation(
        "team_box_moments_swapped",
        "runtime/team.py",
        "moments = m / 12 * np.array([ly**2 + lz**2, lx**2 + lz**2, lx**2 + ly**2])",
        "moments = m / 12 * np.array([lx**2 + lz**2, ly**2 + lz**2, lx**2 + ly**2])",
        (KINDS,),
        "a plate's or box's x and y moments swapped",
    ),
    Mutation(
        "team_triangle_lamina_doubled",
        "runtime/team.py",
        "flat = m * a**2 / 24  # a thin equilateral triangle about its centroid",
        "flat = m * a**2 / 12  # a thin equilateral triangle about its centroid",
        (KINDS,),
        "the triangle's lamina moment twice too large",
    ),
    Mutation(
        "team_bar_radius_term",
        "runtime/team.py",
        "side = m * (3 * r**2 + length**2) / 12",
        "side = m * (r**2 + length**2) / 12",
        (KINDS,),
        "the bar's transverse moment with the wrong radius term",
    ),
    Mutation(
        "team_offset_added",
        "runtime/team.py",
        "points = points - np.array(self.com_offset_m, float)",
        "points = points + np.array(self.com_offset_m, float)",
        (KINDS,),
        "the attachment points shifted towards the centre of mass's offset",
    ),
    Mutation(
        "team_per_cable_first_value",
        "runtime/team.py",
        "    return tuple(float(v) for v in values)\n",
        "    return (float(values[0]),) * n\n",
        (KINDS,),
        "every cable given the first cable's length, stiffness and damping",
    ),
    Mutation(
        "team_rest_mean_stretch",
        "runtime/team.py",
        "reach = np.array(payload.cable_length_m) + stretch",
        "reach = np.array(payload.cable_length_m) + stretch.mean()",
        (KINDS,),
        "every end-effector at the cables' mean stretch at rest",
    ),
)


def _copy_tree(dest: Path) -> None:
    """The tracked and untracked-but-not-ignored files of the repository, into ``dest``."""
    files = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"],
        cwd=ROOT, check=True, capture_output=True, text=True,
    ).stdout.split()  # fmt: skip
    for rel in files:
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def _run(cmd: list[str], cwd: Path, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def _generate(work: Path, out: str, team: tuple[str, int] | None = None) -> None:
    cmd = [sys.executable, "-m", "codegen", "--out", out]
    if team is not None:
        cmd += ["--kind", team[0], "--agents", str(team[1])]
    res = _run(cmd, work)
    if res.returncode:
        raise RuntimeError(f"codegen failed:\n{res.stderr[-2000:]}")


def _generated_sources(folder: Path) -> list[str]:
    """The C and headers that one codegen run writes: the library's and the packages'."""
    names = [p.name for p in folder.glob("*.c")]
    names += [p.relative_to(folder).as_posix() for p in folder.glob("package/*/*.[ch]")]
    return sorted(names)


def _same_c(a: Path, b: Path) -> bool:
    names = _generated_sources(a)
    return names == _generated_sources(b) and all(
        filecmp.cmp(a / n, b / n, shallow=False) for n in names
    )


_FAILED = re.compile(r"^(?:FAILED|ERROR) (\S+)", re.MULTILINE)


#: Folders whose mutations change no generated C (the runtime's own numbers).
PYTHON_ONLY = ("runtime/",)


def _pytest(m: Mutation, work: Path) -> tuple[str, str]:
    res = _run(
        [sys.executable, "-m", "pytest", "-x", "-q", "-rfE", "-p", "no:cacheprovider", *m.tests],
        work,
    )
    if res.returncode == 0:
        return "SURVIVED", f"{' '.join(m.tests)} pass"
    hit = _FAILED.search(res.stdout)
    return "KILLED", f"by {hit.group(1) if hit else 'pytest (exit ' + str(res.returncode) + ')'}"


def _clean_library(work: Path, baseline: Path, jobs: int, state: dict) -> None:
    """The unmutated library in ``work`` (after C mutations regenerated it), compiled."""
    if state.get("clean"):
        return
    if not _same_c(work / "generated", baseline):
        _generate(work, "generated")
    res = _run(["make", "--no-print-directory", "-s", f"-j{jobs}", "lib", "OPT=-O1"], work)
    if res.returncode:
        raise RuntimeError(f"the unmutated library does not compile:\n{res.stderr[-2000:]}")
    state["clean"] = True


def run_mutation(
    m: Mutation, work: Path, baseline: Path, jobs: int, state: dict | None = None
) -> tuple[str, str]:
    """Apply ``m`` in ``work``, regenerate, compile, test; return ``(status, detail)``."""
    state = {} if state is None else state
    path = work / m.file
    original = path.read_text()
    if original.count(m.old) != 1:
        return "BAD", f"the text to replace occurs {original.count(m.old)} times in {m.file}"
    if m.file.startswith(PYTHON_ONLY):
        _clean_library(work, baseline, jobs, state)
        path.write_text(original.replace(m.old, m.new))
        try:
            return _pytest(m, work)
        finally:
            path.write_text(original)
    state["clean"] = False
    team_baseline = None
    if m.team is not None:  # the team library before the bug, to compare with
        team_baseline = work / f"baseline-{m.team[0]}-n{m.team[1]}"
        if not team_baseline.exists():
            _generate(work, str(team_baseline), m.team)
    path.write_text(original.replace(m.old, m.new))
    try:
        _generate(work, "generated")
        if m.team is not None:
            kind, n = m.team
            folder = work / "generated" / "team" / f"{kind}-n{n}"
            _generate(work, str(folder), m.team)
            if _same_c(folder, team_baseline):
                return "NO EFFECT", "the generated C of the team library is unchanged"
        elif _same_c(work / "generated", baseline):
            return "NO EFFECT", "the generated C is unchanged"
        res = _run(["make", "--no-print-directory", "-s", f"-j{jobs}", "lib", "OPT=-O1"], work)
        if res.returncode:
            return "KILLED", "by the C compiler"
        return _pytest(m, work)
    finally:
        path.write_text(original)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(
        prog="python -m tests.mutate",
        description=plain_help(__doc__),
        formatter_class=HelpFormatter,
        epilog="exit codes: 0 every mutation killed; 1 one survived or had no effect; "
        "2 an unknown --only name",
    )
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run only these mutations")
    parser.add_argument("--list", action="store_true", help="list the mutations and exit")
    parser.add_argument("--jobs", type=int, default=2, help="parallel compile jobs")
    args = parser.parse_args(argv)
    chosen = [m for m in MUTATIONS if not args.only or m.name in args.only]
    if args.list or not chosen:
        for m in MUTATIONS:
            print(f"{m.name:32s} {m.file:34s} {m.why}")
        return 0 if chosen else 2
    rows, bad = [], 0
    with tempfile.TemporaryDirectory(prefix="acm-mutate-") as tmp:
        work = Path(tmp) / "repo"
        _copy_tree(work)
        _generate(work, "baseline")
        print(f"{len(chosen)} mutations in a scratch copy ({work})", flush=True)
        state: dict = {}
        for m in chosen:
            start = time.perf_counter()
            status, detail = run_mutation(m, work, work / "baseline", args.jobs, state)
            took = time.perf_counter() - start
            bad += status != "KILLED"
            rows.append((m, status, detail, took))
            print(f"  {status:9s} {m.name:32s} {detail}  ({took:.0f} s)", flush=True)
    print("\n| mutation | file | planted bug | result |\n| --- | --- | --- | --- |")
    for m, status, detail, _ in rows:
        print(f"| `{m.name}` | `{m.file}` | {m.why} | {status.lower()} {detail} |")
    print(f"\n{len(rows) - bad} of {len(rows)} killed")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
