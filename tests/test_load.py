"""The load: (6) then (7)-(9) round trip, tensions (10), interaction (11).

Over seeded random bars on cables of unequal lengths (``tests.random_model.random_load``).
"""

import dataclasses

import numpy as np
import pytest

from tests.random_model import random_load, vector

TOL = 1e-12


@pytest.fixture
def loads(lib, rng):
    """Five random loads with unequal cables: ``(LoadParams, packed vector)``."""
    out = []
    for _ in range(5):
        load = random_load(rng)
        assert abs(load.cable_length_m[0] - load.cable_length_m[1]) > 0.05
        out.append((load, vector(lib, "load", load)))
    return out


def random_pose(rng):
    return np.array(
        [
            *rng.uniform(-5, 5, 2),
            rng.uniform(0, 3),
            rng.uniform(-np.pi, np.pi),
            rng.uniform(-0.6, 0.6),
        ]
    )


def test_desired_then_pose_round_trip_with_vertical_cables(lib, vectors, loads, rng):
    """(6) then (7)-(9) gives the pose back, for cables of any (unequal) lengths."""
    des = lib.function("ee_desired_from_load")
    back = lib.function("load_from_ee")
    for load, v in loads:
        for _ in range(40):
            pose = random_pose(rng)
            ee = des(load_pose=pose, load=v)
            out = back(ee_1=ee["ee_1"], ee_2=ee["ee_2"], load=v, world=vectors["world"])
            assert np.abs(out["centre"] - pose[:3]).max() <= TOL
            assert abs(np.angle(np.exp(1j * (out["attitude"][0] - pose[3])))) <= TOL
            assert abs(out["attitude"][1] - pose[4]) <= TOL
            # vertical cables: each attach point straight below its end-effector
            for i, lstr in enumerate(load.cable_length_m, start=1):
                assert np.abs(ee[f"ee_{i}"] - out[f"attach_{i}"] - [0, 0, lstr]).max() <= TOL
            assert np.abs(out["splay_cos"]).max() <= TOL
            # the attach points are the bar's ends, centred on the pose
            d = [
                np.cos(pose[4]) * np.cos(pose[3]),
                np.cos(pose[4]) * np.sin(pose[3]),
                np.sin(pose[4]),
            ]
            half = 0.5 * load.length_m * np.array(d)
            assert np.abs(out["attach_1"] - (pose[:3] - half)).max() <= TOL
            assert np.abs(out["attach_2"] - (pose[:3] + half)).max() <= TOL


def test_tensions_carry_the_weight(lib, vectors, loads, rng):
    back = lib.function("load_from_ee")
    des = lib.function("ee_desired_from_load")
    g = 9.81
    for load, v in loads:
        m_l = load.mass_kg
        for _ in range(20):
            ee = des(load_pose=random_pose(rng), load=v)
            # pull the end-effectors apart or together: the cables splay
            d = ee["ee_2"] - ee["ee_1"]
            s = rng.uniform(-0.3, 0.3)
            e1 = ee["ee_1"] - s * d / np.linalg.norm(d)
            e2 = ee["ee_2"] + s * d / np.linalg.norm(d)
            out = back(ee_1=e1, ee_2=e2, load=v, world=vectors["world"])
            t1, t2 = out["tension_1"], out["tension_2"]
            # statics of a bar on vertical-ish cables, centre of mass mid-bar: half each (10)
            assert abs(t1[2] + t2[2] - m_l * g) <= 1e-12
            assert abs(t1[2] - t2[2]) <= 1e-12
            # each tension lies along its cable, pointing from the load up to the end-effector
            for t, e, a in ((t1, e1, out["attach_1"]), (t2, e2, out["attach_2"])):
                c = e - a
                assert np.linalg.norm(np.cross(t, c)) <= 1e-12 * np.linalg.norm(t) * np.linalg.norm(
                    c
                )
                assert t @ c > 0


def test_splayed_cables_keep_their_length_for_a_level_bar(lib, vectors, loads, rng):
    """(7)-(8) splay both cables by the same angle; exact for a level bar (beta = 0) on equal
    cables (of a random length).

    For a tilted bar, or unequal cables, the paper's geometry is an approximation (the cable
    length is off by up to about 5e-4 m at 0.3 m of splay): not asserted.
    """
    back = lib.function("load_from_ee")
    load = dataclasses.replace(loads[0][0], cable_length_m=(loads[0][0].cable_length_m[0],) * 2)
    v = vector(lib, "load", load)
    cable, bar = load.cable_length_m[0], load.length_m
    for _ in range(100):
        alpha, s = rng.uniform(-np.pi, np.pi), rng.uniform(-0.9, 0.9)
        d = np.array([np.cos(alpha), np.sin(alpha), 0.0])
        mid = np.array([*rng.normal(size=2), 2.0])
        e1, e2 = mid - (bar / 2 + s * cable) * d, mid + (bar / 2 + s * cable) * d
        out = back(ee_1=e1, ee_2=e2, load=v, world=vectors["world"])
        for e, a in ((e1, out["attach_1"]), (e2, out["attach_2"])):
            assert abs(np.linalg.norm(e - a) - cable) <= 1e-12
        assert abs(np.linalg.norm(out["attach_2"] - out["attach_1"]) - bar) <= 1e-12


def test_load_interaction_is_the_pull_and_its_moment(lib, rng):
    f = lib.function("load_interaction")
    from tests.reference import rotation

    for _ in range(50):
        zeta, euler, ee, t = (
            rng.normal(size=3),
            rng.uniform(-1, 1, 3),
            rng.normal(size=3),
            rng.normal(size=3),
        )
        out = f(zeta=zeta, euler=euler, ee=ee, tension=t)
        assert np.abs(out["force_load"] + t).max() <= TOL
        assert np.abs(rotation(euler) @ out["torque_load"] - np.cross(zeta - ee, t)).max() <= TOL


def test_desired_end_effector_derivatives_follow_the_load_trajectory(lib, loads):
    """(6) differentiated along a smooth load motion: v, a, j equal central differences of
    p, v, a in time (h = 1e-5 s; tolerance 1e-6 relative)."""
    f = lib.function("ee_desired_trajectory")
    w = np.array([0.7, 1.1, 1.9, 2.3, 1.3])  # each pose coordinate its own frequency
    amp = np.array([0.8, 0.5, 0.3, 0.9, 0.4])

    def load_ref(t):  # pose and its first three derivatives, sines
        return np.concatenate([amp * np.sin(w * t + k * np.pi / 2) * w**k for k in range(4)])

    h = 1e-5
    for _, v in loads:
        for t in (0.3, 1.7, 4.2):
            out, plus, minus = (f(load_ref=load_ref(s), load=v) for s in (t, t + h, t - h))
            for i in (1, 2):
                for lower, higher in (("p", "v"), ("v", "a"), ("a", "j")):
                    fd = (plus[f"{lower}_{i}"] - minus[f"{lower}_{i}"]) / (2 * h)
                    want = out[f"{higher}_{i}"]
                    assert np.abs(fd - want).max() <= 1e-6 * (1 + np.abs(want).max())
