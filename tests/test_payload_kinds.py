"""A team's payload by kind (``runtime/scenario/team.py``), against computations not written there.

* Each kind's principal moments against a numerical integration over its shape (a grid of
  cells over the solid, uniform density), with the perpendicular-axis identity for the
  thin plates and the parallel-axis theorem for the bar's cylinder built from discs.
* An off-centre centre of mass: the attachment points seen from it, and the static
  tensions by force and moment balance about it.
* Per-cable lengths, stiffnesses and dampings reach each cable; the rest state hangs each
  end-effector at its own cable's stretched length above its point.
"""

import numpy as np
import pytest

from runtime.scenario.team import TeamPayloadTable, rest_state, static_tensions

G = 9.81


def grid_moments(inside, lo, hi, n: int, mass: float) -> np.ndarray:
    """``[Ixx, Iyy, Izz]`` of a uniform solid ``inside(x, y, z)`` within the box [lo, hi], by
    the midpoint rule on ``n`` cells per axis (the centroid taken from the same cells)."""
    axes = [lo[j] + (np.arange(n) + 0.5) * (hi[j] - lo[j]) / n for j in range(3)]
    x, y, z = np.meshgrid(*axes, indexing="ij", sparse=True)
    keep = inside(x, y, z)
    w = keep / keep.sum() * mass
    c = [float((w * v).sum()) for v in (x, y, z)]
    dx, dy, dz = x - c[0], y - c[1], z - c[2]
    return np.array([(w * (dy**2 + dz**2)).sum(), (w * (dx**2 + dz**2)).sum(),
                     (w * (dx**2 + dy**2)).sum()])  # fmt: skip


def moments(table: TeamPayloadTable, n: int) -> np.ndarray:
    return np.array(table.params(n).inertia_kg_m2[:3])


def test_box_and_plate_moments_are_the_integrated_solids():
    """A 1.4 x 1.2 x 0.3 m box and a 2 x 1.2 m plate, 0.4 kg, unequal sides (a swapped pair
    of sides changes every moment): within 0.5 % of the grid (its error is below 0.1 %)."""
    box = TeamPayloadTable(kind="box", mass_kg=0.4, size_m=(1.4, 1.2, 0.3))
    want = grid_moments(lambda x, y, z: np.ones(np.broadcast_shapes(x.shape, y.shape, z.shape)),
                        (-0.7, -0.6, -0.15), (0.7, 0.6, 0.15), 60, 0.4)  # fmt: skip
    np.testing.assert_allclose(moments(box, 4), want, rtol=5e-3)
    plate = TeamPayloadTable(kind="plate", mass_kg=0.4, size_m=(2.0, 1.2), thickness_m=0.02)
    want = grid_moments(lambda x, y, z: np.ones(np.broadcast_shapes(x.shape, y.shape, z.shape)),
                        (-1.0, -0.6, -0.01), (1.0, 0.6, 0.01), 60, 0.4)  # fmt: skip
    np.testing.assert_allclose(moments(plate, 6), want, rtol=5e-3)


def test_triangle_moments_are_the_integrated_prism_and_the_perpendicular_axis_identity():
    """An equilateral triangle of side 1.6 m, 0.3 kg, as a prism 0.05 m thick, centroid at
    the origin and a vertex on x: its moments within 0.5 % of the grid's; as the thickness
    goes to zero, Izz = Ixx + Iyy (thin lamina) to 1e-9."""
    a, t, m = 1.6, 0.05, 0.3
    r = a / np.sqrt(3)
    verts = r * np.array([[1.0, 0.0], [-0.5, np.sqrt(3) / 2], [-0.5, -np.sqrt(3) / 2]])

    def inside(x, y, z):
        ok = np.ones(np.broadcast_shapes(x.shape, y.shape, z.shape), bool)
        for i in range(3):
            p, q = verts[i], verts[(i + 1) % 3]
            ok &= (q[0] - p[0]) * (y - p[1]) - (q[1] - p[1]) * (x - p[0]) >= 0
        return ok

    want = grid_moments(inside, (-r / 2, -a / 2, -t / 2), (r, a / 2, t / 2), 240, m)
    tri = TeamPayloadTable(kind="triangle", mass_kg=m, side_m=a, thickness_m=t)
    np.testing.assert_allclose(moments(tri, 3), want, rtol=5e-3)
    thin = moments(TeamPayloadTable(kind="triangle", mass_kg=m, side_m=a, thickness_m=1e-9), 3)
    assert thin[2] == pytest.approx(thin[0] + thin[1], rel=1e-9)
    flat = moments(TeamPayloadTable(kind="plate", mass_kg=m, size_m=(2.0, 1.2),
                                    thickness_m=1e-9), 4)  # fmt: skip
    assert flat[2] == pytest.approx(flat[0] + flat[1], rel=1e-9)


def test_bar_moments_are_a_stack_of_discs():
    """The bar, a solid cylinder (2 m, radius 5 cm so that the radius matters): its axial
    moment m r^2 / 2, and the transverse one by the parallel-axis theorem summed over 2000
    thin discs (each m_k r^2 / 4 about its diameter plus m_k x_k^2): to 1e-6."""
    m, length, r = 0.2, 2.0, 0.05
    bar = TeamPayloadTable(kind="bar", mass_kg=m, length_m=length, radius_m=r)
    x = -length / 2 + (np.arange(2000) + 0.5) * length / 2000
    transverse = np.sum(m / 2000 * (r**2 / 4 + x**2))
    got = moments(bar, 2)
    assert got[0] == pytest.approx(m * r**2 / 2, rel=1e-12)
    assert got[1] == pytest.approx(transverse, rel=1e-6) and got[2] == got[1]


def test_an_off_centre_mass_shifts_the_points_and_the_shares():
    """A box with its centre of mass 0.1 m along x and 0.05 m along y: each point seen from
    it is the shape's point less the offset; the static tensions hold the weight and have no
    moment about it; the cables nearer the centre of mass carry more."""
    offset = np.array([0.1, 0.05, 0.0])
    plain = TeamPayloadTable(kind="box", mass_kg=0.4, size_m=(1.4, 1.2, 0.3))
    moved = TeamPayloadTable(kind="box", mass_kg=0.4, size_m=(1.4, 1.2, 0.3),
                             com_offset_m=tuple(offset))  # fmt: skip
    p0, p1 = np.array(plain.params(4).attach_m), np.array(moved.params(4).attach_m)
    np.testing.assert_allclose(p1, p0 - offset, atol=1e-15)
    params = moved.params(4)
    tension = static_tensions(params, 0.0, 0.0, G)
    assert tension.sum() == pytest.approx(0.4 * G, rel=1e-12)
    torque = np.cross(p1, np.outer(tension, [0.0, 0.0, 1.0])).sum(axis=0)
    np.testing.assert_allclose(torque, 0.0, atol=1e-12)
    near = np.argmin(np.linalg.norm(p1[:, :2], axis=1))
    assert tension[near] == tension.max() and tension.max() > 1.2 * tension.min()


def test_each_cable_gets_its_own_length_stiffness_and_damping():
    """Unequal per-cable values reach each cable in order; one value reaches all; the rest
    state hangs each end-effector its own stretched length above its attachment point."""
    lengths, stiff, damp = (0.45, 0.5, 0.55, 0.6), (1.2e4, 1.5e4, 1.8e4, 2.1e4), (1.0, 2, 3, 4)
    table = TeamPayloadTable(kind="box", mass_kg=0.4, size_m=(1.4, 1.2, 0.3),
                             com_offset_m=(0.1, 0.05, 0.0), cable_length_m=lengths,
                             stiffness_n_m=stiff, damping_n_s_m=damp)  # fmt: skip
    p = table.params(4)
    assert p.cable_length_m == lengths and p.stiffness_n_m == stiff and p.damping_n_s_m == damp
    one = TeamPayloadTable(kind="box", mass_kg=0.4, size_m=(1.4, 1.2, 0.3), cable_length_m=(0.7,))
    assert one.params(4).cable_length_m == (0.7,) * 4
    x, ee = rest_state(p, np.array([0.3, -0.2, 1.5, 0.4, 0.0]), G)
    tension = static_tensions(p, 0.4, 0.0, G)
    c, q = x[:3], x[6:10]
    w, qx, qy, qz = q
    rot = np.array([
        [1 - 2 * (qy**2 + qz**2), 2 * (qx * qy - w * qz), 2 * (qx * qz + w * qy)],
        [2 * (qx * qy + w * qz), 1 - 2 * (qx**2 + qz**2), 2 * (qy * qz - w * qx)],
        [2 * (qx * qz - w * qy), 2 * (qy * qz + w * qx), 1 - 2 * (qx**2 + qy**2)],
    ])  # fmt: skip
    points = c[:, None] + rot @ np.array(p.attach_m).T
    span = ee - points
    np.testing.assert_allclose(span[:2], 0.0, atol=1e-12)  # vertical cables
    np.testing.assert_allclose(span[2], np.array(lengths) + tension / np.array(stiff), rtol=1e-12)
