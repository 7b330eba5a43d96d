"""Named CasADi Functions of the closed loops: right-hand sides, Lyapunov rates, records, RK4.

Per-agent parameters are matrices with one column per agent (``arm`` is 21x2, ...). The
stages, each a module: ``kinds`` (the families and fixed sizes), ``plant`` (one family's
symbols and expressions), ``integrate`` (RK4 steps, chunks, the zero-order hold, events),
``records`` (recorded samples), ``agents`` (the agents in SIMD lanes), ``adjoint``,
``gradient`` and ``vjp`` (a run's cost, the steps of its gradient and the right-hand
sides' products); this module puts each family's Functions together.
"""

from __future__ import annotations

import casadi as ca

from codegen.closed_loop.adjoint import ADJOINT_KINDS, adjoint_functions
from codegen.closed_loop.agents import GROUP_NAMES, _agent_pair, _coupling, _lanes_rhs, lane_groups
from codegen.closed_loop.batch import BATCH_KINDS, batch_functions
from codegen.closed_loop.integrate import _chunk, _step, zoh_functions
from codegen.closed_loop.kinds import (
    _EMITS_AGENTS,
    AGENT_VARIANTS,
    ALL_KINDS,
    CHUNK_STEPS,
    CHUNKS,
    KINDS,
    MAX_AGENTS,
    MULTIBODY,
    OWN_CONTROLLER,
    PAPER_AGENTS,
    PER_STEP,
    RECORD_BATCH,
    STAGED,
    SWINGING,
    SX,
    TEAM_KINDS,
    ZOH_KINDS,
    ZOH_SUBSTEPS,
)
from codegen.closed_loop.plant import Plant, state_blocks
from codegen.closed_loop.records import _flatten, _record, _record_map, record_layout
from codegen.model import make

__all__ = [
    "ADJOINT_KINDS",
    "AGENT_VARIANTS",
    "ALL_KINDS",
    "BATCH_KINDS",
    "CHUNKS",
    "CHUNK_STEPS",
    "KINDS",
    "MAX_AGENTS",
    "MULTIBODY",
    "OWN_CONTROLLER",
    "PAPER_AGENTS",
    "PER_STEP",
    "Plant",
    "RECORD_BATCH",
    "STAGED",
    "SWINGING",
    "TEAM_KINDS",
    "ZOH_KINDS",
    "ZOH_SUBSTEPS",
    "adjoint_functions",
    "batch_functions",
    "functions",
    "lane_groups",
    "GROUP_NAMES",
    "record_layout",
    "state_blocks",
    "team_functions",
    "zoh_functions",
]


def functions() -> list[ca.Function]:
    """RHS, record, RK4 step and chunk functions for every plant, and the ZOH loop."""
    pairs = {
        variant: {noisy: {2: _agent_pair(noisy, 2, variant)} for noisy in (True, False)}
        for variant in AGENT_VARIANTS
    }
    out = []
    for kind in KINDS:
        out += _family(Plant(kind), pairs)
    return out


def team_functions(kind: str, n: int, widest: int = 4) -> list[ca.Function]:
    """The family ``kind`` of ``TEAM_KINDS`` for ``n`` agents, with the Functions it calls.

    The agents go in ``widest`` SIMD lanes at most (``lane_groups``).
    """
    widths = sorted({len(g) for g in lane_groups(n, widest)})
    # the measured-state agents only: no exact-measurement loop (a team's library compiles
    # in about half the time; that loop would be about 9 % faster)
    plant = Plant(kind, n)
    agents = {True: {w: _agent_pair(True, w, plant.agent_variant) for w in widths}}
    family = _family(plant, {plant.agent_variant: agents}, widest)
    return [*agents[True].values(), *family]


def _family(
    plant: Plant, pairs: dict[bool, dict[int, ca.Function]], widest: int = 4
) -> list[ca.Function]:
    """Every Function of one family (``plant.kind``): rhs, record, step, chunks, ..."""
    kind = plant.kind
    x, exo = plant.x, plant.exo
    # multibody plants flying the paper's controller: the agents in SIMD lanes
    in_lanes = plant.plant in MULTIBODY and plant.has_lyapunov
    ex_fast = plant.build(with_lyapunov=False) if not in_lanes or kind in ZOH_KINDS else None
    base = {"x": x, "load_ref": exo.load_ref, "wind": exo.wind, "noise": exo.noise}
    if in_lanes:
        # the agents in one pass of SIMD lanes (codegen/lanes.py)
        variant = plant.agent_variant
        agents = pairs[variant]
        coupling = _coupling(plant)
        rhs = _lanes_rhs(plant, coupling, agents[True], noisy=True, widest=widest)
        rhs_exact = (
            _lanes_rhs(plant, coupling, agents[False], noisy=False, widest=widest)
            if False in agents
            else None
        )
        pair_parts = [coupling]
        if _EMITS_AGENTS[variant] == kind:
            pair_parts = [agents[True][2], coupling, agents[False][2]]
    else:
        rhs = make(f"{kind}_rhs", {**base, **plant.inputs}, {"x_dot": ex_fast["x_dot"]})
    ex = plant.build(with_lyapunov=True)
    rec_inputs = {**base, "wind_rate": exo.wind_rate, **plant.inputs}
    layout = record_layout(kind, plant.n)
    record = make(f"{kind}_record", rec_inputs, {"record": _flatten(_record(plant, ex), layout)})
    step = _step(rhs, plant, kind)
    # Exact measurement: with the noise structurally zero the controllers and the plant
    # share their trigonometry, rotations and arm kinematics (a seventh of the C).
    quiet = {k: v for k, v in base.items() if k != "noise"}
    if not in_lanes:
        x_dot_exact = ca.substitute(ex_fast["x_dot"], exo.noise, SX.zeros(exo.noise.shape))
        pair_parts = []
        rhs_exact = make(f"{kind}_noiseless_rhs", {**quiet, **plant.inputs}, {"x_dot": x_dot_exact})
    out = [
        rhs,
        record,
        step,
        _chunk(step, kind, CHUNK_STEPS),
        _record_map(record, plant, kind),
        *pair_parts,
    ]
    if rhs_exact is not None:  # the exact-measurement loop (not for a team)
        step_exact = _step(rhs_exact, plant, f"{kind}_noiseless")
        out += [rhs_exact, step_exact, _chunk(step_exact, f"{kind}_noiseless", CHUNK_STEPS)]
    if kind in ZOH_KINDS:
        out += zoh_functions(plant, ex_fast)
    if plant.n_lag:  # the swing feedback's reading (its lag starts at the exact one)
        used = {k: plant.inputs[k] for k in ("arm", "world", "load_aware")}
        out.append(
            make(
                f"{kind}_measurement",
                {"x": x, "cable_noise": plant.cable_noise, **used},
                {"y": plant.measurement()},
            )  # fmt: skip
        )
    if kind not in ZOH_KINDS and (kind == "swing" or plant.plant == "team"):  # MuJoCo tests
        held = plant.build(with_lyapunov=False, held=True)
        out.append(
            make(
                f"{kind}_plant_rhs",
                {**base, **plant.held, **plant.inputs},
                {"x_dot": held["x_dot"]},
            )  # fmt: skip
        )
    return out
