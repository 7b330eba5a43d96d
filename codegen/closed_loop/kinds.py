"""The function families and the loop's fixed sizes: plants, references, chunks, the hold."""

from __future__ import annotations

import casadi as ca

from symbolic.load import BAR_CABLES

SX = ca.SX


#: Agents of the paper's families: the quasi-static bar (7)-(10) hangs from two end-effectors,
#: and so do the design model's references (6). Teams of N are ``TEAM_KINDS``.
PAPER_AGENTS = BAR_CABLES


#: Integration steps per call of a chunk function: Python runs once per chunk.
CHUNK_STEPS = 1000


#: States per call of a record chunk: small, as a last partial batch is padded.
RECORD_BATCH = 100


#: Integration steps per controller sample in the zero-order-hold mode (200 Hz at 1 kHz).
ZOH_SUBSTEPS = 5


def _per_agent(vec, n: int, name: str | None = None) -> SX:
    return SX.sym(name or vec.name, vec.size, n)


#: Plants whose agents are the multibody aerial manipulators.
MULTIBODY = ("paper", "swing", "team")


#: Plants with the swinging payload: the paper's bar (``swing``), or any rigid payload on
#: one cable per agent (``team``, ``symbolic/team.py``; its own library per N, TEAM_KINDS).
SWINGING = ("swing", "team")


#: Function families: name -> (plant, references). ``paper`` references are (6), the
#: paper's; ``load_aware`` ones lead the payload (``symbolic/load_aware.py``); with those
#: the controllers are the paper's. ``geometric``: the baseline of ``symbolic/geometric.py``.
KINDS = {
    "paper": ("paper", "paper"),
    "design": ("design", "paper"),
    "swing": ("swing", "paper"),
    "swing_load_aware": ("swing", "load_aware"),
    "paper_load_aware": ("paper", "load_aware"),
    "design_load_aware": ("design", "load_aware"),
    "paper_geometric": ("paper", "geometric"),
    "swing_geometric": ("swing", "geometric"),
}


#: Families whose controller is not the paper's: the geometric baseline, its own controller
#: per agent (``closed_loop.geometric_controls``), without a Lyapunov function.
OWN_CONTROLLER = ("geometric",)


#: Families of N agents and any rigid payload, generated per N into their own library
#: (``team_functions``): the paper's controller with the rigid-body (6) and the load-aware one.
TEAM_KINDS = {"team": ("team", "paper"), "team_load_aware": ("team", "load_aware")}


ALL_KINDS = {**KINDS, **TEAM_KINDS}


#: The largest team a library is generated for (the scenarios' range is 2 to 8).
MAX_AGENTS = 8


#: The agents' controllers: the paper's (the paper's families and the geometric baseline's
#: arm loop), and the load-aware agent (``symbolic.controller.Extensions``).
AGENT_VARIANTS = ("paper", "load_aware")


#: The family that emits each variant's agent Functions (every family of a variant calls them).
_EMITS_AGENTS = {"paper": "paper", "load_aware": "swing_load_aware"}


#: Inputs of a step that change from step to step; a chunk takes them side by side.
PER_STEP = ("t", "load_ref_stages", "wind_stages", "noise")


#: Stage inputs (samples at the step's half steps): a chunk takes each half step once.
STAGED = {"load_ref_stages": "load_ref_half_steps", "wind_stages": "wind_half_steps"}


#: chunk name -> (step name, steps per call): the chunks whose C ``codegen/chunk.py`` writes.
CHUNKS: dict[str, tuple[str, int]] = {}


#: Families with a zero-order-hold loop: the paper's controller on both of its plants, the
#: load-aware controller of the C package (its references' filter sampled with it) and the
#: geometric baseline, on the swinging plant.
ZOH_KINDS = ("paper", "swing", "swing_load_aware", "swing_geometric")
