"""The rigid payload on pull-only cables (``symbolic/payload.py``), end-effectors held.

Against what the code does not contain: SciPy's quaternion rotations, conservation of
momentum and energy, the statics of a bar on vertical cables ((10)), the textbook pendulum
and bifilar-pendulum frequencies, and the impulse-momentum balance of a drop.
"""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from runtime.scenario.plant_params import PayloadParams
from tests.random_model import anisotropic_inertia, vector

G = 9.81


def quat_wxyz(rot: Rotation) -> np.ndarray:
    x, y, z, w = rot.as_quat()
    return np.array([w, x, y, z])


class Payload:
    """The generated ``payload_dynamics`` with the end-effectors held at ``ee`` (3, N)."""

    def __init__(self, lib, params: PayloadParams, ee):
        self.f = lib.function("payload_dynamics")
        self.vec = vector(lib, "payload", params)
        self.ee = np.asfortranarray(ee)
        self.still = np.zeros_like(self.ee)

    def __call__(self, x):
        return self.f(x_payload=x, ee_pos=self.ee, ee_vel=self.still, payload=self.vec, world=[G])

    def energy(self, x):
        out = self(x)
        return out["kinetic_energy"][0] + out["potential_energy"][0] + out["cable_energy"][0]

    def rk4(self, x, dt, n, every=None):
        """``n`` RK4 steps; returns the final state and, with ``every``, the states seen."""
        seen = [x]
        for k in range(n):
            k1 = self(x)["x_dot"]
            k2 = self(x + 0.5 * dt * k1)["x_dot"]
            k3 = self(x + 0.5 * dt * k2)["x_dot"]
            k4 = self(x + dt * k3)["x_dot"]
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if every and (k + 1) % every == 0:
                seen.append(x)
        return x, np.array(seen)


def bar_at_rest(params: PayloadParams, pose_rot: Rotation, centre):
    """State and end-effectors of the payload hanging at rest: each end-effector straight
    above its attachment point by the cable's length plus its static stretch."""
    x = np.concatenate([centre, np.zeros(3), quat_wxyz(pose_rot), np.zeros(3)])
    r = pose_rot.as_matrix()
    attach = [np.asarray(centre) + r @ np.array(a) for a in params.attach_m]
    # vertical cables, parallel forces at points symmetric about the centre of mass: each
    # carries half the weight (10)
    stretch = [params.mass_kg * G / 2 / k for k in params.stiffness_n_m]
    ee = np.column_stack(
        [a + [0, 0, L + s] for a, L, s in zip(attach, params.cable_length_m, stretch, strict=True)]
    )
    return x, ee


def test_rotation_of_any_quaternion_is_scipys(lib, rng):
    f = lib.function("payload_dynamics")
    v = vector(lib, "payload", PayloadParams())
    for _ in range(100):
        rot = Rotation.random(random_state=rng)
        scale = rng.uniform(0.5, 2.0)  # not unit: the rotation is that of quat / |quat|
        x = np.concatenate([np.zeros(6), scale * quat_wxyz(rot), np.zeros(3)])
        out = f(x_payload=x, ee_pos=np.zeros((3, 2)), ee_vel=np.zeros((3, 2)), payload=v, world=[G])
        assert np.abs(out["rotation"] - rot.as_matrix()).max() <= 1e-14


def test_quaternion_rate_turns_at_the_body_rate(lib, rng):
    """R(quat + h quat_dot) - R(quat - h quat_dot) = 2 h R [omega]x, and |quat| is kept."""
    f = lib.function("payload_dynamics")
    v = vector(lib, "payload", PayloadParams())
    h = 1e-6
    for _ in range(30):
        omega = rng.normal(size=3)
        x = np.concatenate([np.zeros(6), quat_wxyz(Rotation.random(random_state=rng)), omega])
        kw = {"ee_pos": np.zeros((3, 2)), "ee_vel": np.zeros((3, 2)), "payload": v, "world": [G]}
        out = f(x_payload=x, **kw)
        q_dot = out["x_dot"][6:10]
        assert abs(q_dot @ x[6:10]) <= 1e-15  # d|quat|^2/dt = 0
        xp, xm = x.copy(), x.copy()
        xp[6:10] += h * q_dot
        xm[6:10] -= h * q_dot
        r_dot = (f(x_payload=xp, **kw)["rotation"] - f(x_payload=xm, **kw)["rotation"]) / (2 * h)
        w = out["rotation"].T @ r_dot
        assert np.abs(w - np.cross(np.eye(3), omega)).max() <= 1e-8  # [omega]x


def test_free_rigid_body_keeps_momentum_and_energy(lib, rng):
    """All cables slack: free fall (v_dot = -g e3 exactly), constant world angular momentum
    ``R J omega`` and kinetic energy for an anisotropic tensor with products of inertia
    (RK4, 1 ms, 2 s; tolerances 1e-9 relative)."""
    principal = np.diag(anisotropic_inertia(rng, 1e-3, 5e-3))
    axes = Rotation.random(random_state=rng).as_matrix()
    j = axes @ principal @ axes.T
    params = PayloadParams(
        mass_kg=0.3,
        inertia_kg_m2=(j[0, 0], j[1, 1], j[2, 2], j[0, 1], j[0, 2], j[1, 2]),
        cable_length_m=(100.0, 100.0),  # longer than any chord here: always slack
    )
    x0 = np.concatenate(
        [
            [0, 0, 5.0],
            [0.3, -0.2, 1.0],
            quat_wxyz(Rotation.random(random_state=rng)),
            [3.0, -5.0, 2.0],
        ]
    )
    body = Payload(lib, params, ee=np.zeros((3, 2)) + [[0], [0], [5.0]])
    out = body(x0)
    assert np.all(out["tension"] == 0) and np.all(out["taut"] == 0)
    assert np.abs(out["x_dot"][3:6] - [0, 0, -G]).max() <= 1e-15

    def momentum(x):
        r = body(x)["rotation"]
        return r @ j @ x[10:13]

    x, seen = body.rk4(x0, 1e-3, 2000, every=100)
    for s in seen:
        assert np.all(body(s)["tension"] == 0)
        assert np.abs(momentum(s) - momentum(x0)).max() <= 1e-9 * np.linalg.norm(momentum(x0))
        ke = body(s)["kinetic_energy"][0] - 0.5 * 0.3 * s[3:6] @ s[3:6]
        ke0 = body(x0)["kinetic_energy"][0] - 0.5 * 0.3 * x0[3:6] @ x0[3:6]
        assert abs(ke - ke0) <= 1e-9 * ke0
    assert abs(np.linalg.norm(x[6:10]) - 1) <= 1e-12


def test_hanging_at_rest_each_cable_carries_half_the_weight(lib, rng):
    """Tilted bar, unequal cables, unequal stiffness: at rest on vertical cables the payload is
    in equilibrium (x_dot = 0) and each tension equals (10)'s m g / 2 to 1e-6 N."""
    for _ in range(10):
        params = dataclasses.replace(
            PayloadParams(),
            mass_kg=float(rng.uniform(0.05, 0.4)),
            cable_length_m=tuple(rng.uniform(0.4, 0.8, 2)),
            stiffness_n_m=tuple(rng.uniform(8e3, 3e4, 2)),
        )
        rot = Rotation.from_euler("ZY", [rng.uniform(-np.pi, np.pi), rng.uniform(-0.4, 0.4)])
        x, ee = bar_at_rest(params, rot, rng.normal(size=3))
        out = Payload(lib, params, ee)(x)
        assert np.abs(out["tension"] - params.mass_kg * G / 2).max() <= 1e-6
        assert np.abs(out["x_dot"]).max() <= 1e-9
        assert np.all(out["taut"] == 1)
        # the force on the payload points from its attachment point up to the end-effector
        assert (
            np.abs(out["force_payload"] - [[0, 0], [0, 0], [1, 1]] * out["tension"]).max() <= 1e-9
        )


def linearised_frequencies(body: Payload, x0: np.ndarray) -> np.ndarray:
    """Angular frequencies [rad/s] of the payload's small oscillations about ``x0``.

    Central differences of the rate in 12 minimal coordinates (position, velocity, a small
    rotation ``quat0 (x) [1, dtheta/2]``, body rate); eigenvalues ``+-i omega``.
    """
    q0 = x0[6:10]

    def full(z):
        dq = Rotation.from_rotvec(z[6:9])
        q = quat_wxyz(Rotation.from_quat([*q0[1:], q0[0]]) * dq)
        return np.concatenate([x0[0:3] + z[0:3], x0[3:6] + z[3:6], q, x0[10:13] + z[9:12]])

    def rate(z):
        x = full(z)
        xd = body(x)["x_dot"]
        # the rotation's rate in the same coordinates: body rate (the quaternion follows)
        return np.concatenate([xd[0:3], xd[3:6], x[10:13], xd[10:13]])

    h = 1e-7
    a = np.zeros((12, 12))
    for k in range(12):
        dz = np.zeros(12)
        dz[k] = h
        a[:, k] = (rate(dz) - rate(-dz)) / (2 * h)
    return np.sort(np.abs(np.linalg.eigvals(a).imag))[::2]


@pytest.mark.parametrize("cable_m", [0.5, 0.8])
def test_small_oscillations_are_the_pendulum_and_bifilar_frequencies(lib, cable_m):
    """The bar on two vertical cables of length L, undamped: swinging along and across the bar
    at sqrt(g / L) (a parallelogram: the bar translates on a circle), twisting about the
    vertical at the bifilar pendulum's sqrt(m g D^2 / (4 L I_z)) (D between the cables; for
    the paper's bar sqrt(3 g / L) = 7.67 rad/s, 1.22 Hz); within 1 %. The remaining modes:
    spin about the bar's own axis (no restoring force, 0) and the stiff cable modes."""
    params = dataclasses.replace(
        PayloadParams(), cable_length_m=(cable_m, cable_m), damping_n_s_m=(0.0, 0.0)
    )
    x0, ee = bar_at_rest(params, Rotation.from_euler("Z", 0.7), [1.0, -2.0, 3.0])
    freqs = linearised_frequencies(Payload(lib, params, ee), x0)
    swing = np.sqrt(G / cable_m)
    izz = params.inertia_kg_m2[2]
    twist = np.sqrt(params.mass_kg * G * 2.0**2 / (4 * cable_m * izz))
    low = freqs[freqs < 50.0]
    assert low.size == 4  # spin (0), along, across, twist
    assert low[0] <= 1e-3
    assert np.abs(low[1:3] / swing - 1).max() <= 0.01
    assert abs(low[3] / twist - 1) <= 0.01
    assert freqs[freqs >= 50.0].min() > 100.0  # the stiff cable modes are far above


def test_energy_is_conserved_through_slack_and_taut_phases(lib):
    """Undamped cables, the bar thrown up and sideways from rest: its cables go slack, catch
    and bounce repeatedly (30 switches); total energy (kinetic + gravity + spring) stays
    within 1e-4 of its value (RK4, 0.1 ms, 1 s; measured 1.7e-5 relative, the error of the
    steps across the kinks; 3e-3 at 1 ms) -- a switch creates no energy."""
    params = dataclasses.replace(PayloadParams(), damping_n_s_m=(0.0, 0.0))
    x0, ee = bar_at_rest(params, Rotation.from_euler("Z", 0.3), [0.0, 0.0, 1.0])
    x0[3:6] = [0.2, -0.1, 1.2]  # up: both cables go slack
    x0[10:13] = [0.0, 0.4, 1.5]
    body = Payload(lib, params, ee)
    e0 = body.energy(x0)
    _, seen = body.rk4(x0, 1e-4, 10000, every=10)
    taut = np.array([body(s)["taut"] for s in seen])
    switches = np.abs(np.diff(taut, axis=0)).sum()
    assert taut[0].all() and not taut[100].any() and switches >= 4  # slack, then catches
    drift = max(abs(body.energy(s) - e0) for s in seen)
    assert drift <= 1e-4 * abs(e0)


@pytest.mark.parametrize("damped", [False, True], ids=["elastic", "damped"])
def test_drop_and_catch(lib, damped):
    """Released 3 cm above its taut length: free fall while slack (tension 0, v = -g t), then
    the cables catch it and throw it back up. Undamped: the impulse of tensions minus weight
    over the catch equals the momentum change (trapezoidal rule over 0.05 ms samples; its
    error at the two kinks where a cable tightens and slackens is about k |s_dot| dt^2 / 8
    each, 7e-6 N s together here: bound 1e-5 N s on an impulse of 0.15 N s) and it leaves at
    the energy it arrived with (1e-5 relative, measured 1.8e-6: the integration error at the
    kinks; it rebounds elastically).
    Damped: it leaves slower, and no cable ever pushes."""
    params = PayloadParams()
    if not damped:
        params = dataclasses.replace(params, damping_n_s_m=(0.0, 0.0))
    x0, ee = bar_at_rest(params, Rotation.identity(), [0.0, 0.0, 1.0])
    x0[2] += 0.03 + params.mass_kg * G / 2 / params.stiffness_n_m[0]  # cables 3 cm slack
    body = Payload(lib, params, ee)
    dt = 5e-5
    _, seen = body.rk4(x0, dt, 3000, every=1)  # 0.15 s: fall (78 ms), catch, rebound
    t = np.arange(seen.shape[0]) * dt
    tension = np.array([body(s)["tension"] for s in seen])
    pulling = tension.sum(axis=1) > 0
    catch = np.argmax(pulling)
    release = catch + np.argmin(pulling[catch:])
    assert 0.07 < t[catch] < 0.09 and release > catch  # sqrt(2 * 0.03 / g) = 78 ms
    assert np.abs(seen[:catch, 5] + G * t[:catch]).max() <= 1e-9  # free fall
    assert np.all(tension >= 0) and tension.max() > params.mass_kg * G
    v_in, v_out = seen[catch - 1, 5], seen[release, 5]
    assert v_in < 0 < v_out
    if damped:
        assert v_out < 0.999 * -v_in
        return
    window = slice(catch - 1, release + 1)
    net = tension[window].sum(axis=1) - params.mass_kg * G
    impulse = np.sum(0.5 * (net[1:] + net[:-1]) * dt)
    assert abs(impulse - params.mass_kg * (v_out - v_in)) <= 1e-5
    e_in, e_out = body.energy(seen[catch - 1]), body.energy(seen[release])
    assert abs(e_out - e_in) <= 1e-5 * abs(e_in)
