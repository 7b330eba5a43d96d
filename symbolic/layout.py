"""Vectors built from named parts: each block's place follows from the blocks before it.

A vector's size is the sum of its blocks' sizes, as a symforce type's ``storage_dim`` is the
sum of its members'. ``codegen`` writes every layout into the manifest (``layouts``), so the
runtime slices states, records and references by block name, never by position.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Layout:
    """An ordered vector of named blocks."""

    name: str
    doc: str
    blocks: tuple[tuple[str, int, str], ...]
    """``(name, size, meaning with unit)`` of each block, in order."""

    @property
    def size(self) -> int:
        """The vector's length: the sum of its blocks'."""
        return sum(size for _, size, _ in self.blocks)

    def slice(self, block: str) -> slice:
        """The entries of ``block``."""
        start = 0
        for name, size, _ in self.blocks:
            if name == block:
                return slice(start, start + size)
            start += size
        raise KeyError(f"{self.name} has no block {block!r}")

    def index(self, block: str, k: int = 0) -> int:
        """The position of entry ``k`` of ``block``."""
        s = self.slice(block)
        if not 0 <= k < s.stop - s.start:
            raise IndexError(f"{self.name}.{block} has no entry {k}")
        return s.start + k

    def manifest(self) -> dict:
        """The layout as written to the manifest: size, and each block's ``[start, stop)``."""
        return {
            "doc": self.doc,
            "size": self.size,
            "blocks": {
                name: {"range": [self.slice(name).start, self.slice(name).stop], "doc": doc}
                for name, _, doc in self.blocks
            },
        }


#: One agent's generalised coordinates ``q`` (Section II).
COORDINATES = Layout(
    "coordinates",
    "one agent's generalised coordinates q = [zeta, Phi, eta]",
    (
        ("position", 3, "zeta: the quadrotor's position, world frame [m]"),
        ("euler", 3, "Phi: roll, pitch, yaw (ZYX) [rad]"),
        ("joints", 3, "eta: the arm's joint angles [rad]"),
    ),
)

#: The coordinates the NSB controls and their references ``q_cd`` (16): no roll, no pitch.
CONTROLLED = Layout(
    "controlled",
    "the coordinates the NSB (16) controls, q_c = [zeta, psi, eta]",
    (
        ("position", 3, "zeta [m]"),
        ("yaw", 1, "psi [rad]"),
        ("joints", 3, "eta [rad]"),
    ),
)

#: The swinging payload's rigid-body state (``symbolic/payload.py``).
PAYLOAD_STATE = Layout(
    "payload_state",
    "the payload's rigid-body state",
    (
        ("position", 3, "centre of mass, world frame [m]"),
        ("velocity", 3, "its velocity, world frame [m/s]"),
        ("quaternion", 4, "attitude [w, x, y, z], world from body (any norm > 0) [-]"),
        ("angular_velocity", 3, "angular velocity, body frame [rad/s]"),
    ),
)

#: One level of the load reference: the pose (the reference stacks it and its derivatives).
LOAD_POSE = Layout(
    "load_pose",
    "the load's pose; the load reference stacks it and its time derivatives, level by level",
    (
        ("position", 3, "centre, world frame [m] (its derivatives: [m/s^k])"),
        ("attitude", 2, "alpha, beta: the bar's direction angles [rad] ([rad/s^k])"),
    ),
)

LAYOUTS = (COORDINATES, CONTROLLED, PAYLOAD_STATE, LOAD_POSE)


def level(layout: Layout, block: str, k: int) -> slice:
    """``block`` of derivative level ``k`` in a vector stacking ``layout`` level by level."""
    s = layout.slice(block)
    return slice(k * layout.size + s.start, k * layout.size + s.stop)
