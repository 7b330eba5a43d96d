"""The load: (6) then (7)-(9) round trip, tensions (10), interaction (11)."""

import numpy as np

from runtime.params import LoadParams

TOL = 1e-12


def random_pose(rng):
    return np.array(
        [
            *rng.uniform(-5, 5, 2),
            rng.uniform(0, 3),
            rng.uniform(-np.pi, np.pi),
            rng.uniform(-0.6, 0.6),
        ]
    )


def test_desired_then_pose_round_trip_with_vertical_cables(lib, vectors, rng):
    des = lib.function("ee_desired_from_load")
    back = lib.function("load_from_ee")
    load = LoadParams()
    for _ in range(200):
        pose = random_pose(rng)
        ee = des(load_pose=pose, load=vectors["load"])
        out = back(ee_1=ee["ee_1"], ee_2=ee["ee_2"], load=vectors["load"], world=vectors["world"])
        assert np.abs(out["centre"] - pose[:3]).max() <= TOL
        assert abs(np.angle(np.exp(1j * (out["attitude"][0] - pose[3])))) <= TOL
        assert abs(out["attitude"][1] - pose[4]) <= TOL
        # vertical cables: each attach point straight below its end-effector
        for i, lstr in enumerate(load.cable_length_m, start=1):
            assert np.abs(ee[f"ee_{i}"] - out[f"attach_{i}"] - [0, 0, lstr]).max() <= TOL
        assert np.abs(out["splay_cos"]).max() <= TOL


def test_tensions_carry_the_weight(lib, vectors, rng):
    back = lib.function("load_from_ee")
    des = lib.function("ee_desired_from_load")
    m_l, g = LoadParams().mass_kg, 9.81
    for _ in range(100):
        ee = des(load_pose=random_pose(rng), load=vectors["load"])
        # pull the end-effectors apart or together: the cables splay symmetrically
        d = ee["ee_2"] - ee["ee_1"]
        s = rng.uniform(-0.3, 0.3)
        e1, e2 = ee["ee_1"] - s * d / np.linalg.norm(d), ee["ee_2"] + s * d / np.linalg.norm(d)
        out = back(ee_1=e1, ee_2=e2, load=vectors["load"], world=vectors["world"])
        t1, t2 = out["tension_1"], out["tension_2"]
        assert abs(t1[2] + t2[2] - m_l * g) <= 1e-12
        assert abs(t1[2] - t2[2]) <= 1e-12
        # each tension lies along its cable, pointing from the load up to the end-effector
        for t, e, a in ((t1, e1, out["attach_1"]), (t2, e2, out["attach_2"])):
            c = e - a
            assert np.linalg.norm(np.cross(t, c)) <= 1e-12 * np.linalg.norm(t) * np.linalg.norm(c)
            assert t @ c > 0


def test_splayed_cables_keep_their_length_for_a_level_bar(lib, vectors, rng):
    """(7)-(8) splay both cables by the same angle; exact for a level bar (beta = 0).

    For a tilted bar the paper's geometry is an approximation (the cable length is off by
    up to about 5e-4 m at 0.3 m of splay): not asserted.
    """
    back = lib.function("load_from_ee")
    for _ in range(100):
        alpha, s = rng.uniform(-np.pi, np.pi), rng.uniform(-0.9, 0.9)
        d = np.array([np.cos(alpha), np.sin(alpha), 0.0])
        mid = np.array([*rng.normal(size=2), 2.0])
        e1, e2 = mid - (1 + s * 0.5) * d, mid + (1 + s * 0.5) * d
        out = back(ee_1=e1, ee_2=e2, load=vectors["load"], world=vectors["world"])
        for e, a in ((e1, out["attach_1"]), (e2, out["attach_2"])):
            assert abs(np.linalg.norm(e - a) - 0.5) <= 1e-12
        assert abs(np.linalg.norm(out["attach_2"] - out["attach_1"]) - 2.0) <= 1e-12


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
