"""A team of N aerial manipulators and its rigid payload: the ``[payload]`` table of a team.

``plant = "team"`` (``symbolic/team.py``; docs/model.md, "Teams"): N agents (``agents.count``,
2 to 8), one cable each, and a payload given by kind and dimensions, or in general by mass,
inertia and attachment points. This module turns the table into the payload's parameters
(``PayloadParams``), checks it, and finds the team's rest state at the trajectory's start.

Shapes (body frame, origin at the shape's centre; ``com_offset_m`` moves the centre of mass
away from it, and the attachment points are then measured from the centre of mass):

* ``bar``: a solid cylinder along x of ``length_m`` and ``radius_m``; cables at its ends (N = 2).
* ``triangle``: an equilateral plate of side ``side_m`` and ``thickness_m``, vertex 1 on +x,
  the others counter-clockwise; a cable at each vertex (N = 3).
* ``plate``: a rectangular plate ``size_m = [lx, ly]``, ``thickness_m``; cables at the
  corners (N = 4), plus the middles of the two y edges (N = 6) or of all four edges (N = 8).
* ``box``: a solid box ``size_m = [lx, ly, lz]``; the plate's points on its top face.
* ``custom``: ``inertia_kg_m2`` and ``attach_m`` given (any N).

Any kind takes ``attach_m`` (its own points) and ``inertia_kg_m2`` (principal moments about
the body axes, replacing the shape's), with ``inertia_products_kg_m2`` ``[xy, xz, yz]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from runtime.core import layout
from runtime.scenario.plant_params import PayloadParams

PAYLOAD_KINDS = ("bar", "triangle", "plate", "box", "custom")
MIN_AGENTS, MAX_AGENTS = 2, 8
#: The paper's plants: the bar of (7)-(10) hangs from two end-effectors (teams: ``plant = "team"``).
PAPER_AGENTS = 2
#: Attachment points closer than this are the same point [m].
SAME_POINT_M = 0.01


class PayloadError(ValueError):
    """A team payload that cannot be built: ``key`` (under ``payload.``) and the reason."""

    def __init__(self, key: str, msg: str):
        super().__init__(f"{key}: {msg}")
        self.key, self.msg = key, msg


@dataclass
class TeamPayloadTable:
    """The rigid payload of a team (``plant = "team"``); see the module docstring."""

    kind: str = "plate"
    """``bar``, ``triangle``, ``plate``, ``box`` or ``custom``."""
    mass_kg: float = 0.3
    """Payload mass [kg]."""
    length_m: float | None = None
    """Bar length [m] (``bar``)."""
    radius_m: float = 0.01
    """Bar radius [m] (``bar``: its axial inertia ``m r^2 / 2``)."""
    side_m: float | None = None
    """Side of the equilateral triangle [m] (``triangle``)."""
    size_m: tuple[float, ...] | None = None
    """``[lx, ly]`` of a plate, ``[lx, ly, lz]`` of a box [m]."""
    thickness_m: float = 0.01
    """Thickness of a triangle or a plate [m]."""
    inertia_kg_m2: tuple[float, float, float] | None = None
    """Principal moments about the body axes [kg m^2], instead of the shape's."""
    inertia_products_kg_m2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Products of inertia ``[xy, xz, yz]`` [kg m^2]."""
    attach_m: tuple[tuple[float, float, float], ...] | None = None
    """Attachment points, body frame from the shape's centre [m], instead of the shape's."""
    com_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Centre of mass from the shape's centre, body frame [m]."""
    cable_length_m: tuple[float, ...] = (0.5,)
    """Unstretched cable lengths [m]: one for every cable, or one per cable."""
    stiffness_n_m: tuple[float, ...] = (1.5e4,)
    """Cable stiffness [N/m]: one for every cable, or one per cable."""
    damping_n_s_m: tuple[float, ...] = (2.0,)
    """Cable damping while taut [N s/m]: one for every cable, or one per cable."""

    def params(self, n: int) -> PayloadParams:
        """The payload's parameters for ``n`` agents; raises PayloadError."""
        if self.kind not in PAYLOAD_KINDS:
            raise PayloadError(
                "kind", f"expected one of {', '.join(PAYLOAD_KINDS)}, got {self.kind!r}"
            )
        inertia, points = self._shape(n)
        if self.inertia_kg_m2 is not None:
            inertia = np.array(self.inertia_kg_m2, float)
        if self.attach_m is not None:
            points = np.array(self.attach_m, float)
        if points is None:
            raise PayloadError(
                "attach_m", f"a {self.kind} has no default points for {n} cables: give them"
            )
        if inertia is None:
            raise PayloadError("inertia_kg_m2", f"a {self.kind} payload needs its inertia")
        key = "attach_m" if self.attach_m is not None else "kind"
        if len(points) != n:
            raise PayloadError(
                key, f"{len(points)} attachment points for {n} agents (agents.count)"
            )
        points = points - np.array(self.com_offset_m, float)
        _check_points(points, key)
        _tensor(inertia, self.inertia_products_kg_m2)
        return PayloadParams(
            mass_kg=float(self.mass_kg),
            inertia_kg_m2=(*inertia, *self.inertia_products_kg_m2),
            attach_m=tuple(tuple(float(v) for v in p) for p in points),
            cable_length_m=_per_cable(self.cable_length_m, n, "cable_length_m"),
            stiffness_n_m=_per_cable(self.stiffness_n_m, n, "stiffness_n_m"),
            damping_n_s_m=_per_cable(self.damping_n_s_m, n, "damping_n_s_m"),
        )

    def _shape(self, n: int) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The kind's principal moments (3,) and attachment points (n, 3), from its centre."""
        m, t = self.mass_kg, self.thickness_m
        if self.kind == "bar":
            length = self._need("length_m", self.length_m)
            r = self.radius_m
            side = m * (3 * r**2 + length**2) / 12
            ends = np.array([[-length / 2, 0.0, 0.0], [length / 2, 0.0, 0.0]])
            return np.array([m * r**2 / 2, side, side]), ends
        if self.kind == "triangle":
            a = self._need("side_m", self.side_m)
            r = a / math.sqrt(3)  # circumradius
            angles = np.deg2rad([0.0, 120.0, 240.0])
            vertices = np.column_stack([r * np.cos(angles), r * np.sin(angles), np.zeros(3)])
            flat = m * a**2 / 24  # a thin equilateral triangle about its centroid
            return np.array([flat + m * t**2 / 12, flat + m * t**2 / 12, 2 * flat]), vertices
        if self.kind in ("plate", "box"):
            size = self.size_m
            want = 2 if self.kind == "plate" else 3
            if size is None or len(size) != want:
                raise PayloadError("size_m", f"a {self.kind} needs {want} sides [m]")
            if min(size) <= 0:
                raise PayloadError("size_m", f"sides must be > 0, got {list(size)}")
            lx, ly = size[0], size[1]
            lz = t if self.kind == "plate" else size[2]
            moments = m / 12 * np.array([ly**2 + lz**2, lx**2 + lz**2, lx**2 + ly**2])
            z = 0.0 if self.kind == "plate" else lz / 2
            return moments, _perimeter_points(lx, ly, z, n)
        return None, None  # custom

    def _need(self, key: str, value):
        if value is None:
            raise PayloadError(key, f"a {self.kind} needs {key}")
        if value <= 0:
            raise PayloadError(key, f"must be > 0, got {value!r}")
        return value


def _perimeter_points(lx: float, ly: float, z: float, n: int) -> np.ndarray | None:
    """Corners (4), and middles of the y edges (6) or of every edge (8), counter-clockwise."""
    hx, hy = lx / 2, ly / 2
    layouts = {
        4: [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)],
        6: [(hx, hy), (0.0, hy), (-hx, hy), (-hx, -hy), (0.0, -hy), (hx, -hy)],
        8: [
            (hx, hy),
            (0.0, hy),
            (-hx, hy),
            (-hx, 0.0),
            (-hx, -hy),
            (0.0, -hy),
            (hx, -hy),
            (hx, 0.0),
        ],
    }
    if n not in layouts:
        return None
    return np.array([(x, y, z) for x, y in layouts[n]])


def _per_cable(values: tuple[float, ...], n: int, key: str) -> tuple[float, ...]:
    if len(values) == 1:
        return (float(values[0]),) * n
    if len(values) != n:
        raise PayloadError(key, f"expected 1 value or {n} (one per cable), got {len(values)}")
    return tuple(float(v) for v in values)


def _check_points(points: np.ndarray, key: str) -> None:
    """No two attachment points the same; for N >= 3, not all on one line."""
    n = len(points)
    for i in range(n):
        for j in range(i):
            if np.linalg.norm(points[i] - points[j]) < SAME_POINT_M:
                raise PayloadError(
                    key, f"attachment points {j + 1} and {i + 1} are the same point "
                    f"(closer than {SAME_POINT_M * 100:.0f} cm)"
                )  # fmt: skip
    if n >= 3:
        centred = points - points.mean(axis=0)
        s = np.linalg.svd(centred, compute_uv=False)
        if s[1] < 1e-6 * max(s[0], 1e-12):
            raise PayloadError(
                key, "the attachment points lie on one line: the payload's roll about it "
                "is not held by the cables (give points that span a plane)"
            )  # fmt: skip


def _tensor(moments, products) -> np.ndarray:
    """The inertia tensor, checked: positive definite, moments within the triangle rule."""
    xx, yy, zz = moments
    xy, xz, yz = products
    tensor = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], float)
    eig = np.linalg.eigvalsh(tensor)
    if eig[0] <= 0:
        raise PayloadError(
            "inertia_kg_m2", f"the inertia tensor is not positive definite (eigenvalues {eig})"
        )
    a, b, c = eig
    if a + b < c * (1 - 1e-9):
        raise PayloadError(
            "inertia_kg_m2",
            f"principal moments {eig} break the triangle rule (a + b >= c): no body has them",
        )
    return tensor


def rotation(alpha: float, beta: float) -> np.ndarray:
    """``Rz(alpha) Ry(-beta)``, the desired attitude of a load pose (``symbolic.team``)."""
    ca_, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    return np.array([[ca_ * cb, -sa, -ca_ * sb], [sa * cb, ca_, -sa * sb], [sb, 0.0, cb]])


def quaternion(alpha: float, beta: float) -> np.ndarray:
    """Unit quaternion ``[w, x, y, z]`` of ``rotation(alpha, beta)``: ``q_z(alpha) q_y(-beta)``."""
    w, z = math.cos(alpha / 2), math.sin(alpha / 2)
    c, s = math.cos(beta / 2), -math.sin(beta / 2)
    return np.array([w * c, -z * s, w * s, z * c])


def static_tensions(
    payload: PayloadParams, alpha: float, beta: float, gravity: float
) -> np.ndarray:
    """Vertical cable tensions (N,) [N] that hold the payload still at the attitude.

    Force and moment balance about the centre of mass with vertical cables, the
    minimum-norm solution (for N = 2, 3 the only one; for N > 3 the one of equal
    stiffness and a rigid payload). Raises PayloadError when a cable would have to push.
    """
    arms = rotation(alpha, beta) @ np.array(payload.attach_m).T  # (3, N), world
    n = arms.shape[1]
    # sum T_i = m g; sum r_i x (T_i e3) = 0: its x part sum T_i r_iy, its y part -sum T_i r_ix
    balance = np.vstack([np.ones(n), arms[1], arms[0]])
    wrench = np.array([payload.mass_kg * gravity, 0.0, 0.0])
    tensions, *_ = np.linalg.lstsq(balance, wrench, rcond=None)
    residual = np.abs(balance @ tensions - wrench).max()
    if residual > 1e-9 * wrench[0]:
        raise PayloadError(
            "com_offset_m", "the cables cannot hold the payload still: its centre of mass is "
            "off the line of its two attachment points"
        )  # fmt: skip
    if tensions.min() <= 0:
        i = int(np.argmin(tensions))
        raise PayloadError(
            "com_offset_m", f"cable {i + 1} would have to push ({tensions[i]:.3g} N) to hold the "
            "payload still: its centre of mass is outside the attachment points"
        )  # fmt: skip
    return tensions


def rest_state(
    payload: PayloadParams, pose: np.ndarray, gravity: float
) -> tuple[np.ndarray, np.ndarray]:
    """The payload at rest at the start ``pose`` ``[x, y, z, alpha, beta]`` on vertical cables.

    Returns the payload state (13) and the end-effector positions (3, N) that hold it: the
    payload's centre is lowered by the cables' mean static stretch, and each end-effector is
    above its attachment point at its cable's stretched length. For equal stiffness and
    centred points (the paper's bar) the end-effectors are at the rigid-body (6) targets.
    """
    pose = np.asarray(pose, float)
    alpha, beta = pose[layout.block("load_pose", "attitude")]
    tensions = static_tensions(payload, alpha, beta, gravity)
    stretch = tensions / np.array(payload.stiffness_n_m)
    centre = pose[layout.block("load_pose", "position")] - np.array([0.0, 0.0, stretch.mean()])
    arms = rotation(alpha, beta) @ np.array(payload.attach_m).T
    reach = np.array(payload.cable_length_m) + stretch
    ee = centre[:, None] + arms + np.outer([0.0, 0.0, 1.0], reach)
    x = np.concatenate([centre, np.zeros(3), quaternion(alpha, beta), np.zeros(3)])
    return x, ee


def reference_fields(
    payload: PayloadParams, mass_kg: float | None, stiffness_n_m: float | None, feedback: dict
) -> dict[str, float]:
    """Values of a team's ``load_aware`` vector: the references' model of the payload.

    The payload's own mass (``mass_kg``: a nominal one instead), inertia, attachment points
    and cables (``stiffness_n_m``: one stiffness for every cable instead), and ``feedback``:
    the swing feedback's fields (``LoadAwareTable.feedback_fields``).
    """
    out = payload.fields()
    for key in [k for k in out if k.startswith("damping_")]:
        del out[key]  # the references do not model the cables' damping
    if mass_kg is not None:
        scale = mass_kg / payload.mass_kg  # the same body, another mass: inertia scales
        out["mass"] = mass_kg
        for key in [k for k in out if k.startswith("inertia_")]:
            out[key] *= scale
    if stiffness_n_m is not None:
        for key in [k for k in out if k.startswith("stiffness_")]:
            out[key] = stiffness_n_m
    out.update(feedback)
    return out
