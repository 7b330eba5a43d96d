"""What a mutation is, and the test files that kill them."""

from __future__ import annotations

from dataclasses import dataclass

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
ADJ = "tests/test_adjoint.py"
GRADSTEP = "tests/test_gradient_step.py"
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
    adjoint: str | None = None
    """A gradient library's family whose C the bug changes (not the main library's):
    regenerated, compared and compiled instead; ``tests`` should need no other family's
    (a test node of that family: the others would be built on first use)."""
